"""The Bokeh models of the viewer's panes, and the little JavaScript they run.

Every map pane draws one column of one shared ``ColumnDataSource`` (csm2map, reference,
difference, mask class, swipe), so that every pane's hover reads the same block of the
same view; the server replaces the source's data once per view. Map figures share one
pair of ranges (linked pan and zoom) and one crosshair; their frames keep equal metres
per screen pixel horizontally and vertically (``EQUAL_SCALE_JS``). The page tells the
server what it shows through small "message" sources (view rectangle and plot size,
pointer, display latency): setting a source's data is what BokehJS sends back.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from bokeh.models import (
    BasicTicker,
    ColorBar,
    ColumnDataSource,
    CrosshairTool,
    CustomJS,
    CustomJSHover,
    CustomJSTickFormatter,
    FixedTicker,
    FullscreenTool,
    HoverTool,
    Image,
    Label,
    LinearAxis,
    LinearColorMapper,
    MultiLine,
    PanTool,
    Plot,
    Range1d,
    ResetTool,
    SaveTool,
    Scatter,
    Span,
    Text,
    Title,
    WheelZoomTool,
)

from .viewport import Viewport

__all__ = ["MapFigures", "make_map_figure", "make_raw_figure", "grey_mapper",
           "class_mapper", "diff_mapper", "CLASS_COLORS", "KM_JS", "flip",
           "image_data"]

#: Colours of the mask pane's classes 0-5 (no data transparent); SAT_BIT values repeat.
CLASS_COLORS = ("#00000000", "#c8c8c8", "#d7301f", "#2b8cbe", "#f39c12", "#00c000")
SATURATED_COLOR = "#00c000"
_TRANSPARENT = "#00000000"
#: Right border of every map figure: room for the widest colour bar (the mask's class
#: names), so that all frames have the same width and so the same scale.
_RIGHT_BORDER = 128
_LEFT_BORDER = 58
_FONT = "10px"

# Metres -> km with as many decimals as the tick spacing needs (toLocaleString cost a
# third of the page's paint time during a pan, measured).
KM_JS = """
const step = ticks.length > 1 ? Math.abs(ticks[1] - ticks[0]) / 1000 : 1;
const n = Math.min(6, Math.max(0, -Math.floor(Math.log10(step) + 1e-9)));
return (tick / 1000).toFixed(n);
"""


def flip(a: np.ndarray) -> np.ndarray:
    """Rows bottom-up, as Bokeh's image glyph draws them (ours: row 0 at the top)."""
    return np.ascontiguousarray(a[::-1])


def image_data(columns: dict[str, np.ndarray | None], vp: Viewport, seq: int = 0,
               down: bool = False) -> dict[str, list[Any]]:
    """The data of an image source for view ``vp``: each column one 2-D array (NaN
    1 x 1 when absent), placed on the view's blocks."""
    left, bottom, right, top = vp.bounds
    data: dict[str, list[Any]] = {}
    for name, a in columns.items():
        if a is None:
            a = np.full((1, 1), np.nan, np.float32)
        data[name] = [np.ascontiguousarray(a) if down else flip(a)]
    data.update(x=[left], y=[bottom], dw=[right - left], dh=[top - bottom], seq=[seq])
    return data


def grey_mapper(lo: float = 0.0, hi: float = 1.0) -> LinearColorMapper:
    """Grey levels between lo and hi (NaN transparent)."""
    return LinearColorMapper(palette="Greys256", low=lo, high=hi, nan_color=_TRANSPARENT)


def diff_mapper(span: float = 1.0) -> LinearColorMapper:
    """The difference's diverging scale, symmetric about 0 DN."""
    from bokeh.palettes import RdBu11

    palette = list(reversed(RdBu11))
    return LinearColorMapper(palette=palette, low=-span, high=span, nan_color=_TRANSPARENT)


