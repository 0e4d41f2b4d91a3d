"""``isistools isd CUBE``: the usgscsm ISD JSON that csm2map builds from a cube."""

from __future__ import annotations

import argparse
import json
import sys

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "isd",
        help="build the usgscsm ISD (JSON) of a spiceinit'd cube or label, without ale",
        description="Build the usgscsm Image Support Data of an ISIS cube or label-only "
        "file from its attached SPICE tables and NaifKeywords, or from NAIF kernels (given "
        "with --kernel, or named by its Kernels group and found under $ISISDATA), and "
        "print it or write it to a file.",
    )
    p.add_argument("cube", help="ISIS cube or label (spiceinit'd, or with --kernel)")
    p.add_argument("-o", "--output", metavar="FILE", help="write the JSON here (default stdout)")
    p.add_argument("--kernel", action="append", default=[], metavar="FILE",
                   help="NAIF kernel (repeatable, furnished in order): binary kernels or a "
                   "meta-kernel build the ISD from kernels; text kernels alone replace the "
                   "label's for the cube's tables")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..isd.builder import isd_from_cube, save_isd

    isd = isd_from_cube(args.cube, kernels=args.kernel or None)
    if args.output:
        save_isd(isd, args.output)
    else:
        json.dump(isd, sys.stdout, indent=2)
        print()
    return 0
