"""qview-style tracking: everything known about the map point under the cursor."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from csm2map_core.grid.build import MapGrid
    from csm2map_core.job.pipeline import Projector

__all__ = ["Track", "track_point", "product_pixel"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Track:
    """The cursor's map point and what each product holds there.

    ``row``/``col``: 0-based product-grid pixel (None outside the grid); ``line``/
    ``sample``: CSM image coordinates in the raw cube (0.5 = centre of the first pixel;
    ISIS = CSM + 0.5); DNs are None where a product has no data.
    """

    x: float
    y: float
    lat: float | None = None
    lon: float | None = None
    row: int | None = None
    col: int | None = None
    csm_dn: float | None = None
    ref_dn: float | None = None
    line: float | None = None
    sample: float | None = None
    raw_dn: float | None = None

    @property
    def difference(self) -> float | None:
        """csm2map minus reference, DN."""
        if self.csm_dn is None or self.ref_dn is None:
            return None
        return self.csm_dn - self.ref_dn

    def markdown(self, ref_name: str = "ISIS") -> str:
        """A compact table for the tracking panel (ISIS 1-based pixels, as qview shows)."""

        def f(v: float | None, fmt: str) -> str:
            return "–" if v is None else format(v, fmt)

        isis_s = None if self.sample is None else self.sample + 0.5
        isis_l = None if self.line is None else self.line + 0.5
        pix = "–" if self.row is None else f"{self.col + 1}, {self.row + 1}"
        rows = [
            ("Lat / Lon (°)", f"{f(self.lat, '.5f')} / {f(self.lon, '.5f')}"),
            ("Map x / y (m)", f"{self.x:,.1f} / {self.y:,.1f}"),
            ("Map sample, line", pix),
            ("csm2map DN", f(self.csm_dn, '.3f')),
            (f"{ref_name} DN", f(self.ref_dn, '.3f')),
            ("Difference (DN)", f(self.difference, '+.3f')),
            ("Raw sample, line", f"{f(isis_s, '.2f')}, {f(isis_l, '.2f')}"),
            ("Raw DN", f(self.raw_dn, '.3f')),
        ]
        return "| | |\n|---|---|\n" + "\n".join(f"| {k} | {v} |" for k, v in rows)


def product_pixel(grid: MapGrid, x: float, y: float) -> tuple[int, int] | None:
    """(row, col) of the product pixel containing map point (x, y) metres, or None."""
    col = math.floor((x - grid.ulx) / grid.resolution)
    row = math.floor((grid.uly - y) / grid.resolution)
    if 0 <= row < grid.lines and 0 <= col < grid.samples:
        return row, col
    return None


def _value(a: np.ndarray | None, row: int, col: int) -> float | None:
    if a is None or not (0 <= row < a.shape[0] and 0 <= col < a.shape[1]):
        return None
    v = float(a[row, col])
    return v if math.isfinite(v) else None


def track_point(
    x: float,
    y: float,
    *,
    grid: MapGrid,
    projector: Projector | None,
    csm: np.ndarray | None,
    reference: np.ndarray | None,
    raw: np.ndarray | None,
) -> Track:
    """Track map point (x, y) metres: lat/lon, the product pixel and its csm2map and
    reference DNs (arrays on ``grid``, NaN = no data), and the raw cube's pixel there
    through ``projector.map_to_image`` (``raw``: the raw cube band, lines x samples).
    """
    lat = lon = None
    try:
        la, lo = grid.projection.to_latlon(np.array([x]), np.array([y]))
        la, lo = float(np.ravel(la)[0]), float(np.ravel(lo)[0])
        if math.isfinite(la) and math.isfinite(lo):
            lat, lon = la, lo
    except Exception as exc:  # off the projection's domain: no lat/lon, keep tracking
        log.debug("no lat/lon at %s, %s: %s", x, y, exc)
    pix = product_pixel(grid, x, y)
    row = col = None
    csm_dn = ref_dn = None
    if pix is not None:
        row, col = pix
        csm_dn = _value(csm, row, col)
        ref_dn = _value(reference, row, col)
    line = sample = raw_dn = None
    if projector is not None:
        ln, sm = projector.map_to_image(np.array([x]), np.array([y]))
        ln, sm = float(np.ravel(ln)[0]), float(np.ravel(sm)[0])
        if math.isfinite(ln) and math.isfinite(sm):
            line, sample = ln, sm
            raw_dn = _value(raw, math.floor(ln), math.floor(sm))
    return Track(x, y, lat, lon, row, col, csm_dn, ref_dn, line, sample, raw_dn)
