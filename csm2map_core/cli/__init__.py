"""The ``isistools`` command line: one module per subcommand, each a thin layer.

In: argv (GNU flags, and ISIS-style ``key=value``). Out: one library call, its printout
and the exit status.

Every subcommand parses its arguments (GNU flags, and ISIS-style ``key=value`` where
the subcommand takes ISIS parameters), calls one library function and prints. Library
errors (:class:`~csm2map_core.errors.Csm2MapError`) become a one-line message on
stderr and exit status 1; wrong options exit with status 2.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import logging
import os
import sys
from collections.abc import Sequence
from types import ModuleType
from typing import NoReturn

# No subcommand does large linear algebra, and each OpenBLAS loaded (numpy's, scipy's
# through numba) would start a thread pool that spins at start-up: 3 % of a CTX job's
# CPU samples. Set before the subcommands below import numpy.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from .._version import __version__
from ..errors import Csm2MapError
from .ending import exit_now
from .forkserver import forward

__all__ = ["main", "run", "build_parser"]

#: The subcommand modules, in ``--help``'s order. They are imported when argv is parsed,
#: not with this package: a command sent to a forkserver (:mod:`.forkserver`) must reach
#: it before numpy is imported.
SUBCOMMANDS = ("cube_info", "isd_cmd", "csminit_cmd", "csm2map_cmd", "batch_cmd",
               "compare_cmd", "view_cmd", "footprintinit_cmd", "demo_cmd", "warmup_cmd",
               "forkserver_cmd")
#: Subcommands that take ISIS-style key=value parameters rewrite argv before argparse.
REWRITERS = {"csm2map": "csm2map_cmd", "csm2map-batch": "batch_cmd",
             "csm2map-view": "view_cmd", "footprintinit": "footprintinit_cmd"}


def _module(name: str) -> ModuleType:
    return importlib.import_module(f"{__name__}.{name}")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with one subparser per subcommand module."""
    from .options import OneLineParser

    parser = OneLineParser(
        prog="isistools",
        description="Map-project ISIS cubes through the Community Sensor Model "
        "(a drop-in for ISIS cam2map), compare with ISIS products, and view the differences.",
    )
    parser.add_argument("--version", action=_VersionAction, nargs=0,
                        help="show the versions of csm2map, numpy, PROJ and GDAL")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="log more (-vv: debug)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    for name in SUBCOMMANDS:
        _module(name).register(sub)
    return parser


class _VersionAction(argparse.Action):
    """``--version``: the versions are looked up only when asked (importing pyproj and
    rasterio to build the text would slow every other command)."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        print(_versions())
        parser.exit()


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
    batch = None
    if argv and argv[0] == "csm2map":  # ISIS's -batchlist: a batch, line by line
        from .isis_batch import batch_argv

        try:
            batch = batch_argv(argv[1:])
        except Csm2MapError as exc:
            print(f"isistools csm2map: error: {exc}", file=sys.stderr)
            return 2
        argv = argv if batch is None else ["csm2map-batch", *batch]
    if argv and argv[0] in REWRITERS:
        rest, isis_style = _module(REWRITERS[argv[0]]).rewrite(argv[1:])
        argv = [argv[0], *rest]
    parser = build_parser()
    args = parser.parse_args(argv)
    args.isis_style = isis_style
    if batch is not None:
        args.command = "csm2map"  # what the user typed, in messages
    if args.command is None:
        parser.print_help()
        return 2
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    # A command that does one thing and exits (not the viewer's server, not a batch
    # client) makes little cyclic garbage: without collections a warm Galileo job spent
    # 0.1 s less CPU and a cold one (compiling) 1 s less, for 25 MB (measured).
    pause_gc = getattr(args, "one_shot", False) and gc.isenabled()
    if pause_gc:
        gc.disable()
    try:
        return int(args.run(args) or 0)
    except Csm2MapError as exc:
        print(f"isistools {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"isistools {args.command}: interrupted", file=sys.stderr)
        return 130
    finally:
        if pause_gc:
            gc.enable()


def run(argv: Sequence[str] | None = None) -> NoReturn:
    """The ``isistools`` program: :func:`main` (or a running forkserver's child, see
    :mod:`.forkserver`), then exit without interpreter teardown.

    Tearing down numba's, LLVM's and GDAL's state took 0.4 s after a CTX-sized csm2map
    job (measured), longer than some jobs. By the time ``main`` returns every product
    is committed and closed, so the streams and logging are flushed and the process
    ends at once. Exceptions that escape ``main`` take the normal exit path.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    code = forward(argv)
    if code is None:
        # Start-up allocates about a million objects that live to the end (numba's typing
        # registries, modules); full collections over them cost 0.1-0.2 s (measured).
        gc.set_threshold(10_000, 50, 50)
        code = main(argv)
    exit_now(code)
