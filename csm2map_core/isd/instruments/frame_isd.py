"""Frame (framing) cameras: the shared ISD keys, and a generic builder.

ISIS's CameraFocalPlaneMap puts the boresight at ISIS detector pixel (BORESIGHT_SAMPLE,
BORESIGHT_LINE); in CSM that is half a pixel less on both axes (docs/conventions.md,
"Pixel origins"). ISIS caches a framing camera's SPICE at one time, the middle of the
exposure, so the table time is the centre time.

The generic builder serves frame cameras whose NaifKeywords hold the focal-plane
constants (INS<code>_FOCAL_LENGTH, _ITRANSS, _ITRANSL, _BORESIGHT_SAMPLE/LINE) and
whose distortion, if any, is ISIS's default polynomial OD_K (CameraDistortionMap:
undistorted = distorted (1 - (k0 + k1 r^2 + k2 r^4)), which is usgscsm's ``radial``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ...errors import UnsupportedInstrumentError
from .base import (
    FRAME,
    BuildContext,
    focal_plane_keys,
    frame_detector,
    frame_time,
    label_float,
    label_text,
)

__all__ = ["frame_isd", "build", "accepts", "DESCRIPTION"]

DESCRIPTION = ("frame cameras whose cube has NaifKeywords with INS<code>_FOCAL_LENGTH, "
               "_ITRANSS, _ITRANSL, _BORESIGHT_SAMPLE/LINE and SPICE cached at one time")


def _no_recipe(ctx: BuildContext) -> Any:
    def recipe() -> float:
        raise UnsupportedInstrumentError(
            f"{ctx.path}: this frame camera's driver knows no exposure time from the label; "
            "build its ISD from the cube's SPICE tables (spiceinit attach=true)")
    return recipe


def frame_isd(ctx: BuildContext, *, sensor_name: str, focal_length: float, summing: float,
              distortion: dict[str, Any], center_time: float | None = None,
              detector_center: Sequence[float] | None = None,
              focal2pixel: tuple[Sequence[float], Sequence[float]] | None = None,
              first_sample: float = 0.0, first_line: float = 0.0,
              z_direction: float = 1.0) -> dict[str, Any]:
    """Camera keys of a frame ISD (times in s, focal length in mm).

    ``center_time``: the exposure time (default: the one spiceinit cached, table route
    only); ``detector_center``: CSM (line, sample) of the boresight (default
    INS<ik>_BORESIGHT_LINE/SAMPLE - 0.5, ISIS's focal-plane origin); ``focal2pixel``:
    (lines, samples) coefficients (default INS<ik>_ITRANSL / _ITRANSS); ``first_sample``
    / ``first_line``: CSM detector pixel of the image's first pixel edge (subframes);
    ``z_direction``: the zDirection ISIS's distortion map gives the camera (-1 where it
    looks along -Z): the ISD's focal length is ``z_direction * focal_length``, ISIS's
    UndistortedFocalPlaneZ, so that usgscsm's ray R (x, y, f) is ISIS's
    (docs/conventions.md, "Look direction").
    """
    ik, pool = ctx.ikid, ctx.pool
    if center_time is None:
        center_time = frame_time(ctx, _no_recipe(ctx))
    if detector_center is None:
        detector_center = (pool.require_float(f"INS{ik}_BORESIGHT_LINE") - 0.5,
                           pool.require_float(f"INS{ik}_BORESIGHT_SAMPLE") - 0.5)
    if focal2pixel is None:
        focal2pixel = (pool.require_list(f"INS{ik}_ITRANSL", 3),
                       pool.require_list(f"INS{ik}_ITRANSS", 3))
    out: dict[str, Any] = {
        "name_model": FRAME,
        "name_sensor": sensor_name,
        "center_ephemeris_time": float(center_time),
    }
    out.update(focal_plane_keys(z_direction * focal_length, detector_center, focal2pixel,
                                 distortion))
    out.update(frame_detector(ctx, summing, first_sample, first_line))
    return out


def _summing(ctx: BuildContext) -> float:
    for key in ("Summing", "SpatialSumming", "SummingMode"):
        if key in ctx.instrument:
            return label_float(ctx, key)
    return 1.0


def accepts(ctx: BuildContext) -> bool:
    """True when the cube looks like a frame camera the generic builder can describe."""
    if ctx.pointing is None:  # the kernel route: no cached exposure time to rely on
        return False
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
