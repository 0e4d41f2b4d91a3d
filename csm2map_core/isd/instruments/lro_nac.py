"""LRO Narrow Angle Cameras (NACL, NACR): ISIS LroNarrowAngleCamera semantics.

Start time: CLOCK_ET of SpacecraftClockPrerollCount + ADDITIONAL_PREROLL lines +
CONSTANT_TIME_OFFSET; line rate LineExposureDuration (ms) x (1 + MULTIPLI_LINE_ERROR)
+ ADDITIVE_LINE_ERROR (not multiplied by the summing, unlike CTX); distortion
``lrolrocnac`` with [OD_K] (usgscsm's model is ISIS's LroNarrowAngleDistortionMap).

The spacecraft flies forwards or backwards depending on the season; as ale does for
usgscsm, focal2pixel_lines is negated when the along-track direction is reversed:
the J2000 velocity rotated into the NAC frame has a negative X (NACL; opposite sign
for NACR, which is mounted the other way round).
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from ..quaternions import quaternion_to_matrix
from .base import BuildContext, clock_et, label_float, label_text
from .line_scan_isd import line_scan_isd

__all__ = ["build", "KEYS", "DESCRIPTION", "spacecraft_direction", "along_track_direction"]

log = logging.getLogger(__name__)

DESCRIPTION = "LRO NAC (LUNAR RECONNAISSANCE ORBITER / NACL, NACR)"
KEYS = [("LUNAR RECONNAISSANCE ORBITER", "NACL"), ("LUNAR RECONNAISSANCE ORBITER", "NACR")]


def along_track_direction(quaternion: np.ndarray, constant_rotation: np.ndarray | None,
                         velocity: np.ndarray, right_camera: bool = False) -> float:
    """X of a J2000 velocity (km/s) in the NAC frame: pointing quaternion [w, x, y, z]
    J2000 -> first time-dependent frame, then the constant rotation; negated for NACR.
    Negative means the spacecraft flies backwards for this camera."""
    rotation = quaternion_to_matrix(np.asarray(quaternion, dtype=float))
    if constant_rotation is not None:
        rotation = np.asarray(constant_rotation, dtype=float).reshape(3, 3) @ rotation
    vx = float((rotation @ np.asarray(velocity, dtype=float))[0])
    return -vx if right_camera else vx


def spacecraft_direction(ctx: BuildContext, time: float) -> float | None:
    """:func:`along_track_direction` at the states nearest ``time`` (the table records,
    or kernels sampled there), or None when the position table has no velocities."""
    # tables: the whole table; kernels: a sample at ``time``
    position = ctx.source.instrument_position(np.array([time]))
    pointing = ctx.source.instrument_pointing(np.array([time]))
    if position.velocities is None:
        return None
    pos_i = int(np.argmin(np.abs(position.times - time)))
    rot_i = int(np.argmin(np.abs(pointing.times - time)))
    return along_track_direction(
        pointing.quaternions[rot_i], pointing.constant_rotation,
        position.velocities[pos_i], label_text(ctx, "InstrumentId").upper() == "NACR",
    )


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of an LRO NAC ISD."""
    pool, ik = ctx.pool, ctx.ikid
    line_rate = label_float(ctx, "LineExposureDuration") / 1000.0
    line_rate *= 1.0 + pool.require_float(f"INS{ik}_MULTIPLI_LINE_ERROR")
    line_rate += pool.require_float(f"INS{ik}_ADDITIVE_LINE_ERROR")
    start = clock_et(ctx, "SpacecraftClockPrerollCount")
    start += pool.require_float(f"INS{ik}_ADDITIONAL_PREROLL") * line_rate
    start += pool.require_float(f"INS{ik}_CONSTANT_TIME_OFFSET")

    itransl = pool.require_list(f"INS{ik}_ITRANSL", 3)
    direction = spacecraft_direction(ctx, start + (ctx.alpha.line_start - 0.5) * line_rate)
    if direction is None:
        log.warning("%s: no velocities in InstrumentPosition; assuming LRO flies forwards",
                    ctx.path)
    elif direction < 0:
        itransl = [-v for v in itransl]
    name = label_text(ctx, "InstrumentName", default="LUNAR RECONNAISSANCE ORBITER NARROW "
                      "ANGLE CAMERA " + ("RIGHT" if ik == -85610 else "LEFT"))
    return line_scan_isd(
        ctx,
        sensor_name=name,
        start_et=start,
        line_rate=line_rate,
        summing=label_float(ctx, "SpatialSumming", default=1.0),
        first_sample=label_float(ctx, "SampleFirstPixel", default=0.0),
        focal_length=pool.require_float(f"INS{ik}_FOCAL_LENGTH"),
        distortion={"lrolrocnac": {"coefficients": [pool.require_float(f"INS{ik}_OD_K")]}},
        focal2pixel_lines=itransl,
    )
