"""The statistics of ``csm2map-compare`` for the whole product and the view, and the
histogram of the differences: two parts of the page.

Both compute off the event loop (the whole product's statistics take seconds on a
large product), in background slots whose threads yield the CPU to the views; a view's
statistics wait a moment, so that a view soon left costs nothing. Each column says
what it waits for or why it is empty, and stops saying "computing" when nothing can be
computed.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Any

import numpy as np
import panel as pn
import param
from bokeh.models import ColumnDataSource
from bokeh.plotting import figure

from .panes import stats_html
from .viewport import whole_grid
from .views import view_stats

if TYPE_CHECKING:
    from .data import ViewerData
    from .jobs import Jobs
    from .product import CompareAs, ProductCache
    from .views import ViewResult

__all__ = ["StatisticsPanel", "Histogram", "STATS_DELAY_S", "HIST_BINS"]

log = logging.getLogger(__name__)

STATS_DELAY_S = 0.4
_BIG_VIEW_PX = 10_000_000  # statistics over more pixels take a second or more
HIST_BINS = 41
CSS = """
.csm2map-table {border-collapse: collapse; font-size: 11px; line-height: 1.25;}
.csm2map-table th {text-align: left; font-weight: normal; color: #555; padding: 0 8px 0 0;
                   white-space: nowrap;}
.csm2map-table td {text-align: right; padding: 0 4px; font-variant-numeric: tabular-nums;
                   white-space: nowrap;}
