"""Chandrayaan-2 TMC-2 (nadir, fore, aft) and OHRC pushbroom cameras.

ISIS has no camera class for them (their cubes say ``Source = ale``): the definition is
ale's Chandrayaan-2 drivers. Start time: UTC StartTime (the top edge of the first line);
line rate LineExposureDuration (ms); detector centre ``INS<ik>_CENTER`` (sample, line),
already in CSM pixels; focal length and iTrans from the IK; ``radial`` distortion
``INS<ik>_OD_K`` (zeros in the IKs of the test data); no summing, detector starting at
its first pixel. Sensor frame: the ISIS addendum's ``FRAME_<frame name>_ISIS`` (the
IK frame turned so that +Z is the boresight), when the kernels define it.
"""

from __future__ import annotations

from typing import Any

from .base import BuildContext, label_float, label_text
from .line_scan_isd import line_scan_isd

__all__ = ["build", "KEYS", "DESCRIPTION"]

DESCRIPTION = "Chandrayaan-2 TMC-2 and OHRC (CHANDRAYAAN-2 / CH2_TMC_NADIR, _FORE, _AFT, OHRC)"
KEYS = [("CHANDRAYAAN-2", name) for name in
        ("CH2_TMC_NADIR", "CH2_TMC_FORE", "CH2_TMC_AFT", "OHRC")]


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a Chandrayaan-2 TMC-2 or OHRC ISD."""
    ik, pool = ctx.ikid, ctx.pool
    assert ctx.source is not None
    center_sample, center_line = pool.require_list(f"INS{ik}_CENTER", 2)
    od_k = (pool.require_list(f"INS{ik}_OD_K") + [0.0, 0.0, 0.0])[:3]
    camera = line_scan_isd(
        ctx,
        sensor_name=label_text(ctx, "InstrumentId"),
        start_et=ctx.source.utc_to_et(label_text(ctx, "StartTime")),
        line_rate=label_float(ctx, "LineExposureDuration") / 1000.0,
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
