"""``isistools csm2map-batch``: many cubes, one csm2map job each, on dask.distributed.

    isistools csm2map-batch CUBE_OR_GLOB ... [--list FILE] --out-dir DIR
        [--output-name '{stem}.tif'] [csm2map parameters, as for csm2map]
        [--scheduler ADDRESS] [--workers N] [--overwrite] [--report FILE]
        [--errlist FILE] [--on-error continue|abort] [-q]

Every csm2map parameter applies to every cube. With no ``--scheduler`` (nor
``DASK_SCHEDULER_ADDRESS``) a LocalCluster of process workers starts, one per core.
A product that is complete from an earlier run of the same job is skipped (``--overwrite``
makes it again), so an interrupted batch resumes. A cube that fails is recorded in the
JSON report (per cube: status, seconds, output, the one-line error) and the rest go on;
the exit status is 1 when any cube failed. ``isistools csm2map ... -batchlist=FILE``
(ISIS's batch options) runs here too.
"""

from __future__ import annotations

import argparse
import copy
import glob
import logging
import sys
from pathlib import Path
from typing import NoReturn

from ..errors import Csm2MapError, OptionError
from . import csm2map_cmd
from .options import isis_style_to_flags

__all__ = ["register", "rewrite"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "csm2map-batch",
        help="map-project many cubes on dask.distributed (resumable, with a JSON report)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("inputs", nargs="*", metavar="CUBE", help="cubes, or globs such as 'raw/*.cub'")
    b = p.add_argument_group("batch")
    b.add_argument("-l", "--list", action="append", default=[], metavar="FILE",
                   help="file naming one cube per line (# comments; repeatable)")
    b.add_argument("-o", "--out-dir", default=".", metavar="DIR",
                   help="folder of the products (created; default: the current folder)")
    b.add_argument("--output-name", default="{stem}.tif", metavar="PATTERN",
                   help="product name: {stem}, {name} and {parent} of the cube, {index} "
                   "(1, 2, ...); .cub writes ISIS cubes (default '{stem}.tif')")
    b.add_argument("--overwrite", action="store_true",
                   help="make every product again, even when complete from an earlier run")
    b.add_argument("--report", metavar="FILE",
                   help="JSON report (default OUT_DIR/csm2map-batch.json; with -batchlist: none)")
    b.add_argument("--errlist", metavar="FILE",
                   help="write the cubes that gave no product, one a line (a --list for a re-run)")
    b.add_argument("--on-error", choices=["continue", "abort"], default="continue",
                   help="go on after a failed cube (default), or stop the batch")
    e = p.add_argument_group("cluster (dask.distributed)")
    e.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on this cluster (default $DASK_SCHEDULER_ADDRESS; else a "
                   "LocalCluster of process workers)")
    e.add_argument("--workers", type=int, metavar="N",
                   help="LocalCluster size (default: one per core); with --scheduler, "
                   "wait until N workers are there")
    p.add_argument("--batchlist", help=argparse.SUPPRESS)
    p.add_argument("--template", action="append", default=[], help=argparse.SUPPRESS)
    csm2map_cmd.add_parameters(p)
    p.set_defaults(run=run)


def rewrite(argv: list[str]) -> tuple[list[str], bool]:
    """cam2map's ``key=value`` parameters -> flags (no FROM= / TO= here)."""
    new, _ = isis_style_to_flags(argv, csm2map_cmd.ISIS_KEYS)
    return new, False


class _LineParser(argparse.ArgumentParser):
    """csm2map's parser for one batchlist line: a wrong value fails that line only."""

    def error(self, message: str) -> NoReturn:
        raise OptionError(message)


def _line_items(args: argparse.Namespace) -> list:
    from ..job.batch import BatchItem
    from ..job.params import Cam2MapParameters
    from .isis_batch import read_batchlist, substitute

    parser = _LineParser(prog="isistools csm2map", add_help=False)
    csm2map_cmd.add_arguments(parser)
    items = []
    for columns in read_batchlist(args.batchlist):
        sep = "," if "" in columns else " "
        line = sep.join(columns)
        try:
            tokens = [substitute(t, columns) for t in args.template]
            rest, isis_style = csm2map_cmd.rewrite(tokens)
            namespace = parser.parse_args(rest)
            namespace.isis_style = isis_style
            params = Cam2MapParameters.from_namespace(namespace).resolved()
            items.append(BatchItem(params, line=line))
        except Csm2MapError as exc:
            items.append(BatchItem(None, line=line, error=str(exc), label=columns[0]))
    return items


def _cubes(args: argparse.Namespace) -> list[Path]:
    names: list[str] = []
    for pattern in args.inputs:
        if glob.has_magic(pattern):
            found = sorted(glob.glob(pattern))
            if not found:
                raise OptionError(f"{pattern!r} matched no file")
            names += found
        else:
            names.append(pattern)
    for listing in args.list:
        try:
            lines = Path(listing).read_text().splitlines()
        except OSError as exc:
            raise OptionError(f"{listing}: cannot read the list ({exc.strerror})") from None
        names += [s for s in (line.strip() for line in lines) if s and not s.startswith("#")]
    if not names:
        raise OptionError("no cube given: name cubes, globs or --list FILE")
    return [Path(n) for n in names]


def _cube_items(args: argparse.Namespace) -> list:
    from ..job.batch import BatchItem
    from ..job.params import Cam2MapParameters

    out_dir = Path(args.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    items = []
    for index, cube in enumerate(_cubes(args), start=1):
        names = {"stem": cube.stem, "name": cube.name, "parent": cube.parent.name,
                 "index": index}
        name = _pattern("--output-name", args.output_name, names)
        (out_dir / name).parent.mkdir(parents=True, exist_ok=True)  # '{parent}/{stem}.tif'
        namespace = copy.copy(args)
        namespace.input, namespace.output = str(cube), str(out_dir / name)
        if args.state:  # one state per cube: 'ba/run-{stem}.adjusted_state.json'
            namespace.state = _pattern("--state", args.state, names)
        params = Cam2MapParameters.from_namespace(namespace).resolved()
        items.append(BatchItem(params, line=str(cube)))
    return items


def _pattern(option: str, pattern: str, names: dict) -> str:
    try:
        return pattern.format(**names)
    except (KeyError, IndexError, ValueError) as exc:
        raise OptionError(f"{option} {pattern!r}: {exc}; use {{stem}}, {{name}}, {{parent}} "
                          "or {index}") from None


def run(args: argparse.Namespace) -> int:
    import distributed  # noqa: F401 - sets its loggers' levels when imported; ours follow

    from ..job.batch import batch_client, run_batch
    from .progress import progress_reporter

    # dask's own INFO lines (cluster start and stop) are noise unless asked for with -v.
    level = logging.ERROR if args.quiet else logging.WARNING
    logging.getLogger("distributed").setLevel(logging.INFO if args.verbose else level)
    isis_form = args.batchlist is not None
    items = _line_items(args) if isis_form else _cube_items(args)
    if args.errlist:
        Path(args.errlist).unlink(missing_ok=True)  # as ISIS does, before the batch
    report_path = args.report or (None if isis_form else Path(args.out_dir) / "csm2map-batch.json")
    command = "csm2map" if isis_form else "csm2map-batch"
    with batch_client(args.scheduler, args.workers, quiet=args.quiet) as client:
        if not args.quiet:
            workers = len(client.scheduler_info().get("workers", {}))
            address = client.scheduler.address if client.scheduler is not None else "?"
            print(f"isistools {command}: {len(items)} cube(s) on {address} "
                  f"({workers} worker(s)); dashboard {client.dashboard_link}", file=sys.stderr)
        with progress_reporter(quiet=args.quiet) as progress:
            report = run_batch(items, client, overwrite=args.overwrite,
                               abort_on_error=args.on_error == "abort", progress=progress)
    for result in report.results:
        if result.error:
            where = "" if result.input in result.error else f"{result.input}: "
            print(f"isistools {command}: error: {where}{result.error}", file=sys.stderr)
    if report_path:
        report.write_json(report_path)
    if args.errlist:
        report.write_errlist(args.errlist)
    if not args.quiet:
        where = f"; report {report_path}" if report_path else ""
        print(f"isistools {command}: {report.summary()}{where}", file=sys.stderr)
    if report.interrupted:
        return 130
    return 0 if report.ok else 1
