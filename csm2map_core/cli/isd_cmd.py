"""``isistools isd CUBE``: the usgscsm ISD JSON that csm2map builds from a cube."""

from __future__ import annotations

import argparse
import json
import sys

from ..errors import OptionError

__all__ = ["register", "table_files", "add_isd_backend"]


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
    p.add_argument("--table", action="append", default=[], metavar="NAME=FILE",
                   help="read SPICE table NAME (InstrumentPointing, InstrumentPosition, "
                   "BodyRotation, SunPosition) from an ISIS table file (repeatable); a "
                   "label-only file finds <stem>_<NAME>.tbl beside it by itself")
    p.add_argument("--band", type=int, metavar="K",
                   help="the ISD of cube band K (1-based): THEMIS IR and VIS, LRO WAC and MARCI "
                   "change timing, focal plane or distortion with the band, as ISIS's "
                   "SetBand does (default: band 1)")
    p.add_argument("--state-out", metavar="FILE",
                   help="also write the usgscsm model state of the ISD (usgscsm's text "
                   "format: what usgscsm, ISIS csminit and ASP load)")
    add_isd_backend(p)
    p.set_defaults(run=run, one_shot=True)


def add_isd_backend(p: argparse._ActionsContainer) -> None:
    """The ``--isd-backend`` option (isd and csm2map)."""
    p.add_argument("--isd-backend", choices=["native", "ale"], default="native",
                   help="who builds the ISD: our drivers (default), or ale where it is "
                   "installed (conda-forge), for instruments we do not cover")


def table_files(specs: list[str]) -> dict[str, str]:
    """``--table NAME=FILE`` options as {NAME: FILE}."""
    out: dict[str, str] = {}
    for spec in specs:
        name, sep, path = spec.partition("=")
        if not sep or not name.strip() or not path.strip():
            raise OptionError(f"--table {spec!r}: expected NAME=FILE, e.g. "
                              "InstrumentPointing=N1702360370_1_InstrumentPointing.tbl")
        out[name.strip()] = path.strip()
    return out


def run(args: argparse.Namespace) -> int:
    from ..isd.builder import isd_from_cube, save_isd

    isd = isd_from_cube(args.cube, kernels=args.kernel or None,
                        tables=table_files(args.table) or None, backend=args.isd_backend,
                        band=args.band)
    state = None
    if args.state_out:
        from ..camera.state import state_from_isd

        state = state_from_isd(isd, str(args.cube))  # before any output: it may fail
    if args.output:
        save_isd(isd, args.output)
    elif not args.state_out:
        json.dump(isd, sys.stdout, indent=2)
        print()
    if state is not None:
        from ..camera.state import write_state

        write_state(state, args.state_out)
    return 0
