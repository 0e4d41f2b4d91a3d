"""Viking Orbiter 1 and 2 VIS cameras A and B: ISIS VikingCamera semantics.

ISIS takes the camera constants from the class, not from kernels: pixel pitch 1/85 mm,
the focal length per spacecraft and camera (:data:`FOCAL_LENGTHS`), the focal-plane
origin ISIS pixel (602, 528) (CSM (601.5, 527.5)); iTrans from the IK. Exposure centre
(VikingCamera::ShutterOpenCloseTimes, after NAIF's "Viking Orbiter Time Tag Analysis"):
the FSC count SpacecraftClockCount on the fictitious clock -27999 / -30999, plus
7/8 x 4.48 s (exposures up to 0.42 s; else 3/8 x 4.48 s) plus 4.48 / 64 s, plus half the
ExposureDuration (s), rounded to the millisecond through UTC as ISIS does. Distortion:
ISIS's ReseauDistortionMap from the label's Reseaus group and the master file
``$viking<n>/reseaus/vik<n><a|b>MasterReseaus.pvl`` (:mod:`.reseaus`; without it none,
with a warning).
"""

from __future__ import annotations

from typing import Any

from ...errors import UnsupportedInstrumentError
from .base import BuildContext, frame_time, label_float, label_text
from .frame_isd import frame_isd
from .reseaus import reseau_distortion

__all__ = ["build", "KEYS", "DESCRIPTION", "FOCAL_LENGTHS", "CLOCKS", "DETECTOR_ORIGIN"]

DESCRIPTION = "Viking Orbiter 1 / 2 VIS cameras A and B"
KEYS = [(f"VIKING_ORBITER_{n}", f"VISUAL_IMAGING_SUBSYSTEM_CAMERA_{c}")
        for n in (1, 2) for c in ("A", "B")]

#: VikingCamera: SetFocalLength per (spacecraft, camera), mm.
FOCAL_LENGTHS = {("VIKING_ORBITER_1", "A"): 474.398, ("VIKING_ORBITER_1", "B"): 474.448,
                 ("VIKING_ORBITER_2", "A"): 474.610, ("VIKING_ORBITER_2", "B"): 474.101}
#: VikingCamera: the FSC clock (altinstcode) of each spacecraft.
CLOCKS = {"VIKING_ORBITER_1": -27999, "VIKING_ORBITER_2": -30999}
#: VikingCamera: SetDetectorOrigin(602.0, 528.0) (ISIS sample, line).
DETECTOR_ORIGIN = (602.0, 528.0)
#: VikingCamera: SetPixelPitch(1.0 / 85.0).
PIXEL_PITCH = 1.0 / 85.0
_NOMTICK = 4.48


def _offsets(exposure: float) -> float:
    first = (7.0 if exposure <= 0.420 else 3.0) / 8.0 * _NOMTICK
    return first + _NOMTICK / 64.0


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a Viking VIS ISD."""
    spacecraft = label_text(ctx, "SpacecraftName").upper()
    camera = label_text(ctx, "InstrumentId").upper()[-1:]
    key = (spacecraft, camera)
    if key not in FOCAL_LENGTHS:
        raise UnsupportedInstrumentError(f"{ctx.path}: {spacecraft} camera {camera!r} is not a "
                                         "Viking VIS camera ISIS knows")
    exposure = label_float(ctx, "ExposureDuration")

    def recipe() -> float:
        import spiceypy  # the kernel route is loaded: ISIS rounds the time through UTC

        clock = ctx.source.clock_to_et(label_text(ctx, "SpacecraftClockCount"),
                                       CLOCKS[spacecraft])
        centre = clock + _offsets(exposure) + exposure / 2.0
        return ctx.source.utc_to_et(spiceypy.et2utc(centre, "ISOC", 3))

    sample, line = DETECTOR_ORIGIN
    number = spacecraft[-1]
    master = f"$viking{number}/reseaus/vik{number}{camera.lower()}MasterReseaus.pvl"
    return frame_isd(ctx, sensor_name=label_text(ctx, "InstrumentId"),
                     focal_length=FOCAL_LENGTHS[key], summing=1.0,
                     distortion=reseau_distortion(ctx, master, PIXEL_PITCH, DETECTOR_ORIGIN),
                     center_time=frame_time(ctx, recipe), detector_center=(line - 0.5,
                                                                            sample - 0.5))
