"""Output pixel -> input image coordinates, on a coarse grid refined where it must be.

For an output window (any :class:`~csm2map_core.grid.MapGrid`), the camera is evaluated
exactly at nodes every ``step`` output pixels; in between, the resampler interpolates
the node coordinates bilinearly. A cell gets exact per-pixel coordinates instead when
the nodes cannot be trusted there:

* a node failed (off the body, facing away, trimmed, no camera solution);
* the image boundary passes near the cell: its pixels take the bilinear coordinates,
  except those within twice the tolerance of an edge, which are evaluated exactly (so
  that the valid-pixel mask is exact);
* the grid curves: the bilinear error estimated from the nodes' second differences
  exceeds ``refine_tolerance`` (input pixels, or output pixels when an output pixel is
  larger than an input pixel): the cell takes its coordinates from a sub-grid
  ``SUBDIVIDE`` times finer (or from every pixel, when even that would not do).

Cells whose four nodes all failed stay empty, and so do cells whose four nodes lie
beyond one edge of the image by more than their estimated error: a thin image in a
large window leaves most of the window there, where a line scanner's extrapolated
model curves wildly but nothing can come inside. ``dense`` evaluates every pixel.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..grid.map_grid import MapGrid
from ..resample import OUTSIDE_CELL, cell_extent, dense_layout, interpolate
from ..shape.ground import map_to_image
from ..shape.models import DemShape, ShapeModel, SphereShape

if TYPE_CHECKING:
    from ..camera.base import SensorModel

__all__ = ["CoordinateField", "HeightLayers", "coordinate_field", "expand_field",
           "DEFAULT_REFINE_TOLERANCE"]

log = logging.getLogger(__name__)

#: Estimated bilinear error above which a cell is evaluated per pixel: input pixels, or
#: output pixels where those are larger (zoomed-out windows).
DEFAULT_REFINE_TOLERANCE = 0.01
#: Curved cells are first refined on a sub-grid this many times finer than the step.
SUBDIVIDE = 4
#: When more than this fraction of the cells curves, the whole window uses the sub-grid.
WHOLE_SUBGRID_FRACTION = 0.25


@dataclass(frozen=True)
class CoordinateField:
    """CSM input coordinates for every pixel of an output window, as resample_coarse takes."""

    step: int
    out_shape: tuple[int, int]
    node_line: np.ndarray
    node_sample: np.ndarray
    cell_dense: np.ndarray
    dense_line: np.ndarray
    dense_sample: np.ndarray
    evaluated: int
    #: A DEM's height terms (:class:`HeightLayers`), or None (the nodes are the answer).
    layers: HeightLayers | None = None

    @property
    def refined_cells(self) -> int:
        """Cells that carry per-pixel coordinates (exact, or bilinear with exact edges)."""
        return int((self.cell_dense >= 0).sum())

    def coordinates(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Coordinate arrays whose range holds every pixel's (for source_window)."""
        out = [(self.node_line, self.node_sample), (self.dense_line, self.dense_sample)]
        if self.layers is not None:  # the height terms move pixels off their nodes
            reach = float(np.max(self.layers.bound, initial=0.0)) + 1.0
            out += [(self.node_line - reach, self.node_sample - reach),
                    (self.node_line + reach, self.node_sample + reach)]
        return out


def _second_difference_error(nodes: np.ndarray) -> np.ndarray:
    """Per cell, |f''| h^2 / 8 estimated from the nodes along both axes (pixels)."""
    ny, nx = nodes.shape
    err = np.zeros((ny, nx))
    with np.errstate(invalid="ignore"):
        if nx >= 3:
            d = np.abs(nodes[:, :-2] - 2 * nodes[:, 1:-1] + nodes[:, 2:]) / 8.0
            err[:, 1:-1] += d
            err[:, 0] += d[:, 0]
            err[:, -1] += d[:, -1]
        if ny >= 3:
            d = np.abs(nodes[:-2] - 2 * nodes[1:-1] + nodes[2:]) / 8.0
            err[1:-1] += d
            err[0] += d[0]
            err[-1] += d[-1]
    err = np.nan_to_num(err, nan=0.0)
    return np.maximum.reduce([err[:-1, :-1], err[1:, :-1], err[:-1, 1:], err[1:, 1:]])


