"""MRO Context Camera (CTX): ISIS CTXCamera semantics.

Start time: CLOCK_ET of SpacecraftClockCount; line rate LineExposureDuration (ms) x
SpatialSumming; starting detector sample SampleFirstPixel; radial distortion OD_K in
usgscsm's (= ISIS CameraDistortionMap's) convention. ale gets two of these wrong
(it ignores SampleFirstPixel and SpatialSumming; docs/conventions.md, "Instrument
corrections").
"""

from __future__ import annotations

from typing import Any

from .base import BuildContext, clock_et, label_float
from .line_scan_isd import line_scan_isd

__all__ = ["build", "KEYS", "DESCRIPTION"]

DESCRIPTION = "MRO CTX (Mars_Reconnaissance_Orbiter / CTX)"
KEYS = [("MARS_RECONNAISSANCE_ORBITER", "CTX"), ("MARS RECONNAISSANCE ORBITER", "CTX")]


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a CTX ISD."""
    summing = label_float(ctx, "SpatialSumming", default=1.0)
    line_rate = label_float(ctx, "LineExposureDuration") / 1000.0 * summing
    coefficients = ctx.pool.require_list(f"INS{ctx.ikid}_OD_K")
    return line_scan_isd(
        ctx,
        sensor_name="CONTEXT CAMERA",
        start_et=clock_et(ctx, "SpacecraftClockCount"),
        line_rate=line_rate,
        summing=summing,
        first_sample=label_float(ctx, "SampleFirstPixel", default=0.0),
        focal_length=ctx.pool.require_float(f"INS{ctx.ikid}_FOCAL_LENGTH"),
        distortion={"radial": {"coefficients": coefficients}},
    )
