"""Native push-frame model, equivalent to usgscsm's UsgsAstroPushFrameSensorModel (LRO WAC,
THEMIS VIS, MRO MARCI): a stack of framelets, each a short frame exposed at its own time.

State as the line scanner's (``linescan.trajectory``): positions resampled to max(n, 25)
nodes, the sensor -> body rotation SLERP-resampled, both read by Lagrange interpolation.

Framelets: H = (framelet_height - num_lines_overlap) // detector_line_summing image lines
each (usgscsm's integer arithmetic). usgscsm's ISD: N = lines // H of them, lines =
(image_lines // framelet_height) (framelet_height - num_lines_overlap), the image starting
on a framelet's first line. Our key ``framelet_line_offset`` o (0 <= o < H, whole lines)
puts the image's first line o lines into its first framelet, as ISIS's
PushFrameCameraDetectorMap places a cropped cube in its parent's framelets; then every
image line is kept, partial framelets included: N = ceil((o + lines) / H). Image line l
lies in framelet f = int((l + o) / H) (reversed: N - 1 - f when
``framelet_order_reversed``), exposed at ``starting_ephemeris_time + exposure_duration / 2
+ f interframe_delay``; its line within the framelet is fmod(l + o, H) (H minus that when
``framelets_flipped``) plus half the overlap, which goes through the detector map
(summing, starting line, iTrans) as a frame camera's line does. Rays, distortion and the
ellipsoid are the line scanner's (look (-x, -y, -f), the root of smaller magnitude).
Our key ``framelet_parity`` (0 or 1) says that only framelets f with f % 2 equal to it
hold data, the others being Null (ISIS's even / odd cubes: ``Framelets = Even``); see
docs/push_frame.md.

``ground_to_image``: the framelet whose sensor position is nearest the ground point (as
ISIS's PushFrameCameraGroundMap starts: 17 framelets evenly spaced, then a ternary
search), then at most 20 secant steps over whole framelets on the ground point's distorted
line relative to the framelet's middle line, from that framelet and the next, clipped to 0
... N - 1. usgscsm's search starts from the first and last framelets, which on a long
image (a MARCI swath, an hour from pole to pole) do not see the point, and it measures
undistorted lines, several framelets off with MARCI's fisheye. Then, among that framelet
and the two on either side, the framelets whose lines hold the point: one with data before
one without (ISIS's PushFrameCameraGroundMap keeps to the cube's parity), then the one
whose middle is nearest (usgscsm's and ISIS's criterion). A point that no framelet near
holds is NaN, except beyond the first or the last framelet, which are extended (a point
off the image's ends keeps a line outside the image, as a line scanner's does). The answer
is always an image point of the ground point; usgscsm adds the framelet's first line to
the detector line without undoing ``framelets_flipped`` (we undo it). Framelets overlap on
the ground: an image point in the outer part of its framelet may come back in the
neighbour, another image point of the same ground point.
"""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np

from ..jit import ngjit
from .base import SensorModel, frozen_array
from .isd_access import IsdReader
from .linescan import (
    LineScanModel,
    _detector,
    _line_time,
    _rays_kernel,
    _state,
    _sun_table,
    trajectory,
)

__all__ = ["PushFrameModel"]

log = logging.getLogger(__name__)

_MAX_FRAMELET_STEPS = 20  # usgscsm's groundToImage
_COARSE_FRAMELETS = 17  # framelets the nearest-framelet search looks at first
#: Layout of the framelet geometry vector: H, N, flipped, half the overlap, the image's
#: first line within its first framelet, the parity of the framelets holding data (-1: all).
_F_H, _F_N, _F_FLIP, _F_HALF_OVERLAP, _F_OFFSET, _F_PARITY = 0, 1, 2, 3, 4, 5
_EDGE = 1e-9  # lines; a point this close to a framelet's edge is on it (rounding)


@ngjit
def _framelet_point(f, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P, dkind, dcoef,
                    disis, zs, adj, geo, p, q, R):
    """(line within framelet ``f``, sample) of the ground point, flip undone."""
    h = geo[_F_H]
    line, sample = _detector((f + 0.5) * h - geo[_F_OFFSET], gx, gy, gz, lsr, pos, t0e, dte,
                             quat, t0q, dtq, qorder, P, dkind, dcoef, disis, zs, adj, p, q, R)
    line -= geo[_F_HALF_OVERLAP]
    if geo[_F_FLIP] > 0.0:
        line = h - line
    return line, sample