def class_mapper() -> LinearColorMapper:
    """Mask classes 0-5 and the same with SAT_BIT (8) set, in the class colours."""
    palette = [*CLASS_COLORS, _TRANSPARENT, _TRANSPARENT, *CLASS_COLORS]
    return LinearColorMapper(palette=palette, low=-0.5, high=len(palette) - 0.5,
                             nan_color=_TRANSPARENT)


def saturation_mapper() -> LinearColorMapper:
    """Mask values with SAT_BIT set -> the saturation colour, others transparent."""
    palette = [_TRANSPARENT] * 8 + [SATURATED_COLOR] * 6
    return LinearColorMapper(palette=palette, low=-0.5, high=len(palette) - 0.5,
                             nan_color=_TRANSPARENT)


# The ISIS 1-based pixel (or block range) under the cursor: the twin of
# viewport.isis_range_label. ``o`` origin, ``r`` pixel size, ``k`` stride, ``n`` size,
# ``down`` 1 when coordinates grow with the row (raw image), -1 for map y.
_PIXEL_JS = """
const f = Math.floor(((value - o) * dir) / r);
if (f < 0 || f >= n) return '–';
const a = f - (f % k) + 1;
return k == 1 ? String(a) : a + '–' + Math.min(a + k - 1, n);
"""


def pixel_formatter(origin: float, res: float, size: int, direction: int) -> CustomJSHover:
    """Hover formatter: the ISIS pixel (or block) of a coordinate."""
    return CustomJSHover(args={"o": origin, "r": res, "k": 1, "n": size, "dir": direction},
                         code=_PIXEL_JS)


def class_formatter(names: tuple[str, ...]) -> CustomJSHover:
    """Hover formatter: the mask class name (and "saturated") of a mask value."""
    return CustomJSHover(args={"names": list(names)}, code="""
if (!Number.isFinite(value)) return '–';
const c = value & 7;
return (names[c] ?? String(c)) + ((value & 8) && c != 5 ? ', saturated' : '');
""")


def _colorbar(mapper: LinearColorMapper, title: str, **kw: Any) -> ColorBar:
    return ColorBar(color_mapper=mapper, title=title, width=10, padding=4,
                    major_label_text_font_size=_FONT, title_text_font_size=_FONT,
                    title_text_font_style="normal", **kw)


class MapFigures:
    """The map panes' shared models: ranges, the view source, crosshair spans,
    cursor and overlay sources, and the formatters every hover uses."""

    def __init__(self, bounds: tuple[float, float, float, float], origin: tuple[float, float],
                 res: float, size: tuple[int, int], class_names: tuple[str, ...]) -> None:
        left, bottom, right, top = bounds
        self.x_range = Range1d(left, right)
        self.y_range = Range1d(bottom, top)
        self.source = ColumnDataSource(image_data(
            dict.fromkeys(("csm", "ref", "diff", "cls", "ab")),
            Viewport(0, 0, 1, 1, 1, _dummy_lattice(bounds))))
        self.cursor = ColumnDataSource({"x": [], "y": []})
        self.footprint = ColumnDataSource({"xs": [], "ys": []})
        self.graticule = ColumnDataSource({"xs": [], "ys": []})
        self.graticule_labels = ColumnDataSource({"x": [], "y": [], "text": []})
        self.spans = (Span(dimension="width", line_color="#ff2d2d", line_alpha=0.6),
                      Span(dimension="height", line_color="#ff2d2d", line_alpha=0.6))
        self.fx = pixel_formatter(origin[0], res, size[0], 1)
        self.fy = pixel_formatter(origin[1], res, size[1], -1)
        self.fcls = class_formatter(class_names)
        self.km = CustomJSTickFormatter(code=KM_JS)  # one per document, like every model
        self.figures: dict[str, Any] = {}
        self.hovers: dict[str, HoverTool] = {}


def _dummy_lattice(bounds):
    from .viewport import Lattice

    left, bottom, right, top = bounds
    return Lattice(left, top, max(right - left, 1e-9), 1, 1)


