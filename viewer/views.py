"""One view's arrays: what each map pane shows for a viewport, and its statistics.

A view comes from the whole product when it is built (``viewer.product``: a slice of a
pyramid level, a few milliseconds), else live from the engine: the window's own
pixels at 1:1 or, zoomed out, every product pixel of a small enough view projected and
reduced the same way; larger views before the product exists are a *preview* (one
projected point per block), and say so. Statistics are always ``compare_arrays`` over
every product pixel of the blocks in view.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from csm2map_core.compare.comparison import (
    FLAG_CSM_SATURATED,
    FLAG_ISIS_SATURATED,
    MASK_AGREE,
    compare_arrays,
    mask_classes,
)

from .aggregate import extreme_pyramid, mean_pyramid
from .product import FLOAT32, SATURATED, CompareAs, ProductCache, classify_block
from .viewport import Lattice, Viewport

if TYPE_CHECKING:
    from csm2map_core.grid.map_grid import MapGrid
    from csm2map_core.job.pipeline import Projector

    from .reference import Reference

__all__ = ["ViewResult", "compute_view", "view_stats", "display_classes", "CLASS_NAMES",
           "SAT_BIT", "LIVE_PIXELS", "saturated"]

#: Names of the mask pane's classes (engine classes 0-4, then saturated and agreeing).
CLASS_NAMES = ("no data", "agree", "DN differs", "csm2map only", "ISIS only",
               "saturated (agree at the saturation DN)")
#: Set in a mask pane value when the pixel (or a pixel of the block) is saturated.
SAT_BIT = 8
#: A live zoomed-out view projects every product pixel it covers up to this many
#: (about 0.1 s on two cores); beyond, before the whole product exists, a preview.
LIVE_PIXELS = 2_000_000


def saturated(cls: np.ndarray) -> np.ndarray:
    """Where mask pane values ``cls`` (NaN for no value) have ``SAT_BIT`` set."""
    return (np.nan_to_num(cls).astype(np.int64) & SAT_BIT) != 0


def display_classes(flags: np.ndarray, difference: np.ndarray, tolerance: float
                    ) -> np.ndarray:
    """The mask pane's values: the engine's class (most severe of a block), class 5
    where it agrees only at a saturation DN, plus ``SAT_BIT`` where a side is
    saturated."""
    m = mask_classes(flags, difference, tolerance)
    sat = (flags & (FLAG_ISIS_SATURATED | FLAG_CSM_SATURATED)) != 0
    m[(m == MASK_AGREE) & sat] = 5
    m[sat] |= SAT_BIT
    return m


@dataclass
class ViewResult:
    """The arrays of one view (row 0 at the top, one value per block) and how they were
    made: ``reduction`` "pixels" (1:1), "blocks" (reductions of every pixel) or
    "preview"; ``source`` "product" or "live"; ``image_reduction`` "mean" or
    "nearest" for the grey panes."""

    viewport: Viewport
    reduction: str
    source: str
    image_reduction: str
    csm: np.ndarray | None
    ref: np.ndarray | None
    diff: np.ndarray | None
    cls: np.ndarray | None
    tolerance: float
    params: Any = None
    elapsed_ms: float = 0.0
    request: int = 0
    #: A live view's full-resolution pixels: (index, csm2map values as compared, classes,
    #: difference, flags), the last two None without a reference.
    live: tuple[tuple[slice, slice], np.ndarray, np.ndarray, Any, Any] | None = None
    compare_as: CompareAs = FLOAT32

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(left, bottom, right, top) map metres of the view's blocks."""
        return self.viewport.bounds

    @property
    def exact(self) -> bool:
        """True unless a preview (which may hide disagreements)."""
        return self.reduction != "preview"

    def block_at(self, x: float, y: float) -> tuple[int, int] | None:
        """(i, j) of the block under map point (x, y), as Bokeh's hover picks it."""
        left, bottom, right, top = self.bounds
        vp = self.viewport
        if not (left <= x < right and bottom <= y < top):
            return None
        j = int(np.floor((x - left) / (right - left) * vp.samples))
        i_up = int(np.floor((y - bottom) / (top - bottom) * vp.lines))
        return vp.lines - 1 - i_up, j

    def describe(self, pane: str) -> str:
        """What ``pane`` ("image", "difference", "mask") shows per screen pixel."""
        s = self.viewport.stride
        if self.reduction == "pixels":
            return "every product pixel" + (" (live window)" if self.source == "live" else "")
        if self.reduction == "preview":
            return f"PREVIEW: one point per {s}×{s} px, disagreements may be hidden"
        if pane == "difference":
            return f"largest |d| of {s}×{s} px"
        if pane == "mask":
            return f"most severe class of {s}×{s} px"
        if self.image_reduction == "nearest":
            return f"centre pixel of {s}×{s} px"
        return f"mean of {s}×{s} px"