@ngjit
def _frame_distance(f, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P, dkind, dcoef,
                    disis, zs, adj, geo, p, q, R):
    """Lines from the middle of framelet ``f`` to the ground point (usgscsm's
    calcFrameDistance, on the distorted line as ISIS's PushFrameCameraGroundMap measures it)."""
    line, _ = _framelet_point(f, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P,
                              dkind, dcoef, disis, zs, adj, geo, p, q, R)
    return line - 0.5 * geo[_F_H]


@ngjit
def _round(x):
    """C's round: halves away from zero."""
    return math.copysign(math.floor(abs(x) + 0.5), x)


@ngjit
def _slant(f, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, geo, p, q, R):
    """Distance (m) from the sensor at framelet ``f``'s time to the ground point."""
    t = _line_time((f + 0.5) * geo[_F_H] - geo[_F_OFFSET], lsr)
    _state(t, pos, t0e, dte, quat, t0q, dtq, qorder, p, q, R)
    return math.sqrt((gx - p[0]) ** 2 + (gy - p[1]) ** 2 + (gz - p[2]) ** 2)


@ngjit
def _nearest_framelet(gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, geo, p, q, R):
    """The framelet whose sensor position is nearest the ground point (ISIS's
    PushFrameCameraGroundMap starts there): the nearest of at most 17 framelets evenly
    spaced, then a ternary search between its neighbours among them."""
    n = int(geo[_F_N])
    m = min(n, _COARSE_FRAMELETS)
    best, best_d = 0, math.inf
    for k in range(m):
        f = k if m == n else int(_round(k * (n - 1.0) / (m - 1.0)))
        d = _slant(float(f), gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, geo, p, q,
                   R)
        if d < best_d:
            best, best_d = f, d
    if m == n:
        return float(best)
    gap = int(math.ceil((n - 1.0) / (m - 1.0)))
    lo, hi = max(best - gap, 0), min(best + gap, n - 1)
    while hi - lo > 2:
        a, b = lo + (hi - lo) // 3, hi - (hi - lo) // 3
        if _slant(float(a), gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, geo, p, q,
                  R) < _slant(float(b), gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder,
                              geo, p, q, R):
            hi = b - 1
        else:
            lo = a + 1
    best, best_d = lo, math.inf
    for f in range(lo, hi + 1):
        d = _slant(float(f), gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, geo, p, q,
                   R)
        if d < best_d:
            best, best_d = f, d
    return float(best)


@ngjit
def _held(f, geo):
    """True when framelet ``f`` holds data (every framelet, or those of the cube's parity)."""
    return geo[_F_PARITY] < 0.0 or f - 2.0 * math.floor(0.5 * f) == geo[_F_PARITY]


@ngjit
def _g2i_kernel(ground, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P, dkind, dcoef, disis, zs, adj,
                geo, out):
    p = np.empty(3)
    q = np.empty(12)
    R = np.empty((3, 3))
    h, n = geo[_F_H], geo[_F_N]
    for i in range(ground.shape[0]):
        gx, gy, gz = ground[i, 0], ground[i, 1], ground[i, 2]
        f0 = _nearest_framelet(gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, geo,
                               p, q, R)
        d0 = _frame_distance(f0, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P,
                             dkind, dcoef, disis, zs, adj, geo, p, q, R)
        f1 = f0 + 1.0 if f0 < n - 1.0 else max(f0 - 1.0, 0.0)
        d1 = _frame_distance(f1, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P,
                             dkind, dcoef, disis, zs, adj, geo, p, q, R)
        if not math.isfinite(d1):
            f1, d1 = f0, d0
        for _ in range(_MAX_FRAMELET_STEPS):
            if f0 == f1 or d0 == d1 or not math.isfinite(d1) or not math.isfinite(d0):
                break
            offset = d1 * (f1 - f0) / (d1 - d0)
            f0, d0 = f1, d1
            f1 = min(max(_round(f1 - offset), 0.0), n - 1.0)
            d1 = _frame_distance(f1, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P,
                                 dkind, dcoef, disis, zs, adj, geo, p, q, R)
        # The framelets near the secant's that hold the point: those with data first, then
        # the one whose middle is nearest (ISIS's PushFrameCameraGroundMap criterion).
        best_f, best_d, best_held = -1.0, math.inf, False
        line, sample = math.nan, math.nan
        for k in range(int(max(f1 - 2.0, 0.0)), int(min(f1 + 2.0, n - 1.0)) + 1):
            f = float(k)
            lk, sk = _framelet_point(f, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq,
                                     qorder, P, dkind, dcoef, disis, zs, adj, geo, p, q, R)
            if not -_EDGE <= lk <= h + _EDGE:
                continue
            held, d = _held(f, geo), abs(lk - 0.5 * h)
            if (held and not best_held) or (held == best_held and d < best_d):
                best_f, best_d, best_held, line, sample = f, d, held, lk, sk
        if best_f < 0.0 and (f1 == 0.0 or f1 == n - 1.0):
            # beyond the image's first or last framelet: that framelet, extended
            lk, sk = _framelet_point(f1, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq,
                                     qorder, P, dkind, dcoef, disis, zs, adj, geo, p, q, R)
            if (f1 == 0.0 and lk < 0.0) or (f1 == n - 1.0 and lk > h):
                best_f, line, sample = f1, lk, sk
        if best_f < 0.0:
            out[i, 0] = math.nan
            out[i, 1] = math.nan
        else:
            out[i, 0] = best_f * h + line - geo[_F_OFFSET]
            out[i, 1] = sample