def _tools(plot, crosshair: CrosshairTool | None, hover: HoverTool) -> None:
    wheel = WheelZoomTool(zoom_on_axis=False)
    pan = PanTool()
    tools = [pan, wheel, ResetTool(), SaveTool(), FullscreenTool(), hover]
    if crosshair is not None:
        tools.append(crosshair)
    plot.add_tools(*tools)
    plot.toolbar.active_drag = pan
    plot.toolbar.active_scroll = wheel
    plot.toolbar.autohide = True
    plot.toolbar.logo = None


def _plot(x_range: Range1d, y_range: Range1d, title: str, name: str,
          labels: tuple[str, str], formatter: Any = None) -> Plot:
    """A bare plot (no grid lines, few models: sessions start faster) with two axes."""
    p = Plot(x_range=x_range, y_range=y_range, title=Title(text=title, text_font_size="11px"),
             sizing_mode="stretch_both", min_width=200, min_height=140,
             min_border_right=_RIGHT_BORDER, min_border_left=_LEFT_BORDER, min_border_top=4,
             min_border_bottom=4, toolbar_location="above", name=name)
    for place, label in zip(("below", "left"), labels, strict=True):
        axis = LinearAxis(axis_label=label, axis_label_text_font_size=_FONT,
                          axis_label_text_font_style="normal",
                          major_label_text_font_size=_FONT)
        if formatter is not None:
            axis.formatter = formatter
        p.add_layout(axis, place)
    return p


def make_map_figure(shared: MapFigures, name: str, title: str, renderers: list[dict],
                    colorbar: tuple[LinearColorMapper, str, dict] | None,
                    tooltips: list[tuple[str, str]], graticule_labels: bool = False) -> Plot:
    """One map pane: image renderers (``dict(field=..., mapper=..., alpha=...)``) from
    the shared view source, footprint, graticule (labelled when ``graticule_labels``:
    every text costs paint time) and cursor overlays, a colour bar, km axes, the linked
    crosshair and the hover."""
    p = _plot(shared.x_range, shared.y_range, title, f"csm2map-{name}",
              ("map x (km)", "map y (km)"), shared.km)
    hovered = []
    for r in renderers:
        glyph = Image(image=r["field"], x="x", y="y", dw="dw", dh="dh",
                      color_mapper=r["mapper"], global_alpha=r.get("alpha", 1.0))
        renderer = p.add_glyph(shared.source, glyph, name=r.get("name"))
        if r.get("name") != "saturated":  # an overlay: the pane's own image answers
            hovered.append(renderer)
    p.add_glyph(shared.graticule, MultiLine(xs="xs", ys="ys", line_color="#e0c000",
                                            line_alpha=0.45, line_width=1), name="graticule")
    if graticule_labels:
        p.add_glyph(shared.graticule_labels, Text(x="x", y="y", text="text",
                                                  text_font_size="9px", text_color="#b09000"),
                    name="graticule-labels")
    p.add_glyph(shared.footprint, MultiLine(xs="xs", ys="ys", line_color="#00e5ff",
                                            line_width=2), name="footprint")
    p.add_glyph(shared.cursor, Scatter(x="x", y="y", marker="cross", size=16, line_width=2,
                                       line_color="#ff2d2d"), name="cursor")
    if colorbar is not None:
        mapper, ctitle, kw = colorbar
        p.add_layout(_colorbar(mapper, ctitle, **kw), "right")
    hover = HoverTool(renderers=hovered, tooltips=tooltips,
                      formatters={"$x": shared.fx, "$y": shared.fy, "@cls": shared.fcls})
    _tools(p, CrosshairTool(overlay=list(shared.spans)), hover)
    shared.figures[name] = p
    shared.hovers[name] = hover
    return p


