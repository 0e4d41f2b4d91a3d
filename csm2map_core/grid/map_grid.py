"""The one grid type: a north-up raster in a map projection, pixel-is-area.

Every grid csm2map builds (a product, a job's block, a viewer's viewport) and every grid
it reads from a map product (an ISIS map cube, a csm2map GeoTIFF) is a :class:`MapGrid`.
Column ``j`` of a grid has its centre at ``x = ULX + (j + 0.5) * res``, row ``i`` at
``y = ULY - (i + 0.5) * res`` (docs/conventions.md, "Map grids").

A grid built by the engine knows its projection and computes its Mapping group from it.
A grid read from a product also keeps the file's own Mapping group (``label``) and CRS
(``file_crs``), so that two products are compared keyword by keyword as their files say;
its projection is None when csm2map cannot express the file's projection (the grid can
still be compared, not projected into).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from affine import Affine

from ..errors import GridError, MapFileError, ProjectionError
from ..projection.mapfile import update_mapping
from ..projection.registry import MapProjection, projection_from_mapping

if TYPE_CHECKING:
    import pyproj

__all__ = ["MapGrid", "grid_from_mapping"]

_GRID_KEYS = ("UpperLeftCornerX", "UpperLeftCornerY", "PixelResolution")


@dataclass(frozen=True)
class MapGrid:
    """A raster in a map projection: the outer corner of its first pixel, pixel size, size.

    ``label`` and ``file_crs`` are what a product file declares (None for grids the
    engine builds); see the module docstring.
    """

    projection: MapProjection | None
    ulx: float
    uly: float
    resolution: float
    samples: int
    lines: int
    label: Mapping[str, Any] | None = field(default=None, compare=False, repr=False)
    file_crs: Any = field(default=None, compare=False, repr=False)

    @property
    def transform(self) -> Affine:
        """GDAL geotransform as an Affine: (ULX, res, 0, ULY, 0, -res)."""
        return Affine(self.resolution, 0.0, self.ulx, 0.0, -self.resolution, self.uly)

    @property
    def shape(self) -> tuple[int, int]:
        """(lines, samples), as numpy orders a raster."""
        return self.lines, self.samples

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) in map metres."""
        return (self.ulx, self.ulx + self.samples * self.resolution,
                self.uly - self.lines * self.resolution, self.uly)

    def require_projection(self) -> MapProjection:
        """The projection, or ProjectionError for a product whose projection csm2map
        cannot express (such a grid can be compared, not projected into)."""
        if self.projection is None:
            name = (self.label or {}).get("ProjectionName", "unknown")
            raise ProjectionError(f"the {name} projection of this product is not one csm2map "
                                  "can project into; re-project it with ISIS or give "
                                  "csm2map another map file")
        return self.projection

    @property
    def crs(self) -> pyproj.CRS | Any:
        """The CRS: the file's when read from a product, else the projection's (PROJ
        reproduces ISIS's x/y with it exactly); None when neither is known."""
        if self.file_crs is not None:
            return self.file_crs
        return None if self.projection is None else self.projection.geometric_crs

    @property
    def mapping(self) -> dict[str, Any]:
        """The Mapping group of this grid: as cam2map writes it for engine grids, the
        file's own (corner and resolution of this grid) for product grids; empty for a
        product that has none (a GeoTIFF without its sidecar)."""
        if self.label is not None:
            label = dict(self.label)
            old = label.get("PixelResolution")
            if "Scale" in label and old and float(old) != self.resolution:
                label["Scale"] = float(label["Scale"]) * float(old) / self.resolution
            label.update(zip(_GRID_KEYS, (self.ulx, self.uly, self.resolution), strict=True))
            return label
        if self.projection is None:
            return {}
        p = self.projection
        scale = 2.0 * math.pi * p.true_scale_radius / (360.0 * self.resolution)
        return update_mapping(p.mapping, UpperLeftCornerX=self.ulx, UpperLeftCornerY=self.uly,
                              PixelResolution=self.resolution, Scale=scale)

    def describe(self) -> str:
        """One line: projection, target, size, resolution and corner."""
        mapping = self.mapping
        proj = mapping.get("ProjectionName") or _crs_name(self.crs)
        target = mapping.get("TargetName", "")
        return (f"{proj} {target}".strip() + f", {self.samples}x{self.lines} px at "
                f"{self.resolution:.14g} m/px, UL corner ({self.ulx:.14g}, {self.uly:.14g}) m")

    def pixel_centres(self, rows: Any = slice(None), cols: Any = slice(None)
                      ) -> tuple[np.ndarray, np.ndarray]:
        """Map (x, y) of the pixel centres of ``cols`` and ``rows`` (1-D arrays)."""
        j = np.arange(self.samples, dtype=np.float64)[cols]
        i = np.arange(self.lines, dtype=np.float64)[rows]
        return self.ulx + (j + 0.5) * self.resolution, self.uly - (i + 0.5) * self.resolution

    def subgrid(self, row0: int, col0: int, lines: int, samples: int) -> MapGrid:
        """The part of this grid starting at pixel (row0, col0), same resolution."""
        return replace(self, ulx=self.ulx + col0 * self.resolution,
                       uly=self.uly - row0 * self.resolution, samples=samples, lines=lines)

    def window(self, xmin: float, xmax: float, ymin: float, ymax: float,
               width: int, height: int | None = None) -> MapGrid:
        """A grid covering the map rectangle with ``width`` square pixels across.

        ``height`` defaults to what keeps pixels square; when given, the rectangle is
        widened along the shorter side so that both fit (a viewport of ``width`` x
        ``height`` screen pixels).
        """
        if not (xmax > xmin and ymax > ymin and width >= 1):
            raise GridError(f"empty window x {xmin}..{xmax}, y {ymin}..{ymax}, width {width}")
        res = (xmax - xmin) / width
        if height is None:
            height = max(1, round((ymax - ymin) / res))
        else:
            res = max(res, (ymax - ymin) / height)
        cx, cy = (xmin + xmax) / 2, (ymin + ymax) / 2
        return replace(self, ulx=cx - width * res / 2, uly=cy + height * res / 2,
                       resolution=res, samples=int(width), lines=int(height))

    def snapped_window(self, xmin: float, xmax: float, ymin: float, ymax: float) -> MapGrid:
        """The pixels of this grid that cover a map rectangle (clipped to the grid)."""
        col0 = max(0, math.floor((xmin - self.ulx) / self.resolution))
        col1 = min(self.samples, math.ceil((xmax - self.ulx) / self.resolution))
        row0 = max(0, math.floor((self.uly - ymax) / self.resolution))
        row1 = min(self.lines, math.ceil((self.uly - ymin) / self.resolution))
        if col1 <= col0 or row1 <= row0:
            raise GridError("the window does not overlap the grid")
        return self.subgrid(row0, col0, row1 - row0, col1 - col0)


def grid_from_mapping(mapping: Mapping[str, Any], samples: int, lines: int, *,
                      from_file: bool = False, file_crs: Any = None) -> MapGrid:
    """The grid of a map-projected cube or product from its Mapping group and size.

    ``from_file`` keeps the group as the grid's ``label`` (a product as its file says,
    see :class:`MapGrid`); engine grids (MATCHMAP) compute theirs from the projection.
    """
    for key in _GRID_KEYS:
        if key not in mapping:
            raise MapFileError(f"Mapping group lacks {key}: not a map-projected cube's label")
    projection = projection_from_mapping(dict(mapping))
    return MapGrid(projection, float(mapping["UpperLeftCornerX"]),
                   float(mapping["UpperLeftCornerY"]), float(mapping["PixelResolution"]),
                   int(samples), int(lines), label=dict(mapping) if from_file else None,
                   file_crs=file_crs)


def _crs_name(crs: Any) -> str:
    if crs is None:
        return "unknown CRS"
    import pyproj

    return pyproj.CRS.from_user_input(crs).name
