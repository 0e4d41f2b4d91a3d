"""Hayabusa AMICA and NIRS: ISIS HayabusaAmicaCamera and HayabusaNirsCamera semantics.

Both: the IK's focal length is in metres (ISIS multiplies by 1000); focal-plane origin
INS<ik>_BORESIGHT_SAMPLE/LINE (ISIS pixels: CSM - 0.5).

- AMICA: exposure centre = clock SpacecraftClockStartCount + ExposureDuration (s) / 2;
  summing ``Binning``; subframes start at detector sample FirstSample and, the image
  being flipped about the detector's x axis at ingestion, at detector line
  (PIXEL_LINES - 1) - LastLine (0-based); CameraDistortionMap with INS-130102_OD_K (the
  filter-independent code ISIS names), usgscsm ``radial`` as is.
- NIRS (a point spectrometer, one pixel): exposure centre halfway between the clock
  counts SpacecraftClockStartCount and SpacecraftClockStopCount; the detector starts at
  ISIS detector pixel 0 (``SetStartingDetectorSample(0)``), CSM -1; no distortion.
"""

from __future__ import annotations

from typing import Any

from .base import BuildContext, frame_time, label_float, label_text
from .frame_isd import frame_isd

__all__ = ["build", "KEYS", "DESCRIPTION", "AMICA_DISTORTION_CODE"]

DESCRIPTION = "Hayabusa AMICA, NIRS (HAYABUSA)"
KEYS = [("HAYABUSA", "AMICA"), ("HAYABUSA", "NIRS")]

#: HayabusaAmicaCamera: dmap->SetDistortion(-130102) whatever the filter.
AMICA_DISTORTION_CODE = -130102


def _amica(ctx: BuildContext, focal_length: float) -> dict[str, Any]:
    pool = ctx.pool

    def recipe() -> float:
        start = ctx.source.clock_to_et(label_text(ctx, "SpacecraftClockStartCount"))
        return start + label_float(ctx, "ExposureDuration") / 2.0

    detector_lines = pool.require_float(f"INS{ctx.ikid}_PIXEL_LINES")
    od_k = (pool.require_list(f"INS{AMICA_DISTORTION_CODE}_OD_K") + [0.0] * 3)[:3]
    return frame_isd(ctx, sensor_name="AMICA", focal_length=focal_length,
                     summing=label_float(ctx, "Binning", default=1.0),
                     distortion={"radial": {"coefficients": od_k}},
                     center_time=frame_time(ctx, recipe),
                     first_sample=label_float(ctx, "FirstSample", default=0.0),
                     first_line=detector_lines - 1.0 - label_float(
                         ctx, "LastLine", default=detector_lines - 1.0))


def _nirs(ctx: BuildContext, focal_length: float) -> dict[str, Any]:
    def recipe() -> float:
        start = ctx.source.clock_to_et(label_text(ctx, "SpacecraftClockStartCount"))
        stop = ctx.source.clock_to_et(label_text(ctx, "SpacecraftClockStopCount"))
        return start + (stop - start) / 2.0

    return frame_isd(ctx, sensor_name="NIRS", focal_length=focal_length, summing=1.0,
                     distortion={"radial": {"coefficients": [0.0, 0.0, 0.0]}},
                     center_time=frame_time(ctx, recipe), first_sample=-1.0, first_line=-1.0)


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a Hayabusa AMICA or NIRS ISD."""
    focal_length = ctx.pool.require_float(f"INS{ctx.ikid}_FOCAL_LENGTH") * 1000.0
    if label_text(ctx, "InstrumentId").upper() == "NIRS":
        return _nirs(ctx, focal_length)
    return _amica(ctx, focal_length)
