"""Native framing-camera model, equivalent to usgscsm's UsgsAstroFrameSensorModel.

One exposure: the sensor position (``instrument_position``, one record, rotated into the
body frame at its time) and the sensor -> body rotation
``body(t) * inverse(constant * pointing(t))`` at the single pointing time; an ISD with
several records (beyond usgscsm) is interpolated at ``center_ephemeris_time`` as the line
scanner interpolates (see ``_exposure_state``). A pixel (line,
sample) becomes detector coordinates ``line * summing + starting_line`` (likewise for
samples), focal-plane mm through the inverse iTrans about ``detector_center``, is
undistorted, and looks along (x, y, f) in the camera frame (usgscsm's frame convention),
f the ISD's focal length with its sign: negative for a camera that looks along -Z, as
ISIS's zDirection -1 cameras do (docs/conventions.md, "Look direction").
``ground_to_image`` is the exact collinearity inverse plus the distortion model.

What numba compiles for a job: ``_rays_kernel`` (image -> look vectors) and
``_g2i_kernel`` (ground -> image), each once, for the camera's distortion model (its
kernel tag, :func:`.distortion.kernel_tag`), with the focal-plane maps and that model's
functions as callees; the arrays they get are C-contiguous float64 (read-only state,
writable outputs), one type each.
"""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np

from ..isd.quaternions import quaternion_to_matrix
from ..jit import ngjit
from .base import (
    P_F,
    NativeSensorModel,
    focal_to_pixel,
    frozen_array,
    pixel_to_focal,
)
from .distortion import apply_one, remove_one
from .isd_access import IsdReader
from .linescan import (
    _positions,
    _state,
    _sun_at,
    _sun_table,
    body_rotation_at,
    sensor_to_body_table,
    trajectory,
)

__all__ = ["FrameModel"]

log = logging.getLogger(__name__)


@ngjit
def _rays_kernel(lines, samples, R, P, dkind, dcoef, disis, zs, out_look):
    f = P[P_F]
    for i in range(lines.size):
        x, y = pixel_to_focal(lines[i], samples[i], P)
        ux, uy = remove_one(x, y, dkind, dcoef, disis, f)
        for j in range(3):
            out_look[i, j] = zs * (R[j, 0] * ux + R[j, 1] * uy + R[j, 2] * f)


@ngjit
def _g2i_kernel(ground, S, R, P, dkind, dcoef, disis, zs, out):
    f = P[P_F]
    for i in range(ground.shape[0]):
        bx = ground[i, 0] - S[0]
        by = ground[i, 1] - S[1]
        bz = ground[i, 2] - S[2]
        cx = R[0, 0] * bx + R[1, 0] * by + R[2, 0] * bz
        cy = R[0, 1] * bx + R[1, 1] * by + R[2, 1] * bz
        cz = R[0, 2] * bx + R[1, 2] * by + R[2, 2] * bz
        if cz * f * zs <= 0.0:  # behind the camera (it looks along zs * z for f > 0)
            out[i, 0] = math.nan
            out[i, 1] = math.nan
            continue
        ux = f * cx / cz
        uy = f * cy / cz
        dx, dy = apply_one(ux, uy, dkind, dcoef, disis, f)
        out[i, 0], out[i, 1] = focal_to_pixel(dx, dy, P)


