"""Mariner 10 vidicons A and B: ISIS Mariner10Camera semantics.

Exposure time: the label's StartTime, the shutter centre. ISIS switches aberration
correction off for the instrument position (light time NONE) and takes the pointing of
the spacecraft frame -76000 itself (``instrumentRotation()->SetFrame(-76000)``).
Focal-plane origin INS<ik>_BORESIGHT_SAMPLE/LINE (ISIS pixels: CSM - 0.5); focal length
and iTrans from the IK. The ReseauDistortionMap (from each image's reseau marks) has no
usgscsm form: none.
"""

from __future__ import annotations

from typing import Any

from .base import BuildContext, frame_time, label_text
from .frame_isd import frame_isd

__all__ = ["build", "KEYS", "DESCRIPTION", "POINTING_FRAME"]

DESCRIPTION = "Mariner 10 M10_VIDICON_A, M10_VIDICON_B"
KEYS = [("Mariner_10", "M10_VIDICON_A"), ("Mariner_10", "M10_VIDICON_B")]

#: Mariner10Camera: instrumentRotation()->SetFrame(-76000).
POINTING_FRAME = -76000


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a Mariner 10 ISD."""
    def recipe() -> float:
        return ctx.source.utc_to_et(label_text(ctx, "StartTime"))

    out = frame_isd(ctx, sensor_name=label_text(ctx, "InstrumentId"),
                    focal_length=ctx.pool.require_float(f"INS{ctx.ikid}_FOCAL_LENGTH"),
                    summing=1.0, distortion={"radial": {"coefficients": [0.0, 0.0, 0.0]}},
                    center_time=frame_time(ctx, recipe))
    out["_abcorr"] = "NONE"
    out["_sensor_frame"] = POINTING_FRAME
    return out
