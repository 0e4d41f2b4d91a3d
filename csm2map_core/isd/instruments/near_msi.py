"""NEAR Shoemaker Multi-Spectral Imager (MSI): ISIS MsiCamera semantics.

Exposure centre: the clock count SpacecraftClockStartCount (dots removed, as ISIS does
for older labels) + ExposureDuration (ms) / 2. Focal-plane origin
INS<ik>_BORESIGHT_SAMPLE/LINE (ISIS pixels: CSM - 0.5). RadialDistortionMap with
INS<ik>_K1: u = d (1 + K1 r^2), usgscsm ``radial`` [0, -K1, 0].
"""

from __future__ import annotations

from typing import Any

from .base import BuildContext, frame_time, label_float, label_text
from .frame_isd import frame_isd

__all__ = ["build", "KEYS", "DESCRIPTION"]

DESCRIPTION = "NEAR Shoemaker MSI (NEAR EARTH ASTEROID RENDEZVOUS / MSI)"
KEYS = [("NEAR EARTH ASTEROID RENDEZVOUS", "MSI"), ("NEAR SHOEMAKER", "MSI")]


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a NEAR MSI ISD."""
    ik, pool = ctx.ikid, ctx.pool

    def recipe() -> float:
        count = label_text(ctx, "SpacecraftClockStartCount").replace(".", "")
        return ctx.source.clock_to_et(count) + label_float(ctx, "ExposureDuration") / 2000.0

    k1 = pool.require_float(f"INS{ik}_K1")
    return frame_isd(ctx, sensor_name="MULTI-SPECTRAL IMAGER",
                     focal_length=pool.require_float(f"INS{ik}_FOCAL_LENGTH"), summing=1.0,
                     distortion={"radial": {"coefficients": [0.0, -k1, 0.0]}},
                     center_time=frame_time(ctx, recipe))
