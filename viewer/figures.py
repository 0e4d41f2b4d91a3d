"""The Bokeh models of the viewer's panes, and the little JavaScript they run.

Every map pane draws one column of one shared ``ColumnDataSource`` (csm2map, reference,
difference, mask class), so that every pane's hover reads the same block of the same
view; the server replaces the source's data once per view. The A/B pane's swipe is put
together in the page from the csm2map and reference columns at the divider, which the
user drags (``SWIPE_JS``): no round trip. Map figures share one pair of ranges (linked
pan and zoom) and one crosshair; the frame in front (the csm2map pane, or the one
maximised) keeps equal metres per screen pixel horizontally and vertically
(``EQUAL_SCALE_JS``) and tells the server what it shows. The page talks to the server
through small "message" sources (view rectangle and plot size, pointer, display
latency, keys, taps): setting a source's data is what BokehJS sends back.

Numbers in tooltips are formatted by ``FIX_JS``, the twin of
``viewer.tracking.fmt``: both round the shortest decimal form of the value half away
from zero, so that a tooltip and the tracking table print the same digits.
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
    Line,
    LinearAxis,
    LinearColorMapper,
    MultiLine,
    PanTool,
    Plot,
    Range1d,
    ResetTool,
    Scatter,
    Span,
    Text,
    Title,
    WheelZoomTool,
)

from .viewport import Viewport

__all__ = ["MapFigures", "make_map_figure", "make_raw_figure", "grey_mapper",
           "class_mapper", "diff_mapper", "PALETTES", "KM_JS", "flip", "image_data",
           "dn_formatter", "js", "style_theme", "BOKEH_SPEED_JS"]

#: Mask class colours (0 no data .. 4 ISIS only, 5 saturated): the standard palette and
#: a colour-blind-safe one (Okabe and Ito's), for every kind of colour vision.
PALETTES = {
    "standard": ("#00000000", "#c8c8c8", "#d7301f", "#2b8cbe", "#f39c12", "#00c000"),
    "colour-blind safe": ("#00000000", "#bbbbbb", "#d55e00", "#0072b2", "#e69f00", "#cc79a7"),
}
_TRANSPARENT = "#00000000"
#: Right border of every map figure: room for the widest colour bar (the mask's class
#: names), so that all frames have the same width and so the same scale.
_RIGHT_BORDER = 92
_LEFT_BORDER = 50
_FONT = "10px"
_CLASS_LABELS = ("no data", "agree", "differs", "csm only", "ISIS only", "saturated")

# Metres -> km with as many decimals as the tick spacing needs (toLocaleString cost a
# third of the page's paint time during a pan, measured).
KM_JS = """
const step = ticks.length > 1 ? Math.abs(ticks[1] - ticks[0]) / 1000 : 1;
const n = Math.min(6, Math.max(0, -Math.floor(Math.log10(step) + 1e-9)));
return (tick / 1000).toFixed(n);
"""

#: The twin of viewer.tracking.fmt: the shortest decimal form of |v| rounded half away
#: from zero to n decimals, then the sign.
FIX_JS = """
function fix(v, n, plus) {
  if (!Number.isFinite(v)) return null;
  const a = Math.abs(v);
  let t;
  if (a === 0 || (a >= 1e-6 && a < 1e21)) {
    t = (Math.round(Number(a + 'e' + n)) / Math.pow(10, n)).toFixed(n);
  } else {
    t = a.toFixed(n);
  }
  return (v < 0 ? '-' : (plus ? '+' : '')) + t;
}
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
    """The difference's diverging scale, symmetric about 0 DN (blue-red, readable with
    every kind of colour vision)."""
    from bokeh.palettes import RdBu11

    palette = list(reversed(RdBu11))
    return LinearColorMapper(palette=palette, low=-span, high=span, nan_color=_TRANSPARENT)


def class_palette(colors: tuple[str, ...]) -> list[str]:
    """The mask mapper's palette: classes 0-5 and the same with SAT_BIT (8) set."""
    return [*colors, _TRANSPARENT, _TRANSPARENT, *colors]


def class_mapper(colors: tuple[str, ...] = PALETTES["standard"]) -> LinearColorMapper:
    """Mask classes 0-5 and the same with SAT_BIT (8) set, in the class colours."""
    palette = class_palette(colors)
    return LinearColorMapper(palette=palette, low=-0.5, high=len(palette) - 0.5,
                             nan_color=_TRANSPARENT)


def saturation_palette(color: str) -> list[str]:
    """Mask values with SAT_BIT set -> ``color``, others transparent."""
    return [_TRANSPARENT] * 8 + [color] * 6


