"""MGS MOC NA (m0402852, ale's answer held back): where our ISD and ale's differ, and why.

With ale's expected ISD corrected where ISIS's MocNarrowAngleCamera differs from ale's
camera (origin, summing, starting sample, no distortion, line rate x DowntrackSumming)
and ale's states kept, our ISD is 0.37 px away (the lead's held-back check). Not in the
timing (ISIS's and ale's start, centre and, corrected, rate agree), not in the time bias
(both take the CK at t - 1.15 s: SpiceRotation::SetTimeBias, ale's instrument_time_bias),
not in the frame chain (both read the IAK's TK frame for MGS_MOC_NA), but in the pointing
samples: ale gives the pointing at the CK's own records (a type 3 CK of the spacecraft,
records 4 s apart; this 5.9 s image sees two) and usgscsm interpolates them with Lagrange
polynomials, extrapolating before the first and after the last. ISIS evaluates the CK at
every cached line time (minus 1.15 s), i.e. the CK's linear interpolation between the
records around each line; so do our 1537 samples. The records that bracket the image's
time window without the bias (the first 0.75 s after the first line) give exactly 0.37 px.

So ours is the side that follows ISIS; the acceptance takes the pointing from our ISD
(tests/isis_corrections.py) and checks ours at ale's own sample times.
"""

from __future__ import annotations

import copy
import math
import sys
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
import spiceypy

sys.path.insert(0, str(Path(__file__).resolve().parent))
from conftest import need
from instrument_cases import grid_difference, instruments_root, load_case

CASE = "m0402852"
BIAS = -1.15  # MocNarrowAngleCamera: instrumentRotation()->SetTimeBias(-1.15)


@pytest.fixture(scope="module")
def ours():
    need(instruments_root() / CASE / "case.json")
    from csm2map_core.isd import isd_from_cube

    case = load_case(CASE)
    return isd_from_cube(case.label, kernels=case.kernels)


def _record_times() -> np.ndarray:
    """Ephemeris times of every record of the case's type 3 CKs (DAF segment layout:
    quaternions and rates, then the encoded clock times, ...; the last two numbers are
    the counts of intervals and records)."""
    from csm2map_core.isd.naif.furnish import furnished

    case = load_case(CASE)
    ticks = []
    for path in case.kernels:
        if path.suffix != ".bc":
            continue
        handle = spiceypy.dafopr(str(path))
        try:
            spiceypy.dafbfs(handle)
            while spiceypy.daffna():
                _, ic = spiceypy.dafus(spiceypy.dafgs(), 2, 6)
                _, _, kind, rates, begin, end = (int(v) for v in ic)
                assert kind == 3
                records = int(spiceypy.dafgda(handle, end, end)[0])
                first = begin + records * (7 if rates else 4)
                ticks.extend(spiceypy.dafgda(handle, first, first + records - 1))
        finally:
            spiceypy.dafcls(handle)
    with furnished(case.kernels):
        return np.array(sorted(spiceypy.sct2e(-94, t) for t in ticks))


def _with_pointing_at(ours: dict, times: np.ndarray) -> dict:
    """Our ISD with its pointing sampled at ``times`` only (ale's kind of pointing block)."""
    from csm2map_core.isd import builder, isd_from_cube

    case = load_case(CASE)
    body = np.array(ours["body_rotation"]["ephemeris_times"])
    with mock.patch.object(builder, "sample_times", lambda camera, lines: (times, body)):
        sparse = isd_from_cube(case.label, kernels=case.kernels)
    out = copy.deepcopy(ours)
    out["instrument_pointing"] = sparse["instrument_pointing"]
    return out


def _window(ours: dict) -> tuple[float, float]:
    start = ours["starting_ephemeris_time"]
    return start, 2.0 * ours["center_ephemeris_time"] - start


def _bracketing(records: np.ndarray, start: float, stop: float) -> np.ndarray:
    """The records from the last at or before ``start`` to the first at or after ``stop``."""
    first = np.searchsorted(records, start, side="right") - 1
    last = np.searchsorted(records, stop, side="left")
    return records[first:last + 1]


def test_our_pointing_is_the_ck_at_every_line_time_minus_the_bias(ours):
    from csm2map_core.camera import sensor_from_isd
    from csm2map_core.camera.isd_access import IsdReader
    from csm2map_core.camera.linescan import _state, trajectory
    from csm2map_core.isd.naif.furnish import furnished

    case = load_case(CASE)
    model = sensor_from_isd(ours)
    centre = ours["center_ephemeris_time"]
    st = trajectory(IsdReader(ours), centre)
    lines = np.arange(0.5, ours["image_lines"], 7.0)
    times = model.line_time(lines)
    body = spiceypy.frmnam(ours["body_rotation"]["time_dependent_frames"][0])
    ifov = min(model.focal.pixel_pitch) / model.focal.focal_length
    worst, wrong_sign = 0.0, math.inf
    with furnished(case.kernels):
        for t in times:
            rotation = np.empty((3, 3))
            _state(t - centre, st["_pos"], st["_t0e"], st["_dte"], st["_quat"], st["_t0q"],
                   st["_dtq"], st["_qorder"], np.empty(3), np.empty(12), rotation)
            for bias in (BIAS, -BIAS):
                spice = spiceypy.pxform("J2000", body, t) @ spiceypy.pxform(
                    "MGS_MOC_NA", "J2000", t + bias)
                cos = (np.trace(rotation @ spice.T) - 1.0) / 2.0
                angle = math.acos(min(1.0, cos)) / ifov
                if bias == BIAS:
                    worst = max(worst, angle)
                else:
                    wrong_sign = min(wrong_sign, angle)
    # px: our 1537 samples follow the CK's own interpolation (0.008 px where usgscsm's
    # Lagrange polynomials pass the CK's two kinks, at its records, between samples)
    assert worst < 0.01
    assert wrong_sign > 100.0  # the bias's sign matters: 2.3 s of the orbit's turn


def test_ale_kind_of_pointing_gives_the_held_back_difference(ours):
    records = _record_times()
    start, stop = _window(ours)
    inside = records[(records + -BIAS >= start) & (records + -BIAS <= stop)] + -BIAS
    assert inside.size == 2  # a 5.92 s image sees two records, 4 s (1024 ticks) apart
    assert np.diff(inside)[0] == pytest.approx(4.0, abs=1e-3)
    # the records bracketing the image's window in CK time (t - 1.15 s), labelled t
    biased = _bracketing(records, start + BIAS, stop + BIAS) - BIAS
    # those bracketing the window taken without the bias: the first lies 0.75 s after
    # the image's first line, so usgscsm extrapolates the first 0.75 s
    unbiased = _bracketing(records, start, stop) - BIAS
    assert biased.size == 4 and unbiased.size == 3
    assert unbiased[0] - start == pytest.approx(0.75, abs=0.01)
    figure = grid_difference(_with_pointing_at(ours, unbiased), ours)
    assert figure.on_body == 225 and 0.36 < figure.max_px < 0.38  # the held-back 0.37 px
    covered = grid_difference(_with_pointing_at(ours, biased), ours)
    assert 0.1 < covered.max_px < 0.25  # Lagrange through 4 records, not the CK's lines
    # at ale's sample times (the records) our pointing is ale's kind of pointing exactly
    dense = _with_pointing_at(ours, np.sort(np.concatenate([
        np.array(ours["instrument_pointing"]["ephemeris_times"]), unbiased])))
    assert grid_difference(dense, ours).max_px < 1e-3
