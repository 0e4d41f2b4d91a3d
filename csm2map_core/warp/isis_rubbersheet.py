"""ISIS ProcessRubberSheet's warp approximations, emulated (``csm2map --warp isis``).

ISIS cam2map does not project every output pixel exactly. It fills the output with
one of two drivers of ProcessRubberSheet, and its products carry their approximation
errors (up to about 0.4 input pixel with ISIS 3.1's settings). This module reproduces
those drivers' arithmetic so that csm2map can give the *same* product, pixel for pixel:

Reverse driver (StartProcess; framing cameras)
    The output is cut into ``tile`` x ``tile`` tiles anchored at the first output pixel
    (tiles run past the right and bottom edges, as ISIS's TileManager does). Each tile
    is a quad: its four corner pixels are transformed exactly; if all four succeed, a
    bilinear form ``in = a*ol + b*os + c*ol*os + d`` is solved through them (Cramer's
    rule with cofactor determinants) and checked at the quad's midpoint; within 0.5 px
    (line and sample) the quad is filled from the form by incremental sums, otherwise
    it is split into quadrants. Quads with some failed corners are split too. A small
    quad (``eline - sline < end``, end = 8) that fails a test has every pixel
    transformed instead. Quads whose four corners all fail are dropped (Null) unless a
    walk along their edges and centre cross (every 4 px) finds a point that transforms,
    or they hold the "force" point (cam2map: the projected centre of the input image),
    in which case they split.

Forward patch driver (processPatchTransform; line scanners, modern cam2map)
    The *input* image is cut into 5 x 5 pixel patches stepping 4. The four corners of a
    patch are projected to output pixels; an affine map output -> input is fitted to
    them by least squares and every output pixel of the patch's bounding box is filled
    from it (later patches overwrite earlier ones). A patch is split into four when a
    corner fails, a fit residual exceeds 0.5 px, or its box covers more than half the
    output, down to patches 0.1 px across.

Which driver (:class:`IsisWarper`): by default what modern cam2map picks, the reverse
driver from 4 x 4 tiles for framing (and other non-line-scan) cameras and forward
patches for line scanners; ``tile=N`` (``--warp-tile N``) runs the reverse driver from
N x N tiles for any camera, as ISIS 3.1 did (N = 128, ProcessRubberSheet's default).

All arithmetic is done in ISIS pixel coordinates (1-based, pixel centres at integers)
and follows ISIS's order of operations, so that decisions at the 0.5 px thresholds come
out as ISIS's do. The public results are CSM coordinates (ISIS - 0.5), NaN where ISIS
writes Null, ready for :func:`csm2map_core.resample.interpolate`.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import OptionError
from ..grid.map_grid import MapGrid
from ..jit import ngjit
from ..shape.ground import ground_to_map, image_points_to_ground, map_to_image
from ..shape.models import ShapeModel

if TYPE_CHECKING:
    from ..camera.base import SensorModel

__all__ = [
    "IsisWarp",
    "IsisWarper",
    "ForwardPlan",
    "Xform",
    "MODERN_FRAME_TILE",
    "ISIS31_TILE",
    "END_QUAD_SIZE",
    "MIDPOINT_TOLERANCE",
    "PATCH_SIZE",
    "RESIDUAL_TOLERANCE",
    "isis_warp",
    "reverse_xform",
    "forward_xform",
    "force_point",
    "quad_tree",
    "forward_plan",
]

log = logging.getLogger(__name__)

#: cam2map's start tile for framing cameras since the forward patch driver came
#: (``p.SetTiling(4, 4)``).
MODERN_FRAME_TILE = 4
#: ProcessRubberSheet's default start tile, which ISIS 3.1 cam2map used.
ISIS31_TILE = 128
#: ProcessRubberSheet's default end size: quads with ``eline - sline < 8`` are computed
#: per pixel when they fail a test. For start tiles <= 8 any end in [start, 8] gives the
#: same result, so one value serves both ISIS generations.
END_QUAD_SIZE = 8
#: The bilinear form must hit the true midpoint within this (input pixels, each axis).
MIDPOINT_TOLERANCE = 0.5
#: TestLine's step along the edges of an all-failed quad.
_EDGE_STEP = 4

#: An ISIS Transform's Xform, vectorised: output (sample, line) -> input (sample, line),
#: ISIS 1-based coordinates, NaN where ISIS's Xform returns false.
Xform = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class IsisWarp:
    """Per-output-pixel input coordinates of a window, as ISIS's warp computes them.

    ``line``/``sample``: (lines, samples) float64 CSM image coordinates (ISIS - 0.5),
    NaN where ISIS writes Null. ``driver``: 'reverse' or 'forward'; ``tile``: the start
    tile (reverse) or patch size (forward); ``evaluated``: exact camera evaluations.
    """

    line: np.ndarray
    sample: np.ndarray
    driver: str
    tile: int
    evaluated: int

    def coordinates(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The coordinate arrays, as :func:`csm2map_core.resample.source_window` takes."""
        return [(self.line, self.sample)]


