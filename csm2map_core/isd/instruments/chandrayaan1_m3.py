"""Chandrayaan-1 Moon Mineralogy Mapper (M3): ISIS Chandrayaan1M3Camera semantics.

Start time: the clock count SpacecraftClockStartCount; line rate LineExposureDuration
(ms, not multiplied by the summing); sample summing SpatialSumming; focal-plane origin
(INS<ik>_BORESIGHT_SAMPLE, _LINE) of the IAK; iTrans of the IAK; distortion
Chandrayaan1M3DistortionMap(INS<ik>_PP, _OD_K, _DECENTER), radial about the principal
point plus decentering, written as our ``chandrayaan1m3`` block (usgscsm has no such
model; ale writes none, which moves the swath ends by ~10 px along track).
"""

from __future__ import annotations

from typing import Any

from .base import BuildContext, clock_et, label_float, label_text
from .line_scan_isd import line_scan_isd

__all__ = ["build", "KEYS", "DESCRIPTION", "m3_distortion"]

DESCRIPTION = "Chandrayaan-1 M3 (CHANDRAYAAN-1 / M3)"
KEYS = [("CHANDRAYAAN-1", "M3")]


def m3_distortion(ctx: BuildContext) -> dict[str, Any]:
    """The ``chandrayaan1m3`` block from the IAK's PP, OD_K and DECENTER."""
    ik, pool = ctx.ikid, ctx.pool
    return {"chandrayaan1m3": {
        "principal_point": pool.require_list(f"INS{ik}_PP", 2),
        "coefficients": pool.require_list(f"INS{ik}_OD_K", 3),
        "decentering": pool.require_list(f"INS{ik}_DECENTER", 2)}}


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of an M3 ISD."""
    ik, pool = ctx.ikid, ctx.pool
    return line_scan_isd(
        ctx,
        sensor_name=label_text(ctx, "InstrumentName", default="MOON MINERALOGY MAPPER"),
        start_et=clock_et(ctx, "SpacecraftClockStartCount"),
        line_rate=label_float(ctx, "LineExposureDuration") / 1000.0,
        summing=label_float(ctx, "SpatialSumming", default=1.0),
        line_summing=1.0,
        first_sample=0.0,
        focal_length=pool.require_float(f"INS{ik}_FOCAL_LENGTH"),
        distortion=m3_distortion(ctx),
    )
