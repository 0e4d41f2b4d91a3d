"""Native push-frame model, equivalent to usgscsm's UsgsAstroPushFrameSensorModel (LRO WAC,
THEMIS VIS): a stack of framelets, each a short frame exposed at its own time.

State as the line scanner's (``linescan.trajectory``): positions resampled to max(n, 25)
nodes, the sensor -> body rotation SLERP-resampled, both read by Lagrange interpolation.

Framelets: H = (framelet_height - num_lines_overlap) // detector_line_summing image lines
each (usgscsm's integer arithmetic), N = lines // H of them, lines = (image_lines //
framelet_height) (framelet_height - num_lines_overlap). Image line l lies in framelet
f = int(l / H) (reversed: N - 1 - f when ``framelet_order_reversed``), exposed at
``starting_ephemeris_time + exposure_duration / 2 + f interframe_delay``; its line within
the framelet is fmod(l, H) (H minus that when ``framelets_flipped``) plus half the
overlap, which goes through the detector map (summing, starting line, iTrans) as a frame
camera's line does. Rays, distortion and the ellipsoid are the line scanner's (look
(-x, -y, -f), the root of smaller magnitude).

``ground_to_image`` is usgscsm's: at most 20 secant steps over whole framelets on the
ground point's distance (in lines, undistorted) from the framelet's middle line, from the
first and last framelets, clipped to 0 ... N; then the point's line and sample in that
framelet, closed form with the inverse distortion. Two departures from usgscsm, both so
that the answer is an image point of the ground point: usgscsm adds the framelet's first
line to the detector line without undoing ``framelets_flipped`` (we undo it), and its
framelet choice, made on undistorted lines, can leave the distorted point off that
framelet's lines (seen at the edges of LRO WAC UV, 1 px off; we then take the neighbour
framelet that holds it, nearer its middle). Framelets overlap on the ground:
a point seen by two comes back in the framelet whose middle it is nearer (as in usgscsm),
which for an image point in the outer part of its framelet is another image point of the
same ground point.
"""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np

from ..jit import ngjit
from .base import SensorModel, frozen_array
from .distortion import RADIAL
from .isd_access import IsdReader
from .linescan import LineScanModel, _detector, _rays_kernel, _sun_table, trajectory

__all__ = ["PushFrameModel"]

log = logging.getLogger(__name__)

_MAX_FRAMELET_STEPS = 20  # usgscsm's groundToImage
#: Layout of the framelet geometry vector: H, N, flipped, half the overlap.
_F_H, _F_N, _F_FLIP, _F_HALF_OVERLAP = 0, 1, 2, 3


@ngjit
def _frame_distance(f, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P, zs, adj, geo,
                    none, p, q, R):
    """Lines from the middle of framelet ``f`` to the ground point, undistorted (usgscsm's
    calcFrameDistance)."""
    h = geo[_F_H]
    line, _ = _detector((f + 0.5) * h, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder,
                        P, RADIAL, none, (), zs, adj, p, q, R)
    return line - geo[_F_HALF_OVERLAP] - 0.5 * h


@ngjit
def _framelet_point(f, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P, dkind, dcoef,
                    disis, zs, adj, geo, p, q, R):
    """(line within framelet ``f``, sample) of the ground point, flip undone."""
    h = geo[_F_H]
    line, sample = _detector(0.5 + h * f, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq,
                             qorder, P, dkind, dcoef, disis, zs, adj, p, q, R)
    line -= geo[_F_HALF_OVERLAP]
    if geo[_F_FLIP] > 0.0:
        line = h - line
    return line, sample


@ngjit
def _round(x):
    """C's round: halves away from zero."""
    return math.copysign(math.floor(abs(x) + 0.5), x)


