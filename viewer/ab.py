"""The A/B pane's control: swipe (a divider dragged in the pane), blink, or one side.

The swipe is put together in the page (``figures.SWIPE_JS``): the reference
everywhere, csm2map left of the divider. ``position`` is the divider's place as a
fraction of the pane's width (0 left edge, 1 right edge); it follows a drag (for
links) and the slider moves the divider. Blink flips the pane between the two on the
server's timer; the title and an in-image label say which one is shown.
"""

from __future__ import annotations

from contextlib import AbstractContextManager, nullcontext
from typing import Any

import panel as pn
import param
from bokeh.models import ColumnDataSource, Span

from . import figures as F
from .scales import FULL

__all__ = ["ABCompare"]


class ABCompare(pn.viewable.Viewer):
    """What the A/B pane shows; ``fig`` is that pane, ``maps`` the shared map models,
    ``ref_name``/``ref_short`` how the reference is called in titles and buttons."""

    mode = param.Selector(default="swipe", objects=["swipe", "blink", "csm2map", "ISIS"],
                          doc="What the A/B pane shows")
    position = param.Number(default=0.5, bounds=(0, 1),
                            doc="Swipe: csm2map left of it, the reference right (a fraction "
                                "of the pane's width; drag the divider in the pane)")
    blink_ms = param.Integer(default=700, bounds=(100, 5000), doc="Blink period (ms)")
    phase = param.Integer(default=0, precedence=-1, doc="Blink: 0 csm2map, 1 the reference")

    def __init__(self, fig: Any, maps: F.MapFigures, ref_name: str, ref_short: str,
                 doc: Any = None, **params: Any) -> None:
        self.param.mode.objects = ["swipe", "blink", "csm2map", ref_short]
        super().__init__(**params)
        self.fig, self.maps = fig, maps
        self.ref_name, self.ref_short = ref_name, ref_short
        self.doc = doc
        self._timer = None
        self.label = F.blink_label()
        fig.add_layout(self.label)
        self.divider = Span(location=0.0, dimension="height", line_color="#ffcc00",
                            line_width=3, editable=True, name="swipe-divider",
                            syncable=False)  # its fraction reaches the server as ``msg``
        fig.add_layout(self.divider)
        self.state = ColumnDataSource({"f": [self.position]})
        self.active = ColumnDataSource({"on": [self.mode == "swipe"]})
        self.msg = ColumnDataSource({"f": []})
        self.swipe_js = F.js(F.SWIPE_JS, src=maps.source, ab=maps.ab_source, span=self.divider,
                             fig=fig, state=self.state, active=self.active, msg=self.msg)
        maps.source.js_on_change("data", self.swipe_js)
        self.divider.js_on_change("location", self.swipe_js)
        self.state.js_on_change("data", self.swipe_js)
        self.active.js_on_change("data", self.swipe_js)
        for r in (fig.x_range,):
            r.js_on_change("start", self.swipe_js)
            r.js_on_change("end", self.swipe_js)
        self.msg.on_change("data", self._dragged)
        if doc is not None:  # the first view came with the page: no change to react to
            doc.js_on_event("document_ready", self.swipe_js)
        self._show()

    def _dragged(self, attr, old, new) -> None:
        if new.get("f"):
            self.position = round(float(new["f"][0]), 4)

    @param.depends("position", watch=True)
    def _moved(self) -> None:
        if self.state.data["f"][0] != self.position:
            self.state.data = {"f": [self.position]}

    @param.depends("mode", watch=True)
    def _mode_changed(self) -> None:
        if self.mode == "blink":
            if self._timer is None and self.doc is not None:
                self._timer = pn.state.add_periodic_callback(self.tick, period=self.blink_ms)
        else:
            self.stop()
        self.phase = 0
        with self._together():
            self.active.data = {"on": [self.mode == "swipe"]}
            self._show()

    @param.depends("blink_ms", watch=True)
    def _period(self) -> None:
        if self._timer is not None:
            self._timer.period = self.blink_ms
        with self._together():
            self._show()

    def tick(self) -> None:
        """One blink: the other side."""
        self.phase = 1 - self.phase
        with self._together():
            self._show()

    def _together(self) -> AbstractContextManager:
        """Hold the document while one change is made, so that the page gets all of its
        model changes in one message: sent one by one, the page could draw between the
        old side hidden and the new one shown (a blank A/B pane for a frame)."""
        return pn.io.hold(self.doc) if self.doc is not None else nullcontext()

    def _show(self) -> None:
        """Renderers, divider, title and label for the mode and phase."""
        mode = self.mode
        show_a = mode == "csm2map" or (mode == "blink" and self.phase == 0)
        show_b = mode == self.ref_short or (mode == "blink" and self.phase == 1)
        for r in self.fig.renderers:
            if r.name == "swipe":
                r.visible = mode == "swipe"
            elif r.name == "A":
                r.visible = show_a
            elif r.name == "B":
                r.visible = show_b
        self.divider.visible = mode == "swipe"
        if mode == "swipe":
            text, label = f"A/B swipe: csm2map left | {self.ref_name} right (drag the line)", ""
        elif mode == "blink":
            label = "csm2map" if self.phase == 0 else self.ref_name
            text = f"A/B blink ({self.blink_ms} ms): now {label}"
        else:
            label = "csm2map" if mode == "csm2map" else self.ref_name
            text = f"A/B: {label}"
        self.fig.title.text = text
        self.label.text = label
        self.label.visible = bool(label)

    @property
    def blinking(self) -> bool:
        """True while the blink timer runs."""
        return self._timer is not None

    def stop(self) -> None:
        """Stop the blink timer."""
        if self._timer is not None:
            self._timer.stop()
            self._timer = None

    def __panel__(self) -> pn.viewable.Viewable:
        w, p = pn.widgets, self.param
        return pn.Column(
            w.RadioButtonGroup.from_param(p.mode, name="A/B", css_classes=["csm2map-ab"], **FULL),
            w.FloatSlider.from_param(p.position, name="Swipe (or drag the line in the pane)",
                                     step=0.01, css_classes=["csm2map-swipe"],
                                     visible=pn.bind(lambda m: m == "swipe", p.mode), **FULL),
            w.IntSlider.from_param(p.blink_ms, name="Blink period (ms)", step=50,
                                   visible=pn.bind(lambda m: m == "blink", p.mode), **FULL),
            sizing_mode="stretch_width", margin=0)
