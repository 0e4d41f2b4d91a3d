"""ExoMars TGO CaSSIS framelets: ISIS TgoCassisCamera semantics (TgoCassisCamera.cpp).

Every CaSSIS framelet (one filter window, or a stitched frame) is a frame camera at
the middle of its exposure; the cube's AlphaCube places it on the 2048 x 2048
detector. ISIS: summing 2 x SummingMode when that is > 0 (mode 0 is 1 x 1), detector
origin BORESIGHT_SAMPLE/LINE (ISIS pixels; CSM = that - 0.5), focal plane from the
instrument's ITRANSS/ITRANSL, time StartTime + ExposureDuration / 2 (the time the
tables were made for), camera frame TGO_CASSIS_FSA (-143420). ale writes summing 0
(the raw SummingMode) and no distortion.

Distortion (TgoCassisDistortionMap): two rational models of chi = (x^2, xy, y^2, x, y,
1), one each way: undistorted = (A1_CORR . chi, A2_CORR . chi) / A3_CORR . chi from
distorted coordinates, distorted = (A1_DIST . chi, A2_DIST . chi) / A3_DIST . chi
from undistorted ones, both only within 0.2 mm of the detector
(PIXEL_PITCH x FILTER_SAMPLES/LINES / 2; identity outside). The ISD names it
``cassis`` (usgscsm has no such model).
"""

from __future__ import annotations

from typing import Any

from .base import BuildContext, frame_time, label_float, label_text, utc_time
from .frame_isd import frame_isd

__all__ = ["build", "KEYS", "DESCRIPTION"]

DESCRIPTION = "ExoMars TGO CaSSIS (TRACE GAS ORBITER / CaSSIS)"
KEYS = [("TRACE GAS ORBITER", "CaSSIS")]

#: TGO_CASSIS_FSA, the frame ISIS's TgoCassisCamera points with (SetFrame(-143420))
SENSOR_FRAME = -143420


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a CaSSIS framelet ISD."""
    ik, pool = ctx.ikid, ctx.pool
    mode = int(label_float(ctx, "SummingMode", default=0.0))
    pitch = pool.require_float(f"INS{ik}_PIXEL_PITCH")
    distortion = {
        "correction": [pool.require_list(f"INS{ik}_OD_A{i}_CORR", 6) for i in (1, 2, 3)],
        "distortion": [pool.require_list(f"INS{ik}_OD_A{i}_DIST", 6) for i in (1, 2, 3)],
        "half_width": 0.5 * pitch * pool.require_float(f"INS{ik}_FILTER_SAMPLES") + 0.2,
        "half_height": 0.5 * pitch * pool.require_float(f"INS{ik}_FILTER_LINES") + 0.2,
    }
    out = frame_isd(
        ctx,
        sensor_name=label_text(ctx, "InstrumentId"),
        focal_length=pool.require_float(f"INS{ik}_FOCAL_LENGTH"),
        summing=2.0 * mode if mode > 0 else 1.0,
        distortion={"cassis": distortion},
        center_time=frame_time(ctx, lambda: utc_time(ctx, "StartTime")
                               + label_float(ctx, "ExposureDuration") / 2.0),
    )
    out["_sensor_frame"] = SENSOR_FRAME
    return out
