"""``isistools csminit FROM.cub TO.cub``: ISIS's csminit, without ISIS or usgscsm."""

from __future__ import annotations

import argparse

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "csminit",
        help="attach a CSM model state to a cube as ISIS's csminit does",
        description="Attach a usgscsm model state to a cube as ISIS's csminit does (the "
        "CSMState blob, the CsmInfo group, Kernels:ShapeModel; spiceinit's keywords, SPICE "
        "tables and NaifKeywords removed), so that ISIS >= 8, ASP and csm2map see the "
        "cube through that state. The state comes from --state, from the ISD given with "
        "--isd, or, with neither, from the ISD of the cube's own SPICE.",
    )
    p.add_argument("source", metavar="FROM.cub", help="the cube (spiceinit'd, or any cube "
                   "with --state / --isd)")
    p.add_argument("target", metavar="TO.cub", nargs="?", help="the cube to write")
    p.add_argument("--in-place", action="store_true", help="rewrite FROM.cub itself")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--state", metavar="FILE", help="a usgscsm model state file")
    which.add_argument("--isd", metavar="FILE", help="a usgscsm ISD (JSON)")
    p.add_argument("--shape-model", metavar="DEM|Null",
                   help="Kernels:ShapeModel: a DEM cube, or Null for the ellipsoid (default)")
    p.add_argument("--kernel", action="append", default=[], metavar="FILE",
                   help="NAIF kernel for the ISD of the cube's SPICE (as isistools isd)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..camera.csminit import csminit

    out = csminit(args.source, args.target, state=args.state, isd=args.isd,
                  shape_model=args.shape_model, in_place=args.in_place,
                  kernels=args.kernel or None)
    print(out)
    return 0
