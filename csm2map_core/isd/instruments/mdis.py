"""MESSENGER MDIS, narrow and wide angle: ISIS MdisCamera semantics (MdisCamera.cpp).

The WAC carries a filter wheel: its filter code is NaifIkCode - BandBin Number
(-236800 - 7 = -236807 for filter 7), the NAC's is its own code. ISIS takes from the
filter code the focal length, the focal-plane map (ITRANSS/ITRANSL) and the Taylor
distortion (OD_T_X/OD_T_Y, TaylorCameraDistortionMap), and from the instrument code
the boresight (BORESIGHT_SAMPLE/LINE, an ISIS pixel: CSM = that - 0.5).

Focal length (MdisCamera::computeFocalLength): the temperature-dependent value
spiceinit stored in NaifKeywords (TempDependentFocalLength), else the polynomial
``INS<filter>_FL_TEMP_COEFFS`` in FocalPlaneTemperature. ISIS's Taylor map is
usgscsm's ``transverse`` model term for term (distorted = polynomial of undistorted).
Summing: PixelBinningMode (0 = 1), doubled when FpuBinningMode is 1; ISIS builds
without USE_FPU_BINNING_OFFSETS, so no starting-pixel offset. Exposure time: the
clock count SpacecraftClockCount plus half the ExposureDuration (ms). ale's table-route ISD
(IsisSpice) writes INS_FOCAL_LENGTH, no distortion and summing 1 instead.
"""

from __future__ import annotations

from typing import Any

from ...errors import LabelError
from .base import BuildContext, clock_et, frame_time, label_float, label_text
from .frame_isd import frame_isd

__all__ = ["build", "KEYS", "DESCRIPTION", "focal_length", "filter_code"]

DESCRIPTION = "MESSENGER MDIS NAC and WAC (Messenger / MDIS-NAC, MDIS-WAC)"
KEYS = [("MESSENGER", "MDIS-NAC"), ("MESSENGER", "MDIS-WAC")]

_WAC = -236800


def filter_code(ctx: BuildContext) -> int:
    """NAIF code of the WAC filter in use (BandBin Number), or the NAC's own code."""
    if ctx.ikid != _WAC:
        return ctx.ikid
    band_bin = ctx.cube.group("BandBin") or {}
    number = band_bin.get("Number")
    if isinstance(number, list):
        number = number[0]
    if number is None:
        raise LabelError(f"{ctx.path}: BandBin Number (the WAC filter) is missing; the MDIS "
                         "label is incomplete")
    return ctx.ikid - int(number)


def focal_length(ctx: BuildContext, code: int) -> float:
    """ISIS's temperature-dependent focal length (mm) of filter ``code``."""
    stored = ctx.pool.values.get("TempDependentFocalLength")
    if stored is not None:
        return float(stored[0] if isinstance(stored, list) else stored)
    coefficients = ctx.pool.require_list(f"INS{code}_FL_TEMP_COEFFS")
    temperature = label_float(ctx, "FocalPlaneTemperature")
    return float(sum(c * temperature ** i for i, c in enumerate(coefficients[:6])))


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of an MDIS ISD."""
    code = filter_code(ctx)
    pixel_binning = int(label_float(ctx, "PixelBinningMode", default=0.0))
    summing = float(pixel_binning or 1)
    if int(label_float(ctx, "FpuBinningMode", default=0.0)) == 1:
        summing *= 2.0
    pool = ctx.pool
    return frame_isd(
        ctx,
        sensor_name=label_text(ctx, "InstrumentName", default=label_text(ctx, "InstrumentId")),
        focal_length=focal_length(ctx, code),
        summing=summing,
        distortion={"transverse": {"x": pool.require_list(f"INS{code}_OD_T_X", 10),
                                   "y": pool.require_list(f"INS{code}_OD_T_Y", 10)}},
        center_time=frame_time(ctx, lambda: clock_et(ctx, "SpacecraftClockCount")
                               + label_float(ctx, "ExposureDuration") / 2000.0),
        focal2pixel=(pool.require_list(f"INS{code}_ITRANSL", 3),
                     pool.require_list(f"INS{code}_ITRANSS", 3)),
    )
