"""The raw pane: the cube's first band in image space, with its own grey stretch, the
footprint, the map view's outline and the cursor drawn through the sensor model."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import panel as pn
import param
from bokeh.models import ColumnDataSource

from . import figures as F
from .scales import GreyStretch
from .tracking import fmt
from .viewport import Lattice, isis_range_label, viewport_for

if TYPE_CHECKING:
    from .reference import RawImage
    from .viewport import Viewport

__all__ = ["RawPane"]


class RawPane(pn.viewable.Viewer):
    """The raw cube's pane (``fig`` None without a raw image); ``stretch`` its own."""

    image_reduction = param.Selector(default="mean", objects=["mean", "nearest"],
                                     doc="Zoomed out: each block's mean or its centre pixel")

    def __init__(self, raw: RawImage | None, first_frame: tuple[int, int], **params: Any):
        super().__init__(**params)
        self.raw = raw
        self.stretch = GreyStretch(self._stretch_of, scoped=False, title="Raw stretch")
        self.source = ColumnDataSource({"raw": [np.full((1, 1), np.nan, np.float32)],
                                        "x": [0], "y": [0], "dw": [1], "dh": [1]})
        self.cursor = ColumnDataSource({"x": [], "y": []})
        self.outline = ColumnDataSource({"xs": [], "ys": []})
        self.footprint = ColumnDataSource({"xs": [], "ys": []})
        self.fig = self.hover = None
        self.shown: tuple[Viewport, np.ndarray] | None = None
        self.frame: tuple[int, int] | None = None  # the pane's size on screen (px)
        self.msg = ColumnDataSource({k: [] for k in ("x0", "x1", "y0", "y1", "w", "h")})
        if raw is None:
            return
        self.fig, self.hover, self._fx, self._fy = F.make_raw_figure(
            raw.values.shape, self.source, self.stretch.mapper,
            {"footprint": self.footprint, "outline": self.outline, "cursor": self.cursor})
        report = F.js(F.RAW_VIEW_JS, fig=self.fig, msg=self.msg)
        for r in (self.fig.x_range, self.fig.y_range):
            r.js_on_change("start", report)
            r.js_on_change("end", report)
        self.fig.js_on_change("inner_width", report)
        self.fig.js_on_change("inner_height", report)
        self.msg.on_change("data", self._on_msg)
        self._dn = {0: F.dn_formatter(0), 3: F.dn_formatter(3)}
        lines, samples = raw.values.shape
        self.set_view((0, samples), (0, lines), *first_frame)
        self.stretch.refresh()

    def _stretch_of(self, mode: str, scope: str):
        return None if self.raw is None else self.raw.stretch(mode)

    def set_footprint(self, pieces: list[np.ndarray]) -> None:
        """Draw these polylines of CSM (sample, line) as the footprint."""
        self.footprint.data = {"xs": [p[:, 0] for p in pieces], "ys": [p[:, 1] for p in pieces]}

    def set_outline(self, pieces: list[np.ndarray]) -> None:
        """Draw the map view's outline (polylines of CSM (sample, line))."""
        self.outline.data = {"xs": [p[:, 0] for p in pieces], "ys": [p[:, 1] for p in pieces]}

    def set_cursor(self, sample: float | None, line: float | None) -> None:
        """Mark CSM (sample, line), or nothing."""
        self.cursor.data = ({"x": [sample], "y": [line]} if sample is not None
                            else {"x": [], "y": []})

    def set_view(self, x_range, y_range, width: int, height: int) -> None:
        """The raw frame shows this rectangle (CSM sample, line) on this many pixels."""
        raw = self.raw
        if raw is None:
            return
        self.frame = (int(width), int(height))
        vp = viewport_for(Lattice.of_image(raw.values.shape), x_range, y_range, width, height)
        if vp is None or (self.shown is not None and self.shown[0] == vp):
            return
        self._draw(vp)

    def _draw(self, vp: Viewport) -> None:
        raw = self.raw
        if self.image_reduction == "nearest" and vp.stride > 1:
            values = raw.values[vp.centre_index()]
        else:
            values = raw.levels[vp.level][vp.level_index]
        self.shown = (vp, values)
        self.source.data = F.image_data({"raw": values}, vp, down=True)
        self._fx.args = {**self._fx.args, "k": vp.stride}
        self._fy.args = {**self._fy.args, "k": vp.stride}
        label = "raw DN" if vp.stride == 1 else f"raw DN ({self._reduction(vp)})"
        dn = self._dn[0 if raw.dn_format == ".0f" and vp.stride == 1 else 3]
        if self.hover.formatters.get("@raw") is not dn:
            self.hover.formatters = {**self.hover.formatters, "@raw": dn}
        self.hover.tooltips = [("ISIS sample", "$x{custom}"), ("ISIS line", "$y{custom}"),
                               (label, "@raw{custom}")]
        self.fig.title.text = ("Raw cube (image space) · "
                               + ("every pixel" if vp.stride == 1 else self._reduction(vp)))

    @param.depends("image_reduction", watch=True)
    def _reduction_changed(self) -> None:
        if self.shown is not None:
            self._draw(self.shown[0])

    def _reduction(self, vp: Viewport) -> str:
        s = vp.stride
        return f"centre pixel of {s}×{s}" if self.image_reduction == "nearest" \
            else f"mean of {s}×{s}"

    def _on_msg(self, attr, old, new) -> None:
        if new.get("w"):
            self.set_view((new["x0"][0], new["x1"][0]), (new["y0"][0], new["y1"][0]),
                          new["w"][0], new["h"][0])

    def shown_at(self, line: float, sample: float) -> dict[str, str]:
        """What the raw pane shows at CSM (line, sample): its block and value."""
        if self.shown is None:
            return {}
        vp, values = self.shown
        i = math.floor((line - vp.row0) / vp.stride)
        j = math.floor((sample - vp.col0) / vp.stride)
        if not (0 <= i < vp.lines and 0 <= j < vp.samples):
            return {}
        s = vp.stride
        spec = self.raw.dn_format if s == 1 else ".3f"
        return {"raw block":
                f"{isis_range_label(vp.col0 + j * s, s, vp.lattice.samples)}, "
                f"{isis_range_label(vp.row0 + i * s, s, vp.lattice.lines)}",
                "raw DN": fmt(float(values[i, j]), spec)}

    def __panel__(self) -> pn.viewable.Viewable:
        return self.stretch
