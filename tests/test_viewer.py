"""The viewer at Python level: pure helpers, then the app on the real Galileo pair.

Views are asked for the way the page asks (``set_view``: a rectangle on a plot size);
what the panes' shared image source then holds is checked against the engine (the
csm2map product, block by block as ``isistools csm2map`` writes it), the ISIS product's
own pixels, ``compare_arrays`` and independent reductions (numpy, datashader).
"""

from __future__ import annotations

import asyncio
import io
import logging
import math
import time

import numpy as np
import pytest

from viewer.stretch import apply_stretch, compute_stretch

GALILEO_KERNELS = ("ssiAddendum005.ti", "pck00008_europa.tpc")
WORST = (854, 873)  # Galileo's worst pixel (0-based row, col): ISIS Hrs, csm2map 71


# --------------------------------------------------------------------------- helpers


def test_percentile_and_minmax_stretch_limits():
    values = np.arange(1001, dtype=np.float32)  # 0..1000
    values[5] = np.nan
    s = compute_stretch(values, "percentile", percentiles=(1, 99))
    finite = values[np.isfinite(values)]
    assert s.clim == pytest.approx(tuple(np.percentile(finite, [1, 99])))
    m = compute_stretch(values, "minmax")
    assert m.clim == (0.0, 1000.0)
    assert m.palette[0] == "#000000" and m.palette[-1] == "#ffffff"
    grey = apply_stretch(np.array([0.0, 500.0, 1000.0, np.nan]), m)
    assert grey.tolist() == [0, 128, 255, 0]  # bin 128 of 256


def test_histeq_palette_follows_the_cumulative_histogram():
    rng = np.random.default_rng(1)
    values = rng.exponential(10.0, 20000)  # skewed: most values are small
    s = compute_stretch(values, "histeq")
    grey = apply_stretch(np.array([np.median(values)]), s)[0]
    assert abs(int(grey) - 128) <= 6  # the median maps to mid-grey
    levels = [int(c[1:3], 16) for c in s.palette]
    assert levels == sorted(levels) and levels[0] == 0 and levels[-1] == 255
    linear = apply_stretch(np.array([np.median(values)]), compute_stretch(values, "minmax"))
    assert linear[0] < 40  # a linear stretch would leave the median dark


def test_flat_and_empty_stretch_do_not_divide_by_zero():
    from viewer.stretch import manual_stretch

    assert compute_stretch(np.full(10, 7.0), "minmax").clim == (6.5, 7.5)
    assert compute_stretch(np.full(10, np.nan), "percentile").clim == (0.0, 1.0)
    with pytest.raises(ValueError, match="stretch mode"):
        compute_stretch(np.ones(3), "gamma")
    assert manual_stretch(90, 20).clim == (20.0, 90.0)


def test_split_at_nan_and_swipe():
    from viewer.geometry import split_at_nan
    from viewer.panes import swipe

    x = np.array([0.0, 1, 2, np.nan, 4, 5, np.nan, 7])
    pieces = split_at_nan(x, x * 2)
    assert [p[:, 0].tolist() for p in pieces] == [[0, 1, 2], [4, 5]]
    a, b = np.zeros((2, 8)), np.ones((2, 8))
    assert swipe(a, b, 0.25)[0].tolist() == [0, 0, 1, 1, 1, 1, 1, 1]


def test_pyramid_levels_are_exact_block_reductions():
    from viewer.aggregate import extreme_pyramid, mean_pyramid

    rng = np.random.default_rng(3)
    v = rng.normal(size=(37, 53)).astype(np.float32)
    v[rng.random(v.shape) < 0.2] = np.nan
    flags = rng.integers(0, 64, v.shape).astype(np.uint8)
    means = mean_pyramid(v)
    ds, fs = extreme_pyramid(v, flags)
    for k in (1, 2, 3, 6):
        s = 2 ** k
        last = (means[k].shape[0] - 1, means[k].shape[1] - 1)
        for i, j in {(0, 0), (min(1, last[0]), min(2, last[1])), last}:
            block = v[i * s:(i + 1) * s, j * s:(j + 1) * s]
            finite = block[np.isfinite(block)]
            if finite.size:
                assert means[k][i, j] == pytest.approx(finite.mean(), rel=1e-5)
                assert ds[k][i, j] == finite[np.argmax(np.abs(finite))]
            else:
                assert np.isnan(means[k][i, j]) and np.isnan(ds[k][i, j])
            assert fs[k][i, j] == np.bitwise_or.reduce(flags[i * s:(i + 1) * s,
                                                             j * s:(j + 1) * s].ravel())
    assert means[-1].shape == (1, 1)
    assert means[-1][0, 0] == pytest.approx(np.nanmean(v), rel=1e-5)


# --------------------------------------------------------------------------- Galileo


@pytest.fixture(scope="module")
def galileo(data_dir):
    from conftest import need

    from viewer.data import ViewerData

    folder = data_dir / "galileo"
    cube, product = need(folder / "5165r.cub"), need(folder / "5165r.map.cub")
    kernels = [str(need(folder / k)) for k in GALILEO_KERNELS]
    return ViewerData.load(cube, product, kernels=kernels, map_file=product, matchmap=True)


@pytest.fixture(scope="module")
def isis_product(data_dir):
    from csm2map_core.compare.comparison import load_isis_product

    return load_isis_product(data_dir / "galileo" / "5165r.map.cub")


@pytest.fixture(scope="module")
def engine_product(galileo):
    """The csm2map product as ``isistools csm2map`` computes it (values as the GeoTIFF)."""
    p = galileo.projector
    return p.as_data(p.project())


@pytest.fixture()
def app(galileo):
    from viewer.app import Csm2MapViewer

    viewer = Csm2MapViewer(galileo)
    yield viewer
    viewer.close()


def _shown(app, column: str) -> np.ndarray:
    """The array a pane shows (row 0 at the top, as the map grid)."""
    return np.flipud(app.maps.source.data[column][0])


def _same(a, b) -> bool:
    return np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)


def _view_px(app, grid, row0, col0, rows, cols, width, height):
    """Ask for the map rectangle of product rows/cols on a plot of width x height."""
    res = grid.resolution
    x = (grid.ulx + col0 * res, grid.ulx + (col0 + cols) * res)
    y = (grid.uly - (row0 + rows) * res, grid.uly - row0 * res)
    app.set_view(x, y, width, height)
    return app.result


