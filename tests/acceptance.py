"""Acceptance of our kernel-route ISDs against ale's expected ISDs (issue 10).

For each case: our ISD from the label and the kernels of ``kernels.txt``; the grid metric
of :mod:`instrument_cases` raw (ale's expected ISD as it is) and after the documented
ISIS corrections (:mod:`isis_corrections`), the second held to :data:`TOLERANCE_PX`.
Cases whose reference is unusable are reported, not counted; cases whose sensor model
we lack are built and wait for it; held-back cases (``"expected": null``) are built and
checked for self-consistency only (the lead's checker holds them against the hidden
answers).

``python tests/acceptance.py`` prints the per-case table (markdown) for the README.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any
from unittest import mock

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from instrument_cases import (
    Difference,
    case_names,
    grid_difference,
    load_case,
    self_consistency,
)
from isis_corrections import corrected

TOLERANCE_PX = 0.05

#: Cases whose expected ISD cannot judge ours (MANIFEST and case notes): the reason.
UNUSABLE = {
    "H0010_0023_SR2": "stale times in ale's expected ISD (positions of ET 127015442.0, "
                      "times of 127015396.6; MANIFEST)",
    "U02_071865_1322_MA_00N193W": "a CK is missing from ale's test data (MANIFEST)",
    "ab102401": "the only CK is missing from ale's test data (MANIFEST)",
    "CAS-MCO-2016-11-26T22.32.14.582-RED-01000-B1": "ale marks its test xfail; summing 0",
    "20190303T100344S990_map_iofL2pan_V001": "ale marks its test xfail",
    "V46475015EDR": "ale never runs its test (decorated @pytest.fixture); its ISD has 3648 "
                    "lines, the test label 400 (framelets of 21 lines by ISIS's formula)",
    "I74199019RDR": "ale never runs its test (decorated @pytest.fixture)",
}

#: Cases whose ISD needs a sensor model or distortion we do not have yet.
WAITING = {
}


@dataclass
class Result:
    """One case's outcome (figures in pixels)."""

    case: str
    route: str
    status: str  # pass | fail | reported | waiting | held | no driver | error
    reason: str = ""
    raw: Difference | None = None
    fixed: Difference | None = None
    corrections: tuple[str, ...] = ()
    seconds: float = math.nan
    self_px: float = math.nan


#: ale's tests patch its table reader for label-only files; the patch holds the table.
_PATCHED_TABLES = {"ale.drivers.mex_drivers.parse_table": "LineScanTimes"}


@contextmanager
def case_tables(case: Any) -> Iterator[None]:
    """Serve the tables a case's ale test patches in (case.json ``ale_props.patched``:
    data, e.g. HRSC's LineScanTimes, which its label-only file points past its end)."""
    from csm2map_core.cube.reader import Cube
    from csm2map_core.cube.tables import Table

    patched = (case.meta.get("ale_props") or {}).get("patched") or {}
    tables = {}
    for target, table_name in _PATCHED_TABLES.items():
        if target in patched:
            columns = patched[target]["return_value"]
            fields = {k: np.asarray(v) for k, v in columns.items()}
            tables[table_name] = Table(table_name, {}, len(next(iter(fields.values()))),
                                       fields)
    if not tables:
        yield
        return
    original = Cube.table

    def table(self: Any, table_name: str) -> Any:
        return tables[table_name] if table_name in tables else original(self, table_name)

    with mock.patch.object(Cube, "table", table):
        yield


@cache
def our_isd(name: str) -> tuple[dict[str, Any] | None, str, float]:
    """(our ISD or None, the error if it could not be built, seconds)."""
    from csm2map_core.errors import Csm2MapError
    from csm2map_core.isd import isd_from_cube

    case = load_case(name)
    start = time.perf_counter()
    try:
        with case_tables(case):
            isd = isd_from_cube(case.label, kernels=case.kernels)
    except Csm2MapError as exc:
        return None, f"{type(exc).__name__}: {exc}", time.perf_counter() - start
    return isd, "", time.perf_counter() - start


def _compare(expected: dict[str, Any], ours: dict[str, Any]) -> Difference | str:
    from csm2map_core.errors import Csm2MapError

    try:
        return grid_difference(expected, ours)
    except Csm2MapError as exc:
        return f"{type(exc).__name__}: {exc}"


@cache
def evaluate(name: str) -> Result:
    """Build and judge one case (see module docstring)."""
    case = load_case(name)
    ours, error, seconds = our_isd(name)
    if ours is None:
        status = "no driver" if "UnsupportedInstrument" in error else "error"
        if name in UNUSABLE:  # e.g. the missing CK stops the build itself
            status, error = "reported", f"{UNUSABLE[name]}; {error}"
        return Result(name, "kernels", status, error, seconds=seconds)
    result = Result(name, "kernels", "pass", seconds=seconds)
    if case.held_back:
        result.status, result.self_px = "held", self_consistency(ours)
        return result
    expected = case.expected()
    raw = _compare(expected, ours)
    fixed_isd, fixes = corrected(name, expected, ours)
    fixed = _compare(fixed_isd, ours) if fixes else raw
    result.corrections = tuple(f.what for f in fixes)
    result.raw = raw if isinstance(raw, Difference) else None
    result.fixed = fixed if isinstance(fixed, Difference) else None
    if name in UNUSABLE:
        result.status, result.reason = "reported", UNUSABLE[name]
    elif name in WAITING:
        result.status, result.reason = "waiting", WAITING[name]
    elif result.fixed is None:
        result.status, result.reason = "error", str(fixed)
    elif result.fixed.worst() > TOLERANCE_PX:
        result.status = "fail"
    return result


def _px(d: Difference | None) -> str:
    if d is None:
        return "-"
    if d.failed_back:
        return f"{d.failed_back} pts lost"
    value = d.worst()
    text = f"{value:.2g}" if value >= 0.01 else f"{value:.0e}"
    return text + ("" if d.on_body >= 20 else f" (look, {d.on_body} on body)")


def main() -> None:
    print("| case | route | max px raw | max px after ISIS corrections | status |")
    print("|---|---|---|---|---|")
    for name in case_names():
        r = evaluate(name)
        note = f": {r.reason}" if r.reason and r.status != "pass" else ""
        if r.status == "held":
            note = f" (self-consistency {r.self_px:.0e} px)"
        fixed = _px(r.fixed) if r.corrections else "(no correction)"
        print(f"| {name} | {r.route} | {_px(r.raw)} | {fixed} | {r.status}{note[:160]} |")


if __name__ == "__main__":
    main()
