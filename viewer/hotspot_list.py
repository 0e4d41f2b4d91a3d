"""The hotspot list: a part of the page to filter, sort, walk and export the pixels
worth a look (``viewer.hotspots`` ranks them).

A click on a row, or the keys n / p (next / previous), go to the hotspot: the panes
centre on it at 8 screen pixels per product pixel and the cursor frames it. The list
downloads as CSV or GeoJSON (with latitude, longitude and class).
"""

from __future__ import annotations

import io
import logging
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import panel as pn
import param
from bokeh.models import ColumnDataSource, DataTable, TableColumn

from .hotspots import KINDS, Hotspot, rank_hotspots, select, to_csv, to_geojson
from .tracking import fmt

if TYPE_CHECKING:
    from .data import ViewerData
    from .jobs import Jobs
    from .product import ProductCache

__all__ = ["HotspotList"]

log = logging.getLogger(__name__)

_FIELDS = ("kind", "sample", "line", "csm", "ref", "d", "cls", "lat", "lon")


class HotspotList(pn.viewable.Viewer):
    """The list; ``goto(row, col)`` shows a product pixel (the map panes' jump)."""

    kind = param.Selector(default="all", objects=["all", *KINDS], doc="Which hotspots")
    min_abs_d = param.Number(default=0.0, bounds=(0, None),
                             doc="Only hotspots with |d| at least this (DN)")
    sort = param.Selector(default="kind", objects=["kind", "|d|"],
                          doc="The list's order: by kind (worst first in each), or by |d|")
    current = param.Integer(default=-1, precedence=-1, doc="The row gone to (-1: none)")

    def __init__(self, data: ViewerData, jobs: Jobs, goto: Callable[[int, int], None],
                 formats: Callable[[], dict[str, str]], **params: Any) -> None:
        super().__init__(**params)
        self.data, self.jobs, self.goto, self.formats = data, jobs, goto, formats
        self.spots: list[Hotspot] = []
        self.shown: list[Hotspot] = []
        self.source = ColumnDataSource({k: [] for k in _FIELDS})
        self.source.selected.on_change("indices", self._clicked)
        self._product: ProductCache | None = None

    def product_changed(self, product: ProductCache | None, tolerance: float) -> None:
        """Rank the whole product's hotspots (off the event loop)."""
        self._product = product
        ref, grid = self.data.reference, self.data.grid
        if product is None or ref is None:
            self.spots = []
            self._show()
            return

        def work() -> tuple[list[Hotspot], ProductCache]:
            return rank_hotspots(product, ref, grid, tolerance), product

        self.jobs.schedule("hotspots", work, self._ranked)

    def _ranked(self, out: Any, req: int) -> None:
        if isinstance(out, Exception):
            log.warning("hotspots failed: %s", out)
            return
        if out[1] is self._product:
            self.spots = out[0]
            self._show()

    @param.depends("kind", "min_abs_d", "sort", watch=True)
    def _show(self) -> None:
        self.shown = select(self.spots, self.kind, self.min_abs_d, self.sort)
        f = self.formats()
        self.current = -1
        self.source.selected.indices = []
        rows = self.shown
        self.source.data = {
            "kind": [h.kind for h in rows], "sample": [h.sample for h in rows],
            "line": [h.line for h in rows], "csm": [fmt(h.csm, f["csm"]) for h in rows],
            "ref": [fmt(h.ref, f["ref"]) + ("" if h.ref_class in ("Valid", "Null", "")
                                           else f" ({h.ref_class})") for h in rows],
            "d": [fmt(h.difference, "+.3f", "–") for h in rows],
            "cls": [h.mask_class for h in rows],
            "lat": [fmt(h.lat, ".4f", "–") for h in rows],
            "lon": [fmt(h.lon, ".4f", "–") for h in rows]}

    def release(self) -> None:
        """Let go of the product (the session ended)."""
        self._product = None

    def _clicked(self, attr, old, new) -> None:
        if new and new[0] != self.current:
            self.go(new[0])

    def go(self, index: int) -> None:
        """Go to row ``index`` of the list shown."""
        if not self.shown:
            return
        index = max(0, min(len(self.shown) - 1, index))
        self.current = index
        if self.source.selected.indices != [index]:
            self.source.selected.indices = [index]
        h = self.shown[index]
        self.goto(h.row, h.col)

    def next(self) -> None:
        """The next hotspot (the first when none was gone to)."""
        self.go(self.current + 1)

    def previous(self) -> None:
        """The previous hotspot."""
        self.go(self.current - 1 if self.current > 0 else 0)

    def csv_file(self) -> io.StringIO:
        """The list shown, as CSV."""
        return io.StringIO(to_csv(self.shown, self.data.grid, self._ref_name()))

    def geojson_file(self) -> io.StringIO:
        """The list shown, as GeoJSON."""
        return io.StringIO(to_geojson(self.shown, self.data.grid, self._ref_name()))

    def _ref_name(self) -> str:
        ref = self.data.reference
        return ref.description if ref is not None else "none"

    def table(self) -> DataTable:
        ref = self.data.reference.name if self.data.reference is not None else "reference"
        columns = [("kind", "kind", 80), ("sample", "ISIS sample", 62), ("line", "line", 44),
                   ("csm", "csm2map", 62), ("ref", ref, 82), ("d", "d (DN)", 62),
                   ("cls", "class", 82), ("lat", "lat (°)", 62), ("lon", "lon (°)", 62)]
        return DataTable(source=self.source, index_position=None, sortable=False,
                         height=170, sizing_mode="stretch_width", name="csm2map-hotspots",
                         columns=[TableColumn(field=f, title=t, width=w)
                                  for f, t, w in columns])

    def __panel__(self) -> pn.viewable.Viewable:
        w, p = pn.widgets, self.param
        controls = pn.Row(
            w.Select.from_param(p.kind, name="kind", width=120, margin=(0, 4)),
            w.FloatInput.from_param(p.min_abs_d, name="|d| ≥ (DN)", width=90, margin=(0, 4)),
            w.Select.from_param(p.sort, name="order", width=80, margin=(0, 4)),
            w.Button(label="◀ previous (p)", width=100, margin=(18, 2),
                     on_click=lambda _e: self.previous(), css_classes=["csm2map-hot-prev"]),
            w.Button(label="next (n) ▶", width=90, margin=(18, 2),
                     on_click=lambda _e: self.next(), css_classes=["csm2map-hot-next"]),
            w.FileDownload(callback=self.csv_file, filename="csm2map_hotspots.csv",
                           label="CSV", embed=False, width=60, margin=(18, 2),
                           css_classes=["csm2map-hot-csv"]),
            w.FileDownload(callback=self.geojson_file, filename="csm2map_hotspots.geojson",
                           label="GeoJSON", embed=False, width=80, margin=(18, 2),
                           css_classes=["csm2map-hot-geojson"]),
            sizing_mode="stretch_width", margin=0)
        return pn.Column(controls, pn.pane.Bokeh(self.table(), sizing_mode="stretch_width"),
                         sizing_mode="stretch_width", margin=0)
