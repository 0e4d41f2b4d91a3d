"""``isistools footprintinit X.cub``: ISIS's footprintinit through csm2map's camera.

Writes the image footprint into the cube as ISIS's Polygon blob. ISIS style works too:
``isistools footprintinit from=X.cub sinc=50 linc=50 increaseprecision=yes``.
"""

from __future__ import annotations

import argparse
import sys

from .isd_cmd import add_isd_backend
from .options import isis_style_to_flags, parse_bool
from .progress import compile_notice

__all__ = ["register", "rewrite"]

ISIS_KEYS = ("sinc", "linc", "increaseprecision", "limbtest")
#: footprintinit's defaults and LIMBTEST choices (those of grid.image_footprint, which
#: is not imported here: it loads the camera stage, a second at start-up)
SINC = LINC = 100
LIMB_TESTS = ("ellipsoid", "spiceinit")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "footprintinit",
        help="compute the image footprint as ISIS footprintinit does and write it into "
        "the cube (Polygon blob)",
        description=__doc__ + "\nThe image outline is walked through the camera every "
        "SINC samples and LINC lines, split at the 0/360 meridian into a MULTIPOLYGON "
        "(positive east longitudes, planetocentric latitudes) and written into the cube as "
        "Object = Polygon, Name = Footprint (a new file renamed over the cube; on any "
        "error the cube is left as it was).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("input", metavar="FROM", help="level-1 spiceinit'd ISIS cube (from=)")
    p.add_argument("--sinc", type=int, default=SINC, metavar="N",
                   help=f"samples between outline points (default {SINC})")
    p.add_argument("--linc", type=int, default=LINC, metavar="N",
                   help=f"lines between outline points (default {LINC})")
    p.add_argument("--increaseprecision", type=parse_bool, nargs="?", const=True,
                   default=False, metavar="YES|NO",
                   help="when the walk fails, retry with SINC and LINC times 2/3 (ISIS's "
                   "INCREASEPRECISION)")
    p.add_argument("--limbtest", choices=LIMB_TESTS, type=str.lower, default="ellipsoid",
                   help="an image with a corner off the body is walked on the ellipsoid "
                   "(default, as ISIS) or on the shape model (spiceinit)")
    p.add_argument("--shape-model", default="auto", metavar="auto|ellipsoid|DEM.cub",
                   help="the surface: auto (the cube's ShapeModel, as ISIS), ellipsoid, "
                   "or an ISIS DEM cube")
    p.add_argument("--state", metavar="FILE",
                   help="use this CSM model state instead of the cube's camera")
    p.add_argument("--isd", metavar="ISD.json", help="use this ISD instead of building one")
    p.add_argument("--kernel", action="append", default=[], metavar="FILE",
                   help="NAIF kernel for the ISD (repeatable), as for csm2map")
    add_isd_backend(p)
    p.add_argument("-n", "--dry-run", action="store_true",
                   help="compute and print the WKT, write nothing")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(run=run)


def rewrite(argv: list[str]) -> tuple[list[str], bool]:
    """ISIS ``key=value`` -> flags (``from=`` is the cube)."""
    new, seen = isis_style_to_flags(argv, ISIS_KEYS, positional=("from",))
    return new, "from" in seen


def run(args: argparse.Namespace) -> int:
    from ..cube.tables import footprint_wkt
    from ..job.footprintinit import footprintinit
    from ..job.params import Cam2MapParameters

    params = Cam2MapParameters.from_options(args.input, isd=args.isd, state=args.state,
                                            kernels=args.kernel, isd_backend=args.isd_backend,
                                            shape_model=args.shape_model)
    with compile_notice(args.quiet):
        report = footprintinit(params, sinc=args.sinc, linc=args.linc,
                               increase_precision=args.increaseprecision,
                               limb_test=args.limbtest, write=not args.dry_run)
    if args.dry_run:
        print(footprint_wkt(report.polygon).decode("ascii"))
    elif not args.quiet:
        print(report.summary(), file=sys.stderr)
    return 0
