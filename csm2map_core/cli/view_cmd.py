"""``isistools csm2map-view [IN.cub]``: the visual QA viewer (a Panel app)."""

from __future__ import annotations

import argparse

from .csm2map_cmd import ISIS_KEYS
from .options import isis_style_to_flags, parse_bool

__all__ = ["register", "rewrite"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "csm2map-view",
        help="open the viewer: csm2map vs ISIS, difference, mask, raw cube, live settings",
        description="Serve the csm2map viewer and open it in the browser. With no cube, "
        "an embedded demo opens. Takes csm2map's parameters (map=, pixres=, --kernel, "
        "--isd, --shape-model, ...).",
    )
    p.add_argument("input", metavar="IN.cub", nargs="?", help="spiceinit'd cube (none: demo)")
    p.add_argument("--isis", metavar="ISIS.cub", help="the ISIS cam2map product to compare with")
    p.add_argument("--port", type=int, default=0, help="port (default: a free one)")
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")
    p.add_argument("--map", metavar="FILE")
    p.add_argument("--matchmap", type=parse_bool, default=False, metavar="YES|NO")
    p.add_argument("--pixres", choices=["camera", "map", "mpp", "ppd"], type=str.lower)
    p.add_argument("-r", "--resolution", type=float)
    p.add_argument("--defaultrange", choices=["minimize", "camera", "map"], type=str.lower,
                   default="minimize")
    for key in ("minlat", "maxlat", "minlon", "maxlon"):
        p.add_argument(f"--{key}", type=float)
    p.add_argument("--trim", type=parse_bool, default=False, metavar="YES|NO")
    p.add_argument("--occlusion", type=parse_bool, default=False, metavar="YES|NO")
    p.add_argument("--lonseam", choices=["auto", "error", "continue"], default="auto")
    p.add_argument("-i", "--interp", default="bicubic")
    p.add_argument("--projection")
    p.add_argument("-s", "--step", type=int, default=16)
    p.add_argument("--dense", action="store_true")
    p.add_argument("--clip-to-footprint", action="store_true")
    p.add_argument("--shape-model", default="auto")
    p.add_argument("--isd")
    p.add_argument("--state")
    p.add_argument("--kernel", action="append", default=[])
    p.set_defaults(run=run)


def rewrite(argv: list[str]) -> tuple[list[str], bool]:
    """ISIS ``key=value`` -> flags (``from=`` is the cube)."""
    new, seen = isis_style_to_flags(argv, ISIS_KEYS + ("isis",), positional=("from",))
    return new, "from" in seen


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from viewer.serve import serve_viewer

    from ..errors import CubeError
    from ..job.params import Cam2MapParameters
    from .progress import compile_notice

    # Before any loading or serving: a wrong path is a one-line error, exit 1.
    for path, what in ((args.input, "give a spiceinit'd cube (IN.cub)"),
                       (args.isis, "give the ISIS cam2map product (--isis ISIS.cub)")):
        if path is not None and not Path(path).is_file():
            raise CubeError(f"{path}: file not found; {what}")
    params = Cam2MapParameters.from_namespace(args) if args.input else None
    with compile_notice():
        serve_viewer(params, isis=args.isis, port=args.port, open_browser=not args.no_browser)
    return 0