def saturation_mapper(color: str = PALETTES["standard"][5]) -> LinearColorMapper:
    """Mask values with SAT_BIT set -> the saturation colour, others transparent."""
    palette = saturation_palette(color)
    return LinearColorMapper(palette=palette, low=-0.5, high=len(palette) - 0.5,
                             nan_color=_TRANSPARENT)


# The ISIS 1-based pixel (or block range) under the cursor: the twin of
# viewport.isis_range_label. ``o`` origin, ``r`` pixel size, ``k`` stride, ``n`` size,
# ``dir`` 1 when coordinates grow with the row (raw image), -1 for map y.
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


def dn_formatter(decimals: int = 3, plus: bool = False, missing: str = "Null") -> CustomJSHover:
    """Hover formatter of a DN (or difference): ``FIX_JS``'s digits, ``missing`` for
    NaN (no data: an ISIS Null, or no difference to take)."""
    return CustomJSHover(args={"n": decimals, "plus": plus, "missing": missing},
                         code=FIX_JS + "const t = fix(value, n, plus); return t ?? missing;")


# Lat/lon of the pointer, bilinear between the exact values at the nodes of a small
# lattice over the view (``MapFigures.latlon``; longitudes unwrapped across the seam).
_LATLON_JS = FIX_JS + """
const d = ll.data;
if (!d.nx || !d.nx.length) return '–';
const nx = d.nx[0], ny = d.ny[0];
const fi = (special_vars.x - d.x0[0]) / d.dx[0], fj = (special_vars.y - d.y0[0]) / d.dy[0];
if (!(fi >= 0 && fj >= 0 && fi <= nx - 1 && fj <= ny - 1)) return '–';
const i = Math.min(Math.floor(fi), nx - 2), j = Math.min(Math.floor(fj), ny - 2);
const u = fi - i, v = fj - j;
const arr = d[field][0];
const a = arr[j * nx + i];
const near = (b) => (field === 'lon' ? b + 360 * Math.round((a - b) / 360) : b);
const b = near(arr[j * nx + i + 1]), c = near(arr[(j + 1) * nx + i]);
const e = near(arr[(j + 1) * nx + i + 1]);
if (![a, b, c, e].every(Number.isFinite)) return '–';
let val = (1 - u) * (1 - v) * a + u * (1 - v) * b + (1 - u) * v * c + u * v * e;
if (field === 'lon') {
  val = domain == 180 ? ((val + 180) % 360 + 360) % 360 - 180 : (val % 360 + 360) % 360;
}
return fix(val, 4, false);
"""


def _colorbar(mapper: LinearColorMapper, title: str, **kw: Any) -> ColorBar:
    return ColorBar(color_mapper=mapper, title=title, width=10, padding=3,
                    major_label_text_font_size=_FONT, title_text_font_size=_FONT,
                    title_text_font_style="normal", **kw)


