"""Acceptance of our kernel-route ISDs against ale's expected ISDs (issues 10, 22).

For each case: our ISD from the label and the kernels of ``kernels.txt``; the grid metric
of :mod:`instrument_cases` raw (ale's expected ISD as it is) and after the documented
ISIS corrections (:mod:`isis_corrections`), the second held to :data:`TOLERANCE_PX`.
Where a correction takes ephemeris blocks from our ISD, those blocks are checked against
ale's at ale's own sample times (:mod:`ephemeris_check`), held to :data:`EPHEMERIS_PX`
(pointing) and :data:`EPHEMERIS_M` (positions). Cases whose reference is unusable are
reported, not counted (tests/test_isd_instruments.py asserts what is known of each);
held-back cases (``"expected": null``) are built and checked for self-consistency only
(the lead's checker holds them against the hidden answers, with the corrections
registered for them).

``python tests/acceptance.py`` prints the per-case table (markdown) for the README, then
the corrections applied to each case.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ephemeris_check import EphemerisDifference, ephemeris_difference
from instrument_cases import (
    Difference,
    case_names,
    case_tables,
    grid_difference,
    load_case,
    self_consistency,
)
from isis_corrections import CORRECTIONS, corrected

TOLERANCE_PX = 0.05
#: Our pointing (IFOV pixels) and positions (m) at ale's sample times, where a correction
#: takes them from our ISD.
EPHEMERIS_PX = 1e-3
EPHEMERIS_M = 0.01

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

@dataclass
class Result:
    """One case's outcome (figures in pixels)."""

    case: str
    route: str
    status: str  # pass | fail | reported | held | no driver | error
    reason: str = ""
    raw: Difference | None = None
    fixed: Difference | None = None
    corrections: tuple[str, ...] = ()  # applied (or registered, for held-back cases)
    seconds: float = math.nan
    self_px: float = math.nan
    ephemeris: EphemerisDifference | None = None

    def ephemeris_ok(self) -> bool:
        """True when there is no ephemeris check or it meets its tolerances."""
        e = self.ephemeris
        if e is None:
            return True
        metres = [v for k, v in e.per_block.items() if k.endswith("position")]
        return (not e.pointing_px > EPHEMERIS_PX) and max(metres, default=0.0) <= EPHEMERIS_M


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
    registered = tuple(f.what for f in CORRECTIONS.get(name, []))
    result = Result(name, "kernels", "pass", seconds=seconds, corrections=registered)
    if ours is None:
        result.status = "no driver" if "UnsupportedInstrument" in error else "error"
        result.reason = error
        if name in UNUSABLE:  # e.g. the missing CK stops the build itself
            result.status, result.reason = "reported", f"{UNUSABLE[name]}; {error}"
        return result
    if case.held_back:
        result.status, result.self_px = "held", self_consistency(ours)
        return result
    expected = case.expected()
    raw = _compare(expected, ours)
    fixed_isd, compared, fixes = corrected(name, expected, ours)
    fixed = _compare(fixed_isd, compared) if fixes else raw
    replaced = tuple(sorted({block for fix in fixes for block in fix.replaces}))
    if replaced:
        result.ephemeris = ephemeris_difference(name, expected, replaced)
    result.raw = raw if isinstance(raw, Difference) else None
    result.fixed = fixed if isinstance(fixed, Difference) else None
    if name in UNUSABLE:
        result.status, result.reason = "reported", UNUSABLE[name]
    elif result.fixed is None:
        result.status, result.reason = "error", str(fixed)
    elif result.fixed.worst() > TOLERANCE_PX or not result.ephemeris_ok():
        result.status = "fail"
    return result


def _px(d: Difference | None) -> str:
    if d is None:
        return "-"
    if d.failed_back:
        return f"{d.failed_back} pts lost"
    value = d.worst()
    text = f"{value:.2g}" if value >= 0.01 else f"{value:.0e}"
    if d.unreachable:
        text += f" ({d.unreachable} pts outside the reference's own map)"
    return text + ("" if d.on_body >= 20 else f" (look, {d.on_body} on body)")


def main() -> None:
    names = case_names()
    print("| case | route | max px raw | max px after ISIS corrections | corrections | "
          "ephemeris at ale's times | status |")
    print("|---|---|---|---|---|---|---|")
    for name in names:
        r = evaluate(name)
        note = f": {r.reason}" if r.reason and r.status != "pass" else ""
        if r.status == "held":
            note = f" (self-consistency {r.self_px:.0e} px)"
        fixed = _px(r.fixed) if r.fixed is not None and r.corrections else "-"
        ephemeris = r.ephemeris.text() if r.ephemeris is not None else "-"
        print(f"| {name} | {r.route} | {_px(r.raw)} | {fixed} | {len(r.corrections)} | "
              f"{ephemeris} | {r.status}{note[:160]} |")
    print("\nCorrections (tests/isis_corrections.py; registered only, for held-back cases):")
    for name in names:
        r = evaluate(name)
        for i, what in enumerate(r.corrections, 1):
            print(f"- {name} [{i}]: {what}")


if __name__ == "__main__":
    main()