def _input_pixels_per_output_pixel(node_line: np.ndarray, node_sample: np.ndarray,
                                   step: int) -> np.ndarray:
    """Per cell, the input-pixel size of one output pixel (at least 1): the shorter of
    its two sides, each the mean over the cell's two node edges along that axis.

    Local, and the shorter side: near a pole an equirectangular pixel is stretched
    along the parallel only (two input pixels wide, one tall), and a tolerance relaxed
    by the stretch (or by the window's median) would let the coarse grid be off by
    more than 0.01 of the pixel's real size (docs/seams_poles_crops.md).
    """
    with np.errstate(invalid="ignore"):
        along_x = np.hypot(np.diff(node_line, axis=1), np.diff(node_sample, axis=1)) / step
        along_y = np.hypot(np.diff(node_line, axis=0), np.diff(node_sample, axis=0)) / step
        sx = (along_x[:-1] + along_x[1:]) / 2.0
        sy = (along_y[:, :-1] + along_y[:, 1:]) / 2.0
        side = np.fmin(sx, sy)
    return np.maximum(1.0, np.nan_to_num(side, nan=1.0))


def _near_boundary(node_line: np.ndarray, node_sample: np.ndarray,
                   image_size: tuple[int, int], margin: np.ndarray) -> np.ndarray:
    """Cells whose node box, widened by ``margin`` px, reaches an edge of the image."""
    def box(nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        corners = [nodes[:-1, :-1], nodes[1:, :-1], nodes[:-1, 1:], nodes[1:, 1:]]
        return np.minimum.reduce(corners) - margin, np.maximum.reduce(corners) + margin

    lines, samples = image_size
    with np.errstate(invalid="ignore"):
        l0, l1 = box(node_line)
        s0, s1 = box(node_sample)
        overlaps_l = (l1 >= 0) & (l0 <= lines)
        overlaps_s = (s1 >= 0) & (s0 <= samples)
        at_line_edge = ((l0 <= 0) & (l1 >= 0)) | ((l0 <= lines) & (l1 >= lines))
        at_sample_edge = ((s0 <= 0) & (s1 >= 0)) | ((s0 <= samples) & (s1 >= samples))
    return (at_line_edge & overlaps_s) | (at_sample_edge & overlaps_l)


def _beyond_edge(node_line: np.ndarray, node_sample: np.ndarray,
                 image_size: tuple[int, int], margin: np.ndarray) -> np.ndarray:
    """Cells whose four nodes all lie beyond the same image edge by more than ``margin``
    (per cell, px): their coordinates, bilinear or exact, stay outside the image."""
    lines, samples = image_size

    def corners(nodes: np.ndarray) -> list[np.ndarray]:
        return [nodes[:-1, :-1], nodes[1:, :-1], nodes[:-1, 1:], nodes[1:, 1:]]

    with np.errstate(invalid="ignore"):
        lo_l, hi_l = np.minimum.reduce(corners(node_line)), np.maximum.reduce(corners(node_line))
        lo_s = np.minimum.reduce(corners(node_sample))
        hi_s = np.maximum.reduce(corners(node_sample))
        return ((hi_l < -margin) | (lo_l > lines + margin) | (hi_s < -margin)
                | (lo_s > samples + margin))


def _bilinear_at(nodes, py, px, step, cj, ci):
    """Bilinear node values at output pixels (py, px) of cells (cj, ci)."""
    fy, fx = (py - cj * step) / step, (px - ci * step) / step
    return ((1 - fy) * ((1 - fx) * nodes[cj, ci] + fx * nodes[cj, ci + 1])
            + fy * ((1 - fx) * nodes[cj + 1, ci] + fx * nodes[cj + 1, ci + 1]))


def _bilinear_into(out_line, out_sample, node_line, node_sample, py, px, step, cj, ci):
    """Bilinear node coordinates at output pixels (py, px) of cells (cj, ci)."""
    out_line[:] = _bilinear_at(node_line, py, px, step, cj, ci)
    out_sample[:] = _bilinear_at(node_sample, py, px, step, cj, ci)


def _from_sub_grid(dense_line, dense_sample, fine, py, px, sub, sensor: SensorModel,
                   shape: ShapeModel, grid: MapGrid, trim,
                   occlusion, tolerance) -> int:
    """Replace the ``fine`` pixels' coordinates by bilinear ones from a ``sub``-px grid.

    Only the sub-grid nodes those pixels need are evaluated; returns how many.
    """
    fy, fx = py[fine] // sub, px[fine] // sub
    width = int(fx.max()) + 2
    keys = np.concatenate([(fy + a) * width + (fx + b) for a in (0, 1) for b in (0, 1)])
    nodes, index = np.unique(keys, return_inverse=True)
    node_y, node_x = np.divmod(nodes, width)
    nl, ns = map_to_image(sensor, shape, grid.require_projection(),
                          grid.ulx + (node_x * sub + 0.5) * grid.resolution,
                          grid.uly - (node_y * sub + 0.5) * grid.resolution,
                          trim=trim, occlusion=occlusion, tolerance=tolerance)
    k = index.reshape(4, -1)
    ty = (py[fine] - fy * sub) / sub
    tx = (px[fine] - fx * sub) / sub
    for out, vals in ((dense_line, nl), (dense_sample, ns)):
        out[fine] = ((1 - ty) * ((1 - tx) * vals[k[0]] + tx * vals[k[1]])
                     + ty * ((1 - tx) * vals[k[2]] + tx * vals[k[3]]))
    return len(nodes)


def _dense_pixels(need: np.ndarray, step: int, out_shape: tuple[int, int],
                  nodes: tuple[int, int], total: int) -> tuple[np.ndarray, np.ndarray]:
    """Output (row, col) of every pixel of the flagged cells, in dense_layout's order."""
    (h, w), (ny, nx) = out_shape, nodes
    js, is_ = np.nonzero(need)  # row-major, as dense_layout stores the cells

    def extent(index: np.ndarray, n_out: int, n_nodes: int):
        start = np.minimum(index * step, n_out)
        stop = np.where(index == n_nodes - 2, n_out, np.minimum(index * step + step, n_out))
        return start, np.maximum(stop, start)

    r0, r1 = extent(js, h, ny)
    c0, c1 = extent(is_, w, nx)
    ncols = c1 - c0
    sizes = (r1 - r0) * ncols
    cell = np.repeat(np.arange(len(js)), sizes)
    local = np.arange(total) - np.repeat(np.cumsum(sizes) - sizes, sizes)
    return r0[cell] + local // ncols[cell], c0[cell] + local % ncols[cell]


#: A DEM's height terms are evaluated every this many nodes (and interpolated between):
#: they vary as slowly as the view direction.
LAYER_NODES = 4


@dataclass(frozen=True)
class HeightLayers:
    """The height terms of a coarse grid over a DEM.

    The nodes hold the image coordinates of the sphere of radius ``r0``; a pixel whose
    DEM radius is r (bilinear, as the DEM shape reads it) is at ``node + t * (d1 + t *
    d2)``, t = r - r0, all node arrays interpolated bilinearly to the pixel: the
    camera's dependence on height is smooth (a quadratic through r0 and r0 +- delta),
    the DEM's (kinks at its pixel borders) is exact per pixel. ``dem_line`` and
    ``dem_sample`` are the nodes' DEM positions.
    """

    r0: float
    d1_line: np.ndarray
    d2_line: np.ndarray
    d1_sample: np.ndarray
    d2_sample: np.ndarray
    dem_line: np.ndarray
    dem_sample: np.ndarray
    dem_values: np.ndarray
    dem_special: np.ndarray
    bound: np.ndarray  # per node: the largest |t * (d1 + t * d2)| over the DEM's radii
    #: per node: the node's own coordinates (at its DEM radius), and how far a pixel of a
    #: cell around it may lie from them for the DEM's relief within one cell
    at_line: np.ndarray
    at_sample: np.ndarray
    relief: np.ndarray
    #: per node: seen on the sphere but without usable terms (a global DEM's seam between
    #: its neighbours, no DEM radius under it): its cells take the camera through the DEM
    lost: np.ndarray

    def kernel_arguments(self) -> tuple:
        """What the resampler takes as ``layers`` (resample.resample_coarse): the node
        terms stacked (d1_line, d2_line, d1_sample, d2_sample, dem_line, dem_sample),
        the DEM's pixels and classes, r0."""
        terms = np.stack([self.d1_line, self.d2_line, self.d1_sample, self.d2_sample,
                          self.dem_line, self.dem_sample])
        return (terms, self.dem_values, self.dem_special, float(self.r0))

    def terms(self, py: np.ndarray, px: np.ndarray, step: int) -> tuple[np.ndarray, np.ndarray]:
        """The height terms (line, sample) at output pixels (py, px)."""
        ny, nx = self.dem_line.shape
        cj, ci = np.minimum(py // step, ny - 2), np.minimum(px // step, nx - 2)
        fy, fx = (py - cj * step) / step, (px - ci * step) / step
        # the six node arrays at once, their four corners by flat index
        stack = self.kernel_arguments()[0].reshape(6, -1)
        first = cj * nx + ci
        a, b = stack[:, first], stack[:, first + 1]
        c, d = stack[:, first + nx], stack[:, first + nx + 1]
        d1l, d2l, d1s, d2s, dl, ds = ((1 - fy) * ((1 - fx) * a + fx * b)
                                      + fy * ((1 - fx) * c + fx * d))
        values, classes = interpolate(self.dem_values, self.dem_special, dl, ds, "bilinear")
        t = np.where(classes == 0, values.astype(np.float64), np.nan) - self.r0
        return t * (d1l + t * d2l), t * (d1s + t * d2s)


def _upsampled(coarse: np.ndarray, rows: np.ndarray, cols: np.ndarray, ny: int, nx: int
               ) -> np.ndarray:
    """Node values given at node rows ``rows`` and columns ``cols``, bilinear at every
    node (NaN where a coarse node is)."""
    fine_r, fine_c = np.arange(ny), np.arange(nx)
    jr = np.clip(np.searchsorted(rows, fine_r, side="right") - 1, 0, len(rows) - 2)
    jc = np.clip(np.searchsorted(cols, fine_c, side="right") - 1, 0, len(cols) - 2)
    fr = ((fine_r - rows[jr]) / (rows[jr + 1] - rows[jr]))[:, None]
    fc = ((fine_c - cols[jc]) / (cols[jc + 1] - cols[jc]))[None, :]
    a, b = coarse[jr][:, jc], coarse[jr][:, jc + 1]
    c, d = coarse[jr + 1][:, jc], coarse[jr + 1][:, jc + 1]
    return (1 - fr) * ((1 - fc) * a + fc * b) + fr * ((1 - fc) * c + fc * d)


def _height_layers(sensor: SensorModel, shape: DemShape, grid: MapGrid, xx: np.ndarray,
                   yy: np.ndarray, trim, tolerance: float
                   ) -> tuple[np.ndarray, np.ndarray, HeightLayers, int] | None:
    """The nodes on the sphere r0 and a DEM's height terms (see :class:`HeightLayers`);
    with the number of camera evaluations. None when no DEM pixel lies under the nodes."""
    projection = grid.require_projection()
    ny, nx = xx.shape
    lat, lon = projection.to_latlon(xx.ravel(), yy.ravel())
    ok = np.isfinite(lat) & np.isfinite(lon)
    dem_line = np.full(lat.shape, np.nan)
    dem_sample = np.full(lat.shape, np.nan)
    if ok.any():
        lat_c, lon_e = projection.to_ocentric_east(lat[ok], lon[ok])
        dem_line[ok], dem_sample[ok] = shape.pixel_of(lat_c, lon_e)
    dem_line, dem_sample = dem_line.reshape((ny, nx)), dem_sample.reshape((ny, nx))
    low, high = shape.radius_range(dem_line, dem_sample)
    if not np.isfinite(low):
        return None
    r0 = 0.5 * (low + high)
    delta = max(0.5 * (high - low), 1.0)

    def image_at(radius: float, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        sphere = SphereShape(radius, shape.radii)
        return map_to_image(sensor, sphere, projection, x, y, trim=trim, tolerance=tolerance)

    line0, sample0 = (a.reshape(ny, nx) for a in image_at(r0, xx, yy))
    rows = np.unique(np.r_[np.arange(0, ny, LAYER_NODES), ny - 1])
    cols = np.unique(np.r_[np.arange(0, nx, LAYER_NODES), nx - 1])
    cx, cy = xx[np.ix_(rows, cols)], yy[np.ix_(rows, cols)]
    shape_c = (len(rows), len(cols))
    up_l, up_s = (a.reshape(shape_c) for a in image_at(r0 + delta, cx, cy))
    down_l, down_s = (a.reshape(shape_c) for a in image_at(r0 - delta, cx, cy))
    terms = []
    for up, down, mid in ((up_l, down_l, line0), (up_s, down_s, sample0)):
        mid_c = mid[np.ix_(rows, cols)]
        terms.append(_upsampled((up - down) / (2 * delta), rows, cols, ny, nx))
        terms.append(_upsampled((up - 2 * mid_c + down) / (2 * delta * delta), rows, cols,
                                ny, nx))
    d1_line, d2_line, d1_sample, d2_sample = terms
    dem_width = shape.pixels[0].shape[1]
    with np.errstate(invalid="ignore"):
        bound = (np.maximum(np.abs(d1_line), np.abs(d1_sample)) * delta
                 + np.maximum(np.abs(d2_line), np.abs(d2_sample)) * delta * delta)
        # a global DEM's seam between nodes: their positions cannot be interpolated
        jump = np.zeros((ny, nx), bool)
        jump[:, 1:] |= np.abs(np.diff(dem_sample, axis=1)) > 0.5 * dem_width
        jump[:, :-1] |= jump[:, 1:].copy()
        jump[1:, :] |= np.abs(np.diff(dem_sample, axis=0)) > 0.5 * dem_width
        jump[:-1, :] |= jump[1:, :].copy()
    unusable = ~np.isfinite(bound) | ~np.isfinite(dem_line) | jump
    lost = unusable & np.isfinite(line0)
    line0 = np.where(unusable, np.nan, line0)
    sample0 = np.where(unusable, np.nan, sample0)
    values, special = shape.pixels
    # the nodes at their own radius, and the relief a cell may hold: the DEM's bilinear
    # surface changes by at most twice its largest step between neighbouring pixels per
    # DEM pixel (the cross term), along the cell's diagonal (span: the largest node-to-
    # node move, in DEM pixels)
    with np.errstate(invalid="ignore"):
        node_values, node_classes = interpolate(values, special, dem_line.ravel(),
                                                dem_sample.ravel(), "bilinear")
        t = np.where(node_classes == 0, node_values.astype(np.float64), np.nan).reshape(ny, nx)
        t -= r0
        at_line = line0 + t * (d1_line + t * d2_line)
        at_sample = sample0 + t * (d1_sample + t * d2_sample)
        span = max(float(np.nanmax(np.abs(np.diff(a, axis=k)), initial=0.0))
                   for a in (dem_line, dem_sample) for k in (0, 1))
        dr = min(2.0 * math.sqrt(2.0) * span * _largest_step(values, special, dem_line,
                                                            dem_sample), 2.0 * delta)
        relief = (np.maximum(np.abs(d1_line), np.abs(d1_sample))
                  + 2.0 * np.abs(t) * np.maximum(np.abs(d2_line), np.abs(d2_sample))) * dr
    layers = HeightLayers(r0, d1_line, d2_line, d1_sample, d2_sample, dem_line, dem_sample,
                          values, special, np.where(unusable, 0.0, bound),
                          np.where(unusable, np.nan, at_line),
                          np.where(unusable, np.nan, at_sample), np.nan_to_num(relief), lost)
    return line0, sample0, layers, ny * nx + 2 * len(rows) * len(cols)


def _largest_step(values: np.ndarray, special: np.ndarray, line: np.ndarray,
                  sample: np.ndarray) -> float:
    """The largest radius difference between neighbouring DEM pixels under the positions."""
    lines, samples = values.shape
    with np.errstate(invalid="ignore"):
        l0 = max(0, int(np.nanmin(line)) - 2)
        l1 = min(lines, int(np.nanmax(line)) + 3)
        s0 = max(0, int(np.nanmin(sample)) - 2)
        s1 = min(samples, int(np.nanmax(sample)) + 3)
        v = np.where(special[l0:l1, s0:s1] == 0, values[l0:l1, s0:s1], np.nan)
        steps = [np.abs(np.diff(v.astype(np.float64), axis=k)) for k in (0, 1)]
        return max(float(np.nanmax(d, initial=0.0)) for d in steps)


def coordinate_field(
    sensor: SensorModel,
    shape: ShapeModel,
    grid: MapGrid,
    *,
    step: int = 16,
    dense: bool = False,
    trim: tuple[float, float, float, float] | None = None,
    occlusion: bool = False,
    refine_tolerance: float = DEFAULT_REFINE_TOLERANCE,
    tolerance: float = 1e-6,
) -> CoordinateField:
    """Input coordinates for the output ``grid`` (see the module's docstring)."""
    h, w = grid.lines, grid.samples
    step = 1 if dense else max(1, int(step))
    ny = max(2, -(-(h - 1) // step) + 1)
    nx = max(2, -(-(w - 1) // step) + 1)
    cols = np.arange(nx) * step
    rows = np.arange(ny) * step
    x = grid.ulx + (cols + 0.5) * grid.resolution
    y = grid.uly - (rows + 0.5) * grid.resolution
    xx, yy = np.meshgrid(x, y)
    # Over a DEM the nodes are those of one sphere plus height terms (HeightLayers): the
    # DEM's kinks every DEM pixel would otherwise refine most cells (the CTX job over a
    # 463 m DEM evaluated the camera 13 times as often; measured). Occlusion needs the
    # DEM's own rays at each node, so it keeps them.
    layered = (_height_layers(sensor, shape, grid, xx, yy, trim, tolerance)
               if step > 1 and not occlusion and isinstance(shape, DemShape) else None)
    if layered is None:
        line, sample = map_to_image(sensor, shape, grid.require_projection(), xx, yy,
                                    trim=trim, occlusion=occlusion, tolerance=tolerance)
        node_line, node_sample = line.reshape(ny, nx), sample.reshape(ny, nx)
        layers, evaluated = None, ny * nx
    else:
        node_line, node_sample, layers, evaluated = layered
    if step == 1:
        empty = np.full((ny - 1, nx - 1), -1, np.int64)
        return CoordinateField(step, (h, w), node_line, node_sample, empty,
                               np.empty(0), np.empty(0), evaluated)

    failed = ~np.isfinite(node_line)
    corners_failed = [failed[:-1, :-1], failed[1:, :-1], failed[:-1, 1:], failed[1:, 1:]]
    any_failed = np.logical_or.reduce(corners_failed)
    all_failed = np.logical_and.reduce(corners_failed)
    curvature = np.maximum(_second_difference_error(node_line),
                           _second_difference_error(node_sample))
    # The tolerance is in output pixels: when an output pixel covers several input
    # pixels (a zoomed-out viewer window), it is that many input pixels.
    base_tolerance = refine_tolerance
    refine_tolerance = refine_tolerance * _input_pixels_per_output_pixel(
        node_line, node_sample, step)
    # A sub-grid SUBDIVIDE times finer cuts the bilinear error SUBDIVIDE^2 times; cells
    # curved beyond even that, or with failed nodes, are evaluated at every pixel.
    sub = max(1, step // SUBDIVIDE)
    gain = (step / sub) ** 2
    # Over a DEM the image edges are judged from the nodes at their own radius, widened
    # by the relief a cell may hold.
    spread: float | np.ndarray = 0.0
    if layers is None:
        edge_line, edge_sample = node_line, node_sample
    else:
        edge_line, edge_sample = layers.at_line, layers.at_sample
        spread = _cell_max(layers.relief)
    outside = _beyond_edge(edge_line, edge_sample, sensor.image_size,
                           2.0 * curvature + 1.0 + spread)
    exact = ((any_failed & ~all_failed) | (curvature > refine_tolerance * gain)) & ~outside
    if layers is not None:  # a curved sphere: a sub-grid would not know the DEM either
        exact |= (curvature > refine_tolerance) & ~outside
        exact |= _cell_max(layers.lost)
    curved = (curvature > refine_tolerance) & ~exact & ~outside
    if curved.mean() > WHOLE_SUBGRID_FRACTION and sub < step:
        # Most of the window curves: a finer coarse grid everywhere is cheaper.
        return coordinate_field(sensor, shape, grid, step=sub, trim=trim, occlusion=occlusion,
                                refine_tolerance=base_tolerance, tolerance=tolerance)
    # Bilinear coordinates are within refine_tolerance of the truth elsewhere; only pixels
    # that close to the image boundary can change side, and only those are re-evaluated.
    margin = 2.0 * refine_tolerance
    edge = (_near_boundary(edge_line, edge_sample, sensor.image_size, margin + spread)
            & ~any_failed)
    need = exact | curved | edge
    cell_dense, total = dense_layout(need, step, (h, w))
    cell_dense[outside & ~need] = OUTSIDE_CELL
    dense_line = np.empty(total)
    dense_sample = np.empty(total)
    if total:
        py, px = _dense_pixels(need, step, (h, w), (ny, nx), total)
        cj, ci = np.minimum(py // step, ny - 2), np.minimum(px // step, nx - 2)
        _bilinear_into(dense_line, dense_sample, node_line, node_sample, py, px, step, cj, ci)
        if layers is not None:
            with np.errstate(invalid="ignore"):
                dl, ds = layers.terms(py, px, step)
                dense_line += dl
                dense_sample += ds
        fine = curved[cj, ci]
        if fine.any():
            evaluated += _from_sub_grid(dense_line, dense_sample, fine, py, px, sub, sensor,
                                        shape, grid, trim, occlusion, tolerance)
        lines, samples = sensor.image_size
        near = margin[cj, ci]
        with np.errstate(invalid="ignore"):
            close = ((np.abs(dense_line) <= near) | (np.abs(dense_line - lines) <= near)
                     | (np.abs(dense_sample) <= near)
                     | (np.abs(dense_sample - samples) <= near))
        redo = exact[cj, ci] | close | ~np.isfinite(dense_line)
        if redo.any():
            dl, ds = map_to_image(sensor, shape, grid.require_projection(),
                                  grid.ulx + (px[redo] + 0.5) * grid.resolution,
                                  grid.uly - (py[redo] + 0.5) * grid.resolution,
                                  trim=trim, occlusion=occlusion, tolerance=tolerance)
            dense_line[redo], dense_sample[redo] = dl, ds
            evaluated += int(redo.sum())
    log.debug("coordinate field %dx%d: %d nodes, %d refined cells (%d px)", w, h, ny * nx,
              int(need.sum()), total)
    return CoordinateField(step, (h, w), node_line, node_sample, cell_dense, dense_line,
                           dense_sample, evaluated, layers)


def _cell_max(nodes: np.ndarray) -> np.ndarray:
    """Per cell, the largest of its four nodes' values."""
    return np.maximum.reduce([nodes[:-1, :-1], nodes[1:, :-1], nodes[:-1, 1:], nodes[1:, 1:]])


def expand_field(field: CoordinateField) -> tuple[np.ndarray, np.ndarray]:
    """Full-size (h, w) line and sample arrays of a field, as the resampler sees them.

    For tests, validation and small windows only: the resampler itself never builds
    these arrays.
    """
    h, w = field.out_shape
    step = field.step
    ny, nx = field.node_line.shape
    if step == 1:
        return field.node_line[:h, :w].copy(), field.node_sample[:h, :w].copy()
    rows, cols = np.arange(h), np.arange(w)
    j = np.minimum(rows // step, ny - 2)
    i = np.minimum(cols // step, nx - 2)
    fy = ((rows - j * step) / step)[:, None]
    fx = ((cols - i * step) / step)[None, :]
    out = []
    for nodes in (field.node_line, field.node_sample):
        a, b = nodes[j][:, i], nodes[j][:, i + 1]
        c, d = nodes[j + 1][:, i], nodes[j + 1][:, i + 1]
        out.append(a * (1 - fx) * (1 - fy) + b * fx * (1 - fy) + c * (1 - fx) * fy
                   + d * fx * fy)
    line, sample = out
    if field.layers is not None:
        py, px = (a.ravel() for a in np.meshgrid(rows, cols, indexing="ij"))
        with np.errstate(invalid="ignore"):
            dl, ds = field.layers.terms(py, px, step)
        line += dl.reshape(h, w)
        sample += ds.reshape(h, w)
    for jj, ii in zip(*np.nonzero(field.cell_dense >= 0), strict=True):
        r0, r1 = cell_extent(jj, step, h, ny)
        c0, c1 = cell_extent(ii, step, w, nx)
        offset, n = field.cell_dense[jj, ii], (r1 - r0) * (c1 - c0)
        line[r0:r1, c0:c1] = field.dense_line[offset:offset + n].reshape(r1 - r0, -1)
        sample[r0:r1, c0:c1] = field.dense_sample[offset:offset + n].reshape(r1 - r0, -1)
    return line, sample