class MapFigures:
    """The map panes' shared models: ranges, the view source, the A/B swipe source,
    crosshair spans, cursor and overlay sources, the lead pane, and the formatters
    every hover uses."""

    def __init__(self, bounds: tuple[float, float, float, float], origin: tuple[float, float],
                 res: float, size: tuple[int, int], class_names: tuple[str, ...],
                 domain: int = 360) -> None:
        from .viewport import Lattice

        left, bottom, right, top = bounds
        self.x_range = Range1d(left, right)
        self.y_range = Range1d(bottom, top)
        dummy = Viewport(0, 0, 1, 1, 1, Lattice(left, top, max(right - left, 1e-9), 1, 1))
        self.source = ColumnDataSource(image_data(dict.fromkeys(("csm", "ref", "diff", "cls")),
                                                  dummy))
        # Made in the page (SWIPE_JS) and never read back: not sent to the server (a
        # whole image per pan or zoom, which the page's next view request waited for).
        self.ab_source = ColumnDataSource(image_data({"ab": None}, dummy), syncable=False)
        self.cursor = ColumnDataSource({"x": [], "y": []})
        self.footprint = ColumnDataSource({"xs": [], "ys": []})
        self.graticule = ColumnDataSource({"xs": [], "ys": []})
        self.graticule_labels = ColumnDataSource({"x": [], "y": [], "text": []})
        self.lattice = ColumnDataSource({"xs": [], "ys": []})  # coarse grid / warp tiles
        self.measure = ColumnDataSource({"x": [], "y": []})
        self.latlon = ColumnDataSource({k: [] for k in ("lat", "lon", "nx", "ny", "x0", "y0",
                                                         "dx", "dy")})
        self.lead = ColumnDataSource({"name": ["csm2map"]})
        self.spans = (Span(dimension="width", line_color="#ff2d2d", line_alpha=0.6),
                      Span(dimension="height", line_color="#ff2d2d", line_alpha=0.6))
        self.fx = pixel_formatter(origin[0], res, size[0], 1)
        self.fy = pixel_formatter(origin[1], res, size[1], -1)
        self.fcls = class_formatter(class_names)
        self.fdn = dn_formatter(3)
        self.fref = dn_formatter(3)
        self.fdiff = dn_formatter(3, plus=True, missing="–")
        self.flat = CustomJSHover(args={"ll": self.latlon, "field": "lat", "domain": domain},
                                  code=_LATLON_JS)
        self.flon = CustomJSHover(args={"ll": self.latlon, "field": "lon", "domain": domain},
                                  code=_LATLON_JS)
        self.km = CustomJSTickFormatter(code=KM_JS)  # one per document, like every model
        self.figures: dict[str, Any] = {}
        self.hovers: dict[str, HoverTool] = {}
        #: The callbacks that fill the often hidden images' own sources (``own_source``);
        #: the page runs them once when it is ready, too.
        self.follow: list[CustomJS] = []
        self._overlays: dict[int, list[Any]] = {}

    def own_source(self) -> ColumnDataSource:
        """A source of its own for an image renderer that is often hidden (the A/B
        pane's single sides, the saturated overlay): BokehJS colours every image of a
        source whenever its data change, shown or not (a pan or zoom's time on the page).
        The page copies the shared source's columns into it while the renderer is shown
        (``FOLLOW_JS``, wired by ``make_map_figure``); never sent back."""
        return ColumnDataSource(dict(self.source.data), syncable=False)

    def overlay(self, source: ColumnDataSource, renderer: Any) -> None:
        """``renderer`` draws ``source``'s lines or points: shown only while the source
        has some (an empty renderer still costs paint time in every pane, per view)."""
        group = self._overlays.setdefault(id(source), [])
        if not group:
            source.on_change("data", lambda _a, _o, new: self._show_overlay(group, new))
        group.append(renderer)
        renderer.visible = _has_rows(source.data)

    @staticmethod
    def _show_overlay(group: list[Any], data: dict) -> None:
        shown = _has_rows(data)
        for renderer in group:
            if renderer.visible != shown:
                renderer.visible = shown

    def formatters(self) -> dict[str, CustomJSHover]:
        """The hover formatters of the map panes' tooltips (see ``tooltips``)."""
        return {"$x": self.fx, "$y": self.fy, "$sx": self.flat, "$sy": self.flon,
                "@csm": self.fdn, "@ref": self.fref, "@diff": self.fdiff, "@cls": self.fcls}


def _has_rows(data: dict) -> bool:
    return any(len(v) for v in data.values())


def _tools(plot, crosshair: CrosshairTool | None, hover: HoverTool) -> None:
    wheel = WheelZoomTool(zoom_on_axis=False)
    pan = PanTool()
    tools = [pan, wheel, ResetTool(), FullscreenTool(), hover]
    if crosshair is not None:
        tools.append(crosshair)
    plot.add_tools(*tools)
    plot.toolbar.active_drag = pan
    plot.toolbar.active_scroll = wheel
    plot.toolbar.autohide = True
    plot.toolbar.logo = None


def _plot(x_range: Range1d, y_range: Range1d, title: str, name: str,
          labels: tuple[str, str], formatter: Any = None) -> Plot:
    """A bare plot (no grid lines, few models: sessions start faster) with two axes and
    the toolbar inside the frame (no row of its own)."""
    # lod_interval=0: no level-of-detail mode. Nothing here is decimated, but in that mode
    # BokehJS repainted every plot whole 500 ms after each paint of an interaction (for a
    # pan or zoom whose new view was still on its way, one more paint of all six plots).
    p = Plot(x_range=x_range, y_range=y_range, title=Title(text=title, text_font_size="11px"),
             sizing_mode="stretch_both", min_width=160, min_height=120,
             min_border_right=_RIGHT_BORDER, min_border_left=_LEFT_BORDER, min_border_top=4,
             min_border_bottom=4, toolbar_location="above", toolbar_inner=True, name=name,
             lod_interval=0)
    for place, label in zip(("below", "left"), labels, strict=True):
        axis = LinearAxis(axis_label=label, axis_label_text_font_size=_FONT,
                          axis_label_text_font_style="normal", axis_label_standoff=2,
                          major_label_text_font_size=_FONT)
        if formatter is not None:
            axis.formatter = formatter
        p.add_layout(axis, place)
    return p


