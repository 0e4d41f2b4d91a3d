"""Mars Odyssey THEMIS IR: ISIS ThemisIrCamera semantics (ThemisIrCamera.cpp, Duxbury's
model as ISIS implements it).

A pushbroom whose ten filters sit on different detector lines, so the geometry depends
on the band: ISIS's SetBand picks the filter (Instrument ReferenceBand, else BandBin
FilterNumber of the cube band) and with it the time offset, the along-track offset,
the sample boresight and the distortion. The ISD describes the cube's first band (or
the reference band); a multi-band cube's other bands are offset by up to ~220 lines.

ISIS's constants (hard-coded in ThemisIrCamera.cpp, not in any kernel): pixel pitch
0.05 mm, focal length 203.9213 mm, line rate 33.2871 ms x SpatialSumming, detector
line of each filter (TDI: 8.5 ... 231.5; no TDI: 9 ... 232), sample boresight 160.5
and the along-track line 120.5, both with Kirk's empirical per-band offsets (Apr 2009).
Start time: the clock count + SpacecraftClockOffset, plus (detector line - 0.5) line
times for the filter. In CSM terms the detector line is the focal-plane line offset
(120.5 - detector line + empirical): detector_center.line = -offset.

Distortion (ThemisIrDistortionMap): distorted x = k[band] u_x, distorted y = u_y +
a1 u_y + a2 u_y^2 (ISIS inverts that in closed form). That is usgscsm's ``transverse``
polynomial term for term (x: coefficient k on u_x; y: 1 + a1 on u_y, a2 on u_y^2), so
the ISD says ``transverse``, which usgscsm itself can evaluate (it has no ``themisir``,
usgscsm#527); reading ale's ``themisir`` blocks is the camera's business.
"""

from __future__ import annotations

from typing import Any

from ...errors import LabelError
from .base import BuildContext, clock_et, label_float, label_text, require_coverage
from .line_scan_isd import line_scan_isd

__all__ = ["build", "KEYS", "DESCRIPTION", "band_geometry"]

DESCRIPTION = "Mars Odyssey THEMIS IR (MARS_ODYSSEY / THEMIS_IR)"
KEYS = [("MARS_ODYSSEY", "THEMIS_IR")]

FOCAL_LENGTH = 203.9213
LINE_TIME = 33.2871 / 1000.0
_TDI_LINE = (8.5, 24.5, 50.5, 76.5, 102.5, 128.5, 154.5, 180.5, 205.5, 231.5)
_NO_TDI_LINE = (9, 24, 52, 77, 102, 129, 155, 181, 206, 232)
_ALONG_TRACK = (-0.076, -0.098, -0.089, -0.022, 0.0, -0.020, -0.005, -0.069, 0.025, 0.0)
_SAMPLE = (0.021, 0.027, 0.005, 0.005, 0.0, -0.007, -0.012, -0.039, -0.045, 0.0)
_K = (0.996005, 0.995358, 0.994260, 0.993290, 0.992389, 0.991474, 0.990505, 0.989611,
      0.988653, 0.9877)
ALPHA1 = 0.00447623
ALPHA2 = 0.00107556


def _band(ctx: BuildContext) -> int:
    if "ReferenceBand" in ctx.instrument:
        band = int(label_float(ctx, "ReferenceBand"))
    else:
        filters = (ctx.cube.group("BandBin") or {}).get("FilterNumber")
        if filters is None:
            raise LabelError(f"{ctx.path}: BandBin FilterNumber is missing; the THEMIS IR "
                             "label is incomplete")
        band = int(filters[0] if isinstance(filters, list) else filters)
    if not 1 <= band <= 10:
        raise LabelError(f"{ctx.path}: THEMIS IR band {band} is outside 1..10")
    return band


def band_geometry(band: int, tdi: bool) -> tuple[float, float, float]:
    """(detector line, along-track offset, ISIS sample boresight) of a filter."""
    line = float(_TDI_LINE[band - 1] if tdi else _NO_TDI_LINE[band - 1])
    return line, 120.5 - line + _ALONG_TRACK[band - 1], 160.5 - _SAMPLE[band - 1]


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a THEMIS IR ISD (the first band's geometry)."""
    band = _band(ctx)
    summing = label_float(ctx, "SpatialSumming", default=1.0)
    tdi = label_text(ctx, "TimeDelayIntegration", default="ENABLED").upper() == "ENABLED"
    detector_line, along_track, sample_boresight = band_geometry(band, tdi)
    rate = LINE_TIME * summing
    start = clock_et(ctx, "SpacecraftClockCount") + label_float(
        ctx, "SpacecraftClockOffset", default=0.0)
    start += (detector_line - 0.5) * rate / summing
    first = start + (ctx.alpha.line_start - 0.5) * rate
    require_coverage(ctx, first, first + ctx.lines * ctx.alpha.line_scale * rate)
    return line_scan_isd(
        ctx,
        sensor_name="THEMIS_IR",
        start_et=start,
        line_rate=rate,
        summing=summing,
        first_sample=0.0,
        focal_length=FOCAL_LENGTH,
        distortion={"transverse": {"x": [0.0, _K[band - 1]] + [0.0] * 8,
                                   "y": [0.0, 0.0, 1.0 + ALPHA1, 0.0, 0.0, ALPHA2]
                                   + [0.0] * 4}},
        detector_center=(-along_track, sample_boresight - 0.5),
    )
