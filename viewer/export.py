"""The viewer's downloads: the whole product's difference, mask and saturation flags as a
GeoTIFF, and the view's panes as a PNG."""

from __future__ import annotations

import io
from typing import TYPE_CHECKING

import numpy as np

from csm2map_core.compare.comparison import mask_classes
from csm2map_core.cube import special as sp

from .figures import CLASS_COLORS
from .stretch import Stretch, apply_stretch

if TYPE_CHECKING:
    from csm2map_core.grid.map_grid import MapGrid

    from .data import Reference
    from .product import ProductCache

__all__ = ["difference_geotiff", "view_png", "special_flags", "BAND_DESCRIPTIONS"]

#: Band 3's bits: which side is saturated, and how.
ISIS_LOW, ISIS_HIGH, CSM_LOW, CSM_HIGH = 1, 2, 4, 8
BAND_DESCRIPTIONS = (
    "csm2map minus reference (DN; saturated pixels at their saturation DN)",
    "mask: 0 no data, 1 agree, 2 DN differs, 3 csm2map only, 4 ISIS only",
    "saturated: 1 reference Lrs/Lis, 2 reference His/Hrs, 4 csm2map low, 8 csm2map high",
)


def special_flags(reference: Reference, product: ProductCache) -> np.ndarray:
    """Band 3: the saturation bits of each pixel (uint8)."""
    flags = np.zeros(product.csm.shape, np.uint8)
    for special, low, high in ((reference.special, ISIS_LOW, ISIS_HIGH),
                               (product.special, CSM_LOW, CSM_HIGH)):
        if special is None:
            continue
        flags[(special == sp.LRS) | (special == sp.LIS)] |= low
        flags[(special == sp.HIS) | (special == sp.HRS)] |= high
    return flags


def difference_geotiff(product: ProductCache, reference: Reference, grid: MapGrid,
                       tolerance: float) -> bytes:
    """A 3-band float32 GeoTIFF of the whole product on ``grid``: the difference (NaN
    where not comparable), the mask of ``csm2map-compare --mask-out`` at ``tolerance``,
    and the saturation bits (see ``BAND_DESCRIPTIONS``)."""
    from rasterio.io import MemoryFile

    if product.diff is None or product.diff.shape != (grid.lines, grid.samples):
        raise ValueError("no difference on this grid to export")
    bands = (product.diff, mask_classes(product.flags, product.diff, tolerance),
             special_flags(reference, product))
    profile = {"driver": "GTiff", "width": grid.samples, "height": grid.lines,
               "count": len(bands), "dtype": "float32", "nodata": float("nan"),
               "transform": grid.transform, "crs": grid.crs, "compress": "deflate"}
    with MemoryFile() as mem:
        with mem.open(**profile) as ds:
            for k, (band, text) in enumerate(zip(bands, BAND_DESCRIPTIONS, strict=True), 1):
                ds.write(band.astype(np.float32), k)
                ds.set_band_description(k, text)
        return mem.read()


def _hex_rgb(colors: list[str] | tuple[str, ...]) -> np.ndarray:
    return np.array([[int(c[i:i + 2], 16) for i in (1, 3, 5)] for c in colors], np.uint8)


def _grey_rgb(values: np.ndarray, stretch: Stretch) -> np.ndarray:
    g = apply_stretch(values, stretch)
    rgb = np.repeat(g[..., None], 3, axis=2)
    rgb[~np.isfinite(values)] = 255
    return rgb


def _diff_rgb(diff: np.ndarray, span: float, palette: list[str]) -> np.ndarray:
    lut = _hex_rgb(palette)
    n = len(lut)
    idx = np.clip(np.nan_to_num((diff / span + 1.0) / 2.0 * n), 0, n - 1).astype(int)
    rgb = lut[idx]
    rgb[~np.isfinite(diff)] = 255
    return rgb


def _mask_rgb(cls: np.ndarray) -> np.ndarray:
    lut = np.vstack([[255, 255, 255], _hex_rgb([c[:7] for c in CLASS_COLORS[1:]])])
    return lut[np.clip(cls & 7, 0, len(lut) - 1)]


def view_png(csm: np.ndarray | None, stretch: Stretch, reference: np.ndarray | None,
             difference: np.ndarray | None, cls: np.ndarray | None, diff_span: float,
             palette: list[str], gap: int = 8) -> bytes:
    """The view's panes side by side as a PNG, in the page's colours: csm2map and the
    reference under ``stretch``, the difference on ``palette`` over ``±diff_span`` DN,
    the mask in its class colours (white = no data)."""
    from PIL import Image

    tiles = [t for t in (
        None if csm is None else _grey_rgb(csm, stretch),
        None if reference is None else _grey_rgb(reference, stretch),
        None if difference is None else _diff_rgb(difference, max(diff_span, 1e-6), palette),
        None if cls is None else _mask_rgb(cls)) if t is not None]
    if not tiles:
        raise ValueError("nothing to export")
    h = max(t.shape[0] for t in tiles)
    w = sum(t.shape[1] for t in tiles) + gap * (len(tiles) - 1)
    canvas = np.full((h, w, 3), 255, np.uint8)
    x = 0
    for t in tiles:
        canvas[:t.shape[0], x:x + t.shape[1]] = t
        x += t.shape[1] + gap
    buf = io.BytesIO()
    Image.fromarray(canvas).save(buf, format="PNG")
    return buf.getvalue()