def make_map_figure(shared: MapFigures, name: str, title: str, renderers: list[dict],
                    colorbar: tuple[LinearColorMapper, str, dict] | None,
                    tooltips: list[tuple[str, str]], graticule_labels: bool = False) -> Plot:
    """One map pane: image renderers (``dict(field=..., mapper=..., alpha=...,
    source=...)``) from the shared view source, footprint, graticule (labelled when
    ``graticule_labels``: every text costs paint time), warp lattice, measure and cursor
    overlays, a colour bar, km axes, the linked crosshair and the hover."""
    p = _plot(shared.x_range, shared.y_range, title, f"csm2map-{name}",
              ("map x (km)", "map y (km)"), shared.km)
    hovered = []
    for r in renderers:
        glyph = Image(image=r["field"], x="x", y="y", dw="dw", dh="dh",
                      color_mapper=r["mapper"], global_alpha=r.get("alpha", 1.0))
        own = shared.own_source() if r.get("own") else None
        renderer = p.add_glyph(own or r.get("source", shared.source), glyph,
                               name=r.get("name"), visible=r.get("visible", True))
        if own is not None:
            follow = js(FOLLOW_JS, src=shared.source, dst=own, r=renderer)
            shared.source.js_on_change("data", follow)
            renderer.js_on_change("visible", follow)
            shared.follow.append(follow)
        if r.get("name") not in ("saturated", "swipe"):  # overlays: the pane's image answers
            hovered.append(renderer)
    lines = [(shared.graticule, MultiLine(xs="xs", ys="ys", line_color="#e0c000",
                                          line_alpha=0.45, line_width=1), "graticule")]
    if graticule_labels:
        lines.append((shared.graticule_labels,
                      Text(x="x", y="y", text="text", text_font_size="9px",
                           text_color="#b09000"), "graticule-labels"))
    lines += [
        (shared.footprint, MultiLine(xs="xs", ys="ys", line_color="#00e5ff", line_width=2),
         "footprint"),
        (shared.measure, Line(x="x", y="y", line_color="#ff00ff", line_width=2), "measure"),
        (shared.measure, Scatter(x="x", y="y", marker="circle", size=7, fill_color="#ff00ff",
                                 line_color="#ffffff"), "measure-points"),
        # Hollow: at 1:1 the marked pixel stays visible inside it.
        (shared.cursor, Scatter(x="x", y="y", marker="square", size=22, line_width=2,
                                fill_alpha=0.0, line_color="#ff2d2d"), "cursor")]
    for source, glyph, glyph_name in lines:
        shared.overlay(source, p.add_glyph(source, glyph, name=glyph_name))
    if colorbar is not None:
        mapper, ctitle, kw = colorbar
        p.add_layout(_colorbar(mapper, ctitle, **kw), "right")
    hover = HoverTool(renderers=hovered, tooltips=tooltips, formatters=shared.formatters())
    _tools(p, CrosshairTool(overlay=list(shared.spans)), hover)
    shared.figures[name] = p
    shared.hovers[name] = hover
    return p


def add_lattice(fig: Plot, shared: MapFigures) -> None:
    """The coarse-grid / warp-tile lines (a difference pane's optional overlay)."""
    shared.overlay(shared.lattice, fig.add_glyph(
        shared.lattice, MultiLine(xs="xs", ys="ys", line_color="#6a3d9a", line_alpha=0.7,
                                  line_width=1), name="lattice"))


def class_colorbar(colors: tuple[str, ...]) -> tuple[LinearColorMapper, str, dict]:
    """The mask pane's colour bar: one labelled swatch per class (no data left out)."""
    names = {i: _CLASS_LABELS[i] for i in range(1, len(colors))}
    mapper = LinearColorMapper(palette=list(colors[1:]), low=0.5, high=len(colors) - 0.5)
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
    p.add_glyph(overlays["cursor"], Scatter(x="x", y="y", marker="square", size=22,
                                            line_width=2, fill_alpha=0.0,
                                            line_color="#ff2d2d"))
    p.add_layout(_colorbar(mapper, "DN"), "right")
    fx = pixel_formatter(0.0, 1.0, samples, 1)
    fy = pixel_formatter(0.0, 1.0, lines, 1)
    hover = HoverTool(renderers=[img], tooltips=[("ISIS sample", "$x{custom}"),
                                                 ("ISIS line", "$y{custom}"),
                                                 ("raw DN", "@raw{custom}")],
                      formatters={"$x": fx, "$y": fy, "@raw": dn_formatter(0)})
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


