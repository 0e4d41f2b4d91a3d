"""``isistools csm2map``: cam2map through the Community Sensor Model.

Two ways to call it, both complete:

* ISIS style, exactly like cam2map: ``isistools csm2map from=IN.cub to=OUT.tif
  map=sinusoidal.map pixres=camera defaultrange=minimize interp=cubicconvolution``;
  cam2map's defaults apply (ISIS's sinusoidal template, PIXRES=CAMERA,
  DEFAULTRANGE=MINIMIZE, INTERP=CUBICCONVOLUTION).
* GNU style: ``isistools csm2map IN.cub OUT.tif [--map FILE] [-r M_PER_PX] ...``; with
  no map file the output is an equirectangular projection of the cube's own target
  centred on the image (``--projection`` picks another), at the camera's resolution.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from ..errors import OutputError
from ..job.params import INTERP_ALIASES, Cam2MapParameters
from .isd_cmd import add_isd_backend
from .options import isis_style_to_flags, parse_bool
from .progress import compile_notice, progress_reporter

__all__ = ["register", "add_arguments", "add_parameters", "rewrite"]

ISIS_KEYS = (
    "map", "matchmap", "pixres", "resolution", "defaultrange", "minlat", "maxlat", "minlon",
    "maxlon", "trim", "occlusion", "lonseam", "interp",
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "csm2map",
        help="map-project a spiceinit'd cube (drop-in for ISIS cam2map)",
        description=__doc__ + "\nISIS's batch options work as in cam2map: "
        "-batchlist=FILE ($1, $2 ... are its columns), -errlist=FILE, -onerror=abort|continue "
        "(run on dask.distributed; see 'isistools csm2map-batch --help' for its options).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_arguments(p)
    p.add_argument("--list-templates", action=_ListTemplates, nargs=0,
                   help="list the ISIS map templates csm2map ships (MAP=NAME.map or "
                   "--projection NAME), their projections and the keywords they need")
    p.add_argument("--report", metavar="FILE",
                   help="also write the job's report as JSON: wall time per stage, CPU "
                   "seconds per stage and thread (start-up, setup, camera, warp, decode, "
                   "resample, write, compress), idle time")
    p.set_defaults(run=run, one_shot=True)


class _ListTemplates(argparse.Action):
    """``--list-templates``: print them and stop (FROM and TO are not needed)."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        from ..projection.map_templates import list_templates

        print(f"{'template':<34} {'ProjectionName':<38} {'needs (ISIS has no default)':<47} "
              "ISIS fills in")
        for info in list_templates():
            print(info.line())
        parser.exit()


def add_arguments(p: argparse.ArgumentParser) -> None:
    """FROM, TO and every csm2map parameter, on ``p``."""
    p.add_argument("input", metavar="FROM", help="spiceinit'd ISIS cube (from=)")
    p.add_argument("output", metavar="TO", help="output file, .tif or .cub (to=)")
    add_parameters(p)
    p.add_argument("--dry-run", action="store_true", help="print the output grid, write nothing")


