"""Acceptance of kernel-route ISDs, case by case (see tests/acceptance.py).

Every kernel case of ``$CSM2MAP_TEST_DATA/instruments``: our ISD from its ISIS label and
the kernels of ``kernels.txt``; 15 x 15 image points through ale's expected model to the
ground at height 0 and back through ours, at most 0.05 px once the documented ISIS
corrections (tests/isis_corrections.py) are applied; where a correction takes ephemeris
blocks from ours, our states at ale's own sample times (tests/ephemeris_check.py).
Held-back cases are built and must be self-consistent. Cases whose reference cannot
judge ours (acceptance.UNUSABLE) are held to what is known of them (:data:`KNOWN`).
"""

from __future__ import annotations

import pytest
from acceptance import EPHEMERIS_PX, TOLERANCE_PX, UNUSABLE, Result, evaluate
from conftest import need
from instrument_cases import Case, case_names, instruments_root, load_case

CASES = case_names()


def _missing_ck(r: Result, case: Case, errors: tuple[str, ...]) -> None:
    """The CK is absent from the test data, so our ISD cannot be built (no pointing)."""
    assert r.raw is None and r.fixed is None
    assert case.meta.get("incomplete") and any(
        k["binary_name"].endswith(".bc") for k in case.meta["missing_kernels"])
    assert any(f"; {e}:" in r.reason for e in errors), r.reason


def _stale_times(r: Result, case: Case) -> None:
    """ale's SRC ISD carries the states of ET 127015442.0 under the time 127015396.6
    (MANIFEST); once its origin is corrected it agrees with ours all the same."""
    assert r.fixed is not None and r.fixed.worst() <= TOLERANCE_PX
    assert r.raw is not None and r.raw.worst() > 1.0


def _summing_zero(r: Result, case: Case) -> None:
    """ale's CaSSIS ISD (an xfail in ale) has detector summing 0: no model can be built
    from it, while ours is consistent (the table cubes check CaSSIS against ISIS)."""
    expected = case.expected()
    assert expected["detector_sample_summing"] == expected["detector_line_summing"] == 0
    assert r.raw is None


def _wrong_size(r: Result, case: Case) -> None:
    """ale's THEMIS VIS ISD (never compared by ale) describes 3648 lines of another
    label; ours has the test label's 400, so the grid metric compares other pixels."""
    assert case.expected()["image_lines"] == 3648
    assert r.raw is not None and r.raw.worst() > 100.0


#: What is known of each case whose reference cannot judge ours (acceptance.UNUSABLE;
#: the held-back ones among them are checked as held-back cases).
KNOWN = {
    "H0010_0023_SR2": _stale_times,
    # MARCI's driver comes with issue 22's MARCI work; without it, no driver either
    "U02_071865_1322_MA_00N193W": lambda r, c: _missing_ck(
        r, c, ("KernelError", "UnsupportedInstrumentError")),
    "ab102401": lambda r, c: _missing_ck(r, c, ("KernelError",)),
    "CAS-MCO-2016-11-26T22.32.14.582-RED-01000-B1": _summing_zero,
    "V46475015EDR": _wrong_size,
}


def test_every_unusable_case_has_its_known_facts():
    need(instruments_root())
    held = {name for name in UNUSABLE if not load_case(name).meta.get("expected")}
    assert set(KNOWN) == set(UNUSABLE) - held


@pytest.mark.parametrize("name", CASES or ["(no instrument data)"])
def test_kernel_case(name, record_property):
    need(instruments_root())
    r = evaluate(name)
    record_property("status", r.status)
    for label, d in (("raw", r.raw), ("corrected", r.fixed)):
        if d is not None:
            record_property(f"max_px_{label}", d.worst())
    if r.status == "reported":
        KNOWN[name](r, load_case(name))
        return
    assert r.status not in ("error", "no driver"), r.reason
    if r.status == "held":
        assert r.self_px < 1e-4, f"our ISD's model does not round-trip ({r.self_px} px)"
        return
    assert r.fixed is not None
    assert r.fixed.worst() <= TOLERANCE_PX, (
        f"{r.fixed.worst():.4g} px after {list(r.corrections)} (raw {r.raw})")
    assert r.ephemeris_ok(), f"our states at ale's sample times: {r.ephemeris}"


def test_replaced_ephemeris_is_checked_at_ale_times():
    """HiRISE pointing, OHRC states, Cassini's exposure: the corrections take them from
    our ISD, and ours meet ale's at ale's own sample times."""
    need(instruments_root())
    checked = {"PSP_001446_1790_BG12_0": {"instrument_pointing"},
               "ch2_ohr_nrp_20251109T1108358871_d_img_d18": {
                   "instrument_position", "instrument_pointing", "body_rotation",
                   "sun_position"},
               "N1702360370_1": {"instrument_position", "instrument_pointing",
                                 "body_rotation", "sun_position"}}
    for name, blocks in checked.items():
        e = evaluate(name).ephemeris
        assert e is not None and set(e.per_block) == blocks, name
        assert e.pointing_px <= EPHEMERIS_PX, (name, e)
        assert e.samples["instrument_pointing"] == len(
            load_case(name).expected()["instrument_pointing"]["ephemeris_times"])