def message_label(text: str) -> Label:
    """A pane's own message (why it shows nothing)."""
    return Label(x=10, y=40, x_units="screen", y_units="screen", text=text,
                 text_font_size="12px", text_color="#555555", name="message")


def style_theme(fig: Plot, dark: bool) -> None:
    """Colours of a pane for the page's theme."""
    if not dark:
        return
    fg, bg = "#d0d0d0", "#1e1e1e"
    fig.background_fill_color = bg
    fig.border_fill_color = bg
    fig.outline_line_color = "#444444"
    fig.title.text_color = fg
    for axis in (*fig.below, *fig.left):
        if isinstance(axis, LinearAxis):
            for part in ("axis_line_color", "major_tick_line_color", "minor_tick_line_color",
                         "major_label_text_color", "axis_label_text_color"):
                setattr(axis, part, fg)
    for bar in fig.right:
        if isinstance(bar, ColorBar):
            bar.background_fill_color = bg
            bar.major_label_text_color = fg
            bar.title_text_color = fg


# --------------------------------------------------------------------------- JavaScript

#: The page's state for the map panes, shared by the callbacks below.
_STATE = "const st = window.__csm2map ??= {events: {}, seq: 0, t: 0, timer: null};\n"

#: The pane in front: the one maximised, else the csm2map pane.
_LEAD = "const fig = figs[lead.data.name[0]] ?? figs['csm2map'];\n"

#: On a size change of the pane in front (and after Reset, and when the server asks to
#: go somewhere): keep the centre and the metres per screen pixel that fits the current
#: ranges, equal along x and y.
EQUAL_SCALE_JS = _STATE + _LEAD + """
if (cb_obj && cb_obj.inner_width !== undefined && cb_obj !== fig) return;
const w = fig.inner_width, h = fig.inner_height;
if (!(w > 0 && h > 0)) return;
const xr = fig.x_range, yr = fig.y_range;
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

#: How long (ms) the map panes wait for the view just asked for before they paint the
#: old images at the new place (``VIEW_JS``).
HOLD_MS = 120

#: The map panes' views stop painting until the view just asked for arrives
#: (``SHOWN_JS`` lets them go) or ``HOLD_MS`` have passed: their next paint then shows
#: the new images. Before, every pan or zoom first painted the old images zoomed or
#: moved, ~100 ms for the five panes at 1920 x 1080 (measured), and the new view, come
#: meanwhile, waited behind that paint. A view that is slow to come (a live one) or that
#: the server does not send (the same pixels) is drawn from the old images as before.
_HOLD = """
const hold = () => {
  if (st.held || typeof Bokeh === 'undefined' || !Bokeh.index) return;
  st.held = [];
  for (const f of Object.values(figs)) {
    for (const v of Bokeh.index.find(f)) {
      if (typeof v.pause === 'function') { v.pause(); st.held.push(v); }
    }
  }
  st.release = () => {
    const views = st.held;
    st.held = null;
    clearTimeout(st.hold_timer);
    if (views) for (const v of views) v.unpause();
  };
  st.hold_timer = setTimeout(st.release, HOLD_MS);
};
""".replace("HOLD_MS", str(HOLD_MS))

#: Tell the server what the pane in front shows: at once on the first range or size
#: change (a microtask, so that a zoom's start and end of both ranges go as one), and
#: again 30 ms after the last change of a burst (a zoom's wheel clicks) unless that view
#: was asked already; with the time of the change. The map panes wait for it (``_HOLD``).
VIEW_JS = _STATE + _HOLD + """
st.t = performance.now();
if (st.timer) clearTimeout(st.timer);
st.timer = null;
if (st.panning) {  // a drag: one request when it ends, not one per pause
  st.burst = false;
  return;
}
const send = () => {
""" + _LEAD + """
  const w = fig.inner_width, h = fig.inner_height;
  if (!(w > 0 && h > 0)) return;
  const v = [fig.x_range.start, fig.x_range.end, fig.y_range.start, fig.y_range.end, w, h];
  if (st.sent && v.every((x, i) => x === st.sent[i])) return;
  st.sent = v;
  const seq = ++st.seq;
  st.events[seq] = st.t;
  msg.data = {x0: [v[0]], x1: [v[1]], y0: [v[2]], y1: [v[3]], w: [w], h: [h], seq: [seq]};
  hold();
};
if (!st.burst) queueMicrotask(send);
st.burst = true;
st.timer = setTimeout(() => { st.timer = null; st.burst = false; send(); }, 30);
"""

#: A drag on any map pane: views are asked for when it ends (``VIEW_JS`` waits), so that
#: the page does not receive, colour and paint the views it passed through.
PAN_START_JS = _STATE + "st.panning = true;\n"
PAN_END_JS = _STATE + """
st.panning = false;
report.execute(cb_obj);
swipe.execute(cb_obj);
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