def class_colorbar(mapper_names: tuple[str, ...]) -> tuple[LinearColorMapper, str, dict]:
    """The mask pane's colour bar: one labelled swatch per class (no data left out)."""
    short = ("no data", "agree", "DN differs", "csm2map only", "ISIS only", "saturated")
    names = {i: short[i] for i in range(1, len(mapper_names))}
    mapper = LinearColorMapper(palette=list(CLASS_COLORS[1:]), low=0.5,
                               high=len(CLASS_COLORS) - 0.5)
    return mapper, "class", {"ticker": FixedTicker(ticks=list(names)),
                             "major_label_overrides": names}


def diff_colorbar(mapper: LinearColorMapper) -> tuple[LinearColorMapper, str, dict]:
    """The difference pane's colour bar (DN)."""
    return mapper, "DN", {"ticker": BasicTicker(desired_num_ticks=7)}


def make_raw_figure(shape: tuple[int, int], source: ColumnDataSource,
                    mapper: LinearColorMapper, overlays: dict[str, ColumnDataSource]
                    ) -> tuple[Plot, HoverTool, CustomJSHover, CustomJSHover]:
    """The raw cube in CSM image coordinates (sample right, line down)."""
    lines, samples = shape
    p = _plot(Range1d(0, samples), Range1d(lines, 0), "Raw cube (image space)",
              "csm2map-raw", ("sample (CSM)", "line (CSM)"))
    img = p.add_glyph(source, Image(image="raw", x="x", y="y", dw="dw", dh="dh",
                                    color_mapper=mapper))
    p.add_glyph(overlays["footprint"], MultiLine(xs="xs", ys="ys", line_color="#00e5ff",
                                                 line_width=2))
    p.add_glyph(overlays["outline"], MultiLine(xs="xs", ys="ys", line_color="#ffcc00",
                                               line_width=2, line_dash="dashed"))
    p.add_glyph(overlays["cursor"], Scatter(x="x", y="y", marker="cross", size=18,
                                            line_width=2, line_color="#ff2d2d"))
    p.add_layout(_colorbar(mapper, "DN"), "right")
    fx = pixel_formatter(0.0, 1.0, samples, 1)
    fy = pixel_formatter(0.0, 1.0, lines, 1)
    hover = HoverTool(renderers=[img], tooltips=[("ISIS sample", "$x{custom}"),
                                                 ("ISIS line", "$y{custom}"),
                                                 ("raw DN", "@raw{0}")],
                      formatters={"$x": fx, "$y": fy})
    _tools(p, None, hover)
    return p, hover, fx, fy


def legend_label(text: str) -> Label:
    """A one-line legend at the bottom of a pane (annotations repaint, not re-lay-out)."""
    return Label(x=4, y=4, x_units="screen", y_units="screen", text=text,
                 text_color="#006000", text_font_size="9px", background_fill_color="#ffffff",
                 background_fill_alpha=0.75, name="legend")


def blink_label() -> Label:
    """The A/B pane's in-image label: white on translucent black, readable anywhere."""
    return Label(x=8, y=8, x_units="screen", y_units="screen", text="",
                 text_color="#ffffff", text_font_size="12px", background_fill_color="#000000",
                 background_fill_alpha=0.65, border_line_alpha=0.0, padding=4)


# --------------------------------------------------------------------------- JavaScript

#: On a size change (and after Reset) of the csm2map frame: keep the centre, and the
#: metres per screen pixel that fits the current ranges, equal along x and y.
EQUAL_SCALE_JS = """
const p = fig, w = p.inner_width, h = p.inner_height;
if (!(w > 0 && h > 0)) return;
const xr = p.x_range, yr = p.y_range;
const st = window.__csm2map ??= {events: {}, seq: 0, t: 0, timer: null};
let cx = (xr.start + xr.end) / 2, cy = (yr.start + yr.end) / 2;
let m = Math.max(Math.abs(xr.end - xr.start) / w, Math.abs(yr.end - yr.start) / h);
if (nav && nav.data.m && nav.data.m.length && nav.data.n[0] != st.nav) {
  st.nav = nav.data.n[0];
  cx = nav.data.cx[0]; cy = nav.data.cy[0]; m = nav.data.m[0];
}
const ok = Math.abs(Math.abs(xr.end - xr.start) / w - m) <= 1e-6 * m
        && Math.abs(Math.abs(yr.end - yr.start) / h - m) <= 1e-6 * m
        && Math.abs((xr.start + xr.end) / 2 - cx) <= 1e-6 * m * w
        && Math.abs((yr.start + yr.end) / 2 - cy) <= 1e-6 * m * h;
if (!ok) {
  xr.setv({start: cx - m * w / 2, end: cx + m * w / 2});
  yr.setv({start: cy - m * h / 2, end: cy + m * h / 2});
}
"""

