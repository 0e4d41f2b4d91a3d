"""The linked map panes: what they show, and asking the server for it.

:class:`MapView` owns the map figures (csm2map, reference, difference, mask, A/B), the
shared image source and the messages the page sends back. After each pan, zoom or
resize the page reports the front pane's rectangle and size; the view is computed off
the event loop (``viewer.views``: from the whole product when it is built, else live)
and the source's data, titles and the status line change in one document change. A
request overtaken by a newer one is dropped. The whole product of the settings in force
is leased from the input's store (``viewer.store``) and given back when the settings
change or the session ends.
"""

from __future__ import annotations

import logging
import time
from typing import TYPE_CHECKING, Any

import panel as pn
import param
from bokeh.models import ColumnDataSource

from . import compiling
from . import figures as F
from .panes import latlon_nodes, outline
from .product import FLOAT32, CompareAs, ProductCache
from .viewport import full_viewport, viewport_for
from .views import CLASS_NAMES, ViewResult, compute_view

if TYPE_CHECKING:
    from csm2map_core.job.pipeline import Projector

    from .data import ViewerData
    from .jobs import Jobs
    from .store import ProductJob

__all__ = ["MapView", "FIRST_FRAME", "PANES", "KEYS"]

log = logging.getLogger(__name__)

#: The plot size assumed for the first view, before the page has told its own.
FIRST_FRAME = (440, 306)
#: The panes one can maximise, in the page's order.
PANES = ("csm2map", "reference", "difference", "mask", "A/B", "raw")
#: Keys the page sends to the server (``viewer.shortcuts`` says what they do).
KEYS = ("n", "p", "j", "k", "m", "Escape", "b", "s", "0", "1", "2", "3", "4", "5", "6", "?")
#: Seconds the view must stay before the page's URL (the link) follows it: each URL
#: change is a history entry and a message back, ~10 ms of the page's time that a
#: pan or zoom's new images waited behind (profiled).
LINK_DELAY_S = 0.4