#: When a view's images arrive: once drawn, report how long after the user's range
#: change that asked for it they are on screen (views the server pushed on its own,
#: after a setting, carry seq 0 and are not timed).
SHOWN_JS = _STATE + """
if (st.release) st.release();  // the map panes paint again (see _HOLD)
const seq = cb_obj.data.seq[0];
const t0 = st.events[seq];
st.shown = {seq: seq, t: performance.now()};
if (!(seq > 0) || t0 === undefined) return;
delete st.events[seq];
requestAnimationFrame(() => setTimeout(() => {
  const ms = performance.now() - t0;
  st.shown.ms = ms;
  probe.data = {seq: [seq], ms: [ms]};
}, 0));
"""

#: The A/B swipe: the reference everywhere, csm2map left of the divider (a fraction of
#: the frame, kept across pans and zooms; dragged by the user); put together here from
#: the shared source's columns, when they change, when the divider moves and after a
#: pan or zoom. The fraction goes to the server (for links) when a drag ends. A zoom
#: changes a range's start and end and the divider follows: the image is put together
#: once for all of them (a microtask, before the page paints).
SWIPE_JS = _STATE + """
const sw = window.__csm2map_swipe ??= {f: null, setting: false, queued: false};
if (sw.f === null) sw.f = state.data.f[0];
if (cb_obj === state) sw.f = state.data.f[0];
const xr = fig.x_range, span_w = xr.end - xr.start;
if (cb_obj === span) {
  if (sw.setting) return;  // moved below, to follow the frame
  sw.f = Math.min(1, Math.max(0, (span.location - xr.start) / span_w));
  clearTimeout(sw.timer);
  sw.timer = setTimeout(() => { msg.data = {f: [sw.f]}; }, 150);
} else if (st.panning && cb_obj !== src) {
  return;
} else {
  sw.setting = true;
  span.location = xr.start + sw.f * span_w;
  sw.setting = false;
}
if (!active.data.on[0] || sw.queued) return;
sw.queued = true;
queueMicrotask(() => {
  sw.queued = false;
  const d = src.data, csm = d.csm[0], ref = d.ref[0];
  if (!csm || !ref || !csm.shape || !ref.shape || csm.length !== ref.length) return;
  const h = csm.shape[0], w = csm.shape[1];
  const cut = Math.max(0, Math.min(w, Math.round((span.location - d.x[0]) / d.dw[0] * w)));
  const out = new ref.constructor(ref);
  for (let r = 0; r < h; r++) {
    const o = r * w;
    for (let c = 0; c < cut; c++) out[o + c] = csm[o + c];
  }
  ab.data = {ab: [out], x: d.x, y: d.y, dw: d.dw, dh: d.dh, seq: [0]};
});
"""

#: An often hidden image's own source (``MapFigures.own_source``) takes the shared
#: source's columns (the same arrays, not copies) while its renderer ``r`` is shown: when
#: the view changes, when the renderer is shown, and once when the page is ready.
FOLLOW_JS = """
if (!r.visible) return;
const d = src.data;
if (dst.__from === d) return;
dst.__from = d;
dst.data = {...d};
"""

