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

__all__ = ["stats_html", "graticule", "outline", "latlon_nodes", "lattice_lines",
           "patch_lines", "STATS_ROWS", "LATLON_TOLERANCE"]


def _pct(v: float | None) -> str:
    return "–" if v is None else f"{100 * v:.3f} %"


def _num(v: float | None, fmt: str = ".4f") -> str:
    return "–" if v is None else format(v, fmt)


#: (label, key, kind) of the statistics table, as csm2map-compare prints them;
#: ``{ref}``/``{tol}`` are filled in; "sigma" keys are local-sigma fractions.
STATS_ROWS = (
    ("both valid", "both_valid", "int"),
    ("{ref} only", "isis_only", "int"),
    ("csm2map only", "csm_only", "int"),
    ("neither", "neither", "int"),
    ("{ref} saturated, as data", "isis_saturated", "int"),
    ("csm2map saturated, as data", "csm_saturated", "int"),
    ("csm2map from saturated input", "csm_from_saturated", "int"),
    ("saturated without a DN", "saturated_without_dn", "int"),
    ("compared (both have a DN)", "compared", "int"),
    ("mean d (DN)", "mean", "+.4f"),
    ("std (DN)", "std", ".4f"),
    ("rms (DN)", "rms", ".4f"),
    ("max |d| (DN)", "max_abs", ".4f"),
    ("median |d| (DN)", "median_abs", ".4f"),
    ("identical (d = 0)", "identical", "fraction"),
    ("|d| ≤ 0.5 DN", "0.5", "pct"),
    ("|d| ≤ 1 DN", "1", "pct"),
    ("|d| ≤ 5 DN", "5", "pct"),
    ("|d| ≤ tolerance ({tol} DN)", "frac_within_tolerance", "fraction"),
    ("|d| ≤ 0.5 local sigma", "0.5", "sigma"),
    ("|d| ≤ 1 local sigma", "1", "sigma"),
    ("mask: agree", "agree", "mask"),
    ("mask: DN differs (|d| > {tol} DN)", "DN differs", "mask"),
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
    if kind == "fraction":
        return _pct(s.get(key))
    if kind == "sigma":
        return _pct(s["local_sigma"]["frac_within"].get(key))
    return _num(s.get(key), kind)


def stats_html(whole: dict | None, view: dict | None, ref_name: str = "ISIS",
               tolerance: float = 1.0, view_pixels: int | None = None,
               view_note: str = "", whole_note: str = "", grid_line: str = "",
               compared: str = "") -> str:
    """The csm2map-compare statistics of the whole product and of the view, side by
    side, as a compact HTML table ("–" where not known, and the column's note says
    why); above it csm2map-compare's grid line and what is compared."""
    head_view = "view" if view_pixels is None else f"view ({view_pixels:,} px)"
    rows = [f"<tr><th></th><th>whole product</th><th>{html.escape(head_view)}</th></tr>"]
    if whole_note or view_note:
        rows.append(f'<tr class="note"><th></th><td>{html.escape(whole_note)}</td>'
                    f"<td>{html.escape(view_note)}</td></tr>")
    for label, key, kind in STATS_ROWS:
        text = label.format(ref=ref_name, tol=f"{tolerance:g}")
        rows.append(f"<tr><th>{html.escape(text)}</th><td>{_cell(whole, key, kind)}</td>"
                    f"<td>{_cell(view, key, kind)}</td></tr>")
    lead = "".join(f'<div class="csm2map-stats-line"><b>{k}</b> {html.escape(v)}</div>'
                   for k, v in (("grid", grid_line), ("compared", compared)) if v)
    return f'{lead}<table class="csm2map-table">{"".join(rows)}</table>'


#: The tooltip's lat/lon is bilinear between exact nodes; the lattice is made finer
#: until it is this close (degrees) at the cells' centres, or the nodes are 1 px apart.
LATLON_TOLERANCE = 1e-6


def latlon_nodes(grid: MapGrid, bounds: tuple[float, float, float, float], width: int,
                 height: int, spacing: int = 32) -> dict[str, list]:
    """Exact lat/lon (the Mapping group's conventions) on a lattice of nodes over map
    rectangle ``bounds`` (left, bottom, right, top) drawn on ``width`` x ``height``
    screen pixels, every ``spacing`` screen pixels or closer (see LATLON_TOLERANCE):
    the data of ``MapFigures.latlon``."""
    left, bottom, right, top = bounds
    proj = grid.projection
    empty: dict[str, list] = {k: [] for k in ("lat", "lon", "nx", "ny", "x0", "y0", "dx",
                                               "dy")}
    if proj is None or not (right > left and top > bottom):
        return empty
    step = max(1, int(spacing))
    while True:
        nx = max(2, -(-width // step) + 1)
        ny = max(2, -(-height // step) + 1)
        xs = np.linspace(left, right, nx)
        ys = np.linspace(bottom, top, ny)
        with np.errstate(invalid="ignore"):
            lat, lon = proj.to_latlon(*[a.ravel() for a in np.meshgrid(xs, ys)])
            lat, lon = np.asarray(lat, float).reshape(ny, nx), np.asarray(lon, float)
            lon = lon.reshape(ny, nx)
            if step == 1:
                break
            mx, my = (xs[:-1] + xs[1:]) / 2, (ys[:-1] + ys[1:]) / 2
            clat, clon = proj.to_latlon(*[a.ravel() for a in np.meshgrid(mx, my)])
        finite = lon[np.isfinite(lon)]
        unwrapped = lon + 360 * np.round(((finite[0] if finite.size else 0.0) - lon) / 360)
        mid_lat = (lat[:-1, :-1] + lat[:-1, 1:] + lat[1:, :-1] + lat[1:, 1:]) / 4
        mid_lon = (unwrapped[:-1, :-1] + unwrapped[:-1, 1:] + unwrapped[1:, :-1]
                   + unwrapped[1:, 1:]) / 4
        err_lat = np.abs(mid_lat.ravel() - np.asarray(clat, float))
        err_lon = np.abs((mid_lon.ravel() - np.asarray(clon, float) + 180) % 360 - 180)
        err = np.nanmax(np.concatenate([err_lat, err_lon])) if np.isfinite(err_lat).any() \
            else 0.0
        if not err > LATLON_TOLERANCE:
            break
        step //= 2
    dx = (right - left) / (nx - 1)
    dy = (top - bottom) / (ny - 1)
    # numpy arrays travel to the page as binary buffers; lists as JSON text (2.4 MB of it
    # for a 1920 x 1080 page: parsed on every view, measured)
    return {"lat": [lat.ravel()], "lon": [lon.ravel()], "nx": [nx],
            "ny": [ny], "x0": [left], "y0": [bottom], "dx": [dx], "dy": [dy]}


def lattice_lines(grid: MapGrid, bounds: tuple[float, float, float, float], spacing: int,
                  max_lines: int = 400) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Lines between blocks of ``spacing`` x ``spacing`` product pixels anchored at the
    grid's first pixel (the coarse grid's nodes, ISIS's reverse-driver tiles) within
    ``bounds``; none when more than ``max_lines`` would be drawn."""
    left, bottom, right, top = bounds
    g = grid
    size = spacing * g.resolution
    k0 = max(0, math.ceil((left - g.ulx) / size))
    k1 = min(g.samples // spacing + 1, math.floor((right - g.ulx) / size))
    r0 = max(0, math.ceil((g.uly - top) / size))
    r1 = min(g.lines // spacing + 1, math.floor((g.uly - bottom) / size))
    if (k1 - k0 + 1) + (r1 - r0 + 1) > max_lines:
        return [], []
    x_lo, x_hi = max(left, g.ulx), min(right, g.ulx + g.samples * g.resolution)
    y_lo, y_hi = max(bottom, g.uly - g.lines * g.resolution), min(top, g.uly)
    xs, ys = [], []
    for k in range(k0, k1 + 1):
        x = g.ulx + k * size
        xs.append(np.array([x, x]))
        ys.append(np.array([y_lo, y_hi]))
    for r in range(r0, r1 + 1):
        y = g.uly - r * size
        xs.append(np.array([x_lo, x_hi]))
        ys.append(np.array([y, y]))
    return xs, ys


def patch_lines(grid: MapGrid, samples: np.ndarray, lines: np.ndarray,
                bounds: tuple[float, float, float, float], max_lines: int = 400
                ) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The forward driver's patch edges (``samples``/``lines``: output ISIS 1-based
    positions of the patch-corner lattice, one row per input line of corners) as map
    polylines within ``bounds``; none when more than ``max_lines`` would be drawn."""
    left, bottom, right, top = bounds
    x = grid.ulx + (np.asarray(samples, float) - 0.5) * grid.resolution
    y = grid.uly - (np.asarray(lines, float) - 0.5) * grid.resolution
    inside = (x >= left) & (x <= right) & (y >= bottom) & (y <= top)
    rows = np.flatnonzero(inside.any(axis=1))
    cols = np.flatnonzero(inside.any(axis=0))
    if rows.size + cols.size > max_lines:
        return [], []
    xs, ys = [], []
    for a, b in [(x[r], y[r]) for r in rows] + [(x[:, c], y[:, c]) for c in cols]:
        for piece in split_at_nan(a, b):
            xs.append(piece[:, 0])
            ys.append(piece[:, 1])
    return xs, ys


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