.csm2map-table tr:first-child th {font-weight: bold; color: #222;}
.csm2map-table tr.note td {color: #8a5a00; font-size: 10px; white-space: normal;
                           text-align: left; max-width: 160px;}
.csm2map-stats-line {font-size: 11px; margin: 0 0 3px 0; color: #333;}
"""


class StatisticsPanel(pn.viewable.Viewer):
    """The statistics table; ``whole`` and ``view`` the statistics dicts (None: not
    known), ``whole_note``/``view_note`` why."""

    whole = param.Dict(default=None, allow_None=True, precedence=-1)
    view = param.Dict(default=None, allow_None=True, precedence=-1)
    whole_note = param.String(default="", precedence=-1)
    view_note = param.String(default="", precedence=-1)
    html = param.String(default="", precedence=-1)

    def __init__(self, data: ViewerData, jobs: Jobs, **params: Any) -> None:
        super().__init__(**params)
        self.data, self.jobs = data, jobs
        self.view_pixels: int | None = None
        self._product: ProductCache | None = None
        self._result: ViewResult | None = None
        self.tolerance = 1.0
        self.compared = ""
        self._render()

    def product_changed(self, product: ProductCache | None, tolerance: float,
                        compare_as: CompareAs, building: bool) -> None:
        """The whole product (None: none, ``building`` or not) and the tolerance."""
        self._product, self.tolerance = product, tolerance
        self.compared = compare_as.describe()
        self.whole = None
        if self.data.reference is None:
            self.whole_note = ""
        elif product is None:
            self.whole_note = "after the exact overview" if building else \
                ("no csm2map product" if self.data.projector is None else
                 "no whole product held: zoom in for every pixel's statistics")
        else:
            self.whole_note = "computing…"
            ref, grid = self.data.reference, self.data.grid

            def work() -> tuple[dict[str, Any], ProductCache]:
                return view_stats(ref, product, whole_grid(grid), tolerance), product

            self.jobs.schedule("whole", work, self._whole_done)
        self._render()

    def _whole_done(self, out: Any, req: int) -> None:
        if isinstance(out, Exception):
            log.warning("whole-product statistics failed: %s", out)
            self.whole_note = f"failed: {out}"
        elif out[1] is self._product:
            self.whole, self.whole_note = out[0], ""
        self._render()

    def view_changed(self, result: ViewResult | None, product: ProductCache | None) -> None:
        """A new view is on the page."""
        self._result = result
        self.view = None
        self.view_pixels = None
        if self.data.reference is None or result is None:
            self.view_note = ""
        elif not result.exact:
            self.view_note = "none from a preview: after the exact overview"
        elif product is None and result.live is None:
            self.view_note = "no csm2map pixels in this view"
        else:
            self.view_note = "computing…"
            ref = self.data.reference
            big = result.viewport.pixels > _BIG_VIEW_PX

            def work() -> tuple[dict[str, Any] | None, ViewResult]:
                return view_stats(ref, product, result.viewport, result.tolerance,
                                  result.live, result.compare_as), result

            self.jobs.schedule("stats", work, self._view_done,
                               delay=STATS_DELAY_S * (3 if big else 1))
        self._render()

    def _view_done(self, out: Any, req: int) -> None:
        if isinstance(out, Exception):
            log.warning("view statistics failed: %s", out)
            self.view_note = f"failed: {out}"
        elif out[1] is self._result:
            stats = out[0]
            self.view = stats
            self.view_pixels = out[1].viewport.pixels if stats is not None else None
            self.view_note = "" if stats is not None and stats["pixels"] else \
                "no pixels to compare"
        self._render()

    def release(self) -> None:
        """Let go of the product and the view (the session ended)."""
        self._product = self._result = None

    def _render(self) -> None:
        if self.data.reference is None:
            self.html = "<i>Statistics need a reference product (--isis).</i>"
            return
        self.html = stats_html(self.whole, self.view, self.data.reference.name, self.tolerance,
                               self.view_pixels, self.view_note, self.whole_note,
                               self.data.grid_check, self.compared)

    def __panel__(self) -> pn.viewable.Viewable:
        return pn.pane.HTML(self.param.html, css_classes=["csm2map-stats"], stylesheets=[CSS],
                            margin=(0, 6))


class Histogram(pn.viewable.Viewer):
    """The differences' histogram: the whole product's (grey bars) and the view's (red
    steps), counted on the same bins (the end bins hold the rest)."""

    def __init__(self, data: ViewerData, jobs: Jobs) -> None:
        super().__init__()
        self.data, self.jobs = data, jobs
        self.source = ColumnDataSource({"left": [], "right": [], "whole": [], "view": []})
        self.fig = self._figure()
        self.edges: np.ndarray | None = None
        self.whole_counts: np.ndarray | None = None
        self.view_counts: np.ndarray | None = None
        self.shown = True  # whether the page shows it (the view's counts wait otherwise)
        self._product: ProductCache | None = None
        self._result: ViewResult | None = None

    def _figure(self):
        f = figure(height=180, sizing_mode="stretch_width", y_axis_type="log",
                   title="Differences (count per bin; the end bins hold the rest)",
                   toolbar_location=None, min_border_left=50, name="csm2map-histogram")
        f.quad(left="left", right="right", bottom=0.5, top="whole", source=self.source,
               fill_color="#bbbbbb", line_color="#888888", legend_label="whole product")
        f.step(x="left", y="view", source=self.source, mode="after",
               line_color="#d7301f", line_width=2, legend_label="view")
        f.legend.label_text_font_size = "10px"
        f.legend.location = "top_left"
        f.xaxis.axis_label = "d = csm2map − reference (DN)"
        f.title.text_font_size = "11px"
        return f

    @staticmethod
    def edges_for(span: float, tolerance: float) -> np.ndarray:
        """The bins: 4 x the colour scale's span (at least the tolerance) each side."""
        r = max(4.0 * span, tolerance, 1e-3)
        return np.linspace(-r, r, HIST_BINS + 1)

    def product_changed(self, product: ProductCache | None, tolerance: float) -> None:
        self._product = product
        self.whole_counts = self.view_counts = None
        if product is None:
            self.edges = None
            self._draw()
            return

        def work() -> tuple[np.ndarray, np.ndarray, ProductCache]:
            edges = self.edges_for(product.diff_span(tolerance), tolerance)
            return edges, product.histogram(edges), product

        self.jobs.schedule("hist-whole", work, self._whole_done)

    def _whole_done(self, out: Any, req: int) -> None:
        if isinstance(out, Exception):
            log.warning("whole-product histogram failed: %s", out)
            return
        edges, counts, product = out
        if product is not self._product:
            return
        self.edges, self.whole_counts = edges, counts
        self._draw()
        if self._result is not None:
            self.view_changed(self._result)

    def view_changed(self, result: ViewResult | None) -> None:
        self._result = result
        product, edges = self._product, self.edges
        if result is None or product is None or edges is None or not self.shown:
            return

        def work() -> tuple[np.ndarray, ViewResult]:
            return product.histogram(edges, result.viewport.block_index), result

        self.jobs.schedule("hist-view", work, self._view_done, delay=STATS_DELAY_S)

    def _view_done(self, out: Any, req: int) -> None:
        if isinstance(out, Exception):
            log.warning("view histogram failed: %s", out)
            return
        if out[1] is self._result:
            self.view_counts = out[0]
            self._draw()

    def release(self) -> None:
        """Let go of the product and the view (the session ended)."""
        self._product = self._result = None

    def _draw(self) -> None:
        edges = self.edges
        if edges is None or self.whole_counts is None:
            self.source.data = {"left": [], "right": [], "whole": [], "view": []}
            return
        whole = np.asarray(self.whole_counts, float)
        view = np.full(whole.shape, np.nan) if self.view_counts is None \
            else np.asarray(self.view_counts, float)
        self.source.data = {"left": edges[:-1], "right": edges[1:],
                            "whole": np.where(whole > 0, whole, np.nan),
                            "view": np.where(view > 0, view, np.nan)}

    def __panel__(self) -> pn.viewable.Viewable:
        return pn.pane.Bokeh(self.fig, sizing_mode="stretch_width")
