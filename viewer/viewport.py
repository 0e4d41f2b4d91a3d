"""Which block of product pixels the viewer shows for a visible rectangle and a plot size.

The viewer compares products pixel for pixel, so a view is not resampled freely: each
screen-sized window pixel is a square *block* of ``stride`` x ``stride`` product pixels,
``stride`` a power of two within a factor sqrt(2) of the screen's pixel size (1 at or
past 1:1 zoom, where every product pixel is shown as itself, as qview does). Blocks
start on multiples of ``stride``, so a zoomed-out view is a slice of one level of a
power-of-two pyramid (``viewer.aggregate``): window pixel (i, j) covers exactly product
rows ``row0 + i * stride ... row0 + (i + 1) * stride - 1`` and the same for columns
(clipped to the product), and what it shows is a reduction of those pixels (mean,
nearest, largest |difference|, most severe class), never one pixel standing for all.

The same arithmetic serves the map panes (a MapGrid: y up, rows counted from the top
edge) and the raw pane (the cube's pixels: CSM sample and line, line axis down).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from csm2map_core.grid.map_grid import MapGrid

__all__ = ["Lattice", "Viewport", "viewport_for", "full_viewport", "whole_grid",
           "stride_for", "isis_range_label"]

# Ratios within this of an integer count as that integer (float noise in ranges).
_EPS = 1e-6


@dataclass(frozen=True)
class Lattice:
    """A pixel lattice: pixel (row, col) covers x in ``[x0 + col res, x0 + (col+1) res)``
    and, for a map (``y_down`` False), y in ``(y0 - (row+1) res, y0 - row res]``; for
    the raw cube (``y_down``: CSM line coordinates) y in ``[y0 + row res, ...)``."""

    x0: float
    y0: float
    res: float
    samples: int
    lines: int
    y_down: bool = False

    @classmethod
    def of_grid(cls, grid: MapGrid) -> Lattice:
        """The lattice of a map grid (ULX/ULY the outer corner of the first pixel)."""
        return cls(grid.ulx, grid.uly, grid.resolution, grid.samples, grid.lines)

    @classmethod
    def of_image(cls, shape: tuple[int, int]) -> Lattice:
        """The raw cube's pixels in CSM image coordinates (lines, samples)."""
        return cls(0.0, 0.0, 1.0, int(shape[1]), int(shape[0]), y_down=True)

    @property
    def shape(self) -> tuple[int, int]:
        """(lines, samples)."""
        return self.lines, self.samples

    def col(self, x: float) -> float:
        """Fractional column of x (the first pixel spans [0, 1))."""
        return (x - self.x0) / self.res

    def row(self, y: float) -> float:
        """Fractional row of y (the first pixel spans [0, 1))."""
        return (y - self.y0) / self.res if self.y_down else (self.y0 - y) / self.res