#: Tell the server what the csm2map frame shows, 30 ms after the last range or size
#: change (a zoom's wheel clicks come as one), with the time of that last change.
VIEW_JS = """
const st = window.__csm2map ??= {events: {}, seq: 0, t: 0, timer: null};
st.t = performance.now();
if (st.timer) clearTimeout(st.timer);
if (st.panning) return;  // a drag: one request when it ends, not one per pause
st.timer = setTimeout(() => {
  st.timer = null;
  const p = fig, w = p.inner_width, h = p.inner_height;
  if (!(w > 0 && h > 0)) return;
  const seq = ++st.seq;
  st.events[seq] = st.t;
  msg.data = {x0: [p.x_range.start], x1: [p.x_range.end], y0: [p.y_range.start],
              y1: [p.y_range.end], w: [w], h: [h], seq: [seq]};
}, 30);
"""

#: A drag on any map pane: views are asked for when it ends (``VIEW_JS`` waits), so that
#: the page does not receive, colour and paint the views it passed through.
PAN_START_JS = """
const st = window.__csm2map ??= {events: {}, seq: 0, t: 0, timer: null};
st.panning = true;
"""
PAN_END_JS = """
const st = window.__csm2map ??= {events: {}, seq: 0, t: 0, timer: null};
st.panning = false;
report.execute(fig);
"""

#: The raw pane's view, the same way (no latency bookkeeping).
RAW_VIEW_JS = """
const st = window.__csm2map_raw ??= {timer: null};
if (st.timer) clearTimeout(st.timer);
st.timer = setTimeout(() => {
  st.timer = null;
  const p = fig, w = p.inner_width, h = p.inner_height;
  if (!(w > 0 && h > 0)) return;
  msg.data = {x0: [p.x_range.start], x1: [p.x_range.end], y0: [p.y_range.start],
              y1: [p.y_range.end], w: [w], h: [h]};
}, 30);
"""

#: The pointer over a pane, at most every 40 ms (the last position always arrives).
POINTER_JS = """
const st = window.__csm2map_ptr ??= {t: 0, timer: null, last: null};
st.last = [cb_obj.x, cb_obj.y, pane];
const send = () => {
  st.t = performance.now(); st.timer = null;
  const [x, y, p] = st.last;
  msg.data = {x: [x], y: [y], pane: [p]};
};
const wait = 40 - (performance.now() - st.t);
if (wait <= 0) send(); else if (!st.timer) st.timer = setTimeout(send, wait);
"""

#: When a view's images arrive: once drawn, report how long after the user's last
#: range change (the event that asked for it) they are on screen.
SHOWN_JS = """
const st = window.__csm2map ??= {events: {}, seq: 0, t: 0, timer: null};
const seq = cb_obj.data.seq[0];
const t0 = st.events[seq];
st.shown = {seq: seq, t: performance.now()};
if (t0 === undefined) return;
requestAnimationFrame(() => setTimeout(() => {
  const ms = performance.now() - t0;
  st.shown.ms = ms;
  probe.data = {seq: [seq], ms: [ms]};
}, 0));
"""


def js(code: str, **args: Any) -> CustomJS:
    """A CustomJS callback with ``args``."""
    return CustomJS(args=args, code=code)
