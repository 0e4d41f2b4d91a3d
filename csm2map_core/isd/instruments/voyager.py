"""Voyager 1 and 2 narrow and wide angle cameras: ISIS VoyagerCamera semantics.

Times (VoyagerCamera::ShutterOpenCloseTimes): the label's StartTime is the frame's
readout, 2 s after the shutter closed, so the exposure centre is StartTime - 2 s -
ExposureDuration (s) / 2. Focal-plane origin: ISIS pixel (500, 500), a constant of the
camera class (no kernel holds it), CSM (499.5, 499.5). Focal length, pitch and iTrans
from the IK. Distortion: ISIS's ReseauDistortionMap from the label's Reseaus group and
``$voyager<n>/reseaus/vg<n><na|wa>MasterReseaus.pvl`` (:mod:`.reseaus`; without it none,
with a warning; ISIS's VoyagerCamera then has none either).
"""

from __future__ import annotations

from typing import Any

from .base import BuildContext, frame_time, label_float, label_text
from .frame_isd import frame_isd
from .reseaus import reseau_distortion

__all__ = ["build", "KEYS", "DESCRIPTION", "DETECTOR_ORIGIN", "READOUT_DELAY"]

DESCRIPTION = "Voyager 1 / 2 NARROW_ANGLE_CAMERA, WIDE_ANGLE_CAMERA"
KEYS = [(sc, cam) for sc in ("VOYAGER_1", "VOYAGER_2")
        for cam in ("NARROW_ANGLE_CAMERA", "WIDE_ANGLE_CAMERA")]

#: ISIS VoyagerCamera: focalMap->SetDetectorOrigin(500.0, 500.0) (ISIS pixels).
DETECTOR_ORIGIN = 500.0
#: ISIS VoyagerCamera::ShutterOpenCloseTimes: readout 2 s after the shutter closes.
READOUT_DELAY = 2.0


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a Voyager ISS ISD."""
    exposure = label_float(ctx, "ExposureDuration")

    def recipe() -> float:
        close = ctx.source.utc_to_et(label_text(ctx, "StartTime")) - READOUT_DELAY
        return close - exposure / 2.0

    centre = DETECTOR_ORIGIN - 0.5
    spacecraft, instrument = label_text(ctx, "SpacecraftName"), label_text(ctx, "InstrumentId")
    number, kind = spacecraft[-1], "na" if instrument.upper().startswith("NARROW") else "wa"
    master = f"$voyager{number}/reseaus/vg{number}{kind}MasterReseaus.pvl"
    distortion = reseau_distortion(ctx, master,
                                   ctx.pool.require_float(f"INS{ctx.ikid}_PIXEL_PITCH"),
                                   (DETECTOR_ORIGIN, DETECTOR_ORIGIN))
    return frame_isd(ctx, sensor_name=instrument,
                     focal_length=ctx.pool.require_float(f"INS{ctx.ikid}_FOCAL_LENGTH"),
                     summing=1.0, distortion=distortion,
                     center_time=frame_time(ctx, recipe), detector_center=(centre, centre))