def _exposure_state(reader: IsdReader,
                    center: float) -> tuple[float, np.ndarray, np.ndarray]:
    """Time, body-fixed sensor position (m) and sensor -> body rotation of the exposure.

    One record (usgscsm's frame ISD): that record, at its own time. Several records (an
    extension; usgscsm's frame model refuses them, ale's New Horizons MVIC framing ISD has
    129): the line scanner's state at ``center_ephemeris_time``, i.e. Lagrange positions
    and normalised Lagrange quaternions on the uniformly resampled tables.
    """
    pt, pp, _ = _positions(reader, "instrument_position")
    union, q = sensor_to_body_table(reader)
    if pt.size == 1 and union.size == 1:
        return float(pt[0]), body_rotation_at(reader, pt)[0] @ pp[0], quaternion_to_matrix(q[0])
    st = trajectory(reader, center)
    position, rotation = np.empty(3), np.empty((3, 3))
    _state(0.0, st["_pos"], st["_t0e"], st["_dte"], st["_quat"], st["_t0q"], st["_dtq"],
           st["_qorder"], position, np.empty(12), rotation)
    log.debug("frame %s: state interpolated at the centre time from %d position and %d "
              "pointing records", reader.name, pt.size, union.size)
    return center, position, rotation


class FrameModel(NativeSensorModel):
    """usgscsm-compatible framing camera built from an ISD (see the module docstring)."""

    kind = "frame"
    _root = "minus"
    #: exposure (centre) time, s past J2000
    exposure_time: float
    # The numba kernels' state, set in __init__: sensor position, rotation, focal plane
    _S: np.ndarray
    _R: np.ndarray

    def __init__(self, reader: IsdReader) -> None:
        super().__init__(reader)
        time, position, rotation = _exposure_state(reader, self.center_time)
        self._set_exposure(time, position, rotation, _sun_table(reader))

    def _set_exposure(self, time: float, position: np.ndarray, rotation: np.ndarray,
                      sun: Any) -> None:
        """The exposure: body-fixed position (m), sensor -> body rotation, the sun."""
        self._set("_S", frozen_array(position))
        self._set("exposure_time", time)
        self._set("_R", frozen_array(rotation))
        self._set_optics(sun)
        # usgscsm intersects its ray R (x, y, f) with root (-B - sqrt(D)) / 2A. Where that
        # ray points away from the body (an ISD whose camera axis is reversed: ale's ISDs
        # of the cameras ISIS builds looking along -Z) that is the far-side crossing of our
        # body-pointing ray; we keep usgscsm's answer. ellipsoid="triaxial" takes the near
        # side (ISIS).
        self._set("_root", "minus" if self._zsign > 0 else "plus")
        if self._zsign < 0:
            log.warning("%s: the rays R (x, y, f) point away from the body and are followed "
                        "back to it; where ISIS's camera looks along -Z (Apollo Metric, "
                        "Lunar Orbiter, LORRI) its ray is R (x, y, -f) and this image comes "
                        "out turned 180 degrees against cam2map's: give the ISD the focal "
                        "length -f (docs/conventions.md, \"Look direction\")", self.name)

    def _rays(self, line: np.ndarray, sample: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        look = np.empty((line.size, 3))
        _rays_kernel(np.ascontiguousarray(line), np.ascontiguousarray(sample), self._R,
                     self._P, self._dkind, self._dcoef, self._disis, self._zsign, look)
        pos = np.broadcast_to(self._S, look.shape).copy()
        return pos, look

    def line_time(self, line: Any) -> np.ndarray:
        """Ephemeris time (s) of the exposure: the ISD's ``center_ephemeris_time``."""
        arr = np.asarray(line, dtype=np.float64)
        return np.full(arr.shape, self.center_time)

    def ground_to_image(self, xyz: Any, tolerance: float = 1e-6) -> np.ndarray:
        """Body-fixed xyz (N, 3) m -> CSM [line, sample] (N, 2); NaN behind the camera.

        Closed form; ``tolerance`` is accepted for interface parity (the distortion
        inversion always runs to ~1e-13 mm).
        """
        g = self._ground(xyz)
        self._check_tolerance(tolerance)
        out = np.empty((g.shape[0], 2))
        _g2i_kernel(g, self._S, self._R, self._P, self._dkind, self._dcoef, self._disis,
                    self._zsign, out)
        return out

    def sun_position(self, line: Any = None) -> np.ndarray:
        """Body-fixed sun position (1, 3) m at the exposure time."""
        return _sun_at(self._sun, np.array([self.center_time]))
