"""New Horizons MVIC in TDI (scanning) mode: ISIS NewHorizonsMvicTdiCamera semantics.

Start: the clock count SpacecraftClockStartCount; line rate 1 / TdiRate (Hz); focal-plane
origin ISIS pixel (2500.5, -16.5) (a constant of the camera class: the detector's 5024
columns less 12 stripped on each side), CSM sample 2500; focal length and iTrans of the
detector's ISIS code (NaifFrameCode, e.g. -98908 METHANE). Distortion:
NewHorizonsMvicTdiCameraDistortionMap, the Legendre x terms of INS-98900_DISTORTION_COEF_X
/ _Y (the MVIC parent code) plus the detector's residual column / row polynomials
INS<ik>_RESIDUAL_COL_DIST_COEF / _ROW_DIST_COEF where the IAK has them (it has none for
METHANE), written as the ``legendre`` block.
"""

from __future__ import annotations

from typing import Any

from .base import BuildContext, clock_et, label_float
from .line_scan_isd import line_scan_isd
from .nh_mvic_frame import DISTORTION_CODE

__all__ = ["build", "KEYS", "DESCRIPTION", "DETECTOR_ORIGIN"]

DESCRIPTION = "New Horizons MVIC TDI (NEW HORIZONS / MVIC_TDI)"
KEYS = [("NEW HORIZONS", "MVIC_TDI")]

#: NewHorizonsMvicTdiCamera: focalMap->SetDetectorOrigin(2500.5, -16.5).
DETECTOR_ORIGIN = (2500.5, -16.5)


def _legendre(ctx: BuildContext) -> dict[str, Any]:
    pool, ik = ctx.pool, ctx.ikid
    block: dict[str, Any] = {
        "x_coefficients": pool.require_list(f"INS{DISTORTION_CODE}_DISTORTION_COEF_X", 20),
        "y_coefficients": pool.require_list(f"INS{DISTORTION_CODE}_DISTORTION_COEF_Y", 20)}
    for name in ("col", "row"):
        key = f"INS{ik}_RESIDUAL_{name.upper()}_DIST_COEF"
        if key in pool:
            block[f"residual_{name}_coefficients"] = pool.require_list(key, 6)
    return {"legendre": block}


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of an MVIC TDI ISD."""
    sample, line = DETECTOR_ORIGIN
    return line_scan_isd(
        ctx,
        sensor_name="MVIC_TDI",
        start_et=clock_et(ctx, "SpacecraftClockStartCount"),
        line_rate=1.0 / label_float(ctx, "TdiRate"),
        summing=1.0,
        first_sample=0.0,
        focal_length=ctx.pool.require_float(f"INS{ctx.ikid}_FOCAL_LENGTH"),
        distortion=_legendre(ctx),
        detector_center=(line, sample - 0.5),
    )
