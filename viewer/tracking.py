"""qview-style tracking: everything known about the map point under the cursor.

Two things per point, and the table says which is which: the *product pixel* there
(ISIS 1-based sample and line, its stored DNs, difference and class), and what the panes
*show* at that point (the value of the block the hover reads, the same array and the
same index as Bokeh's hover).
"""

from __future__ import annotations

import html
import logging
import math
import re
from dataclasses import dataclass, field
from decimal import ROUND_HALF_UP, Decimal
from typing import TYPE_CHECKING, Any

import numpy as np

from csm2map_core.errors import Csm2MapError

from .viewport import isis_range_label

if TYPE_CHECKING:
    from csm2map_core.grid.map_grid import MapGrid
    from csm2map_core.job.pipeline import Projector

    from .product import ProductCache
    from .reference import RawImage, Reference
    from .views import ViewResult

__all__ = ["Track", "track_point", "product_pixel", "latlon", "fmt", "raw_pixel", "shown_at"]

log = logging.getLogger(__name__)

_FIXED = re.compile(r"(\+?)\.(\d+)f")


def fmt(value: float | None, spec: str, missing: str = "Null") -> str:
    """A number as the hover prints it (``missing`` for none): ``spec`` ".Nf" or
    "+.Nf", the shortest decimal form of |value| rounded half away from zero to N
    decimals, then the sign; the twin of ``viewer.figures.FIX_JS``."""
    if value is None or not math.isfinite(value):
        return missing
    match = _FIXED.fullmatch(spec)
    if match is None:
        return format(value, spec)
    n = int(match.group(2))
    digits = Decimal(repr(abs(float(value)))).quantize(Decimal(1).scaleb(-n), ROUND_HALF_UP)
    sign = "-" if value < 0 else ("+" if match.group(1) else "")
    return f"{sign}{digits:.{n}f}"


@dataclass(frozen=True)
class Track:
    """The cursor's map point and what the products and panes hold there.

    ``row``/``col``: 0-based product pixel (None outside the grid); ``line``/``sample``:
    CSM image coordinates in the raw cube (ISIS = CSM + 0.5); DNs None where there is no
    data. ``shown``: label -> the text the hover shows at this point.
    """

    x: float
    y: float
    lat: float | None = None
    lon: float | None = None
    row: int | None = None
    col: int | None = None
    csm_dn: float | None = None
    ref_dn: float | None = None
    ref_class: str = ""
    difference: float | None = None
    mask_class: str = ""
    csm_source: str = "product"
    line: float | None = None
    sample: float | None = None
    raw_dn: float | None = None
    raw_class: str = ""
    shown: dict[str, str] = field(default_factory=dict)
    formats: dict[str, str] = field(default_factory=dict)

    def rows(self, ref_name: str = "ISIS") -> list[tuple[str, str]]:
        """(label, text) rows of the tracking table."""
        dn_ref = self.formats.get("ref", ".3f")
        dn_raw = self.formats.get("raw", ".3f")
        pix = "–" if self.row is None else f"{self.col + 1}, {self.row + 1}"
        ref_txt = fmt(self.ref_dn, dn_ref) + (
            "" if self.ref_class in ("Valid", "Null", "") else
            f" ({self.ref_class}, counted as data)")
        raw_pix = "–"
        if self.sample is not None:
            raw_pix = (f"{math.floor(self.sample) + 1}, {math.floor(self.line) + 1} "
                       f"({self.sample + 0.5:.2f}, {self.line + 0.5:.2f})")
        raw_txt = fmt(self.raw_dn, dn_raw) + ("" if self.raw_class in ("Valid", "Null", "")
                                              else f" ({self.raw_class})")
        rows = [
            ("ISIS sample, line", pix),
            ("Lat / Lon (°)", f"{fmt(self.lat, '.5f', '–')} / {fmt(self.lon, '.5f', '–')}"),
            ("Map x / y (km)", f"{self.x / 1000:,.3f} / {self.y / 1000:,.3f}"),
            ("csm2map DN" + ("" if self.csm_source == "product" else
                             f" ({self.csm_source})"),
             fmt(self.csm_dn, self.formats.get("csm", ".3f"))),
            (f"{ref_name} DN", ref_txt),
            ("d = csm2map − " + ref_name, fmt(self.difference, "+.3f", "–")),
            ("class", self.mask_class or "–"),
            ("Raw sample, line", raw_pix),
            ("Raw DN", raw_txt if self.sample is not None else "–"),
        ]
        rows += [(f"shown: {k}", v) for k, v in self.shown.items()]
        return rows

    def html(self, ref_name: str = "ISIS") -> str:
        """The tracking table as compact HTML."""
        body = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>"
                       for k, v in self.rows(ref_name))
        return f'<table class="csm2map-table">{body}</table>'


def product_pixel(grid: MapGrid, x: float, y: float) -> tuple[int, int] | None:
    """(row, col) of the product pixel containing map point (x, y) metres, or None."""
    col = math.floor((x - grid.ulx) / grid.resolution)
    row = math.floor((grid.uly - y) / grid.resolution)
    if 0 <= row < grid.lines and 0 <= col < grid.samples:
        return row, col
    return None


