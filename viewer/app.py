"""The csm2map viewer: csm2map vs ISIS cam2map, side by side, pixel for pixel.

One :class:`Csm2MapViewer` per browser session. The map panes (csm2map, reference,
difference, mask, A/B) are Bokeh figures drawing one shared image source; the page
reports the csm2map frame's rectangle and size after each pan, zoom or resize, the
server computes that view (``viewer.views``: from the whole product when it is built,
else live from the engine) off the event loop, and replaces the source's data, the
titles, colour scales and the status line in one document change. A request overtaken
by a newer one is dropped. Statistics of the view follow in a second job.
"""

from __future__ import annotations

import io
import logging
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import panel as pn
import param
from bokeh.models import ColumnDataSource
from bokeh.plotting import figure

from csm2map_core.errors import Csm2MapError

from . import figures as F
from .data import ViewerData
from .export import difference_geotiff, view_png
from .jobs import Jobs
from .layout import Page
from .panes import graticule, outline, stats_html, swipe
from .product import ProductCache
from .stretch import STRETCH_MODES, Stretch, compute_stretch, manual_stretch
from .tracking import Track, fmt, track_point
from .viewport import Lattice, full_viewport, isis_range_label, viewport_for, whole_grid
from .views import CLASS_NAMES, SAT_BIT, ViewResult, compute_view, view_stats

__all__ = ["Csm2MapViewer", "STEPS", "parse_limits"]

log = logging.getLogger(__name__)

#: Coarse-grid steps offered (pixels between exactly projected grid nodes).
STEPS = (1, 2, 4, 8, 16, 32, 64, 128)
#: The plot size assumed for the first view, before the page has told its own.
_FIRST_FRAME = (440, 306)
_FOCUS = ("none", "csm2map", "reference", "difference", "mask", "A/B", "raw")
_HIST_BINS = 41
_STATS_DELAY_S = 0.4
_BIG_VIEW_PX = 10_000_000  # statistics over more pixels take a second or more


def parse_limits(text: str) -> dict[str, tuple[float, ...]]:
    """The typed limits of a link: ``"grey:10,200 raw:0,255 diff:2.5"`` -> {"grey": (10.0,
    200.0), ...}; ValueError for anything else (the link then says it ignored them)."""
    sizes = {"grey": 2, "raw": 2, "diff": 1}
    out: dict[str, tuple[float, ...]] = {}
    for part in text.split():
        name, _, values = part.partition(":")
        try:
            numbers = tuple(float(v) for v in values.split(","))
        except ValueError:
            numbers = ()
        if sizes.get(name) != len(numbers) or not all(map(np.isfinite, numbers)):
            raise ValueError(f"limits {part!r}: use grey:LO,HI raw:LO,HI diff:SPAN")
        if len(numbers) == 2 and not numbers[0] < numbers[1]:
            raise ValueError(f"limits {part!r}: LO must be below HI")
        out[name] = numbers
    return out


def _mapper_palette(stretch: Stretch) -> list[str]:
    return list(stretch.palette)