class PushFrameModel(LineScanModel):
    """usgscsm-compatible push-frame camera built from an ISD (see the module docstring).

    A line scanner whose line-rate table is one row of rate 0 per framelet: it shares the
    line scanner's state tables, kernels, line times and sun; framelet geometry, rays and
    ground_to_image are its own.
    """

    kind = "pushframe"
    _root = "smaller"
    #: framelet lines, framelets, flipped (0/1), half the overlap, the first line's offset
    #: in its framelet, the parity of the framelets with data (-1: all)
    _geo: np.ndarray

    def __init__(self, reader: IsdReader) -> None:
        SensorModel.__init__(self, reader)  # not the line scanner's: no line_scan_rate
        center = self.center_time
        offset, parity = None, -1.0
        if reader.has("framelet_line_offset"):  # ISIS's lattice: every line, crops too
            offset = reader.float("framelet_line_offset")
        if reader.has("framelet_parity"):
            parity = reader.float("framelet_parity")
            if parity not in (0.0, 1.0):
                raise reader.error("framelet_parity", f"is {parity}", "0 (framelets 0, 2, "
                                   "...) or 1 (framelets 1, 3, ...) hold the data")
        self._framelets(
            int(reader.float("framelet_height")), int(reader.float("num_lines_overlap", 0.0)),
            bool(reader.get("framelet_order_reversed")), bool(reader.get("framelets_flipped")),
            reader.float("starting_ephemeris_time") + 0.5 * reader.float("exposure_duration")
            - center, reader.float("interframe_delay"), reader, offset=offset, parity=parity)
        self._set_state(trajectory(reader, center), _sun_table(reader), None)
        log.debug("push frame %s: %d framelets of %d lines", reader.name, int(self._geo[_F_N]),
                  int(self._geo[_F_H]))

    def _framelets(self, height: int, overlap: int, reversed_: bool, flipped: bool,
                   start: float, delay: float, where: IsdReader, *,
                   offset: float | None = None, parity: float = -1.0) -> None:
        """Image size, framelet geometry and the framelets' line-rate rows from the
        framelet keys (``start``: the first framelet's exposure middle, relative to the
        centre time; ``where`` names the source in errors). ``offset`` None is usgscsm's
        layout (whole framelets only), else ISIS's (module docstring); ``parity`` -1: every
        framelet holds data."""
        if overlap % 2 or not 0 <= overlap < height:
            raise where.error("num_lines_overlap", f"is {overlap}, must be even and below "
                              f"framelet_height ({height})")
        h = (height - overlap) // int(self.focal.line_summing)
        if h < 1:
            raise where.error("framelet_height", f"gives framelets of {h} image lines",
                              "check framelet_height and detector_line_summing")
        if offset is not None:
            if not 0.0 <= offset < h or offset != int(offset):
                raise where.error("framelet_line_offset", f"is {offset}", f"a whole number "
                                  f"of lines from 0 to {h - 1} (the framelet's lines)")
            lines = self.image_size[0]
            n = -(-(int(offset) + lines) // h)
        else:
            offset = 0.0
            lines = (self.image_size[0] // height) * (height - overlap)
            n = lines // h
        if n < 1:
            raise where.error("image_lines", f"holds no whole framelet of {height} lines")
        self._set("image_size", (lines, self.image_size[1]))
        # framelet k (0 ... N, N for points past the last one) as a line-rate row of rate 0
        k = np.arange(n + 1.0)
        order = n - 1.0 - k if reversed_ else k
        times = start + order * delay
        self._set("_lsr", frozen_array(np.column_stack([k * h - offset, times,
                                                        np.zeros(k.size)])))
        self._set("_geo", frozen_array([h, n, float(flipped), overlap // 2, offset, parity]))

    def _rays(self, line: np.ndarray, sample: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        h, _, flipped, half_overlap, offset, _ = self._geo
        within = np.fmod(line + offset, h)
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