def add_parameters(p: argparse.ArgumentParser, *, output: bool = True) -> None:
    """csm2map's parameters (all but FROM and TO) and ``--quiet``, on ``p``; without
    ``output`` (the viewer), none of those about the output file."""
    g = p.add_argument_group("cam2map parameters (also as key=value)")
    g.add_argument("--map", metavar="FILE",
                   help="map file (.map PVL) or a map-projected cube whose Mapping group to use")
    g.add_argument("--matchmap", type=parse_bool, default=False, metavar="YES|NO",
                   help="copy the grid of the map-projected cube given as --map exactly")
    g.add_argument("--pixres", choices=["camera", "map", "mpp", "ppd"], type=str.lower,
                   help="where the resolution comes from (default camera; mpp when -r is given)")
    g.add_argument("-r", "--resolution", type=float, metavar="VALUE",
                   help="resolution: metres/pixel (PIXRES=MPP) or pixels/degree (PIXRES=PPD)")
    g.add_argument("--defaultrange", choices=["minimize", "camera", "map"], type=str.lower,
                   default="minimize", help="ground range source (default minimize)")
    for key in ("minlat", "maxlat", "minlon", "maxlon"):
        g.add_argument(f"--{key}", type=float, metavar="DEG",
                       help=f"{key} in the map's own conventions")
    g.add_argument("--trim", type=parse_bool, default=False, metavar="YES|NO",
                   help="null output pixels outside the lat/lon range")
    g.add_argument("--occlusion", type=parse_bool, default=False, metavar="YES|NO",
                   help="reject ground points hidden from the camera")
    g.add_argument("--lonseam", choices=["auto", "error", "continue"], type=str.lower,
                   default="auto", help="what to do when the image crosses the longitude seam")
    g.add_argument("-i", "--interp", type=str.lower, default="bicubic",
                   choices=sorted(INTERP_ALIASES),
                   help="nearest | bilinear | bicubic (= ISIS cubic convolution, default)")
    c = p.add_argument_group("csm2map options")
    c.add_argument("--projection", metavar="NAME",
                   help="ISIS projection used when there is no map file (default "
                   "Equirectangular)")
    c.add_argument("-s", "--step", type=int, default=16, metavar="N",
                   help="coarse-grid spacing in output pixels, a power of two up to 128 "
                   "(default 16)")
    c.add_argument("--dense", action="store_true", help="evaluate the camera at every output pixel")
    if output:
        c.add_argument("--validate", action="store_true",
                       help="report the coarse-grid error against the exact model on a sample")
    c.add_argument("--clip-to-footprint", action="store_true",
                   help="also null pixels outside the image footprint: the cube's Polygon "
                   "blob, or computed as footprintinit does when it has none")
    c.add_argument("--shape-model", default="auto", metavar="auto|ellipsoid|PATH",
                   help="auto (the label's ShapeModel via $ISISDATA), ellipsoid, or a DEM cube")
    c.add_argument("--warp", choices=["exact", "isis"], default="exact",
                   help="exact per-pixel geometry, or ISIS's ProcessRubberSheet approximations")
    c.add_argument("--warp-tile", type=int, metavar="N",
                   help="with --warp isis: the start tile size (128 reproduces ISIS 3.1)")
    c.add_argument("--isd", metavar="FILE", help="use this ISD JSON instead of the cube's SPICE")
    c.add_argument("--state", metavar="FILE",
                   help="use this CSM model state (usgscsm text or msgpack, ASP's "
                   ".adjusted_state.json) instead of the cube's camera (csm2map-batch: a "
                   "pattern with {stem}, {name}, {parent}, {index}, one state per cube)")
    add_isd_backend(c)
    c.add_argument("--kernel", action="append", default=[], metavar="FILE",
                   help="NAIF kernel (repeatable, furnished in order): binary kernels or a "
                   "meta-kernel build the ISD from kernels; text kernels alone replace the "
                   "label's for the cube's tables")
    if output:
        c.add_argument("--format", choices=["gtiff", "cog", "isis"], type=str.lower,
                       help="output format (default from the extension: .cub -> isis, "
                       "else gtiff)")
        c.add_argument("--compress", choices=["zstd", "deflate", "lzw", "none"],
                       default="zstd", type=str.lower, help="GeoTIFF compression (default "
                       "zstd: fast, no predictor; deflate for readers without ZSTD)")
    c.add_argument("--jobs", type=int, metavar="N",
                   help="worker threads, each projecting one block at a time (default: all cores)")
    c.add_argument("-q", "--quiet", action="store_true",
                   help="no progress bar, no summary" if output else "no notices on the console")


def rewrite(argv: list[str]) -> tuple[list[str], bool]:
    """ISIS ``key=value`` -> flags; returns the argv and whether it was an ISIS-style call."""
    new, seen = isis_style_to_flags(argv, ISIS_KEYS, positional=("from", "to"))
    return new, bool(seen & {"from", "to"})


def run(args: argparse.Namespace) -> int:
    from ..job.pipeline import dry_run, run_csm2map

    startup = startup_cost()
    params = Cam2MapParameters.from_namespace(args)
    note = params.map_default()
    if note and not args.quiet:
        print(f"isistools csm2map: {note}", file=sys.stderr)
    if args.dry_run:
        print(dry_run(params))
        return 0
    with compile_notice(args.quiet), progress_reporter(quiet=args.quiet) as progress:
        report = run_csm2map(params, progress=progress)
    if not args.quiet:
        print(report.summary(), file=sys.stderr)
    if args.report:
        write_report(args.report, report, startup)
    return 0


def startup_cost() -> dict[str, float | None]:
    """CPU and wall seconds of this process so far (interpreter and imports)."""
    from ..timing import process_age

    return {"cpu_s": time.process_time(), "wall_s": process_age()}


def write_report(path: str, report, startup: dict[str, float | None]) -> None:
    """``--report``: the job's report with the process's start-up, as JSON."""
    data = report.as_dict()
    data["startup"] = {k: None if v is None else round(v, 4) for k, v in startup.items()}
    data["cpu_s"] = {"startup": data["startup"]["cpu_s"], **data["cpu_s"]}
    try:
        Path(path).write_text(json.dumps(data, indent=1) + "\n")
    except OSError as exc:
        raise OutputError(f"--report {path}: cannot write ({exc.strerror or exc})") from None
