"""The csm2map viewer: csm2map vs ISIS cam2map, side by side, re-projected live.

One :class:`Csm2MapViewer` per browser session. Map panes (csm2map, reference,
difference, mask, swipe/blink) are DynamicMaps over the latest computed viewport; the
csm2map pane's RangeXY and PlotSize streams ask for a new viewport on every pan or zoom,
which is computed off the event loop by the engine (``Projector.project`` on a window)
and compared by ``csm2map_core.compare``; a request overtaken by a newer one is dropped.
"""

from __future__ import annotations

import asyncio
import copy
import dataclasses
import io
import logging
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from typing import Any

import holoviews as hv
import numpy as np
import panel as pn
import param
from holoviews.operation.datashader import rasterize

from .export import difference_geotiff, view_png
from .model import ViewerData, ViewportResult, compute_viewport
from .panes import (
    MAP_KDIMS,
    MASK_COLORS,
    MASK_LABELS,
    RAW_KDIMS,
    difference_image,
    difference_span,
    geometry_rings,
    map_image,
    mask_image,
    message_element,
    paths,
    raw_image,
    split_at_nan,
    stats_markdown,
    swipe,
)
from .stretch import STRETCH_MODES, Stretch, compute_stretch
from .tracking import Track, track_point
from .viewport import full_viewport, viewport_for, whole_grid

__all__ = ["Csm2MapViewer", "STEPS"]

log = logging.getLogger(__name__)

hv.extension("bokeh", logo=False)

#: Coarse-grid steps offered (pixels between exactly projected grid nodes).
STEPS = (1, 2, 4, 8, 16, 32, 64, 128)
_SHAPE_CHOICES = ("auto", "ellipsoid", "DEM file")
_PANE_BOX = (440, 360)  # the largest frame of one map pane, screen pixels
_FULL_PRODUCT_LIMIT = 40_000_000  # pixels: above, whole-product statistics are skipped
_OUTLINE_POINTS = 64  # per edge of the viewport outline drawn in the raw pane
# Panel >= 1.9 calls a widget's title `label` (`name` is deprecated there).
_LABEL = "label" if "label" in pn.widgets.Select.param else "name"


def _frame(shape: tuple[int, int], box: tuple[int, int] = _PANE_BOX) -> tuple[int, int]:
    """(width, height) of a frame that fits ``box`` with square pixels of ``shape``."""
    lines, samples = shape
    scale = min(box[0] / samples, box[1] / lines)
    return max(120, int(round(samples * scale))), max(120, int(round(lines * scale)))


