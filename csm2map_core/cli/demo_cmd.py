"""``isistools demo``: csm2map on the embedded demo cube (the README's first command)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="run csm2map on the embedded demo cube (a synthetic spiceinit'd frame camera)",
        description="Project the embedded demo cube (made by csm2map: a synthetic frame "
        "camera over Mars with SPICE tables, NaifKeywords and a footprint) the way cam2map "
        "would, write a GeoTIFF and an ISIS cube, and print what was done.",
    )
    p.add_argument("--output-dir", default="csm2map-demo", metavar="DIR",
                   help="where to write the products (default ./csm2map-demo)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run, one_shot=True)


def run(args: argparse.Namespace) -> int:
    from ..demo import demo_cube
    from ..job.params import Cam2MapParameters
    from ..job.pipeline import run_csm2map
    from .progress import compile_notice, progress_reporter

    cube = demo_cube()
    out = Path(args.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    for name in ("demo.tif", "demo.cub"):
        params = Cam2MapParameters(input=cube, output=out / name, isis_style=True)
        with compile_notice(args.quiet), progress_reporter(quiet=args.quiet) as progress:
            report = run_csm2map(params, progress=progress)
        print(report.summary(), file=sys.stderr)
    print(f"demo input {cube}; products in {out}/ (open them in QGIS or qview, or run "
          f"'isistools csm2map-view' to see them against the exact projection)")
    return 0
