"""The viewer at Python level: pure helpers, then the app on the real Galileo pair.

Views are asked for the way the page asks (``map_view.set_view``: a rectangle on a plot
size); what the panes' shared image source then holds is checked against the engine
(the csm2map product, block by block as ``isistools csm2map`` writes it), the ISIS
product's own pixels, ``compare_arrays`` and independent reductions (numpy,
datashader). Tests drive the viewer's public parts (``app.settings``, ``app.map_view``,
``app.stats`` ...).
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


def test_split_at_nan():
    from viewer.geometry import split_at_nan

    x = np.array([0.0, 1, 2, np.nan, 4, 5, np.nan, 7])
    pieces = split_at_nan(x, x * 2)
    assert [p[:, 0].tolist() for p in pieces] == [[0, 1, 2], [4, 5]]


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


def test_fmt_rounds_half_away_from_zero_on_the_shortest_decimal_form():
    """The tracking table's numbers and the tooltip's (``figures.FIX_JS``, the same
    rule) print the same digits: 90.0625 is 90.063 in both (Python's format gave
    90.062, Bokeh's 90.063)."""
    from viewer.tracking import fmt

    assert fmt(90.0625, ".3f") == "90.063" and fmt(-90.0625, "+.3f") == "-90.063"
    assert fmt(1.005, ".2f") == "1.01"  # its shortest form is 1.005
    assert fmt(0.0, "+.3f") == "+0.000" and fmt(2.5, ".0f") == "3"
    assert fmt(None, ".3f") == "Null" and fmt(float("nan"), "+.3f", "–") == "–"
    assert fmt(float(np.float32(71.0)), ".3f") == "71.000"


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


def _fresh(data, budget=None):
    """The same inputs with a store of their own (``budget`` bytes)."""
    import dataclasses

    out = dataclasses.replace(data, store=None)
    if budget is not None:
        out.store.budget = budget
    return out


@pytest.fixture()
def app(galileo):
    """A viewer comparing csm2map's float32 values (the GeoTIFF's)."""
    from viewer.app import Csm2MapViewer

    viewer = Csm2MapViewer(galileo, compare_as="float32")
    yield viewer
    viewer.close()


def _shown(app, column: str) -> np.ndarray:
    """The array a pane shows (row 0 at the top, as the map grid)."""
    return np.flipud(app.map_view.maps.source.data[column][0])


def _same(a, b) -> bool:
    return np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)


def _view_px(app, grid, row0, col0, rows, cols, width, height):
    """Ask for the map rectangle of product rows/cols on a plot of width x height."""
    res = grid.resolution
    x = (grid.ulx + col0 * res, grid.ulx + (col0 + cols) * res)
    y = (grid.uly - (row0 + rows) * res, grid.uly - row0 * res)
    app.map_view.set_view(x, y, width, height)
    return app.map_view.result