class MapView(pn.viewable.Viewer):
    """The map panes of one session."""

    view_x = param.Number(default=None, allow_None=True, precedence=-1,
                          doc="Map x (m) of the view's centre (links)")
    view_y = param.Number(default=None, allow_None=True, precedence=-1,
                          doc="Map y (m) of the view's centre (links)")
    view_scale = param.Number(default=None, allow_None=True, precedence=-1,
                              doc="Product pixels per screen pixel (links)")
    focus = param.Selector(default="none", objects=["none", *PANES], doc="Show one pane large")
    image_reduction = param.Selector(default="mean", objects=["mean", "nearest"],
                                     doc="Zoomed out, a grey pane shows each block's mean or "
                                         "its centre pixel")
    result = param.ClassSelector(class_=ViewResult, allow_None=True, precedence=-1)
    product = param.ClassSelector(class_=ProductCache, allow_None=True, precedence=-1)
    status = param.String(default="", precedence=-1)
    error = param.String(default="", precedence=-1)
    shown_ms = param.Number(default=None, allow_None=True, precedence=-1,
                            doc="How long after the pan or zoom the last view was on screen")

    def __init__(self, data: ViewerData, jobs: Jobs, *, grey: Any, diff: Any,
                 **params: Any) -> None:
        super().__init__(**params)
        self.data, self.jobs = data, jobs
        ref = data.reference
        self.ref_name = ref.name if ref is not None else "ISIS"
        self.ref_short = "ISIS" if self.ref_name == "ISIS" else "reference"
        self.projector: Projector | None = data.projector
        self.compare_as: CompareAs = FLOAT32
        self.tolerance = 1.0
        self.lease: ProductJob | None = None
        self.outline_sink = None  # where the view's outline in the raw image goes
        self.view: tuple[Any, ...] | None = None
        self._last_key: tuple | None = None
        self._client_seq = 0
        self._closed = False
        self._busy_timer = None
        self._result_seq = self._shown_seq = 0
        self.class_mapper = F.class_mapper()
        self.saturation_mapper = F.saturation_mapper()
        self.class_bar = None
        self._build(grey, diff)
        if data.grid is not None:
            vp = full_viewport(data.grid, *FIRST_FRAME)
            self.view = (tuple(vp.bounds[0::2]), tuple(vp.bounds[1::2]), *FIRST_FRAME)

    # ------------------------------------------------------------------ models

    def _build(self, grey, diff) -> None:
        data = self.data
        grid = data.grid
        if grid is not None:
            xmin, xmax, ymin, ymax = grid.bounds
            bounds = (xmin, ymin, xmax, ymax)
            shape, origin, res = (grid.samples, grid.lines), (grid.ulx, grid.uly), grid.resolution
            domain = int(grid.mapping.get("LongitudeDomain", 360) or 360)
        else:
            bounds, shape, origin, res, domain = (0.0, 0.0, 1.0, 1.0), (1, 1), (0.0, 1.0), 1.0, 360
        self.maps = m = F.MapFigures(bounds, origin, res, shape, CLASS_NAMES, domain)
        ref = self.ref_name
        tips = self.tooltips()
        figs: dict[str, Any] = {}
        figs["csm2map"] = F.make_map_figure(
            m, "csm2map", "csm2map", [{"field": "csm", "mapper": grey}], (grey, "DN", {}),
            tips, graticule_labels=True)
        if data.reference is not None:
            figs["reference"] = F.make_map_figure(
                m, "reference", ref, [{"field": "ref", "mapper": grey}], (grey, "DN", {}), tips)
            figs["difference"] = F.make_map_figure(
                m, "difference", f"csm2map − {ref} (DN)",
                [{"field": "diff", "mapper": diff},
                 {"field": "cls", "mapper": self.saturation_mapper, "alpha": 0.6,
                  "name": "saturated", "own": True}],
                F.diff_colorbar(diff), tips)
            F.add_lattice(figs["difference"], m)
            figs["mask"] = F.make_map_figure(
                m, "mask", "Mask", [{"field": "cls", "mapper": self.class_mapper}],
                F.class_colorbar(F.PALETTES["standard"]), tips)
            self.class_bar = figs["mask"].right[-1]
            figs["A/B"] = F.make_map_figure(
                m, "ab", f"A/B: csm2map | {ref}",
                [{"field": "ab", "mapper": grey, "name": "swipe", "source": m.ab_source},
                 {"field": "csm", "mapper": grey, "name": "A", "own": True, "visible": False},
                 {"field": "ref", "mapper": grey, "name": "B", "own": True, "visible": False}],
                (grey, "DN", {}), tips)
        self.figures = figs
        csm = figs["csm2map"]
        self.view_msg = ColumnDataSource({k: [] for k in ("x0", "x1", "y0", "y1", "w", "h",
                                                          "seq")})
        self.pointer_msg = ColumnDataSource({"x": [], "y": [], "pane": []})
        self.probe_msg = ColumnDataSource({"seq": [], "ms": []})
        self.tap_msg = ColumnDataSource({"x": [], "y": [], "n": []})
        self.keys = ColumnDataSource({"key": [], "n": []})
        self.nav = ColumnDataSource({"cx": [], "cy": [], "m": [], "n": []})
        csm.tags = [self.keys, self.tap_msg]  # so that they belong to the document
        lead = {"figs": dict(figs), "lead": m.lead}
        equal = F.js(F.EQUAL_SCALE_JS, nav=self.nav, **lead)
        report = F.js(F.VIEW_JS, msg=self.view_msg, **lead)
        self.report_js = report
        for r in (m.x_range, m.y_range):
            r.js_on_change("start", report)
            r.js_on_change("end", report)
        self.nav.js_on_change("data", equal)
        m.lead.js_on_change("data", equal, report)
        m.source.js_on_change("data", F.js(F.SHOWN_JS, probe=self.probe_msg))
        self.pan_start = F.js(F.PAN_START_JS)
        tap = F.js(F.TAP_JS, msg=self.tap_msg)
        for name, fig in figs.items():
            fig.js_on_change("inner_width", equal, report)
            fig.js_on_change("inner_height", equal, report)
            fig.js_on_event("reset", equal)
            fig.js_on_event("mousemove", F.js(F.POINTER_JS, msg=self.pointer_msg, pane=name))
            fig.js_on_event("panstart", self.pan_start)
            fig.js_on_event("tap", tap)
        self.view_msg.on_change("data", self._on_view_msg)
        self.probe_msg.on_change("data", self._on_probe_msg)
        if data.projector is None:
            for name in ("csm2map", "difference", "mask", "A/B"):
                if name in figs:
                    figs[name].add_layout(F.message_label(
                        "No csm2map projection (see the message above)"))

    def wire_pan_end(self, swipe_js: Any) -> None:
        """Pan ends ask for the view (and redraw the swipe, ``swipe_js``)."""
        end = F.js(F.PAN_END_JS, report=self.report_js, swipe=swipe_js or F.js(""))
        for fig in self.figures.values():
            fig.js_on_event("panend", end)

    def tooltips(self) -> list[tuple[str, str]]:
        """The hover's rows (the same in every map pane)."""
        tips = [("ISIS sample", "$x{custom}"), ("ISIS line", "$y{custom}"),
                ("lat, lon (°)", "$sx{custom}, $sy{custom}"), ("csm2map", "@csm{custom}")]
        if self.data.reference is not None:
            tips += [(self.ref_name, "@ref{custom}"), ("d", "@diff{custom}"),
                     ("class", "@cls{custom}")]
        return tips

    def formats(self, stride: int | None = None) -> dict[str, str]:
        """How the tooltip and the tracking table print DNs: integers for an integer
        reference (and csm2map compared as stored) at 1:1, else 3 decimals."""
        if stride is None:
            stride = self.result.viewport.stride if self.result is not None else 0
        ref = self.data.reference
        ref_int = ref is not None and ref.dn_format == ".0f"
        return {"ref": ref.dn_format if ref is not None else ".3f",
                "raw": self.data.raw.dn_format if self.data.raw is not None else ".3f",
                "ref_shown": ".0f" if ref_int and stride == 1 else ".3f",
                "csm_shown": ".0f" if self.compare_as.stored and stride == 1 else ".3f",
                "csm": ".0f" if self.compare_as.stored else ".3f"}

    # ------------------------------------------------------------------ settings

    def configure(self, projector: Projector | None, compare_as: CompareAs,
                  tolerance: float) -> None:
        """Show the product of these settings: a new lease when the settings or the
        comparison changed, a new view in any case."""
        rebuild = projector is not self.projector or compare_as != self.compare_as \
            or self.lease is None
        self.projector, self.compare_as, self.tolerance = projector, compare_as, tolerance
        if rebuild:
            self._lease()
        self.request_view(force=True)

    def _lease(self) -> None:
        store = self.data.store
        old, self.lease = self.lease, None
        self.product = None
        if self.projector is not None and not self._closed:
            self.lease = self.data.lease_product(self.projector, self.compare_as)
        store.release(old)
        job = self.lease
        if job is None:
            return
        if job.future.done():
            self._arrived(job)
            return
        landed = self.jobs.poster(self._arrived)
        job.future.add_done_callback(lambda _f: landed(job))  # the builder's thread

    def _arrived(self, job: ProductJob) -> None:
        if job is not self.lease or self._closed:
            return  # settings changed meanwhile, or the session ended
        exc = job.future.exception()
        if exc is not None:
            self.error = f"The whole product failed: {type(exc).__name__}: {exc}"
            return
        self.product = job.ready()
        if self.view is not None:
            self.request_view(force=True)

    # ------------------------------------------------------------------ views

    def set_view(self, x_range: tuple[float, float], y_range: tuple[float, float],
                 width: int, height: int, seq: int = 0) -> None:
        """The front pane shows this rectangle on this many screen pixels (what the page
        reports; tests call it directly)."""
        self.view = (tuple(x_range), tuple(y_range), int(width), int(height))
        self._client_seq = seq
        self.request_view(force=False)

    def _on_view_msg(self, attr, old, new) -> None:
        if not new.get("w"):
            return
        self.set_view((new["x0"][0], new["x1"][0]), (new["y0"][0], new["y1"][0]),
                      new["w"][0], new["h"][0], int(new["seq"][0]))

    def request_view(self, force: bool = True) -> None:
        """Compute the current view with the current settings (``force=False``: only
        when it would show other pixels than the latest request). A view asked by the
        page carries its sequence number (the page times it); one the server asks on
        its own (a setting changed, the product arrived) carries 0."""
        grid = self.data.grid
        if self.view is None or grid is None:
            return
        vp = viewport_for(grid, *self.view)
        if vp is None:
            self.status = "The view is outside the product grid: press Reset (or 0) to see it."
            return
        projector, product = self.projector, self.product
        key = (vp.key(), projector.params if projector else None, self.compare_as,
               self.tolerance, self.image_reduction, product is not None)
        if not force and key == self._last_key:
            return
        self._last_key = key
        seq = 0 if force else self._client_seq
        tolerance, reduction, compare_as = self.tolerance, self.image_reduction, self.compare_as
        data = self.data
        raw = self.outline_sink is not None

        def work() -> tuple[ViewResult, int, Any, dict]:
            r = compute_view(data.grid, data.reference, projector, product, vp, tolerance,
                             reduction, compare_as)
            pieces = outline(r.bounds, projector.map_to_image) if raw and projector else []
            nodes = latlon_nodes(data.grid, r.bounds, max(1, vp.samples), max(1, vp.lines))
            return r, seq, pieces, nodes

        self._watch_busy()
        self.jobs.schedule("view", work, self._apply_view)

    @param.depends("image_reduction", watch=True)
    def _reduction_changed(self) -> None:
        self.request_view()

    def _apply_view(self, out: Any, req: int) -> None:
        if isinstance(out, Exception):
            log.warning("view failed: %s", out)
            self.error = f"The view failed: {type(out).__name__}: {out}"
            self._status_line()
            return
        t0 = time.perf_counter()
        result, seq, pieces, nodes = out
        result.request = req
        self._result_seq = seq
        self._push(result, seq, nodes)
        if self.outline_sink is not None:
            self.outline_sink(pieces)
        if self.error.startswith("The view failed"):
            self.error = ""
        self.jobs.schedule("link", lambda: None, lambda _out, _req: self._remember(),
                           delay=LINK_DELAY_S)
        self.result = result
        self._status_line(result, (time.perf_counter() - t0) * 1e3)

    def _push(self, r: ViewResult, seq: int, nodes: dict) -> None:
        """The view into the shared source, every pane's title and hover formatters."""
        m = self.maps
        m.source.data = F.image_data({"csm": r.csm, "ref": r.ref, "diff": r.diff,
                                      "cls": r.cls}, r.viewport, seq)
        m.latlon.data = nodes
        stride = r.viewport.stride
        for f in (m.fx, m.fy):
            if f.args["k"] != stride:
                f.args = {**f.args, "k": stride}
        formats = self.formats(stride)
        for f, spec in ((m.fref, formats["ref_shown"]), (m.fdn, formats["csm_shown"])):
            n = int(spec[1])
            if f.args["n"] != n:
                f.args = {**f.args, "n": n}
        self._titles(r)

    def _titles(self, r: ViewResult) -> None:
        f = self.figures
        image = r.describe("image")
        f["csm2map"].title.text = f"csm2map · {image}"
        if "reference" in f:
            f["reference"].title.text = f"{self.ref_name} · {image}"
            f["difference"].title.text = (f"csm2map − {self.ref_name} (DN) · "
                                          f"{r.describe('difference')}")
            f["mask"].title.text = (f"Mask (tolerance {r.tolerance:g} DN) · "
                                    f"{r.describe('mask')}")

    def _remember(self) -> None:
        """The view's centre and scale into the parameters a link carries."""
        if self.view is None:
            return
        (x0, x1), (y0, y1), w, h = self.view
        res = self.data.grid.resolution
        scale = max(abs(x1 - x0) / w, abs(y1 - y0) / h) / res
        self.param.update(view_x=round((x0 + x1) / 2, 3), view_y=round((y0 + y1) / 2, 3),
                          view_scale=float(f"{scale:.6g}"))

    @param.depends("view_x", "view_y", "view_scale", watch=True)
    def _view_from_link(self) -> None:
        g = self.data.grid
        if g is None or self.view is None:
            return
        (x0, x1), (y0, y1), w, h = self.view
        here = (round((x0 + x1) / 2, 3), round((y0 + y1) / 2, 3),
                float(f"{max(abs(x1 - x0) / w, abs(y1 - y0) / h) / g.resolution:.6g}"))
        if (self.view_x, self.view_y, self.view_scale) == here:
            return  # the view in force (written by _remember)
        xmin, xmax, ymin, ymax = g.bounds
        cx = (xmin + xmax) / 2 if self.view_x is None else self.view_x
        cy = (ymin + ymax) / 2 if self.view_y is None else self.view_y
        scale = self.view_scale
        if scale is None or not scale > 0:
            scale = max((xmax - xmin) / w, (ymax - ymin) / h) / g.resolution
        self.navigate(cx, cy, scale * g.resolution)

    def _status_line(self, r: ViewResult | None = None, push_ms: float = 0.0) -> None:
        r = r or self.result
        parts: list[str] = []
        if r is not None:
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
            src = "" if r.source == "product" else \
                " · live window (the product's own pixels once it is built)"
            parts += [f"view #{r.request}", what + src,
                      f"server {r.elapsed_ms + push_ms:.0f} ms (compute {r.elapsed_ms:.0f})"]
            if self.shown_ms is not None and self._result_seq > 0 \
                    and self._shown_seq == self._result_seq:
                parts.append(f"on screen {self.shown_ms:.0f} ms after your pan/zoom")
        job = self.lease
        if job is not None and not job.future.done():
            eta = job.eta_s()
            parts.append(f"exact overview: building {100 * job.progress:.0f} %"
                         + ("" if eta is None else f", about {eta:.0f} s left"))
        elif job is None and self.projector is not None and not self.data.holds_products:
            parts.append("product too large for exact overviews: zoom in to see every pixel")
        elif job is None and self.projector is not None and self.data.grid is not None:
            parts.append("no room for another exact overview (other sessions hold theirs): "
                         "zoomed-out views are previews")
        if self.jobs.pending and compiling.active():
            parts.append(compiling.NOTICE + "…")
        if self.jobs.dropped:
            parts.append(f"{self.jobs.dropped} stale requests dropped")
        self.status = " · ".join(parts)

    def _on_probe_msg(self, attr, old, new) -> None:
        if not new.get("ms"):
            return
        self._shown_seq = int(new["seq"][0])
        self.shown_ms = float(new["ms"][0])
        self._status_line()

    def _watch_busy(self) -> None:
        """While work runs in a served session, refresh the status line (building
        progress, the compile notice) twice a second."""
        if self._busy_timer is not None or self.jobs.doc is None or self._closed:
            return

        def tick() -> None:
            self._status_line()
            job = self.lease
            if not self.jobs.pending and (job is None or job.future.done()):
                self._busy_timer.stop()
                self._busy_timer = None

        self._busy_timer = pn.state.add_periodic_callback(tick, period=500)

    def metres_per_screen_px(self) -> float | None:
        """The front pane's scale now (None before the page said its size)."""
        if self.view is None:
            return None
        (x0, x1), (y0, y1), w, h = self.view
        return max(abs(x1 - x0) / w, abs(y1 - y0) / h)

    # ------------------------------------------------------------------ navigation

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
        if self.jobs.doc is None and self.view is not None:
            w, h = self.view[2], self.view[3]
            half_w, half_h = metres_per_screen_px * w / 2, metres_per_screen_px * h / 2
            self.set_view((cx - half_w, cx + half_w), (cy - half_h, cy + half_h), w, h)

    def reset(self) -> None:
        """The whole product in the front pane."""
        g = self.data.grid
        if g is None or self.view is None:
            return
        xmin, xmax, ymin, ymax = g.bounds
        w, h = self.view[2], self.view[3]
        self.navigate((xmin + xmax) / 2, (ymin + ymax) / 2,
                      max((xmax - xmin) / w, (ymax - ymin) / h))

    @param.depends("focus", watch=True)
    def _focus_changed(self) -> None:
        name = self.focus if self.focus in self.figures else "csm2map"
        self.maps.lead.data = {"name": [name]}

    def panes(self) -> list[str]:
        """The map panes shown (the comparison panes need a reference)."""
        return list(self.figures)

    def close(self) -> None:
        """Give the product back and stop the timers (the session ended)."""
        self._closed = True
        if self._busy_timer is not None:
            self._busy_timer.stop()
            self._busy_timer = None
        self.data.store.release(self.lease)
        self.lease = None
        # Let go of the arrays without telling the page (the session is gone).
        with param.discard_events(self):
            self.param.update(product=None, result=None)

    def __panel__(self) -> pn.viewable.Viewable:
        return pn.Column(*[pn.pane.Bokeh(f) for f in self.figures.values()])

