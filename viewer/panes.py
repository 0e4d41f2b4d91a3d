"""GUI-free pieces of the viewer's panes: the statistics table, the swipe, the lat/lon
graticule and the viewport outline, from arrays and grids that are already computed."""

from __future__ import annotations

import html
import math
from typing import TYPE_CHECKING

import numpy as np

from .geometry import split_at_nan

if TYPE_CHECKING:
    from csm2map_core.grid.map_grid import MapGrid

__all__ = ["swipe", "stats_html", "graticule", "outline", "STATS_ROWS"]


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


#: (label, key, kind) of the statistics table; ``{ref}``/``{tol}`` are filled in.
STATS_ROWS = (
    ("compared (both have a DN)", "compared", "int"),
    ("{ref} only", "isis_only", "int"),
    ("csm2map only", "csm_only", "int"),
    ("DN differs (|d| > {tol} DN)", "DN differs", "mask"),
    ("{ref} saturated, as data", "isis_saturated", "int"),
    ("csm2map from saturated input", "csm_from_saturated", "int"),
    ("saturated without a DN", "saturated_without_dn", "int"),
    ("mean d (DN)", "mean", "+.4f"),
    ("std (DN)", "std", ".4f"),
    ("rms (DN)", "rms", ".4f"),
    ("max |d| (DN)", "max_abs", ".3f"),
    ("|d| ≤ 0.5 DN", "0.5", "pct"),
    ("|d| ≤ 1 DN", "1", "pct"),
    ("|d| ≤ 5 DN", "5", "pct"),
)


def _cell(s: dict | None, key: str, kind: str) -> str:
    if s is None:
        return "–"
    if kind == "int":
        return "–" if s.get(key) is None else f"{s[key]:,}"
    if kind == "mask":
        return f"{s['mask_counts'][key]:,}"
    if kind == "pct":
        return _pct(s["frac_within"].get(key))
    return _num(s.get(key), kind)


def stats_html(whole: dict | None, view: dict | None, ref_name: str = "ISIS",
               tolerance: float = 1.0, view_pixels: int | None = None,
               view_note: str = "") -> str:
    """The csm2map-compare statistics of the whole product and of the view, side by
    side, as a compact HTML table ("–" where not known yet)."""
    head_view = "view" if view_pixels is None else f"view ({view_pixels:,} px)"
    if view_note:
        head_view += f" — {view_note}"
    rows = [f"<tr><th></th><th>whole product</th><th>{html.escape(head_view)}</th></tr>"]
    for label, key, kind in STATS_ROWS:
        text = label.format(ref=ref_name, tol=f"{tolerance:g}")
        rows.append(f"<tr><th>{html.escape(text)}</th><td>{_cell(whole, key, kind)}</td>"
                    f"<td>{_cell(view, key, kind)}</td></tr>")
    return f'<table class="csm2map-table">{"".join(rows)}</table>'


def _nice_step(span: float, lines: int = 5) -> float:
    raw = span / lines
    e = 10.0 ** math.floor(math.log10(raw))
    for m in (1.0, 2.0, 5.0, 10.0):
        if raw <= m * e:
            return m * e
    return 10.0 * e


def graticule(grid: MapGrid, points: int = 200
              ) -> tuple[list[np.ndarray], list[np.ndarray], list[tuple[float, float, str]]]:
    """Lines of constant latitude and longitude (the Mapping group's conventions) over
    the grid's lat/lon range: (xs, ys, labels at each line's first point in the grid)."""
    m = grid.mapping
    try:
        lat0, lat1 = float(m["MinimumLatitude"]), float(m["MaximumLatitude"])
        lon0, lon1 = float(m["MinimumLongitude"]), float(m["MaximumLongitude"])
    except (KeyError, TypeError, ValueError):
        return [], [], []
    xmin, xmax, ymin, ymax = grid.bounds
    xs: list[np.ndarray] = []
    ys: list[np.ndarray] = []
    labels: list[tuple[float, float, str]] = []

    def add(lat: np.ndarray, lon: np.ndarray, text: str) -> None:
        x, y = grid.projection.to_map(lat, lon)
        inside = (x >= xmin) & (x <= xmax) & (y >= ymin) & (y <= ymax)
        x, y = np.where(inside, x, np.nan), np.where(inside, y, np.nan)
        for piece in split_at_nan(x, y):
            xs.append(piece[:, 0])
            ys.append(piece[:, 1])
            labels.append((float(piece[0, 0]), float(piece[0, 1]), text))

    for lat in np.arange(math.ceil(lat0 / (s := _nice_step(lat1 - lat0))) * s, lat1, s):
        add(np.full(points, lat), np.linspace(lon0, lon1, points), f"{lat:g}°")
    for lon in np.arange(math.ceil(lon0 / (s := _nice_step(lon1 - lon0))) * s, lon1, s):
        add(np.linspace(lat0, lat1, points), np.full(points, lon), f"{lon:g}°")
    return xs, ys, labels


def outline(bounds: tuple[float, float, float, float], to_image, points: int = 64
            ) -> list[np.ndarray]:
    """The rectangle ``bounds`` (left, bottom, right, top) taken through ``to_image``
    (map x, y -> CSM line, sample): polylines of (sample, line), broken off the body."""
    left, bottom, right, top = bounds
    t = np.linspace(0.0, 1.0, points)
    xs = np.concatenate([left + t * (right - left), np.full_like(t, right),
                         right - t * (right - left), np.full_like(t, left)])
    ys = np.concatenate([np.full_like(t, top), top - t * (top - bottom),
                         np.full_like(t, bottom), bottom + t * (top - bottom)])
    line, sample = to_image(xs, ys)
    return split_at_nan(np.asarray(sample, float), np.asarray(line, float))
