"""The viewer's downloads, GUI-free: GeoTIFFs of the comparison (the view's pixels or the
whole product's) and a PNG of the view as the page shows it.

GeoTIFFs are tiled and compressed, on the product grid (or the view's window of it):
the difference as float32 (NaN where not comparable), and the classes as uint8 (band 1
the mask of ``csm2map-compare --mask-out``, band 2 the saturation bits). The PNG draws
each pane as its frame on the page shows it (the same blocks, colours and overlays, at
the frame's screen size or twice that), with its title, colour bar and km axes.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from csm2map_core.compare.comparison import MASK_CLASSES, mask_classes
from csm2map_core.cube import special as sp

from .stretch import Stretch, apply_stretch

if TYPE_CHECKING:
    from csm2map_core.grid.map_grid import MapGrid

__all__ = ["difference_geotiff", "classes_geotiff", "saturation_bits", "BAND_DESCRIPTIONS",
           "PaneImage", "ColorBarSpec", "render_png", "grey_rgb", "diff_rgb", "mask_rgb",
           "TILE"]

#: Band 2's bits of the classes GeoTIFF: which side is saturated, and how.
ISIS_LOW, ISIS_HIGH, CSM_LOW, CSM_HIGH = 1, 2, 4, 8
BAND_DESCRIPTIONS = (
    "csm2map minus reference (DN; saturated pixels at their saturation DN)",
    "mask: 0 no data, 1 agree, 2 DN differs, 3 csm2map only, 4 ISIS only",
    "saturated: 1 reference Lrs/Lis, 2 reference His/Hrs, 4 csm2map low, 8 csm2map high",
)
#: GeoTIFF tile size (pixels).
TILE = 256


def saturation_bits(reference_special: np.ndarray | None,
                    csm_special: np.ndarray | None) -> np.ndarray:
    """The saturation bits of each pixel (uint8, see ``BAND_DESCRIPTIONS``)."""
    shape = next(a.shape for a in (reference_special, csm_special) if a is not None)
    flags = np.zeros(shape, np.uint8)
    for special, low, high in ((reference_special, ISIS_LOW, ISIS_HIGH),
                               (csm_special, CSM_LOW, CSM_HIGH)):
        if special is None:
            continue
        flags[(special == sp.LRS) | (special == sp.LIS)] |= low
        flags[(special == sp.HIS) | (special == sp.HRS)] |= high
    return flags


def _geotiff(bands: list[np.ndarray], grid: MapGrid, dtype: str, nodata: float | None,
             descriptions: tuple[str, ...], colors: tuple[str, ...] | None = None) -> bytes:
    from rasterio.io import MemoryFile

    lines, samples = bands[0].shape
    profile = {"driver": "GTiff", "width": samples, "height": lines, "count": len(bands),
               "dtype": dtype, "nodata": nodata, "transform": grid.transform, "crs": grid.crs,
               "compress": "deflate", "tiled": True, "blockxsize": TILE, "blockysize": TILE}
    with MemoryFile() as mem:
        with mem.open(**profile) as ds:
            for k, (band, text) in enumerate(zip(bands, descriptions, strict=True), 1):
                ds.write(band.astype(dtype, copy=False), k)
                ds.set_band_description(k, text)
            if colors is not None:
                ds.write_colormap(1, {k: (*_hex_rgb([colors[k][:7]])[0], 0 if k == 0 else 255)
                                      for k in MASK_CLASSES})
                ds.update_tags(1, classes=", ".join(f"{k} {v}" for k, v in MASK_CLASSES.items()))
        return mem.read()


def difference_geotiff(diff: np.ndarray, grid: MapGrid) -> bytes:
    """The difference (float32, NaN nodata) on ``grid`` (its shape)."""
    _check(diff, grid)
    return _geotiff([diff], grid, "float32", float("nan"), BAND_DESCRIPTIONS[:1])


def classes_geotiff(flags: np.ndarray, diff: np.ndarray, tolerance: float,
                    reference_special: np.ndarray | None, csm_special: np.ndarray | None,
                    grid: MapGrid, colors: tuple[str, ...]) -> bytes:
    """The mask of ``csm2map-compare --mask-out`` at ``tolerance`` (band 1, with the
    page's class colours) and the saturation bits (band 2), uint8 on ``grid``."""
    _check(flags, grid)
    bands = [mask_classes(flags, diff, tolerance), saturation_bits(reference_special,
                                                                   csm_special)]
    return _geotiff(bands, grid, "uint8", None, BAND_DESCRIPTIONS[1:], colors)


def _check(a: np.ndarray, grid: MapGrid) -> None:
    if a.shape != (grid.lines, grid.samples):
        raise ValueError(f"array {a.shape} is not on the {grid.samples} x {grid.lines} grid")


# --------------------------------------------------------------------------- the PNG


def _hex_rgb(colors: list[str] | tuple[str, ...]) -> np.ndarray:
    return np.array([[int(c[i:i + 2], 16) for i in (1, 3, 5)] for c in colors], np.uint8)


def grey_rgb(values: np.ndarray, stretch: Stretch) -> np.ndarray:
    """(h, w, 4) RGBA of values under a grey stretch (NaN transparent)."""
    rgba = np.empty((*values.shape, 4), np.uint8)
    rgba[..., :3] = apply_stretch(values, stretch)[..., None]
    rgba[..., 3] = np.where(np.isfinite(values), 255, 0)
    return rgba


def diff_rgb(diff: np.ndarray, span: float, palette: list[str]) -> np.ndarray:
    """(h, w, 4) RGBA of differences on a diverging palette over ±span (NaN transparent)."""
    lut = _hex_rgb(palette)
    n = len(lut)
    span = max(span, 1e-9)
    idx = np.clip(np.nan_to_num(np.floor((diff + span) / (2 * span) * n)), 0, n - 1).astype(int)
    rgba = np.empty((*diff.shape, 4), np.uint8)
    rgba[..., :3] = lut[idx]
    rgba[..., 3] = np.where(np.isfinite(diff), 255, 0)
    return rgba


def mask_rgb(cls: np.ndarray, colors: tuple[str, ...], saturated: str | None = None
             ) -> np.ndarray:
    """(h, w, 4) RGBA of mask values in the class colours (class 0 transparent); with
    ``saturated``, pixels with the saturation bit in that colour instead."""
    c = np.nan_to_num(np.asarray(cls, float), nan=0).astype(np.int64)
    lut = _hex_rgb([x[:7] for x in colors])
    rgba = np.empty((*c.shape, 4), np.uint8)
    k = np.clip(c & 7, 0, len(lut) - 1)
    rgba[..., :3] = lut[k]
    rgba[..., 3] = np.where(k == 0, 0, 255)
    if saturated is not None:
        sat = (c & 8) != 0
        rgba[sat, :3] = _hex_rgb([saturated])[0]
        rgba[sat, 3] = 255
    return rgba


@dataclass
class ColorBarSpec:
    """A colour bar: ``palette`` low to high over [lo, hi] with a ``title``, or class
    swatches (``labels``: label -> colour)."""

    title: str
    palette: list[str] = field(default_factory=list)
    lo: float = 0.0
    hi: float = 1.0
    labels: dict[str, str] = field(default_factory=dict)


@dataclass
class PaneImage:
    """One pane as the page draws it: ``layers`` RGBA images (bottom first) placed on
    the map rectangle ``image_bounds`` (left, bottom, right, top), seen through the
    frame's ``view`` (x0, x1, y0, y1) on ``frame`` (width, height) screen pixels; line
    overlays are (xs, ys, colour) in map metres (NaN breaks a line)."""

    title: str
    layers: list[np.ndarray]
    image_bounds: tuple[float, float, float, float]
    view: tuple[float, float, float, float]
    frame: tuple[int, int]
    colorbar: ColorBarSpec | None = None
    lines: list[tuple[np.ndarray, np.ndarray, str]] = field(default_factory=list)
    axis_unit: float = 1000.0  # km ticks
    y_down: bool = False  # y is minus the axis's value (image lines): labels say the value


def _font(size: int):
    from PIL import ImageFont

    return ImageFont.load_default(size=size)


def _sample(layer: np.ndarray, bounds: tuple[float, float, float, float],
            view: tuple[float, float, float, float], fw: int, fh: int) -> np.ndarray:
    """The frame's pixels of an image placed on ``bounds`` (Bokeh's nearest drawing)."""
    left, bottom, right, top = bounds
    x0, x1, y0, y1 = view
    h, w = layer.shape[:2]
    xs = x0 + (np.arange(fw) + 0.5) * (x1 - x0) / fw
    ys = y1 - (np.arange(fh) + 0.5) * (y1 - y0) / fh
    j = np.floor((xs - left) / (right - left) * w).astype(np.int64)
    i = np.floor((top - ys) / (top - bottom) * h).astype(np.int64)
    out = np.zeros((fh, fw, 4), np.uint8)
    ok_j, ok_i = (j >= 0) & (j < w), (i >= 0) & (i < h)
    sub = layer[np.clip(i, 0, h - 1)][:, np.clip(j, 0, w - 1)]
    out[:] = sub
    out[~ok_i] = 0
    out[:, ~ok_j] = 0
    return out


def _nice_ticks(lo: float, hi: float, n: int = 5) -> np.ndarray:
    span = hi - lo
    if not span > 0:
        return np.array([lo])
    raw = span / n
    e = 10.0 ** math.floor(math.log10(raw))
    step = next(m * e for m in (1, 2, 2.5, 5, 10) if raw <= m * e)
    return np.arange(math.ceil(lo / step) * step, hi + 1e-9 * span, step)


def _label(v: float) -> str:
    return f"{v:.6g}"


def _draw_pane(p: PaneImage, scale: int, fg: str, bg: str):
    from PIL import Image, ImageDraw

    fw, fh = p.frame[0] * scale, p.frame[1] * scale
    small, title_font = _font(10 * scale), _font(11 * scale)
    left_m, top_m, bottom_m = 52 * scale, 18 * scale, 30 * scale
    right_m = (92 if p.colorbar is not None else 12) * scale
    img = Image.new("RGB", (left_m + fw + right_m, top_m + fh + bottom_m), bg)
    frame = Image.new("RGBA", (fw, fh), bg)
    for layer in p.layers:
        frame.alpha_composite(Image.fromarray(_sample(layer, p.image_bounds, p.view, fw, fh),
                                              "RGBA"))
    draw = ImageDraw.Draw(frame)
    x0, x1, y0, y1 = p.view

    def to_px(xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        return np.column_stack([(xs - x0) / (x1 - x0) * fw, (y1 - ys) / (y1 - y0) * fh])

    for xs, ys, color in p.lines:
        pts = to_px(np.asarray(xs, float), np.asarray(ys, float))
        good = np.isfinite(pts).all(axis=1)
        run: list[tuple[float, float]] = []
        for ok, pt in zip(good, pts, strict=True):
            if ok:
                run.append((float(pt[0]), float(pt[1])))
            else:
                if len(run) > 1:
                    draw.line(run, fill=color, width=max(1, scale))
                run = []
        if len(run) > 1:
            draw.line(run, fill=color, width=max(1, scale))
    img.paste(frame.convert("RGB"), (left_m, top_m))
    d = ImageDraw.Draw(img)
    d.rectangle([left_m - 1, top_m - 1, left_m + fw, top_m + fh], outline=fg)
    d.text((left_m, 2 * scale), p.title, font=title_font, fill=fg)
    for t in _nice_ticks(x0 / p.axis_unit, x1 / p.axis_unit):
        px = left_m + (t * p.axis_unit - x0) / (x1 - x0) * fw
        d.line([(px, top_m + fh), (px, top_m + fh + 4 * scale)], fill=fg)
        text = _label(t)
        w = d.textlength(text, font=small)
        d.text((px - w / 2, top_m + fh + 5 * scale), text, font=small, fill=fg)
    d.text((left_m + fw / 2 - 25 * scale, top_m + fh + 17 * scale),
           "sample" if p.y_down else "map x (km)", font=small, fill=fg)
    for t in _nice_ticks(y0 / p.axis_unit, y1 / p.axis_unit):
        py = top_m + (y1 - t * p.axis_unit) / (y1 - y0) * fh
        d.line([(left_m - 4 * scale, py), (left_m, py)], fill=fg)
        text = _label(-t if p.y_down else t)
        w = d.textlength(text, font=small)
        d.text((left_m - 6 * scale - w, py - 6 * scale), text, font=small, fill=fg)
    if p.colorbar is not None:
        _draw_colorbar(d, p.colorbar, left_m + fw + 8 * scale, top_m, fh, scale, fg, small)
    return img


def _draw_colorbar(d, bar: ColorBarSpec, x: float, y: float, h: float, scale: int, fg: str,
                   font) -> None:
    w = 10 * scale
    if bar.labels:
        n = len(bar.labels)
        step = h / max(n, 1)
        for k, (text, color) in enumerate(reversed(bar.labels.items())):
            top = y + k * step
            d.rectangle([x, top, x + w, top + step - 1], fill=color[:7])
            d.text((x + w + 3 * scale, top + step / 2 - 6 * scale), text, font=font, fill=fg)
    else:
        n = len(bar.palette)
        for k, color in enumerate(reversed(bar.palette)):
            d.rectangle([x, y + k * h / n, x + w, y + (k + 1) * h / n], fill=color[:7])
        for t in _nice_ticks(bar.lo, bar.hi):
            py = y + (bar.hi - t) / (bar.hi - bar.lo) * h if bar.hi > bar.lo else y
            d.line([(x + w, py), (x + w + 3 * scale, py)], fill=fg)
            d.text((x + w + 4 * scale, py - 6 * scale), _label(t), font=font, fill=fg)
    d.text((x, y + h + 4 * scale), bar.title, font=font, fill=fg)


def render_png(panes: list[PaneImage], header: str, *, scale: int = 1, columns: int = 3,
               dark: bool = False) -> bytes:
    """The panes in the page's arrangement (``columns`` per row), a header line above:
    one PNG at the frames' screen size times ``scale``."""
    from PIL import Image, ImageDraw

    if not panes:
        raise ValueError("nothing to export")
    fg, bg = ("#d0d0d0", "#1e1e1e") if dark else ("#000000", "#ffffff")
    tiles = [_draw_pane(p, scale, fg, bg) for p in panes]
    cols = min(columns, len(tiles))
    rows = -(-len(tiles) // cols)
    tw = max(t.width for t in tiles)
    th = max(t.height for t in tiles)
    head = 20 * scale
    out = Image.new("RGB", (cols * tw, head + rows * th), bg)
    ImageDraw.Draw(out).text((6 * scale, 4 * scale), header, font=_font(11 * scale), fill=fg)
    for k, t in enumerate(tiles):
        out.paste(t, ((k % cols) * tw, head + (k // cols) * th))
    buf = io.BytesIO()
    out.save(buf, format="PNG")
    return buf.getvalue()
