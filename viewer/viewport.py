"""Which map window the viewer computes for a visible rectangle and a plot size.

The viewer compares products pixel for pixel, so a viewport is not resampled freely:
its window samples the *product's* pixel lattice. At or below product resolution every
product pixel in view is computed (a zoom past 1:1 shows the real pixels, as qview does);
zoomed out, every ``stride``-th product pixel is, ``stride`` being the screen pixel size
in product pixels rounded to the nearest whole number. Each window pixel is centred on a
product pixel centre, so the ISIS product on the window is an exact strided subset of
its pixels (no resampling) and the csm2map window equals the csm2map product there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from csm2map_core.grid.build import MapGrid

__all__ = ["Viewport", "viewport_for", "full_viewport", "whole_grid"]

# Ratios within this of an integer count as that integer (float noise in ranges).
_EPS = 1e-6


@dataclass(frozen=True)
class Viewport:
    """A strided block of product pixels: rows ``row0, row0 + stride, ...`` (``lines`` of
    them) and columns ``col0, col0 + stride, ...`` (``samples``), and its map grid.

    ``window`` is the MapGrid whose pixel (i, j) is centred on product pixel
    (row0 + i * stride, col0 + j * stride); its resolution is ``stride`` product pixels.
    """

    row0: int
    col0: int
    stride: int
    lines: int
    samples: int
    window: MapGrid

    @property
    def index(self) -> tuple[slice, slice]:
        """Numpy index of this viewport into a product-grid array (lines, samples)."""
        s = self.stride
        return (slice(self.row0, self.row0 + s * (self.lines - 1) + 1, s),
                slice(self.col0, self.col0 + s * (self.samples - 1) + 1, s))

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(left, bottom, right, top) map metres of the window, as HoloViews wants."""
        xmin, xmax, ymin, ymax = self.window.bounds
        return (xmin, ymin, xmax, ymax)

    def subset(self, product: np.ndarray) -> np.ndarray:
        """The viewport's pixels of an array on the product grid (a view, not a copy)."""
        return product[self.index]


def _span(lo: float, hi: float, origin: float, res: float, n: int, flip: bool
          ) -> tuple[int, int]:
    """First and one-past-last product pixel index touched by [lo, hi] (clipped to n)."""
    if flip:  # rows count downward from the top edge
        a, b = (origin - hi) / res, (origin - lo) / res
    else:
        a, b = (lo - origin) / res, (hi - origin) / res
    first = max(0, math.floor(a + _EPS))
    last = min(n, math.ceil(b - _EPS))
    return first, last


def viewport_for(
    grid: MapGrid,
    x_range: tuple[float, float],
    y_range: tuple[float, float],
    width: int,
    height: int,
) -> Viewport | None:
    """The viewport of ``grid`` for a visible map rectangle (metres) on a plot of
    ``width`` x ``height`` screen pixels; ``None`` when the rectangle misses the grid.
    """
    x0, x1 = sorted(float(v) for v in x_range)
    y0, y1 = sorted(float(v) for v in y_range)
    if not (x1 > x0 and y1 > y0) or width < 1 or height < 1:
        return None
    res = grid.resolution
    screen_res = max((x1 - x0) / width, (y1 - y0) / height)
    # The nearest whole stride: within a factor 1.5 of the screen's pixel count per axis.
    stride = max(1, math.floor(screen_res / res + 0.5))
    col0, col1 = _span(x0, x1, grid.ulx, res, grid.samples, flip=False)
    row0, row1 = _span(y0, y1, grid.uly, res, grid.lines, flip=True)
    if col1 <= col0 or row1 <= row0:
        return None
    samples = -(-(col1 - col0) // stride)
    lines = -(-(row1 - row0) // stride)
    return _viewport(grid, row0, col0, stride, lines, samples)


def full_viewport(grid: MapGrid, width: int, height: int) -> Viewport:
    """The viewport that shows the whole grid on a plot of ``width`` x ``height``."""
    xmin, xmax, ymin, ymax = grid.bounds
    vp = viewport_for(grid, (xmin, xmax), (ymin, ymax), width, height)
    assert vp is not None  # the grid's own bounds always overlap it
    return vp


def _viewport(grid: MapGrid, row0: int, col0: int, stride: int, lines: int, samples: int
              ) -> Viewport:
    res = grid.resolution
    # Window pixel 0 is centred on product pixel (row0, col0) and spans `stride` pixels.
    left = grid.ulx + (col0 + 0.5 - stride / 2.0) * res
    top = grid.uly - (row0 + 0.5 - stride / 2.0) * res
    right = left + samples * stride * res
    bottom = top - lines * stride * res
    window = grid.window(left, right, bottom, top, samples, lines)
    return Viewport(row0, col0, stride, lines, samples, window)


def whole_grid(grid: MapGrid) -> Viewport:
    """Every pixel of ``grid`` (stride 1): the whole product."""
    return Viewport(0, 0, 1, grid.lines, grid.samples, grid)
