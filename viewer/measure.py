"""The distance tool: click points on a map pane, read the length on the body.

While on (the button, or the key m), each click on a map pane adds a point; the line
through them is drawn on every map pane and its length is given twice: along the
body's ellipsoid (geodesic between the points' latitudes and longitudes, the radii of
the product's Mapping group) and on the map (straight map metres, which the projection
distorts). Esc clears the points.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import panel as pn
import param

if TYPE_CHECKING:
    from csm2map_core.grid.map_grid import MapGrid

    from .figures import MapFigures

__all__ = ["MeasureTool", "body_distance"]


def body_distance(grid: MapGrid, x: np.ndarray, y: np.ndarray) -> float | None:
    """Length (m) along the body's ellipsoid of the polyline through map points (x, y):
    geodesics between consecutive points (None when a point is off the body)."""
    import pyproj

    m = grid.mapping
    a = float(m.get("EquatorialRadius") or 0.0)
    c = float(m.get("PolarRadius") or a)
    proj = grid.projection
    if proj is None or not a > 0 or len(x) < 2:
        return None
    lat, lon = proj.to_ocentric_east(*proj.to_latlon(np.asarray(x, float), np.asarray(y, float)))
    lat, lon = np.asarray(lat, float), np.asarray(lon, float)
    if not (np.isfinite(lat).all() and np.isfinite(lon).all()):
        return None
    graphic = np.degrees(np.arctan(np.tan(np.radians(lat)) * (a / c) ** 2))
    geod = pyproj.Geod(a=a, b=c)
    return float(geod.line_length(lon, graphic))


class MeasureTool(pn.viewable.Viewer):
    """Points clicked on the map panes (``maps.measure`` draws them)."""

    active = param.Boolean(default=False, doc="Clicks on a map pane add points (key m)")
    text = param.String(default="Measure: off (press m, then click points on a map pane; "
                                "Esc clears)", precedence=-1)

    def __init__(self, grid: MapGrid | None, maps: MapFigures, taps: Any, **params: Any):
        super().__init__(**params)
        self.grid, self.maps = grid, maps
        self.xs: list[float] = []
        self.ys: list[float] = []
        taps.on_change("data", self._tapped)

    def _tapped(self, attr, old, new) -> None:
        if self.active and new.get("x"):
            self.add(float(new["x"][0]), float(new["y"][0]))

    def add(self, x: float, y: float) -> None:
        """One more point (map metres)."""
        self.xs.append(x)
        self.ys.append(y)
        self._show()

    def clear(self) -> None:
        """No points."""
        self.xs, self.ys = [], []
        self._show()

    @param.depends("active", watch=True)
    def _show(self) -> None:
        self.maps.measure.data = {"x": list(self.xs), "y": list(self.ys)}
        if not self.active and not self.xs:
            self.text = MeasureTool.param.text.default
            return
        n = len(self.xs)
        if n < 2:
            self.text = "Measure: on — click points on a map pane (Esc clears)" if n == 0 \
                else "Measure: one point; click the next"
            return
        x, y = np.array(self.xs), np.array(self.ys)
        on_map = float(np.sum(np.hypot(np.diff(x), np.diff(y))))
        body = body_distance(self.grid, x, y) if self.grid is not None else None
        target = self.grid.mapping.get("TargetName", "the body") if self.grid else "the body"
        parts = [f"{n} points"]
        if body is not None:
            parts.append(f"{body / 1000:.4f} km on {target} (geodesic on its ellipsoid)")
        else:
            parts.append("off the body: no length on it")
        parts.append(f"{on_map / 1000:.4f} km on the map")
        if body and on_map and math.isfinite(body):
            parts.append(f"map / body {on_map / body:.4f}")
        self.text = "Measure: " + " · ".join(parts)

    def __panel__(self) -> pn.viewable.Viewable:
        toggle = pn.widgets.Toggle.from_param(self.param.active, name="Measure (m)",
                                              css_classes=["csm2map-measure"], width=120)
        clear = pn.widgets.Button(label="Clear (Esc)", width=90,
                                  on_click=lambda _e: self.clear())
        return pn.Column(pn.Row(toggle, clear, margin=0),
                         pn.pane.HTML(self.param.text, css_classes=["csm2map-measure-text"],
                                      styles={"font-size": "12px"}, margin=(0, 6)),
                         sizing_mode="stretch_width", margin=0)
