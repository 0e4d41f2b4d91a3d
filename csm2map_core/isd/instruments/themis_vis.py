"""Mars Odyssey THEMIS VIS (push frame): ISIS ThemisVisCamera semantics
(isis/src/odyssey/objs/ThemisVisCamera/ThemisVisCamera.cpp).

One ISD describes one cube band (``ctx.band``, default 1; ISIS ``SetBand``), whose time
band is its BandBin FilterNumber (the ReferenceBand through ISIS's wavelength ->
time-band table when the cube has one). ISIS's detector-map start for time band b: the
clock count SpacecraftClockCount + SpacecraftClockOffset - ExposureDuration / 2 + (b - 1)
InterframeDelay - ExposureDuration / 2 (ISIS's start and band offset); framelet height
ParentLines / (NumFramelets / SpatialSumming) detector lines (192), geometrically
flipped, time ascending, the cube's even or odd ones (Framelets); the band's first
detector row (ISIS 1-based, from the IK) 4, 203, 404, 612, 814; focal length 202.059 mm
and origin ISIS pixel (512.5, 512.5) (constants of the camera class); iTrans from the
IK; distortion ISIS's ThemisVisDistortionMap (``themisvis``, its constants; ale writes
none).
"""

from __future__ import annotations

from typing import Any

from ...errors import LabelError
from .base import BuildContext, bandbin_value, clock_et, label_float, label_text
from .push_frame_isd import parent_lines, push_frame_isd

__all__ = ["build", "KEYS", "DESCRIPTION", "BAND_DEPENDENT", "FOCAL_LENGTH", "BAND_FIRST_ROW",
           "DISTORTION"]

DESCRIPTION = "Mars Odyssey THEMIS VIS push frame (MARS_ODYSSEY / THEMIS_VIS)"
KEYS = [("MARS_ODYSSEY", "THEMIS_VIS"), ("MARS ODYSSEY", "THEMIS_VIS")]
#: ThemisVisCamera's timing and first row are the band's (SetBand).
BAND_DEPENDENT = True

# ThemisVisCamera constants (no kernel holds them).
FOCAL_LENGTH = 202.059  # mm, SetFocalLength
ORIGIN = 512.5  # SetDetectorOrigin(512.5, 512.5), ISIS pixel
BAND_FIRST_ROW = (4, 203, 404, 612, 814)  # visBandFirstRow, by time band
WAVELENGTH_TO_TIME_BAND = (2, 5, 3, 4, 1)  # wavelengthToTimeBand, by reference band
#: ThemisVisDistortionMap's constants (camera/isis_distortion.py ``themisvis``): IR pixel
#: pitch 0.05 mm, IR boresight line 109.5 less band 5's effective line (95 + 110) / 2, and
#: the coefficients of its SetUndistortedFocalPlane (vis_od_cx, vis_od_cy).
DISTORTION = {"ir_pixel_pitch": 0.05, "line_offset": 109.5 - (95.0 + 110.0) / 2.0,
              "cx": [-4.02919e-5], "cy": [-0.0178649, -0.00727843, 5.65278e-5]}


def _time_band(ctx: BuildContext) -> int:
    if "ReferenceBand" in ctx.instrument:
        return WAVELENGTH_TO_TIME_BAND[int(label_float(ctx, "ReferenceBand")) - 1]
    band = int(float(bandbin_value(ctx, "FilterNumber")))
    if not 1 <= band <= 5:
        raise LabelError(f"{ctx.path}: THEMIS VIS filter {band}; the camera has filters 1 to 5")
    return band


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a THEMIS VIS ISD (one band, see the module doc)."""
    band = _time_band(ctx)
    exposure = label_float(ctx, "ExposureDuration") / 1000.0
    delay = label_float(ctx, "InterframeDelay")
    summing = label_float(ctx, "SpatialSumming", default=1.0)
    framelets = label_float(ctx, "NumFramelets")
    start = (clock_et(ctx, "SpacecraftClockCount")
             + label_float(ctx, "SpacecraftClockOffset", default=0.0) - exposure / 2.0)
    parity = label_text(ctx, "Framelets", default="").upper()
    return push_frame_isd(
        ctx, sensor_name="THEMIS_VIS",
        et_start=start + (band - 1) * delay - exposure / 2.0,
        exposure=exposure, interframe_delay=delay,
        framelet_height=int(parent_lines(ctx) / (framelets / summing)), summing=summing,
        focal_length=FOCAL_LENGTH, detector_center=(ORIGIN - 0.5, ORIGIN - 0.5),
        focal2pixel=(ctx.pool.require_list(f"INS{ctx.ikid}_ITRANSL", 3),
                     ctx.pool.require_list(f"INS{ctx.ikid}_ITRANSS", 3)),
        distortion={"themisvis": DISTORTION}, flipped=True,
        even_framelets=parity == "EVEN" if parity in ("EVEN", "ODD") else None,
        first_line=float(BAND_FIRST_ROW[band - 1]))