#: Five changes to how BokehJS paints, none changing what it draws (measured: half of
#: the page's time per pan or zoom, with five map panes):
#: - it rewrites each renderer's position style sheet at every paint, same text or not,
#:   and every rewrite makes the page recompute the pane's styles at the next CSS read;
#:   BokehJS reads CSS for every colour, font and alpha of every text, line and fill it
#:   draws. A rewrite of the same text is skipped.
#: - a glyph renderer's sheet places its (empty) element over the glyph's screen extent,
#:   which every pan or zoom moves: 25 rewrites per view here, each one more style
#:   recomputation. Glyphs are drawn on the canvas and hit-tested from their data, so
#:   these elements are hidden once and never placed.
#: - those CSS reads (ten per text drawn: each tick label of each axis) are one
#:   getComputedStyle lookup each; BokehJS sets no CSS variable while it paints, so
#:   each element's values are read once per task (a repaint of the six plots after a
#:   zoom: 31 -> 25 ms, measured in the page).
#: - the colour mappers (all linear, with fixed low and high) told their colour bars at
#:   every image mapped that their range may have changed (46 ms of the page's time per
#:   view, profiled): they say it when it has. Their per-pixel loop is written out (the
#:   same index arithmetic and clamping as BokehJS's; tests/test_viewer_browser.py
#:   compares the two). BokehJS then turns every pixel's colour into bytes one byte at
#:   a time (a third of the mapping's time, profiled); here the palette is put in byte
#:   order once, so the mapped colours are the bytes. Those bytes go onto the image's
#:   canvas as they are, without first reading the canvas's old pixels back.
#: - after each paint of the pane under the pointer, the hover tool looks again at what
#:   is under it and redraws its tooltip (a forced page layout, ~20 ms), inside that
#:   paint: that look is put 150 ms after the last paint of a row (the zoomed old
#:   images, then the new ones), so that it delays neither the new view's arrival nor
#:   its paint. Pointer moves are answered at once, as before.
BOKEH_SPEED_JS = """
if (window.__csm2map_speed) return;
window.__csm2map_speed = true;
const mod = (name) => { try { return Bokeh.require(name); } catch (e) { return null; } };
const dom = mod('core/dom'), canvas = mod('models/plots/plot_canvas');
const hover = mod('models/tools/inspectors/hover_tool');
const visual = mod('core/visuals/visual');
const linear = mod('models/mappers/linear_color_mapper');
const props = visual && visual.VisualProperties && visual.VisualProperties.prototype;
if (props && typeof props._get_css_value === 'function') {
  let css = null;
  props._get_css_value = function (name) {
    if (css === null) {
      css = new Map();
      queueMicrotask(() => { css = null; });
    }
    const el = this.obj.el;
    let values = css.get(el);
    if (values === undefined) {
      values = {style: getComputedStyle(el), seen: new Map()};
      css.set(el, values);
    }
    const key = this.css_prefix + name;
    let value = values.seen.get(key);
    if (value === undefined) {
      value = values.style.getPropertyValue(key);
      values.seen.set(key, value);
    }
    return value;
  };
}
const sheet = dom && dom.InlineStyleSheet && dom.InlineStyleSheet.prototype;
if (sheet && typeof sheet._update === 'function') {
  const update = sheet._update;
  sheet._update = function (css) {
    if (this.el.textContent !== css) update.call(this, css);
  };
}
const glyph = mod('models/renderers/glyph_renderer');
const glyphs = glyph && glyph.GlyphRendererView && glyph.GlyphRendererView.prototype;
if (glyphs && typeof glyphs.update_position === 'function') {
  glyphs.update_position = function () {
    if (this.__csm2map_hidden) return;
    this.__csm2map_hidden = true;
    this.position.replace(':host { display: none; }');
  };
}
const plot = canvas && canvas.PlotView && canvas.PlotView.prototype;
const mapper = linear && linear.LinearColorMapper && linear.LinearColorMapper.prototype;
if (mapper && typeof mapper._v_compute === 'function') {
  const v_compute = mapper._v_compute;
  mapper._v_compute = function (data, values, palette, colors) {
    if (this.domain.length != 0 || this.low == null || this.high == null) {
      return v_compute.call(this, data, values, palette, colors);
    }
    const {nan_color} = colors;
    const low_color = colors.low_color ?? palette[0];
    const high_color = colors.high_color ?? palette[palette.length - 1];
    const old = this._scan_data, s = this.scan(data, palette.length);
    this._scan_data = s;
    if (old == null || old.min !== s.min || old.max !== s.max
        || old.norm_factor !== s.norm_factor || old.normed_interval !== s.normed_interval) {
      this.metrics_change.emit();
    }
    const n = palette.length, {min, max, norm_factor, normed_interval} = s;
    for (let i = 0, end = data.length; i < end; i++) {
      const d = data[i];
      if (isNaN(d)) {
        values[i] = nan_color;
        continue;
      }
      let k = n - 1;  // value_to_index: the top of the range is the last colour
      if (d != max) {
        k = Math.floor((d - min) * norm_factor / normed_interval);
        k = k < -1 ? -1 : (k > n ? n : k);
      }
      values[i] = k < 0 ? low_color : (k >= n ? high_color : palette[k]);
    }
  };
}
const cmap = mod('models/mappers/color_mapper');
const platform = mod('core/util/platform'), nd = mod('core/util/ndarray');
if (mapper && cmap && cmap.convert_to_uint32_palette && platform && platform.is_little_endian
    && nd && !Object.getOwnPropertyDescriptor(mapper, 'rgba_mapper')) {
  // (a BokehJS whose linear mapper has an rgba_mapper of its own keeps it: this one
  // stands in for ColorMapper's only.) 0xRRGGBBAA -> the uint32 whose little-endian
  // bytes are R, G, B, A
  const bytes = (c) => (((c & 0xff) << 24) | ((c & 0xff00) << 8) | ((c >>> 8) & 0xff00)
                        | (c >>> 24)) >>> 0;
  Object.defineProperty(mapper, 'rgba_mapper', {configurable: true, get() {
    const self = this;
    const palette = cmap.convert_to_uint32_palette(this.palette).map(bytes);
    const colors = this._colors(cmap.convert_to_uint32_color);
    for (const k of Object.keys(colors)) {
      if (typeof colors[k] === 'number') colors[k] = bytes(colors[k]);
    }
    return {
      v_compute(xs) {
        const per = nd.is_NDArray(xs) && xs.dimension == 3 ? xs.shape[2] : 1;
        const values = new Uint32Array(xs.length / per);
        self._v_compute(xs, values, palette, colors);
        return new Uint8ClampedArray(values.buffer);
      },
    };
  }});
}
const image = mod('models/glyphs/image_base');
const images = image && image.ImageBaseView && image.ImageBaseView.prototype;
if (images && typeof images._set_image_data_from_buffer === 'function'
    && typeof images._get_or_create_canvas === 'function') {
  const set_image = images._set_image_data_from_buffer;
  images._set_image_data_from_buffer = function (i, buf8) {
    const w = this.image_width[i], h = this.image_height[i];
    if (!(buf8 instanceof Uint8ClampedArray && w > 0 && h > 0 && buf8.length === 4 * w * h)) {
      return set_image.call(this, i, buf8);
    }
    const canvas = this._get_or_create_canvas(i);
    const ctx = canvas.getContext('2d', {willReadFrequently: true});
    ctx.putImageData(new ImageData(buf8, w, h), 0, 0);
    this.image_data[i] = canvas;
  };
}
const tool = hover && hover.HoverToolView && hover.HoverToolView.prototype;
if (plot && tool && typeof plot._actual_paint === 'function'
    && typeof tool._inspect === 'function') {
  let painting = 0;
  const paint = plot._actual_paint;
  plot._actual_paint = function (...a) {
    painting++;
    try { return paint.apply(this, a); } finally { painting--; }
  };
  const inspect = tool._inspect;
  tool._inspect = function (...a) {
    if (!painting) {
      clearTimeout(this.__csm2map_later);
      this.__csm2map_later = null;
      return inspect.apply(this, a);
    }
    clearTimeout(this.__csm2map_later);
    this.__csm2map_later = setTimeout(() => {
      this.__csm2map_later = null;
      if (this.model.active && this._current_sxy != null) inspect.apply(this, this._current_sxy);
    }, 150);
  };
}
"""

