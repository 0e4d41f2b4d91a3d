"""The csm2map viewer: csm2map vs ISIS cam2map, side by side, pixel for pixel.

:class:`Csm2MapViewer` is one browser session's viewer. It makes the page's parts (each
a ``pn.viewable.Viewer`` that owns its parameters and widgets) and connects them:

- ``settings`` (what re-projects) and ``comparison`` (tolerance, compared as) configure
  ``map_view``, which shows the view and leases the whole product;
- when the product or the view changes, the colour scales (``stretch``,
  ``diff_scale``), the ``stats``, the ``histogram`` and the ``hotspots`` follow;
- ``ab``, ``overlays``, ``raw``, ``measure``, ``tracker``, ``downloads`` and
  ``shortcuts`` each handle their own part of the page.

``layout.Page`` lays the parts out; nothing here draws or computes on its own.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
import panel as pn
import param

from . import figures as F
from .ab import ABCompare
from .data import ViewerData
from .downloads import Downloads
from .hotspot_list import HotspotList
from .jobs import Jobs
from .mapview import FIRST_FRAME, PANES, MapView
from .measure import MeasureTool
from .overlays import Overlays
from .raw_pane import RawPane
from .scales import DifferenceScale, GreyStretch
from .settings import ComparisonSettings, SettingsPanel
from .shortcuts import Shortcuts
from .statistics import Histogram, StatisticsPanel
from .stretch import Stretch, compute_stretch
from .tracker import PointerTracker
from .views import saturated

__all__ = ["Csm2MapViewer"]

log = logging.getLogger(__name__)


class Csm2MapViewer(pn.viewable.Viewer):
    """The viewer of one cube (and its ISIS cam2map product) for one session.

    ``error`` gathers what the parts refused (a setting, a typed value, a link); it
    stays on the page until the next accepted change.
    """

    error = param.String(default="", precedence=-1)
    link_error = param.String(default="", precedence=-1, doc="What a link asked that was refused")

    def __init__(self, data: ViewerData, *, dark: bool = False, **params: Any) -> None:
        super().__init__()
        self.data, self.dark = data, dark
        doc = pn.state.curdoc
        served = doc is not None and doc.session_context is not None
        self.jobs = Jobs(doc if served else None)
        self.jobs.starting = True  # the first view is computed before the page is sent
        self.settings = SettingsPanel(data, **_take(params, SettingsPanel))
        self.comparison = ComparisonSettings(data, **_take(params, ComparisonSettings))
        self.stretch = GreyStretch(self._grey_source)
        self.diff_scale = DifferenceScale(self._span_source)
        self.map_view = MapView(data, self.jobs, grey=self.stretch.mapper,
                                diff=self.diff_scale.mapper, **_take(params, MapView))
        self.raw = RawPane(data.raw, FIRST_FRAME)
        if self.raw.fig is not None:
            self.map_view.outline_sink = self.raw.set_outline
        self.overlays = Overlays(data, self.map_view, self.raw)
        mv = self.map_view
        self.ab = None
        if "A/B" in mv.figures:
            self.ab = ABCompare(mv.figures["A/B"], mv.maps, mv.ref_name, mv.ref_short,
                                doc if served else None, **_take(params, ABCompare))
        mv.wire_pan_end(self.ab.swipe_js if self.ab is not None else None)
        self.stats = StatisticsPanel(data, self.jobs)
        self.histogram = Histogram(data, self.jobs)
        self.hotspots = HotspotList(data, self.jobs, goto=mv.jump_to, formats=mv.formats)
        self.measure = MeasureTool(data.grid, mv.maps, mv.tap_msg)
        self.tracker = PointerTracker(data, mv, self.raw)
        self.downloads = Downloads(data, mv, self.stretch, self.diff_scale, self.overlays,
                                   self.ab, self.raw, lambda: self.comparison.tolerance,
                                   dark=dark)
        self.shortcuts = Shortcuts(mv.keys, self._actions())
        for fig in (*mv.figures.values(), self.raw.fig, self.histogram.fig):
            if fig is not None:
                F.style_theme(fig, dark)
        if served:
            self.shortcuts.install(doc)
            doc.js_on_event("document_ready", F.js(F.LABEL_CLICK_JS), F.js(F.BOKEH_SPEED_JS),
                            *mv.maps.follow)
        for part in (self.settings, self.comparison, mv, self.downloads):
            part.param.watch(self._errors, "error")
        self.param.watch(self._errors, "link_error")
        self.settings.param.watch(self._configure, "projector")
        self.comparison.param.watch(self._configure, ["tolerance", "compare_as"])
        mv.param.watch(self._product_changed, "product")
        mv.param.watch(self._view_changed, "result")
        mv.param.watch(lambda e: setattr(self.raw, "image_reduction", e.new), "image_reduction")
        self._page = None
        self._configure()
        self._errors()
        if served:
            pn.state.onload(self.jobs.start)
        else:
            self.jobs.start()

    # ------------------------------------------------------------------ wiring

    def _configure(self, *_events: Any) -> None:
        mv, c = self.map_view, self.comparison
        product = mv.product
        mv.configure(self.settings.projector, c.mode, c.tolerance)
        if mv.product is product:
            self._product_changed()  # the same product (or none): the tolerance changed

    def _product_changed(self, *_events: Any) -> None:
        mv, c = self.map_view, self.comparison
        product = mv.product
        building = mv.lease is not None and not mv.lease.future.done()
        self.stretch.refresh()
        self.diff_scale.refresh()
        self.stats.product_changed(product, c.tolerance, c.mode, building)
        self.histogram.product_changed(product, c.tolerance)
        self.hotspots.product_changed(product, c.tolerance)

    def _view_changed(self, *_events: Any) -> None:
        mv = self.map_view
        if self.stretch.scope == "view" or mv.product is None:
            self.stretch.refresh()
        if self.diff_scale.mode == "view" or mv.product is None:
            self.diff_scale.refresh()
        self.stats.view_changed(mv.result, mv.product)
        self.histogram.view_changed(mv.result)

    def _errors(self, *_events: Any) -> None:
        parts = (self.settings, self.comparison, self.map_view, self.downloads)
        self.error = " ".join([p.error for p in parts if p.error]
                              + ([self.link_error] if self.link_error else []))

    def _grey_source(self, mode: str, scope: str) -> Stretch | None:
        """The map panes' computed stretch: the whole product's, else the view's (the
        csm2map values, or the reference's where csm2map has none), special pixels left
        out."""
        mv, ref = self.map_view, self.data.reference
        if scope == "whole product" and mv.product is not None:
            return mv.product.stretch(mode)
        if scope == "whole product" and mv.projector is None and ref is not None:
            return compute_stretch(ref.valid_sample(), mode)
        r = mv.result
        if r is None:
            return None
        for values in (r.csm, r.ref):
            if values is None:
                continue
            ok = np.isfinite(values)
            if r.cls is not None:
                ok &= ~saturated(r.cls)
            if ok.any():
                return compute_stretch(values[ok], mode)
        return None

    def _span_source(self, mode: str) -> float | None:
        """The difference's computed half-width: the whole product's, else the view's."""
        from .product import nice_span

        mv, tol = self.map_view, self.comparison.tolerance
        if mode == "whole product" and mv.product is not None:
            return mv.product.diff_span(tol)
        r = mv.result
        if r is None or r.diff is None:
            return max(tol, 1.0)
        a = np.abs(r.diff[np.isfinite(r.diff)])
        p = float(np.percentile(a, 99.9)) if a.size else 0.0
        return max(nice_span(p), tol, 1e-3)

    def _actions(self) -> dict[str, tuple[str, Any]]:
        mv = self.map_view

        def focus(name: str):
            return lambda: setattr(mv, "focus", name if name in mv.panes() or name == "raw"
                                   and self.raw.fig is not None else "none")

        def toggle_measure() -> None:
            self.measure.active = not self.measure.active

        actions: dict[str, tuple[str, Any]] = {
            "n": ("next hotspot", self.hotspots.next),
            "p": ("previous hotspot", self.hotspots.previous),
            "m": ("measure on / off (then click points)", toggle_measure),
            "Escape": ("clear the measured points", self.measure.clear),
            "0": ("all panes; twice: the whole product", self._all_panes),
        }
        for k, name in enumerate(PANES, start=1):
            actions[str(k)] = (f"maximise the {name} pane", focus(name))
        if self.ab is not None:
            actions["b"] = ("A/B: blink / swipe", lambda: setattr(
                self.ab, "mode", "swipe" if self.ab.mode == "blink" else "blink"))
        return actions

    def _all_panes(self) -> None:
        mv = self.map_view
        if mv.focus != "none":
            mv.focus = "none"
        else:
            mv.reset()

    # ------------------------------------------------------------------ the page

    def __panel__(self) -> pn.viewable.Viewable:
        if self._page is None:
            from .layout import Page

            self._page = Page(data=self.data, settings=self.settings,
                              comparison=self.comparison, stretch=self.stretch,
                              diff_scale=self.diff_scale, overlays=self.overlays, ab=self.ab,
                              raw=self.raw, map_view=self.map_view, stats=self.stats,
                              histogram=self.histogram, hotspots=self.hotspots,
                              measure=self.measure, tracker=self.tracker,
                              downloads=self.downloads, shortcuts=self.shortcuts,
                              errors=self.param.error, dark=self.dark)
        return self._page.root

    @property
    def page(self):
        """The page (built on first use)."""
        self.__panel__()
        return self._page

    def close(self) -> None:
        """Stop the timers and the worker threads and give the product back (the
        session ended)."""
        if self.ab is not None:
            self.ab.stop()
        self.map_view.close()
        self.jobs.close()
        # what the parts still hold of the product and the last view
        for part in (self.stats, self.histogram, self.hotspots):
            part.release()


def _take(params: dict[str, Any], part: type) -> dict[str, Any]:
    """The entries of ``params`` that are parameters of ``part`` (removed from it)."""
    names = [k for k in params if k in part.param and k != "name"]
    return {k: params.pop(k) for k in names}
