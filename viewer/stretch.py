"""Grey-level stretches: one for the map panes (csm2map, reference, A/B), one for the raw cube.

A :class:`Stretch` is a pair of DN limits and a grey palette spread linearly between them.
Panes keep their real DN values (so hover and tracking read true numbers); the stretch is
applied only through the colour mapper (``clim`` and ``cmap``). Histogram equalisation is
expressed the same way: the palette entries follow the cumulative histogram of the
reference values, so the same mapping is applied to every pane instead of each pane
equalising its own histogram (which is what Bokeh's eq_hist mapper would do).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["STRETCH_MODES", "Stretch", "compute_stretch", "manual_stretch", "apply_stretch"]

#: Stretch modes offered in the viewer, as shown in its selector.
STRETCH_MODES = ("percentile", "minmax", "histeq")

_N_COLORS = 256


@dataclass(frozen=True)
class Stretch:
    """DN limits and the grey palette that maps ``[lo, hi]`` to black ... white.

    ``palette`` holds ``len(palette)`` hex colours for equal DN bins between ``lo`` and
    ``hi``; values below ``lo`` show as the first colour, above ``hi`` as the last.
    """

    lo: float
    hi: float
    palette: tuple[str, ...]
    mode: str

    @property
    def clim(self) -> tuple[float, float]:
        """The colour-mapper limits (DN)."""
        return (self.lo, self.hi)


def _grey_palette(levels: np.ndarray) -> tuple[str, ...]:
    grey = np.clip(np.rint(levels * 255.0), 0, 255).astype(int)
    return tuple(f"#{g:02x}{g:02x}{g:02x}" for g in grey)


def compute_stretch(
    values: np.ndarray | None,
    mode: str = "percentile",
    percentiles: tuple[float, float] = (0.5, 99.5),
    n_colors: int = _N_COLORS,
) -> Stretch:
    """The stretch of ``values`` (DN; NaN = no data) for ``mode``.

    ``percentile`` clips at the given percentiles, ``minmax`` at the extremes, ``histeq``
    spans the extremes with a palette that equalises the histogram of ``values``. With no
    finite values the result is the identity stretch over ``[0, 1]``.
    """
    if mode not in STRETCH_MODES:
        raise ValueError(f"stretch mode {mode!r} unknown; use one of {', '.join(STRETCH_MODES)}")
    finite = np.asarray(values, dtype=np.float64).ravel() if values is not None else np.array([])
    finite = finite[np.isfinite(finite)]
    if finite.size == 0:
        return Stretch(0.0, 1.0, _grey_palette(np.linspace(0.0, 1.0, n_colors)), mode)
    if mode == "percentile":
        lo, hi = np.percentile(finite, percentiles)
    else:
        lo, hi = finite.min(), finite.max()
    lo, hi = float(lo), float(hi)
    if not hi > lo:
        # A flat image: widen so that the colour mapper has a non-empty range.
        lo, hi = lo - 0.5, hi + 0.5
    if mode == "histeq":
        # Grey level of each palette bin = fraction of reference values below its centre.
        centres = lo + (np.arange(n_colors) + 0.5) * (hi - lo) / n_colors
        cdf = np.searchsorted(np.sort(finite), centres, side="right") / finite.size
        levels = (cdf - cdf[0]) / max(cdf[-1] - cdf[0], 1e-12)
    else:
        levels = np.linspace(0.0, 1.0, n_colors)
    return Stretch(lo, hi, _grey_palette(levels), mode)


def manual_stretch(lo: float, hi: float, n_colors: int = _N_COLORS) -> Stretch:
    """A linear stretch between limits the user typed (widened when they are equal)."""
    lo, hi = sorted((float(lo), float(hi)))
    if not hi > lo:
        lo, hi = lo - 0.5, hi + 0.5
    return Stretch(lo, hi, _grey_palette(np.linspace(0.0, 1.0, n_colors)), "manual")


def apply_stretch(values: np.ndarray, stretch: Stretch) -> np.ndarray:
    """Grey level 0..255 (uint8) of ``values`` under ``stretch``; NaN becomes 0.

    This is what the colour mapper shows; the PNG export uses it so that the file matches
    the page.
    """
    v = np.asarray(values, dtype=np.float64)
    n = len(stretch.palette)
    idx = np.floor((v - stretch.lo) / (stretch.hi - stretch.lo) * n)
    idx = np.clip(np.nan_to_num(idx, nan=0.0), 0, n - 1).astype(np.intp)
    lut = np.array([int(c[1:3], 16) for c in stretch.palette], dtype=np.uint8)
    out = lut[idx]
    out[~np.isfinite(v)] = 0
    return out
