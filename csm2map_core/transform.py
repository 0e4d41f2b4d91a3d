"""Output pixel -> input image coordinates, on a coarse grid refined where it must be.

For an output window (any :class:`~csm2map_core.grid.MapGrid`), the camera is evaluated
exactly at nodes every ``step`` output pixels; in between, the resampler interpolates
the node coordinates bilinearly. A cell gets exact per-pixel coordinates instead when
the nodes cannot be trusted there:

* a node failed (off the body, facing away, trimmed, no camera solution);
* the image boundary passes through the cell (so that the valid-pixel mask is exact);
* the grid curves: the bilinear error estimated from the nodes' second differences
  exceeds ``refine_tolerance`` pixels.

Cells whose four nodes all failed stay empty. ``dense`` evaluates every pixel.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from .grid import MapGrid
from .ground import map_to_image
from .resample import cell_extent, dense_layout
from .shape import ShapeModel

__all__ = ["CoordinateField", "coordinate_field", "expand_field", "DEFAULT_REFINE_TOLERANCE"]

log = logging.getLogger(__name__)

#: Estimated bilinear error (pixels) above which a cell is evaluated per pixel.
DEFAULT_REFINE_TOLERANCE = 0.01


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


def _crosses_boundary(inside: np.ndarray) -> np.ndarray:
    corners = [inside[:-1, :-1], inside[1:, :-1], inside[:-1, 1:], inside[1:, 1:]]
    return np.logical_or.reduce(corners) & ~np.logical_and.reduce(corners)


def coordinate_field(
    sensor,
    shape: ShapeModel,
    grid: MapGrid,
    *,
    step: int = 16,
    dense: bool = False,
    trim: tuple[float, float, float, float] | None = None,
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
    line, sample = map_to_image(sensor, shape, grid.projection, xx, yy, trim=trim,
                                tolerance=tolerance)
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
    lines, samples = sensor.image_size
    with np.errstate(invalid="ignore"):
        inside = ((node_line >= 0) & (node_line <= lines) & (node_sample >= 0)
                  & (node_sample <= samples))
    need = (any_failed & ~all_failed) | _crosses_boundary(inside)
    curvature = np.maximum(_second_difference_error(node_line),
                           _second_difference_error(node_sample))
    need |= curvature > refine_tolerance
    cell_dense, total = dense_layout(need, step, (h, w))
    dense_line = np.empty(total)
    dense_sample = np.empty(total)
    if total:
        px, py = [], []
        for j, i in zip(*np.nonzero(need), strict=True):
            r0, r1 = cell_extent(j, step, h, ny)
            c0, c1 = cell_extent(i, step, w, nx)
            cx, cy = np.meshgrid(np.arange(c0, c1), np.arange(r0, r1))
            px.append(cx.ravel())
            py.append(cy.ravel())
        px = np.concatenate(px)
        py = np.concatenate(py)
        dl, ds = map_to_image(sensor, shape, grid.projection,
                              grid.ulx + (px + 0.5) * grid.resolution,
                              grid.uly - (py + 0.5) * grid.resolution,
                              trim=trim, tolerance=tolerance)
        dense_line[:], dense_sample[:] = dl, ds
        evaluated += total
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
    line = np.empty((h, w))
    sample = np.empty((h, w))
    for j in range(ny - 1):
        r0, r1 = cell_extent(j, step, h, ny)
        fy = (np.arange(r0, r1) - j * step)[:, None] / step
        for i in range(nx - 1):
            c0, c1 = cell_extent(i, step, w, nx)
            if r1 <= r0 or c1 <= c0:
                continue
            offset = field.cell_dense[j, i]
            if offset >= 0:
                n = (r1 - r0) * (c1 - c0)
                line[r0:r1, c0:c1] = field.dense_line[offset:offset + n].reshape(r1 - r0, -1)
                sample[r0:r1, c0:c1] = field.dense_sample[offset:offset + n].reshape(r1 - r0, -1)
                continue
            fx = (np.arange(c0, c1) - i * step)[None, :] / step
            for arr, nodes in ((line, field.node_line), (sample, field.node_sample)):
                a, b = nodes[j, i], nodes[j, i + 1]
                c, d = nodes[j + 1, i], nodes[j + 1, i + 1]
                arr[r0:r1, c0:c1] = (a * (1 - fx) * (1 - fy) + b * fx * (1 - fy)
                                     + c * (1 - fx) * fy + d * fx * fy)
    return line, sample
