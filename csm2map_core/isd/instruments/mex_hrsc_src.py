"""Mars Express HRSC Super Resolution Channel (SRC): ISIS MexHrscSrcCamera semantics.

Exposure time: the label's StartTime, the centre of the exposure. Focal length
INS<ik>_FOCAL_LENGTH, pixel pitch INS<ik>_PIXEL_SIZE (um); focal-plane origin
INS<ik>_CCD_CENTER + 1 (0-based in the IK), CSM CCD_CENTER + 0.5; no summing; no
distortion (ISIS: "near 1 pixel at the corners ... zero distortion is used").
iTrans: INS<ik>_ITRANSS/L where a kernel defines them, else 1 / pitch on both axes.
"""

from __future__ import annotations

from typing import Any

from .base import BuildContext, frame_time, label_text
from .frame_isd import frame_isd

__all__ = ["build", "KEYS", "DESCRIPTION"]

DESCRIPTION = "Mars Express HRSC SRC (MARS EXPRESS / SRC)"
KEYS = [("MARS EXPRESS", "SRC")]


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of an HRSC SRC ISD."""
    ik, pool = ctx.ikid, ctx.pool
    if f"INS{ik}_ITRANSS" in pool and f"INS{ik}_ITRANSL" in pool:
        focal2pixel = (pool.require_list(f"INS{ik}_ITRANSL", 3),
                       pool.require_list(f"INS{ik}_ITRANSS", 3))
    else:
        scale = 1000.0 / pool.require_list(f"INS{ik}_PIXEL_SIZE")[0]
        focal2pixel = ([0.0, 0.0, scale], [0.0, scale, 0.0])
    centre = pool.require_list(f"INS{ik}_CCD_CENTER", 2)

    def recipe() -> float:
        return ctx.source.utc_to_et(label_text(ctx, "StartTime"))

    return frame_isd(ctx, sensor_name="SRC",
                     focal_length=pool.require_float(f"INS{ik}_FOCAL_LENGTH"), summing=1.0,
                     distortion={"radial": {"coefficients": [0.0, 0.0, 0.0]}},
                     center_time=frame_time(ctx, recipe),
                     detector_center=(centre[1] + 0.5, centre[0] + 0.5),
                     focal2pixel=focal2pixel)
