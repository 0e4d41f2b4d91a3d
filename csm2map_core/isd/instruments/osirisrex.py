"""OSIRIS-REx cameras: OCAMS MapCam (ISIS OsirisRexOcamsCamera) and the TAGCAMS
navigation cameras NavCam, NFTCam, StowCam (ISIS OsirisRexTagcamsCamera).

Both put the detector origin at ``INS<code>_CCD_CENTER + 1`` (ISIS pixels; CSM =
CCD_CENTER + 0.5) and take the focal-plane map from the instrument's ITRANSS/ITRANSL.

MapCam (OsirisRexDistortionMap): distorted = u + dr(r) (u - c), dr = k0 + k1 r +
k2 r^2 + k3 r^3 + k4 r^4 with r = |u - c| in undistorted mm, OD_K_<filter> and centre
``c`` from OD_CENTER_<filter>: ISIS computes ``x0 = (center[1] - sample origin) *
pitch`` and ``y0 = (center[0] - line origin) * pitch`` (we keep its pairing), pitch =
PIXEL_SIZE (um) / 1000. usgscsm has no such model: the ISD names it ``ocams``.

TAGCAMS (OsirisRexTagcamsDistortionMap, DISTORTION_MODEL = OPENCV): OpenCV's radial
and tangential model on x' = (sample - cx) pitch / f, y' = (line - cy) pitch / f, whose
result scales by OD_F (1 + OD_A T) (pixels; T = CameraHeadTemperature) about the
optical centre OD_C (ISIS pixels): the whole chain is relative to OD_C, so the
boresight is OD_C, and it is usgscsm's ``radtan`` on (x, y) / f = (x', -y') (the
TAGCAMS focal-plane y runs against the line: TRANSY = (0, 0, -pitch), which flips the
sign of p1) followed by the OD_F scale, which goes into focal2pixel. The focal length
is INS<code>_FOCAL_LENGTH x 1000 (metres), the pitch PIXEL_SIZE / 1000 (um).

Exposure time (both): the clock count SpacecraftClockStartCount plus half the
ExposureDuration (ms for MapCam, s for the TAGCAMS, as each ISIS camera reads it).
"""

from __future__ import annotations

import math
from typing import Any

from ...errors import UnsupportedInstrumentError
from .base import BuildContext, clock_et, frame_time, label_float, label_text
from .frame_isd import frame_isd

__all__ = ["build", "KEYS", "DESCRIPTION", "BINNING"]

DESCRIPTION = "OSIRIS-REx MapCam, NavCam, NFTCam, StowCam (OSIRIS-REX / MapCam, NAVCam, NFTCam)"
KEYS = [("OSIRIS-REX", "MapCam"), ("OSIRIS-REX", "NAVCam"), ("OSIRIS-REX", "NFTCam"),
        ("OSIRIS-REX", "StowCam")]

#: TAGCAMS Binning keyword -> summing (OsirisRexTagcamsCamera: 2 -> 2, 4 -> 4, else
#: (Binning - 14)^2; 0 means none).
BINNING = {0: 1.0, 2: 2.0, 4: 4.0}


def _ccd_center(ctx: BuildContext, code: int) -> tuple[float, float]:
    """CSM (line, sample) of ISIS's detector origin CCD_CENTER + 1."""
    sample, line = ctx.pool.require_list(f"INS{code}_CCD_CENTER", 2)
    return line + 0.5, sample + 0.5


def _mapcam(ctx: BuildContext) -> dict[str, Any]:
    ik, pool = ctx.ikid, ctx.pool
    band_bin = ctx.cube.group("BandBin") or {}
    flt = str(band_bin.get("FilterName", "UNKNOWN")).strip().upper()
    suffix = "" if flt == "UNKNOWN" else f"_{flt}"
    pitch = pool.require_float(f"INS{ik}_PIXEL_SIZE") / 1000.0
    line0, sample0 = _ccd_center(ctx, ik)
    center = pool.require_list(f"INS{ik}_OD_CENTER{suffix}", 2)
    # ISIS origins are 1-based pixels: CSM + 0.5
    x0 = (center[1] - (sample0 + 0.5)) * pitch
    y0 = (center[0] - (line0 + 0.5)) * pitch
    return frame_isd(
        ctx,
        sensor_name=label_text(ctx, "InstrumentId"),
        focal_length=pool.require_float(f"INS{ik}_FOCAL_LENGTH"),
        summing=1.0,
        distortion={"ocams": {"coefficients": pool.require_list(f"INS{ik}_OD_K{suffix}", 5),
                              "center_x": x0, "center_y": y0}},
        center_time=_center_time(ctx, 1000.0),
        detector_center=(line0, sample0),
    )


def _tagcams(ctx: BuildContext) -> dict[str, Any]:
    ik, pool = ctx.ikid, ctx.pool
    model = str(pool.require(f"INS{ik}_DISTORTION_MODEL")).strip().upper()
    if model != "OPENCV":
        raise UnsupportedInstrumentError(
            f"{ctx.path}: INS{ik}_DISTORTION_MODEL = {model}; only the OPENCV model of the "
            "TAGCAMS is supported; pass an ISD made elsewhere with --isd")
    k = pool.require_list(f"INS{ik}_OPENCV_OD_K")
    if any(k[3:6]):
        raise UnsupportedInstrumentError(
            f"{ctx.path}: INS{ik}_OPENCV_OD_K has rational terms k4..k6 {k[3:6]}, which "
            "usgscsm's radtan model cannot hold; pass an ISD made elsewhere with --isd")
    p1, p2 = pool.require_list(f"INS{ik}_OPENCV_OD_P", 2)
    fx, fy = pool.require_list(f"INS{ik}_OPENCV_OD_F", 2)
    cx, cy = pool.require_list(f"INS{ik}_OPENCV_OD_C", 2)
    scale = 1.0 + pool.require_float(f"INS{ik}_OPENCV_OD_A") * label_float(
        ctx, "CameraHeadTemperature", default=0.0)
    focal = pool.require_float(f"INS{ik}_FOCAL_LENGTH") * 1000.0
    binning = int(label_float(ctx, "Binning", default=0.0))
    summing = BINNING.get(binning, float((binning - 14) ** 2))
    # pixels per mm of usgscsm's distorted focal plane: OD_F (1 + OD_A T) / f, with the
    # axis signs of the IK's focal-plane map
    itransl = [math.copysign(fy * scale / focal, v) if v else 0.0
               for v in pool.require_list(f"INS{ik}_ITRANSL", 3)[1:]]
    itranss = [math.copysign(fx * scale / focal, v) if v else 0.0
               for v in pool.require_list(f"INS{ik}_ITRANSS", 3)[1:]]
    return frame_isd(
        ctx,
        sensor_name=label_text(ctx, "InstrumentId"),
        focal_length=focal,
        summing=summing,
        distortion={"radtan": {"coefficients": [k[0], k[1], -p1, p2, k[2]]}},
        center_time=_center_time(ctx, 1.0),
        detector_center=(cy - 0.5, cx - 0.5),
        focal2pixel=([0.0, *itransl], [0.0, *itranss]),
    )


def _center_time(ctx: BuildContext, per_second: float) -> float:
    return frame_time(ctx, lambda: clock_et(ctx, "SpacecraftClockStartCount")
                      + label_float(ctx, "ExposureDuration") / per_second / 2.0)


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of an OSIRIS-REx camera ISD."""
    if label_text(ctx, "InstrumentId").upper() == "MAPCAM":
        return _mapcam(ctx)
    return _tagcams(ctx)
