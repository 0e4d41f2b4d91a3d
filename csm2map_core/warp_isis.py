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
    it is split into quadrants. Quads with some failed corners are split too. Below
    ``end`` pixels (``eline - sline < end``) every pixel is transformed instead. Quads
    whose four corners all fail are dropped (Null) unless a walk along their edges and
    centre cross (every 4 px) finds a point that transforms, or they hold the "force"
    point (cam2map: the projected centre of the input image), in which case they split.
    Modern cam2map uses 4 x 4 tiles for framing cameras; ISIS 3.1 used 128 (end 8).

Forward patch driver (processPatchTransform; line scanners, modern cam2map)
    The *input* image is cut into 5 x 5 pixel patches stepping 4. The four corners of a
    patch are projected to output pixels; an affine map output -> input is fitted to
    them by least squares and every output pixel of the patch's bounding box is filled
    from it (later patches overwrite earlier ones). A patch is split into four when a
    corner fails, a fit residual exceeds 0.5 px, or its box covers more than half the
    output.

All arithmetic is done in ISIS pixel coordinates (1-based, pixel centres at integers)
and follows ISIS's order of operations, so that decisions at the 0.5 px thresholds come
out as ISIS's do. The public results are CSM coordinates (ISIS - 0.5), NaN where ISIS
writes Null, ready for :func:`csm2map_core.resample.interpolate`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .errors import OptionError
from .grid import MapGrid
from .ground import ground_to_map, image_points_to_ground, map_to_image
from .jit import ngjit
from .shape import ShapeModel

__all__ = [
    "IsisWarp",
    "Xform",
    "MODERN_FRAME_TILE",
    "ISIS31_TILE",
    "END_QUAD_SIZE",
    "MIDPOINT_TOLERANCE",
    "isis_warp",
    "reverse_xform",
    "force_point",
    "quad_tree",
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


def reverse_xform(sensor, shape: ShapeModel, grid: MapGrid, *,
                  trim: tuple[float, float, float, float] | None = None,
                  tolerance: float = 1e-6) -> Xform:
    """cam2mapReverse::Xform on ``grid``: output (sample, line) -> input (sample, line).

    ISIS 1-based coordinates on both sides; map x = ULX + (s - 0.5) res. NaN where the
    map point has no ground point, the camera does not see it, or it falls outside
    the image ([0.5, N + 0.5] in ISIS coordinates).
    """
    lines, samples = sensor.image_size

    def xform(osamp: np.ndarray, oline: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = grid.ulx + (osamp - 0.5) * grid.resolution
        y = grid.uly - (oline - 0.5) * grid.resolution
        line, sample = map_to_image(sensor, shape, grid.projection, x, y, trim=trim,
                                    tolerance=tolerance)
        with np.errstate(invalid="ignore"):
            inside = (line >= 0) & (sample >= 0) & (line <= lines) & (sample <= samples)
        return (np.where(inside, sample + 0.5, np.nan).reshape(osamp.shape),
                np.where(inside, line + 0.5, np.nan).reshape(osamp.shape))

    return xform


def force_point(sensor, shape: ShapeModel, grid: MapGrid) -> tuple[float, float] | None:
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
    x, y = ground_to_map(grid.projection, ground)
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
    tl, tc = np.meshgrid(np.arange(tr0, tr1), np.arange(tc0, tc1), indexing="ij")
    sl = (tl.ravel() * tile + 1).astype(np.int64)
    ss = (tc.ravel() * tile + 1).astype(np.int64)
    quads = np.stack([sl, ss, sl + tile - 1, ss + tile - 1], axis=1)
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


def isis_warp(sensor, shape: ShapeModel, grid: MapGrid, window: MapGrid | None = None, *,
              tile: int | None = None,
              trim: tuple[float, float, float, float] | None = None,
              tolerance: float = 1e-6) -> IsisWarp:
    """The input coordinates ISIS cam2map would use on ``window`` of the product ``grid``.

    ``grid`` is the whole output grid (ISIS anchors its tiles and patches to it);
    ``window`` (default: all of it) is a part of it at the same resolution. A window
    that is not a subgrid (another resolution, a fractional offset: a viewer's
    viewport) is treated as a product of its own. ``tile``: None = what modern cam2map
    picks (framing: reverse driver from 4 x 4 tiles); N = the reverse driver from N x N
    tiles for any camera (128 = ISIS 3.1). ``trim``: cam2map's TRIM range in the map's
    conventions (None when TRIM is off or DEFAULTRANGE=MINIMIZE).
    """
    window = window or grid
    offset = _window_offset(grid, window)
    if offset is None:
        log.debug("isis_warp: window is not a subgrid of the product; using it as the grid")
        grid, offset = window, (0, 0)
    kind = getattr(sensor, "kind", "frame")
    if tile is None and kind == "linescan":
        raise OptionError(
            "--warp isis for line scanners (ISIS's forward patch driver) is not available "
            "yet; pass --warp-tile N to use the reverse quad tree, or --warp exact")
    start = MODERN_FRAME_TILE if tile is None else int(tile)
    if start < 1:
        raise OptionError(f"--warp-tile {tile}: the start tile must be >= 1 pixel")
    xform = reverse_xform(sensor, shape, grid, trim=trim, tolerance=tolerance)
    row0, col0 = offset
    iline, isamp, evaluated = quad_tree(
        xform, (row0, row0 + window.lines), (col0, col0 + window.samples), tile=start,
        end=END_QUAD_SIZE, force=force_point(sensor, shape, grid))
    iline -= 0.5
    isamp -= 0.5
    return IsisWarp(iline, isamp, "reverse", start, evaluated)
