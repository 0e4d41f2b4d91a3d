"""Acceptance of kernel-route ISDs, case by case (see tests/acceptance.py).

Every kernel case of ``$CSM2MAP_TEST_DATA/instruments``: our ISD from its ISIS label and
the kernels of ``kernels.txt``; 15 x 15 image points through ale's expected model to the
ground at height 0 and back through ours, at most 0.05 px once the documented ISIS
corrections (tests/isis_corrections.py) are applied. Unusable references are reported
(xfail with the reason), held-back cases are built and must be self-consistent.
"""

from __future__ import annotations

import pytest
from acceptance import TOLERANCE_PX, UNUSABLE, evaluate
from conftest import need
from instrument_cases import case_names, instruments_root

CASES = case_names()


@pytest.mark.parametrize("name", CASES or ["(no instrument data)"])
def test_kernel_case(name, record_property):
    if not CASES:
        need(instruments_root())  # absent: skips, or fails a strict run
    r = evaluate(name)
    record_property("status", r.status)
    for label, d in (("raw", r.raw), ("corrected", r.fixed)):
        if d is not None:
            record_property(f"max_px_{label}", d.worst())
    assert r.status not in ("error", "no driver"), r.reason
    if r.status == "held":
        assert r.self_px < 1e-4, f"our ISD's model does not round-trip ({r.self_px} px)"
        return
    if r.status == "reported":
        pytest.xfail(f"reference unusable: {UNUSABLE[name]} (raw {r.raw}, corrected {r.fixed})")
    assert r.fixed is not None
    assert r.fixed.worst() <= TOLERANCE_PX, (
        f"{r.fixed.worst():.4g} px after {list(r.corrections)} (raw {r.raw})")
