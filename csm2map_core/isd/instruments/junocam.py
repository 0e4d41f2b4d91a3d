"""Juno JunoCam: ISIS JunoCamera semantics, one framelet per cube.

Exposure centre of framelet FrameNumber: the clock count SpacecraftClockStartCount +
INS<ik>_START_TIME_BIAS + (FrameNumber - 1) (InterFrameDelay + INS<ik>_INTERFRAME_DELTA)
+ ExposureDuration (ms) / 2. Focal-plane origin INS<ik>_BORESIGHT_SAMPLE/LINE (ISIS
pixels: CSM - 0.5); the framelet starts at ISIS detector line INS<filter>_FILTER_OFFSET
(the filter code is BandBin NaifIkCode), CSM that - 1; summing SummingMode.

Distortion, JunoDistortionMap: distorted = undistorted (1 + k0 + k1 r^2 + k2 r^4) with
k1 = DISTORTION_K1 / pitch^2, k2 = DISTORTION_K2 / pitch^4 (the IK's are per pixel).
That is usgscsm's ``radtan`` (OpenCV: on coordinates / focal length) with
[k1 f^2, k2 f^4, 0, 0, 0], exactly, as long as k0 is 0.
"""

from __future__ import annotations

from typing import Any

from ...errors import KernelError, LabelError
from .base import BuildContext, frame_time, label_float, label_text
from .frame_isd import frame_isd

__all__ = ["build", "KEYS", "DESCRIPTION"]

DESCRIPTION = "Juno JunoCam (JUNO / JNC)"
KEYS = [("JUNO", "JNC"), ("JUNO", "JUNOCAM")]


def _filter_code(ctx: BuildContext) -> int:
    code = (ctx.cube.group("BandBin") or {}).get("NaifIkCode")
    if isinstance(code, list):
        code = code[0]
    if code is None:
        raise LabelError(f"{ctx.path}: BandBin NaifIkCode (the JunoCam filter) is missing")
    return int(code)


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a JunoCam framelet ISD."""
    ik, pool = ctx.ikid, ctx.pool
    f = pool.require_float(f"INS{ik}_FOCAL_LENGTH")
    pitch = pool.require_float(f"INS{ik}_PIXEL_PITCH")
    k0 = float(pool.get(f"INS{ik}_DISTORTION_K0", 0.0))
    if k0 != 0.0:
        raise KernelError(f"{ctx.path}: INS{ik}_DISTORTION_K0 = {k0} is not 0; usgscsm's models "
                          "cannot carry JunoCam's scale term")
    k1 = pool.require_float(f"INS{ik}_DISTORTION_K1") / pitch**2
    k2 = pool.require_float(f"INS{ik}_DISTORTION_K2") / pitch**4
    offset = pool.require_float(f"INS{_filter_code(ctx)}_FILTER_OFFSET")

    def recipe() -> float:
        start = ctx.source.clock_to_et(label_text(ctx, "SpacecraftClockStartCount"))
        step = (label_float(ctx, "InterFrameDelay")
                + pool.require_float(f"INS{ik}_INTERFRAME_DELTA"))
        frame = start + pool.require_float(f"INS{ik}_START_TIME_BIAS")
        frame += (label_float(ctx, "FrameNumber") - 1.0) * step
        return frame + label_float(ctx, "ExposureDuration") / 2000.0

    summing = label_float(ctx, "SummingMode", default=1.0)
    return frame_isd(ctx, sensor_name="JUNO EPO CAMERA", focal_length=f,
                     summing=summing if summing > 0 else 1.0,
                     distortion={"radtan": {"coefficients": [k1 * f**2, k2 * f**4, 0.0, 0.0,
                                                             0.0]}},
                     center_time=frame_time(ctx, recipe), first_line=offset - 1.0)
