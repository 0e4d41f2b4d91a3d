"""Mars Odyssey THEMIS IR: ISIS ThemisIrCamera semantics (isis/src/odyssey/objs/ThemisIrCamera).

The ISD describes one cube band (``ctx.band``, default 1; ISIS ``SetBand``): the
instrument band is the cube's ReferenceBand when it has one (all bands aligned to it),
else that cube band's BandBin FilterNumber. Line rate 33.2871 ms x SpatialSumming
(Duxbury's model); start = the clock count SpacecraftClockCount + SpacecraftClockOffset
+ (detector line of the band - 0.5) x rate / summing, the band's detector line from
ISIS's TDI / no-TDI tables; focal length 203.9213 mm (ISIS SetFocalLength; the IK's
differs); iTrans of the IAK; origin sample 160.5 less Kirk's empirical boresight offset,
detector line offset 120.5 - detector line + Kirk's empirical along-track offset (all
constants of the camera class, per band); sample and line summing SpatialSumming;
distortion ThemisIrDistortionMap (``themisir``: the band's x scale k, alpha1, alpha2).
"""

from __future__ import annotations

from typing import Any

from ...errors import LabelError
from .base import BuildContext, bandbin_value, clock_et, label_float, label_text
from .line_scan_isd import line_scan_isd

__all__ = ["build", "KEYS", "DESCRIPTION", "BAND_DEPENDENT", "band_geometry", "LINE_RATE",
           "FOCAL_LENGTH"]

DESCRIPTION = "Mars Odyssey THEMIS IR (MARS_ODYSSEY / THEMIS_IR)"
KEYS = [("MARS_ODYSSEY", "THEMIS_IR"), ("MARS ODYSSEY", "THEMIS_IR")]
#: ThemisIrCamera's timing, focal-plane offsets and distortion are the band's (SetBand).
BAND_DEPENDENT = True

# ThemisIrCamera and ThemisIrDistortionMap constants (no kernel holds them).
LINE_RATE = 33.2871e-3  # s per line at summing 1
FOCAL_LENGTH = 203.9213  # mm
ORIGIN_SAMPLE = 160.5
CENTER_LINE = 120.5
DETECTOR_LINE_TDI = (8.5, 24.5, 50.5, 76.5, 102.5, 128.5, 154.5, 180.5, 205.5, 231.5)
DETECTOR_LINE_NO_TDI = (9.0, 24.0, 52.0, 77.0, 102.0, 129.0, 155.0, 181.0, 206.0, 232.0)
ALONGTRACK_EMPIRICAL = (-0.076, -0.098, -0.089, -0.022, 0.0, -0.020, -0.005, -0.069, 0.025,
                        0.0)
SAMPLE_EMPIRICAL = (0.021, 0.027, 0.005, 0.005, 0.0, -0.007, -0.012, -0.039, -0.045, 0.0)
BAND_X_SCALE = (0.996005, 0.995358, 0.994260, 0.993290, 0.992389, 0.991474, 0.990505,
                0.989611, 0.988653, 0.9877)
ALPHA1, ALPHA2 = 0.00447623, 0.00107556


def _band(ctx: BuildContext) -> int:
    if "ReferenceBand" in ctx.instrument:
        band = int(label_float(ctx, "ReferenceBand"))
    else:
        band = int(float(bandbin_value(ctx, "FilterNumber")))
    if not 1 <= band <= 10:
        raise LabelError(f"{ctx.path}: THEMIS IR band {band}; the camera has bands 1 to 10")
    return band


def band_geometry(band: int, tdi: bool) -> tuple[float, float, float]:
    """(detector line, ISIS origin sample, detector line offset) of a band (ISIS SetBand)."""
    line = (DETECTOR_LINE_TDI if tdi else DETECTOR_LINE_NO_TDI)[band - 1]
    offset = CENTER_LINE - line + ALONGTRACK_EMPIRICAL[band - 1]
    return line, ORIGIN_SAMPLE - SAMPLE_EMPIRICAL[band - 1], offset


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a THEMIS IR ISD (one band, see the module doc)."""
    band = _band(ctx)
    summing = label_float(ctx, "SpatialSumming", default=1.0)
    rate = LINE_RATE * summing
    tdi = label_text(ctx, "TimeDelayIntegration", default="ENABLED").upper() == "ENABLED"
    detector_line, origin_sample, line_offset = band_geometry(band, tdi)
    start = clock_et(ctx, "SpacecraftClockCount")
    start += label_float(ctx, "SpacecraftClockOffset", default=0.0)
    start += (detector_line - 0.5) * rate / summing
    return line_scan_isd(
        ctx,
        sensor_name="THEMIS_IR",
        start_et=start,
        line_rate=rate,
        summing=summing,
        first_sample=0.0,
        focal_length=FOCAL_LENGTH,
        distortion={"themisir": {"band": band, "k": BAND_X_SCALE[band - 1],
                                 "alpha1": ALPHA1, "alpha2": ALPHA2}},
        detector_center=(0.0, origin_sample - 0.5),
        first_line=line_offset,
    )
