"""Map products as csm2map-compare sees them: read one, and match two grids.

A product is an ISIS map-projected cube or a csm2map GeoTIFF (float32, NaN nodata, with
its Mapping group in the PVL sidecar ``NAME.pvl`` of csm2map_core.writers). Its grid is
a :class:`~csm2map_core.grid.MapGrid` carrying the file's own Mapping group and CRS:
pixel-is-area, ``UpperLeftCornerX/Y`` the outer corner of the first pixel, square pixels
of ``PixelResolution`` metres (docs/conventions.md, "Map grids").
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from ..cube.special import NULL, saturation_values
from ..errors import Csm2MapError, CubeError, GridError, OptionError
from ..grid.map_grid import MapGrid, grid_from_mapping

__all__ = [
    "read_provenance",
    "Product",
    "GridMatch",
    "load_product",
    "match_grids",
    "write_mask_geotiff",
    "REL_TOL",
    "MASK_COLORMAP",
]

log = logging.getLogger(__name__)

#: Relative tolerance under which two grid numbers are the same (labels carry 14 digits).
REL_TOL = 1e-9
#: How close (pixels) an offset must be to a whole number of pixels to be one.
WHOLE_PIXEL_TOL = 1e-6

# Mapping keywords that place the grid (compared through the transform instead) and
# those that only describe it; every other keyword defines the projection.
_GRID_KEYS = {"UpperLeftCornerX", "UpperLeftCornerY", "PixelResolution"}
_INFO_KEYS = {"Scale", "MinimumLatitude", "MaximumLatitude", "MinimumLongitude",
              "MaximumLongitude", "LongitudeDomain"}
#: Colours of the mask classes in the GeoTIFF (RGBA; 0 transparent), as the viewer draws them.
MASK_COLORMAP = {0: (0, 0, 0, 0), 1: (200, 200, 200, 255), 2: (215, 48, 31, 255),
                 3: (43, 140, 190, 255), 4: (243, 156, 18, 255)}
_TIFF_MAGIC = (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+")


@dataclass
class Product:
    """A map product in memory: band 1 as ``values`` (float32, NaN where not valid DN)
    and ``special`` (ISIS classes, ``None`` for a GeoTIFF), its grid and the DN that
    its saturated pixels stand for (``saturation``, see :func:`saturation_values`)."""

    path: Path
    values: np.ndarray
    special: np.ndarray | None
    grid: MapGrid
    saturation: tuple[float, float] | None
    kind: str  # "cube" or "geotiff"
    pixel_type: str | None = None  # the cube's ISIS pixel type (None for a GeoTIFF)
    base: float = 0.0
    multiplier: float = 1.0

    def quantized_like(self, cube: Product) -> Product:
        """This product's DNs stored as ``cube`` stores them: its pixel type, Base and
        Multiplier, rounded and saturated as ISIS's cube writer does (e.g. 8-bit:
        < 0.5 -> Null, > 254.5 -> Hrs), then read back with special-pixel classes."""
        if cube.pixel_type is None:
            raise OptionError(f"{cube.path}: not an ISIS cube, so there is no pixel type to "
                              "quantize to; give the ISIS product as a cube or drop --quantize")
        from ..cube.special import stored_as

        values, special = stored_as(self.values, cube.pixel_type, self.special, cube.base,
                                    cube.multiplier)
        return replace(self, values=values, special=special, saturation=cube.saturation,
                       pixel_type=cube.pixel_type, base=cube.base,
                       multiplier=cube.multiplier)

    @property
    def valid(self) -> np.ndarray:
        """True where the product has data (not Null; saturated pixels are data)."""
        return ~np.isnan(self.values) if self.special is None else self.special != NULL


@dataclass(frozen=True)
class GridMatch:
    """How two grids line up: the windows of each that cover their common pixels."""

    identical: bool
    report: str
    grid: MapGrid
    isis_window: tuple[slice, slice]
    csm_window: tuple[slice, slice]


def read_provenance(path: str | PathLike[str]) -> dict[str, str]:
    """The Csm2mapProvenance keys of a csm2map product (GeoTIFF tags, else its sidecar's
    group; an ISIS-format product's group), or {} for a product that has none."""
    from ..job.provenance import PROVENANCE_GROUP

    path = Path(path)
    with open(path, "rb") as fh:
        magic = fh.read(4)
    if magic in _TIFF_MAGIC:
        import rasterio

        with rasterio.open(path) as ds:
            tags = ds.tags()
        return {k: v for k, v in tags.items() if k.startswith(("CSM2MAP_", "CAMERA_", "DEM_",
                                                                "SHAPE_", "INPUT_IMAGE",
                                                                "KERNELS", "BUNDLE_"))}
    from ..cube.reader import open_cube

    return {k: str(v) for k, v in (open_cube(path).group(PROVENANCE_GROUP) or {}).items()}


def load_product(path: str | PathLike[str]) -> Product:
    """Read band 1 of a map product (ISIS cube or GeoTIFF) with its grid.

    Raises ``CubeError`` when the file cannot be read and ``GridError`` when it is not
    map-projected.
    """
    path = Path(path)
    if not path.is_file():
        raise CubeError(f"{path}: file not found; give an ISIS map cube or a csm2map GeoTIFF")
    with open(path, "rb") as fh:
        magic = fh.read(4)
    return _load_geotiff(path) if magic in _TIFF_MAGIC else _load_cube(path)


def _load_cube(path: Path) -> Product:
    from ..cube.reader import open_cube
    from ..projection.mapfile import load_mapping

    cube = open_cube(path)
    if cube.mapping() is None:
        raise GridError(f"{path}: no Mapping group, the cube is not map-projected; "
                        "give a cam2map or csm2map output")
    mapping = load_mapping(path)  # with units honoured (km radii), unlike the plain group
    _bands, lines, samples = cube.shape
    values, special = cube.read(band=1)
    for key in ("UpperLeftCornerX", "UpperLeftCornerY", "PixelResolution"):
        if key not in mapping:
            raise GridError(f"{path}: Mapping group lacks {key}; "
                            "the cube is not a complete map product")
    grid = _product_grid(path, mapping, samples, lines, None)
    return Product(path, values, special, grid,
                   saturation_values(cube.pixel_type, cube.base, cube.multiplier), "cube",
                   cube.pixel_type, cube.base, cube.multiplier)


def _product_grid(path: Path, mapping: dict[str, Any], samples: int, lines: int,
                  file_crs: Any) -> MapGrid:
    """A product's grid with its file's Mapping group: with csm2map's projection when it
    can express it, else with no projection and the CRS GDAL reads (``file_crs``, or the
    cube's own through GDAL)."""
    try:
        return grid_from_mapping(mapping, samples, lines, from_file=True, file_crs=file_crs)
    except Csm2MapError as exc:  # an unsupported projection still has a grid to compare
        log.debug("%s: no csm2map projection (%s)", path, exc)
    if file_crs is None:
        file_crs = _gdal_crs(path)
    return MapGrid(None, float(mapping["UpperLeftCornerX"]), float(mapping["UpperLeftCornerY"]),
                   float(mapping["PixelResolution"]), samples, lines, label=mapping,
                   file_crs=file_crs)


def _gdal_crs(path: Path) -> Any:
    import rasterio

    try:
        with rasterio.open(path) as ds:
            return ds.crs
    except rasterio.errors.RasterioError:
        return None


def _load_geotiff(path: Path) -> Product:
    import rasterio

    from ..projection.mapfile import load_mapping
    from ..writers import sidecar_path

    try:
        with rasterio.open(path) as ds:
            values = ds.read(1).astype(np.float32, copy=False)
            nodata, t, crs = ds.nodata, ds.transform, ds.crs
    except rasterio.errors.RasterioError as exc:
        raise CubeError(f"{path}: cannot read as GeoTIFF ({exc}); "
                        "give a csm2map GeoTIFF or an ISIS cube") from None
    if nodata is not None and not math.isnan(nodata):
        values = np.where(values == nodata, np.float32(np.nan), values)
    if t.b != 0 or t.d != 0 or t.a <= 0 or not math.isclose(t.e, -t.a, rel_tol=REL_TOL):
        raise GridError(f"{path}: geotransform {tuple(t)[:6]} is not north-up with square "
                        "pixels; csm2map-compare needs ISIS-style grids")
    lines, samples = values.shape
    side = sidecar_path(path)
    if side.is_file():
        mapping = load_mapping(side)
        _check_sidecar(path, mapping, t)  # the geotransform places the grid, not the sidecar
        grid = _product_grid(path, mapping, samples, lines, crs)
    else:
        grid = MapGrid(None, t.c, t.f, t.a, samples, lines, file_crs=crs)
    return Product(path, values, None, grid, None, "geotiff")


def _check_sidecar(path: Path, mapping: Mapping[str, Any], t: Any) -> None:
    for key, value in (("UpperLeftCornerX", t.c), ("UpperLeftCornerY", t.f),
                       ("PixelResolution", t.a)):
        if key in mapping and not _same(float(mapping[key]), value, t.a):
            log.warning("%s: sidecar %s = %.14g but the geotransform says %.14g; "
                        "using the geotransform", path, key, mapping[key], value)


def _same(a: float, b: float, scale: float = 0.0) -> bool:
    """Equal within REL_TOL of the larger magnitude (or of ``scale`` near zero)."""
    return abs(a - b) <= REL_TOL * max(abs(a), abs(b), abs(scale))


def _keyword_differences(a: Mapping[str, Any], b: Mapping[str, Any],
                         keys: set[str]) -> tuple[list[str], list[str]]:
    """(keywords whose values differ, keywords that only one side has)."""
    differ, one_sided = [], []
    for key in sorted(keys):
        va, vb = a.get(key), b.get(key)
        if va is None or vb is None:
            if va is not None or vb is not None:
                where = "ISIS" if vb is None else "csm2map"
                one_sided.append(f"{key} only in {where} ({va if vb is None else vb})")
        elif isinstance(va, int | float) and isinstance(vb, int | float):
            if not _same(float(va), float(vb)):
                differ.append(f"{key} {va:.14g} vs {vb:.14g}")
        elif str(va).strip().lower() != str(vb).strip().lower():
            differ.append(f"{key} {va} vs {vb}")
    return differ, one_sided


def _crs_differences(a: Any, b: Any, why: str) -> list[str]:
    import pyproj

    ca, cb = pyproj.CRS.from_user_input(a), pyproj.CRS.from_user_input(b)
    if ca.equals(cb, ignore_axis_order=True):
        return []
    return [f"CRS {ca.name!r} vs {cb.name!r} (compared as WKT: {why})"]


def _projection_differences(a: MapGrid, b: MapGrid) -> tuple[list[str], list[str]]:
    """(differences that change the projection, notes that do not).

    Mapping keywords decide when both sides have them; a keyword on one side only is
    checked through the two CRSs (when known) and otherwise just noted.
    """
    if a.mapping and b.mapping:
        keys = set(a.mapping) | set(b.mapping)
        differ, one_sided = _keyword_differences(a.mapping, b.mapping,
                                                 keys - _GRID_KEYS - _INFO_KEYS)
        info = sum(_keyword_differences(a.mapping, b.mapping, keys & _INFO_KEYS), [])
        if one_sided and not differ and a.crs is not None and b.crs is not None:
            differ = _crs_differences(a.crs, b.crs, "; ".join(one_sided))
        return differ, one_sided + info
    if a.crs is None or b.crs is None:
        return ["CRS unknown on one side (no Mapping group, no CRS)"], []
    return _crs_differences(a.crs, b.crs, "no PVL sidecar"), []


def _offset(a: float, b: float, res: float, name: str) -> tuple[int, str | None]:
    """Whole-pixel offset of b from a (pixels) and the phrase describing it."""
    if _same(a, b, res):
        return 0, None
    metres = b - a
    px = metres / res
    phrase = f"{name} differs by {metres:.6g} m = {px:.3f} px"
    if abs(px - round(px)) > WHOLE_PIXEL_TOL:
        raise GridError(f"grids differ: {phrase}, not a whole number of pixels; re-run "
                        "csm2map with matchmap=ISIS.cub to compare on the ISIS grid")
    return int(round(px)), phrase


def match_grids(isis: MapGrid, csm: MapGrid) -> GridMatch:
    """Line up the csm2map grid with the ISIS grid.

    Identical grids, or grids of the same projection and resolution whose corners differ
    by whole pixels (compared on their overlap), give a :class:`GridMatch`; anything
    else raises ``GridError`` saying exactly what differs.
    """
    proj, info = _projection_differences(isis, csm)
    if proj:
        raise GridError("grids differ in projection: " + "; ".join(proj)
                        + "; re-run csm2map with map=ISIS.cub or matchmap=ISIS.cub")
    res = isis.resolution
    if not _same(res, csm.resolution):
        raise GridError(f"grids differ: PixelResolution {res:.14g} vs {csm.resolution:.14g} "
                        "m/px; re-run csm2map with matchmap=ISIS.cub")
    dx, x_phrase = _offset(isis.ulx, csm.ulx, res, "ULX")
    # Lines count downwards: a csm2map ULY lower than ISIS's starts at a later ISIS line.
    dy_neg, y_phrase = _offset(isis.uly, csm.uly, res, "ULY")
    dy = -dy_neg
    parts = [p for p in (x_phrase, y_phrase) if p]
    if (isis.samples, isis.lines) != (csm.samples, csm.lines):
        parts.append(f"size {isis.samples}x{isis.lines} vs {csm.samples}x{csm.lines}")
    c0, c1 = max(0, dx), min(isis.samples, dx + csm.samples)
    r0, r1 = max(0, dy), min(isis.lines, dy + csm.lines)
    if c1 <= c0 or r1 <= r0:
        raise GridError("grids do not overlap: " + "; ".join(parts)
                        + " (ISIS vs csm2map); re-run csm2map with matchmap=ISIS.cub")
    isis_win = (slice(r0, r1), slice(c0, c1))
    csm_win = (slice(r0 - dy, r1 - dy), slice(c0 - dx, c1 - dx))
    grid = isis.subgrid(r0, c0, r1 - r0, c1 - c0)
    notes = f"; descriptive keywords differ: {'; '.join(info)}" if info else ""
    if not parts:
        return GridMatch(True, f"identical: {isis.describe()}{notes}", grid,
                         isis_win, csm_win)
    report = (f"differ: {'; '.join(parts)} (csm2map minus ISIS; sizes ISIS vs csm2map); "
              f"compared on the {c1 - c0}x{r1 - r0} px overlap{notes}")
    return GridMatch(False, report, grid, isis_win, csm_win)


def write_mask_geotiff(path: str | PathLike[str], mask: np.ndarray, grid: MapGrid) -> Path:
    """Write a uint8 class mask as a tiled, compressed GeoTIFF (nodata 0) on ``grid``.

    Through csm2map_core.writers (temporary name, rename, ``.pvl`` sidecar with the
    Mapping group when known); then the class names and a colour table are added.
    """
    import rasterio

    from ..writers import check_output_path, write_geotiff

    path = check_output_path(path)
    if mask.shape != (grid.lines, grid.samples) or mask.dtype != np.uint8:
        raise ValueError(f"mask {mask.shape} {mask.dtype} does not fit the "
                         f"{grid.samples}x{grid.lines} grid as uint8")
    write_geotiff(path, mask, transform=grid.transform, crs=grid.crs,
                  mapping=grid.mapping or None, nodata=0)
    try:  # decoration only: the mask itself is already complete and in place
        with rasterio.open(path, "r+") as ds:
            ds.update_tags(1, classes="0 no data, 1 agree, 2 DN differs, 3 csm2map only, "
                                      "4 ISIS only")
            ds.write_colormap(1, MASK_COLORMAP)
    except rasterio.errors.RasterioError as exc:
        log.warning("%s: mask written without its colour table (%s)", path, exc)
    log.info("wrote mask %s (%dx%d)", path, grid.samples, grid.lines)
    return path
