"""Pixels worth a look, ranked, filtered, and written out as CSV or GeoJSON.

Four kinds: the worst |difference|, the pixels one side only has (ISIS only, csm2map
only) and the saturated ones. Saturated pixels that matter come first: those whose
difference exceeds the tolerance, then those saturated on one side only, then the
rest (saturated on both sides at the same saturation DN: d = 0). Each hotspot carries
its product pixel, both DNs as compared, the mask class, and its latitude and
longitude in the product's own conventions (its Mapping group's).
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from csm2map_core.compare.comparison import (
    FLAG_CSM_ONLY,
    FLAG_CSM_SATURATED,
    FLAG_ISIS_ONLY,
    FLAG_ISIS_SATURATED,
    MASK_CLASSES,
    mask_classes,
)

if TYPE_CHECKING:
    from csm2map_core.grid.map_grid import MapGrid

    from .product import ProductCache
    from .reference import Reference

__all__ = ["Hotspot", "rank_hotspots", "select", "to_csv", "to_geojson", "KINDS"]

#: The kinds, in the order the list gives them.
KINDS = ("worst |d|", "ISIS only", "csm2map only", "saturated")


@dataclass(frozen=True)
class Hotspot:
    """One pixel worth a look: ``kind`` and 0-based product ``row``/``col``; DNs as
    compared (None: Null), the reference pixel's ISIS class, the difference, the mask
    class name, map x/y (pixel centre, metres) and lat/lon (the Mapping group's
    conventions; None off the body)."""

    kind: str
    row: int
    col: int
    csm: float | None
    ref: float | None
    ref_class: str
    difference: float | None
    mask_class: str
    x: float
    y: float
    lat: float | None
    lon: float | None

    @property
    def sample(self) -> int:
        """ISIS 1-based sample."""
        return self.col + 1

    @property
    def line(self) -> int:
        """ISIS 1-based line."""
        return self.row + 1


def _num(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def rank_hotspots(product: ProductCache, reference: Reference, grid: MapGrid,
                  tolerance: float, n: int = 50) -> list[Hotspot]:
    """At most ``n`` hotspots of each kind, worst first (see the module docstring)."""
    if product.diff is None or product.flags is None:
        return []
    cols = product.diff.shape[1]
    flat_d = product.diff.reshape(-1)
    mag = np.where(np.isfinite(flat_d), np.abs(flat_d), -1.0)
    flags = product.flags.reshape(-1)
    picks: list[tuple[str, np.ndarray]] = []
    k = min(n, int(np.count_nonzero(mag >= 0)))
    if k:
        top = np.argpartition(-mag, k - 1)[:k]
        picks.append(("worst |d|", top[np.argsort(-mag[top], kind="stable")]))
    picks.append(("ISIS only", np.flatnonzero(flags & FLAG_ISIS_ONLY)[:n]))
    picks.append(("csm2map only", np.flatnonzero(flags & FLAG_CSM_ONLY)[:n]))
    isis_sat = (flags & FLAG_ISIS_SATURATED) != 0
    csm_sat = (flags & FLAG_CSM_SATURATED) != 0
    sat = np.flatnonzero(isis_sat | csm_sat)
    order = np.lexsort((-mag[sat], ~(isis_sat[sat] ^ csm_sat[sat]), ~(mag[sat] > tolerance)))
    picks.append(("saturated", sat[order][:n]))
    rows = np.concatenate([idx // cols for _, idx in picks]).astype(np.int64)
    colz = np.concatenate([idx % cols for _, idx in picks]).astype(np.int64)
    x = grid.ulx + (colz + 0.5) * grid.resolution
    y = grid.uly - (rows + 0.5) * grid.resolution
    lat, lon = _latlon(grid, x, y)
    classes = mask_classes(product.flags[rows, colz], product.diff[rows, colz], tolerance)
    out: list[Hotspot] = []
    i = 0
    for kind, idx in picks:
        for _ in idx:
            r, c = int(rows[i]), int(colz[i])
            out.append(Hotspot(kind, r, c, _num(product.csm[r, c]), _num(reference.dn[r, c]),
                               reference.class_name(r, c), _num(product.diff[r, c]),
                               MASK_CLASSES[int(classes[i])], float(x[i]), float(y[i]),
                               _num(lat[i]), _num(lon[i])))
            i += 1
    return out


def _latlon(grid: MapGrid, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if grid.projection is None or x.size == 0:
        return np.full(x.shape, np.nan), np.full(x.shape, np.nan)
    with np.errstate(invalid="ignore"):
        lat, lon = grid.projection.to_latlon(x, y)
    return np.asarray(lat, float), np.asarray(lon, float)


def select(spots: list[Hotspot], kind: str = "all", min_abs_d: float = 0.0,
           sort: str = "kind") -> list[Hotspot]:
    """The hotspots of ``kind`` ("all" or one of :data:`KINDS`) whose |d| is at least
    ``min_abs_d`` (one-sided pixels, which have no d, always pass), in the list's order
    (``sort="kind"``) or by |d|, largest first (``sort="|d|"``)."""
    out = [h for h in spots if (kind == "all" or h.kind == kind)
           and (h.difference is None or abs(h.difference) >= min_abs_d)]
    if sort == "|d|":
        out.sort(key=lambda h: -1.0 if h.difference is None else -abs(h.difference))
    return out


_COLUMNS = ("kind", "isis_sample", "isis_line", "x_m", "y_m", "latitude", "longitude",
            "csm2map_dn", "reference_dn", "reference_class", "d_dn", "class")


def _record(h: Hotspot) -> dict[str, Any]:
    return {"kind": h.kind, "isis_sample": h.sample, "isis_line": h.line, "x_m": h.x,
            "y_m": h.y, "latitude": h.lat, "longitude": h.lon, "csm2map_dn": h.csm,
            "reference_dn": h.ref, "reference_class": h.ref_class, "d_dn": h.difference,
            "class": h.mask_class}


def _conventions(grid: MapGrid) -> str:
    m = grid.mapping
    return (f"{m.get('TargetName', '?')}, {m.get('LatitudeType', '?')} latitude, "
            f"{m.get('LongitudeDirection', '?')} longitude, domain "
            f"{m.get('LongitudeDomain', '?')}; map {m.get('ProjectionName', '?')}")


def to_csv(spots: list[Hotspot], grid: MapGrid, reference_name: str) -> str:
    """The hotspots as CSV (one header line of comments, then the columns)."""
    buf = io.StringIO()
    buf.write(f"# csm2map viewer hotspots; reference {reference_name}; {_conventions(grid)}; "
              "ISIS 1-based pixels; d = csm2map - reference (DN); empty = Null\n")
    writer = csv.DictWriter(buf, fieldnames=_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for h in spots:
        writer.writerow({k: ("" if v is None else v) for k, v in _record(h).items()})
    return buf.getvalue()


def to_geojson(spots: list[Hotspot], grid: MapGrid, reference_name: str) -> str:
    """The hotspots as a GeoJSON FeatureCollection of points at [longitude, latitude]
    of the body (the product's conventions, said in ``coordinate_system``); points off
    the body have no geometry."""
    features = []
    for h in spots:
        ok = h.lat is not None and h.lon is not None and math.isfinite(h.lat + h.lon)
        features.append({"type": "Feature",
                         "geometry": {"type": "Point", "coordinates": [h.lon, h.lat]}
                         if ok else None,
                         "properties": _record(h)})
    doc = {"type": "FeatureCollection", "name": "csm2map hotspots",
           "coordinate_system": _conventions(grid), "reference": reference_name,
           "features": features}
    return json.dumps(doc, indent=1)