class Csm2MapViewer(pn.viewable.Viewer):
    """The viewer of one cube (and its ISIS cam2map product) for one session."""

    # csm2map settings: a change re-projects.
    interp = param.Selector(default="bicubic", objects=["nearest", "bilinear", "bicubic"],
                            doc="Interpolation of the csm2map projection")
    step = param.Selector(default=16, objects=list(STEPS),
                          doc="Coarse-grid step (px): the sensor model is evaluated every "
                              "step pixels and interpolated between")
    dense = param.Boolean(default=False, doc="Evaluate the sensor model at every pixel")
    clip_to_footprint = param.Boolean(default=False,
                                      doc="Null the pixels outside the footprint polygon")
    shape_model = param.String(default="auto",
                               doc="auto | ellipsoid | path of an ISIS DEM cube")
    # The comparison.
    tolerance = param.Number(default=1.0, bounds=(0, None),
                             doc="|difference| (DN) up to which the mask says 'agree'")
    # Display.
    image_reduction = param.Selector(default="mean", objects=["mean", "nearest"],
                                     doc="Zoomed out, a grey pane shows each block's mean "
                                         "or its centre pixel")
    stretch_mode = param.Selector(default="percentile",
                                  objects=[*STRETCH_MODES, "manual"],
                                  doc="Grey stretch of the map panes (special pixels left out)")
    stretch_scope = param.Selector(default="whole product", objects=["whole product", "view"],
                                   doc="Stretch from the whole product or from the view")
    stretch_lo = param.Number(default=0.0, doc="Grey stretch: black (DN)")
    stretch_hi = param.Number(default=1.0, doc="Grey stretch: white (DN)")
    raw_stretch_mode = param.Selector(default="percentile", objects=[*STRETCH_MODES, "manual"],
                                      doc="Grey stretch of the raw pane (its own)")
    raw_lo = param.Number(default=0.0, doc="Raw stretch: black (DN)")
    raw_hi = param.Number(default=1.0, doc="Raw stretch: white (DN)")
    diff_scale = param.Selector(default="whole product",
                                objects=["whole product", "view", "manual"],
                                doc="Difference colour scale: from the whole product (fixed), "
                                    "the view, or typed")
    diff_span = param.Number(default=1.0, bounds=(0, None),
                             doc="Difference colour scale: ± this many DN")
    limits = param.String(default="", doc="The typed limits a link carries, e.g. "
                          "'grey:10,200 raw:0,255 diff:2.5' (manual stretches and scale only)")
    mark_saturated = param.Boolean(default=True,
                                   doc="Colour saturated pixels green in the difference pane")
    show_footprint = param.Boolean(default=True, doc="Draw the footprint polygon")
    show_graticule = param.Boolean(default=True, doc="Draw lines of latitude and longitude")
    ab_mode = param.Selector(default="swipe", objects=["swipe", "blink", "csm2map", "ISIS"],
                             doc="What the A/B pane shows")
    swipe_position = param.Number(default=0.5, bounds=(0, 1),
                                  doc="Swipe: csm2map left of it, the reference right")
    blink_ms = param.Integer(default=700, bounds=(100, 5000), doc="Blink period (ms)")
    focus = param.Selector(default="none", objects=list(_FOCUS),
                           doc="Show one pane large")
    # The view, for links (map metres of the centre; product pixels per screen pixel).
    view_x = param.Number(default=None, allow_None=True, precedence=-1)
    view_y = param.Number(default=None, allow_None=True, precedence=-1)
    view_scale = param.Number(default=None, allow_None=True, precedence=-1)

    # State (not widgets).
    result = param.ClassSelector(class_=ViewResult, allow_None=True, precedence=-1)
    track = param.ClassSelector(class_=Track, allow_None=True, precedence=-1)
    busy = param.Boolean(default=False, precedence=-1)
    status = param.String(default="", precedence=-1)
    error = param.String(default="", precedence=-1)
    blink_phase = param.Integer(default=0, precedence=-1)

    def __init__(self, data: ViewerData, **params: Any) -> None:
        self.data = data
        projector = data.projector
        if projector is not None:
            s = projector.params
            step = int(s.step)
            if step not in self.param.step.objects:
                self.param.step.objects = sorted([*self.param.step.objects, step])
            params = {"interp": s.interp, "step": step, "dense": s.dense,
                      "clip_to_footprint": s.clip_to_footprint,
                      "shape_model": str(s.shape_model), **params}
        if not data.has_footprint:
            params["show_footprint"] = False
        super().__init__(**params)
        doc = pn.state.curdoc
        served = doc is not None and doc.session_context is not None
        self._jobs = Jobs(doc if served else None,
                          on_busy=lambda busy: setattr(self, "busy", busy))
        self._seq = self._jobs.seq
        self._jobs.starting = True  # the first view is computed before the page is sent
        self.stretch = self.raw_stretch = compute_stretch(None)
        ref = data.reference
        self._ref_name = ref.name if ref is not None else "ISIS"
        self._ref_short = "ISIS" if self._ref_name == "ISIS" else "reference"
        self.param.ab_mode.objects = ["swipe", "blink", "csm2map", self._ref_short]
        if projector is not None:
            # Settings given to the constructor (a link) win over the input's.
            try:
                projector = projector.with_params(
                    interp=self.interp, step=int(self.step), dense=self.dense,
                    clip_to_footprint=self.clip_to_footprint, shape_model=self.shape_model)
            except Csm2MapError as exc:
                self.error = f"{type(exc).__name__}: {exc} — the input's settings are used."
        self._projector = projector  # the current settings
        self._good = projector  # the last settings that computed
        self._blink_cb = None
        self._reverting = False
        self._quiet = False  # set while the server writes widget values itself
        self.param.watch(self._limits_from_link, "limits")
        self._view: tuple[Any, ...] | None = None
        self._last_key: tuple | None = None
        self._client_seq = 0
        self._shown_ms: float | None = None
        self._stats: dict[str, Any] = {"whole": None, "view": None, "view_pixels": None}
        self._raw_view: tuple | None = None
        self._raw_result: tuple | None = None
        self._job = None
        self._closed = False
        self._product_span: float | None = None
        self._edges: np.ndarray | None = None
        self._page = None
        self.stats_text = ""
        self.track_text = "<i>Move the cursor over a pane.</i>"
        self._formats = {"ref": ref.dn_format if ref is not None else ".3f",
                         "raw": data.raw.dn_format if data.raw is not None else ".3f"}
        self._build_models()
        if data.grid is not None:
            vp = full_viewport(data.grid, *_FIRST_FRAME)
            self._view = (tuple(vp.bounds[0::2]), tuple(vp.bounds[1::2]), *_FIRST_FRAME)
            self._start_product()
            self.request_view(force=False)
        if data.raw is not None:
            lines, samples = data.raw.values.shape
            self.set_raw_view((0, samples), (0, lines), *_FIRST_FRAME)
        self._restretch_raw()
        if served:
            pn.state.onload(self._jobs.start)
        else:
            self._jobs.start()

    # ------------------------------------------------------------------ models

    def _build_models(self) -> None:
        """The Bokeh figures, sources and the JavaScript that reports back."""
        data = self.data
        grid = data.grid
        if grid is not None:
            xmin, xmax, ymin, ymax = grid.bounds
            bounds = (xmin, ymin, xmax, ymax)
            shape = (grid.samples, grid.lines)
            origin = (grid.ulx, grid.uly)
            res = grid.resolution
        else:
            bounds, shape, origin, res = (0.0, 0.0, 1.0, 1.0), (1, 1), (0.0, 1.0), 1.0
        self.maps = m = F.MapFigures(bounds, origin, res, shape, CLASS_NAMES)
        self.grey = F.grey_mapper()
        self.diff_map = F.diff_mapper()
        self.cls_map = F.class_mapper()
        self.sat_map = F.saturation_mapper()
        ref = self._ref_name
        tips = self._tooltips(1)
        self.figures: dict[str, Any] = {}
        self.figures["csm2map"] = F.make_map_figure(
            m, "csm2map", "csm2map", [{"field": "csm", "mapper": self.grey}],
            (self.grey, "DN", {}), tips, graticule_labels=True)
        if data.reference is not None:
            self.figures["reference"] = F.make_map_figure(
                m, "reference", ref, [{"field": "ref", "mapper": self.grey}],
                (self.grey, "DN", {}), tips)
            self.figures["difference"] = F.make_map_figure(
                m, "difference", f"csm2map − {ref} (DN)",
                [{"field": "diff", "mapper": self.diff_map},
                 {"field": "cls", "mapper": self.sat_map, "alpha": 0.6,
                  "name": "saturated"}],
                F.diff_colorbar(self.diff_map), tips)
            self.figures["mask"] = F.make_map_figure(
                m, "mask", "Mask", [{"field": "cls", "mapper": self.cls_map}],
                F.class_colorbar(CLASS_NAMES), tips)
            self.figures["A/B"] = F.make_map_figure(
                m, "ab", f"A/B: csm2map | {ref}",
                [{"field": "ab", "mapper": self.grey, "name": "swipe"},
                 {"field": "csm", "mapper": self.grey, "name": "A"},
                 {"field": "ref", "mapper": self.grey, "name": "B"}],
                (self.grey, "DN", {}), tips)
            self.saturated_legend = F.legend_label(
                f"green: saturated on a side (compared at its saturation DN, e.g. "
                f"{ref} Hrs as 255)")
            self.figures["difference"].add_layout(self.saturated_legend)
            self.blink_label = F.blink_label()
            self.figures["A/B"].add_layout(self.blink_label)
            self._ab_visibility()
        csm_fig = self.figures["csm2map"]
        self.view_msg = ColumnDataSource({k: [] for k in
                                          ("x0", "x1", "y0", "y1", "w", "h", "seq")})
        self.pointer_msg = ColumnDataSource({"x": [], "y": [], "pane": []})
        self.probe_msg = ColumnDataSource({"seq": [], "ms": []})
        self.nav = ColumnDataSource({"cx": [], "cy": [], "m": [], "n": []})
        equal = F.js(F.EQUAL_SCALE_JS, fig=csm_fig, nav=self.nav)
        csm_fig.js_on_change("inner_width", equal)
        csm_fig.js_on_change("inner_height", equal)
        csm_fig.js_on_event("reset", equal)
        self.nav.js_on_change("data", equal)
        report = F.js(F.VIEW_JS, fig=csm_fig, msg=self.view_msg)
        for r in (m.x_range, m.y_range):
            r.js_on_change("start", report)
            r.js_on_change("end", report)
        csm_fig.js_on_change("inner_width", report)
        csm_fig.js_on_change("inner_height", report)
        m.source.js_on_change("data", F.js(F.SHOWN_JS, probe=self.probe_msg))
        pan_start, pan_end = F.js(F.PAN_START_JS), F.js(F.PAN_END_JS, report=report, fig=csm_fig)
        for name, fig in self.figures.items():
            fig.js_on_event("mousemove", F.js(F.POINTER_JS, msg=self.pointer_msg, pane=name))
            fig.js_on_event("panstart", pan_start)
            fig.js_on_event("panend", pan_end)
        self.view_msg.on_change("data", self._on_view_msg)
        self.pointer_msg.on_change("data", self._on_pointer_msg)
        self.probe_msg.on_change("data", self._on_probe_msg)
        if grid is not None:
            xs, ys, labels = graticule(grid)
            self._graticule = ({"xs": xs, "ys": ys},
                               {"x": [a for a, _, _ in labels], "y": [b for _, b, _ in labels],
                                "text": [t for _, _, t in labels]})
            if data.has_footprint:
                from .geometry import geometry_rings

                rings = geometry_rings(data.footprint)
                self._footprint = {"xs": [r[:, 0] for r in rings], "ys": [r[:, 1] for r in rings]}
            else:
                self._footprint = {"xs": [], "ys": []}

        self.raw_source = ColumnDataSource({"raw": [np.full((1, 1), np.nan, np.float32)],
                                            "x": [0], "y": [0], "dw": [1], "dh": [1]})
        self.raw_cursor = ColumnDataSource({"x": [], "y": []})
        self.raw_outline = ColumnDataSource({"xs": [], "ys": []})
        self.raw_footprint = ColumnDataSource({"xs": [], "ys": []})
        self.raw_grey = F.grey_mapper()
        self.raw_fig = self.raw_hover = None
        if data.raw is not None:
            self.raw_fig, self.raw_hover, self._raw_fx, self._raw_fy = F.make_raw_figure(
                data.raw.values.shape, self.raw_source, self.raw_grey,
                {"footprint": self.raw_footprint, "outline": self.raw_outline,
                 "cursor": self.raw_cursor})
            self.raw_msg = ColumnDataSource({k: [] for k in ("x0", "x1", "y0", "y1", "w", "h")})
            report = F.js(F.RAW_VIEW_JS, fig=self.raw_fig, msg=self.raw_msg)
            for r in (self.raw_fig.x_range, self.raw_fig.y_range):
                r.js_on_change("start", report)
                r.js_on_change("end", report)
            self.raw_fig.js_on_change("inner_width", report)
            self.raw_fig.js_on_change("inner_height", report)
            self.raw_fig.js_on_event("mousemove", F.js(F.POINTER_JS, msg=self.pointer_msg,
                                                       pane="raw"))
            self.raw_msg.on_change("data", self._on_raw_msg)
            if data.image_footprint:
                self.raw_footprint.data = {"xs": [p[:, 0] for p in data.image_footprint],
                                           "ys": [p[:, 1] for p in data.image_footprint]}
        if grid is not None:
            self._overlays()
        self._hist_source = ColumnDataSource({"left": [], "right": [], "whole": [],
                                              "view": []})
        self.hist_fig = self._histogram_figure()
        self.hot_source = ColumnDataSource({k: [] for k in
                                            ("kind", "sample", "line", "csm", "isis", "d",
                                             "row", "col")})
        self.hot_source.selected.on_change("indices", self._on_hotspot)
        self._messages_in_panes()

    def _tooltips(self, stride: int) -> list[tuple[str, str]]:
        """The hover's rows (the same in every map pane): the ISIS pixel or block, and
        every pane's value there."""
        ref_fmt = "{0}" if self._formats["ref"] == ".0f" and stride == 1 else "{0.000}"
        tips = [("ISIS sample", "$x{custom}"), ("ISIS line", "$y{custom}"),
                ("csm2map", "@csm{0.000}")]
        if self.data.reference is not None:
            tips += [(self._ref_name, f"@ref{ref_fmt}"), ("d", "@diff{+0.000}"),
                     ("class", "@cls{custom}")]
        return tips

    def _histogram_figure(self):
        f = figure(height=200, sizing_mode="stretch_width", y_axis_type="log",
                   title="Differences (count per bin; the end bins hold the rest)",
                   toolbar_location=None, min_border_left=50, name="csm2map-histogram")
        f.quad(left="left", right="right", bottom=0.5, top="whole", source=self._hist_source,
               fill_color="#bbbbbb", line_color="#888888", legend_label="whole product")
        f.step(x="left", y="view", source=self._hist_source, mode="after",
               line_color="#d7301f", line_width=2, legend_label="view")
        f.legend.label_text_font_size = "10px"
        f.legend.location = "top_left"
        f.xaxis.axis_label = "d = csm2map − reference (DN)"
        f.title.text_font_size = "11px"
        return f

    def _overlays(self) -> None:
        m = self.maps
        m.graticule.data = self._graticule[0] if self.show_graticule else {"xs": [], "ys": []}
        m.graticule_labels.data = (self._graticule[1] if self.show_graticule
                                   else {"x": [], "y": [], "text": []})
        m.footprint.data = self._footprint if self.show_footprint else {"xs": [], "ys": []}
        if self.data.image_footprint and self.raw_fig is not None:
            pieces = self.data.image_footprint if self.show_footprint else []
            self.raw_footprint.data = {"xs": [p[:, 0] for p in pieces],
                                       "ys": [p[:, 1] for p in pieces]}

    def _messages_in_panes(self) -> None:
        """Panes that cannot show anything say why, in the pane."""
        from bokeh.models import Label

        if self.data.projector is None:
            reason = "No csm2map projection (see the message above)"
            for name in ("csm2map", "difference", "mask", "A/B"):
                if name in self.figures:
                    self.figures[name].add_layout(Label(
                        x=10, y=40, x_units="screen", y_units="screen", text=reason,
                        text_font_size="12px", text_color="#555555", name="message"))

    # ------------------------------------------------------------------ scheduling

    def _doc(self):
        """The served session's document (None in a script, a test or a notebook)."""
        return self._jobs.doc

    def _schedule(self, slot: str, work: Callable[[], Any],
                  apply: Callable[[Any, int], None], delay: float = 0.0) -> None:
        self._jobs.schedule(slot, work, apply, delay)

    @property
    def dropped(self) -> int:
        """Stale view requests dropped (for tests and the status line)."""
        return self._jobs.dropped

    # ------------------------------------------------------------------ product

    def _start_product(self) -> None:
        """Ask for the whole product of the current settings (built once per input and
        settings, shared by sessions); when it lands, the view is recomputed from it."""
        if self._projector is None:
            self._job = None
            return
        job = self.data.product_job(self._projector)
        self._job = job
        self._product_span = None
        if job is None or job.future.done():
            self._product_arrived(job)
            return
        landed = self._jobs.poster(self._product_arrived)
        job.future.add_done_callback(lambda _future: landed(job))  # the builder's thread

    def _product_arrived(self, job) -> None:
        if job is not self._job or self._closed:
            return  # settings changed meanwhile, or the session ended (a warm-up's)
        if job is not None and job.future.done() and job.future.exception() is not None:
            self.error = f"The whole product failed: {job.future.exception()}"
            return
        if job is not None and self._view is not None:
            self.request_view(force=True)
        self._restretch()
        self._start_qa()

    def _start_qa(self) -> None:
        """The whole product's QA (scale, histogram, hotspots; then its statistics),
        off the event loop: on a large product each takes seconds."""
        product = self.product
        if product is None or self.data.reference is None:
            return
        tolerance = self.tolerance

        def qa() -> dict[str, Any]:
            span = product.diff_span(tolerance)
            edges = self._hist_edges(span, tolerance)
            return {"span": span, "edges": edges, "counts": product.histogram(edges),
                    "hotspots": product.hotspots(self.data.reference), "product": product}

        def stats() -> dict[str, Any]:
            return {"stats": view_stats(self.data, product, whole_grid(self.data.grid),
                                        tolerance), "product": product}

        self._schedule("qa", qa, self._qa_apply)
        self._schedule("whole", stats, self._whole_apply)

    @property
    def product(self) -> ProductCache | None:
        """The whole product of the current settings, when it is built."""
        return self._job.ready() if self._job is not None else None

    def _qa_apply(self, out: Any, req: int) -> None:
        if isinstance(out, Exception):
            log.warning("whole-product QA failed: %s", out)
            return
        if out["product"] is not self.product:
            return
        self._product_span = out["span"]
        self._edges = out["edges"]
        self._whole_counts = out["counts"]
        self._hotspots(out["hotspots"])
        self._rescale()
        self._update_histogram()

    def _whole_apply(self, out: Any, req: int) -> None:
        if isinstance(out, Exception):
            log.warning("whole-product statistics failed: %s", out)
            return
        if out["product"] is not self.product:
            return
        self._stats["whole"] = out["stats"]
        self._update_stats_pane()

    @staticmethod
    def _hist_edges(span: float, tolerance: float) -> np.ndarray:
        r = max(4.0 * span, tolerance, 1e-3)
        return np.linspace(-r, r, _HIST_BINS + 1)

    # ------------------------------------------------------------------ views

    def set_view(self, x_range: tuple[float, float], y_range: tuple[float, float],
                 width: int, height: int, seq: int = 0) -> None:
        """The csm2map frame shows this rectangle on this many screen pixels (what the
        page reports; tests call it directly)."""
        self._view = (tuple(x_range), tuple(y_range), int(width), int(height))
        self._client_seq = seq
        self.request_view(force=False)

    def _on_view_msg(self, attr, old, new) -> None:
        if not new.get("w"):
            return
        self.set_view((new["x0"][0], new["x1"][0]), (new["y0"][0], new["y1"][0]),
                      new["w"][0], new["h"][0], int(new["seq"][0]))

    def request_view(self, force: bool = True) -> None:
        """Compute the current view with the current settings (``force=False``: only
        when it would show other pixels than the latest request)."""
        grid = self.data.grid
        if self._view is None or grid is None:
            return
        vp = viewport_for(grid, *self._view)
        if vp is None:
            self.status = "The view is outside the product grid."
            return
        projector, product = self._projector, self.product
        key = (vp.key(), projector.params if projector else None, self.tolerance,
               self.image_reduction, product is not None)
        if not force and key == self._last_key:
            return
        self._last_key = key
        seq = self._client_seq
        tolerance, reduction = self.tolerance, self.image_reduction

        def work() -> tuple[ViewResult, int, Any]:
            r = compute_view(self.data, projector, product, vp, tolerance, reduction)
            pieces = []
            if projector is not None and self.raw_fig is not None:
                pieces = outline(r.bounds, projector.map_to_image)
            return r, seq, pieces

        self._schedule("view", work, self._apply_view)

    def _apply_view(self, out: Any, req: int) -> None:
        if isinstance(out, Exception):
            self._failed(out)
            return
        t0 = time.perf_counter()
        result, seq, pieces = out
        result.request = req
        self._good = self._projector
        self.result = result
        self._push(result, seq)
        self.raw_outline.data = {"xs": [p[:, 0] for p in pieces],
                                 "ys": [p[:, 1] for p in pieces]}
        self.error = ""
        if self.stretch_scope == "view" or self.product is None:
            self._restretch()
        if self.diff_scale == "view" or self.product is None:
            self._rescale()
        self._remember_view(result)
        push_ms = (time.perf_counter() - t0) * 1e3
        self._status(result, push_ms)
        if self.data.reference is not None:
            product = self.product
            # Statistics of a large view take seconds: only for a view that stays.
            big = result.viewport.pixels > _BIG_VIEW_PX
            self._schedule("stats", lambda: self._stats_work(product, result),
                           self._apply_stats, delay=_STATS_DELAY_S * (3 if big else 1))

    def _stats_work(self, product: ProductCache | None, result: ViewResult) -> tuple:
        """The view's statistics and histogram counts (off the event loop)."""
        stats = view_stats(self.data, product, result.viewport, result.tolerance, result.live)
        counts = None
        if product is not None and stats is not None and self._histogram_shown():
            edges = self._hist_edges(product.diff_span(result.tolerance), result.tolerance)
            counts = product.histogram(edges, result.viewport.block_index)
        return stats, result, counts

    def _push(self, r: ViewResult, seq: int) -> None:
        """The view into the shared source, and every pane's title and hover."""
        ab = None
        if self.ab_mode == "swipe" and r.csm is not None and r.ref is not None:
            ab = swipe(r.csm, r.ref, self.swipe_position)
        self.maps.source.data = F.image_data({"csm": r.csm, "ref": r.ref, "diff": r.diff,
                                              "cls": r.cls, "ab": ab}, r.viewport, seq)
        stride = r.viewport.stride
        for fmt_ in (self.maps.fx, self.maps.fy):
            if fmt_.args["k"] != stride:
                fmt_.args = {**fmt_.args, "k": stride}
        tips = self._tooltips(stride)
        for hover in self.maps.hovers.values():
            if hover.tooltips != tips:
                hover.tooltips = tips
        self._titles(r)

    def _titles(self, r: ViewResult) -> None:
        f = self.figures
        ref = self._ref_name
        image = r.describe("image")
        f["csm2map"].title.text = f"csm2map · {image}"
        if "reference" in f:
            f["reference"].title.text = f"{ref} · {image}"
            f["difference"].title.text = f"csm2map − {ref} (DN) · {r.describe('difference')}"
            f["mask"].title.text = (f"Mask (tolerance {r.tolerance:g} DN) · "
                                    f"{r.describe('mask')}")
            self._ab_title()

    def _ab_title(self) -> None:
        if "A/B" not in self.figures:
            return
        mode, ref = self.ab_mode, self._ref_name
        if mode == "swipe":
            text = f"A/B swipe: csm2map left | {ref} right"
            label = ""
        elif mode == "blink":
            now = "csm2map" if self.blink_phase == 0 else ref
            text = f"A/B blink ({self.blink_ms} ms): now {now}"
            label = now
        else:
            label = "csm2map" if mode == "csm2map" else ref
            text = f"A/B: {label}"
        self.figures["A/B"].title.text = text
        self.blink_label.text = label
        self.blink_label.visible = bool(label)

    def _ab_visibility(self) -> None:
        fig = self.figures.get("A/B")
        if fig is None:
            return
        show_a = self.ab_mode == "csm2map" or (self.ab_mode == "blink" and self.blink_phase == 0)
        show_b = self.ab_mode == self._ref_short or (self.ab_mode == "blink"
                                                     and self.blink_phase == 1)
        for r in fig.renderers:
            if r.name == "swipe":
                r.visible = self.ab_mode == "swipe"
            elif r.name == "A":
                r.visible = show_a
            elif r.name == "B":
                r.visible = show_b

    def _remember_view(self, r: ViewResult) -> None:
        """The view's centre and scale into the parameters a link carries."""
        if self._view is None or self.data.grid is None:
            return
        (x0, x1), (y0, y1), w, h = self._view
        res = self.data.grid.resolution
        scale = max(abs(x1 - x0) / w, abs(y1 - y0) / h) / res
        self._quiet = True
        try:
            self.param.update(view_x=round((x0 + x1) / 2, 3), view_y=round((y0 + y1) / 2, 3),
                              view_scale=float(f"{scale:.6g}"))
        finally:
            self._quiet = False

    def _status(self, r: ViewResult, push_ms: float = 0.0) -> None:
        vp = r.viewport
        s = vp.stride
        if r.reduction == "pixels":
            what = "1:1, every product pixel"
        elif r.reduction == "preview":
            what = (f"PREVIEW: one projected point per {s}×{s} product px, disagreements "
                    "may be hidden until the exact overview is ready")
        else:
            red = "mean" if r.image_reduction == "mean" else "centre pixel"
            what = (f"{s}×{s} product px per screen px: images {red}, difference largest "
                    f"|d|, mask most severe class")
        src = "" if r.source == "product" else " · live window (the product's own pixels " \
                                               "once it is built)"
        parts = [f"view #{r.request}", what + src,
                 f"server {r.elapsed_ms + push_ms:.0f} ms (compute {r.elapsed_ms:.0f})"]
        if self._shown_ms is not None:
            parts.append(f"on screen {self._shown_ms:.0f} ms after your pan/zoom")
        job = self._job
        if job is not None and not job.future.done():
            eta = job.eta_s()
            parts.append(f"exact overview: building {100 * job.progress:.0f} %"
                         + ("" if eta is None else f", about {eta:.0f} s left"))
        elif job is None and self._projector is not None and not self.data.holds_products:
            parts.append("product too large for exact overviews: zoom in to see every pixel")
        if self.dropped:
            parts.append(f"{self.dropped} stale requests dropped")
        self.status = " · ".join(parts)

    def _on_probe_msg(self, attr, old, new) -> None:
        if not new.get("ms"):
            return
        self._shown_ms = float(new["ms"][0])
        if self.result is not None:
            self._status(self.result)

    def _apply_stats(self, out: Any, req: int) -> None:
        if isinstance(out, Exception):
            log.warning("view statistics failed: %s", out)
            return
        stats, result, counts = out
        if result is not self.result:
            return
        self._stats["view"] = stats
        self._stats["view_pixels"] = result.viewport.pixels if stats is not None else None
        self._stats["view_counts"] = counts
        self._update_stats_pane()
        self._update_histogram()

    def _update_stats_pane(self) -> None:
        if self.data.reference is None:
            self.stats_text = "<i>Statistics need a reference product (--isis).</i>"
        else:
            r = self.result
            note = ""
            if r is not None and not r.exact:
                note = "after the exact overview"
            elif self._stats["view"] is None:
                note = "computing…"
            self.stats_text = stats_html(self._stats["whole"], self._stats["view"],
                                         self._ref_name, self.tolerance,
                                         self._stats["view_pixels"], note)
        if self._page is not None:
            self._page.stats.object = self.stats_text

    def _update_histogram(self) -> None:
        edges = self._edges
        if edges is None:
            return
        whole = np.asarray(self._whole_counts, float)
        view = self._stats.get("view_counts")
        view = np.full(whole.shape, np.nan) if view is None else np.asarray(view, float)
        self._hist_source.data = {"left": edges[:-1], "right": edges[1:],
                                  "whole": np.where(whole > 0, whole, np.nan),
                                  "view": np.where(view > 0, view, np.nan)}

    def _failed(self, exc: Exception) -> None:
        """A computation failed: say so, and go back to the last settings that worked."""
        log.warning("view failed: %s", exc)
        self.error = f"{type(exc).__name__}: {exc}"
        if self._good is not None and self._projector is not self._good:
            self._projector = self._good
            self._revert_widgets(self._good.params)
            self.error += " — back to the previous settings."
            self._start_product()
            self.request_view()

    def _revert_widgets(self, s: Any) -> None:
        self._reverting = True
        try:
            self.param.update(interp=s.interp, step=int(s.step), dense=s.dense,
                              clip_to_footprint=s.clip_to_footprint,
                              shape_model=str(s.shape_model))
        finally:
            self._reverting = False

    # ------------------------------------------------------------------ settings

    @param.depends("interp", "step", "dense", "clip_to_footprint", "shape_model", watch=True)
    def _settings_changed(self) -> None:
        if self._reverting or self.data.projector is None:
            return
        try:
            self._projector = self.data.projector.with_params(
                interp=self.interp, step=int(self.step), dense=self.dense,
                clip_to_footprint=self.clip_to_footprint, shape_model=self.shape_model)
        except Csm2MapError as exc:
            log.warning("settings rejected: %s", exc)
            self.error = f"{type(exc).__name__}: {exc} — back to the previous settings."
            if self._projector is not None:
                self._revert_widgets(self._projector.params)
            return
        self._stats.update(whole=None, view=None)
        self._start_product()
        self.request_view()

    @param.depends("tolerance", watch=True)
    def _tolerance_changed(self) -> None:
        self._stats.update(whole=None, view=None)
        self._update_stats_pane()
        self.request_view()
        self._start_qa()

    @param.depends("image_reduction", watch=True)
    def _reduction_changed(self) -> None:
        self.request_view()

    def set_tolerance(self, value: Any) -> bool:
        """Take a tolerance typed by the user: a number of DN >= 0, else an error that
        says so (the tolerance stays). Returns True when taken."""
        try:
            v = float(value)
        except (TypeError, ValueError):
            v = float("nan")
        if not (math.isfinite(v) and v >= 0):
            self.error = (f"Tolerance {value} DN ignored: it must be a number ≥ 0 DN "
                          f"(kept {self.tolerance:g} DN).")
            return False
        self.error = ""
        self.tolerance = v
        return True

    # ------------------------------------------------------------------ stretches

    def _stretch_values(self) -> np.ndarray | None:
        """The values the map stretch is computed from (special pixels left out)."""
        r = self.result
        if self.stretch_scope == "whole product":
            if self.data.reference is not None and self._projector is None:
                return self.data.reference.valid_sample()
        if r is None:
            return None
        values = r.csm if r.csm is not None else r.ref
        if values is None:
            return None
        ok = np.isfinite(values)
        if r.cls is not None:
            ok &= (r.cls & SAT_BIT) == 0
        return values[ok]

    @param.depends("stretch_mode", "stretch_scope", watch=True)
    def _restretch(self) -> None:
        product = self.product
        if self.stretch_mode == "manual":
            s = manual_stretch(self.stretch_lo, self.stretch_hi)
        elif self.stretch_scope == "whole product" and product is not None:
            s = product.stretch(self.stretch_mode)
        else:
            s = compute_stretch(self._stretch_values(), self.stretch_mode)
        self._apply_stretch(self.grey, s, "stretch_lo", "stretch_hi")
        self.stretch = s
        self._write_limits()

    @param.depends("stretch_lo", "stretch_hi", watch=True)
    def _stretch_typed(self) -> None:
        self._limits_typed("stretch_mode", self._restretch)

    def _limits_typed(self, mode: str, restretch: Callable[[], None]) -> None:
        """Limits typed by the user: a manual stretch (unless the server wrote them)."""
        if self._quiet:
            return
        if getattr(self, mode) != "manual":
            setattr(self, mode, "manual")  # the mode's watcher applies it
        else:
            restretch()

    @param.depends("raw_stretch_mode", watch=True)
    def _restretch_raw(self) -> None:
        raw = self.data.raw
        if raw is None:
            return
        if self.raw_stretch_mode == "manual":
            s = manual_stretch(self.raw_lo, self.raw_hi)
        else:
            s = raw.stretch(self.raw_stretch_mode)
        self._apply_stretch(self.raw_grey, s, "raw_lo", "raw_hi")
        self.raw_stretch = s
        self._write_limits()

    @param.depends("raw_lo", "raw_hi", watch=True)
    def _raw_typed(self) -> None:
        self._limits_typed("raw_stretch_mode", self._restretch_raw)

    def _apply_stretch(self, mapper, s: Stretch, lo: str, hi: str) -> None:
        mapper.update(low=s.lo, high=s.hi, palette=_mapper_palette(s))
        self._quiet = True
        try:
            self.param.update(**{lo: float(f"{s.lo:.6g}"), hi: float(f"{s.hi:.6g}")})
        finally:
            self._quiet = False

    @param.depends("diff_scale", watch=True)
    def _rescale(self) -> None:
        if self.diff_scale == "manual":
            span = self.diff_span
        elif self.diff_scale == "whole product" and self._product_span is not None:
            span = self._product_span
        else:
            span = self._view_span()
        self._quiet = True
        try:
            self.diff_span = float(span)
        finally:
            self._quiet = False
        self.diff_map.update(low=-span, high=span)
        self._write_limits()

    def _view_span(self) -> float:
        from .product import nice_span

        r = self.result
        if r is None or r.diff is None:
            return max(self.tolerance, 1.0)
        a = np.abs(r.diff[np.isfinite(r.diff)])
        p = float(np.percentile(a, 99.9)) if a.size else 0.0
        return max(nice_span(p), self.tolerance, 1e-3)

    @param.depends("diff_span", watch=True)
    def _span_typed(self) -> None:
        if self._quiet:
            return
        self._quiet = True
        try:
            self.diff_scale = "manual"
        finally:
            self._quiet = False
        span = max(self.diff_span, 1e-6)
        self.diff_map.update(low=-span, high=span)
        self._write_limits()

    def _write_limits(self) -> None:
        """Keep ``limits`` (the link's) to the typed limits now in force."""
        parts = []
        if self.stretch_mode == "manual":
            parts.append(f"grey:{self.stretch_lo:.6g},{self.stretch_hi:.6g}")
        if self.raw_stretch_mode == "manual":
            parts.append(f"raw:{self.raw_lo:.6g},{self.raw_hi:.6g}")
        if self.diff_scale == "manual":
            parts.append(f"diff:{self.diff_span:.6g}")
        quiet, self._quiet = self._quiet, True
        try:
            self.limits = " ".join(parts)
        finally:
            self._quiet = quiet

    def _limits_from_link(self, event: Any) -> None:
        # The event's value: other watchers of the same link may have rewritten
        # ``limits`` from the defaults before this one runs.
        if self._quiet:
            return
        typed = parse_limits(event.new)
        if "grey" in typed:
            lo, hi = typed["grey"]
            self.param.update(stretch_mode="manual", stretch_lo=lo, stretch_hi=hi)
        if "raw" in typed:
            lo, hi = typed["raw"]
            self.param.update(raw_stretch_mode="manual", raw_lo=lo, raw_hi=hi)
        if "diff" in typed:
            self.diff_span = typed["diff"][0]

    # ------------------------------------------------------------------ A/B, overlays

    @param.depends("ab_mode", watch=True)
    def _ab_mode_changed(self) -> None:
        if self.ab_mode == "blink":
            if self._blink_cb is None and self._doc() is not None:
                self._blink_cb = pn.state.add_periodic_callback(self._blink_tick,
                                                                period=self.blink_ms)
        elif self._blink_cb is not None:
            self._blink_cb.stop()
            self._blink_cb = None
        self.blink_phase = 0
        self._ab_visibility()
        self._ab_title()
        if self.ab_mode == "swipe" and self.result is not None:
            self._push_swipe()

    @param.depends("blink_ms", watch=True)
    def _blink_period(self) -> None:
        if self._blink_cb is not None:
            self._blink_cb.period = self.blink_ms
        self._ab_title()

    def _blink_tick(self) -> None:
        self.blink_phase = 1 - self.blink_phase
        self._ab_visibility()
        self._ab_title()

    @param.depends("swipe_position", watch=True)
    def _push_swipe(self) -> None:
        r = self.result
        if r is None or r.csm is None or r.ref is None or self.ab_mode != "swipe":
            return
        self.maps.source.data["ab"] = [F.flip(swipe(r.csm, r.ref, self.swipe_position))]

    @param.depends("show_footprint", "show_graticule", watch=True)
    def _overlays_changed(self) -> None:
        if self.data.grid is not None:
            self._overlays()

    @param.depends("mark_saturated", watch=True)
    def _mark_saturated(self) -> None:
        fig = self.figures.get("difference")
        if fig is not None:
            for r in fig.renderers:
                if r.name == "saturated":
                    r.visible = self.mark_saturated
            self.saturated_legend.visible = self.mark_saturated

    # ------------------------------------------------------------------ raw pane

    def set_raw_view(self, x_range, y_range, width: int, height: int) -> None:
        """The raw frame shows this rectangle (CSM sample, line) on this many pixels."""
        raw = self.data.raw
        if raw is None:
            return
        lat = Lattice.of_image(raw.values.shape)
        vp = viewport_for(lat, x_range, y_range, width, height)
        if vp is None or (self._raw_result is not None and self._raw_result[0] == vp):
            return
        if self.image_reduction == "nearest" and vp.stride > 1:
            values = raw.values[vp.centre_index()]
        else:
            values = raw.levels[vp.level][vp.level_index]
        self._raw_result = (vp, values)
        self.raw_source.data = F.image_data({"raw": values}, vp, down=True)
        self._raw_fx.args = {**self._raw_fx.args, "k": vp.stride}
        self._raw_fy.args = {**self._raw_fy.args, "k": vp.stride}
        fmt_raw = "{0}" if self._formats["raw"] == ".0f" and vp.stride == 1 else "{0.000}"
        label = "raw DN" if vp.stride == 1 else f"raw DN ({self._raw_reduction(vp)})"
        self.raw_hover.tooltips = [("ISIS sample", "$x{custom}"), ("ISIS line", "$y{custom}"),
                                   (label, f"@raw{fmt_raw}")]
        self.raw_fig.title.text = ("Raw cube (image space) · "
                                   + ("every pixel" if vp.stride == 1
                                      else self._raw_reduction(vp)))

    def _raw_reduction(self, vp) -> str:
        s = vp.stride
        return f"centre pixel of {s}×{s}" if self.image_reduction == "nearest" \
            else f"mean of {s}×{s}"

    def _on_raw_msg(self, attr, old, new) -> None:
        if new.get("w"):
            self.set_raw_view((new["x0"][0], new["x1"][0]), (new["y0"][0], new["y1"][0]),
                              new["w"][0], new["h"][0])

    def raw_shown(self, line: float, sample: float) -> dict[str, str]:
        """What the raw pane shows at CSM (line, sample): its block and value."""
        if self._raw_result is None:
            return {}
        vp, values = self._raw_result
        i = math.floor((line - vp.row0) / vp.stride)
        j = math.floor((sample - vp.col0) / vp.stride)
        if not (0 <= i < vp.lines and 0 <= j < vp.samples):
            return {}
        s = vp.stride
        spec = self._formats["raw"] if s == 1 else ".3f"
        return {"raw block":
                f"{isis_range_label(vp.col0 + j * s, s, vp.lattice.samples)}, "
                f"{isis_range_label(vp.row0 + i * s, s, vp.lattice.lines)}",
                "raw DN": fmt(float(values[i, j]), spec)}

    # ------------------------------------------------------------------ tracking

    def pointer(self, x: float, y: float, pane: str = "csm2map") -> Track | None:
        """Track the pointer at (x, y) of ``pane`` (map metres; for "raw", CSM sample
        and line): the tracking table, the raw cursor and the map cursor."""
        grid = self.data.grid
        if grid is None:
            return None
        raw_point = None
        if pane == "raw":
            if self._projector is None:
                return None
            raw_point = (float(y), float(x))
            mx, my = self._projector.image_to_map(np.array([raw_point[0]]),
                                                  np.array([raw_point[1]]))
            x, y = float(np.ravel(mx)[0]), float(np.ravel(my)[0])
            if not (math.isfinite(x) and math.isfinite(y)):
                return None
        formats = {**self._formats,
                   "ref_shown": self._formats["ref"] if self.result is not None
                   and self.result.viewport.stride == 1 else ".3f"}
        t = track_point(x, y, data=self.data, projector=self._projector,
                        product=self.product, result=self.result, tolerance=self.tolerance,
                        formats=formats, class_names=CLASS_NAMES, raw_point=raw_point)
        if t.sample is not None:
            t.shown.update(self.raw_shown(t.line, t.sample))
        self.track = t
        self.track_text = t.html(self._ref_name)
        if self._page is not None:
            self._page.track.object = self.track_text
        self.raw_cursor.data = ({"x": [t.sample], "y": [t.line]} if t.sample is not None
                                else {"x": [], "y": []})
        if pane == "raw":  # over a map pane the linked crosshair already marks the point
            self.maps.cursor.data = {"x": [x], "y": [y]}
        return t

    def _on_pointer_msg(self, attr, old, new) -> None:
        if new.get("x"):
            try:
                self.pointer(float(new["x"][0]), float(new["y"][0]), str(new["pane"][0]))
            except Exception as exc:  # noqa: BLE001 - tracking must not break the page
                log.debug("tracking failed: %s", exc)

    # ------------------------------------------------------------------ QA tools

    def _hotspots(self, spots) -> None:
        def num(v):
            return np.nan if v is None else v

        self._hot_list = spots
        self.hot_source.data = {
            "kind": [h.kind for h in spots], "sample": [h.col + 1 for h in spots],
            "line": [h.row + 1 for h in spots], "csm": [num(h.csm) for h in spots],
            "isis": [num(h.isis) if h.isis_class in ("Valid", "") else
                     f"{fmt(h.isis, '.0f')} ({h.isis_class})" for h in spots],
            "d": [num(h.difference) for h in spots],
            "row": [h.row for h in spots], "col": [h.col for h in spots]}

    def _on_hotspot(self, attr, old, new) -> None:
        if new:
            row = self.hot_source.data["row"][new[0]]
            col = self.hot_source.data["col"][new[0]]
            self.jump_to(int(row), int(col))

    def jump_to(self, row: int, col: int, screen_px_per_pixel: float = 8.0) -> None:
        """Centre the map panes on product pixel (row, col), zoomed so that one product
        pixel spans ``screen_px_per_pixel`` screen pixels; the cursor marks it."""
        g = self.data.grid
        cx = g.ulx + (col + 0.5) * g.resolution
        cy = g.uly - (row + 0.5) * g.resolution
        self.navigate(cx, cy, g.resolution / screen_px_per_pixel)
        self.maps.cursor.data = {"x": [cx], "y": [cy]}

    def navigate(self, cx: float, cy: float, metres_per_screen_px: float) -> None:
        """Show the map panes centred on (cx, cy) at this scale (the page fits its frame;
        without a page the view is computed for the last known frame size)."""
        n = (self.nav.data["n"][0] + 1) if self.nav.data.get("n") else 1
        self.nav.data = {"cx": [cx], "cy": [cy], "m": [metres_per_screen_px], "n": [n]}
        if self._doc() is None and self._view is not None:
            w, h = self._view[2], self._view[3]
            half_w, half_h = metres_per_screen_px * w / 2, metres_per_screen_px * h / 2
            self.set_view((cx - half_w, cx + half_w), (cy - half_h, cy + half_h), w, h)

    @param.depends("view_x", "view_y", "view_scale", watch=True)
    def _view_from_link(self) -> None:
        if self._quiet or self.data.grid is None:
            return
        g = self.data.grid
        xmin, xmax, ymin, ymax = g.bounds
        cx = (xmin + xmax) / 2 if self.view_x is None else self.view_x
        cy = (ymin + ymax) / 2 if self.view_y is None else self.view_y
        scale = self.view_scale
        if scale is None or not scale > 0:
            w, h = _FIRST_FRAME if self._view is None else self._view[2:]
            scale = max((xmax - xmin) / w, (ymax - ymin) / h) / g.resolution
        self.navigate(cx, cy, scale * g.resolution)

    # ------------------------------------------------------------------ exports

    def export_reason(self) -> str:
        """Why the GeoTIFF cannot be exported now ("" when it can)."""
        if self.data.reference is None:
            return "the difference needs a reference product (--isis)"
        if self.data.projector is None:
            return "csm2map cannot project this cube"
        if not self.data.holds_products:
            return "the product is too large to hold in memory; use csm2map-compare --mask-out"
        if self.product is None:
            job = self._job
            done = 0 if job is None else 100 * job.progress
            return f"the whole product is still being built ({done:.0f} %); try again shortly"
        return ""

    def geotiff_file(self) -> io.BytesIO:
        """The whole product's difference, mask and saturation bits (3-band GeoTIFF)."""
        reason = self.export_reason()
        if reason:
            self.error = f"No GeoTIFF: {reason}."
            return io.BytesIO()
        return io.BytesIO(difference_geotiff(self.product, self.data.reference,
                                             self.data.grid, self.tolerance))

    def png_file(self) -> io.BytesIO:
        """The view's panes side by side, in the page's colours."""
        r = self.result
        if r is None or (r.csm is None and r.ref is None):
            self.error = "No PNG: nothing is shown yet."
            return io.BytesIO()
        return io.BytesIO(view_png(r.csm, self.stretch, r.ref, r.diff, r.cls, self.diff_span,
                                   list(self.diff_map.palette)))

    # ------------------------------------------------------------------ layout

    def map_panes(self) -> list[str]:
        """The names of the panes shown (the comparison panes need a reference)."""
        return [*self.figures, *(["raw"] if self.raw_fig is not None else [])]

    def __panel__(self) -> pn.viewable.Viewable:
        if self._page is None:
            self._update_stats_pane()
            self._page = Page(self)
            self._apply_focus()
        return self._page.root

    def _histogram_shown(self) -> bool:
        """True when the view's histogram is on the page (without a page: always)."""
        return self._page is None or self._page.tabs.active == 1

    def tab_changed(self, event) -> None:
        """The page's tabs: the view's histogram is computed when it is shown."""
        if event.new == 1 and self.result is not None and self.data.reference is not None:
            product, result = self.product, self.result
            self._schedule("stats", lambda: self._stats_work(product, result),
                           self._apply_stats)

    @param.depends("focus", watch=True)
    def _apply_focus(self) -> None:
        if self._page is not None:
            self._page.focus(None if self.focus == "none" else self.focus)

    def close(self) -> None:
        """Stop the blink timer and the worker threads (called when a session ends)."""
        self._closed = True
        if self._blink_cb is not None:
            self._blink_cb.stop()
            self._blink_cb = None
        self._jobs.close()

