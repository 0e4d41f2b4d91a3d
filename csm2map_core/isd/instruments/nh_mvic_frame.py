"""New Horizons MVIC in framing mode: ISIS NewHorizonsMvicFrameCamera semantics.

MVIC framing stares: each band of the cube is one frame taken at its own time (BandBin
UtcTime), which ISIS sets per band (``SetBand``). One ISD describes one band:
``ctx.band`` when it is given (``isd_from_cube(..., band=K)``), else the middle one (band 5
of 9), whose time is the observation's mid time, so that the other bands are off by the
least. ISIS's NewHorizonsMvicFrameCamera declares itself band independent, so cam2map
projects every band with one geometry (band 1's: the band its ground range walk leaves
set); csm2map projects every band with the middle band's.
Focal-plane origin ISIS pixel (2500.5, 64.5) (a constant of the camera class), CSM
(2500, 64); focal length and iTrans from the IK. Distortion: ISIS's
NewHorizonsMvicFrameCameraDistortionMap, Legendre polynomials with the 20 + 20
coefficients INS-98900_DISTORTION_COEF_X/Y (the MVIC parent code), written as the
``legendre`` block ale writes.
"""

from __future__ import annotations

from typing import Any

from ...errors import LabelError
from .base import BuildContext, frame_time
from .frame_isd import frame_isd

__all__ = ["build", "KEYS", "DESCRIPTION", "DETECTOR_ORIGIN", "DISTORTION_CODE"]

DESCRIPTION = "New Horizons MVIC framing (NEW HORIZONS / MVIC_FRAMING)"
KEYS = [("NEW HORIZONS", "MVIC_FRAMING")]

#: NewHorizonsMvicFrameCamera: focalMap->SetDetectorOrigin(2500.5, 64.5).
DETECTOR_ORIGIN = (2500.5, 64.5)
#: NewHorizonsMvicFrameCamera reads the distortion of INS-98900 whatever the detector.
DISTORTION_CODE = -98900


def _band_times(ctx: BuildContext) -> list[str]:
    times = (ctx.cube.group("BandBin") or {}).get("UtcTime")
    times = times if isinstance(times, list) else [times] if times else []
    if not times:
        raise LabelError(f"{ctx.path}: BandBin UtcTime (the time of each MVIC frame) is missing")
    return [str(t) for t in times]


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of an MVIC framing ISD (the middle band)."""
    pool = ctx.pool

    def recipe() -> float:
        times = _band_times(ctx)
        if ctx.band is not None and ctx.band > len(times):
            raise LabelError(f"{ctx.path}: BandBin UtcTime has {len(times)} values, none for "
                             f"band {ctx.band}")
        return ctx.source.utc_to_et(times[(ctx.band or (len(times) + 1) // 2) - 1])

    sample, line = DETECTOR_ORIGIN
    return frame_isd(ctx, sensor_name="MVIC_FRAMING",
                     focal_length=pool.require_float(f"INS{ctx.ikid}_FOCAL_LENGTH"),
                     summing=1.0, distortion={"legendre": {
                         "x_coefficients": pool.require_list(
                             f"INS{DISTORTION_CODE}_DISTORTION_COEF_X", 20),
                         "y_coefficients": pool.require_list(
                             f"INS{DISTORTION_CODE}_DISTORTION_COEF_Y", 20)}},
                     center_time=frame_time(ctx, recipe),
                     detector_center=(line - 0.5, sample - 0.5))
