"""qview-style tracking on the page: the table of everything known under the pointer,
and the cursors it moves (``viewer.tracking`` computes the values)."""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING, Any

import numpy as np
import panel as pn
import param

from .statistics import CSS
from .tracking import Track, track_point
from .views import CLASS_NAMES

if TYPE_CHECKING:
    from .data import ViewerData
    from .mapview import MapView
    from .raw_pane import RawPane

__all__ = ["PointerTracker"]

log = logging.getLogger(__name__)


class PointerTracker(pn.viewable.Viewer):
    """The tracking table of the point under the pointer of any pane."""

    track = param.ClassSelector(class_=Track, allow_None=True, precedence=-1)
    html = param.String(default="<i>Move the cursor over a pane.</i>", precedence=-1)

    def __init__(self, data: ViewerData, map_view: MapView, raw: RawPane, **params: Any):
        super().__init__(**params)
        self.data, self.map_view, self.raw = data, map_view, raw
        map_view.pointer_msg.on_change("data", self._on_msg)
        if raw.fig is not None:
            from . import figures as F

            raw.fig.js_on_event("mousemove", F.js(F.POINTER_JS, msg=map_view.pointer_msg,
                                                  pane="raw"))

    def _on_msg(self, attr, old, new) -> None:
        if new.get("x"):
            try:
                self.pointer(float(new["x"][0]), float(new["y"][0]), str(new["pane"][0]))
            except Exception as exc:  # noqa: BLE001 - tracking must not break the page
                log.debug("tracking failed: %s", exc)

    def pointer(self, x: float, y: float, pane: str = "csm2map") -> Track | None:
        """Track the pointer at (x, y) of ``pane`` (map metres; for "raw", CSM sample
        and line): the tracking table, the raw cursor and the map cursor."""
        mv, data = self.map_view, self.data
        grid = data.grid
        projector = mv.projector
        if grid is None:
            return None
        raw_point = None
        if pane == "raw":
            if projector is None:
                return None
            raw_point = (float(y), float(x))
            mx, my = projector.image_to_map(np.array([raw_point[0]]), np.array([raw_point[1]]))
            x, y = float(np.ravel(mx)[0]), float(np.ravel(my)[0])
            if not (math.isfinite(x) and math.isfinite(y)):
                return None
        t = track_point(x, y, grid=grid, reference=data.reference, raw=data.raw,
                        projector=projector, product=mv.product, result=mv.result,
                        tolerance=mv.tolerance, formats=mv.formats(), class_names=CLASS_NAMES,
                        raw_point=raw_point)
        if t.sample is not None:
            t.shown.update(self.raw.shown_at(t.line, t.sample))
        self.track = t
        self.html = t.html(mv.ref_name)
        self.raw.set_cursor(t.sample, t.line)
        if pane == "raw":  # over a map pane the linked crosshair already marks the point
            mv.maps.cursor.data = {"x": [x], "y": [y]}
        return t

    def __panel__(self) -> pn.viewable.Viewable:
        return pn.pane.HTML(self.param.html, css_classes=["csm2map-track"], stylesheets=[CSS],
                            margin=(0, 6))
