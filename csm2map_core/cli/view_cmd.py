"""``isistools csm2map-view [IN.cub]``: the visual QA viewer (a Panel app).

The server listens on 127.0.0.1 unless ``--address`` opens it to other machines (with a
warning), and the page opens no file but those the command line names: the inputs,
and the DEMs of ``--shape-model``, ``--dem`` and ``--dem-dir``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import CubeError, OptionError
from .csm2map_cmd import ISIS_KEYS, add_parameters
from .options import isis_style_to_flags

__all__ = ["register", "rewrite", "check_paths", "LOOPBACK"]

#: Addresses that only this machine reaches.
LOOPBACK = ("127.0.0.1", "localhost", "::1")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "csm2map-view",
        help="open the viewer: csm2map vs ISIS, difference, mask, raw cube, live settings",
        description="Serve the csm2map viewer on this machine (127.0.0.1) and open it in the "
        "browser. With no cube, an embedded demo opens. Takes csm2map's parameters (map=, "
        "pixres=, --kernel, --isd, --shape-model, --warp, ...), which the page then lets "
        "you change. A wrong path is an error before anything is served.",
    )
    p.add_argument("input", metavar="IN.cub", nargs="?",
                   help="spiceinit'd cube (none: the embedded demo)")
    p.add_argument("--isis", metavar="ISIS.cub",
                   help="the ISIS cam2map product to compare with (its grid is used when no "
                   "map= is given)")
    v = p.add_argument_group("viewer options")
    v.add_argument("--port", type=int, default=0, help="port to listen on (default: a free one)")
    v.add_argument("--no-browser", action="store_true", help="do not open a browser")
    v.add_argument("--address", default="127.0.0.1", metavar="ADDR",
                   help="address to listen on (default 127.0.0.1: this machine only); "
                   "another one (0.0.0.0, ::, a network address) serves the viewer and the "
                   "allowed DEMs to whoever reaches it")
    v.add_argument("--allow-websocket-origin", action="append", default=[],
                   metavar="HOST[:PORT]",
                   help="another host name the browser may use to reach the server "
                   "(repeatable), e.g. for an SSH tunnel or a reverse proxy")
    v.add_argument("--dem", action="append", default=[], metavar="DEM.cub",
                   help="a DEM the page may offer as shape model (repeatable)")
    v.add_argument("--dem-dir", metavar="DIR",
                   help="a folder whose DEM cubes (*.cub) the page may offer as shape model")
    add_parameters(p, output=False)
    p.set_defaults(run=run)


def rewrite(argv: list[str]) -> tuple[list[str], bool]:
    """ISIS ``key=value`` -> flags (``from=`` is the cube)."""
    new, seen = isis_style_to_flags(argv, ISIS_KEYS + ("isis",), positional=("from",))
    return new, "from" in seen


def check_paths(args: argparse.Namespace) -> None:
    """Every file the command line names exists (a one-line error otherwise), before
    anything is loaded or served."""
    from ..projection.mapfile import find_map_file

    files = [(args.input, "give a spiceinit'd cube (IN.cub)"),
             (args.isis, "give the ISIS cam2map product (--isis ISIS.cub)"),
             (args.isd, "give an ISD JSON file (--isd)"),
             (args.state, "give a CSM model state file (--state)")]
    files += [(k, "give the NAIF kernels that exist (--kernel)") for k in args.kernel]
    files += [(d, "give DEM cubes that exist (--dem)") for d in args.dem]
    if args.shape_model.lower() not in ("auto", "ellipsoid"):
        files.append((args.shape_model, "give an ISIS DEM cube, auto or ellipsoid "
                                        "(--shape-model)"))
    for path, what in files:
        if path is not None and not Path(path).is_file():
            raise CubeError(f"{path}: file not found; {what}")
    if args.map is not None and not find_map_file(args.map).is_file():
        raise CubeError(f"{args.map}: map file not found; give a map file or a map-projected "
                        "cube (map=), or leave it out")
    if args.dem_dir is not None and not Path(args.dem_dir).is_dir():
        raise OptionError(f"--dem-dir {args.dem_dir}: not a folder; give the folder that "
                          "holds the DEM cubes")


def run(args: argparse.Namespace) -> int:
    from viewer.paths import AllowedFiles
    from viewer.serve import serve_viewer

    from ..job.params import Cam2MapParameters
    from .progress import compile_notice

    check_paths(args)
    params = Cam2MapParameters.from_namespace(args) if args.input else None
    dems = AllowedFiles.for_dems(args.dem, args.dem_dir, args.shape_model)
    if args.address not in LOOPBACK or args.allow_websocket_origin:
        print(f"isistools csm2map-view: warning: serving on {args.address}"
              + (f", for the origins {', '.join(args.allow_websocket_origin)}"
                 if args.allow_websocket_origin else "")
              + ": whoever reaches this machine's port can open the viewer, its inputs "
              "and the DEMs allowed here", file=sys.stderr)
    with compile_notice(args.quiet, always=True):
        serve_viewer(params, isis=args.isis, port=args.port, open_browser=not args.no_browser,
                     address=args.address, origins=args.allow_websocket_origin, dems=dems)
    return 0
