"""Chandrayaan-2 TMC-2 (fore, nadir, aft): ISIS Chandrayaan2TmcCamera semantics.

A pushbroom per view. ISIS: start time = StartTime (UTC) as ephemeris time, line rate
LineExposureDuration (ms), sample summing SpatialSumming (default 1), focal length
and ITRANSS/ITRANSL of the view's code (-152210 nadir, -152211 fore, -152212 aft),
detector origin (CENTER[0] + 0.5, CENTER[1]) in ISIS pixels (the + 0.5 is ISIS's
own shift to the CSM convention), so the CSM centre is (line CENTER[1], sample
CENTER[0]); distortion CameraDistortionMap's OD_K (usgscsm ``radial``); the camera
frame is the IAK's ``CH2_TMC_*_ISIS`` frame (-152220, -152221, -152222), which ISIS
sets with SetFrame.

On the table route the start time is the one spiceinit cached the SPICE from, which
needs no leap-seconds kernel: ISIS's camera start, the InstrumentPointing table's
CkTableStartTime (it equals utc2et(StartTime) to 1e-5 s for the cube in ISIS's
tests); the table must span the image (lines x rate) for that to hold, which is
checked. On the kernel route it is utc2et(StartTime).
"""

from __future__ import annotations

from typing import Any

from ...errors import IsdError, UnsupportedInstrumentError
from .base import BuildContext, cached_time_range, label_float, utc_time
from .line_scan_isd import line_scan_isd

__all__ = ["build", "KEYS", "DESCRIPTION"]

DESCRIPTION = "Chandrayaan-2 TMC-2 fore/nadir/aft (Chandrayaan-2 / TMC-2)"
KEYS = [("Chandrayaan-2", "TMC-2"), ("Chandrayaan-2", "CH2_TMC_NADIR"),
        ("Chandrayaan-2", "CH2_TMC_FORE"), ("Chandrayaan-2", "CH2_TMC_AFT")]

_NAMES = {-152210: "CH2_TMC_NADIR", -152211: "CH2_TMC_FORE", -152212: "CH2_TMC_AFT"}
#: ISIS's instrument frames (Chandrayaan2TmcCamera SetFrame; the IAK's *_ISIS TK frames)
_FRAMES = {-152210: -152220, -152211: -152221, -152212: -152222}


def _start_time(ctx: BuildContext, rate: float) -> float:
    """The parent image's start: StartTime (kernel route), the cache start (tables)."""
    if ctx.pointing is None:
        return utc_time(ctx, "StartTime")
    cached, end = cached_time_range(ctx)
    span = ctx.lines * ctx.alpha.line_scale * rate
    if abs(end - cached - span) > 1e-3 + 1e-3 * span:
        raise IsdError(
            f"{ctx.path}: the SPICE tables cover {end - cached:.6g} s but the image {span:.6g} "
            "s, so their start is not the image's: run spiceinit on the cube again, or build "
            "the ISD from kernels with --kernel")
    # the cache starts at the cube's first line; the ISD wants the parent's
    return cached - (ctx.alpha.line_start - 0.5) * rate


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a TMC-2 ISD."""
    ik, pool = ctx.ikid, ctx.pool
    rate = label_float(ctx, "LineExposureDuration") / 1000.0
    start = _start_time(ctx, rate)
    sample, line = pool.require_list(f"INS{ik}_CENTER", 2)
    coefficients = (pool.require_list(f"INS{ik}_OD_K") + [0.0, 0.0, 0.0])[:3]
    if ik not in _FRAMES:
        raise UnsupportedInstrumentError(f"{ctx.path}: NAIF code {ik} is none of the TMC-2 "
                                         "views (-152210 nadir, -152211 fore, -152212 aft)")
    out = line_scan_isd(
        ctx,
        sensor_name=_NAMES.get(ik, str(ik)),
        start_et=start,
        line_rate=rate,
        summing=label_float(ctx, "SpatialSumming", default=1.0),
        first_sample=0.0,
        focal_length=pool.require_float(f"INS{ik}_FOCAL_LENGTH"),
        distortion={"radial": {"coefficients": coefficients}},
        detector_center=(line, sample),
    )
    out["_sensor_frame"] = _FRAMES[ik]
    return out
