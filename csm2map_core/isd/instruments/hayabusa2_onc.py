"""Hayabusa2 Optical Navigation Cameras ONC-T, -W1, -W2: ISIS Hyb2OncCamera semantics.

Exposure centre: the clock count SpacecraftClockStartCount + ExposureDuration (s) / 2;
focal-plane origin INS<ik>_BORESIGHT_SAMPLE/LINE (CSM - 0.5); summing ``Binning``.
Distortion: ISIS's Hyb2OncDistortionMap, our ``hyb2onc`` block with INS<ik>_OD_K: it
scales image -> ground by OD_K[0] + OD_K[1] r^4 + OD_K[2] r^8 (OD_K[0] = 1.014 for W2),
while its ground -> image never iterates (the loop starts with r == rPrevious) and is
the identity, the mapping cam2map projects with (docs/distortion.md).
"""

from __future__ import annotations

from typing import Any

from .base import BuildContext, frame_time, label_float, label_text
from .frame_isd import frame_isd

__all__ = ["build", "KEYS", "DESCRIPTION"]

DESCRIPTION = "Hayabusa2 ONC-T, ONC-W1, ONC-W2 (HAYABUSA2)"
KEYS = [(sc, cam) for sc in ("HAYABUSA2", "HAYABUSA-2")
        for cam in ("ONC-T", "ONC-W1", "ONC-W2")]


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a Hayabusa2 ONC ISD."""
    def recipe() -> float:
        start = ctx.source.clock_to_et(label_text(ctx, "SpacecraftClockStartCount"))
        return start + label_float(ctx, "ExposureDuration") / 2.0

    ik, pool = ctx.ikid, ctx.pool
    return frame_isd(ctx, sensor_name=label_text(ctx, "InstrumentId"),
                     focal_length=pool.require_float(f"INS{ik}_FOCAL_LENGTH"),
                     summing=label_float(ctx, "Binning", default=1.0),
                     distortion={"hyb2onc": {
                         "coefficients": pool.require_list(f"INS{ik}_OD_K", 3)}},
                     center_time=frame_time(ctx, recipe))
