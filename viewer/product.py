"""The whole csm2map product of one set of settings, held in memory for the viewer.

Built once per settings (in the background for large products) block by block with
``csm2map_core.job.blocks.iter_blocks``, so its pixels are those of the GeoTIFF that
``isistools csm2map`` writes; compared with the reference by
``csm2map_core.compare.classify_pixels``, so its classes and differences are those of
``csm2map-compare``. On top: the power-of-two pyramids that zoomed-out views are slices
of, and what the QA tools list (hotspots, histogram, colour scales).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from csm2map_core.compare.comparison import (
    FLAG_CSM_ONLY,
    FLAG_CSM_SATURATED,
    FLAG_ISIS_ONLY,
    FLAG_ISIS_SATURATED,
    classify_pixels,
)
from csm2map_core.cube import special as sp
from csm2map_core.job.blocks import block_count, iter_blocks

from .aggregate import extreme_pyramid, mean_pyramid
from .stretch import Stretch, compute_stretch

if TYPE_CHECKING:
    from csm2map_core.job.pipeline import Projector

    from .data import Reference

__all__ = ["ProductCache", "build_product", "classify_block", "nice_span", "Hotspot",
           "SATURATED", "STRETCH_SAMPLE"]

#: Special classes that are data (saturation), as opposed to Null.
SATURATED = (sp.LRS, sp.LIS, sp.HIS, sp.HRS)
#: Display stretches of larger products read every n-th pixel, up to this many.
STRETCH_SAMPLE = 4_000_000
_DIFF_PERCENTILE = 99.9


def classify_block(reference: Reference, index: tuple, csm: np.ndarray,
                   csm_special: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(difference float32, flags uint8) of csm2map values ``csm`` (as the GeoTIFF holds
    them) against the reference at ``index``; csm2map's saturated pixels are flagged
    from ``csm_special`` (the GeoTIFF stores them as plain extremes, so that
    csm2map-compare does not count them)."""
    ref_special = None if reference.special is None else reference.special[index]
    px = classify_pixels(reference.values[index], ref_special, csm,
                         saturation=reference.saturation)
    flags = px.flags | np.where(np.isin(csm_special, SATURATED),
                                np.uint8(FLAG_CSM_SATURATED), np.uint8(0))
    return px.difference.astype(np.float32), flags


@dataclass(frozen=True)
class Hotspot:
    """One pixel worth a look: ``kind`` and 0-based product ``row``/``col``."""

    kind: str
    row: int
    col: int
    csm: float | None
    isis: float | None
    isis_class: str
    difference: float | None


@dataclass
class ProductCache:
    """Every pixel of one settings' product and its comparison, with pyramids.

    ``csm`` float32 (saturated pixels at the input type's extremes, NaN = no data),
    ``special`` csm2map's pixel classes; with a reference, ``diff`` (float32, csm2map
    minus reference, NaN where not comparable) and ``flags`` (classify_pixels's bits).
    ``csm_levels[k]`` the level-k means, ``diff_levels[k]`` the signed largest |d| and
    ``flag_levels[k]`` the OR of the flags per 2**k block (level 0: the pixels).
    """

    params: Any
    csm: np.ndarray
    special: np.ndarray
    diff: np.ndarray | None
    flags: np.ndarray | None
    csm_levels: list[np.ndarray]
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

    def _memo(self, key: str, make: Callable[[], Any]) -> Any:
        with self._lock:
            if key not in self._qa:
                self._qa[key] = make()
            return self._qa[key]

    def diff_span(self, tolerance: float) -> float:
        """Half-width (DN) of the whole product's difference colour scale: the 99.9th
        percentile of |difference| rounded up to 1, 2, 2.5 or 5 x 10^k, at least the
        tolerance."""
        p = self._memo("p999", self._abs_percentile)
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

        return self._memo(f"stretch-{mode}", make)

    def hotspots(self, reference: Reference, n: int = 50) -> list[Hotspot]:
        """The worst |difference| pixels, the one-side-only pixels and the saturated
        pixels (worst first), ``n`` of each kind at most."""
        return self._memo(f"hot{n}", lambda: self._hotspots(reference, n))

    def _hotspots(self, reference: Reference, n: int) -> list[Hotspot]:
        if self.diff is None or self.flags is None:
            return []
        flat_d = self.diff.reshape(-1)
        mag = np.where(np.isfinite(flat_d), np.abs(flat_d), -1.0)
        out: list[Hotspot] = []

        def add(kind: str, idx: np.ndarray) -> None:
            for i in idx:
                r, c = divmod(int(i), self.diff.shape[1])
                out.append(self._hotspot(kind, r, c, reference))

        k = min(n, int(np.count_nonzero(mag >= 0)))
        if k:
            top = np.argpartition(-mag, k - 1)[:k]
            add("worst |d|", top[np.argsort(-mag[top], kind="stable")])
        flags = self.flags.reshape(-1)
        add("ISIS only", np.flatnonzero(flags & FLAG_ISIS_ONLY)[:n])
        add("csm2map only", np.flatnonzero(flags & FLAG_CSM_ONLY)[:n])
        sat = np.flatnonzero(flags & (FLAG_ISIS_SATURATED | FLAG_CSM_SATURATED))
        add("saturated", sat[np.argsort(-mag[sat], kind="stable")][:n])
        return out

    def _hotspot(self, kind: str, r: int, c: int, reference: Reference) -> Hotspot:
        def num(v: float) -> float | None:
            return float(v) if np.isfinite(v) else None

        cls = reference.class_name(r, c)
        return Hotspot(kind, r, c, num(self.csm[r, c]), num(reference.dn[r, c]), cls,
                       num(self.diff[r, c]))

    def histogram(self, edges: np.ndarray, index: tuple[slice, slice] | None = None
                  ) -> np.ndarray:
        """Counts of the differences in ``edges`` (values beyond them go to the end
        bins), over the whole product or the pixels at ``index``."""
        if self.diff is None:
            return np.zeros(len(edges) - 1, np.int64)
        if index is None or index == (slice(0, self.diff.shape[0]), slice(0, self.diff.shape[1])):
            key = f"hist{edges[0]!r},{edges[-1]!r},{len(edges)}"
            return self._memo(key, lambda: self._histogram(self.diff, edges))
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
                  progress: Callable[[float], None] | None = None) -> ProductCache:
    """Project the whole grid of ``projector`` block by block and compare it with
    ``reference`` (on the same grid); ``progress`` gets the fraction done."""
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
        csm[index] = projector.as_data(block)
        special[index] = block.special
        if reference is not None:
            diff[index], flags[index] = classify_block(reference, index, csm[index],
                                                       block.special)
        if progress is not None:
            progress(0.9 * done / total)
    cache = ProductCache(projector.params, csm, special, diff, flags, mean_pyramid(csm))
    if reference is not None:
        cache.diff_levels, cache.flag_levels = extreme_pyramid(diff, flags)
    cache.build_s = time.perf_counter() - t0
    if progress is not None:
        progress(1.0)
    return cache
