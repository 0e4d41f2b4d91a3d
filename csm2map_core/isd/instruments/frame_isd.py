"""Frame (framing) cameras: the shared ISD keys, and a generic builder.

ISIS's CameraFocalPlaneMap puts the boresight at ISIS detector pixel
(BORESIGHT_SAMPLE, BORESIGHT_LINE); in CSM that is half a pixel less on both axes
(REFERENCE §10). ISIS caches a framing camera's SPICE at one time, the middle of the
exposure, so the table time is the centre time.

The generic builder serves frame cameras whose NaifKeywords hold the focal-plane
constants (INS<code>_FOCAL_LENGTH, _ITRANSS, _ITRANSL, _BORESIGHT_SAMPLE/LINE) and
whose distortion, if any, is ISIS's default polynomial OD_K (CameraDistortionMap:
undistorted = distorted (1 - (k0 + k1 r^2 + k2 r^4)), which is usgscsm's ``radial``).
"""

from __future__ import annotations

from typing import Any

from .base import FRAME, BuildContext, frame_detector, label_float, label_text

__all__ = ["frame_isd", "build", "accepts", "DESCRIPTION"]

DESCRIPTION = ("frame cameras whose cube has NaifKeywords with INS<code>_FOCAL_LENGTH, "
               "_ITRANSS, _ITRANSL, _BORESIGHT_SAMPLE/LINE and SPICE cached at one time")


def frame_isd(ctx: BuildContext, *, sensor_name: str, focal_length: float, summing: float,
              distortion: dict[str, Any], detector_center: tuple[float, float] | None = None,
              focal_code: int | None = None) -> dict[str, Any]:
    """Camera keys of a frame ISD (times in s, focal length in mm).

    ``detector_center`` (CSM line, sample) replaces the IK boresight; ``focal_code`` is
    the NAIF code whose ITRANSS/ITRANSL the focal plane uses (default the instrument's).
    """
    ik, pool = ctx.ikid, ctx.pool
    code = ik if focal_code is None else focal_code
    times = ctx.pointing.times
    if detector_center is None:
        detector_center = (pool.require_float(f"INS{ik}_BORESIGHT_LINE") - 0.5,
                           pool.require_float(f"INS{ik}_BORESIGHT_SAMPLE") - 0.5)
    out: dict[str, Any] = {
        "name_model": FRAME,
        "name_sensor": sensor_name,
        "center_ephemeris_time": float(times[0]) if times.size == 1
        else float((times[0] + times[-1]) / 2.0),
        "focal_length_model": {"focal_length": focal_length},
        "detector_center": {"line": detector_center[0], "sample": detector_center[1]},
        "focal2pixel_lines": pool.require_list(f"INS{code}_ITRANSL", 3),
        "focal2pixel_samples": pool.require_list(f"INS{code}_ITRANSS", 3),
        "optical_distortion": distortion,
    }
    out.update(frame_detector(ctx, summing))
    return out


def _summing(ctx: BuildContext) -> float:
    for key in ("Summing", "SpatialSumming", "SummingMode"):
        if key in ctx.instrument:
            return label_float(ctx, key)
    return 1.0


def accepts(ctx: BuildContext) -> bool:
    """True when the cube looks like a frame camera the generic builder can describe."""
    if "LineExposureDuration" in ctx.instrument or ctx.pointing.times.size != 1:
        return False
    if "NaifFramelets" in ctx.instrument or "Framelets" in ctx.instrument:
        return False
    return all(
        f"INS{ctx.ikid}_{k}" in ctx.pool
        for k in ("FOCAL_LENGTH", "ITRANSS", "ITRANSL", "BORESIGHT_SAMPLE", "BORESIGHT_LINE")
    )


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a generic frame-camera ISD."""
    ik = ctx.ikid
    key = f"INS{ik}_OD_K"
    coefficients = [0.0, 0.0, 0.0]
    if key in ctx.pool:
        coefficients = (ctx.pool.require_list(key) + [0.0, 0.0, 0.0])[:3]
    return frame_isd(
        ctx,
        sensor_name=label_text(ctx, "InstrumentId"),
        focal_length=ctx.pool.require_float(f"INS{ik}_FOCAL_LENGTH"),
        summing=_summing(ctx),
        distortion={"radial": {"coefficients": coefficients}},
    )