@ngjit
def _g2i_kernel(ground, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P, dkind, dcoef, disis, zs, adj,
                geo, out):
    none = np.zeros(3)  # radial, all zero: _detector then projects without distortion
    p = np.empty(3)
    q = np.empty(12)
    R = np.empty((3, 3))
    h, n = geo[_F_H], geo[_F_N]
    for i in range(ground.shape[0]):
        gx, gy, gz = ground[i, 0], ground[i, 1], ground[i, 2]
        f0 = 0.0
        d0 = _frame_distance(f0, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P, zs,
                             adj, geo, none, p, q, R)
        f1 = n - 1.0
        d1 = _frame_distance(f1, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P, zs,
                             adj, geo, none, p, q, R)
        for _ in range(_MAX_FRAMELET_STEPS):
            if f0 == f1 or d0 == d1 or not math.isfinite(d1):
                break
            offset = d1 * (f1 - f0) / (d1 - d0)
            f0, d0 = f1, d1
            f1 = min(max(_round(f1 - offset), 0.0), n)
            d1 = _frame_distance(f1, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P,
                                 zs, adj, geo, none, p, q, R)
        line, sample = _framelet_point(f1, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq,
                                       qorder, P, dkind, dcoef, disis, zs, adj, geo, p, q, R)
        if not 0.0 <= line <= h:  # off this framelet's lines: a neighbour holds the point
            best = math.inf
            for f in (f1 - 1.0, f1 + 1.0):
                if not 0.0 <= f < n:
                    continue
                l2, s2 = _framelet_point(f, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq,
                                         qorder, P, dkind, dcoef, disis, zs, adj, geo, p, q, R)
                if 0.0 <= l2 <= h and abs(l2 - 0.5 * h) < best:
                    best, f1, line, sample = abs(l2 - 0.5 * h), f, l2, s2
        out[i, 0] = f1 * h + line
        out[i, 1] = sample


class PushFrameModel(LineScanModel):
    """usgscsm-compatible push-frame camera built from an ISD (see the module docstring).

    A line scanner whose line-rate table is one row of rate 0 per framelet: it shares the
    line scanner's state tables, kernels, line times and sun; framelet geometry, rays and
    ground_to_image are its own.
    """

    kind = "pushframe"
    _root = "smaller"
    #: framelet lines, framelets, flipped (0/1), half the overlap
    _geo: np.ndarray

    def __init__(self, reader: IsdReader) -> None:
        SensorModel.__init__(self, reader)  # not the line scanner's: no line_scan_rate
        center = self.center_time
        self._framelets(
            int(reader.float("framelet_height")), int(reader.float("num_lines_overlap", 0.0)),
            bool(reader.get("framelet_order_reversed")), bool(reader.get("framelets_flipped")),
            reader.float("starting_ephemeris_time") + 0.5 * reader.float("exposure_duration")
            - center, reader.float("interframe_delay"), reader)
        self._set_state(trajectory(reader, center), _sun_table(reader), None)
        log.debug("push frame %s: %d framelets of %d lines", reader.name, int(self._geo[_F_N]),
                  int(self._geo[_F_H]))

    def _framelets(self, height: int, overlap: int, reversed_: bool, flipped: bool,
                   start: float, delay: float, where: IsdReader) -> None:
        """Image size, framelet geometry and the framelets' line-rate rows from the
        framelet keys (``start``: the first framelet's exposure middle, relative to the
        centre time; ``where`` names the source in errors)."""
        if overlap % 2 or not 0 <= overlap < height:
            raise where.error("num_lines_overlap", f"is {overlap}, must be even and below "
                              f"framelet_height ({height})")
        h = (height - overlap) // int(self.focal.line_summing)
        if h < 1:
            raise where.error("framelet_height", f"gives framelets of {h} image lines",
                              "check framelet_height and detector_line_summing")
        lines = (self.image_size[0] // height) * (height - overlap)
        n = lines // h
        if n < 1:
            raise where.error("image_lines", f"holds no whole framelet of {height} lines")
        self._set("image_size", (lines, self.image_size[1]))
        # framelet k (0 ... N, N for points past the last one) as a line-rate row of rate 0
        k = np.arange(n + 1.0)
        order = n - 1.0 - k if reversed_ else k
        times = start + order * delay
        self._set("_lsr", frozen_array(np.column_stack([k * h, times, np.zeros(k.size)])))
        self._set("_geo", frozen_array([h, n, float(flipped), overlap // 2]))

    def _rays(self, line: np.ndarray, sample: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        h, _, flipped, half_overlap = self._geo
        within = np.fmod(line, h)
        if flipped:
            within = h - within
        n = line.size
        pos = np.empty((n, 3))
        look = np.empty((n, 3))
        _rays_kernel(np.ascontiguousarray(line), np.ascontiguousarray(sample),
                     np.ascontiguousarray(within + half_overlap), *self._kernel_state(), pos, look)
        return pos, look

    def ground_to_image(self, xyz: Any, tolerance: float = 1e-6) -> np.ndarray:
        """Body-fixed xyz (N, 3) m -> CSM [line, sample] (N, 2); NaN behind the camera.

        Closed form once the framelet is chosen; ``tolerance`` is accepted for interface
        parity (the distortion inversion runs to ~1e-13 mm).
        """
        g = self._ground(xyz)
        self._check_tolerance(tolerance)
        out = np.empty((g.shape[0], 2))
        _g2i_kernel(g, *self._kernel_state(), self._geo, out)
        return out
