"""``isistools cube-info CUBE``: what a cube holds, as a csm2map user needs to know it."""

from __future__ import annotations

import argparse
import json

from ..cube.describe import describe_cube

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "cube-info",
        help="describe an ISIS cube (size, pixels, SPICE, instrument, footprint, Mapping)",
        description="Describe an ISIS cube: dimensions, pixel type and storage, the SPICE "
        "tables and NaifKeywords it carries, instrument and target, whether it has a "
        "footprint polygon, its Mapping group when it is map-projected, and whether "
        "csm2map supports the instrument, by which route (tables or kernels), and whether "
        "its ISD builds.",
    )
    p.add_argument("cube", help="ISIS cube (.cub) or detached label (.lbl)")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(run=run, one_shot=True)


def run(args: argparse.Namespace) -> int:
    from ..cube.reader import open_cube
    from ..isd.support import instrument_support

    info = describe_cube(args.cube)
    cube = open_cube(args.cube)
    camera = _csm_camera(cube)
    if camera is not None:
        info["camera"] = camera  # as ISIS: the state is the camera, SPICE is not looked at
    else:
        info.update(instrument_support(cube))
    made_by = cube.group("Csm2mapProvenance")
    if made_by:
        info["Csm2mapProvenance"] = made_by
    if args.json:
        print(json.dumps(info, indent=2, default=str))
        return 0
    width = max(len(k) for k in info)
    for key, value in info.items():
        if isinstance(value, dict):
            print(f"{key}:")
            for k, v in value.items():
                print(f"  {k} = {v}")
        else:
            print(f"{key:<{width}}  {value}")
    return 0


def _csm_camera(cube) -> str | None:
    """``CSM state, model X, adjusted parameters: ...`` for a csminit'd cube, else None."""
    from ..camera.source import cube_state
    from ..errors import Csm2MapError

    if cube.csm_state() is None:
        return None
    try:
        state = cube_state(cube)
    except Csm2MapError as exc:
        return f"CSM state (unreadable: {exc})"
    assert state is not None
    adjusted = ", ".join(f"{k} = {v:.6g}" for k, v in state.adjusted_parameters().items())
    return (f"CSM state, model {state.model_name}, adjusted parameters: "
            f"{adjusted or 'none'}")
