"""The viewer's page: the sidebar of settings, the status line, the panes and the tables.

The page is the window (no fixed width): the sidebar keeps 290 px, the panes share the
rest in a grid that grows with the window, and the tables below keep their height, so
that at 1280 x 800 every pane and colour bar is on screen and at 1600 x 1000 tracking
and statistics are too.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import panel as pn
from bokeh.models import DataTable, NumberFormatter, TableColumn

if TYPE_CHECKING:
    from .app import Csm2MapViewer

__all__ = ["Page", "sidebar"]

_SHAPE_CHOICES = ("auto", "ellipsoid", "DEM file")
# Panel >= 1.9 calls a widget's title `label` (`name` is deprecated there).
_LABEL = "label" if "label" in pn.widgets.Select.param else "name"
_FULL = {"sizing_mode": "stretch_width", "margin": (2, 6)}
_CSS = """
.csm2map-table {border-collapse: collapse; font-size: 11px; line-height: 1.2;}
.csm2map-table th {text-align: left; font-weight: normal; color: #555; padding: 0 8px 0 0;
                   white-space: nowrap;}
.csm2map-table td {text-align: right; padding: 0 4px; font-variant-numeric: tabular-nums;
                   white-space: nowrap;}
.csm2map-table tr:first-child th {font-weight: bold; color: #222;}
"""


def _shape_choice(shape_model: str) -> str:
    return shape_model if shape_model in ("auto", "ellipsoid") else "DEM file"


def _shape_widgets(app: Csm2MapViewer) -> list[Any]:
    """Shape model: a choice, and a DEM path when the choice is "DEM file"."""
    w = pn.widgets
    choice = w.Select(**{_LABEL: "Shape model"}, options=list(_SHAPE_CHOICES),
                      value=_shape_choice(app.shape_model), **_FULL)
    dem = w.TextInput(**{_LABEL: "DEM cube"}, placeholder="/path/to/dem.cub",
                      value="" if choice.value != "DEM file" else app.shape_model,
                      visible=choice.value == "DEM file", **_FULL)

    def from_widgets(event=None) -> None:
        dem.visible = choice.value == "DEM file"
        if choice.value != "DEM file":
            app.shape_model = choice.value
        elif dem.value.strip():
            app.shape_model = dem.value.strip()

    def from_app(event) -> None:
        choice.value = _shape_choice(app.shape_model)
        if choice.value == "DEM file":
            dem.value = app.shape_model

    choice.param.watch(from_widgets, "value")
    dem.param.watch(from_widgets, "value")
    app.param.watch(from_app, "shape_model")
    return [choice, dem]


def _tolerance_widget(app: Csm2MapViewer) -> pn.widgets.FloatInput:
    """A tolerance input without bounds: what is typed is checked (``set_tolerance``)
    and a refused value goes back to the one in use."""
    widget = pn.widgets.FloatInput(**{_LABEL: "Tolerance (DN)"}, value=app.tolerance, step=0.5,
                                   css_classes=["csm2map-tolerance"],
                                   disabled=app.data.reference is None, **_FULL)

    def typed(event) -> None:
        if event.new == app.tolerance:
            return
        if event.new is None or not app.set_tolerance(event.new):
            widget.value = app.tolerance

    widget.param.watch(typed, "value")
    app.param.watch(lambda e: setattr(widget, "value", e.new), "tolerance")
    return widget


def _limits(lo: Any, hi: Any) -> pn.Row:
    w = pn.widgets
    return pn.Row(w.FloatInput.from_param(lo, name="black (DN)", sizing_mode="stretch_width"),
                  w.FloatInput.from_param(hi, name="white (DN)", sizing_mode="stretch_width"),
                  sizing_mode="stretch_width")


def _is(mode: str, wanted: str) -> bool:
    return mode == wanted


def sidebar(app: Csm2MapViewer) -> tuple[pn.Column, dict[str, Any]]:
    """The settings column and its widgets that others look at (tolerance, downloads)."""
    w, p = pn.widgets, app.param
    off = app.data.projector is None
    no_ref = app.data.reference is None
    tolerance = _tolerance_widget(app)
    settings = [
        w.Select.from_param(p.interp, name="Interpolation", disabled=off,
                            css_classes=["csm2map-interp"], **_FULL),
        w.Select.from_param(p.step, name="Coarse-grid step (px)", disabled=off, **_FULL),
        w.Checkbox.from_param(p.dense, name="Dense (every pixel exact)",
                              css_classes=["csm2map-dense"], disabled=off),
        w.Checkbox.from_param(p.clip_to_footprint, name="Clip to footprint",
                              css_classes=["csm2map-clip"],
                              disabled=off or not app.data.has_footprint),
        *_shape_widgets(app),
    ]
    display = [
        tolerance,
        w.RadioButtonGroup.from_param(p.image_reduction, name="Zoomed out",
                                      css_classes=["csm2map-reduction"], **_FULL),
        w.Select.from_param(p.stretch_mode, name="Grey stretch", **_FULL),
        w.RadioButtonGroup.from_param(p.stretch_scope, name="Stretch from", **_FULL),
        _limits(p.stretch_lo, p.stretch_hi),
        w.Select.from_param(p.diff_scale, name="Difference scale", **_FULL),
        w.FloatInput.from_param(p.diff_span, name="± DN", step=0.5, **_FULL),
        w.Checkbox.from_param(p.mark_saturated, name="Mark saturated (green)"),
        w.Checkbox.from_param(p.show_footprint, name="Footprint overlay",
                              css_classes=["csm2map-footprint"],
                              disabled=not app.data.has_footprint),
        w.Checkbox.from_param(p.show_graticule, name="Lat/lon grid"),
    ]
    compare = [
        w.RadioButtonGroup.from_param(p.ab_mode, name="A/B", css_classes=["csm2map-ab"],
                                      disabled=no_ref, **_FULL),
        w.FloatSlider.from_param(p.swipe_position, name="Swipe", step=0.01,
                                 visible=pn.bind(_is, p.ab_mode, "swipe"), **_FULL),
        w.IntSlider.from_param(p.blink_ms, name="Blink period (ms)", step=50,
                               visible=pn.bind(_is, p.ab_mode, "blink"), **_FULL),
        w.Select.from_param(p.focus, name="Maximise pane", css_classes=["csm2map-focus"],
                            **_FULL),
    ]
    raw = [w.Select.from_param(p.raw_stretch_mode, name="Raw stretch", **_FULL),
           _limits(p.raw_lo, p.raw_hi)]
    reason = app.export_reason() if off or no_ref else ""
    geotiff = w.FileDownload(callback=app.geotiff_file, filename="csm2map_difference_mask.tif",
                             label="Difference + mask + saturation (GeoTIFF)", embed=False,
                             disabled=bool(reason), css_classes=["csm2map-geotiff"], **_FULL)
    png = w.FileDownload(callback=app.png_file, filename="csm2map_view.png",
                         label="View (PNG)", embed=False, disabled=off,
                         css_classes=["csm2map-png"], **_FULL)
    export = [geotiff, png]
    if reason:
        export.append(pn.pane.HTML(f"<small>{reason}</small>", **_FULL))
    column = pn.Column(
        "#### csm2map settings", *settings,
        "#### Comparison and display", *display,
        "#### A/B and panes", *compare,
        "#### Raw cube", *raw,
        "#### Export", *export,
        width=290, scroll=True, sizing_mode="stretch_height", margin=0,
        css_classes=["csm2map-sidebar"])
    return column, {"tolerance": tolerance, "geotiff": geotiff, "png": png}


def _hotspot_table(app: Csm2MapViewer) -> DataTable:
    return DataTable(source=app.hot_source, index_position=None, height=200,
                     sizing_mode="stretch_width", columns=[
                         TableColumn(field="kind", title="kind", width=90),
                         TableColumn(field="sample", title="ISIS sample", width=60),
                         TableColumn(field="line", title="line", width=50),
                         TableColumn(field="csm", title="csm2map", width=60,
                                     formatter=NumberFormatter(format="0.000")),
                         TableColumn(field="isis", title=app.data.reference.name, width=70),
                         TableColumn(field="d", title="d (DN)", width=60,
                                     formatter=NumberFormatter(format="+0.000"))])


class Page:
    """The Panel objects of one session's page (``root`` is what is served)."""

    def __init__(self, app: Csm2MapViewer) -> None:
        data = app.data
        # No busy spinner: its class changes re-lay-out the whole page in BokehJS (two
        # 200-400 ms passes per view, measured); the status line says what runs.
        status = pn.pane.HTML(app.param.status, css_classes=["csm2map-status"],
                              styles={"font-size": "12px"}, margin=(2, 6), height=22,
                              sizing_mode="stretch_width")
        quiet = [m for m in data.messages if m.startswith("Footprint overlay off")]
        alerts = [pn.pane.Alert(m, alert_type="warning", margin=(0, 4),
                                styles={"padding": "2px 8px", "font-size": "12px"},
                                sizing_mode="stretch_width")
                  for m in data.messages if m not in quiet]
        notes = [pn.pane.HTML(f"<small>{n}</small>", css_classes=["csm2map-note"],
                              styles={"color": "#666"}, margin=(0, 6))
                 for n in data.notes + quiet]
        error = pn.pane.Alert(app.param.error, alert_type="danger", margin=(0, 4),
                              visible=pn.bind(bool, app.param.error),
                              css_classes=["csm2map-error"], sizing_mode="stretch_width")
        self.panes: dict[str, pn.Column] = {}
        for name in app.map_panes():
            fig = app.raw_fig if name == "raw" else app.figures[name]
            # A Column around the plot: Panel's Bokeh pane does not show again once hidden.
            self.panes[name] = pn.Column(
                pn.pane.Bokeh(fig, sizing_mode="stretch_both", margin=0),
                sizing_mode="stretch_both", min_height=150, margin=2,
                css_classes=["csm2map-pane", f"csm2map-{name.replace('/', '').lower()}"])
        self.grid = pn.GridBox(*self.panes.values(), ncols=self._cols(len(self.panes)),
                               sizing_mode="stretch_both", margin=0)
        self.track = pn.pane.HTML(app.track_text, css_classes=["csm2map-track"],
                                  stylesheets=[_CSS], margin=(0, 6))
        self.stats = pn.pane.HTML(app.stats_text, css_classes=["csm2map-stats"],
                                  stylesheets=[_CSS], margin=(0, 6))
        tabs = []
        if data.reference is not None:
            tabs = [("Hotspots (click: go there)", pn.pane.Bokeh(
                        _hotspot_table(app), sizing_mode="stretch_width")),
                    ("Histogram", pn.pane.Bokeh(app.hist_fig, sizing_mode="stretch_width"))]
        # dynamic: a tab's models are made when it is first shown (a faster first page).
        self.tabs = pn.Tabs(*tabs, sizing_mode="stretch_width", margin=0, dynamic=True)
        self.tabs.param.watch(app.tab_changed, "active")
        lower = pn.Row(
            pn.Column(self.track, width=300, scroll=True, margin=0),
            pn.Column(self.stats, width=400, scroll=True, margin=0),
            *([self.tabs] if tabs else []),
            height=250, sizing_mode="stretch_width", margin=0, css_classes=["csm2map-lower"])
        main = pn.Column(status, *alerts, *notes, error, self.grid, lower,
                         sizing_mode="stretch_both", margin=0)
        side, self.widgets = sidebar(app)
        # The page is the window: panes share what is left after the sidebar and the
        # tables (fractional pixels of the grid must not make a scroll bar).
        self.root = pn.Row(side, main, sizing_mode="stretch_both",
                           styles={"height": "100vh", "overflow": "hidden"}, margin=0)

    @staticmethod
    def _cols(n: int) -> int:
        return 3 if n > 2 else max(1, n)

    def focus(self, name: str | None) -> None:
        """Show one pane alone (``None``: all of them)."""
        for pane_name, pane in self.panes.items():
            pane.visible = name is None or pane_name == name
        self.grid.ncols = self._cols(sum(p.visible for p in self.panes.values()))
