"""The viewer's page: the sidebar of settings, the status and message lines, the panes
and the tables, from the parts it is given.

The page is the window (no fixed width): the sidebar keeps 270 px (and folds away with
its button), the panes share the rest in a grid that grows with the window, and the
tables below keep their height, so that at 1280 x 800 every pane, colour bar, column
and title is on screen. Every line above the panes has a fixed height: a message
coming or going does not move the panes (which would change the view). One pane can
be maximised; the others then leave the grid.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import panel as pn

from .statistics import CSS

if TYPE_CHECKING:
    from .ab import ABCompare
    from .data import ViewerData
    from .downloads import Downloads
    from .hotspot_list import HotspotList
    from .mapview import MapView
    from .measure import MeasureTool
    from .overlays import Overlays
    from .raw_pane import RawPane
    from .scales import DifferenceScale, GreyStretch
    from .settings import ComparisonSettings, SettingsPanel
    from .shortcuts import Shortcuts
    from .statistics import Histogram, StatisticsPanel
    from .tracker import PointerTracker

__all__ = ["Page", "SIDEBAR_WIDTH", "LOWER_HEIGHT"]

SIDEBAR_WIDTH = 270
LOWER_HEIGHT = 214
_LINE = {"white-space": "nowrap", "overflow": "hidden", "text-overflow": "ellipsis",
         "font-size": "12px"}
_DARK = {"background-color": "#1e1e1e", "color": "#d0d0d0"}


class Page:
    """The Panel objects of one session's page (``root`` is what is served)."""

    def __init__(self, *, data: ViewerData, settings: SettingsPanel,
                 comparison: ComparisonSettings, stretch: GreyStretch,
                 diff_scale: DifferenceScale, overlays: Overlays, ab: ABCompare | None,
                 raw: RawPane, map_view: MapView, stats: StatisticsPanel,
                 histogram: Histogram, hotspots: HotspotList, measure: MeasureTool,
                 tracker: PointerTracker, downloads: Downloads, shortcuts: Shortcuts,
                 errors: Any, dark: bool = False) -> None:
        self.map_view = map_view
        theme = _DARK if dark else {}
        # No busy spinner: its class changes re-lay-out the whole page in BokehJS (two
        # 200-400 ms passes per view, measured); the status line says what runs.
        status = pn.pane.HTML(map_view.param.status, css_classes=["csm2map-status"],
                              styles={**_LINE, **theme}, margin=(2, 6), height=20,
                              sizing_mode="stretch_width")
        message = pn.pane.HTML(errors, css_classes=["csm2map-error"],
                               styles={**_LINE, "color": "#a40000"}, margin=(0, 6),
                               height=18, sizing_mode="stretch_width")
        toggle = pn.widgets.Button(label="☰", width=34, height=26, margin=(0, 2),
                                   css_classes=["csm2map-sidebar-toggle"],
                                   description="Show or hide the settings")
        theme_button = pn.widgets.Button(label="light" if dark else "dark", width=54,
                                         height=26, margin=(0, 2),
                                         css_classes=["csm2map-theme"],
                                         description="Reload the page in the other theme")
        theme_button.js_on_click(code="""
const u = new URL(window.location.href);
u.searchParams.set('theme', u.searchParams.get('theme') === 'dark' ? 'light' : 'dark');
window.location.href = u.toString();
""")
        header = pn.Row(toggle, status, theme_button, sizing_mode="stretch_width", height=26,
                        margin=0)
        self.panes: dict[str, pn.Column] = {}
        figures = dict(map_view.figures)
        if raw.fig is not None:
            figures["raw"] = raw.fig
        for name, fig in figures.items():
            # A Column around the plot: Panel's Bokeh pane does not show again once hidden.
            self.panes[name] = pn.Column(
                pn.pane.Bokeh(fig, sizing_mode="stretch_both", margin=0),
                sizing_mode="stretch_both", min_height=120, margin=1,
                css_classes=["csm2map-pane", f"csm2map-{name.replace('/', '').lower()}"])
        self.grid = pn.GridBox(*self.panes.values(), ncols=self._cols(len(self.panes)),
                               sizing_mode="stretch_both", margin=0)
        tabs = []
        if data.reference is not None:
            tabs += [("Statistics", pn.Column(stats, scroll=True, sizing_mode="stretch_both",
                                              margin=0)),
                     ("Hotspots", hotspots),
                     ("Histogram", histogram)]
        tabs += [("Measure", measure)]
        # dynamic: a tab's models are made when it is first shown (a faster first page;
        # and Bokeh's DataTable fails to render in a tab made hidden).
        self.tabs = pn.Tabs(*tabs, sizing_mode="stretch_both", margin=0, dynamic=True,
                            css_classes=["csm2map-tabs"])
        names = [t[0] for t in tabs]

        def shown(event) -> None:
            histogram.shown = names[event.new] == "Histogram"
            if histogram.shown:
                histogram.view_changed(map_view.result)

        histogram.shown = False
        self.tabs.param.watch(shown, "active")
        lower = pn.Row(pn.Column(tracker, width=290, scroll=True, margin=0),
                       self.tabs, height=LOWER_HEIGHT, sizing_mode="stretch_width", margin=0,
                       css_classes=["csm2map-lower"])
        main = pn.Column(header, message, self.grid, lower, sizing_mode="stretch_both",
                         margin=0, styles=theme)
        self.sidebar = self._sidebar(data, settings, comparison, stretch, diff_scale,
                                     overlays, ab, raw, map_view, downloads, shortcuts, theme)
        toggle.on_click(lambda _e: setattr(self.sidebar, "visible", not self.sidebar.visible))
        # The page is the window: panes share what is left after the sidebar and the
        # tables (fractional pixels of the grid must not make a scroll bar).
        self.root = pn.Row(self.sidebar, main, sizing_mode="stretch_both",
                           styles={"height": "100vh", "overflow": "hidden", **theme}, margin=0)
        map_view.param.watch(lambda e: self.focus(None if e.new == "none" else e.new), "focus")
        if map_view.focus != "none":
            self.focus(map_view.focus)

    @staticmethod
    def _sidebar(data, settings, comparison, stretch, diff_scale, overlays, ab, raw,
                 map_view, downloads, shortcuts, theme) -> pn.Column:
        w = pn.widgets
        about = [pn.pane.HTML(f"<small>{m}</small>", css_classes=["csm2map-alert"],
                              styles={"color": "#8a5a00"}, margin=(0, 6))
                 for m in data.messages]
        about += [pn.pane.HTML(f"<small>{n}</small>", css_classes=["csm2map-note"],
                               styles={"color": "#666"}, margin=(0, 6)) for n in data.notes]
        panes = [p for p in ("none", *map_view.panes(), *(["raw"] if raw.fig is not None
                                                           else []))]
        map_view.param.focus.objects = [*panes, *[p for p in map_view.param.focus.objects
                                                  if p not in panes]]
        view = [comparison,
                w.RadioButtonGroup.from_param(map_view.param.image_reduction, name="Zoomed out",
                                              css_classes=["csm2map-reduction"],
                                              sizing_mode="stretch_width", margin=(2, 6)),
                stretch, diff_scale, overlays,
                w.Select.from_param(map_view.param.focus, name="Maximise pane",
                                    css_classes=["csm2map-focus"], sizing_mode="stretch_width",
                                    margin=(2, 6))]
        cards = [("csm2map settings", [settings], False),
                 ("Comparison and display", view, False)]
        if ab is not None:
            cards.append(("A/B", [ab], False))
        if raw.fig is not None:
            cards.append(("Raw cube", [raw], True))
        cards += [("Export", [downloads], False), ("Keyboard shortcuts", [shortcuts], True)]
        if about:
            cards.insert(0, ("About this comparison", about, False))
        column = pn.Column(
            *[pn.Card(*items, title=title, collapsed=collapsed, sizing_mode="stretch_width",
                      margin=(2, 2), header_background="#f0f0f0" if not theme else "#333",
                      styles=theme, css_classes=[f"csm2map-card-{title.split()[0].lower()}"])
              for title, items, collapsed in cards],
            width=SIDEBAR_WIDTH, scroll=True, sizing_mode="stretch_height", margin=0,
            css_classes=["csm2map-sidebar"], styles=theme, stylesheets=[CSS])
        return column

    @staticmethod
    def _cols(n: int) -> int:
        return 3 if n > 2 else max(1, n)

    def focus(self, name: str | None) -> None:
        """Show one pane alone (``None``: all of them); the others leave the grid, so
        that the one shown gets the grid's whole area."""
        shown = [p for n, p in self.panes.items() if name is None or n == name] \
            or list(self.panes.values())
        self.grid.ncols = self._cols(len(shown))
        self.grid.objects = shown