class _Counter:
    """Wraps an Xform and counts the points it is asked for."""

    def __init__(self, xform: Xform) -> None:
        self.xform = xform
        self.points = 0

    def __call__(self, samp: np.ndarray, line: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        samp = np.asarray(samp, np.float64)
        line = np.asarray(line, np.float64)
        self.points += samp.size
        if samp.size == 0:
            return np.empty(0), np.empty(0)
        isamp, iline = self.xform(samp, line)
        isamp = np.asarray(isamp, np.float64)
        iline = np.asarray(iline, np.float64)
        bad = ~(np.isfinite(isamp) & np.isfinite(iline))
        isamp = np.where(bad, np.nan, isamp)
        iline = np.where(bad, np.nan, iline)
        return isamp, iline


# --------------------------------------------------------------------------- the camera


def reverse_xform(sensor: SensorModel, shape: ShapeModel, grid: MapGrid, *,
                  trim: tuple[float, float, float, float] | None = None,
                  occlusion: bool = False, tolerance: float = 1e-6) -> Xform:
    """cam2mapReverse::Xform on ``grid``: output (sample, line) -> input (sample, line).

    ISIS 1-based coordinates on both sides; map x = ULX + (s - 0.5) res. NaN where the
    map point has no ground point, the camera does not see it, or it falls outside
    the image ([0.5, N + 0.5] in ISIS coordinates).
    """
    lines, samples = sensor.image_size

    def xform(osamp: np.ndarray, oline: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = grid.ulx + (osamp - 0.5) * grid.resolution
        y = grid.uly - (oline - 0.5) * grid.resolution
        line, sample = map_to_image(sensor, shape, grid.require_projection(), x, y, trim=trim,
                                    occlusion=occlusion, tolerance=tolerance)
        with np.errstate(invalid="ignore"):
            inside = (line >= 0) & (sample >= 0) & (line <= lines) & (sample <= samples)
        return (np.where(inside, sample + 0.5, np.nan).reshape(osamp.shape),
                np.where(inside, line + 0.5, np.nan).reshape(osamp.shape))

    return xform


def force_point(sensor: SensorModel, shape: ShapeModel, grid: MapGrid
                ) -> tuple[float, float] | None:
    """cam2map's ForceTile point: the input image centre in output (sample, line).

    cam2map sets the camera at ISIS (samples / 2, lines / 2) and, when that sees the
    body and projects, passes the projection's WorldX/WorldY (fractional output sample
    and line, 1-based) to ProcessRubberSheet::ForceTile. None when it does not project.
    """
    lines, samples = sensor.image_size
    # ISIS (samples / 2., lines / 2.) is CSM (lines / 2 - 0.5, samples / 2 - 0.5).
    ground = image_points_to_ground(sensor, shape, [lines / 2.0 - 0.5],
                                    [samples / 2.0 - 0.5])
    if not np.isfinite(ground).all():
        return None
    x, y = ground_to_map(grid.require_projection(), ground)
    if not (np.isfinite(x[0]) and np.isfinite(y[0])):
        return None
    return ((float(x[0]) - grid.ulx) / grid.resolution + 0.5,
            (grid.uly - float(y[0])) / grid.resolution + 0.5)


# --------------------------------------------------------------------------- quad tree


def _det3(m):
    # ProcessRubberSheet::Det3x3, term by term in ISIS's order.
    return (m[0][0] * m[1][1] * m[2][2] - m[0][0] * m[1][2] * m[2][1]
            - m[0][1] * m[1][0] * m[2][2] + m[0][1] * m[1][2] * m[2][0]
            + m[0][2] * m[1][0] * m[2][1] - m[0][2] * m[1][1] * m[2][0])


def _det4(m):
    # ProcessRubberSheet::Det4x4: cofactor expansion along the first row.
    det = None
    for col in range(4):
        keep = [c for c in range(4) if c != col]
        minor = [[m[r][c] for c in keep] for r in (1, 2, 3)]
        term = m[0][col] * _det3(minor)
        if det is None:
            det = term
        elif col % 2:
            det = det - term
        else:
            det = det + term
    return det


def _bilinear_coefficients(ol, os_, values, det_a):
    """Cramer's rule for ``v = c0*ol + c1*os + c2*ol*os + c3`` through 4 corners."""
    a = [[ol[i], os_[i], ol[i] * os_[i], np.ones_like(ol[i])] for i in range(4)]
    coef = []
    for j in range(4):
        b = [[values[i] if k == j else a[i][k] for k in range(4)] for i in range(4)]
        coef.append(_det4(b) / det_a)
    return coef


def _evaluate(coef, ol, os_):
    return coef[0] * ol + coef[1] * os_ + coef[2] * ol * os_ + coef[3]


@ngjit
def _fill_quads(out_l, out_s, sline, ssamp, eline, esamp, lc, sc, row0, col0):
    # ProcessQuad's fill: incremental sums along samples, then down the lines, exactly
    # as ISIS accumulates them (the rounding of the sums is part of its product).
    for q in range(sline.shape[0]):
        sl = float(sline[q])
        ss = float(ssamp[q])
        ul_line = lc[q, 0] * sl + lc[q, 1] * ss + lc[q, 2] * sl * ss + lc[q, 3]
        ul_samp = sc[q, 0] * sl + sc[q, 1] * ss + sc[q, 2] * sl * ss + sc[q, 3]
        line_wr_line = lc[q, 0] + lc[q, 2] * ss
        samp_wr_line = sc[q, 0] + sc[q, 2] * ss
        for ol in range(sline[q], eline[q] + 1):
            line_wr_samp = lc[q, 1] + lc[q, 2] * float(ol)
            samp_wr_samp = sc[q, 1] + sc[q, 2] * float(ol)
            cl = ul_line
            cs = ul_samp
            r = ol - 1 - row0
            for os_ in range(ssamp[q], esamp[q] + 1):
                c = os_ - 1 - col0
                out_l[r, c] = cl
                out_s[r, c] = cs
                cl += line_wr_samp
                cs += samp_wr_samp
            ul_line += line_wr_line
            ul_samp += samp_wr_line


def _edge_walk_points(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """TestLine's points for quads ``q`` (n, 4: sline, ssamp, eline, esamp).

    Returns (owner index, sample, line): the top and bottom edges, the left and right
    edges, the centre column and the centre row, every 4 px as ISIS walks them.
    """
    owners, samps, lines = [], [], []
    for k, (sl, ss, el, es) in enumerate(q.tolist()):
        cs, cl = (ss + es) // 2, (sl + el) // 2
        inner_s = np.arange(ss + 1, es, _EDGE_STEP)
        inner_l = np.arange(sl + 1, el, _EDGE_STEP)
        s = [inner_s, inner_s, np.full(inner_l.size, ss), np.full(inner_l.size, es),
             np.full(inner_l.size, cs), inner_s]
        ln = [np.full(inner_s.size, sl), np.full(inner_s.size, el), inner_l, inner_l,
              inner_l, np.full(inner_s.size, cl)]
        s_all = np.concatenate(s)
        samps.append(s_all)
        lines.append(np.concatenate(ln))
        owners.append(np.full(s_all.size, k))
    if not owners:
        empty = np.empty(0, np.int64)
        return empty, empty, empty
    return np.concatenate(owners), np.concatenate(samps), np.concatenate(lines)


def _split(q: np.ndarray) -> np.ndarray:
    """SplitQuad: four children, all cut at n = (lines + 1) // 2 of the parent."""
    sl, ss, el, es = q.T
    n = (el - sl + 1) // 2
    children = [
        (sl, ss, sl + n - 1, ss + n - 1),
        (sl, ss + n, sl + n - 1, es),
        (sl + n, ss, el, ss + n - 1),
        (sl + n, ss + n, el, es),
    ]
    return np.concatenate([np.stack(c, axis=1) for c in children])


def _slow(out_l, out_s, q: np.ndarray, xform: _Counter, row0: int, col0: int) -> None:
    """SlowQuad: every pixel of quads ``q`` transformed exactly (NaN where it fails)."""
    if q.size == 0:
        return
    rows, cols = [], []
    for sl, ss, el, es in q.tolist():
        ll, sa = np.meshgrid(np.arange(sl, el + 1), np.arange(ss, es + 1), indexing="ij")
        rows.append(ll.ravel())
        cols.append(sa.ravel())
    line = np.concatenate(rows)
    samp = np.concatenate(cols)
    isamp, iline = xform(samp.astype(np.float64), line.astype(np.float64))
    out_l[line - 1 - row0, samp - 1 - col0] = iline
    out_s[line - 1 - row0, samp - 1 - col0] = isamp


def quad_tree(xform: Xform, rows: tuple[int, int], cols: tuple[int, int], *,
              tile: int = ISIS31_TILE, end: int = END_QUAD_SIZE,
              force: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray, int]:
    """ProcessRubberSheet's reverse driver on output rows/cols [start, stop) (0-based).

    ``xform`` maps ISIS output (sample, line) to ISIS input (sample, line), NaN where it
    fails. Tiles of ``tile`` px are anchored at output pixel (1, 1); every tile that
    meets the window is processed whole and the window cut out of it. ``force`` is
    the ForceTile point (output sample, line). ``tile <= 2`` transforms every pixel
    (ISIS's SlowGeom). Returns ISIS input (line, sample) arrays of the window, NaN
    where ISIS writes Null, and the number of points transformed.
    """
    if tile < 1 or end < 1:
        raise OptionError(f"warp tile {tile}, end {end}: quad sizes must be >= 1 pixel")
    r0, r1 = (int(v) for v in rows)
    c0, c1 = (int(v) for v in cols)
    if r1 <= r0 or c1 <= c0 or r0 < 0 or c0 < 0:
        raise OptionError(f"quad_tree: empty or negative window rows {rows}, cols {cols}")
    counter = _Counter(xform)
    if tile <= 2:
        ll, ss = np.meshgrid(np.arange(r0 + 1, r1 + 1, dtype=np.float64),
                             np.arange(c0 + 1, c1 + 1, dtype=np.float64), indexing="ij")
        isamp, iline = counter(ss, ll)
        return iline, isamp, counter.points
    # The tiles that meet the window, processed whole.
    tr0, tr1 = r0 // tile, (r1 - 1) // tile + 1
    tc0, tc1 = c0 // tile, (c1 - 1) // tile + 1
    row0, col0 = tr0 * tile, tc0 * tile
    out_l = np.full(((tr1 - tr0) * tile, (tc1 - tc0) * tile), np.nan)
    out_s = np.full_like(out_l, np.nan)
    tile_r, tile_c = np.meshgrid(np.arange(tr0, tr1), np.arange(tc0, tc1), indexing="ij")
    first_l = (tile_r.ravel() * tile + 1).astype(np.int64)
    first_s = (tile_c.ravel() * tile + 1).astype(np.int64)
    quads = np.stack([first_l, first_s, first_l + tile - 1, first_s + tile - 1], axis=1)
    slow: list[np.ndarray] = []
    fill: list[tuple[np.ndarray, list, list]] = []
    while quads.size:
        quads, done_slow, done_fill = _quad_pass(quads, counter, end, force)
        slow.append(done_slow)
        if done_fill is not None:
            fill.append(done_fill)
    for q, lc, sc in fill:
        _fill_quads(out_l, out_s, np.ascontiguousarray(q[:, 0]), np.ascontiguousarray(q[:, 1]),
                    np.ascontiguousarray(q[:, 2]), np.ascontiguousarray(q[:, 3]),
                    np.ascontiguousarray(np.stack(lc, axis=1)),
                    np.ascontiguousarray(np.stack(sc, axis=1)), row0, col0)
    _slow(out_l, out_s, np.concatenate(slow), counter, row0, col0)
    win = (slice(r0 - row0, r1 - row0), slice(c0 - col0, c1 - col0))
    return out_l[win].copy(), out_s[win].copy(), counter.points


def _quad_pass(quads: np.ndarray, xform: _Counter, end: int,
               force: tuple[float, float] | None):
    """ProcessQuad on a batch of quads: (quads to split, quads to do slowly, fills)."""
    sl, ss, el, es = (quads[:, k] for k in range(4))
    corner_l = [sl, sl, el, el]  # upper left, upper right, lower left, lower right
    corner_s = [ss, es, ss, es]
    n = len(quads)
    isamp, iline = xform(np.concatenate(corner_s).astype(np.float64),
                         np.concatenate(corner_l).astype(np.float64))
    isamp = isamp.reshape(4, n)
    iline = iline.reshape(4, n)
    bad = np.isnan(iline).sum(axis=0)
    small = (el - sl) < end
    split = np.zeros(n, bool)
    slow = np.zeros(n, bool)

    # All four corners failed: split if the force point is inside or an edge walk finds
    # a point that transforms; otherwise the quad stays Null.
    all_bad = bad == 4
    slow |= all_bad & small
    walk = all_bad & ~small
    if force is not None and not any(math.isnan(v) for v in force):
        fs, fl = force
        forced = walk & (fs >= ss) & (fs <= es) & (fl >= sl) & (fl <= el)
        split |= forced
        walk &= ~forced
    if walk.any():
        idx = np.flatnonzero(walk)
        owner, ws, wl = _edge_walk_points(quads[idx])
        ok, _ = xform(ws.astype(np.float64), wl.astype(np.float64))
        hit = np.zeros(idx.size, bool)
        np.logical_or.at(hit, owner, np.isfinite(ok))
        split[idx[hit]] = True

    # Some corners failed: split, or per pixel when small.
    some_bad = (bad > 0) & (bad < 4)
    slow |= some_bad & small
    split |= some_bad & ~small

    fills = None
    good = np.flatnonzero(bad == 0)
    if good.size:
        ol = [c[good].astype(np.float64) for c in corner_l]
        os_ = [c[good].astype(np.float64) for c in corner_s]
        a = [[ol[i], os_[i], ol[i] * os_[i], np.ones(good.size)] for i in range(4)]
        with np.errstate(divide="ignore", invalid="ignore"):
            det_a = _det4(a)
            lc = _bilinear_coefficients(ol, os_, [iline[i, good] for i in range(4)], det_a)
            sc = _bilinear_coefficients(ol, os_, [isamp[i, good] for i in range(4)], det_a)
        fail = det_a == 0.0
        mid_l = (sl[good] + el[good]) / 2.0
        mid_s = (ss[good] + es[good]) / 2.0
        msamp, mline = xform(mid_s, mid_l)
        fail |= np.isnan(mline)
        with np.errstate(invalid="ignore"):
            cmid_l = _evaluate(lc, mid_l, mid_s)
            cmid_s = _evaluate(sc, mid_l, mid_s)
            fail |= (np.abs(cmid_s - msamp) > MIDPOINT_TOLERANCE) | (
                np.abs(cmid_l - mline) > MIDPOINT_TOLERANCE)
        slow[good[fail & small[good]]] = True
        split[good[fail & ~small[good]]] = True
        ok = ~fail
        if ok.any():
            fills = (quads[good[ok]], [c[ok] for c in lc], [c[ok] for c in sc])
    return (_split(quads[split]) if split.any() else np.empty((0, 4), np.int64),
            quads[slow], fills)


# --------------------------------------------------------------------------- forward patches

#: processPatchTransform's defaults: 5 x 5 input patches stepping 4 from pixel (1, 1).
PATCH_SIZE = 5
#: A fit residual above this (input pixels) splits a patch.
RESIDUAL_TOLERANCE = 0.5
#: splitPatch stops when a patch is narrower than this on both axes (input pixels).
_MIN_PATCH = 0.1
#: A patch whose output box spans more than this fraction of the output is split (the
#: 0/360 seam of cylindrical projections).
_MAX_BOX_FRACTION = 0.5

_DROP, _PAINT, _SPLIT = 0, 1, 2
#: Leaves of split patches are ordered by their path, base 4, this many digits deep.
_PATH_DIGITS = 20


def forward_xform(sensor: SensorModel, shape: ShapeModel, grid: MapGrid, *,
                  trim: tuple[float, float, float, float] | None = None) -> Xform:
    """cam2mapForward::Xform on ``grid``: input (sample, line) -> output (sample, line).

    ISIS 1-based coordinates on both sides. NaN where the image point misses the body,
    does not project, falls outside ``trim`` (map conventions) or outside the output
    ([0.5, N + 0.5]).
    """
    from ..shape.models import xyz_to_latlon

    def xform(isamp: np.ndarray, iline: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        shp = np.shape(isamp)
        ground = image_points_to_ground(sensor, shape, np.ravel(iline) - 0.5,
                                        np.ravel(isamp) - 0.5)
        x, y = ground_to_map(grid.require_projection(), ground)
        ok = np.isfinite(x) & np.isfinite(y)
        if trim is not None:
            lat_c, lon_e, _ = xyz_to_latlon(ground)
            lat, lon = grid.require_projection().from_ocentric_east(lat_c, lon_e)
            minlat, maxlat, minlon, maxlon = trim
            with np.errstate(invalid="ignore"):
                ok &= (lat >= minlat) & (lat <= maxlat) & (lon >= minlon) & (lon <= maxlon)
        osamp = (x - grid.ulx) / grid.resolution + 0.5
        oline = (grid.uly - y) / grid.resolution + 0.5
        with np.errstate(invalid="ignore"):
            ok &= ((osamp >= 0.5) & (oline >= 0.5) & (osamp <= grid.samples + 0.5)
                   & (oline <= grid.lines + 0.5))
        return (np.where(ok, osamp, np.nan).reshape(shp),
                np.where(ok, oline, np.nan).reshape(shp))

    return xform


@ngjit
def _tnt_hypot(a, b):
    # TNT's hypot (JAMA's QR uses it): |a| sqrt(1 + (b/a)^2).
    if a == 0.0:
        return abs(b)
    c = b / a
    return abs(a) * math.sqrt(1.0 + c * c)


@ngjit
def _affine_fit(osamp, oline, isamp, iline, coef, qr, rdiag, x):
    """JAMA QR least squares of in = c0*os + c1*ol + c2 through 4 points, both axes.

    ``coef`` gets (A, B, C, D, E, F): isamp = A os + B ol + C, iline = D os + E ol + F.
    ``qr`` (4, 3), ``rdiag`` (3) and ``x`` (4) are scratch. Returns False when the
    system is rank deficient (ISIS then splits the patch).
    """
    for i in range(4):
        qr[i, 0] = osamp[i]
        qr[i, 1] = oline[i]
        qr[i, 2] = 1.0
    for k in range(3):
        nrm = 0.0
        for i in range(k, 4):
            nrm = _tnt_hypot(nrm, qr[i, k])
        if nrm != 0.0:
            if qr[k, k] < 0:
                nrm = -nrm
            for i in range(k, 4):
                qr[i, k] /= nrm
            qr[k, k] += 1.0
            for j in range(k + 1, 3):
                s = 0.0
                for i in range(k, 4):
                    s += qr[i, k] * qr[i, j]
                s = -s / qr[k, k]
                for i in range(k, 4):
                    qr[i, j] += s * qr[i, k]
        rdiag[k] = -nrm
    for k in range(3):
        if rdiag[k] == 0.0:
            return False
    for axis in range(2):
        for i in range(4):
            x[i] = isamp[i] if axis == 0 else iline[i]
        for k in range(3):
            s = 0.0
            for i in range(k, 4):
                s += qr[i, k] * x[i]
            s = -s / qr[k, k]
            for i in range(k, 4):
                x[i] += s * qr[i, k]
        for k in range(2, -1, -1):
            x[k] /= rdiag[k]
            for i in range(k):
                x[i] -= x[k] * qr[i, k]
        for k in range(3):
            coef[3 * axis + k] = x[k]
    return True


@ngjit
def _classify_patch(osamp, oline, isamp, iline, ons, onl, box, coef, qr, rdiag, x):
    """transformPatch's decisions for one patch from its 4 corners (UL, UR, LL, LR).

    ``osamp``/``oline``: output coordinates of the corners (NaN = Xform failed);
    ``isamp``/``iline``: the corners in the input. Fills ``box`` (osamp min, max, oline
    min, max) and ``coef``; returns _DROP, _PAINT or _SPLIT.
    """
    good = 0
    for i in range(4):
        if osamp[i] == osamp[i]:
            good += 1
    if good == 0:
        return _DROP
    if good < 4:
        return _SPLIT
    smin = int(osamp[0])
    smax = int(osamp[0] + 0.5)
    lmin = int(oline[0])
    lmax = int(oline[0] + 0.5)
    for i in range(1, 4):
        if osamp[i] < smin:
            smin = int(osamp[i])
        if osamp[i] > smax:
            smax = int(osamp[i] + 0.5)
        if oline[i] < lmin:
            lmin = int(oline[i])
        if oline[i] > lmax:
            lmax = int(oline[i] + 0.5)
    if smax < 1 or lmax < 1 or smin > ons or lmin > onl:
        return _DROP
    smin = max(smin, 1)
    lmin = max(lmin, 1)
    smax = min(smax, ons)
    lmax = min(lmax, onl)
    if smax - smin + 1.0 > ons * _MAX_BOX_FRACTION:
        return _SPLIT
    if lmax - lmin + 1.0 > onl * _MAX_BOX_FRACTION:
        return _SPLIT
    if not _affine_fit(osamp, oline, isamp, iline, coef, qr, rdiag, x):
        return _SPLIT
    for i in range(4):
        # LeastSquares::Residual: the basis evaluated at the known point minus the known
        fs = 0.0 + coef[0] * osamp[i] + coef[1] * oline[i] + coef[2] * 1.0
        fl = 0.0 + coef[3] * osamp[i] + coef[4] * oline[i] + coef[5] * 1.0
        if abs(fs - isamp[i]) > RESIDUAL_TOLERANCE or abs(fl - iline[i]) > RESIDUAL_TOLERANCE:
            return _SPLIT
    box[0] = smin
    box[1] = smax
    box[2] = lmin
    box[3] = lmax
    return _PAINT


@ngjit
def _classify_many(osamp, oline, isamp, iline, ons, onl, status, box, coef):
    qr = np.empty((4, 3))
    rdiag = np.empty(3)
    x = np.empty(4)
    for p in range(osamp.shape[0]):
        status[p] = _classify_patch(osamp[p], oline[p], isamp[p], iline[p], ons, onl, box[p],
                                    coef[p], qr, rdiag, x)


@ngjit
def _paint(out_l, out_s, coef, box, r0, r1, c0, c1):
    # transformPatch's output loop, restricted to the window lines r0..r1-1 and samples
    # c0..c1-1 (0-based) but always accumulated from the box's first sample, as ISIS does.
    smin, smax, lmin, lmax = box[0], box[1], box[2], box[3]
    if smax < c0 + 1 or smin > c1 or lmax < r0 + 1 or lmin > r1:
        return
    for ol in range(max(lmin, r0 + 1), min(lmax, r1) + 1):
        cs = coef[0] * smin + coef[1] * ol + coef[2]
        cl = coef[3] * smin + coef[4] * ol + coef[5]
        for os_ in range(smin, smax + 1):
            if os_ >= c0 + 1 and os_ <= c1:
                out_s[ol - 1 - r0, os_ - 1 - c0] = cs
                out_l[ol - 1 - r0, os_ - 1 - c0] = cl
            cs += coef[0]
            cl += coef[3]


@ngjit
def _paint_window(lat_os, lat_ol, pos_s, pos_l, js0, js1, il0, il1, status, box,
                  row_lo, row_hi, leaf_top, leaf_coef, leaf_box, ons, onl, r0, r1, c0, c1,
                  out_l, out_s):
    osamp = np.empty(4)
    oline = np.empty(4)
    isamp = np.empty(4)
    iline = np.empty(4)
    coef = np.empty(6)
    scratch = np.empty(4, np.int64)
    qr = np.empty((4, 3))
    rdiag = np.empty(3)
    x = np.empty(4)
    leaf = 0
    nps = js0.shape[0]
    for pr in range(il0.shape[0]):
        if row_hi[pr] < r0 + 1 or row_lo[pr] > r1:
            continue  # nothing of this row of patches reaches the window
        for pc in range(nps):
            top = pr * nps + pc
            st = status[pr, pc]
            if st == _PAINT:
                b = box[pr, pc]
                if b[1] < c0 + 1 or b[0] > c1 or b[3] < r0 + 1 or b[2] > r1:
                    continue
                corner_l = (il0[pr], il0[pr], il1[pr], il1[pr])
                corner_s = (js0[pc], js1[pc], js0[pc], js1[pc])
                for k in range(4):
                    osamp[k] = lat_os[corner_l[k], corner_s[k]]
                    oline[k] = lat_ol[corner_l[k], corner_s[k]]
                    isamp[k] = pos_s[corner_s[k]]
                    iline[k] = pos_l[corner_l[k]]
                _classify_patch(osamp, oline, isamp, iline, ons, onl, scratch, coef, qr,
                                rdiag, x)
                _paint(out_l, out_s, coef, b, r0, r1, c0, c1)
            elif st == _SPLIT:
                while leaf < leaf_top.shape[0] and leaf_top[leaf] < top:
                    leaf += 1
                while leaf < leaf_top.shape[0] and leaf_top[leaf] == top:
                    _paint(out_l, out_s, leaf_coef[leaf], leaf_box[leaf], r0, r1, c0, c1)
                    leaf += 1


def _patch_axis(n: int, start: int, size: int, step: int) -> tuple[np.ndarray, np.ndarray]:
    """Start and end (ISIS pixels) of the patches along one input axis, as ISIS clips them."""
    first = np.arange(start, n + 1, step, dtype=np.float64)
    last = first + size - 1
    over = last > n
    last[over] = n
    first[over & (first == last)] = n - 1
    return first, last


@dataclass(frozen=True)
class ForwardPlan:
    """processPatchTransform's patches for a whole input image and output grid.

    Computed once per (camera, grid): the output positions of the patch corner lattice,
    each patch's decision and output box, and the fitted leaves of split patches in
    ISIS's processing order. :meth:`coordinates` then paints any window of the output.
    """

    out_shape: tuple[int, int]
    pos_s: np.ndarray
    pos_l: np.ndarray
    js0: np.ndarray
    js1: np.ndarray
    il0: np.ndarray
    il1: np.ndarray
    lat_os: np.ndarray
    lat_ol: np.ndarray
    status: np.ndarray
    box: np.ndarray
    row_lo: np.ndarray
    row_hi: np.ndarray
    leaf_top: np.ndarray
    leaf_coef: np.ndarray
    leaf_box: np.ndarray
    evaluated: int

    def coordinates(self, rows: tuple[int, int], cols: tuple[int, int]
                    ) -> tuple[np.ndarray, np.ndarray]:
        """ISIS input (line, sample) of output rows/cols [start, stop) (0-based), NaN =
        never written (Null). Later patches overwrite earlier ones, as in ISIS."""
        r0, r1 = (int(v) for v in rows)
        c0, c1 = (int(v) for v in cols)
        out_l = np.full((r1 - r0, c1 - c0), np.nan)
        out_s = np.full_like(out_l, np.nan)
        onl, ons = self.out_shape
        _paint_window(self.lat_os, self.lat_ol, self.pos_s, self.pos_l, self.js0, self.js1,
                      self.il0, self.il1, self.status, self.box, self.row_lo, self.row_hi,
                      self.leaf_top, self.leaf_coef, self.leaf_box, ons, onl, r0, r1, c0, c1,
                      out_l, out_s)
        return out_l, out_s


def forward_plan(xform: Xform, image_size: tuple[int, int], out_shape: tuple[int, int], *,
                 patch: int = PATCH_SIZE, step: int | None = None,
                 chunk_rows: int = 64) -> ForwardPlan:
    """Plan ISIS's forward patch driver: ``xform`` input (s, l) -> output (s, l), ISIS
    coordinates, NaN where it fails; ``image_size``/``out_shape`` = (lines, samples)."""
    if patch < 2:
        raise OptionError(f"patch size {patch}: forward patches need at least 2 pixels")
    step = patch - 1 if step is None else int(step)
    lines, samples = (int(v) for v in image_size)
    onl, ons = (int(v) for v in out_shape)
    counter = _Counter(xform)
    s_first, s_last = _patch_axis(samples, 1, patch, step)
    l_first, l_last = _patch_axis(lines, 1, patch, step)
    pos_s, s_idx = np.unique(np.concatenate([s_first, s_last]), return_inverse=True)
    pos_l, l_idx = np.unique(np.concatenate([l_first, l_last]), return_inverse=True)
    js0, js1 = s_idx[:s_first.size], s_idx[s_first.size:]
    il0, il1 = l_idx[:l_first.size], l_idx[l_first.size:]
    lat_os = np.empty((pos_l.size, pos_s.size))
    lat_ol = np.empty_like(lat_os)
    for a in range(0, pos_l.size, chunk_rows):
        ll, ss = np.meshgrid(pos_l[a:a + chunk_rows], pos_s, indexing="ij")
        lat_os[a:a + chunk_rows], lat_ol[a:a + chunk_rows] = counter(ss, ll)
    npl, nps = l_first.size, s_first.size
    status = np.empty((npl, nps), np.uint8)
    box = np.zeros((npl, nps, 4), np.int32)
    corner_s = (js0, js1, js0, js1)
    for a in range(0, npl, chunk_rows):
        rows = np.arange(a, min(npl, a + chunk_rows))
        top_l, bottom_l = il0[rows][:, None], il1[rows][:, None]
        corner_l = (top_l, top_l, bottom_l, bottom_l)
        os4 = np.stack([lat_os[corner_l[k], corner_s[k][None, :]] for k in range(4)], -1)
        ol4 = np.stack([lat_ol[corner_l[k], corner_s[k][None, :]] for k in range(4)], -1)
        is4 = np.stack([np.broadcast_to(pos_s[corner_s[k]][None, :], os4.shape[:2])
                        for k in range(4)], -1)
        il4 = np.stack([np.broadcast_to(pos_l[corner_l[k]], os4.shape[:2])
                        for k in range(4)], -1)
        n = os4.shape[0] * os4.shape[1]
        st = np.empty(n, np.uint8)
        bx = np.zeros((n, 4), np.int64)
        _classify_many(os4.reshape(n, 4), ol4.reshape(n, 4),
                       np.ascontiguousarray(is4.reshape(n, 4)),
                       np.ascontiguousarray(il4.reshape(n, 4)), ons, onl, st, bx,
                       np.empty((n, 6)))
        status[rows] = st.reshape(rows.size, nps)
        box[rows] = bx.reshape(rows.size, nps, 4)
    leaf_top, leaf_coef, leaf_box = _split_patches(
        counter, status, s_first, s_last, l_first, l_last, ons, onl)
    # the output lines each row of patches can write, to skip rows far from a window
    painted = status == _PAINT
    row_lo = np.where(painted, box[..., 2], np.iinfo(np.int32).max).min(axis=1).astype(np.int64)
    row_hi = np.where(painted, box[..., 3], -1).max(axis=1).astype(np.int64)
    if leaf_top.size:
        np.minimum.at(row_lo, leaf_top // nps, leaf_box[:, 2])
        np.maximum.at(row_hi, leaf_top // nps, leaf_box[:, 3])
    log.debug("forward plan: %d x %d patches, %d split, %d leaves, %d points", npl, nps,
              int((status == _SPLIT).sum()), leaf_top.size, counter.points)
    return ForwardPlan((onl, ons), pos_s, pos_l, js0, js1, il0, il1, lat_os, lat_ol,
                       status, box, row_lo, row_hi, leaf_top, leaf_coef, leaf_box,
                       counter.points)


def _split_patches(xform: _Counter, status, s_first, s_last, l_first, l_last, ons, onl):
    """splitPatch, breadth first: the fitted leaves, sorted into ISIS's depth-first order."""
    pr, pc = np.nonzero(status == _SPLIT)
    nps = status.shape[1]
    top = (pr * nps + pc).astype(np.int64)
    ss, es = s_first[pc], s_last[pc]
    sl, el = l_first[pr], l_last[pr]
    path = np.zeros(top.size, np.int64)
    depth = 0
    leaves_top, leaves_key, leaves_coef, leaves_box = [], [], [], []
    while top.size and depth < _PATH_DIGITS:
        # the patches to split: tiny ones are dropped, the rest make four children
        keep = ~((es - ss < _MIN_PATCH) & (el - sl < _MIN_PATCH))
        top, ss, es, sl, el, path = (a[keep] for a in (top, ss, es, sl, el, path))
        ms, ml = (es + ss) / 2.0, (el + sl) / 2.0
        kids = [(ss, ms, sl, ml), (ms, es, sl, ml), (ss, ms, ml, el), (ms, es, ml, el)]
        top = np.tile(top, 4)
        ss, es, sl, el = (np.concatenate([k[i] for k in kids]) for i in range(4))
        path = np.concatenate([path * 4 + d for d in range(4)])
        depth += 1
        n = top.size
        if n == 0:
            break
        cs = np.stack([ss, es, ss, es], -1)
        cl = np.stack([sl, sl, el, el], -1)
        os4, ol4 = xform(cs, cl)
        st = np.empty(n, np.uint8)
        bx = np.zeros((n, 4), np.int64)
        cf = np.empty((n, 6))
        _classify_many(np.ascontiguousarray(os4), np.ascontiguousarray(ol4),
                       np.ascontiguousarray(cs), np.ascontiguousarray(cl), ons, onl, st, bx, cf)
        paint = st == _PAINT
        leaves_top.append(top[paint])
        leaves_key.append(path[paint] * 4 ** (_PATH_DIGITS - depth))
        leaves_coef.append(cf[paint])
        leaves_box.append(bx[paint])
        split = st == _SPLIT
        top, ss, es, sl, el, path = (a[split] for a in (top, ss, es, sl, el, path))
    if not leaves_top:
        return np.empty(0, np.int64), np.empty((0, 6)), np.empty((0, 4), np.int64)
    t = np.concatenate(leaves_top)
    key = np.concatenate(leaves_key)
    order = np.lexsort((key, t))
    return (t[order], np.ascontiguousarray(np.concatenate(leaves_coef)[order]),
            np.ascontiguousarray(np.concatenate(leaves_box)[order]))


# --------------------------------------------------------------------------- public


def _window_offset(grid: MapGrid, window: MapGrid) -> tuple[int, int] | None:
    """(row0, col0) of ``window`` inside ``grid``, or None when it is not a subgrid."""
    if window.projection is not grid.projection and window.projection != grid.projection:
        return None
    res = grid.resolution
    if abs(window.resolution - res) > 1e-9 * res:
        return None
    col = (window.ulx - grid.ulx) / res
    row = (grid.uly - window.uly) / res
    if abs(col - round(col)) > 1e-6 or abs(row - round(row)) > 1e-6:
        return None
    row0, col0 = int(round(row)), int(round(col))
    if row0 < 0 or col0 < 0:
        return None
    return row0, col0


class IsisWarper:
    """ISIS's warp for one camera, shape and product grid; windows on demand.

    Build it once per projector (the forward driver plans the whole input image the
    first time a window is asked for, then reuses the plan; thread-safe). ``tile``:
    None = what modern cam2map picks (framing and other cameras: the reverse driver
    from 4 x 4 tiles; line scanners: forward 5 x 5 patches); N = the reverse driver
    from N x N tiles for any camera (128 = ISIS 3.1). ``trim``: cam2map's TRIM range in
    the map's conventions (None when TRIM is off or DEFAULTRANGE=MINIMIZE);
    ``occlusion``: cam2map's OCCLUSION test (reverse driver, as in cam2mapReverse).
    """

    def __init__(self, sensor: SensorModel, shape: ShapeModel, grid: MapGrid, *,
                 tile: int | None = None,
                 trim: tuple[float, float, float, float] | None = None,
                 occlusion: bool = False, tolerance: float = 1e-6) -> None:
        if tile is not None and int(tile) < 1:
            raise OptionError(f"--warp-tile {tile}: the start tile must be >= 1 pixel")
        self.sensor, self.shape, self.grid = sensor, shape, grid
        self.trim, self.occlusion, self.tolerance = trim, occlusion, tolerance
        forward = tile is None and getattr(sensor, "kind", "frame") == "linescan"
        self.driver = "forward" if forward else "reverse"
        self.tile = PATCH_SIZE if forward else (MODERN_FRAME_TILE if tile is None
                                                 else int(tile))
        self._product_plan: ForwardPlan | None = None
        self._window_plan: tuple[MapGrid, ForwardPlan] | None = None
        self._lock = threading.Lock()

    def window(self, window: MapGrid | None = None, *, within: MapGrid | None = None
               ) -> IsisWarp:
        """Input coordinates for ``window`` of the product (default: all of it).

        A window that is not a subgrid of the product (another resolution, a fractional
        offset: a viewer's viewport) is warped as a product of its own; ``within`` names
        the window that ``window`` is a strip of, so that each strip is warped as a part
        of it (the same coordinates as the whole, strip by strip).
        """
        window = window or self.grid
        grid = self.grid
        offset = _window_offset(grid, window)
        if offset is None:
            log.debug("isis warp: window is not a subgrid of the product; warping it alone")
            grid = window if within is None else within
            offset = _window_offset(grid, window) or (0, 0)
        row0, col0 = offset
        rows, cols = (row0, row0 + window.lines), (col0, col0 + window.samples)
        if self.driver == "forward":
            plan = self._plan(grid)
            iline, isamp = plan.coordinates(rows, cols)
            evaluated = plan.evaluated
        else:
            xform = reverse_xform(self.sensor, self.shape, grid, trim=self.trim,
                                  occlusion=self.occlusion, tolerance=self.tolerance)
            iline, isamp, evaluated = quad_tree(
                xform, rows, cols, tile=self.tile, end=END_QUAD_SIZE,
                force=force_point(self.sensor, self.shape, grid))
        iline -= 0.5
        isamp -= 0.5
        return IsisWarp(iline, isamp, self.driver, self.tile, evaluated)

    def patch_lattice(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Where the forward driver's patch corners land on the product grid: output
        (sample, line), ISIS 1-based, one row per input line of corners (NaN where the
        camera misses); None for the reverse driver."""
        if self.driver != "forward":
            return None
        plan = self._plan(self.grid)
        return plan.lat_os, plan.lat_ol

    def _plan(self, grid: MapGrid) -> ForwardPlan:
        """The forward plan on ``grid``, computed once by whichever thread asks first.

        The product's is kept; so is the last other grid's (a viewport whose strips
        all need it).
        """
        with self._lock:
            if grid is self.grid or grid == self.grid:
                if self._product_plan is None:
                    self._product_plan = self._new_plan(grid)
                return self._product_plan
            if self._window_plan is None or self._window_plan[0] != grid:
                self._window_plan = (grid, self._new_plan(grid))
            return self._window_plan[1]

    def _new_plan(self, grid: MapGrid) -> ForwardPlan:
        xform = forward_xform(self.sensor, self.shape, grid, trim=self.trim)
        return forward_plan(xform, self.sensor.image_size, grid.shape)


def isis_warp(sensor: SensorModel, shape: ShapeModel, grid: MapGrid,
              window: MapGrid | None = None, *,
              tile: int | None = None,
              trim: tuple[float, float, float, float] | None = None,
              tolerance: float = 1e-6) -> IsisWarp:
    """The input coordinates ISIS cam2map would use on ``window`` of the product ``grid``.

    One-shot form of :class:`IsisWarper` (see there for ``tile`` and ``trim``).
    """
    return IsisWarper(sensor, shape, grid, tile=tile, trim=trim,
                      tolerance=tolerance).window(window)