def _level_view(levels: list[np.ndarray], full: np.ndarray, vp: Viewport, nearest: bool
                ) -> np.ndarray:
    if nearest and vp.stride > 1:
        rows, cols = vp.centre_index()
        return full[rows, cols]
    return levels[vp.level][vp.level_index]


def compute_view(grid: MapGrid, reference: Reference | None, projector: Projector | None,
                 product: ProductCache | None, vp: Viewport, tolerance: float = 1.0,
                 image_reduction: str = "mean", compare_as: CompareAs = FLOAT32,
                 request: int = 0) -> ViewResult:
    """The arrays of view ``vp`` of ``grid`` (see the module docstring for where they
    come from); a live view compares as ``compare_as`` says (a product as it was
    built)."""
    t0 = time.perf_counter()
    ref = reference
    nearest = image_reduction == "nearest"
    csm = refv = diff = cls = None
    live = None
    if ref is not None:
        refv = _level_view(ref.levels, ref.dn, vp, nearest)
    reduction = "pixels" if vp.stride == 1 else "blocks"
    source = "product"
    if projector is None:
        pass
    elif product is not None:
        compare_as = product.compare_as
        csm = _level_view(product.csm_levels, product.csm, vp, nearest)
        if ref is not None:
            diff = product.diff_levels[vp.level][vp.level_index]
            cls = display_classes(product.flag_levels[vp.level][vp.level_index], diff,
                                  tolerance)
    elif vp.stride == 1 or vp.pixels <= LIVE_PIXELS:
        source = "live"
        index = vp.block_index
        rows, cols = index
        p = projector.project(grid.subgrid(rows.start, cols.start, rows.stop - rows.start,
                                           cols.stop - cols.start))
        full, special = projector.as_data(p), p.special
        d = flags = None
        if ref is not None:
            d, flags, full, special = classify_block(ref, index, full, special, compare_as)
        live = (index, full, special, d, flags)
        # The crop starts on a block corner: its blocks are the product's blocks.
        local = Viewport(0, 0, vp.stride, vp.lines, vp.samples,
                         Lattice(0.0, 0.0, 1.0, full.shape[1], full.shape[0]))
        csm = _level_view(mean_pyramid(full, vp.level), full, local, nearest)
        if ref is not None:
            ds, fs = extreme_pyramid(d, flags, vp.level)
            diff, cls = ds[-1], display_classes(fs[-1], ds[-1], tolerance)
    else:
        reduction, source = "preview", "live"
        p = projector.project(vp.window(grid))
        csm = projector.as_data(p)
        if ref is not None:
            centres = vp.centre_index()  # the product pixels nearest the projected points
            refv = ref.dn[centres]
            diff, flags, csm, _ = classify_block(ref, centres, csm, p.special, compare_as)
            cls = display_classes(flags, diff, tolerance)
    return ViewResult(vp, reduction, source, image_reduction, csm, refv, diff, cls,
                      tolerance, params=projector.params if projector else None,
                      elapsed_ms=(time.perf_counter() - t0) * 1e3, request=request, live=live,
                      compare_as=compare_as)


def view_stats(reference: Reference | None, product: ProductCache | None, vp: Viewport,
               tolerance: float, live: tuple | None = None,
               compare_as: CompareAs = FLOAT32) -> dict[str, Any] | None:
    """``compare_arrays`` over every product pixel of view ``vp`` (from the whole
    product, else from a live view's pixels ``live`` compared as ``compare_as``; None
    without either or without a reference), plus ``csm_from_saturated``: csm2map pixels
    resampled from saturated input (compared as float32 they are plain extremes, as in
    the GeoTIFF, so not counted as saturated there)."""
    ref = reference
    if ref is None:
        return None
    if product is not None:
        index = vp.block_index
        whole = index == (slice(0, ref.grid.lines), slice(0, ref.grid.samples))
        args = (ref, index, product.csm[index], product.special[index], tolerance,
                product.compare_as)
        if whole:
            return product.memo(f"stats{tolerance!r}", lambda: _stats(*args))
        return _stats(*args)
    if live is None:
        return None
    index, csm, special = live[:3]
    return _stats(ref, index, csm, special, tolerance, compare_as)


def _stats(ref: Reference, index: tuple[slice, slice], csm: np.ndarray, special: np.ndarray,
           tolerance: float, compare_as: CompareAs) -> dict[str, Any]:
    c = compare_arrays(ref.values[index], None if ref.special is None else ref.special[index],
                       csm, tolerance=tolerance, saturation=ref.saturation,
                       csm_special=special if compare_as.stored else None)
    stats = dict(c.stats)
    stats["csm_from_saturated"] = int(np.count_nonzero(np.isin(special, SATURATED)))
    return stats
