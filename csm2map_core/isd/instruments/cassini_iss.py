"""Cassini ISS narrow and wide angle cameras: ISIS IssNACamera / IssWACamera semantics.

Focal length per filter pair, ``INS<ik>_<F1>_<F2>_FOCAL_LENGTH`` (BandBin FilterName
``CL1/UV3`` -> ``CL1_UV3``); pointing of the frame ``INS_<ik>_FRAME_ID`` of the ISIS
addendum (14082360 for the NAC: ISIS's camera frame, turned 180 degrees from NAIF's);
exposure centre = UTC StartTime + ExposureDuration (ms) / 2; summing SummingMode;
focal-plane origin INS<ik>_BORESIGHT_SAMPLE/LINE (ISIS pixels: CSM - 0.5);
RadialDistortionMap with INS<ik>_K1, u = d (1 + K1 r^2): ``radial`` [0, -K1, 0].
"""

from __future__ import annotations

from typing import Any

from .base import BuildContext, frame_time, label_float, label_text
from .frame_isd import frame_isd

__all__ = ["build", "KEYS", "DESCRIPTION"]

DESCRIPTION = "Cassini ISS NAC, WAC (Cassini-Huygens / ISSNA, ISSWA)"
KEYS = [(sc, cam) for sc in ("Cassini-Huygens", "CASSINI ORBITER")
        for cam in ("ISSNA", "ISSWA")]


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a Cassini ISS ISD."""
    ik, pool = ctx.ikid, ctx.pool
    band = ctx.cube.group("BandBin") or {}
    filters = str(band.get("FilterName", "")).strip().upper().replace("/", "_")
    k1 = pool.require_float(f"INS{ik}_K1")

    def recipe() -> float:
        start = ctx.source.utc_to_et(label_text(ctx, "StartTime"))
        return start + label_float(ctx, "ExposureDuration") / 2000.0

    out = frame_isd(ctx, sensor_name=label_text(ctx, "InstrumentId"),
                    focal_length=pool.require_float(f"INS{ik}_{filters}_FOCAL_LENGTH"),
                    summing=label_float(ctx, "SummingMode", default=1.0),
                    distortion={"radial": {"coefficients": [0.0, -k1, 0.0]}},
                    center_time=frame_time(ctx, recipe))
    out["_sensor_frame"] = int(pool.require_float(f"INS_{ik}_FRAME_ID"))
    return out
