"""Dawn Framing Cameras FC1 and FC2: ISIS DawnFcCamera semantics.

Exposure centre: the clock count SpacecraftClockStartCount + 193 ms (the CCD is cleared
first; a constant of the camera class) + ExposureDuration (ms) / 2. Focal-plane origin
INS<ik>_CCD_CENTER + 1 (the IK's centre is 0-based), CSM CCD_CENTER + 0.5; focal
length and iTrans of the filter's code from the IK; DawnFcDistortionMap with
INS<ik>_RAD_DIST_COEFF: distorted = undistorted (1 + k r^2), usgscsm's ``dawnfc``.
ISIS accepts only whole 1024 x 1024 images (no summing or subframes).
"""

from __future__ import annotations

from typing import Any

from .base import BuildContext, frame_time, label_float, label_text
from .frame_isd import frame_isd

__all__ = ["build", "KEYS", "DESCRIPTION", "CLEAR_DELAY"]

DESCRIPTION = "Dawn FC1, FC2 (DAWN)"
KEYS = [("DAWN", "FC1"), ("DAWN", "FC2")]

#: DawnFcCamera: "a delay of 193 ms while the CCD is discharged or cleared".
CLEAR_DELAY = 0.193


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a Dawn FC ISD."""
    ik, pool = ctx.ikid, ctx.pool

    def recipe() -> float:
        start = ctx.source.clock_to_et(label_text(ctx, "SpacecraftClockStartCount"))
        return start + CLEAR_DELAY + label_float(ctx, "ExposureDuration") / 2000.0

    centre = pool.require_list(f"INS{ik}_CCD_CENTER", 2)
    return frame_isd(ctx, sensor_name=label_text(ctx, "InstrumentId"),
                     focal_length=pool.require_float(f"INS{ik}_FOCAL_LENGTH"), summing=1.0,
                     distortion={"dawnfc": {"coefficients": [
                         pool.require_float(f"INS{ik}_RAD_DIST_COEFF")]}},
                     center_time=frame_time(ctx, recipe),
                     detector_center=(centre[1] + 0.5, centre[0] + 0.5))