def _block_mean(a: np.ndarray, s: int) -> np.ndarray:
    """Independent NaN-aware block mean (numpy, padded with NaN)."""
    h, w = -(-a.shape[0] // s) * s, -(-a.shape[1] // s) * s
    pad = np.full((h, w), np.nan, np.float64)
    pad[:a.shape[0], :a.shape[1]] = a
    blocks = pad.reshape(h // s, s, w // s, s)
    with np.errstate(invalid="ignore"):
        return np.nanmean(blocks, axis=(1, 3))


def _centre(grid, row, col):
    return grid.ulx + (col + 0.5) * grid.resolution, grid.uly - (row + 0.5) * grid.resolution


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
    x = (xmin + 301.3 * res, xmin + 701.9 * res)
    y = (ymax - 600.2 * res, ymax - 250.5 * res)
    vp = viewport_for(grid, x, y, 100, 100)
    assert vp.stride == 4 and vp.col0 == 300 and vp.row0 == 248
    rows, cols = vp.block_index
    assert rows.start <= 250 and rows.stop >= 601 and cols.start <= 301 and cols.stop >= 702
    left, bottom, right, top = vp.bounds
    assert left == pytest.approx(grid.ulx + 300 * res)
    assert top == pytest.approx(grid.uly - 248 * res)
    vp = viewport_for(grid, (xmin - 10 * res, xmin + 50.5 * res),
                      (ymax - 40.2 * res, ymax + 3 * res), 600, 500)
    assert (vp.stride, vp.col0, vp.row0, vp.samples, vp.lines) == (1, 0, 0, 51, 41)
    assert viewport_for(grid, (xmax + res, xmax + 9 * res), (ymin, ymax), 100, 100) is None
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
    assert np.allclose(r.csm, _block_mean(crop, 2), rtol=1e-6, equal_nan=True)
    dn = np.where(product.special[rows, cols] == 5, 255.0, product.values[rows, cols])
    d = crop - dn
    blocks = d.reshape(vp.lines, 2, vp.samples, 2).transpose(0, 2, 1, 3).reshape(
        vp.lines, vp.samples, 4)
    mag = np.where(np.isfinite(blocks), np.abs(blocks), -1)
    pick = np.take_along_axis(blocks, mag.argmax(axis=2)[..., None], axis=2)[..., 0]
    assert _same(r.diff, pick.astype(np.float32))
    assert _same(_shown(app, "csm"), r.csm) and _same(_shown(app, "diff"), r.diff)
    src = app.map_view.maps.source.data
    assert (src["x"][0], src["y"][0], src["dw"][0], src["dh"][0]) == pytest.approx(
        (grid.ulx + 300 * grid.resolution, vp.bounds[3] - 250 * 2 * grid.resolution,
         600 * grid.resolution, 500 * grid.resolution))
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
    assert "every product pixel" in app.map_view.figures["csm2map"].title.text


def test_compared_as_stored_is_what_csm2map_compare_says_of_the_isis_format_product(
        galileo, tmp_path):
    """Like for like (the default for an integer reference): csm2map's values as an
    8-bit cube stores them, the comparison csm2map-compare makes of the product that
    ``--format isis`` writes (77.4 % within 1 DN, against 66.6 % as float32)."""
    from csm2map_core.compare.comparison import compare_products
    from csm2map_core.job.params import Cam2MapParameters
    from csm2map_core.job.pipeline import run_csm2map
    from viewer.app import Csm2MapViewer

    folder = galileo.cube_path.parent
    params = Cam2MapParameters(input=galileo.cube_path, output=tmp_path / "g.cub",
                               map_file=folder / "5165r.map.cub", matchmap=True,
                               kernels=tuple(folder / k for k in GALILEO_KERNELS))
    run_csm2map(params)
    engine = compare_products(folder / "5165r.map.cub", params.output).stats
    app = Csm2MapViewer(_fresh(galileo))
    try:
        assert app.comparison.compare_as == "as UnsignedByte" and app.comparison.mode.stored
        whole = app.stats.whole
        for key in ("both_valid", "isis_only", "csm_only", "compared", "identical",
                    "max_abs", "median_abs", "isis_saturated", "csm_saturated"):
            assert whole[key] == engine[key], key
        assert whole["mean"] == pytest.approx(engine["mean"], abs=1e-12)
        assert whole["frac_within"] == engine["frac_within"]
        assert 0.774 < whole["frac_within"]["1"] < 0.775
        assert "stored as UnsignedByte" in app.stats.html
        r = _view_px(app, galileo.grid, 400, 500, 100, 100, 400, 400)  # 1:1: stored DNs
        assert r.viewport.stride == 1 and np.isfinite(r.csm).all()
        assert np.array_equal(r.csm, np.round(r.csm))
        app.comparison.compare_as = "float32"
        assert 0.665 < app.stats.whole["frac_within"]["1"] < 0.666
        assert "float32" in app.stats.html
    finally:
        app.close()


@pytest.fixture(scope="module")
def planted(galileo, engine_product):
    """Galileo's csm2map product compared with itself, but for one pixel 10 DN off and
    one pixel missing on the reference side."""
    import dataclasses

    from viewer.reference import Reference

    values = engine_product.copy()
    values[500, 600] -= 10.0  # csm2map - reference = +10 there
    row = 150
    col = int(np.flatnonzero(np.isfinite(values[row]))[40])
    values[row, col] = np.nan
    ref = Reference(values, galileo.grid, "planted", "csm2map product, two pixels changed")
    data = dataclasses.replace(galileo, reference=ref, store=None)
    return data, (row, col)


@pytest.mark.parametrize("source", ["product", "live"])
def test_planted_pixel_is_visible_at_every_zoom(planted, source):
    """One disagreeing pixel (and one one-sided pixel) shows in the difference and mask
    panes and in the view's statistics at every zoom level, from the whole product and
    live (before it exists, or too large to hold); a datashader max-aggregation of |d|
    over the same canvas agrees; the titles say the reduction."""
    import datashader as ds
    import xarray as xr

    from viewer.app import Csm2MapViewer

    data, (orow, ocol) = planted
    data = _fresh(data, budget=1 if source == "live" else None)
    grid = data.grid
    app = Csm2MapViewer(data)
    mv = app.map_view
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
            mv.set_view(x_range, y_range, w, max(h, 1))
            r = mv.result
            assert r.source == source and r.reduction != "preview"
            vp = r.viewport
            s = vp.stride
            i, j = (500 - vp.row0) // s, (600 - vp.col0) // s
            assert r.diff[i, j] == pytest.approx(10.0), (w, s)
            assert np.nanmax(np.abs(r.diff)) == pytest.approx(10.0)
            assert r.cls[i, j] & 7 == 2  # DN differs
            assert _shown(app, "diff")[i, j] == pytest.approx(10.0)
            assert _shown(app, "cls")[i, j] & 7 == 2
            stats = app.stats.view
            assert stats["max_abs"] == pytest.approx(10.0)
            if vp.block_index[0].start <= orow < vp.block_index[0].stop and \
                    vp.block_index[1].start <= ocol < vp.block_index[1].stop:
                assert r.cls[(orow - vp.row0) // s, (ocol - vp.col0) // s] & 7 == 3
                assert stats["csm_only"] == 1
            titles = {k: mv.figures[k].title.text for k in
                      ("csm2map", "reference", "difference", "mask")}
            if s > 1:
                blocks = f"{s}×{s} px"
                assert f"mean of {blocks}" in titles["csm2map"]
                assert f"mean of {blocks}" in titles["reference"]
                assert f"largest |d| of {blocks}" in titles["difference"]
                assert f"most severe class of {blocks}" in titles["mask"]
            else:
                assert all("every product pixel" in t for t in titles.values()), titles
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
    """At step 128 the coarse-grid error (about 15 DN) lives between the grid nodes;
    the zoomed-out view and its statistics still say it."""
    from viewer.app import Csm2MapViewer
    from viewer.demo import demo_data

    app = Csm2MapViewer(demo_data(), step=128)
    try:
        whole = app.stats.whole
        assert whole["max_abs"] > 10
        assert app.map_view.result.viewport.stride > 1
        assert app.stats.view["max_abs"] == whole["max_abs"]
        assert float(np.nanmax(np.abs(app.map_view.result.diff))) == pytest.approx(
            whole["max_abs"])
    finally:
        app.close()


def test_galileo_opening_view_holds_both_isis_only_pixels(app):
    r = app.map_view.result
    assert r.viewport.stride > 1 and r.viewport.pixels == 1278 * 886
    assert int(np.count_nonzero((r.cls & 7) == 4)) == 2  # ISIS only: (342,159), (342,1210)
    assert int(np.count_nonzero((r.cls & 7) == 3)) == 1  # csm2map only: (390,147)
    assert app.stats.view["isis_only"] == 2 and app.stats.view["csm_only"] == 1


def test_preview_is_labelled(galileo, monkeypatch):
    """Without the whole product (too large to hold) and for a view too large to project
    live, the panes are a preview, and the titles, the status and the statistics say
    so."""
    import viewer.views as views
    from viewer.app import Csm2MapViewer

    monkeypatch.setattr(views, "LIVE_PIXELS", 1000)
    app = Csm2MapViewer(_fresh(galileo, budget=1))
    mv = app.map_view
    try:
        assert mv.result.reduction == "preview" and mv.product is None
        for text in (mv.status, mv.figures["difference"].title.text,
                     mv.figures["csm2map"].title.text):
            assert "PREVIEW" in text and "may be hidden" in text, text
        assert "too large" in mv.status
        assert app.stats.view is None and "preview" in app.stats.view_note
        assert "zoom in" in app.stats.whole_note
        app.downloads.scope = "view"
        assert "preview" in app.downloads.reason()
        app.downloads.scope = "whole product"
        assert "too large" in app.downloads.reason()
    finally:
        app.close()


def test_worst_pixel_is_in_difference_mask_stats_and_export(app, galileo):
    import rasterio

    from csm2map_core.compare.comparison import compare_arrays

    ref = galileo.reference
    product = app.map_view.product
    assert product.diff[WORST] == -184.0
    whole = app.stats.whole
    assert whole["max_abs"] == 184.0 and whole["isis_saturated"] == 289
    assert "289" in app.stats.html and "184.0000" in app.stats.html
    app.map_view.jump_to(*WORST)
    r = app.map_view.result
    assert r.viewport.stride == 1
    i, j = WORST[0] - r.viewport.row0, WORST[1] - r.viewport.col0
    assert r.diff[i, j] == -184.0 and r.cls[i, j] == (2 | 8)  # DN differs, saturated
    assert _shown(app, "cls")[i, j] == 10
    t = app.tracker.pointer(*_centre(galileo.grid, *WORST), pane="difference")
    assert t.ref_class == "Hrs" and t.ref_dn == 255.0 and t.difference == -184.0
    assert "counted as data" in dict(t.rows())["ISIS DN"]
    app.downloads.scope = "whole product"
    with rasterio.MemoryFile(app.downloads.difference_file().getvalue()) as mem, \
            mem.open() as ds:
        assert ds.count == 1 and (ds.width, ds.height) == (1278, 886)
        assert ds.dtypes == ("float32",) and ds.profile["tiled"]
        d = ds.read(1)
    with rasterio.MemoryFile(app.downloads.classes_file().getvalue()) as mem, mem.open() as ds:
        assert ds.count == 2 and ds.dtypes == ("uint8", "uint8") and ds.profile["tiled"]
        mask, flags = ds.read(1), ds.read(2)
        assert "saturated" in ds.descriptions[1]
        assert ds.colormap(1)[4][:3] == (0xf3, 0x9c, 0x12)
    assert np.nanmax(np.abs(d)) == 184.0 and d[WORST] == -184.0
    engine = compare_arrays(ref.values, ref.special, product.csm, saturation=ref.saturation)
    assert np.array_equal(mask, engine.mask)
    assert int(np.count_nonzero(flags & 2)) == 289  # ISIS His/Hrs


def test_class_names_everywhere(app):
    from viewer.tracking import class_name
    from viewer.views import CLASS_NAMES

    mv = app.map_view
    cb = next(c for c in mv.figures["mask"].right if hasattr(c, "major_label_overrides"))
    assert set(cb.major_label_overrides.values()) >= {"agree", "differs", "csm only",
                                                      "ISIS only", "saturated"}
    assert mv.maps.fcls.args["names"] == list(CLASS_NAMES)
    assert class_name(10, CLASS_NAMES) == "DN differs, saturated"
    assert class_name(13, CLASS_NAMES) == CLASS_NAMES[5]
    for hover in mv.maps.hovers.values():
        assert ("class", "@cls{custom}") in hover.tooltips
    legend = app.overlays.legend
    assert "saturated" in legend.text and legend.visible
    app.overlays.mark_saturated = False
    assert not legend.visible
    assert not [r for r in mv.figures["difference"].renderers
                if r.name == "saturated" and r.visible]


def test_hidden_images_and_empty_overlays_cost_the_page_nothing(app):
    """BokehJS colours every image of a source whose data change, shown or not, and
    paints every visible renderer of every pane, per view: the often hidden images (the
    A/B pane's single sides, the saturated overlay) draw from sources of their own, not
    sent back, that the page fills from the view's source only while they are shown;
    the overlays (cursor, footprint, graticule, measure, lattice) are shown only while
    their source has lines or points."""
    from bokeh.models import Image

    mv = app.map_view
    maps, figs = mv.maps, mv.figures
    follow = maps.source.js_property_callbacks["change:data"]
    for fig, name in ((figs["A/B"], "A"), (figs["A/B"], "B"),
                      (figs["difference"], "saturated")):
        (r,) = [r for r in fig.renderers if r.name == name]
        assert r.data_source is not maps.source and not r.data_source.syncable, name
        (cb,) = [cb for cb in follow if cb.args.get("dst") is r.data_source]
        assert cb.args["r"] is r and cb in r.js_property_callbacks["change:visible"]
        assert cb in maps.follow  # and once when the page is ready
    shared = sorted(r.glyph.image for f in figs.values() for r in f.renderers
                    if isinstance(r.glyph, Image) and r.data_source is maps.source)
    assert shared == ["cls", "csm", "diff", "ref"]  # the four panes' own images
    cursors = [r for f in figs.values() for r in f.renderers if r.data_source is maps.cursor]
    measures = [r for f in figs.values() for r in f.renderers if r.data_source is maps.measure]
    assert len(cursors) == 5 and len(measures) == 10
    assert not any(r.visible for r in cursors + measures)
    g = app.data.grid
    mv.jump_to(g.lines // 2, g.samples // 2)
    assert all(r.visible for r in cursors) and not any(r.visible for r in measures)
    maps.cursor.data = {"x": [], "y": []}
    assert not any(r.visible for r in cursors)
    app.overlays.show_footprint = False
    assert not any(r.visible for f in figs.values() for r in f.renderers
                   if r.data_source is maps.footprint)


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
        for row, col in ((100, 150), (101, 150), (140, 170)):
            for dx, dy in ((0.5, 0.5), (0.01, 0.01), (s - 0.01, s - 0.01)):
                c0, r0 = col - col % s, row - row % s
                x = grid.ulx + (c0 + dx) * res
                y = grid.uly - (r0 + dy) * res
                if not (vp.row0 <= r0 < vp.row0 + vp.lines * s):
                    continue
                t = app.tracker.pointer(x, y, "csm2map")
                i, j = (r0 - vp.row0) // s, (c0 - vp.col0) // s
                assert r.block_at(x, y) == (i, j)
                assert t.shown["csm2map"] == fmt(float(r.csm[i, j]), ".3f")
                assert t.shown["d"] == fmt(float(r.diff[i, j]), "+.3f", "–")
                assert t.shown["block"] == (
                    f"{isis_range_label(c0, s, grid.samples)}, "
                    f"{isis_range_label(r0, s, grid.lines)}")
                pr, pc = t.row, t.col
                assert r0 <= pr < r0 + s and c0 <= pc < c0 + s
                assert t.csm_dn == (None if not np.isfinite(engine_product[pr, pc])
                                    else float(engine_product[pr, pc]))
    maps = app.map_view.maps
    assert maps.fx.args["k"] == app.map_view.result.viewport.stride
    assert maps.fx.args["o"] == grid.ulx and maps.fy.args["o"] == grid.uly
    assert isis_range_label(873, 1, 1278) == "874"
    assert isis_range_label(873, 16, 1278) == "865–880"
    assert isis_range_label(1277, 16, 1278) == "1265–1278"


def test_the_tooltip_has_lat_lon_within_a_millionth_of_a_degree(app, galileo):
    """Lat/lon in the tooltip: bilinear (the page's arithmetic) between exact values
    at the nodes the view sends; at random points within 1e-6 degree of the exact."""
    from viewer.panes import LATLON_TOLERANCE

    nodes = app.map_view.maps.latlon.data
    nx, ny = nodes["nx"][0], nodes["ny"][0]
    lat = np.asarray(nodes["lat"][0]).reshape(ny, nx)
    lon = np.asarray(nodes["lon"][0]).reshape(ny, nx)
    rng = np.random.default_rng(5)
    fi, fj = rng.uniform(0, nx - 1, 200), rng.uniform(0, ny - 1, 200)
    i, j = np.minimum(fi.astype(int), nx - 2), np.minimum(fj.astype(int), ny - 2)
    u, v = fi - i, fj - j

    def bilinear(a):
        return ((1 - u) * (1 - v) * a[j, i] + u * (1 - v) * a[j, i + 1]
                + (1 - u) * v * a[j + 1, i] + u * v * a[j + 1, i + 1])

    x = nodes["x0"][0] + fi * nodes["dx"][0]
    y = nodes["y0"][0] + fj * nodes["dy"][0]
    exact_lat, exact_lon = galileo.grid.projection.to_latlon(x, y)
    ok = np.isfinite(exact_lat)
    assert ok.sum() > 100
    assert np.abs(bilinear(lat) - exact_lat)[ok].max() < LATLON_TOLERANCE
    assert np.abs(bilinear(lon) - exact_lon)[ok].max() < LATLON_TOLERANCE
    tips = dict(app.map_view.tooltips())
    assert tips["lat, lon (°)"] == "$sx{custom}, $sy{custom}"


def test_raw_pane_shows_stored_dns_and_tracks(app, galileo):
    raw = galileo.raw
    assert raw.dn_format == ".0f"  # an 8-bit cube: integers
    app.raw.set_view((330.0, 340.0), (200.0, 210.0), 400, 400)
    vp, values = app.raw.shown
    assert vp.stride == 1
    assert _same(app.raw.source.data["raw"][0], raw.values[vp.block_index])
    assert app.raw.hover.formatters["@raw"].args["n"] == 0
    t = app.tracker.pointer(334.088, 205.6, pane="raw")
    assert (t.sample, t.line) == (334.088, 205.6)
    rows = dict(t.rows())
    assert rows["Raw sample, line"].startswith("335, 206 (334.59, 206.10)")
    assert rows["Raw DN"] == format(float(raw.values[205, 334]), ".0f")
    assert t.shown["raw DN"] == rows["Raw DN"]
    assert t.shown["raw block"] == "335, 206"
    mx, my = galileo.projector.image_to_map(np.array([205.6]), np.array([334.088]))
    cursor = app.map_view.maps.cursor.data
    assert cursor["x"][0] == pytest.approx(float(mx[0]))
    assert cursor["y"][0] == pytest.approx(float(my[0]))


def test_settings_re_render_the_view(app, galileo):
    grid = galileo.grid
    before = _view_px(app, grid, 300, 400, 200, 300, 600, 400)
    assert before.viewport.stride == 1
    app.settings.interp = "nearest"
    after = app.map_view.result
    assert after.request > before.request and after.viewport == before.viewport
    nearest = galileo.projector.with_params(interp="nearest")
    engine = nearest.as_data(nearest.project())
    rows, cols = after.viewport.block_index
    assert _same(after.csm, engine[rows, cols]) and not _same(after.csm, before.csm)
    assert _same(_shown(app, "csm"), engine[rows, cols])
    whole = app.stats.whole
    assert whole["isis_saturated"] == 289 and whole["isis_only"] <= 2
    app.settings.param.update(step=4, dense=True)
    dense = galileo.projector.with_params(interp="nearest", step=4, dense=True)
    assert _same(app.map_view.result.csm, dense.as_data(dense.project())[rows, cols])


def test_isis_warp_from_the_page_gives_isis_s_own_pixels(galileo):
    """``--warp isis --warp-tile 128`` on the page, compared as the 8-bit cube: 99.91 %
    of the pixels identical to ISIS's cam2map product, all within 1 DN."""
    from viewer.app import Csm2MapViewer

    app = Csm2MapViewer(_fresh(galileo))
    try:
        app.settings.param.update(warp="isis", warp_tile=128)
        assert app.settings.error == ""
        p = app.map_view.projector.params
        assert (p.warp, p.warp_tile) == ("isis", 128)
        whole = app.stats.whole
        assert whole["identical"] > 0.999 and whole["frac_within"]["1"] == 1.0
        assert whole["isis_only"] == 0 and whole["csm_only"] == 0
        app.settings.warp = "exact"  # the tile is ISIS's only
        assert app.map_view.projector.params.warp_tile is None
    finally:
        app.close()


def test_tracking_reports_both_products_and_the_raw_pixel(app, galileo, isis_product,
                                                          engine_product):
    product, grid = isis_product, isis_product.grid
    row, col = 440, 640
    x, y = _centre(grid, row, col)
    t = app.tracker.pointer(x, y, "difference")
    assert (t.row, t.col) == (row, col)
    assert t.ref_dn == float(product.values[row, col])
    assert t.csm_dn == float(engine_product[row, col])
    assert t.difference == pytest.approx(t.csm_dn - t.ref_dn, abs=1e-4)
    line, sample = galileo.projector.map_to_image(np.array([x]), np.array([y]))
    assert (t.line, t.sample) == pytest.approx((line[0], sample[0]))
    assert t.raw_dn == float(galileo.raw.values[math.floor(t.line), math.floor(t.sample)])
    lat, lon = grid.projection.to_latlon(np.array([x]), np.array([y]))
    assert (t.lat, t.lon) == pytest.approx((lat[0], lon[0]))
    assert app.raw.cursor.data == {"x": [pytest.approx(t.sample)], "y": [pytest.approx(t.line)]}
    assert f"{app.stats.whole['both_valid']:,}" in app.stats.html
    assert "874" not in app.tracker.html and f"{col + 1}, {row + 1}" in app.tracker.html


def test_a_missing_side_says_null_everywhere(app, galileo):
    """An ISIS-only pixel: "Null" for csm2map's DN in the table, the hover's texts and
    the hotspot list alike; no difference ("–")."""
    from viewer.hotspots import select

    spot = select(app.hotspots.spots, "ISIS only")[0]
    t = app.tracker.pointer(*_centre(galileo.grid, spot.row, spot.col), "mask")
    rows = dict(t.rows())
    assert rows["csm2map DN"] == "Null" and rows["d = csm2map − ISIS"] == "–"
    app.hotspots.kind = "ISIS only"
    assert app.hotspots.source.data["csm"][0] == "Null"
    assert app.hotspots.source.data["d"][0] == "–"
    assert app.map_view.maps.fdn.args["missing"] == "Null"


def test_tracking_without_the_whole_product_reads_the_product_pixel(galileo):
    from viewer.app import Csm2MapViewer

    app = Csm2MapViewer(_fresh(galileo, budget=1), compare_as="float32")
    try:
        g = galileo.grid
        for row, col in ((300, 450), (401, 602)):
            t = app.tracker.pointer(*_centre(g, row, col))
            want = galileo.projector.project(g.subgrid(row, col, 1, 1)).values[0, 0]
            assert t.csm_dn == pytest.approx(float(want)) and t.csm_source == "1-px window"
    finally:
        app.close()


def test_raw_pane_outline_is_the_viewport_through_the_sensor(app, galileo):
    data = app.raw.outline.data
    pts = np.vstack([np.column_stack([xs, ys]) for xs, ys in zip(data["xs"], data["ys"],
                                                                  strict=True)])
    assert len(pts) > 100
    left, bottom, right, top = app.map_view.result.bounds
    x, y = galileo.projector.image_to_map(pts[:, 1], pts[:, 0])
    ok = np.isfinite(x)
    on_edge = (np.isclose(x[ok], left, atol=1.0) | np.isclose(x[ok], right, atol=1.0)
               | np.isclose(y[ok], bottom, atol=1.0) | np.isclose(y[ok], top, atol=1.0))
    assert ok.mean() > 0.5 and on_edge.mean() > 0.99


def test_stretch_ignores_special_pixels_and_the_raw_pane_has_its_own(app, galileo):
    from csm2map_core.cube import special as sp

    product, grey = app.map_view.product, app.stretch
    valid = product.csm[(product.special == sp.VALID) & np.isfinite(product.csm)]
    want = np.percentile(valid, [0.5, 99.5])
    assert (grey.mapper.low, grey.mapper.high) == pytest.approx(tuple(want))
    assert grey.mapper.high < 255  # the saturated pixels (255) are left out
    before = (grey.mapper.low, grey.mapper.high)
    _view_px(app, galileo.grid, 600, 700, 3, 4, 400, 300)  # zoomed to 4 x 3 px
    assert (grey.mapper.low, grey.mapper.high) == before  # whole-product scope: unchanged
    grey.scope = "view"
    assert (grey.mapper.low, grey.mapper.high) != before
    raw, rs = galileo.raw, app.raw.stretch
    raw_want = np.percentile(raw.values[raw.special == sp.VALID], [0.5, 99.5])
    assert (rs.mapper.low, rs.mapper.high) == pytest.approx(tuple(raw_want))
    grey.mode = "minmax"
    assert (rs.mapper.low, rs.mapper.high) == pytest.approx(tuple(raw_want))
    grey.hi = 120.0  # typed: a manual stretch that no view changes
    assert grey.mode == "manual" and grey.mapper.high == 120.0 and grey.typed.endswith(",120")
    _view_px(app, galileo.grid, 0, 0, 886, 1278, 400, 300)
    assert grey.mapper.high == 120.0
    rs.lo = 10.0
    assert rs.mode == "manual" and rs.mapper.low == 10.0


def test_difference_scale_is_symmetric_stable_and_lockable(app, galileo):
    product, scale = app.map_view.product, app.diff_scale
    finite = np.abs(product.diff[np.isfinite(product.diff)])
    p999 = np.percentile(finite, 99.9)
    span = scale.mapper.high
    assert scale.mapper.low == -span and p999 <= span <= 2.5 * p999
    assert span == product.diff_span(1.0)
    fig = app.map_view.figures["difference"]
    cb = next(c for c in fig.right if hasattr(c, "color_mapper"))
    assert cb.color_mapper is scale.mapper and cb.title == "DN"
    assert "(DN)" in fig.title.text
    for rect in ((0, 0, 886, 1278), (300, 300, 50, 60), (700, 800, 20, 20)):
        _view_px(app, galileo.grid, *rect, 400, 300)
        assert (scale.mapper.low, scale.mapper.high) == (-span, span)
    scale.span = 7.5
    assert scale.mode == "manual" and scale.typed == "7.5"
    _view_px(app, galileo.grid, 100, 100, 400, 400, 400, 300)
    assert (scale.mapper.low, scale.mapper.high) == (-7.5, 7.5)
    scale.mode = "view"
    assert scale.mapper.high != 7.5 and scale.mapper.low == -scale.mapper.high
    assert scale.typed == ""


def test_ab_pane_one_control_blink_labels_both_phases(app):
    ab = app.ab
    assert ab.param.mode.objects == ["swipe", "blink", "csm2map", "ISIS"]
    fig = app.map_view.figures["A/B"]
    visible = lambda: {r.name for r in fig.renderers if r.visible and r.name in  # noqa: E731
                       ("swipe", "A", "B")}
    ab.position = 0.25
    assert ab.state.data["f"] == [0.25] and ab.divider.visible and ab.divider.editable
    assert visible() == {"swipe"} and ab.active.data["on"] == [True]
    ab._dragged(None, None, {"f": [0.6]})  # the page's message after a drag
    assert ab.position == 0.6
    ab.mode = "blink"
    assert visible() == {"A"} and ab.label.text == "csm2map" and not ab.divider.visible
    assert "now csm2map" in fig.title.text and ab.active.data["on"] == [False]
    ab.tick()
    assert visible() == {"B"} and ab.label.text == "ISIS"
    assert "now ISIS" in fig.title.text
    assert ab.label.text_color == "#ffffff" and ab.label.background_fill_alpha > 0.5
    ab.mode = "ISIS"
    assert visible() == {"B"} and not ab.blinking


def test_png_is_the_view_as_the_page_draws_it(app, galileo):
    """Every pane at its frame's screen size (or 2x) with its title above, a colour
    bar and axes; the csm2map frame's pixels are the view's blocks in the page's grey
    stretch."""
    from PIL import Image

    from viewer.stretch import apply_stretch

    mv = app.map_view
    g = galileo.grid
    xmin, xmax, ymin, ymax = g.bounds
    mv.set_view((xmin, xmax), (ymin, ymax), 400, 278)
    app.raw.set_view((0, 800), (0, 800), 400, 278)
    png = Image.open(io.BytesIO(app.downloads.png_file().getvalue())).convert("RGB")
    a = np.asarray(png)
    tile_w = 52 + 400 + 92
    assert png.size[0] == 3 * tile_w and png.size[1] >= 20 + 2 * (18 + 278 + 30)
    # the title row above the csm2map frame is not blank, the frame's centre is the view
    assert (a[20 + 2:20 + 16, 52:452] < 128).any()
    r = mv.result
    left, bottom, right, top = r.bounds
    x = xmin + 200.5 * (xmax - xmin) / 400  # the centre of frame pixel (139, 200)
    y = ymax - 139.5 * (ymax - ymin) / 278
    j = int((x - left) / (right - left) * r.csm.shape[1])
    i = int((top - y) / (top - bottom) * r.csm.shape[0])
    want = apply_stretch(np.array([r.csm[i, j]]), app.stretch.stretch)[0]
    got = a[20 + 18 + 139, 52 + 200]
    assert abs(int(got[0]) - int(want)) <= 1 and got[0] == got[1] == got[2]
    app.downloads.scale = "2x"
    big = Image.open(io.BytesIO(app.downloads.png_file().getvalue()))
    assert big.size == (2 * png.size[0], 2 * png.size[1])
    mv.focus = "difference"
    one = Image.open(io.BytesIO(app.downloads.png_file().getvalue()))
    assert one.size[0] == 2 * tile_w


def test_view_geotiffs_hold_the_view_s_pixels(app, galileo, isis_product):
    import rasterio

    r = _view_px(app, galileo.grid, 300, 400, 120, 200, 200, 120)
    rows, cols = r.viewport.block_index
    app.downloads.scope = "view"
    with rasterio.MemoryFile(app.downloads.difference_file().getvalue()) as mem, \
            mem.open() as ds:
        assert (ds.height, ds.width) == (rows.stop - rows.start, cols.stop - cols.start)
        assert ds.transform.almost_equals(galileo.grid.subgrid(rows.start, cols.start, 1,
                                                               1).transform)
        assert _same(ds.read(1), app.map_view.product.diff[rows, cols])


def test_stale_view_requests_are_dropped(app, galileo):
    grid = galileo.grid
    xmin, xmax, ymin, ymax = grid.bounds
    first = ((xmin, (xmin + xmax) / 2), (ymin, ymax))
    last = (((xmin + xmax) / 2, xmax), ((ymin + ymax) / 2, ymax))
    mv = app.map_view

    async def pan_twice():
        mv.set_view(first[0], first[1], 300, 300)
        mv.set_view(last[0], last[1], 300, 300)
        for _ in range(400):
            await asyncio.sleep(0.01)
            if not app.jobs.pending and mv.result.request == app.jobs.seq["view"]:
                return

    before = app.jobs.dropped
    asyncio.run(pan_twice())
    assert app.jobs.dropped == before + 1
    vp = mv.result.viewport
    assert vp.bounds[0] >= (xmin + xmax) / 2 - grid.resolution * vp.stride


def test_layout_builds_without_bokeh_warnings_and_maximises_one_pane(app, galileo):
    from bokeh.core.validation import check_integrity
    from bokeh.document import Document
    from bokeh.models import Row

    doc = Document()
    root = app.__panel__().get_root(doc)
    doc.add_root(root)
    assert isinstance(root, Row)
    issues = check_integrity(doc.models)
    assert issues.warning == [] and issues.error == []
    mv = app.map_view
    for name, fig in mv.figures.items():
        assert fig.sizing_mode == "stretch_both", name
        assert fig.min_border_right == mv.figures["csm2map"].min_border_right
        for axis in (*fig.below, *fig.left):
            if hasattr(axis, "formatter"):
                assert "tick / 1000" in axis.formatter.code and "km" in axis.axis_label
    assert app.raw.fig.sizing_mode == "stretch_both"
    xs = mv.maps.graticule.data["xs"]
    labels = mv.maps.graticule_labels.data["text"]
    assert len(xs) >= 4 and len(set(labels)) >= 4
    app.overlays.show_graticule = False
    assert mv.maps.graticule.data["xs"] == []
    page = app.page
    mv.focus = "difference"
    assert page.grid.objects == [page.panes["difference"]] and page.grid.ncols == 1
    assert mv.maps.lead.data["name"] == ["difference"]
    mv.focus = "none"
    assert len(page.grid.objects) == 6 and page.grid.ncols == 3
    assert mv.maps.lead.data["name"] == ["csm2map"]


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
        r = viewer.map_view.result
        assert r.ref is None and np.isfinite(r.csm).any()
        assert list(viewer.map_view.figures) == ["csm2map"]  # no ISIS, difference, mask, A/B
        assert viewer.ab is None
        viewer.__panel__()
        assert "need a reference" in viewer.stats.html
        assert "reference" in viewer.downloads.reason()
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
    assert data.grid_check.startswith("identical")
    app, explicit = Csm2MapViewer(data), Csm2MapViewer(_fresh(galileo))
    try:
        a, b = app.stats.whole, explicit.stats.whole
        assert (a["max_abs"], a["mean"], a["isis_only"], a["csm_only"]) == (
            b["max_abs"], b["mean"], b["isis_only"], b["csm_only"])
        layout = app.__panel__()
        notes = [p for p in layout.select(pn.pane.HTML) if "csm2map-note" in p.css_classes]
        assert any("matchmap" in n.object for n in notes)
        assert "grid</b> identical" in app.stats.html
    finally:
        app.close()
        explicit.close()


def test_isis_product_on_another_grid_is_compared_on_its_grid(data_dir, tmp_path,
                                                              isis_product):
    """A crop of the ISIS product (another grid): csm2map is computed on the crop's grid,
    and the grid line says how the grids differ."""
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
    assert data.grid_check.startswith("differ") and "px overlap" in data.grid_check
    assert (data.grid.samples, data.grid.lines) == (700, 500)
    assert data.projector.grid.ulx == pytest.approx(mapping["UpperLeftCornerX"])
    viewer = Csm2MapViewer(data)
    try:
        assert _same(data.reference.values, product.values[rows, cols])
        r = _view_px(viewer, data.grid, 0, 0, 200, 300, 600, 400)
        assert r.viewport.stride == 1
        assert _same(r.ref, data.reference.dn[r.viewport.block_index])
        assert viewer.stats.view["both_valid"] > 10000
    finally:
        viewer.close()


def test_cube_without_spice_shows_the_message_and_the_isis_product(data_dir, caplog):
    """No SPICE: the panes that need csm2map say why, the ISIS pane shows the product,
    the downloads say there is nothing to export, and nothing logs an error."""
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
            r = viewer.map_view.result
            assert r.csm is None and r.diff is None and np.isfinite(r.ref).any()
            texts = [m.text for m in viewer.map_view.figures["csm2map"].center
                     if hasattr(m, "text")]
            assert any("No csm2map projection" in t for t in texts)
            viewer.__panel__().get_root(Document())
            assert viewer.downloads.difference_file().getvalue() == b""
            assert "No GeoTIFF" in viewer.error
            assert viewer.stats.whole_note == "no csm2map product"
        finally:
            viewer.close()
    assert not [rec for rec in caplog.records if rec.levelno >= logging.ERROR]


def test_tolerance_is_checked_not_ignored(app):
    from bokeh.document import Document

    app.__panel__().get_root(Document())
    c = app.comparison
    widget = c.tolerance_widget
    widget.value = -1
    assert c.tolerance == 1.0 and widget.value == 1.0
    assert "must be a number ≥ 0" in app.error and "-1" in app.error
    widget.value = 25.0  # no upper bound
    assert c.tolerance == 25.0 and app.error == ""
    assert "tolerance 25 DN" in app.map_view.figures["mask"].title.text
    assert app.stats.whole["tolerance"] == 25.0


def test_hotspots_list_filter_sort_walk_and_jump(app, galileo):
    """The worst pixel first; saturated hotspots that matter (|d| over the tolerance,
    then one-sided) before the 0-DN ones; a filter and an order; next/previous walk the
    list and the view follows."""
    h = app.hotspots
    data = h.source.data
    first = {k: data[k][0] for k in ("kind", "sample", "line", "csm", "ref", "d", "cls")}
    assert first == {"kind": "worst |d|", "sample": 874, "line": 855,
                     "csm": "71.000", "ref": "255 (Hrs)", "d": "-184.000",
                     "cls": "DN differs"}
    kinds = data["kind"]
    assert kinds.count("ISIS only") == 2 and kinds.count("csm2map only") == 1
    at = {(k, s, ln) for k, s, ln in zip(kinds, data["sample"], data["line"], strict=True)}
    assert {("ISIS only", 160, 343), ("ISIS only", 1211, 343),
            ("csm2map only", 148, 391)} <= at
    sat = [s for s in h.spots if s.kind == "saturated"]
    assert len(sat) == 50 and sat[0].difference == -184.0
    mags = [abs(s.difference) for s in sat]
    over = [m > 1.0 for m in mags]
    assert over == sorted(over, reverse=True)  # those that matter first
    assert float(data["lat"][0]) == pytest.approx(-19.7752, abs=1e-4)
    h.param.update(kind="saturated", min_abs_d=1.0)
    assert set(h.source.data["kind"]) == {"saturated"}
    assert all(abs(s.difference) >= 1.0 for s in h.shown)
    h.param.update(kind="all", min_abs_d=0.0, sort="|d|")
    d = [abs(s.difference) for s in h.shown if s.difference is not None]
    assert d == sorted(d, reverse=True)
    h.sort = "kind"
    h.next()
    r = app.map_view.result
    assert h.current == 0 and r.viewport.stride == 1
    i, j = WORST[0] - r.viewport.row0, WORST[1] - r.viewport.col0
    assert r.diff[i, j] == -184.0
    assert app.map_view.nav.data["m"][0] == pytest.approx(galileo.grid.resolution / 8)
    assert (app.map_view.maps.cursor.data["x"][0],
            app.map_view.maps.cursor.data["y"][0]) == pytest.approx(_centre(galileo.grid,
                                                                           *WORST))
    h.next()
    assert h.current == 1 and h.source.selected.indices == [1]
    second = h.shown[1]
    t = app.map_view.result.viewport
    assert t.row0 <= second.row < t.row0 + t.lines
    h.previous()
    assert h.current == 0
    app.shortcuts.press("n")
    assert h.current == 1


def test_hotspots_as_csv_and_geojson_with_lat_lon_and_class(app, galileo):
    import csv
    import json

    h = app.hotspots
    rows = list(csv.DictReader(line for line in h.csv_file().getvalue().splitlines()
                               if not line.startswith("#")))
    assert len(rows) == len(h.shown)
    top = rows[0]
    assert (top["isis_sample"], top["isis_line"], top["class"]) == ("874", "855", "DN differs")
    lat, lon = galileo.grid.projection.to_latlon(*[np.array([v]) for v in
                                                   _centre(galileo.grid, *WORST)])
    assert float(top["latitude"]) == pytest.approx(float(lat[0]), abs=1e-9)
    assert float(top["longitude"]) == pytest.approx(float(lon[0]), abs=1e-9)
    assert top["reference_class"] == "Hrs" and float(top["d_dn"]) == -184.0
    only = next(r for r in rows if r["kind"] == "ISIS only")
    assert only["csm2map_dn"] == "" and only["class"] == "ISIS only"
    doc = json.loads(h.geojson_file().getvalue())
    assert doc["type"] == "FeatureCollection" and len(doc["features"]) == len(rows)
    f = doc["features"][0]
    assert f["geometry"]["coordinates"] == pytest.approx([float(lon[0]), float(lat[0])])
    assert f["properties"]["class"] == "DN differs"
    assert "Planetocentric" in doc["coordinate_system"]


def test_histogram_counts_every_compared_pixel(app):
    data = app.histogram.source.data
    whole = np.nan_to_num(np.asarray(data["whole"], float))
    assert whole.sum() == app.stats.whole["compared"]
    left, right = np.asarray(data["left"]), np.asarray(data["right"])
    assert left[0] == -right[-1] and np.allclose(right - left, right[0] - left[0])
    view = np.nan_to_num(np.asarray(data["view"], float))
    assert view.sum() == app.stats.view["compared"]


def test_statistics_are_csm2map_compare_s(app, galileo, tmp_path):
    """The table's rows are csm2map-compare's (median |d|, identical, local sigma, the
    grid line), with its numbers."""
    from csm2map_core.compare.comparison import compare_arrays

    ref, product = galileo.reference, app.map_view.product
    engine = compare_arrays(ref.values, ref.special, product.csm, saturation=ref.saturation)
    s = app.stats.whole
    for key in ("median_abs", "identical", "frac_within_tolerance", "both_valid", "neither"):
        assert s[key] == engine.stats[key], key
    html = app.stats.html
    assert f"{engine.stats['median_abs']:.4f}" in html
    assert f"{100 * engine.stats['identical']:.3f} %" in html
    assert f"{100 * engine.stats['local_sigma']['frac_within']['1']:.3f} %" in html
    assert "identical: Sinusoidal EUROPA" in html


def test_demo_compares_with_the_dense_exact_projection_and_clips_to_the_footprint():
    from viewer.app import Csm2MapViewer
    from viewer.demo import demo_data

    data = demo_data()
    assert data.demo and data.reference is not None
    assert any("dense, exact projection" in m for m in data.messages)
    dense = data.projector.with_params(dense=True, warp="exact").project()
    assert _same(data.reference.values, data.projector.as_data(dense))
    assert data.has_footprint and data.image_footprint and data.footprint_source == "read"
    viewer = Csm2MapViewer(data)
    try:
        assert viewer.overlays.show_footprint
        assert "read from the cube" in viewer.overlays.footprint_origin
        maps = viewer.map_view.maps
        assert len(maps.footprint.data["xs"]) >= 1
        before = np.isfinite(viewer.map_view.product.csm).sum()
        viewer.settings.clip_to_footprint = True
        clipped = data.projector.with_params(clip_to_footprint=True)
        expected = clipped.as_data(clipped.project())
        assert _same(viewer.map_view.product.csm, expected)
        assert np.isfinite(viewer.map_view.product.csm).sum() <= before
        assert viewer.stats.whole["both_valid"] > 0
        viewer.overlays.show_footprint = False
        assert maps.footprint.data["xs"] == []
    finally:
        viewer.close()


def test_footprint_overlay_in_map_and_image_space(galileo):
    """With a footprint polygon (here: a box inside the product) both overlays draw it,
    the image one through the sensor model. A cube without a Polygon blob gets the
    footprint computed as footprintinit would, and the page says so."""
    from dataclasses import replace

    from shapely.geometry import box

    from viewer.app import Csm2MapViewer
    from viewer.data import image_footprint

    assert galileo.has_footprint and galileo.footprint_source == "computed"
    assert any(n.startswith("Footprint: computed") for n in galileo.notes)
    assert not any("Footprint overlay off" in m for m in galileo.messages)
    g = galileo.grid
    fp = box(g.ulx + 400 * g.resolution, g.uly - 600 * g.resolution,
             g.ulx + 800 * g.resolution, g.uly - 300 * g.resolution)
    data = replace(galileo, footprint=fp, image_footprint=image_footprint(galileo.projector, fp),
                   footprint_source="computed", store=None)
    viewer = Csm2MapViewer(data)
    try:
        ov = viewer.overlays
        assert ov.show_footprint and "computed from the camera, not read" in ov.footprint_origin
        fpd = viewer.map_view.maps.footprint.data
        ring = np.column_stack([fpd["xs"][0], fpd["ys"][0]])
        np.testing.assert_allclose(ring, np.asarray(fp.exterior.coords))
        raw = viewer.raw.footprint.data
        img = np.column_stack([raw["xs"][0], raw["ys"][0]])
        line, sample = galileo.projector.map_to_image(ring[:, 0], ring[:, 1])
        np.testing.assert_allclose(img, np.column_stack([sample, line])[:len(img)])
        ov.show_footprint = False
        assert viewer.map_view.maps.footprint.data["xs"] == []
        assert viewer.raw.footprint.data["xs"] == []
    finally:
        viewer.close()


def test_a_clip_the_cube_cannot_have_leaves_the_other_settings_working(data_dir,
                                                                      monkeypatch):
    """``--clip-to-footprint`` on a cube without a Polygon blob clips to the computed
    footprint; where none can be computed either (the walk made to fail here), the
    clip is said to be off once and every other setting still changes the product
    (before: the whole sidebar greyed, a restart the only way out)."""
    from conftest import need

    from csm2map_core.errors import FootprintError
    from csm2map_core.job.pipeline import Projector
    from viewer.app import Csm2MapViewer
    from viewer.data import ViewerData

    folder = data_dir / "galileo"
    kw = dict(kernels=[str(folder / k) for k in GALILEO_KERNELS], clip_to_footprint=True)
    cube, isis = need(folder / "5165r.cub"), folder / "5165r.map.cub"
    data = ViewerData.load(cube, isis, **kw)
    assert data.projector.params.clip_to_footprint and data.footprint_source == "computed"
    assert not any("Clip to footprint is off" in m for m in data.messages)

    def no_outline(self):
        raise FootprintError("no pixel of the image sees the target")

    monkeypatch.setattr(Projector, "_footprint", no_outline)
    data = ViewerData.load(cube, isis, **kw)
    assert data.projector is not None and not data.projector.params.clip_to_footprint
    off = [m for m in data.messages if "Clip to footprint is off" in m]
    assert len(off) == 1 and "none can be computed" in off[0], data.messages
    app = Csm2MapViewer(data)
    try:
        app.settings.interp = "nearest"
        assert app.map_view.projector.params.interp == "nearest" and not app.error
        app.settings.clip_to_footprint = True  # refused: no polygon
        assert not app.settings.clip_to_footprint and "needs a footprint" in app.error
        app.settings.step = 8  # still taken
        assert app.map_view.projector.params.step == 8 and not app.error
    finally:
        app.close()


def test_serve_viewer_takes_the_cli_parameters_and_serves_the_page(data_dir):
    """What ``isistools csm2map-view`` calls: Cam2MapParameters in, a page out, on
    127.0.0.1 only."""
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
        html = b""
        for _ in range(600):
            try:
                html = urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=30).read()
                if b"bokeh" in html.lower():
                    break
            except OSError:
                time.sleep(0.1)
        assert b"bokeh" in html.lower() and b"csm2map viewer: 5165r.cub" in html
    finally:
        pn.state.kill_all_servers()


def test_the_store_shares_products_and_frees_those_nobody_uses(galileo):
    """Sessions of the same settings share one product; one nobody leases stays (the
    last KEEP_IDLE of them) and older ones are freed; all fit the budget."""
    from viewer.store import KEEP_IDLE

    data = _fresh(galileo)
    store = data.store
    p = data.projector
    settings = [p, p.with_params(interp="nearest"), p.with_params(interp="bilinear")]
    compare = data.compare_default()
    a = data.lease_product(settings[0], compare)
    b = data.lease_product(settings[0], compare)
    assert a is b and a.leases == 2
    held = a.future.result().nbytes
    assert held <= store.product_bytes <= 1.15 * held  # the estimate, rounded up
    others = [data.lease_product(s, compare) for s in settings[1:]]
    assert len(store.jobs) == 3
    for job in (a, b, *others):
        store.release(job)
    assert [j.key[0] for j in store.jobs] == [settings[2].params][:KEEP_IDLE]
    store.budget = int(1.5 * store.product_bytes)  # room for one
    c = data.lease_product(settings[0], compare)
    assert c is not None and [j.key[0] for j in store.jobs] == [settings[0].params]
    assert data.lease_product(settings[1], compare) is None  # the one held is leased
    store.release(c)
    store.budget = store.product_bytes - 1
    assert not data.holds_products and data.lease_product(settings[1], compare) is None


def test_a_session_gives_its_product_back(galileo):
    from viewer.app import Csm2MapViewer

    data = _fresh(galileo)
    apps = [Csm2MapViewer(data, interp=i) for i in ("nearest", "bilinear", "bicubic")]
    assert len(data.store.jobs) == 3 and all(j.leases == 1 for j in data.store.jobs)
    for viewer in apps:
        viewer.close()
    assert len(data.store.jobs) == 1 and data.store.jobs[0].leases == 0


def test_links_carry_typed_limits_only(app, galileo):
    """Typed stretches and scales go into the link; computed ones do not; a link's come
    back as typed ones, even with the mode set in the same link."""
    from viewer.app import Csm2MapViewer
    from viewer.scales import parse_pair
    from viewer.serve import URL_KEYS

    assert URL_KEYS["stretch"]["typed"] == "grey" and URL_KEYS["raw.stretch"]["typed"] == "raw"
    assert app.stretch.typed == "" and app.diff_scale.typed == ""
    app.stretch.param.update(lo=20.0, hi=180.0)
    app.diff_scale.span = 2.5
    assert app.stretch.mode == "manual" and app.diff_scale.mode == "manual"
    assert (app.stretch.typed, app.diff_scale.typed) == ("20,180", "2.5")
    app.stretch.mode = "percentile"
    assert app.stretch.typed == ""
    other = Csm2MapViewer(galileo)
    try:
        # as Panel applies a link: every value first, then the watchers
        other.stretch.param.update(mode="manual", typed="20,180")
        other.raw.stretch.param.update(mode="manual", typed="3,90")
        other.diff_scale.param.update(mode="manual", typed="2.5")
        assert (other.stretch.lo, other.stretch.hi) == (20.0, 180.0)
        assert (other.stretch.mapper.low, other.stretch.mapper.high) == (20.0, 180.0)
        assert (other.raw.stretch.lo, other.raw.stretch.hi) == (3.0, 90.0)
        assert (other.diff_scale.mapper.low, other.diff_scale.mapper.high) == (-2.5, 2.5)
    finally:
        other.close()
    for bad in ("1", "5,1", "x,2", "0,nan"):
        with pytest.raises(ValueError):
            parse_pair(bad)


def test_one_crosshair_for_every_map_pane(app):
    """The map panes share one crosshair (the same spans), and the cursor marker (a
    hollow square: the marked pixel stays visible) is one source drawn on each."""
    from bokeh.models import CrosshairTool, Scatter

    spans = None
    maps = app.map_view.maps
    for name in ("csm2map", "reference", "difference", "mask", "A/B"):
        figure = app.map_view.figures[name]
        tools = [t for t in figure.tools if isinstance(t, CrosshairTool)]
        assert len(tools) == 1, name
        overlay = list(tools[0].overlay)
        spans = overlay if spans is None else spans
        assert all(a is b for a, b in zip(overlay, spans, strict=True)), name
        cursors = [r for r in figure.renderers
                   if isinstance(r.glyph, Scatter) and r.data_source is maps.cursor]
        assert len(cursors) == 1 and cursors[0].glyph.fill_alpha == 0.0, name
        assert cursors[0].glyph.marker == "square"


def test_mask_palettes_and_lattice_overlay(app, galileo):
    """The colour-blind-safe palette recolours the mask, its bar and the GeoTIFF's
    colour table; the lattice overlay draws the coarse grid's cells (every step
    product pixels from the grid's corner) where they are far enough apart."""
    import rasterio

    from viewer.figures import PALETTES

    ov, mv = app.overlays, app.map_view
    ov.palette = "colour-blind safe"
    safe = PALETTES["colour-blind safe"]
    assert mv.class_mapper.palette[2] == safe[2] and mv.class_bar.color_mapper.palette[0] == safe[1]
    app.downloads.scope = "whole product"
    with rasterio.MemoryFile(app.downloads.classes_file().getvalue()) as mem, mem.open() as ds:
        assert ds.colormap(1)[2][:3] == (0xd5, 0x5e, 0x00)
    g = galileo.grid
    _view_px(app, g, 0, 0, 886, 1278, 200, 139)  # 16 product px are 2.5 screen px
    ov.show_lattice = True
    assert mv.maps.lattice.data["xs"] == [] and "too dense" in ov.lattice_note
    _view_px(app, g, 320, 480, 64, 64, 512, 512)  # 8 screen px per product px
    xs = mv.maps.lattice.data["xs"]
    verticals = sorted({float(x[0]) for x in xs if x[0] == x[1]})
    cols = np.round((np.array(verticals) - g.ulx) / g.resolution).astype(int)
    assert len(cols) >= 4 and set(cols % 16) == {0} and "16 px" in ov.lattice_note
    ov.show_lattice = False
    assert mv.maps.lattice.data["xs"] == []


def test_the_distance_tool_measures_along_the_body(app, galileo):
    """Two clicks 10 km apart: the geodesic on Europa's ellipsoid agrees with the chord
    between the two surface points (an independent derivation; the arc exceeds the chord
    by d^3 / 24 R^2, 1.7 cm here) and with the map distance within the projection's
    scale error."""
    from csm2map_core.shape.models import EllipsoidShape, latlon_to_xyz
    from viewer.measure import body_distance

    g = galileo.grid
    x0, y0 = _centre(g, 400, 600)
    x1, y1 = x0 + 6000.0, y0 + 8000.0
    m = app.measure
    m.active = True
    app.map_view.tap_msg.data = {"x": [x0], "y": [y0], "n": [1]}
    app.map_view.tap_msg.data = {"x": [x1], "y": [y1], "n": [2]}
    assert m.xs == [x0, x1] and app.map_view.maps.measure.data["x"] == [x0, x1]
    lat, lon = g.projection.to_ocentric_east(*g.projection.to_latlon(np.array([x0, x1]),
                                                                     np.array([y0, y1])))
    shape = EllipsoidShape((1564130.0, 1564130.0, 1560930.0))
    p = latlon_to_xyz(lat, lon, shape.radius(lat, lon))
    chord = float(np.linalg.norm(p[1] - p[0]))
    d = body_distance(g, np.array([x0, x1]), np.array([y0, y1]))
    assert d == pytest.approx(chord, abs=0.1)
    assert f"{d / 1000:.4f} km on EUROPA" in m.text and "10.0000 km on the map" in m.text
    app.shortcuts.press("Escape")
    assert m.xs == [] and app.map_view.maps.measure.data["x"] == []
    app.shortcuts.press("m")
    assert not m.active


def test_shortcut_keys_are_documented_and_do_what_they_say(app):
    keys = app.shortcuts
    html = keys.help_html()
    for key in ("n", "p", "m", "Escape", "0", "1", "6", "b"):
        assert f"<kbd>{key}</kbd>" in html
    keys.press("3")
    assert app.map_view.focus == "difference"
    keys.press("0")
    assert app.map_view.focus == "none"
    keys.press("b")
    assert app.ab.mode == "blink"
    keys.press("b")
    assert app.ab.mode == "swipe"
    keys.press("x")  # not a shortcut: nothing
    assert "x" not in keys.pressed
