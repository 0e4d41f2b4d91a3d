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
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..grid.map_grid import MapGrid
from ..resample import cell_extent, dense_layout
from ..shape.ground import map_to_image
from ..shape.models import ShapeModel

if TYPE_CHECKING:
    from ..camera.base import SensorModel

__all__ = ["CoordinateField", "coordinate_field", "expand_field", "DEFAULT_REFINE_TOLERANCE"]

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

    @property
    def refined_cells(self) -> int:
        """Cells that carry per-pixel coordinates (exact, or bilinear with exact edges)."""
        return int((self.cell_dense >= 0).sum())

    def coordinates(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """All exact coordinate arrays (for source_window)."""
        return [(self.node_line, self.node_sample), (self.dense_line, self.dense_sample)]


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


def _bilinear_into(out_line, out_sample, node_line, node_sample, py, px, step, cj, ci):
    """Bilinear node coordinates at output pixels (py, px) of cells (cj, ci)."""
    fy, fx = (py - cj * step) / step, (px - ci * step) / step
    for out, nodes in ((out_line, node_line), (out_sample, node_sample)):
        out[:] = ((1 - fy) * ((1 - fx) * nodes[cj, ci] + fx * nodes[cj, ci + 1])
                  + fy * ((1 - fx) * nodes[cj + 1, ci] + fx * nodes[cj + 1, ci + 1]))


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
    line, sample = map_to_image(sensor, shape, grid.require_projection(), xx, yy, trim=trim,
                                occlusion=occlusion, tolerance=tolerance)
    node_line, node_sample = line.reshape(ny, nx), sample.reshape(ny, nx)
    evaluated = ny * nx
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
    outside = _beyond_edge(node_line, node_sample, sensor.image_size, 2.0 * curvature + 1.0)
    exact = ((any_failed & ~all_failed) | (curvature > refine_tolerance * gain)) & ~outside
    curved = (curvature > refine_tolerance) & ~exact & ~outside
    if curved.mean() > WHOLE_SUBGRID_FRACTION and sub < step:
        # Most of the window curves: a finer coarse grid everywhere is cheaper.
        return coordinate_field(sensor, shape, grid, step=sub, trim=trim, occlusion=occlusion,
                                refine_tolerance=base_tolerance, tolerance=tolerance)
    # Bilinear coordinates are within refine_tolerance of the truth elsewhere; only pixels
    # that close to the image boundary can change side, and only those are re-evaluated.
    margin = 2.0 * refine_tolerance
    edge = _near_boundary(node_line, node_sample, sensor.image_size, margin) & ~any_failed
    need = exact | curved | edge
    cell_dense, total = dense_layout(need, step, (h, w))
    dense_line = np.empty(total)
    dense_sample = np.empty(total)
    if total:
        py, px = _dense_pixels(need, step, (h, w), (ny, nx), total)
        cj, ci = np.minimum(py // step, ny - 2), np.minimum(px // step, nx - 2)
        _bilinear_into(dense_line, dense_sample, node_line, node_sample, py, px, step, cj, ci)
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
                           dense_sample, evaluated)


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
    for jj, ii in zip(*np.nonzero(field.cell_dense >= 0), strict=True):
        r0, r1 = cell_extent(jj, step, h, ny)
        c0, c1 = cell_extent(ii, step, w, nx)
        offset, n = field.cell_dense[jj, ii], (r1 - r0) * (c1 - c0)
        line[r0:r1, c0:c1] = field.dense_line[offset:offset + n].reshape(r1 - r0, -1)
        sample[r0:r1, c0:c1] = field.dense_sample[offset:offset + n].reshape(r1 - r0, -1)
    return line, sample