@dataclass(frozen=True)
class Viewport:
    """Blocks of ``stride`` x ``stride`` pixels of ``lattice``: ``lines`` x ``samples``
    of them, the first at pixel (``row0``, ``col0``), both multiples of ``stride``."""

    row0: int
    col0: int
    stride: int
    lines: int
    samples: int
    lattice: Lattice

    @property
    def level(self) -> int:
        """The pyramid level this view is a slice of (stride = 2 ** level)."""
        return self.stride.bit_length() - 1

    @property
    def level_index(self) -> tuple[slice, slice]:
        """Index of this view into its pyramid level (an array of ceil(n / stride))."""
        r, c = self.row0 // self.stride, self.col0 // self.stride
        return slice(r, r + self.lines), slice(c, c + self.samples)

    @property
    def block_index(self) -> tuple[slice, slice]:
        """Index of every product pixel the view covers (clipped to the lattice)."""
        s, lat = self.stride, self.lattice
        return (slice(self.row0, min(lat.lines, self.row0 + self.lines * s)),
                slice(self.col0, min(lat.samples, self.col0 + self.samples * s)))

    @property
    def pixels(self) -> int:
        """How many product pixels the view covers."""
        rows, cols = self.block_index
        return (rows.stop - rows.start) * (cols.stop - cols.start)

    def centre_index(self) -> tuple[np.ndarray, np.ndarray]:
        """(rows, cols) of the pixel nearest each block's centre (within the lattice):
        what a "nearest" reduction shows."""
        s, lat = self.stride, self.lattice

        def centres(start: int, n: int, size: int) -> np.ndarray:
            first = start + np.arange(n) * s
            return first + (np.minimum(first + s, size) - first) // 2

        return (centres(self.row0, self.lines, lat.lines)[:, None],
                centres(self.col0, self.samples, lat.samples)[None, :])

    @property
    def edges(self) -> tuple[float, float, float, float]:
        """(left, right, first-row edge, past-last-row edge) in lattice coordinates."""
        lat, step = self.lattice, self.stride * self.lattice.res
        left = lat.x0 + self.col0 * lat.res
        if lat.y_down:
            top = lat.y0 + self.row0 * lat.res
            return left, left + self.samples * step, top, top + self.lines * step
        top = lat.y0 - self.row0 * lat.res
        return left, left + self.samples * step, top, top - self.lines * step

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(left, bottom, right, top) of the blocks, in map metres (or image pixels)."""
        left, right, a, b = self.edges
        return (left, min(a, b), right, max(a, b))

    def window(self, grid: MapGrid) -> MapGrid:
        """The MapGrid whose pixel (i, j) is block (i, j): centred on the block's centre,
        ``stride`` product pixels wide (what a preview projects)."""
        from csm2map_core.grid.map_grid import MapGrid

        left, _, top, _ = self.edges
        return MapGrid(grid.projection, left, top, self.stride * grid.resolution,
                       self.samples, self.lines)

    def key(self) -> tuple[int, int, int, int, int]:
        """What makes two views show the same pixels."""
        return (self.row0, self.col0, self.stride, self.lines, self.samples)


def stride_for(ratio: float) -> int:
    """The power-of-two block size for ``ratio`` product pixels per screen pixel:
    within a factor sqrt(2) of it, and 1 at or past 1:1."""
    if not ratio > 1.0 + _EPS:
        return 1
    return 1 << max(0, round(math.log2(ratio)))


def _span(lo: float, hi: float, n: int) -> tuple[int, int]:
    """First and one-past-last pixel touched by fractional [lo, hi] (clipped to n)."""
    return max(0, math.floor(lo + _EPS)), min(n, math.ceil(hi - _EPS))


def viewport_for(
    grid: MapGrid | Lattice,
    x_range: tuple[float, float],
    y_range: tuple[float, float],
    width: int,
    height: int,
) -> Viewport | None:
    """The view of ``grid`` for a visible rectangle (map metres, or image pixels for an
    image lattice) on a plot of ``width`` x ``height`` screen pixels; ``None`` when the
    rectangle misses the grid."""
    lat = grid if isinstance(grid, Lattice) else Lattice.of_grid(grid)
    x0, x1 = sorted(float(v) for v in x_range)
    y0, y1 = sorted(float(v) for v in y_range)
    if not (x1 > x0 and y1 > y0) or width < 1 or height < 1:
        return None
    ratio = max((x1 - x0) / width, (y1 - y0) / height) / lat.res
    stride = stride_for(ratio)
    col0, col1 = _span(lat.col(x0), lat.col(x1), lat.samples)
    r_a, r_b = sorted((lat.row(y0), lat.row(y1)))
    row0, row1 = _span(r_a, r_b, lat.lines)
    if col1 <= col0 or row1 <= row0:
        return None
    col0, row0 = col0 - col0 % stride, row0 - row0 % stride
    return Viewport(row0, col0, stride, -(-(row1 - row0) // stride),
                    -(-(col1 - col0) // stride), lat)


def full_viewport(grid: MapGrid | Lattice, width: int, height: int) -> Viewport:
    """The view that shows the whole grid on a plot of ``width`` x ``height``."""
    lat = grid if isinstance(grid, Lattice) else Lattice.of_grid(grid)
    xs = (lat.x0, lat.x0 + lat.samples * lat.res)
    ys = (lat.y0, lat.y0 + (lat.lines if lat.y_down else -lat.lines) * lat.res)
    vp = viewport_for(lat, xs, ys, width, height)
    assert vp is not None  # the grid's own bounds always overlap it
    return vp


def whole_grid(grid: MapGrid | Lattice) -> Viewport:
    """Every pixel of ``grid`` at stride 1: the whole product."""
    lat = grid if isinstance(grid, Lattice) else Lattice.of_grid(grid)
    return Viewport(0, 0, 1, lat.lines, lat.samples, lat)


def isis_range_label(first: int, stride: int, size: int) -> str:
    """ISIS 1-based pixel (or range of a block) of 0-based pixel ``first``: "875" at
    stride 1, "865–880" for a block; the twin of the pane's hover formatter."""
    a = first - first % stride + 1
    if stride == 1:
        return str(a)
    return f"{a}–{min(a + stride - 1, size)}"
