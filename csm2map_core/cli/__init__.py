"""The ``isistools`` command line: one module per subcommand, each a thin layer.

Every subcommand parses its arguments (GNU flags, and ISIS-style ``key=value`` where
the subcommand takes ISIS parameters), calls one library function and prints. Library
errors (:class:`~csm2map_core.errors.Csm2MapError`) become a one-line message on
stderr and exit status 1; wrong options exit with status 2.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence

from .. import __version__
from ..errors import Csm2MapError
from . import compare_cmd, csm2map_cmd, cube_info, demo_cmd, isd_cmd, view_cmd
from .options import OneLineParser

__all__ = ["main"]

SUBCOMMANDS = (cube_info, isd_cmd, csm2map_cmd, compare_cmd, view_cmd, demo_cmd)
# Subcommands that take ISIS-style key=value parameters rewrite argv before argparse.
REWRITERS = {"csm2map": csm2map_cmd.rewrite, "csm2map-view": view_cmd.rewrite}


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with one subparser per subcommand module."""
    parser = OneLineParser(
        prog="isistools",
        description="Map-project ISIS cubes through the Community Sensor Model "
        "(a drop-in for ISIS cam2map), compare with ISIS products, and view the differences.",
    )
    parser.add_argument("--version", action="version", version=_versions())
    parser.add_argument("-v", "--verbose", action="count", default=0, help="log more (-vv: debug)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    for module in SUBCOMMANDS:
        module.register(sub)
    return parser


def _versions() -> str:
    import numpy
    import pyproj
    import rasterio

    return (
        f"isistools (csm2map) {__version__}; numpy {numpy.__version__}, "
        f"pyproj {pyproj.__version__} (PROJ {pyproj.proj_version_str}), "
        f"rasterio {rasterio.__version__} (GDAL {rasterio.__gdal_version__})"
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``isistools``; return the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    isis_style = False
    if argv and argv[0] in REWRITERS:
        rest, isis_style = REWRITERS[argv[0]](argv[1:])
        argv = [argv[0], *rest]
    parser = build_parser()
    args = parser.parse_args(argv)
    args.isis_style = isis_style
    if args.command is None:
        parser.print_help()
        return 2
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.run(args) or 0)
    except Csm2MapError as exc:
        print(f"isistools {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"isistools {args.command}: interrupted", file=sys.stderr)
        return 130
