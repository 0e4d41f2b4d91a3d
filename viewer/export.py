"""The viewer's downloads: difference + mask as a GeoTIFF, the panes as a PNG."""

from __future__ import annotations

import io
from typing import TYPE_CHECKING

import numpy as np

from .panes import MASK_COLORS
from .stretch import Stretch, apply_stretch

if TYPE_CHECKING:
    from csm2map_core.grid.build import MapGrid

__all__ = ["difference_geotiff", "view_png", "DIVERGING"]

#: The diverging colour map of the difference pane (as hex, 256 entries).
DIVERGING = "RdBu_r"


def difference_geotiff(difference: np.ndarray, mask: np.ndarray, grid: MapGrid) -> bytes:
    """A 2-band float32 GeoTIFF on ``grid``: band 1 csm2map - reference (DN, NaN = none),
    band 2 the mask class (0 no data, 1 agree, 2 DN differs, 3 csm2map only, 4 ISIS only).
    """
    from rasterio.io import MemoryFile

    if difference.shape != (grid.lines, grid.samples) or mask.shape != difference.shape:
        raise ValueError(f"difference {difference.shape} / mask {mask.shape} do not fit the "
                         f"{grid.samples}x{grid.lines} grid")
    profile = {"driver": "GTiff", "width": grid.samples, "height": grid.lines, "count": 2,
               "dtype": "float32", "nodata": float("nan"), "transform": grid.transform,
               "crs": grid.crs, "compress": "deflate"}
    with MemoryFile() as mem:
        with mem.open(**profile) as ds:
            ds.write(difference.astype(np.float32), 1)
            ds.write(mask.astype(np.float32), 2)
            ds.set_band_description(1, "csm2map minus reference (DN)")
            ds.set_band_description(2, "mask: 0 no data, 1 agree, 2 DN differs, "
                                       "3 csm2map only, 4 ISIS only")
        return mem.read()


def _hex_rgb(colors: list[str] | tuple[str, ...]) -> np.ndarray:
    return np.array([[int(c[i:i + 2], 16) for i in (1, 3, 5)] for c in colors], np.uint8)


def _grey_rgb(values: np.ndarray, stretch: Stretch) -> np.ndarray:
    g = apply_stretch(values, stretch)
    rgb = np.repeat(g[..., None], 3, axis=2)
    rgb[~np.isfinite(values)] = 255
    return rgb


def _diff_rgb(diff: np.ndarray, span: float) -> np.ndarray:
    from holoviews.plotting.util import process_cmap

    lut = _hex_rgb(process_cmap(DIVERGING, 256))
    idx = np.clip(np.nan_to_num((diff / span + 1.0) / 2.0 * 255.0), 0, 255).astype(int)
    rgb = lut[idx]
    rgb[~np.isfinite(diff)] = 255
    return rgb


def _mask_rgb(mask: np.ndarray) -> np.ndarray:
    lut = np.vstack([[255, 255, 255], _hex_rgb(MASK_COLORS)]).astype(np.uint8)
    return lut[np.clip(mask, 0, 4)]


def view_png(csm: np.ndarray, stretch: Stretch, reference: np.ndarray | None = None,
             difference: np.ndarray | None = None, mask: np.ndarray | None = None,
             diff_span: float = 1.0, gap: int = 8) -> bytes:
    """The viewport's panes side by side as a PNG, in the colours the page uses:
    csm2map and reference under ``stretch``, difference on the diverging map over
    ``[-diff_span, diff_span]`` DN, the mask in its class colours (white = no data).
    """
    from PIL import Image

    tiles = [_grey_rgb(csm, stretch)]
    if reference is not None:
        tiles.append(_grey_rgb(reference, stretch))
    if difference is not None:
        tiles.append(_diff_rgb(difference, max(diff_span, 1e-6)))
    if mask is not None:
        tiles.append(_mask_rgb(mask))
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
