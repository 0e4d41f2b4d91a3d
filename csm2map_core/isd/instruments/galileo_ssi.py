"""Galileo Solid State Imaging (SSI): ISIS SsiCamera semantics.

Focal length and K1: the _COVER values before 1994-04-01 (the protective cover was
on), the plain ones after. ISIS's RadialDistortionMap maps distorted to undistorted
as u = d (1 + K1 r^2); usgscsm's ``radial`` does u = d (1 - (c0 + c1 r^2 + c2 r^4)),
so the coefficients are [0, -K1, 0] (ale writes [K1], a constant term, which means
almost no distortion). Summing from the Instrument group's Summing. Exposure time: the
label's StartTime, the shutter centre (ISIS 9's SsiCamera; some ISIS 3-8 versions took the
clock count SpacecraftClockStartCount instead, 1.25 s earlier for E6I0032; ISIS 3.1's
tables, as in the 5165r cube, hold the StartTime).
"""

from __future__ import annotations

from typing import Any

from .base import BuildContext, frame_time, label_float, label_text
from .frame_isd import frame_isd

__all__ = ["build", "KEYS", "DESCRIPTION", "COVER_REMOVED"]

DESCRIPTION = "Galileo SSI (Galileo Orbiter / SOLID STATE IMAGING SYSTEM)"
KEYS = [("GALILEO ORBITER", "SOLID STATE IMAGING SYSTEM"), ("GALILEO ORBITER", "SSI")]

#: ISIS SsiCamera's switch date (UTC) from cover-on to cover-off constants.
COVER_REMOVED = "1994-04-01T00:00:00"


def _start_time(ctx: BuildContext) -> float:
    return ctx.source.utc_to_et(label_text(ctx, "StartTime"))


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a Galileo SSI ISD."""
    ik, pool = ctx.ikid, ctx.pool
    start = label_text(ctx, "StartTime").replace(" ", "T")
    suffix = "_COVER" if start[:19] < COVER_REMOVED else ""
    k1 = pool.require_float(f"INS{ik}_K1{suffix}")
    return frame_isd(
        ctx,
        sensor_name=label_text(ctx, "InstrumentId"),
        focal_length=pool.require_float(f"INS{ik}_FOCAL_LENGTH{suffix}"),
        summing=label_float(ctx, "Summing", default=1.0),
        distortion={"radial": {"coefficients": [0.0, -k1, 0.0]}},
        center_time=frame_time(ctx, lambda: _start_time(ctx)),
    )
