"""HoloViews elements of the viewer's panes, built from arrays that are already computed.

Map panes use key dimensions ``x``/``y`` (map metres) so that HoloViews links them; the
raw pane uses ``sample``/``line`` (CSM image coordinates, 0.5 = centre of the first
pixel) with the line axis pointing down, as the image is stored.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import holoviews as hv
import numpy as np

from .geometry import geometry_rings, split_at_nan

__all__ = [
    "MAP_KDIMS",
    "RAW_KDIMS",
    "MASK_COLORS",
    "MASK_LABELS",
    "map_image",
    "difference_image",
    "difference_span",
    "mask_image",
    "raw_image",
    "paths",
    "geometry_rings",
    "message_element",
    "split_at_nan",
    "swipe",
    "stats_markdown",
]

MAP_KDIMS = [hv.Dimension("x", label="map x", unit="m"), hv.Dimension("y", label="map y", unit="m")]
RAW_KDIMS = [hv.Dimension("sample"), hv.Dimension("line")]

#: Colours of mask classes 1..4 (0, no data, is transparent).
MASK_COLORS = ("#c8c8c8", "#d7301f", "#2b8cbe", "#f39c12")
MASK_LABELS = ("agree", "DN differs", "csm2map only", "ISIS only")


def map_image(values: np.ndarray, bounds: tuple[float, float, float, float], label: str,
              vdim: str = "DN") -> hv.Image:
    """A map-space image; ``values`` (lines, samples) row 0 at the top, NaN transparent."""
    return hv.Image(np.asarray(values, dtype=np.float32), bounds=bounds, kdims=MAP_KDIMS,
                    vdims=[vdim], label=label)


def difference_span(diff: np.ndarray | None, tolerance: float) -> float:
    """Half-width (DN) of the difference colour range: the 99th percentile of
    |difference|, at least the tolerance, so that "within tolerance" always looks pale."""
    finite = np.abs(diff[np.isfinite(diff)]) if diff is not None else np.array([])
    span = float(np.percentile(finite, 99)) if finite.size else 1.0
    return max(span, tolerance, 1e-6)


def difference_image(diff: np.ndarray, bounds: tuple[float, float, float, float],
                     tolerance: float) -> hv.Image:
    """csm2map minus reference (DN), on a diverging map centred on zero."""
    span = difference_span(diff, tolerance)
    img = map_image(diff, bounds, "Difference", vdim="difference")
    return img.opts(cmap="RdBu_r", clim=(-span, span), colorbar=True)


def mask_image(mask: np.ndarray, bounds: tuple[float, float, float, float]) -> hv.Image:
    """The disagreement mask (classes of csm2map_core.compare), no-data transparent."""
    shown = np.where(mask == 0, np.nan, mask.astype(np.float32))
    img = map_image(shown, bounds, "Mask", vdim="mask")
    return img.opts(cmap=list(MASK_COLORS), clim=(0.5, 4.5), colorbar=False)


def raw_image(raw: np.ndarray) -> hv.Image:
    """The raw cube band (lines, samples) in CSM image coordinates."""
    lines, samples = raw.shape
    xs = np.arange(samples) + 0.5
    ys = np.arange(lines) + 0.5
    return hv.Image((xs, ys, np.asarray(raw, dtype=np.float32)), kdims=RAW_KDIMS,
                    vdims=["DN"], label="Raw cube")


def paths(pieces: Iterable[np.ndarray], kdims: Sequence, color: str, label: str = "",
          width: float = 2.0, dash: str = "solid") -> hv.Path:
    """An ``hv.Path`` of polylines (each an (n, 2) array) in ``kdims`` coordinates."""
    return hv.Path(list(pieces), kdims=list(kdims), label=label).opts(
        color=color, line_width=width, line_dash=dash)


def message_element(text: str, kdims: Sequence = MAP_KDIMS,
                    bounds: tuple[float, float, float, float] = (0, 0, 1, 1)) -> hv.Overlay:
    """An empty pane that says ``text`` in the middle (e.g. "no ISIS product given")."""
    left, bottom, right, top = bounds
    blank = hv.Image(np.zeros((2, 2), np.float32), bounds=bounds, kdims=list(kdims)).opts(
        alpha=0.0)
    label = hv.Text((left + right) / 2, (bottom + top) / 2, text, kdims=list(kdims)).opts(
        text_font_size="11pt", text_color="#555555")
    return blank * label


def swipe(a: np.ndarray, b: np.ndarray, position: float) -> np.ndarray:
    """``a`` left of ``position`` (0 = left edge, 1 = right edge), ``b`` to its right."""
    out = np.array(b, dtype=np.float32, copy=True)
    cut = int(round(np.clip(position, 0.0, 1.0) * a.shape[1]))
    out[:, :cut] = a[:, :cut]
    return out


def _pct(v: float | None) -> str:
    return "–" if v is None else f"{100 * v:.2f} %"


def _num(v: float | None, fmt: str = ".3f") -> str:
    return "–" if v is None else format(v, fmt)


def stats_markdown(whole: dict | None, viewport: dict | None, ref_name: str = "ISIS") -> str:
    """The csm2map-compare statistics of the whole product and of the viewport, side by
    side, as a Markdown table (either may be None: "–")."""
    def col(s: dict | None, key: str, kind: str) -> str:
        if s is None:
            return "–"
        if kind == "int":
            return f"{s[key]:,}"
        if kind == "pct":
            return _pct(s["frac_within"].get(key) if key in s["frac_within"] else None)
        return _num(s[key], kind)

    rows = [
        ("both valid", "both_valid", "int"),
        (f"{ref_name} only", "isis_only", "int"),
        ("csm2map only", "csm_only", "int"),
        ("mean diff (DN)", "mean", "+.4f"),
        ("std (DN)", "std", ".4f"),
        ("rms (DN)", "rms", ".4f"),
        ("max abs diff (DN)", "max_abs", ".3f"),
        ("≤ 0.5 DN", "0.5", "pct"),
        ("≤ 1 DN", "1", "pct"),
        ("≤ 5 DN", "5", "pct"),
    ]
    lines = ["| | whole product | viewport |", "|---|---:|---:|"]
    for label, key, kind in rows:
        lines.append(f"| {label} | {col(whole, key, kind)} | {col(viewport, key, kind)} |")
    return "\n".join(lines)