class Csm2MapViewer(pn.viewable.Viewer):
    """The viewer of one cube (and its ISIS cam2map product) for one session."""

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
    tolerance = param.Number(default=1.0, bounds=(0, None), softbounds=(0, 20),
                             doc="|difference| (DN) up to which the mask says 'agree'")
    stretch_mode = param.Selector(default="percentile", objects=list(STRETCH_MODES),
                                  doc="One stretch for every pane, from the csm2map viewport")
    show_footprint = param.Boolean(default=True, doc="Draw the footprint polygon")
    ab_mode = param.Selector(default="swipe", objects=["swipe", "blink"],
                             doc="How the A/B pane shows csm2map against the reference")
    swipe_position = param.Number(default=0.5, bounds=(0, 1),
                                  doc="Swipe: csm2map left of it, the reference right")
    blink = param.Boolean(default=False, doc="Blink csm2map and the reference")
    blink_ms = param.Integer(default=700, bounds=(100, 5000), doc="Blink period (ms)")

    # State (not widgets).
    result = param.ClassSelector(class_=ViewportResult, allow_None=True, precedence=-1)
    full = param.ClassSelector(class_=ViewportResult, allow_None=True, precedence=-1)
    stretch = param.ClassSelector(class_=Stretch, precedence=-1)
    raw_clim = param.Tuple(default=(0.0, 1.0), length=2, precedence=-1)
    raw_palette = param.List(default=["#000000", "#ffffff"], precedence=-1)
    track = param.ClassSelector(class_=Track, allow_None=True, precedence=-1)
    busy = param.Boolean(default=False, precedence=-1)
    status = param.String(default="", precedence=-1)
    error = param.String(default="", precedence=-1)
    blink_phase = param.Integer(default=0, precedence=-1)

    def __init__(self, data: ViewerData, *, whole_product: bool = True, **params: Any) -> None:
        """``whole_product=False`` skips the whole-product statistics (and the
        tracking DNs then come from the viewport)."""
        self.data = data
        self._whole_product = whole_product
        projector = data.projector
        if projector is not None:
            s = projector.settings
            step = int(s.step)
            if step not in self.param.step.objects:
                self.param.step.objects = sorted([*self.param.step.objects, step])
            params = {"interp": s.interp, "step": step, "dense": s.dense,
                      "clip_to_footprint": s.clip_to_footprint,
                      "shape_model": str(s.shape_model), **params}
        if not data.has_footprint:
            params["show_footprint"] = False
        super().__init__(stretch=compute_stretch(None), **params)
        self._projector = projector  # the current settings
        self._good = projector  # the last settings that computed
        self._seq = {"view": 0, "full": 0}
        self._pending = 0
        self.dropped = 0  # stale viewport requests dropped (for tests and the status line)
        self._executors: dict[str, ThreadPoolExecutor] = {}
        self._blink_cb = None
        self._reverting = False
        grid = data.grid
        self._frame = _frame(grid.shape) if grid is not None else _PANE_BOX
        self._view: tuple[Any, ...] | None = None
        self._last_key: tuple[int, ...] | None = None
        if grid is not None and projector is not None:
            vp = full_viewport(grid, *self._frame)
            self._last_key = (vp.row0, vp.col0, vp.stride, vp.lines, vp.samples)
            self._view = ((grid.bounds[0], grid.bounds[1]), (grid.bounds[2], grid.bounds[3]),
                          *self._frame)
            self._apply_view(self._first_view(projector, vp), 0)
            self._request_full()
        elif data.reference is not None:
            self.stretch = compute_stretch(data.reference.values, self.stretch_mode)
        self._build()

    # ------------------------------------------------------------------ computing

    def _compute(self, projector, vp, request: int) -> ViewportResult:
        return compute_viewport(projector, vp, self.data.reference, self.tolerance, request)

    def _first_view(self, projector, vp) -> ViewportResult:
        """The opening viewport, computed once per input and settings for all sessions
        (a new session then opens without waiting for the engine)."""
        key = (projector.settings, vp.row0, vp.col0, vp.stride, vp.lines, vp.samples,
               self.tolerance)
        cache = self.data.first_views
        if key not in cache:
            cache.clear()
            cache[key] = self._compute(projector, vp, 0)
        return copy.copy(cache[key])

    def _executor(self, slot: str) -> ThreadPoolExecutor:
        if slot not in self._executors:
            self._executors[slot] = ThreadPoolExecutor(1, thread_name_prefix=f"csm2map-{slot}")
        return self._executors[slot]

    def _schedule(self, slot: str, work: Callable[[], Any],
                  apply: Callable[[Any, int], None]) -> None:
        """Run ``work`` off the event loop and ``apply`` its result, unless a newer
        request of the same ``slot`` came in meanwhile (then it is dropped)."""
        self._seq[slot] += 1
        req = self._seq[slot]
        try:
            asyncio.get_running_loop()
            running = True
        except RuntimeError:
            running = False
        doc = pn.state.curdoc
        if not running and not (doc is not None and doc.session_context):
            # No event loop (a script or a test): compute in place.
            try:
                out = work()
            except Exception as exc:
                out = exc
            apply(out, req)
            return

        self._pending += 1
        self.busy = True
        stale = object()

        async def run() -> None:
            if req != self._seq[slot]:
                out: Any = stale
            else:
                try:
                    loop = asyncio.get_running_loop()
                    out = await loop.run_in_executor(self._executor(slot), work)
                except Exception as exc:
                    out = exc
            # Touch parameters only in a callback that holds the document lock: changes
            # made in this unlocked task did not always reach the browser.
            pn.state.execute(partial(finish, out), schedule=True)

        def finish(out: Any) -> None:
            self._pending -= 1
            if out is stale or req != self._seq[slot]:
                self.dropped += slot == "view"
            else:
                apply(out, req)
            if self._pending == 0:
                self._later(busy=False)

        pn.state.execute(run)

    def _later(self, **values: Any) -> None:
        """Set parameters in a callback of their own after this one: in the callback that
        updated the panes, later changes sometimes did not reach the page."""
        doc = pn.state.curdoc
        if doc is not None and doc.session_context is not None:
            doc.add_next_tick_callback(partial(self._set_in_doc, doc, values))
        else:
            self.param.update(**values)

    def _set_in_doc(self, doc: Any, values: dict[str, Any]) -> None:
        from panel.io.state import set_curdoc

        with set_curdoc(doc):
            self.param.update(**values)

    def _on_view(self, **_: Any) -> None:
        """RangeXY / PlotSize changed: ask for the new viewport."""
        x_range, y_range = self._ranges.x_range, self._ranges.y_range
        width = self._size.width or self._frame[0]
        height = self._size.height or self._frame[1]
        if x_range is None or y_range is None:
            return
        self._view = (tuple(x_range), tuple(y_range), int(width), int(height))
        self.request_viewport(force=False)

    def request_viewport(self, force: bool = True) -> None:
        """Recompute the current viewport with the current settings (``force=False``:
        only when the view's pixels differ from the latest request's)."""
        if self._view is None or self._projector is None or self.data.grid is None:
            return
        vp = viewport_for(self.data.grid, *self._view)
        if vp is None:
            self.status = "The view is outside the product grid."
            return
        key = (vp.row0, vp.col0, vp.stride, vp.lines, vp.samples)
        if not force and key == self._last_key:
            return
        self._last_key = key
        projector = self._projector
        self._schedule("view", lambda: self._compute(projector, vp, self._seq["view"]),
                       self._apply_view)

    def _apply_view(self, out: Any, req: int) -> None:
        if isinstance(out, Exception):
            self._failed(out)
            return
        out.request = req
        self._good = self._projector
        log.debug("viewport #%d computed in %.0f ms", req, out.elapsed_ms)
        vp = out.viewport
        status = (f"viewport {vp.samples} x {vp.lines} px (every {vp.stride} product px) in "
                  f"{out.elapsed_ms:.0f} ms · request #{req} · {self.dropped} stale dropped")
        self.param.update(result=out, error="", **self._stretch_update(out))
        self._later(status=status)

    def _request_full(self) -> None:
        grid = self.data.grid
        if self._projector is None or grid is None or not self._whole_product:
            return
        if grid.samples * grid.lines > _FULL_PRODUCT_LIMIT:
            self.full = None
            return
        projector = self._projector
        key = (projector.settings, self.tolerance)
        cache = self.data.whole_products
        if key in cache:
            self._seq["full"] += 1  # overtakes any whole product still being computed
            self.full = cache[key]
            return

        def apply(out: Any, req: int) -> None:
            if isinstance(out, Exception):
                log.warning("whole-product projection failed: %s", out)
                self.full = None
                return
            if len(cache) > 4:  # a few settings' worth, not every one ever tried
                cache.pop(next(iter(cache)))
            cache[key] = out
            self.full = out

        self._schedule("full", lambda: self._compute(projector, whole_grid(grid), 0), apply)

    def _failed(self, exc: Exception) -> None:
        """A computation failed: say so, and go back to the last settings that worked."""
        log.warning("viewport failed: %s", exc)
        self.error = f"{type(exc).__name__}: {exc}"
        if self._good is not None and self._projector is not self._good:
            self._projector = self._good
            self._revert_widgets(self._good.settings)
            self.error += " — back to the previous settings."
            self.request_viewport()
            self._request_full()

    def _revert_widgets(self, s: Any) -> None:
        self._reverting = True
        try:
            self.param.update(interp=s.interp, step=int(s.step), dense=s.dense,
                              clip_to_footprint=s.clip_to_footprint,
                              shape_model=str(s.shape_model))
        finally:
            self._reverting = False

    @param.depends("interp", "step", "dense", "clip_to_footprint", "shape_model", watch=True)
    def _settings_changed(self) -> None:
        if self._reverting or self.data.projector is None:
            return
        try:
            self._projector = self.data.projector.with_settings(
                interp=self.interp, step=int(self.step), dense=self.dense,
                clip_to_footprint=self.clip_to_footprint, shape_model=self.shape_model)
        except Exception as exc:
            log.warning("settings rejected: %s", exc)
            self.error = f"{type(exc).__name__}: {exc} — back to the previous settings."
            if self._projector is not None:
                self._revert_widgets(self._projector.settings)
            return
        self.request_viewport()
        self._request_full()

    @param.depends("tolerance", watch=True)
    def _tolerance_changed(self) -> None:
        self.request_viewport()
        self._request_full()

    def _stretch_update(self, r: ViewportResult | None) -> dict[str, Any]:
        """The stretch parameters for result ``r`` (empty when they do not change)."""
        values = r.csm if r is not None and np.isfinite(r.csm).any() else None
        if values is None and r is not None and r.reference is not None:
            values = r.reference
        s = compute_stretch(values, self.stretch_mode)
        if s == self.stretch:
            return {}
        return {"stretch": s, "raw_clim": s.clim, "raw_palette": list(s.palette)}

    @param.depends("stretch_mode", watch=True)
    def _restretch(self) -> None:
        self.param.update(**self._stretch_update(self.result))

    @param.depends("blink", watch=True)
    def _blink_toggled(self) -> None:
        if self.blink:
            self.ab_mode = "blink"
            if self._blink_cb is None and pn.state.curdoc is not None:
                self._blink_cb = pn.state.add_periodic_callback(self._blink_tick,
                                                                period=self.blink_ms)
        elif self._blink_cb is not None:
            self._blink_cb.stop()
            self._blink_cb = None

    def _blink_tick(self) -> None:
        self.blink_phase = 1 - self.blink_phase

    # ------------------------------------------------------------------ tracking

    def _on_pointer(self, x: float | None = None, y: float | None = None, **_: Any) -> None:
        if x is None or y is None or self.data.grid is None:
            return
        full = self.full
        track = track_point(
            float(x), float(y), grid=self.data.grid, projector=self._projector,
            csm=full.csm if full is not None else None,
            reference=self.data.reference.values if self.data.reference else None,
            raw=self.data.raw)
        if full is None and track.row is not None and self._projector is not None:
            track = dataclasses.replace(track, csm_dn=self._csm_pixel(track.row, track.col))
        self.track = track

    def _csm_pixel(self, row: int, col: int) -> float | None:
        """The csm2map product's DN at one product pixel, without the whole product.

        Always a 1-pixel window (exact there): a zoomed-out viewport's coarse grid is
        coarser than the product's, so its values may differ from the product's in the
        last few thousandths of a DN.
        """
        try:
            one = self._projector.project(self.data.grid.subgrid(row, col, 1, 1))
            v = float(self._projector.as_data(one)[0, 0])
        except Exception as exc:  # tracking must not fail on one pixel
            log.debug("no csm2map DN at %d, %d: %s", row, col, exc)
            return None
        return v if np.isfinite(v) else None

    def _on_raw_pointer(self, x: float | None = None, y: float | None = None,
                        **_: Any) -> None:
        if x is None or y is None or self._projector is None:
            return
        mx, my = self._projector.image_to_map(np.array([float(y)]), np.array([float(x)]))
        mx, my = float(np.ravel(mx)[0]), float(np.ravel(my)[0])
        if np.isfinite(mx) and np.isfinite(my):
            self._on_pointer(mx, my)

    # ------------------------------------------------------------------ elements

    def _map_opts(self, el: hv.Element) -> hv.Element:
        grid = self.data.grid
        opts: dict[str, Any] = {"frame_width": self._frame[0], "frame_height": self._frame[1],
                                "tools": ["hover"], "active_tools": ["pan", "wheel_zoom"],
                                "default_tools": ["pan", "wheel_zoom", "reset", "save"]}
        if grid is not None:
            xmin, xmax, ymin, ymax = grid.bounds
            opts.update(xlim=(xmin, xmax), ylim=(ymin, ymax))
        return el.opts(**opts) if isinstance(el, hv.Image) else el

    def _bounds(self) -> tuple[float, float, float, float]:
        if self.data.grid is None:
            return (0.0, 0.0, 1.0, 1.0)
        xmin, xmax, ymin, ymax = self.data.grid.bounds
        return (xmin, ymin, xmax, ymax)

    def _message(self, text: str) -> hv.Overlay:
        return message_element(text, MAP_KDIMS, self._bounds()).opts(
            hv.opts.Image(frame_width=self._frame[0], frame_height=self._frame[1],
                          xlim=(self._bounds()[0], self._bounds()[2]),
                          ylim=(self._bounds()[1], self._bounds()[3])))

    def _grey(self, values: np.ndarray, label: str, stretch: Stretch) -> hv.Image:
        img = map_image(values, self.result.bounds, label)
        return self._map_opts(img.opts(cmap=list(stretch.palette), clim=stretch.clim))

    def _no_reference_text(self) -> str:
        if self.data.projector is None and self.data.reference is None:
            return "Nothing to show"
        return "No ISIS product given\n(--isis ISIS.cub)"

    def _csm_element(self, result=None, stretch=None, **_: Any):
        if result is None:
            return self._message("No csm2map projection\n(see the message above)")
        return self._grey(result.csm, "csm2map", stretch)

    def _reference_element(self, result=None, stretch=None, **_: Any):
        ref = self.data.reference
        if ref is None:
            return self._message(self._no_reference_text())
        if result is None:  # the cube cannot be projected: show the product alone
            img = map_image(ref.values, self._bounds(), ref.name)
            return self._map_opts(img.opts(cmap=list(stretch.palette), clim=stretch.clim))
        return self._grey(result.reference, ref.name, stretch)

    def _difference_element(self, result=None, tolerance=1.0, **_: Any):
        if result is None or result.difference is None:
            return self._message(self._no_reference_text())
        img = difference_image(result.difference, result.bounds, tolerance)
        return self._map_opts(img.relabel(f"csm2map − {self.data.reference.name}"))

    def _mask_element(self, result=None, **_: Any):
        if result is None or result.mask is None:
            return self._message(self._no_reference_text())
        return self._map_opts(mask_image(result.mask, result.bounds))

    def _ab_element(self, result=None, stretch=None, ab_mode="swipe", swipe_position=0.5,
                    blink_phase=0, **_: Any):
        ref = self.data.reference
        if result is None or result.reference is None:
            return self._message(self._no_reference_text())
        left, bottom, right, top = result.bounds
        if ab_mode == "blink":
            values, label = ((result.csm, "csm2map") if blink_phase == 0
                             else (result.reference, ref.name))
            tag = hv.Text(left + 0.02 * (right - left), top - 0.04 * (top - bottom), label,
                          halign="left", valign="top", kdims=MAP_KDIMS).opts(
                text_color="#ffcc00", text_font_size="12pt")
            return self._grey(values, f"blink {label}", stretch) * tag
        img = self._grey(swipe(result.csm, result.reference, swipe_position),
                         f"swipe csm2map | {ref.name}", stretch)
        return img * hv.VLine(left + swipe_position * (right - left)).opts(
            color="#ffcc00", line_width=2)

    def _footprint_element(self, show_footprint=False, **_: Any):
        rings = geometry_rings(self.data.footprint) if show_footprint else []
        return paths(rings, MAP_KDIMS, color="#00e5ff", label="footprint")

    def _raw_outline_element(self, result=None, **_: Any):
        """The current map viewport drawn into the raw image through the sensor model."""
        if result is None or self._projector is None:
            return paths([], RAW_KDIMS, color="#ffcc00")
        left, bottom, right, top = result.bounds
        t = np.linspace(0.0, 1.0, _OUTLINE_POINTS)
        xs = np.concatenate([left + t * (right - left), np.full_like(t, right),
                             right - t * (right - left), np.full_like(t, left)])
        ys = np.concatenate([np.full_like(t, top), top - t * (top - bottom),
                             np.full_like(t, bottom), bottom + t * (top - bottom)])
        line, sample = self._projector.map_to_image(xs, ys)
        pieces = split_at_nan(np.asarray(sample, float), np.asarray(line, float))
        return paths(pieces, RAW_KDIMS, color="#ffcc00", label="map viewport", dash="dashed")

    def _raw_footprint_element(self, show_footprint=False, **_: Any):
        pieces = self.data.image_footprint if show_footprint else []
        return paths(pieces or [], RAW_KDIMS, color="#00e5ff", label="footprint")

    def _cursor_element(self, track=None, **_: Any):
        pts = [] if track is None or track.sample is None else [(track.sample, track.line)]
        return hv.Points(pts, kdims=RAW_KDIMS).opts(color="#ff2d2d", marker="cross",
                                                     size=18, line_width=2)

    # ------------------------------------------------------------------ layout

    def _dmap(self, fn: Callable, names: list[str]) -> hv.DynamicMap:
        # Each DynamicMap gets its own stream list (HoloViews appends to it).
        return hv.DynamicMap(fn, streams=[hv.streams.Params(self, names)])

    def _build(self) -> None:
        self.csm_dmap = self._dmap(self._csm_element, ["result", "stretch"])
        self.ref_dmap = self._dmap(self._reference_element, ["result", "stretch"])
        self.diff_dmap = self._dmap(self._difference_element, ["result", "tolerance"])
        self.mask_dmap = self._dmap(self._mask_element, ["result"])
        self.ab_dmap = self._dmap(self._ab_element, ["result", "stretch", "ab_mode",
                                                     "swipe_position", "blink_phase"])
        self._ranges = hv.streams.RangeXY(source=self.csm_dmap)
        self._size = hv.streams.PlotSize(source=self.csm_dmap)
        self._ranges.add_subscriber(self._on_view)
        self._size.add_subscriber(self._on_view)
        self._pointers = []
        panes = []
        ref = self.data.reference.name if self.data.reference is not None else "ISIS"
        titles = ("csm2map", ref, f"Difference: csm2map − {ref} (DN)",
                  "Mask (agree / differs / only one side)", f"A/B: csm2map vs {ref}")
        dmaps = (self.csm_dmap, self.ref_dmap, self.diff_dmap, self.mask_dmap, self.ab_dmap)
        shown = list(zip(dmaps, titles, strict=True))
        if self.data.reference is None:
            shown = shown[:1]  # the messages say why the comparison panes are absent
        for dm, title in shown:
            ptr = hv.streams.PointerXY(source=dm)
            ptr.add_subscriber(self._on_pointer)
            self._pointers.append(ptr)
            fp = self._dmap(self._footprint_element, ["show_footprint"])
            panes.append((dm * fp).opts(title=title))
        self.map_layout = hv.Layout(panes).cols(min(3, len(panes))).opts(shared_axes=True)

        self.raw_dmap = None
        raw = self.data.raw
        if raw is not None:
            fw, fh = _frame(raw.shape, (380, 380))
            base = rasterize(raw_image(raw), precompute=True).apply.opts(
                cmap=self.param.raw_palette, clim=self.param.raw_clim)
            base = base.opts(frame_width=fw, frame_height=fh, invert_yaxis=True,
                             xlim=(0, raw.shape[1]), ylim=(0, raw.shape[0]),
                             tools=["hover"], active_tools=["pan", "wheel_zoom"],
                             default_tools=["pan", "wheel_zoom", "reset", "save"],
                             title="Raw cube (image space)")
            self.raw_dmap = base
            raw_ptr = hv.streams.PointerXY(source=base)
            raw_ptr.add_subscriber(self._on_raw_pointer)
            self._pointers.append(raw_ptr)
            self.raw_overlay = (base
                                * self._dmap(self._raw_footprint_element, ["show_footprint"])
                                * self._dmap(self._raw_outline_element, ["result"])
                                * self._dmap(self._cursor_element, ["track"]))

    # Text of persistent panes: updating their text (rather than re-rendering a new pane)
    # creates no Bokeh models after the page is up.

    @param.depends("track")
    def _track_text(self) -> str:
        if self.track is None:
            return "*Move the cursor over a pane.*"
        name = self.data.reference.name if self.data.reference else "ISIS"
        return self.track.markdown(name)

    @param.depends("full", "result")
    def _stats_text(self) -> str:
        if self.data.reference is None:
            return "*Statistics need a reference product (--isis).*"
        whole = self.full.stats if self.full is not None else None
        view = self.result.stats if self.result is not None else None
        note = "" if whole is not None else "\n\n*Whole product: computing or too large.*"
        return stats_markdown(whole, view, self.data.reference.name) + note

    def _geotiff_file(self) -> io.BytesIO:
        r = self.full if self.full is not None else self.result
        if r is None or r.difference is None:
            raise ValueError("nothing to export: the difference needs a reference product")
        return io.BytesIO(difference_geotiff(r.difference, r.mask, r.viewport.window))

    def _png_file(self) -> io.BytesIO:
        r = self.result
        if r is None:
            raise ValueError("nothing to export yet")
        span = difference_span(r.difference, self.tolerance)
        return io.BytesIO(view_png(r.csm, self.stretch, r.reference, r.difference, r.mask,
                                   span))

    def _settings_panel(self) -> pn.Column:
        w = pn.widgets
        shape_choice = w.Select(**{_LABEL: "Shape model"}, options=list(_SHAPE_CHOICES),
                                value=self._shape_choice())
        dem = w.TextInput(**{_LABEL: "DEM cube"}, placeholder="/path/to/dem.cub",
                          value="" if self.shape_model in ("auto", "ellipsoid")
                          else self.shape_model, visible=shape_choice.value == "DEM file")

        def shape_from_widgets(event=None) -> None:
            dem.visible = shape_choice.value == "DEM file"
            if shape_choice.value != "DEM file":
                self.shape_model = shape_choice.value
            elif dem.value.strip():
                self.shape_model = dem.value.strip()

        shape_choice.param.watch(shape_from_widgets, "value")
        dem.param.watch(shape_from_widgets, "value")

        def widgets_from_shape(event) -> None:
            shape_choice.value = self._shape_choice()
            if shape_choice.value == "DEM file":
                dem.value = self.shape_model

        self.param.watch(widgets_from_shape, "shape_model")
        disabled = self.data.projector is None
        settings = [
            w.Select.from_param(self.param.interp, name="Interpolation", disabled=disabled,
                                css_classes=["csm2map-interp"]),
            w.Select.from_param(self.param.step, name="Coarse-grid step (px)",
                                disabled=disabled),
            w.Checkbox.from_param(self.param.dense, name="Dense (every pixel exact)",
                                  css_classes=["csm2map-dense"], disabled=disabled),
            w.Checkbox.from_param(self.param.clip_to_footprint, name="Clip to footprint",
                                  css_classes=["csm2map-clip"],
                                  disabled=disabled or not self.data.has_footprint),
            shape_choice, dem,
        ]
        display = [
            w.Select.from_param(self.param.stretch_mode, name="Stretch"),
            w.Checkbox.from_param(self.param.show_footprint, name="Footprint overlay",
                                  css_classes=["csm2map-footprint"],
                                  disabled=not self.data.has_footprint),
            w.FloatInput.from_param(self.param.tolerance, name="Tolerance (DN)", step=0.5),
        ]
        compare = [
            w.RadioButtonGroup.from_param(self.param.ab_mode, name="A/B"),
            w.FloatSlider.from_param(self.param.swipe_position, name="Swipe", step=0.01),
            w.Toggle.from_param(self.param.blink, name="Blink", css_classes=["csm2map-blink"]),
        ]
        export = [
            w.FileDownload(callback=self._geotiff_file, filename="csm2map_difference_mask.tif",
                           label="Difference + mask (GeoTIFF)", embed=False,
                           disabled=self.data.reference is None),
            w.FileDownload(callback=self._png_file, filename="csm2map_view.png",
                           label="View (PNG)", embed=False),
        ]
        legend = " ".join(f'<span style="color:{c}">■</span> {lab}'
                          for c, lab in zip(MASK_COLORS, MASK_LABELS, strict=True))
        return pn.Column(
            "### csm2map settings", *settings,
            "### Display", *display,
            "### csm2map vs reference", *compare,
            pn.pane.HTML(f"<small>Mask: {legend}</small>"),
            "### Export", *export,
            width=300,
        )

    def _shape_choice(self) -> str:
        return self.shape_model if self.shape_model in ("auto", "ellipsoid") else "DEM file"

    def __panel__(self) -> pn.viewable.Viewable:
        self._status_pane = pn.pane.Str(self.param.status, css_classes=["csm2map-status"],
                                        margin=(0, 5))
        notes = [pn.pane.Alert(m, alert_type="warning", margin=(0, 5))
                 for m in self.data.messages]
        status = pn.Row(
            pn.indicators.LoadingSpinner(value=self.param.busy, size=20),
            self._status_pane,
        )
        maps = pn.pane.HoloViews(self.map_layout, linked_axes=True)
        raw = (pn.pane.HoloViews(self.raw_overlay) if self.raw_dmap is not None
               else pn.pane.Markdown("*No raw cube pixels to show.*"))
        track = pn.pane.Markdown(self._track_text, css_classes=["csm2map-track"], width=330)
        stats = pn.pane.Markdown(self._stats_text, css_classes=["csm2map-stats"], width=360)
        error = pn.pane.Alert(self.param.error, alert_type="danger", margin=(0, 5),
                              visible=pn.bind(bool, self.param.error))
        lower = pn.Row(raw, pn.Column("### Tracking", track), pn.Column("### Statistics", stats))
        main = pn.Column(f"## {self.data.title}", *notes, error, status, maps, lower)
        return pn.Row(self._settings_panel(), main)

    def close(self) -> None:
        """Stop the blink timer and the worker threads (called when a session ends)."""
        if self._blink_cb is not None:
            self._blink_cb.stop()
            self._blink_cb = None
        for ex in self._executors.values():
            ex.shutdown(wait=False, cancel_futures=True)
        self._executors.clear()
