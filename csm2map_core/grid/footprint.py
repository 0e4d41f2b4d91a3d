"""The footprintinit polygon in map space, and the mask it makes on a grid.

ISIS footprint polygons are WKT multipolygons in planetocentric latitude and positive
east longitude 0..360, split at the 0/360 meridian. cam2map ignores them; csm2map's
``--clip-to-footprint`` ANDs them onto the camera's valid-pixel mask.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..projection.registry import MapProjection
from .build import MapGrid

if TYPE_CHECKING:  # shapely and rasterio load when a footprint is used, not at start-up
    from shapely.geometry.base import BaseGeometry

__all__ = ["footprint_to_map", "footprint_mask", "DENSIFY_DEGREES"]

#: Polygon edges are densified to this spacing before projecting (map edges curve).
DENSIFY_DEGREES = 0.01


def footprint_to_map(polygon: BaseGeometry, projection: MapProjection) -> BaseGeometry:
    """Project a lon/lat (0-360 east, ocentric) footprint into map x/y metres."""
    import shapely

    dense = shapely.segmentize(polygon, DENSIFY_DEGREES)

    def project(coords: np.ndarray) -> np.ndarray:
        lat, lon = projection.from_ocentric_east(coords[:, 1], coords[:, 0])
        x, y = projection.to_map(lat, lon)
        return np.column_stack([x, y])

    mapped = shapely.transform(dense, project)
    if mapped.is_valid:
        return mapped
    # Parts cut at the 0/360 meridian meet again in a map that spans it: make_valid
    # joins them, and may leave the shared edge as a line, which is no area.
    fixed = shapely.make_valid(mapped)
    polygons = [g for g in shapely.get_parts(fixed) if g.geom_type in ("Polygon",
                                                                       "MultiPolygon")]
    return shapely.union_all(polygons)


def footprint_mask(polygon_map: BaseGeometry | None, grid: MapGrid) -> np.ndarray:
    """Bool (lines, samples): True where a pixel centre lies inside the map polygon."""
    from rasterio.features import geometry_mask

    if polygon_map is None or polygon_map.is_empty:
        return np.zeros(grid.shape, dtype=bool)
    return geometry_mask([polygon_map], out_shape=grid.shape, transform=grid.transform,
                         invert=True, all_touched=False)
