"""Lunar Orbiter high and medium resolution cameras: ISIS LoHighCamera / LoMediumCamera.

Both: exposure time = UTC StartTime (no exposure offset); ISIS switches aberration
correction off for the instrument position (``SetAberrationCorrection("NONE")``), so
the light-time correction is NONE whatever the IK says. Focal length from the IK.

Focal-plane map: labels with fiducial measurements (FiducialSamples/Lines and their
X/YCoordinates in mm) get ISIS's LoCameraFiducialMap: an affine least-squares fit
x, y = f(sample, line), its inverse becoming ITRANSS/ITRANSL, the x axis reversed for
even instrument codes, with the detector origin at ISIS pixel (0, 0) (CSM -0.5); labels
with BoresightSample/Line use the IK's ITRANS and that boresight (ISIS pixels: CSM
- 0.5).

Distortion: the high resolution camera's LoHighDistortionMap is ``lunarorbiter``
(perspective factors, point of symmetry and OD_K [k0, k1] from the IK, as the camera
stage reads it). The medium camera's LoMediumDistortionMap (a radial polynomial in
detector pixels about the point of symmetry, in the undistorted radius) is our
``lomedium`` block: POINT_OF_SYMMETRY and OD_K of the IK (docs/distortion.md).

Look direction: both distortion maps are built with zDirection -1 (the cameras look
along -Z of their NAIF frames), so the ISD's focal length is -INS<ik>_FOCAL_LENGTH
(docs/conventions.md, "Look direction").
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...errors import LabelError
from .base import BuildContext, frame_time, label_text
from .frame_isd import frame_isd

__all__ = ["build", "KEYS", "DESCRIPTION", "fiducial_itrans"]

DESCRIPTION = "Lunar Orbiter 1-5 High / Medium Resolution Camera"
KEYS = [(f"Lunar Orbiter {n}", f"{kind} Resolution Camera") for n in range(1, 6)
        for kind in ("High", "Medium")]

_FIDUCIAL_KEYS = ("FiducialSamples", "FiducialLines", "FiducialXCoordinates",
                  "FiducialYCoordinates")


def fiducial_itrans(samples: Any, lines: Any, xs: Any, ys: Any, xdir: float
                    ) -> tuple[list[float], list[float]]:
    """ISIS LoCameraFiducialMap::CreateTrans: (ITRANSL, ITRANSS) from fiducials.

    Fits x, y = c0 + c1 sample + c2 line (least squares) and inverts that affine map;
    the x axis is reversed by ``xdir`` (-1 for even instrument codes).
    """
    s, ln = np.asarray(samples, float), np.asarray(lines, float)
    design = np.column_stack([np.ones_like(s), s, ln])
    cx = np.linalg.lstsq(design, np.asarray(xs, float), rcond=None)[0]
    cy = np.linalg.lstsq(design, np.asarray(ys, float), rcond=None)[0]
    forward = np.array([[cx[1], cx[2]], [cy[1], cy[2]]])
    inverse = np.linalg.inv(forward)
    offset = -inverse @ np.array([cx[0], cy[0]])
    itranss = [offset[0], inverse[0, 0] * xdir, inverse[0, 1]]
    itransl = [offset[1], inverse[1, 0] * xdir, inverse[1, 1]]
    return [float(v) for v in itransl], [float(v) for v in itranss]


def _fiducials(ctx: BuildContext
               ) -> tuple[list[float], list[float], list[float], list[float]] | None:
    if not all(k in ctx.instrument for k in _FIDUCIAL_KEYS):
        return None
    values = [ctx.instrument[k] for k in _FIDUCIAL_KEYS]
    if not all(isinstance(v, list) and len(v) == len(values[0]) >= 3 for v in values):
        raise LabelError(f"{ctx.path}: the fiducial keywords {', '.join(_FIDUCIAL_KEYS)} must "
                         "be lists of one length (at least 3); run lofixlabel again")
    samples, lines, xs, ys = ([float(x) for x in v] for v in values)
    return samples, lines, xs, ys


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a Lunar Orbiter ISD."""
    ik, pool = ctx.ikid, ctx.pool
    fiducials = _fiducials(ctx)
    if fiducials is not None:
        focal2pixel = fiducial_itrans(*fiducials, xdir=-1.0 if ik % 2 == 0 else 1.0)
        centre = (-0.5, -0.5)
    elif "BoresightSample" in ctx.instrument and "BoresightLine" in ctx.instrument:
        focal2pixel = (pool.require_list(f"INS{ik}_ITRANSL", 3),
                       pool.require_list(f"INS{ik}_ITRANSS", 3))
        centre = (float(ctx.instrument["BoresightLine"]) - 0.5,
                  float(ctx.instrument["BoresightSample"]) - 0.5)
    else:
        raise LabelError(f"{ctx.path}: neither fiducials nor BoresightSample/Line in the "
                         "Instrument group; Lunar Orbiter labels need one of them")

    if label_text(ctx, "InstrumentId").upper().startswith("HIGH"):
        persp = pool.require_list(f"INS{ik}_PERSPECTIVE_FACTORS", 2)
        symmetry = pool.require_list(f"INS{ik}_POINT_OF_SYMMETRY", 2)
        distortion: dict[str, Any] = {"lunarorbiter": {
            "perspective_x": persp[0], "perspective_y": persp[1],
            "center_point_x": symmetry[0], "center_point_y": symmetry[1],
            "coefficients": pool.require_list(f"INS{ik}_OD_K")[:2]}}
    else:
        distortion = {"lomedium": {
            "point_of_symmetry": pool.require_list(f"INS{ik}_POINT_OF_SYMMETRY", 2),
            "coefficients": pool.require_list(f"INS{ik}_OD_K", 3)}}

    def recipe() -> float:
        return ctx.source.utc_to_et(label_text(ctx, "StartTime"))

    out = frame_isd(ctx, sensor_name=label_text(ctx, "InstrumentId"),
                    focal_length=pool.require_float(f"INS{ik}_FOCAL_LENGTH"), summing=1.0,
                    distortion=distortion, center_time=frame_time(ctx, recipe),
                    detector_center=centre, focal2pixel=focal2pixel,
                    z_direction=-1.0)  # LoHigh/LoMediumDistortionMap: CameraDistortionMap(-1)
    out["_abcorr"] = "NONE"
    return out
