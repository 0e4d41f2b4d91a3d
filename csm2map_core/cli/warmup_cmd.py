"""``isistools warmup``: compile every numba kernel once, ahead of the first job."""

from __future__ import annotations

import argparse
import sys

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "warmup",
        help="compile every kernel once, so that the first real job does not (a few seconds)",
        description="Run the engine once on the embedded demo cube and on a line scanner "
        "made from it, and decode a small cube of every pixel type, so that numba compiles "
        "every kernel and keeps it in its cache (NUMBA_CACHE_DIR, or __pycache__ beside "
        "the package). Useful in a container image, a CI runner or a dask worker's "
        "set-up; a second run only loads the cache.",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing")
    p.set_defaults(run=run, one_shot=True)


def run(args: argparse.Namespace) -> int:
    from ..warmup import warm_up
    from .progress import compile_notice

    with compile_notice(args.quiet):
        report = warm_up()
    if not args.quiet:
        print(report.summary(), file=sys.stderr)
    return 1 if report.missing else 0