#: Keyboard shortcuts: keys typed outside text inputs go to the server (``keys``).
KEYS_JS = """
if (window.__csm2map_keys) return;
window.__csm2map_keys = true;
document.addEventListener('keydown', (e) => {
  if (e.ctrlKey || e.metaKey || e.altKey) return;
  const t = e.composedPath()[0];
  if (t && (t.isContentEditable || ['INPUT', 'TEXTAREA', 'SELECT'].includes(t.tagName))) return;
  if (!allowed.includes(e.key)) return;
  const n = (keys.data.n && keys.data.n.length) ? keys.data.n[0] + 1 : 1;
  keys.data = {key: [e.key], n: [n]};
});
"""

#: A click on a checkbox's label toggles it (Panel draws the label as a div beside the
#: box, which a click did not reach).
LABEL_CLICK_JS = """
if (window.__csm2map_labels) return;
window.__csm2map_labels = true;
document.addEventListener('click', (e) => {
  const t = e.composedPath()[0];
  if (!t || !t.classList || !t.classList.contains('bk-label')) return;
  const box = t.previousElementSibling;
  if (box && box.tagName === 'INPUT' && box.type === 'checkbox' && !box.disabled) box.click();
});
"""

#: A tap on a map pane (the measure tool uses them).
TAP_JS = """
const n = (msg.data.n && msg.data.n.length) ? msg.data.n[0] + 1 : 1;
msg.data = {x: [cb_obj.x], y: [cb_obj.y], n: [n]};
"""


def js(code: str, **args: Any) -> CustomJS:
    """A CustomJS callback with ``args``."""
    return CustomJS(args=args, code=code)
