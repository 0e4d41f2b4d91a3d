"""The whole csm2map product of one set of settings, held in memory for the viewer.

Built once per settings (in the background for large products) block by block with
``csm2map_core.job.blocks.iter_blocks``, so its pixels are those of the GeoTIFF that
``isistools csm2map`` writes; compared with the reference by
``csm2map_core.compare.classify_pixels``, so its classes and differences are those of
``csm2map-compare``. On top: the power-of-two pyramids that zoomed-out views are slices
of, and the colour scales the panes start from.

How csm2map's values are compared (:class:`CompareAs`): as the float32 GeoTIFF holds
them, or stored as the reference's pixel type would store them (ISIS's rounding and
saturation: what ``--format isis`` writes and ``csm2map-compare --quantize`` compares).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from csm2map_core.compare.comparison import FLAG_CSM_SATURATED, classify_pixels
from csm2map_core.cube import special as sp
from csm2map_core.job.blocks import block_count, iter_blocks

from .aggregate import extreme_pyramid, mean_pyramid
from .reference import STRETCH_SAMPLE
from .stretch import Stretch, compute_stretch

if TYPE_CHECKING:
    from csm2map_core.job.pipeline import Projector

    from .reference import Reference

__all__ = ["CompareAs", "FLOAT32", "ProductCache", "build_product", "classify_block", "nice_span",
           "SATURATED", "BuildCancelled"]

#: Special classes that are data (saturation), as opposed to Null.
SATURATED = (sp.LRS, sp.LIS, sp.HIS, sp.HRS)
_DIFF_PERCENTILE = 99.9


class BuildCancelled(Exception):
    """Raised by a progress callback to stop a build nobody waits for any more."""


@dataclass(frozen=True)
class CompareAs:
    """How csm2map's values meet the reference: ``pixel_type`` None compares the float32
    values (the GeoTIFF's); a pixel type compares them as a cube of that type with
    ``base`` and ``multiplier`` stores them."""

    pixel_type: str | None = None
    base: float = 0.0
    multiplier: float = 1.0

    @classmethod
    def stored_like(cls, reference: Reference) -> CompareAs:
        """As the reference cube stores its DNs."""
        return cls(reference.pixel_type, reference.base, reference.multiplier)

    @property
    def stored(self) -> bool:
        return self.pixel_type is not None

    def describe(self) -> str:
        """What the comparison compares, for the page."""
        if not self.stored:
            return "csm2map's float32 values (as its GeoTIFF holds them)"
        scale = "" if (self.base, self.multiplier) == (0.0, 1.0) else \
            f", base {self.base:g}, multiplier {self.multiplier:g}"
        return (f"csm2map's values stored as {self.pixel_type}{scale}, rounded and "
                "saturated as ISIS does (what --format isis writes)")

    def apply(self, csm: np.ndarray, csm_special: np.ndarray,
              saturation: tuple[float, float] | None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """(values shown and compared, csm2map's classes, the classes to compare with
        or None) of csm2map values ``csm`` as the GeoTIFF holds them (saturated input
        at the type's extremes) and their projected classes."""
        if not self.stored:
            return csm, csm_special, None
        values, special = sp.stored_as(csm, self.pixel_type, None, self.base,
                                       self.multiplier)
        if saturation is not None:
            values[(special == sp.LRS) | (special == sp.LIS)] = saturation[0]
            values[(special == sp.HIS) | (special == sp.HRS)] = saturation[1]
        return values, special, special


#: Comparing csm2map's float32 values (the default where the reference is not an
#: integer cube).
FLOAT32 = CompareAs()


def classify_block(reference: Reference, index: tuple, csm: np.ndarray,
                   csm_special: np.ndarray, compare_as: CompareAs = FLOAT32
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(difference float32, flags uint8, csm2map values as compared, csm2map classes) of
    csm2map values ``csm`` (as the GeoTIFF holds them) against the reference at
    ``index``. Compared as float32, csm2map's saturated pixels are flagged from
    ``csm_special`` (the GeoTIFF stores them as plain extremes, so that csm2map-compare
    does not count them); compared as stored, the stored classes say it."""
    ref_special = None if reference.special is None else reference.special[index]
    values, special, compared = compare_as.apply(csm, csm_special, reference.saturation)
    px = classify_pixels(reference.values[index], ref_special, values,
                         saturation=reference.saturation, csm_special=compared)
    flags = px.flags
    if compared is None:
        flags = flags | np.where(np.isin(csm_special, SATURATED),
                                 np.uint8(FLAG_CSM_SATURATED), np.uint8(0))
    return px.difference.astype(np.float32), flags, values, special


@dataclass
class ProductCache:
    """Every pixel of one settings' product and its comparison, with pyramids.

    ``csm`` float32 (as compared: saturated pixels at their saturation DN, NaN = no
    data), ``special`` csm2map's pixel classes; with a reference, ``diff`` (float32,
    csm2map minus reference, NaN where not comparable) and ``flags`` (classify_pixels's
    bits). ``csm_levels[k]`` the level-k means, ``diff_levels[k]`` the signed largest |d|
    and ``flag_levels[k]`` the OR of the flags per 2**k block (level 0: the pixels).
    """

    key: Any
    csm: np.ndarray
    special: np.ndarray
    diff: np.ndarray | None
    flags: np.ndarray | None
    csm_levels: list[np.ndarray]
    compare_as: CompareAs = FLOAT32
    diff_levels: list[np.ndarray] = field(default_factory=list)
    flag_levels: list[np.ndarray] = field(default_factory=list)
    build_s: float = 0.0
    _qa: dict[str, Any] = field(default_factory=dict, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    @property
    def nbytes(self) -> int:
        """Memory held (bytes)."""
        arrays = [self.csm, self.special, self.diff, self.flags, *self.csm_levels[1:],
                  *self.diff_levels[1:], *self.flag_levels[1:]]
        return sum(a.nbytes for a in arrays if a is not None)

    def memo(self, key: str, make: Callable[[], Any]) -> Any:
        """``make()``, computed once per product (thread-safe)."""
        with self._lock:
            if key not in self._qa:
                self._qa[key] = make()
            return self._qa[key]

    def diff_span(self, tolerance: float) -> float:
        """Half-width (DN) of the whole product's difference colour scale: the 99.9th
        percentile of |difference| rounded up to 1, 2, 2.5 or 5 x 10^k, at least the
        tolerance."""
        p = self.memo("p999", self._abs_percentile)
        return max(nice_span(p), tolerance, 1e-3)

    def _abs_percentile(self) -> float:
        if self.diff is None:
            return 0.0
        a = np.abs(self.diff[np.isfinite(self.diff)])
        return float(np.percentile(a, _DIFF_PERCENTILE)) if a.size else 0.0

    def stretch(self, mode: str) -> Stretch:
        """The whole product's grey stretch in ``mode``, from its non-special pixels
        (every n-th of a large product)."""
        def make() -> Stretch:
            step = max(1, math.ceil(self.csm.size / STRETCH_SAMPLE))
            values = self.csm.reshape(-1)[::step]
            return compute_stretch(values[self.special.reshape(-1)[::step] == sp.VALID], mode)

        return self.memo(f"stretch-{mode}", make)

    def histogram(self, edges: np.ndarray, index: tuple[slice, slice] | None = None
                  ) -> np.ndarray:
        """Counts of the differences in ``edges`` (values beyond them go to the end
        bins), over the whole product or the pixels at ``index``."""
        if self.diff is None:
            return np.zeros(len(edges) - 1, np.int64)
        if index is None or index == (slice(0, self.diff.shape[0]), slice(0, self.diff.shape[1])):
            key = f"hist{edges[0]!r},{edges[-1]!r},{len(edges)}"
            return self.memo(key, lambda: self._histogram(self.diff, edges))
        return self._histogram(self.diff[index], edges)

    @staticmethod
    def _histogram(d: np.ndarray, edges: np.ndarray) -> np.ndarray:
        d = d[np.isfinite(d)]
        counts, _ = np.histogram(np.clip(d, edges[0], edges[-1]), bins=edges)
        return counts


def nice_span(value: float) -> float:
    """``value`` rounded up to 1, 2, 2.5 or 5 x 10^k (0 stays 0)."""
    if not value > 0:
        return 0.0
    e = 10.0 ** math.floor(math.log10(value))
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        if value <= m * e * (1 + 1e-9):
            return m * e
    return 10.0 * e


def build_product(projector: Projector, reference: Reference | None,
                  compare_as: CompareAs = FLOAT32, key: Any = None,
                  progress: Callable[[float], None] | None = None) -> ProductCache:
    """Project the whole grid of ``projector`` block by block and compare it with
    ``reference`` (on the same grid) as ``compare_as`` says; ``progress`` gets the
    fraction done (and may raise :class:`BuildCancelled` to stop)."""
    t0 = time.perf_counter()
    grid = projector.grid
    csm = np.full(grid.shape, np.nan, np.float32)
    special = np.full(grid.shape, sp.NULL, np.uint8)
    diff = flags = None
    if reference is not None:
        diff = np.full(grid.shape, np.nan, np.float32)
        flags = np.zeros(grid.shape, np.uint8)
    total = block_count(projector)
    for done, (row0, col0, block) in enumerate(iter_blocks(projector), start=1):
        h, w = block.values.shape
        index = (slice(row0, row0 + h), slice(col0, col0 + w))
        values = projector.as_data(block)
        if reference is not None:
            diff[index], flags[index], csm[index], special[index] = classify_block(
                reference, index, values, block.special, compare_as)
        else:
            csm[index], special[index] = values, block.special
        if progress is not None:
            progress(0.9 * done / total)
    cache = ProductCache(projector.params if key is None else key, csm, special, diff,
                         flags, mean_pyramid(csm), compare_as)
    if reference is not None:
        cache.diff_levels, cache.flag_levels = extreme_pyramid(diff, flags)
    cache.build_s = time.perf_counter() - t0
    if progress is not None:
        progress(1.0)
    return cache