def _block_mean(a: np.ndarray, s: int) -> np.ndarray:
    """Independent NaN-aware block mean (numpy, padded with NaN)."""
    h, w = -(-a.shape[0] // s) * s, -(-a.shape[1] // s) * s
    pad = np.full((h, w), np.nan, np.float64)
    pad[:a.shape[0], :a.shape[1]] = a
    blocks = pad.reshape(h // s, s, w // s, s)
    with np.errstate(invalid="ignore"):
        return np.nanmean(blocks, axis=(1, 3))


def test_viewport_blocks_tile_the_product(isis_product):
    from viewer.viewport import Lattice, viewport_for

    grid = isis_product.grid
    xmin, xmax, ymin, ymax = grid.bounds
    res = grid.resolution
    # 1278 x 886 product px on a 400 x 300 plot: 3.2 px per screen px -> blocks of 4.
    vp = viewport_for(grid, (xmin, xmax), (ymin, ymax), 400, 300)
    assert (vp.stride, vp.samples, vp.lines, vp.row0, vp.col0) == (4, 320, 222, 0, 0)
    assert vp.block_index == (slice(0, 886), slice(0, 1278))
    assert vp.window(grid).ulx == pytest.approx(grid.ulx)
    assert vp.window(grid).resolution == pytest.approx(4 * res)
    for w in (1278, 640, 427, 320, 160, 80, 40, 10):
        vp = viewport_for(grid, (xmin, xmax), (ymin, ymax), w, w)
        ratio = 1278 / w
        assert vp.stride & (vp.stride - 1) == 0  # a power of two
        assert ratio / math.sqrt(2) <= vp.stride <= max(1, ratio * math.sqrt(2))
        assert vp.samples * vp.stride >= 1278 and (vp.samples - 1) * vp.stride < 1278
    # A rectangle inside: blocks start on multiples of the stride and cover it.
    x = (xmin + 301.3 * res, xmin + 701.9 * res)
    y = (ymax - 600.2 * res, ymax - 250.5 * res)
    vp = viewport_for(grid, x, y, 100, 100)
    assert vp.stride == 4 and vp.col0 == 300 and vp.row0 == 248
    rows, cols = vp.block_index
    assert rows.start <= 250 and rows.stop >= 601 and cols.start <= 301 and cols.stop >= 702
    left, bottom, right, top = vp.bounds
    assert left == pytest.approx(grid.ulx + 300 * res)
    assert top == pytest.approx(grid.uly - 248 * res)
    # Zoomed in past 1:1: every product pixel, clipped to the grid.
    vp = viewport_for(grid, (xmin - 10 * res, xmin + 50.5 * res),
                      (ymax - 40.2 * res, ymax + 3 * res), 600, 500)
    assert (vp.stride, vp.col0, vp.row0, vp.samples, vp.lines) == (1, 0, 0, 51, 41)
    assert viewport_for(grid, (xmax + res, xmax + 9 * res), (ymin, ymax), 100, 100) is None
    # The raw cube's lattice: CSM coordinates, line axis down.
    raw = viewport_for(Lattice.of_image((800, 800)), (100.2, 300.7), (50.0, 90.5), 50, 10)
    assert raw.stride == 4 and (raw.col0, raw.row0) == (100, 48)


def test_views_are_the_product_reduced_block_by_block(app, galileo, isis_product,
                                                      engine_product, tmp_path):
    """Zoomed out, each pane pixel is a reduction of every product pixel of its block
    (checked with numpy); at 1:1 the panes hold the product itself, as the GeoTIFF of
    ``isistools csm2map`` stores it, bit for bit."""
    import rasterio

    from csm2map_core.job.params import Cam2MapParameters
    from csm2map_core.job.pipeline import run_csm2map

    product, grid = isis_product, isis_product.grid
    r = _view_px(app, grid, 200, 300, 500, 600, 300, 250)  # 2 px per screen px
    vp = r.viewport
    assert vp.stride == 2 and (vp.row0, vp.col0) == (200, 300)
    rows, cols = vp.block_index
    crop = engine_product[rows, cols]
    assert _same(r.csm, _block_mean(crop, 2).astype(np.float32)) or np.allclose(
        r.csm, _block_mean(crop, 2), rtol=1e-6, equal_nan=True)
    dn = np.where(product.special[rows, cols] == 5, 255.0, product.values[rows, cols])
    d = crop - dn
    blocks = d.reshape(vp.lines, 2, vp.samples, 2).transpose(0, 2, 1, 3).reshape(
        vp.lines, vp.samples, 4)
    mag = np.where(np.isfinite(blocks), np.abs(blocks), -1)
    pick = np.take_along_axis(blocks, mag.argmax(axis=2)[..., None], axis=2)[..., 0]
    assert _same(r.diff, pick.astype(np.float32))
    # The panes show exactly these arrays, on the blocks' map rectangle.
    assert _same(_shown(app, "csm"), r.csm) and _same(_shown(app, "diff"), r.diff)
    src = app.maps.source.data
    left, bottom, right, top = vp.bounds
    assert (src["x"][0], src["y"][0], src["dw"][0], src["dh"][0]) == pytest.approx(
        (grid.ulx + 300 * grid.resolution, top - 250 * 2 * grid.resolution,
         600 * grid.resolution, 500 * grid.resolution))
    # 1:1: the product's pixels, as the job writes them.
    params = Cam2MapParameters(input=galileo.cube_path, output=tmp_path / "g.tif",
                               map_file=galileo.cube_path.parent / "5165r.map.cub",
                               matchmap=True, kernels=tuple(
                                   galileo.cube_path.parent / k for k in GALILEO_KERNELS))
    run_csm2map(params)
    with rasterio.open(params.output) as ds:
        written = ds.read(1)
    r = _view_px(app, grid, 400, 500, 250, 300, 600, 500)
    assert r.viewport.stride == 1 and r.reduction == "pixels"
    rows, cols = r.viewport.block_index
    assert np.array_equal(r.csm.view(np.uint32), written[rows, cols].view(np.uint32))
    assert "every product pixel" in app.figures["csm2map"].title.text


@pytest.fixture(scope="module")
def planted(galileo, engine_product):
    """Galileo's csm2map product compared with itself, but for one pixel 10 DN off and
    one pixel missing on the reference side."""
    import dataclasses

    from viewer.data import Reference

    values = engine_product.copy()
    values[500, 600] -= 10.0  # csm2map - reference = +10 there
    row = 150
    col = int(np.flatnonzero(np.isfinite(values[row]))[40])
    values[row, col] = np.nan
    ref = Reference(values, galileo.grid, "planted", "csm2map product, two pixels changed")
    data = dataclasses.replace(galileo, reference=ref, products=type(galileo.products)())
    return data, (row, col)


@pytest.mark.parametrize("source", ["product", "live"])
def test_planted_pixel_is_visible_at_every_zoom(planted, source, monkeypatch):
    """One disagreeing pixel (and one one-sided pixel) shows in the difference and mask
    panes and in the view's statistics at every zoom level (the issue's test), from the
    whole product and live (before it exists, or too large to hold); a datashader
    max-aggregation of |d| over the same canvas agrees; the titles say the reduction."""
    import dataclasses

    import datashader as ds
    import xarray as xr

    import viewer.data as data_module
    from viewer.app import Csm2MapViewer

    data, (orow, ocol) = planted
    if source == "live":
        monkeypatch.setattr(data_module, "PRODUCT_MEMORY", 1)
        data = dataclasses.replace(data, products=type(data.products)())
    grid = data.grid
    app = Csm2MapViewer(data)
    try:
        d_full = np.zeros(grid.shape)
        d_full[500, 600] = 10.0
        xmin, xmax, ymin, ymax = grid.bounds
        res = grid.resolution
        cases = [((xmin, xmax), (ymin, ymax), w, w * 886 // 1278)
                 for w in (1278, 640, 427, 320, 160, 80, 40, 10)]
        for half in (30, 120, 400):  # zoomed in around the pixel
            cx, cy = grid.ulx + 600.5 * res, grid.uly - 500.5 * res
            cases.append(((cx - half * res, cx + half * res),
                          (cy - half * res, cy + half * res), 300, 300))
        for x_range, y_range, w, h in cases:
            app.set_view(x_range, y_range, w, max(h, 1))
            r = app.result
            assert r.source == source and r.reduction != "preview"
            vp = r.viewport
            s = vp.stride
            i, j = (500 - vp.row0) // s, (600 - vp.col0) // s
            assert r.diff[i, j] == pytest.approx(10.0), (w, s)
            assert np.nanmax(np.abs(r.diff)) == pytest.approx(10.0)
            assert r.cls[i, j] & 7 == 2  # DN differs
            assert _shown(app, "diff")[i, j] == pytest.approx(10.0)
            assert _shown(app, "cls")[i, j] & 7 == 2
            stats = app._stats["view"]
            assert stats["max_abs"] == pytest.approx(10.0)
            if vp.block_index[0].start <= orow < vp.block_index[0].stop and \
                    vp.block_index[1].start <= ocol < vp.block_index[1].stop:
                assert r.cls[(orow - vp.row0) // s, (ocol - vp.col0) // s] & 7 == 3
                assert stats["csm_only"] == 1
            titles = {k: app.figures[k].title.text for k in
                      ("csm2map", "reference", "difference", "mask")}
            if s > 1:
                blocks = f"{s}×{s} px"
                assert f"mean of {blocks}" in titles["csm2map"]
                assert f"mean of {blocks}" in titles["reference"]
                assert f"largest |d| of {blocks}" in titles["difference"]
                assert f"most severe class of {blocks}" in titles["mask"]
            else:
                assert all("every product pixel" in t for t in titles.values()), titles
            # The oracle: datashader's max over the same blocks.
            rows, cols = vp.block_index
            crop = d_full[rows, cols]
            arr = xr.DataArray(crop[::-1], dims=["y", "x"],  # y ascending
                               coords={"y": np.arange(crop.shape[0]) + 0.5,
                                       "x": np.arange(crop.shape[1]) + 0.5})
            canvas = ds.Canvas(plot_width=-(-crop.shape[1] // s),
                               plot_height=-(-crop.shape[0] // s),
                               x_range=(0, -(-crop.shape[1] // s) * s),
                               y_range=(crop.shape[0] - -(-crop.shape[0] // s) * s,
                                        crop.shape[0]))
            agg = np.asarray(canvas.raster(arr, agg="max"))[::-1]
            assert np.nanmax(agg) == 10.0 and agg[i, j] == 10.0
    finally:
        app.close()


def test_demo_step_128_view_says_the_whole_product_max():
    """The issue's demo case: at step 128 the coarse-grid error (about 15 DN) lives
    between the grid nodes; the zoomed-out view and its statistics still say it."""
    from viewer.app import Csm2MapViewer
    from viewer.demo import demo_data

    app = Csm2MapViewer(demo_data(), step=128)
    try:
        whole = app._stats["whole"]
        assert whole["max_abs"] > 10
        assert app.result.viewport.stride > 1
        assert app._stats["view"]["max_abs"] == whole["max_abs"]
        assert float(np.nanmax(np.abs(app.result.diff))) == pytest.approx(whole["max_abs"])
    finally:
        app.close()


def test_galileo_opening_view_holds_both_isis_only_pixels(app):
    r = app.result
    assert r.viewport.stride > 1 and r.viewport.pixels == 1278 * 886
    assert int(np.count_nonzero((r.cls & 7) == 4)) == 2  # ISIS only: (342,159), (342,1210)
    assert int(np.count_nonzero((r.cls & 7) == 3)) == 1  # csm2map only: (390,147)
    assert app._stats["view"]["isis_only"] == 2 and app._stats["view"]["csm_only"] == 1


def test_preview_is_labelled(galileo, monkeypatch):
    """Without the whole product (too large to hold) and for a view too large to project
    live, the panes are a preview, and the titles and the status say so."""
    import dataclasses

    import viewer.data as data_module
    import viewer.views as views
    from viewer.app import Csm2MapViewer

    monkeypatch.setattr(data_module, "PRODUCT_MEMORY", 1)
    monkeypatch.setattr(views, "LIVE_PIXELS", 1000)
    data = dataclasses.replace(galileo, products=type(galileo.products)())
    app = Csm2MapViewer(data)
    try:
        assert app.result.reduction == "preview" and app.product is None
        for text in (app.status, app.figures["difference"].title.text,
                     app.figures["csm2map"].title.text):
            assert "PREVIEW" in text and "may be hidden" in text, text
        assert "too large" in app.status
        assert app._stats["view"] is None  # no statistics from a preview
        assert "GeoTIFF" not in app.export_reason() and app.export_reason()
    finally:
        app.close()


def test_worst_pixel_is_in_difference_mask_stats_and_export(app, galileo):
    import rasterio

    from csm2map_core.compare.comparison import compare_arrays

    ref = galileo.reference
    product = app.product
    assert product.diff[WORST] == -184.0
    whole = app._stats["whole"]
    assert whole["max_abs"] == 184.0 and whole["isis_saturated"] == 289
    assert "289" in app.stats_text and "184.000" in app.stats_text
    app.jump_to(*WORST)
    r = app.result
    assert r.viewport.stride == 1
    i, j = WORST[0] - r.viewport.row0, WORST[1] - r.viewport.col0
    assert r.diff[i, j] == -184.0 and r.cls[i, j] == (2 | 8)  # DN differs, saturated
    assert _shown(app, "cls")[i, j] == 10
    t = app.pointer(*_centre(galileo.grid, *WORST), pane="difference")
    assert t.ref_class == "Hrs" and t.ref_dn == 255.0 and t.difference == -184.0
    assert "counted as data" in dict(t.rows())["ISIS DN"]
    with rasterio.MemoryFile(app.geotiff_file().getvalue()) as mem, mem.open() as ds:
        assert ds.count == 3 and (ds.width, ds.height) == (1278, 886)
        d, mask, flags = ds.read(1), ds.read(2), ds.read(3)
        assert "saturated" in ds.descriptions[2]
    assert np.nanmax(np.abs(d)) == 184.0 and d[WORST] == -184.0
    engine = compare_arrays(ref.values, ref.special, product.csm, saturation=ref.saturation)
    assert np.array_equal(mask.astype(np.uint8), engine.mask)
    assert int(np.count_nonzero(flags.astype(np.uint8) & 2)) == 289  # ISIS His/Hrs


def _centre(grid, row, col):
    return grid.ulx + (col + 0.5) * grid.resolution, grid.uly - (row + 0.5) * grid.resolution


def test_class_names_everywhere(app):
    from viewer.tracking import class_name
    from viewer.views import CLASS_NAMES

    cb = next(c for c in app.figures["mask"].right if hasattr(c, "major_label_overrides"))
    assert set(cb.major_label_overrides.values()) >= {"agree", "DN differs", "csm2map only",
                                                      "ISIS only", "saturated"}
    assert app.maps.fcls.args["names"] == list(CLASS_NAMES)
    assert class_name(10, CLASS_NAMES) == "DN differs, saturated"
    assert class_name(13, CLASS_NAMES) == CLASS_NAMES[5]
    for hover in app.maps.hovers.values():
        assert ("class", "@cls{custom}") in hover.tooltips
    # The difference pane says what its green means, and only while it is drawn.
    assert "saturated" in app.saturated_legend.text and app.saturated_legend.visible
    app.mark_saturated = False
    assert not app.saturated_legend.visible
    assert not [r for r in app.figures["difference"].renderers
                if r.name == "saturated" and r.visible]


def test_tooltip_and_table_name_the_same_pixel(app, galileo, engine_product):
    """The tracking table reads the block the hover reads (same array, same index as
    Bokeh's image hit test), and the product pixel under the point, with ISIS 1-based
    labels from the same arithmetic as the hover's formatter."""
    from viewer.tracking import fmt
    from viewer.viewport import isis_range_label

    grid = galileo.grid
    res = grid.resolution
    for stride_px, size in ((1, 200), (2, 400), (8, 1278)):
        r = _view_px(app, grid, 0, 0, size * 886 // 1278, size, size // stride_px,
                     size * 886 // 1278 // stride_px)
        vp = r.viewport
        assert vp.stride == stride_px
        s = vp.stride
        points = [(100, 150), (101, 150), (140, 170)]
        for row, col in points:
            for dx, dy in ((0.5, 0.5), (0.01, 0.01), (s - 0.01, s - 0.01)):
                c0, r0 = col - col % s, row - row % s
                x = grid.ulx + (c0 + dx) * res
                y = grid.uly - (r0 + dy) * res
                if not (vp.row0 <= r0 < vp.row0 + vp.lines * s):
                    continue
                t = app.pointer(x, y, "csm2map")
                i, j = (r0 - vp.row0) // s, (c0 - vp.col0) // s
                assert r.block_at(x, y) == (i, j)
                assert t.shown["csm2map"] == fmt(float(r.csm[i, j]), ".3f")
                assert t.shown["d"] == fmt(float(r.diff[i, j]), "+.3f")
                assert t.shown["block"] == (
                    f"{isis_range_label(c0, s, grid.samples)}, "
                    f"{isis_range_label(r0, s, grid.lines)}")
                pr, pc = t.row, t.col
                assert r0 <= pr < r0 + s and c0 <= pc < c0 + s
                assert t.csm_dn == (None if not np.isfinite(engine_product[pr, pc])
                                    else float(engine_product[pr, pc]))
    # The hover's formatter gets the stride of the view it labels.
    assert app.maps.fx.args["k"] == app.result.viewport.stride
    assert app.maps.fx.args["o"] == grid.ulx and app.maps.fy.args["o"] == grid.uly
    assert isis_range_label(873, 1, 1278) == "874"
    assert isis_range_label(873, 16, 1278) == "865–880"
    assert isis_range_label(1277, 16, 1278) == "1265–1278"


def test_raw_pane_shows_stored_dns_and_tracks(app, galileo):
    raw = galileo.raw
    assert raw.dn_format == ".0f"  # an 8-bit cube: integers
    app.set_raw_view((330.0, 340.0), (200.0, 210.0), 400, 400)
    vp, values = app._raw_result
    assert vp.stride == 1
    assert _same(app.raw_source.data["raw"][0], raw.values[vp.block_index])
    assert ("raw DN", "@raw{0}") in app.raw_hover.tooltips
    t = app.pointer(334.088, 205.6, pane="raw")
    assert (t.sample, t.line) == (334.088, 205.6)
    rows = dict(t.rows())
    assert rows["Raw sample, line"].startswith("335, 206 (334.59, 206.10)")
    assert rows["Raw DN"] == format(float(raw.values[205, 334]), ".0f")
    assert t.shown["raw DN"] == rows["Raw DN"]
    assert t.shown["raw block"] == "335, 206"
    # The map cursor goes where the raw point is seen on the map.
    mx, my = galileo.projector.image_to_map(np.array([205.6]), np.array([334.088]))
    assert app.maps.cursor.data["x"][0] == pytest.approx(float(mx[0]))
    assert app.maps.cursor.data["y"][0] == pytest.approx(float(my[0]))


def test_settings_re_render_the_view(app, galileo):
    grid = galileo.grid
    before = _view_px(app, grid, 300, 400, 200, 300, 600, 400)
    assert before.viewport.stride == 1
    app.interp = "nearest"
    after = app.result
    assert after.request > before.request and after.viewport == before.viewport
    nearest = galileo.projector.with_params(interp="nearest")
    engine = nearest.as_data(nearest.project())
    rows, cols = after.viewport.block_index
    assert _same(after.csm, engine[rows, cols]) and not _same(after.csm, before.csm)
    assert _same(_shown(app, "csm"), engine[rows, cols])
    # Saturated input pixels picked by nearest are data (255), as in the ISIS product.
    whole = app._stats["whole"]
    assert whole["isis_saturated"] == 289 and whole["isis_only"] <= 2
    app.param.update(step=4, dense=True)
    dense = galileo.projector.with_params(interp="nearest", step=4, dense=True)
    assert _same(app.result.csm, dense.as_data(dense.project())[rows, cols])


def test_unreadable_dem_says_so_and_keeps_the_previous_settings(app, tmp_path):
    bad = tmp_path / "not_a_dem.cub"
    bad.write_text("this is not a cube")
    good = app.result
    app.shape_model = str(bad)
    assert app.error and "previous settings" in app.error
    assert app.shape_model == "auto"
    app.interp = "bilinear"  # still working
    assert app.result.request > good.request and not app.error


def test_tracking_reports_both_products_and_the_raw_pixel(app, galileo, isis_product,
                                                          engine_product):
    product, grid = isis_product, isis_product.grid
    row, col = 440, 640
    x, y = _centre(grid, row, col)
    t = app.pointer(x, y, "difference")
    assert (t.row, t.col) == (row, col)
    assert t.ref_dn == float(product.values[row, col])
    assert t.csm_dn == float(engine_product[row, col])
    assert t.difference == pytest.approx(t.csm_dn - t.ref_dn, abs=1e-4)
    line, sample = galileo.projector.map_to_image(np.array([x]), np.array([y]))
    assert (t.line, t.sample) == pytest.approx((line[0], sample[0]))
    assert t.raw_dn == float(galileo.raw.values[math.floor(t.line), math.floor(t.sample)])
    lat, lon = grid.projection.to_latlon(np.array([x]), np.array([y]))
    assert (t.lat, t.lon) == pytest.approx((lat[0], lon[0]))
    assert app.raw_cursor.data == {"x": [pytest.approx(t.sample)], "y": [pytest.approx(t.line)]}
    assert f"{app._stats['whole']['both_valid']:,}" in app.stats_text
    assert "874" not in app.track_text and f"{col + 1}, {row + 1}" in app.track_text


def test_tracking_without_the_whole_product_reads_the_product_pixel(galileo, monkeypatch):
    import dataclasses

    import viewer.data as data_module
    from viewer.app import Csm2MapViewer

    monkeypatch.setattr(data_module, "PRODUCT_MEMORY", 1)
    app = Csm2MapViewer(dataclasses.replace(galileo, products=type(galileo.products)()))
    try:
        g = galileo.grid
        for row, col in ((300, 450), (401, 602)):
            t = app.pointer(*_centre(g, row, col))
            want = galileo.projector.project(g.subgrid(row, col, 1, 1)).values[0, 0]
            assert t.csm_dn == pytest.approx(float(want)) and t.csm_source == "1-px window"
    finally:
        app.close()


def test_raw_pane_outline_is_the_viewport_through_the_sensor(app, galileo):
    data = app.raw_outline.data
    pts = np.vstack([np.column_stack([xs, ys]) for xs, ys in zip(data["xs"], data["ys"],
                                                                  strict=True)])
    assert len(pts) > 100
    left, bottom, right, top = app.result.bounds
    x, y = galileo.projector.image_to_map(pts[:, 1], pts[:, 0])
    ok = np.isfinite(x)
    on_edge = (np.isclose(x[ok], left, atol=1.0) | np.isclose(x[ok], right, atol=1.0)
               | np.isclose(y[ok], bottom, atol=1.0) | np.isclose(y[ok], top, atol=1.0))
    assert ok.mean() > 0.5 and on_edge.mean() > 0.99


def test_stretch_ignores_special_pixels_and_the_raw_pane_has_its_own(app, galileo):
    from csm2map_core.cube import special as sp

    product = app.product
    valid = product.csm[(product.special == sp.VALID) & np.isfinite(product.csm)]
    want = np.percentile(valid, [0.5, 99.5])
    assert (app.grey.low, app.grey.high) == pytest.approx(tuple(want))
    assert app.grey.high < 255  # the saturated pixels (255) are left out
    before = (app.grey.low, app.grey.high)
    _view_px(app, galileo.grid, 600, 700, 3, 4, 400, 300)  # zoomed to 4 x 3 px
    assert (app.grey.low, app.grey.high) == before  # whole-product scope: unchanged
    app.stretch_scope = "view"
    assert (app.grey.low, app.grey.high) != before
    # The raw pane: its own stretch from the raw cube, untouched by the map's.
    raw = galileo.raw
    raw_want = np.percentile(raw.values[raw.special == sp.VALID], [0.5, 99.5])
    assert (app.raw_grey.low, app.raw_grey.high) == pytest.approx(tuple(raw_want))
    app.stretch_mode = "minmax"
    assert (app.raw_grey.low, app.raw_grey.high) == pytest.approx(tuple(raw_want))
    # Typed limits: a manual stretch that no view changes.
    app.stretch_hi = 120.0
    assert app.stretch_mode == "manual" and app.grey.high == 120.0
    _view_px(app, galileo.grid, 0, 0, 886, 1278, 400, 300)
    assert app.grey.high == 120.0
    app.raw_lo = 10.0
    assert app.raw_stretch_mode == "manual" and app.raw_grey.low == 10.0


def test_difference_scale_is_symmetric_stable_and_lockable(app, galileo):
    product = app.product
    finite = np.abs(product.diff[np.isfinite(product.diff)])
    p999 = np.percentile(finite, 99.9)
    span = app.diff_map.high
    assert app.diff_map.low == -span and p999 <= span <= 2.5 * p999
    assert span == app.product.diff_span(1.0)
    cb = next(c for c in app.figures["difference"].right if hasattr(c, "color_mapper"))
    assert cb.color_mapper is app.diff_map and cb.title == "DN"
    assert "(DN)" in app.figures["difference"].title.text
    for rect in ((0, 0, 886, 1278), (300, 300, 50, 60), (700, 800, 20, 20)):
        _view_px(app, galileo.grid, *rect, 400, 300)
        assert (app.diff_map.low, app.diff_map.high) == (-span, span)
    app.diff_span = 7.5
    assert app.diff_scale == "manual"
    _view_px(app, galileo.grid, 100, 100, 400, 400, 400, 300)
    assert (app.diff_map.low, app.diff_map.high) == (-7.5, 7.5)
    app.diff_scale = "view"
    assert app.diff_map.high != 7.5 and app.diff_map.low == -app.diff_map.high


def test_ab_pane_one_control_blink_labels_both_phases(app):
    assert "blink" not in [p for p in app.param if p != "blink_ms" and p != "blink_phase"]
    assert app.param.ab_mode.objects == ["swipe", "blink", "csm2map", "ISIS"]
    fig = app.figures["A/B"]
    visible = lambda: {r.name for r in fig.renderers if r.visible and r.name in  # noqa: E731
                       ("swipe", "A", "B")}
    app.swipe_position = 0.25
    ab = _shown(app, "ab")
    cut = round(0.25 * app.result.csm.shape[1])
    assert _same(ab[:, :cut], app.result.csm[:, :cut])
    assert _same(ab[:, cut:], app.result.ref[:, cut:])
    assert visible() == {"swipe"}
    app.ab_mode = "blink"
    assert visible() == {"A"} and app.blink_label.text == "csm2map"
    assert "now csm2map" in fig.title.text
    app._blink_tick()
    assert visible() == {"B"} and app.blink_label.text == "ISIS"
    assert "now ISIS" in fig.title.text
    assert app.blink_label.text_color == "#ffffff" and app.blink_label.background_fill_alpha > 0.5
    app.ab_mode = "ISIS"
    assert visible() == {"B"} and app._blink_cb is None


def test_exports_geotiff_and_png(app):
    import rasterio
    from PIL import Image

    r = app.result
    with rasterio.MemoryFile(app.geotiff_file().getvalue()) as mem, mem.open() as ds:
        assert ds.count == 3 and (ds.width, ds.height) == (1278, 886)
        assert _same(ds.read(1), app.product.diff)
        assert ds.transform.almost_equals(app.data.grid.transform)
    png = Image.open(io.BytesIO(app.png_file().getvalue()))
    assert png.size == (4 * r.viewport.samples + 3 * 8, r.viewport.lines)


def test_stale_view_requests_are_dropped(app, galileo):
    grid = galileo.grid
    xmin, xmax, ymin, ymax = grid.bounds
    first = ((xmin, (xmin + xmax) / 2), (ymin, ymax))
    last = (((xmin + xmax) / 2, xmax), ((ymin + ymax) / 2, ymax))

    async def pan_twice():
        app.set_view(first[0], first[1], 300, 300)
        app.set_view(last[0], last[1], 300, 300)
        for _ in range(400):
            await asyncio.sleep(0.01)
            if not app.busy and app.result.request == app._seq["view"]:
                return

    before = app.dropped
    asyncio.run(pan_twice())
    assert app.dropped == before + 1
    vp = app.result.viewport
    assert vp.bounds[0] >= (xmin + xmax) / 2 - grid.resolution * vp.stride


def test_layout_builds_without_bokeh_warnings_and_grows(app, galileo):
    from bokeh.core.validation import check_integrity
    from bokeh.document import Document
    from bokeh.models import Row

    doc = Document()
    root = app.__panel__().get_root(doc)
    doc.add_root(root)
    assert isinstance(root, Row)
    issues = check_integrity(doc.models)
    assert issues.warning == [] and issues.error == []
    for name, fig in app.figures.items():
        assert fig.sizing_mode == "stretch_both", name
        assert fig.min_border_right == app.figures["csm2map"].min_border_right
        for axis in (*fig.below, *fig.left):
            if hasattr(axis, "formatter"):
                assert "tick / 1000" in axis.formatter.code and "km" in axis.axis_label
    assert app.raw_fig.sizing_mode == "stretch_both"
    # Lat/lon grid: lines of latitude and longitude over the product.
    xs = app.maps.graticule.data["xs"]
    labels = app.maps.graticule_labels.data["text"]
    assert len(xs) >= 4 and len(set(labels)) >= 4
    app.show_graticule = False
    assert app.maps.graticule.data["xs"] == []
    # Maximise one pane.
    app.focus = "difference"
    assert [n for n, p in app._page.panes.items() if p.visible] == ["difference"]
    assert app._page.grid.ncols == 1
    app.focus = "none"
    assert all(p.visible for p in app._page.panes.values()) and app._page.grid.ncols == 3


def test_without_isis_the_isis_panes_say_so(data_dir):
    from conftest import need

    from viewer.app import Csm2MapViewer
    from viewer.data import ViewerData

    folder = data_dir / "galileo"
    data = ViewerData.load(need(folder / "5165r.cub"), None,
                           kernels=[str(folder / k) for k in GALILEO_KERNELS],
                           map_file=folder / "5165r.map.cub", matchmap=True)
    assert any("No ISIS product given" in m for m in data.messages)
    viewer = Csm2MapViewer(data)
    try:
        assert viewer.result.ref is None and np.isfinite(viewer.result.csm).any()
        assert list(viewer.figures) == ["csm2map"]  # no ISIS, difference, mask, A/B
        assert viewer.map_panes() == ["csm2map", "raw"]
        viewer.__panel__()
        assert "need a reference" in viewer.stats_text
        assert viewer._page.widgets["geotiff"].disabled
    finally:
        viewer.close()


def test_isis_without_map_uses_its_grid_quietly(data_dir, galileo):
    """``--isis`` without ``map=``: the ISIS product's grid (as matchmap=yes), said in a
    quiet note, not in a warning; the statistics equal those of the explicit call."""
    import panel as pn
    from conftest import need

    from viewer.app import Csm2MapViewer
    from viewer.data import ViewerData, same_grid
    from viewer.panel_app import parse_args

    folder = data_dir / "galileo"
    kernels = [a for k in GALILEO_KERNELS for a in ("--kernel", str(folder / k))]
    params, isis = parse_args([f"from={need(folder / '5165r.cub')}",
                               f"isis={folder / '5165r.map.cub'}", *kernels])
    assert params.map_file is None
    data = ViewerData.load(params, isis)
    assert not any("another grid" in m for m in data.messages)
    assert any("ISIS product's" in n and "matchmap" in n for n in data.notes)
    assert same_grid(data.reference.grid, data.projector.grid)
    app, explicit = Csm2MapViewer(data), Csm2MapViewer(galileo)
    try:
        a, b = app._stats["whole"], explicit._stats["whole"]
        assert (a["max_abs"], a["mean"], a["isis_only"], a["csm_only"]) == (
            b["max_abs"], b["mean"], b["isis_only"], b["csm_only"])
        layout = app.__panel__()
        notes = [p for p in layout.select(pn.pane.HTML) if "csm2map-note" in p.css_classes]
        assert any("matchmap" in n.object for n in notes)
    finally:
        app.close()
        explicit.close()


def test_isis_product_on_another_grid_is_compared_on_its_grid(data_dir, tmp_path,
                                                              isis_product):
    """A crop of the ISIS product (another grid): csm2map is computed on the crop's grid."""
    from csm2map_core.cube.writer import write_cube
    from viewer.app import Csm2MapViewer
    from viewer.data import ViewerData

    product, grid = isis_product, isis_product.grid
    rows, cols = slice(100, 600), slice(200, 900)
    mapping = dict(product.grid.mapping)
    mapping["UpperLeftCornerX"] = grid.ulx + cols.start * grid.resolution
    mapping["UpperLeftCornerY"] = grid.uly - rows.start * grid.resolution
    crop = write_cube(tmp_path / "crop.map.cub", product.values[rows, cols],
                      special=product.special[rows, cols], pixel_type="UnsignedByte",
                      groups={"Mapping": mapping})
    folder = data_dir / "galileo"
    data = ViewerData.load(folder / "5165r.cub", crop,
                           kernels=[str(folder / k) for k in GALILEO_KERNELS],
                           map_file=folder / "5165r.map.cub", matchmap=True)
    assert any("another grid" in m for m in data.messages)
    assert (data.grid.samples, data.grid.lines) == (700, 500)
    assert data.projector.grid.ulx == pytest.approx(mapping["UpperLeftCornerX"])
    viewer = Csm2MapViewer(data)
    try:
        assert _same(data.reference.values, product.values[rows, cols])
        r = _view_px(viewer, data.grid, 0, 0, 200, 300, 600, 400)
        assert r.viewport.stride == 1
        assert _same(r.ref, data.reference.dn[r.viewport.block_index])
        assert viewer._stats["view"]["both_valid"] > 10000
    finally:
        viewer.close()


def test_cube_without_spice_shows_the_message_and_the_isis_product(data_dir, caplog):
    """No SPICE: the panes that need csm2map say why, the ISIS pane shows the product,
    both downloads are disabled (nothing to export), and nothing logs an error."""
    from bokeh.document import Document
    from conftest import need

    from viewer.app import Csm2MapViewer
    from viewer.data import ViewerData

    cube = need(data_dir / "formats" / "FC21B0037339_15142232818F1C_3bands_truncated.cub")
    data = ViewerData.load(cube, data_dir / "galileo" / "5165r.map.cub")
    assert data.projector is None
    assert any("cannot project" in m or "failed" in m for m in data.messages)
    with caplog.at_level(logging.WARNING):
        viewer = Csm2MapViewer(data)
        try:
            r = viewer.result
            assert r.csm is None and r.diff is None and np.isfinite(r.ref).any()
            texts = [m.text for m in viewer.figures["csm2map"].center if hasattr(m, "text")]
            assert any("No csm2map projection" in t for t in texts)
            viewer.__panel__().get_root(Document())
            assert viewer._page.widgets["geotiff"].disabled and viewer._page.widgets["png"].disabled
            # Even if asked (a stale page): a message, an empty file, no exception.
            assert viewer.geotiff_file().getvalue() == b"" and "No GeoTIFF" in viewer.error
        finally:
            viewer.close()
    assert not [rec for rec in caplog.records if rec.levelno >= logging.ERROR]


def test_tolerance_is_checked_not_ignored(app):
    from bokeh.document import Document

    app.__panel__().get_root(Document())
    widget = app._page.widgets["tolerance"]
    widget.value = -1
    assert app.tolerance == 1.0 and widget.value == 1.0
    assert "must be a number ≥ 0" in app.error and "-1" in app.error
    widget.value = 25.0  # no upper bound
    assert app.tolerance == 25.0 and app.error == ""
    assert "tolerance 25 DN" in app.figures["mask"].title.text
    assert app._stats["whole"]["tolerance"] == 25.0


def test_hotspots_list_and_jump(app, galileo):
    data = app.hot_source.data
    first = {k: data[k][0] for k in ("kind", "sample", "line", "csm", "isis", "d")}
    assert first == {"kind": "worst |d|", "sample": 874, "line": 855, "csm": 71.0,
                     "isis": "255 (Hrs)", "d": -184.0}
    kinds = data["kind"]
    assert kinds.count("ISIS only") == 2 and kinds.count("csm2map only") == 1
    at = {(k, s, ln) for k, s, ln in zip(kinds, data["sample"], data["line"], strict=True)}
    assert {("ISIS only", 160, 343), ("ISIS only", 1211, 343),
            ("csm2map only", 148, 391)} <= at
    assert kinds.count("saturated") == 50 and data["d"][kinds.index("saturated")] == -184.0
    app.hot_source.selected.indices = [0]
    r = app.result
    assert r.viewport.stride == 1
    i, j = WORST[0] - r.viewport.row0, WORST[1] - r.viewport.col0
    assert r.diff[i, j] == -184.0
    assert app.nav.data["m"][0] == pytest.approx(galileo.grid.resolution / 8)
    assert (app.maps.cursor.data["x"][0], app.maps.cursor.data["y"][0]) == pytest.approx(
        _centre(galileo.grid, *WORST))


def test_histogram_counts_every_compared_pixel(app):
    data = app._hist_source.data
    whole = np.nan_to_num(np.asarray(data["whole"], float))
    assert whole.sum() == app._stats["whole"]["compared"]
    left, right = np.asarray(data["left"]), np.asarray(data["right"])
    assert left[0] == -right[-1] and np.allclose(right - left, right[0] - left[0])
    view = np.nan_to_num(np.asarray(data["view"], float))
    assert view.sum() == app._stats["view"]["compared"]


def test_demo_compares_with_the_dense_exact_projection_and_clips_to_the_footprint():
    from viewer.app import Csm2MapViewer
    from viewer.demo import demo_data

    data = demo_data()
    assert data.demo and data.reference is not None
    assert any("dense, exact projection" in m for m in data.messages)
    dense = data.projector.with_params(dense=True, warp="exact").project()
    assert _same(data.reference.values, data.projector.as_data(dense))
    assert data.has_footprint and data.image_footprint
    viewer = Csm2MapViewer(data)
    try:
        assert viewer.show_footprint
        assert len(viewer.maps.footprint.data["xs"]) >= 1
        before = np.isfinite(viewer.product.csm).sum()
        viewer.clip_to_footprint = True
        clipped = data.projector.with_params(clip_to_footprint=True)
        expected = clipped.as_data(clipped.project())
        assert _same(viewer.product.csm, expected)
        assert np.isfinite(viewer.product.csm).sum() <= before
        assert viewer._stats["whole"]["both_valid"] > 0
        viewer.show_footprint = False
        assert viewer.maps.footprint.data["xs"] == []
    finally:
        viewer.close()


def test_footprint_overlay_in_map_and_image_space(galileo):
    """With a footprint polygon (here: a box inside the product) both overlays draw it,
    the image one through the sensor model. A cube without a Polygon blob gets the
    footprint computed as footprintinit would, and the page says so."""
    from dataclasses import replace

    from shapely.geometry import box

    from viewer.app import Csm2MapViewer
    from viewer.data import _image_footprint

    assert galileo.has_footprint and galileo.footprint_source == "computed"
    assert any(n.startswith("Footprint: computed") for n in galileo.notes)
    assert not any("Footprint overlay off" in m for m in galileo.messages)
    g = galileo.grid
    fp = box(g.ulx + 400 * g.resolution, g.uly - 600 * g.resolution,
             g.ulx + 800 * g.resolution, g.uly - 300 * g.resolution)
    data = replace(galileo, footprint=fp, image_footprint=_image_footprint(galileo.projector, fp))
    viewer = Csm2MapViewer(data)
    try:
        assert viewer.show_footprint
        fpd = viewer.maps.footprint.data
        ring = np.column_stack([fpd["xs"][0], fpd["ys"][0]])
        np.testing.assert_allclose(ring, np.asarray(fp.exterior.coords))
        raw = viewer.raw_footprint.data
        img = np.column_stack([raw["xs"][0], raw["ys"][0]])
        line, sample = galileo.projector.map_to_image(ring[:, 0], ring[:, 1])
        np.testing.assert_allclose(img, np.column_stack([sample, line])[:len(img)])
        viewer.show_footprint = False
        assert viewer.maps.footprint.data["xs"] == [] and viewer.raw_footprint.data["xs"] == []
    finally:
        viewer.close()


def test_serve_viewer_takes_the_cli_parameters_and_serves_the_page(data_dir):
    """What ``isistools csm2map-view`` calls: Cam2MapParameters in, a page out."""
    import urllib.request

    import panel as pn

    from csm2map_core.job.params import Cam2MapParameters
    from viewer.panel_app import parse_args
    from viewer.serve import free_port, serve_viewer

    folder = data_dir / "galileo"
    kernels = [a for k in GALILEO_KERNELS for a in ("--kernel", str(folder / k))]
    params, isis = parse_args([str(folder / "5165r.cub"), "--isis", str(folder / "5165r.map.cub"),
                               f"map={folder / '5165r.map.cub'}", "matchmap=yes", *kernels])
    assert isinstance(params, Cam2MapParameters) and params.matchmap
    port = free_port()
    try:
        serve_viewer(params, isis=isis, port=port, open_browser=False, threaded=True, warm=False)
        for _ in range(100):
            try:
                html = urllib.request.urlopen(f"http://localhost:{port}/", timeout=30).read()
                break
            except OSError:
                time.sleep(0.1)
        assert b"bokeh" in html.lower() and b"csm2map viewer: 5165r.cub" in html
    finally:
        pn.state.kill_all_servers()


def test_whole_products_are_kept_as_far_as_memory_holds_them(galileo, monkeypatch):
    import dataclasses

    import viewer.data as data_module

    data = dataclasses.replace(galileo, products=type(galileo.products)())
    p = data.projector
    settings = [p, p.with_params(interp="nearest"), p.with_params(interp="bilinear")]
    jobs = [data.product_job(s) for s in settings]
    held = jobs[-1].future.result().nbytes
    # the estimate the budget uses is the memory a product holds, rounded up
    assert held <= data.product_bytes <= 1.15 * held
    assert list(data.products) == [s.params for s in settings[1:]]  # PRODUCTS_KEPT = 2
    monkeypatch.setattr(data_module, "PRODUCT_MEMORY", int(1.5 * data.product_bytes))
    data.product_job(settings[0])
    assert list(data.products) == [settings[0].params]  # room for one only
    monkeypatch.setattr(data_module, "PRODUCT_MEMORY", data.product_bytes - 1)
    assert not data.holds_products and data.product_job(settings[1]) is None


def test_a_link_carries_typed_limits_only(app, galileo):
    """Typed stretches and scales go into the link's ``limits``; computed ones do not; a
    link's limits come back as typed ones, even with the mode set in the same link."""
    from viewer.app import Csm2MapViewer, parse_limits
    from viewer.serve import URL_KEYS

    assert URL_KEYS["limits"] == "limits" and URL_KEYS["raw_stretch_mode"] == "raw_stretch"
    assert app.limits == ""  # computed stretches and scale
    app.param.update(stretch_lo=20.0, stretch_hi=180.0)
    app.diff_span = 2.5
    assert app.stretch_mode == "manual" and app.diff_scale == "manual"
    assert app.limits == "grey:20,180 diff:2.5"
    app.stretch_mode = "percentile"
    assert app.limits == "diff:2.5"
    other = Csm2MapViewer(galileo)
    try:
        # as Panel applies a link: every value first, then the watchers
        other.param.update(stretch_mode="manual", raw_stretch_mode="manual",
                           limits="grey:20,180 raw:3,90 diff:2.5")
        assert (other.stretch_lo, other.stretch_hi) == (20.0, 180.0)
        assert (other.grey.low, other.grey.high) == (20.0, 180.0)
        assert (other.raw_lo, other.raw_hi, other.raw_stretch_mode) == (3.0, 90.0, "manual")
        assert (other.diff_map.low, other.diff_map.high) == (-2.5, 2.5)
        assert other.diff_scale == "manual"
        assert other.limits == "grey:20,180 raw:3,90 diff:2.5"
    finally:
        other.close()
    for bad in ("grey:1", "grey:5,1", "tint:1,2", "diff:x", "raw:0,nan"):
        with pytest.raises(ValueError, match="limits"):
            parse_limits(bad)


def test_one_crosshair_for_every_map_pane(app):
    """The map panes share one crosshair (the same spans), and the cursor marker is one
    source drawn on each of them."""
    from bokeh.models import CrosshairTool, Scatter

    spans = None
    names = ("csm2map", "reference", "difference", "mask", "A/B")
    for name in names:
        figure = app.figures[name]
        tools = [t for t in figure.tools if isinstance(t, CrosshairTool)]
        assert len(tools) == 1, name
        overlay = list(tools[0].overlay)
        assert len(overlay) == 2
        spans = overlay if spans is None else spans
        assert all(a is b for a, b in zip(overlay, spans, strict=True)), name
        cursors = [r for r in figure.renderers
                   if isinstance(r.glyph, Scatter) and r.data_source is app.maps.cursor]
        assert len(cursors) == 1, name
