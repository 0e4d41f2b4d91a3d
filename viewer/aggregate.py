"""Power-of-two pyramids of a product: what a zoomed-out pane shows, without thinning.

Level k holds one value per block of 2**k x 2**k product pixels (edge blocks clipped):
the mean of the finite values (the image panes), or the signed difference of largest
magnitude and the OR of the per-pixel flags of ``csm2map_core.compare.classify_pixels``
(the difference and mask panes), so that a single disagreeing pixel shows at every
zoom. Each level is made from the one below in one pass (means weighted by their pixel
counts, so that every level's mean is the exact mean of its block).

Serial kernels: the viewer calls them from worker threads while the engine projects.
"""

from __future__ import annotations

import numpy as np

from csm2map_core.jit import ngjit

__all__ = ["halve_mean", "halve_extreme", "mean_pyramid", "extreme_pyramid", "top_level"]


@ngjit
def _halve_mean(v, n, out_v, out_n):
    rows, cols = v.shape
    for i in range(out_v.shape[0]):
        for j in range(out_v.shape[1]):
            total = 0.0
            count = 0.0
            for a in range(2 * i, min(2 * i + 2, rows)):
                for b in range(2 * j, min(2 * j + 2, cols)):
                    x = v[a, b]
                    if x == x:
                        w = n[a, b]
                        total += x * w
                        count += w
            out_n[i, j] = count
            out_v[i, j] = total / count if count > 0 else np.nan


@ngjit
def _halve_extreme(d, flags, out_d, out_f):
    rows, cols = d.shape
    for i in range(out_d.shape[0]):
        for j in range(out_d.shape[1]):
            best = np.nan
            mag = -1.0
            f = 0
            for a in range(2 * i, min(2 * i + 2, rows)):
                for b in range(2 * j, min(2 * j + 2, cols)):
                    x = d[a, b]
                    if x == x and abs(x) > mag:
                        mag = abs(x)
                        best = x
                    f |= flags[a, b]
            out_d[i, j] = best
            out_f[i, j] = f


def _half(shape: tuple[int, int]) -> tuple[int, int]:
    return -(-shape[0] // 2), -(-shape[1] // 2)


def halve_mean(values: np.ndarray, counts: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
    """(mean, count) over 2 x 2 blocks; ``counts`` None: each finite value counts once."""
    values = np.ascontiguousarray(values, dtype=np.float32)
    if counts is None:
        counts = np.isfinite(values).astype(np.float32)
    out_v = np.empty(_half(values.shape), np.float32)
    out_n = np.empty(out_v.shape, np.float32)
    _halve_mean(values, counts, out_v, out_n)
    return out_v, out_n


def halve_extreme(d: np.ndarray, flags: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(signed value of largest |d|, OR of flags) over 2 x 2 blocks (NaN: none)."""
    d = np.ascontiguousarray(d, dtype=np.float32)
    flags = np.ascontiguousarray(flags, dtype=np.uint8)
    out_d = np.empty(_half(d.shape), np.float32)
    out_f = np.empty(out_d.shape, np.uint8)
    _halve_extreme(d, flags, out_d, out_f)
    return out_d, out_f


def top_level(shape: tuple[int, int]) -> int:
    """The level at which the whole product is one block."""
    return max(1, int(np.ceil(np.log2(max(shape)))))


def mean_pyramid(values: np.ndarray, levels: int | None = None) -> list[np.ndarray]:
    """[values, level 1 means, ..., level ``levels``] (``levels`` None: to one block)."""
    levels = top_level(values.shape) if levels is None else levels
    out = [values]
    v, n = values, None
    for _ in range(levels):
        v, n = halve_mean(v, n)
        out.append(v)
    return out


def extreme_pyramid(d: np.ndarray, flags: np.ndarray, levels: int | None = None
                    ) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """([d, level 1, ...], [flags, level 1, ...]): the largest-|d| and OR pyramids."""
    levels = top_level(d.shape) if levels is None else levels
    ds, fs = [d], [flags]
    for _ in range(levels):
        d, flags = halve_extreme(d, flags)
        ds.append(d)
        fs.append(flags)
    return ds, fs
