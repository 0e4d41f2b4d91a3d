"""Chandrayaan-2 TMC-2 (nadir, fore, aft) and OHRC pushbroom cameras.

ISIS has no camera class for them (their cubes say ``Source = ale``): the definition is
ale's Chandrayaan-2 drivers. Start time: UTC StartTime (the top edge of the first line);
line rate LineExposureDuration (ms); detector centre ``INS<ik>_CENTER`` (sample, line),
already in CSM pixels; focal length and iTrans from the IK; ``radial`` distortion
``INS<ik>_OD_K`` (zeros in the IKs of the test data); no summing, detector starting at
its first pixel. Sensor frame: the ISIS addendum's ``FRAME_<frame name>_ISIS`` (the
IK frame turned so that +Z is the boresight), when the kernels define it.

ISIS's own TMC-2 cubes (Chandrayaan2TmcCamera) name the instrument ``TMC-2`` and the
view by its code (-152210 nadir, -152211 fore, -152212 aft). On the table route the
start time is the one spiceinit cached the SPICE from, ISIS's camera start, so that no
leap-seconds kernel is needed: the InstrumentPointing table's CkTableStartTime (it
equals utc2et(StartTime) to 1e-5 s for ISIS's test cube), provided the table spans the
image (lines x rate), which is checked.
"""

from __future__ import annotations

from typing import Any

from ...errors import IsdError
from .base import BuildContext, cached_time_range, label_float, label_text
from .line_scan_isd import line_scan_isd

__all__ = ["build", "KEYS", "DESCRIPTION"]

DESCRIPTION = "Chandrayaan-2 TMC-2 and OHRC (CHANDRAYAAN-2 / CH2_TMC_NADIR, _FORE, _AFT, OHRC)"
KEYS = [("CHANDRAYAAN-2", name) for name in
        ("CH2_TMC_NADIR", "CH2_TMC_FORE", "CH2_TMC_AFT", "OHRC", "TMC-2")]

#: The TMC-2 views of ISIS's ``TMC-2`` cubes, by NAIF code.
TMC_VIEWS = {-152210: "CH2_TMC_NADIR", -152211: "CH2_TMC_FORE", -152212: "CH2_TMC_AFT"}


def _start_time(ctx: BuildContext, rate: float) -> float:
    """UTC StartTime (kernel route), the SPICE cache's start (table route)."""
    if ctx.source.route != "tables":
        return ctx.source.utc_to_et(label_text(ctx, "StartTime"))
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
    """Camera part of a Chandrayaan-2 TMC-2 or OHRC ISD."""
    ik, pool = ctx.ikid, ctx.pool
    center_sample, center_line = pool.require_list(f"INS{ik}_CENTER", 2)
    od_k = (pool.require_list(f"INS{ik}_OD_K") + [0.0, 0.0, 0.0])[:3]
    rate = label_float(ctx, "LineExposureDuration") / 1000.0
    name = label_text(ctx, "InstrumentId")
    camera = line_scan_isd(
        ctx,
        sensor_name=TMC_VIEWS.get(ik, name) if name.upper() == "TMC-2" else name,
        start_et=_start_time(ctx, rate),
        line_rate=rate,
        summing=1.0,
        first_sample=0.0,
        focal_length=pool.require_float(f"INS{ik}_FOCAL_LENGTH"),
        distortion={"radial": {"coefficients": od_k}},
        detector_center=(center_line, center_sample),
    )
    frame = isis_frame(ctx)
    if frame is not None:
        camera["_sensor_frame"] = frame
    return camera


def isis_frame(ctx: BuildContext) -> int | None:
    """Code of ``FRAME_<name of the instrument's frame>_ISIS`` (kernel route), else None."""
    name = ctx.pool.get(f"FRAME_{ctx.ikid}_NAME")
    if name is None:
        return None
    code = ctx.pool.get(f"FRAME_{str(name).strip()}_ISIS")
    return None if code is None else int(float(code))