def latlon(grid: MapGrid, x: float, y: float) -> tuple[float | None, float | None]:
    """Lat/lon (the mapping's conventions) of map point (x, y), or None off the body."""
    try:
        la, lo = grid.projection.to_latlon(np.array([x]), np.array([y]))
        la, lo = float(np.ravel(la)[0]), float(np.ravel(lo)[0])
    except (Csm2MapError, ValueError, FloatingPointError) as exc:  # off the domain: keep going
        log.debug("no lat/lon at %s, %s: %s", x, y, exc)
        return None, None
    return (la, lo) if math.isfinite(la) and math.isfinite(lo) else (None, None)


def raw_pixel(line: float, sample: float, shape: tuple[int, int]) -> tuple[int, int] | None:
    """(line, sample) 0-based raw pixel containing CSM point (line, sample), or None."""
    li, si = math.floor(line), math.floor(sample)
    if 0 <= li < shape[0] and 0 <= si < shape[1]:
        return li, si
    return None


def class_name(value: int, class_names: tuple[str, ...]) -> str:
    """The mask pane's class name of a mask value (the hover's class formatter)."""
    c = value & 7
    return class_names[c] + (", saturated" if value & 8 and c != 5 else "")


def shown_at(result: ViewResult | None, x: float, y: float, formats: dict[str, str],
             ref_name: str, class_names: tuple[str, ...]) -> dict[str, str]:
    """What the map panes show at (x, y): the hover's block and texts."""
    if result is None:
        return {}
    ij = result.block_at(x, y)
    if ij is None:
        return {}
    i, j = ij
    vp = result.viewport
    row0, col0 = vp.row0 + i * vp.stride, vp.col0 + j * vp.stride
    out = {"block":
           f"{isis_range_label(col0, vp.stride, vp.lattice.samples)}, "
           f"{isis_range_label(row0, vp.stride, vp.lattice.lines)}"}

    def val(a: np.ndarray | None) -> float | None:
        return None if a is None else float(a[i, j])

    out["csm2map"] = fmt(val(result.csm), formats.get("csm_shown", ".3f"))
    out[ref_name] = fmt(val(result.ref), formats.get("ref_shown", ".3f"))
    if result.diff is not None:
        out["d"] = fmt(val(result.diff), "+.3f", "–")
        out["class"] = class_name(int(result.cls[i, j]), class_names)
    return out


def _num(v: Any) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def track_point(x: float, y: float, *, grid: MapGrid, reference: Reference | None,
                raw: RawImage | None, projector: Projector | None,
                product: ProductCache | None, result: ViewResult | None, tolerance: float,
                formats: dict[str, str], class_names: tuple[str, ...],
                raw_point: tuple[float, float] | None = None) -> Track:
    """Track map point (x, y): lat/lon, the product pixel there (from the whole product
    when it is built, else from a 1:1 live view, else a one-pixel projection), the raw
    cube's pixel (``raw_point`` (line, sample) when the pointer is on the raw pane, else
    through ``projector.map_to_image``) and what the panes show there."""
    from .views import display_classes

    ref = reference
    lat, lon = latlon(grid, x, y)
    pix = product_pixel(grid, x, y)
    row = col = csm_dn = ref_dn = d = None
    ref_class = mask_class = ""
    source = "product"
    cls = None
    if pix is not None:
        row, col = pix
        if product is not None:
            csm_dn = _num(product.csm[row, col])
            if product.diff is not None:
                d = _num(product.diff[row, col])
                cls = int(display_classes(product.flags[row:row + 1, col],
                                          product.diff[row:row + 1, col], tolerance)[0])
        elif projector is not None:
            vp = result.viewport if result is not None else None
            if vp is not None and vp.stride == 1 and result.csm is not None:
                i, j = row - vp.row0, col - vp.col0
                if 0 <= i < vp.lines and 0 <= j < vp.samples:
                    source = "live window"
                    csm_dn = _num(result.csm[i, j])
                    if result.diff is not None:
                        d, cls = _num(result.diff[i, j]), int(result.cls[i, j])
            if source == "product":
                source = "1-px window"
                one = projector.project(grid.subgrid(row, col, 1, 1))
                csm_dn = _num(projector.as_data(one)[0, 0])
                if ref is not None and csm_dn is not None:
                    rv = _num(ref.dn[row, col])
                    d = None if rv is None else csm_dn - rv
        if ref is not None:
            ref_class = ref.class_name(row, col)
            ref_dn = _num(ref.dn[row, col])
        if cls is not None:
            mask_class = class_name(cls, class_names)
    line = sample = raw_dn = None
    raw_class = ""
    if raw_point is not None:
        line, sample = raw_point
    elif projector is not None:
        ln, sm = projector.map_to_image(np.array([x]), np.array([y]))
        ln, sm = float(np.ravel(ln)[0]), float(np.ravel(sm)[0])
        if math.isfinite(ln) and math.isfinite(sm):
            line, sample = ln, sm
    if line is not None and raw is not None:
        rp = raw_pixel(line, sample, raw.values.shape)
        if rp is not None:
            raw_dn = _num(raw.values[rp])
            raw_class = raw.class_name(*rp)
    name = ref.name if ref is not None else "ISIS"
    shown = shown_at(result, x, y, formats, name, class_names)
    return Track(x, y, lat, lon, row, col, csm_dn, ref_dn, ref_class, d, mask_class, source,
                 line, sample, raw_dn, raw_class, shown, formats)
