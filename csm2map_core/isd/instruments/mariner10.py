"""Mariner 10 vidicons A and B: ISIS Mariner10Camera semantics.

Exposure time: the label's StartTime, the shutter centre. ISIS switches aberration
correction off for the instrument position (light time NONE) and takes the pointing of
the spacecraft frame -76000 itself (``instrumentRotation()->SetFrame(-76000)``).
Focal-plane origin INS<ik>_BORESIGHT_SAMPLE/LINE (ISIS pixels: CSM - 0.5); focal length
and iTrans from the IK. Distortion: ISIS's ReseauDistortionMap from the label's Reseaus
group and ``$mariner10/reseaus/mar10<a|b>MasterReseaus.pvl`` (:mod:`.reseaus`; without
it none, with a warning).
"""

from __future__ import annotations

from typing import Any

from .base import BuildContext, frame_time, label_text
from .frame_isd import frame_isd
from .reseaus import reseau_distortion

__all__ = ["build", "KEYS", "DESCRIPTION", "POINTING_FRAME"]

DESCRIPTION = "Mariner 10 M10_VIDICON_A, M10_VIDICON_B"
KEYS = [("Mariner_10", "M10_VIDICON_A"), ("Mariner_10", "M10_VIDICON_B")]

#: Mariner10Camera: instrumentRotation()->SetFrame(-76000).
POINTING_FRAME = -76000


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a Mariner 10 ISD."""
    def recipe() -> float:
        return ctx.source.utc_to_et(label_text(ctx, "StartTime"))

    ik, pool = ctx.ikid, ctx.pool
    instrument = label_text(ctx, "InstrumentId")
    master = f"$mariner10/reseaus/mar10{instrument[-1].lower()}MasterReseaus.pvl"
    origin = (pool.require_float(f"INS{ik}_BORESIGHT_SAMPLE"),
              pool.require_float(f"INS{ik}_BORESIGHT_LINE"))
    distortion = reseau_distortion(ctx, master, pool.require_float(f"INS{ik}_PIXEL_PITCH"),
                                   origin)
    out = frame_isd(ctx, sensor_name=instrument,
                    focal_length=pool.require_float(f"INS{ik}_FOCAL_LENGTH"),
                    summing=1.0, distortion=distortion, center_time=frame_time(ctx, recipe))
    out["_abcorr"] = "NONE"
    out["_sensor_frame"] = POINTING_FRAME
    return out
