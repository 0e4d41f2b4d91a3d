"""Polylines for the overlays: footprint rings and outlines broken where they leave
the body (GUI-free, so that the model can use it)."""

from __future__ import annotations

import numpy as np

__all__ = ["split_at_nan", "geometry_rings"]


def split_at_nan(x: np.ndarray, y: np.ndarray) -> list[np.ndarray]:
    """Pieces of the polyline (x, y) between non-finite vertices, as (n, 2) arrays."""
    ok = np.isfinite(x) & np.isfinite(y)
    pieces: list[np.ndarray] = []
    start = None
    for i, good in enumerate(ok):
        if good and start is None:
            start = i
        elif not good and start is not None:
            pieces.append(np.column_stack([x[start:i], y[start:i]]))
            start = None
    if start is not None:
        pieces.append(np.column_stack([x[start:], y[start:]]))
    return [p for p in pieces if len(p) >= 2]


def geometry_rings(geom) -> list[np.ndarray]:
    """Exterior and interior rings of a shapely (Multi)Polygon as (n, 2) arrays."""
    if geom is None or geom.is_empty:
        return []
    polys = getattr(geom, "geoms", [geom])
    rings: list[np.ndarray] = []
    for poly in polys:
        if poly.geom_type != "Polygon":
            rings.extend(geometry_rings(poly))
            continue
        rings.append(np.asarray(poly.exterior.coords)[:, :2])
        rings.extend(np.asarray(r.coords)[:, :2] for r in poly.interiors)
    return rings
