"""The viewer at Python level: pure helpers, then the app on the real Galileo pair.

Stream events and widget values are sent to the app object; the numbers in the
elements it returns are checked against the engine (``Projector.project`` on the same
window), the ISIS product's own pixels and ``compare_arrays``.
"""

from __future__ import annotations

import asyncio
import io
import math
import time

import numpy as np
import pytest

pytest.importorskip("panel")
pytest.importorskip("holoviews")

import holoviews as hv  # noqa: E402

from viewer.stretch import apply_stretch, compute_stretch  # noqa: E402

GALILEO_KERNELS = ("ssiAddendum005.ti", "pck00008_europa.tpc")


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
    assert compute_stretch(np.full(10, 7.0), "minmax").clim == (6.5, 7.5)
    assert compute_stretch(np.full(10, np.nan), "percentile").clim == (0.0, 1.0)
    with pytest.raises(ValueError, match="stretch mode"):
        compute_stretch(np.ones(3), "gamma")


def test_split_at_nan_and_swipe():
    from viewer.geometry import split_at_nan
    from viewer.panes import swipe

    x = np.array([0.0, 1, 2, np.nan, 4, 5, np.nan, 7])
    pieces = split_at_nan(x, x * 2)
    assert [p[:, 0].tolist() for p in pieces] == [[0, 1, 2], [4, 5]]
    a, b = np.zeros((2, 8)), np.ones((2, 8))
    assert swipe(a, b, 0.25)[0].tolist() == [0, 0, 1, 1, 1, 1, 1, 1]


# --------------------------------------------------------------------------- Galileo


@pytest.fixture(scope="module")
def galileo(data_dir):
    from conftest import need

    from viewer.model import ViewerData

    folder = data_dir / "galileo"
    cube, product = need(folder / "5165r.cub"), need(folder / "5165r.map.cub")
    kernels = [str(need(folder / k)) for k in GALILEO_KERNELS]
    return ViewerData.load(cube, product, kernels=kernels, map_file=product, matchmap=True)


@pytest.fixture(scope="module")
def isis_product(data_dir):
    from csm2map_core.compare.comparison import load_isis_product

    return load_isis_product(data_dir / "galileo" / "5165r.map.cub")


@pytest.fixture()
def app(galileo):
    from viewer.app import Csm2MapViewer

    viewer = Csm2MapViewer(galileo, whole_product=False)
    yield viewer
    viewer.close()


def _image(el) -> hv.Image:
    """The Image inside what a DynamicMap returned (an Image or an Overlay)."""
    if isinstance(el, hv.Image):
        return el
    return next(e for e in el if isinstance(e, hv.Image))


def _pixels(el) -> np.ndarray:
    """The array an Image pane shows, row 0 at the top (as the map grid)."""
    data = _image(el).data
    assert isinstance(data, np.ndarray)
    return data


def _same(a, b) -> bool:
    return np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)


def test_viewport_window_sits_on_product_pixel_centres(isis_product):
    from viewer.viewport import viewport_for

    _, grid = isis_product
    xmin, xmax, ymin, ymax = grid.bounds
    # Zoomed out: 1278 x 886 product px on a 400 x 300 plot: 3.2 px per screen px -> 3.
    vp = viewport_for(grid, (xmin, xmax), (ymin, ymax), 400, 300)
    assert (vp.stride, vp.samples, vp.lines) == (3, 426, 296)
    wx, wy = vp.window.pixel_centres()
    px, py = grid.pixel_centres()
    np.testing.assert_allclose(wx, px[vp.index[1]], atol=1e-6 * grid.resolution)
    np.testing.assert_allclose(wy, py[vp.index[0]], atol=1e-6 * grid.resolution)
    assert vp.window.resolution == pytest.approx(3 * grid.resolution)
    # Zoomed in past 1:1: every product pixel in view, clipped to the grid.
    res = grid.resolution
    vp = viewport_for(grid, (xmin - 10 * res, xmin + 50.5 * res),
                      (ymax - 40.2 * res, ymax + 3 * res), 600, 500)
    assert (vp.stride, vp.col0, vp.row0, vp.samples, vp.lines) == (1, 0, 0, 51, 41)
    assert vp.window.ulx == pytest.approx(grid.ulx) and vp.window.uly == pytest.approx(grid.uly)
    assert viewport_for(grid, (xmax + res, xmax + 9 * res), (ymin, ymax), 100, 100) is None


def test_viewport_pixels_equal_the_engine_on_that_window(app, galileo, isis_product):
    from csm2map_core.compare.comparison import compare_arrays

    product, grid = isis_product
    xmin, _, _, ymax = grid.bounds
    res = grid.resolution
    x_range, y_range = (xmin + 300 * res, xmin + 900 * res), (ymax - 700 * res, ymax - 200 * res)
    app._size.event(width=300, height=250)
    app._ranges.event(x_range=x_range, y_range=y_range)
    r = app.result
    vp = r.viewport
    assert vp.stride == 2 and (vp.samples, vp.lines) == (300, 250)
    projected = galileo.projector.project(vp.window)
    engine = galileo.projector.as_data(projected)  # the product's values (saturation = data)
    assert np.isfinite(engine).sum() > 50000
    assert _same(r.csm, engine)
    # What the csm2map pane shows is exactly that array, placed at the window's bounds.
    img = _image(app.csm_dmap[()])
    assert _same(_pixels(img), engine)
    left, bottom, right, top = img.bounds.lbrt()
    wxmin, wxmax, wymin, wymax = vp.window.bounds
    assert (left, bottom, right, top) == pytest.approx((wxmin, wymin, wxmax, wymax))
    # The ISIS pane holds the product's own pixels, the difference and mask follow.
    assert _same(r.reference, product.values[vp.index])
    assert _same(r.difference, engine - product.values[vp.index])
    expected = compare_arrays(product.values[vp.index], product.special[vp.index],
                              engine, tolerance=1.0, saturation=product.saturation)
    assert np.array_equal(r.mask, expected.mask)
    assert r.stats["both_valid"] == expected.stats["both_valid"] > 50000
    assert _same(_pixels(app.mask_dmap[()]),
                 np.where(r.mask == 0, np.nan, r.mask.astype(np.float32)))
    assert "request #" in app.status


def r_saturated_is_data(result) -> bool:
    """Saturated ISIS pixels (Hrs, DN 255) are not 'ISIS only': csm2map has them as data.

    (Were they NaN on the csm2map side, each would count as ISIS only; one pixel may
    still differ through the coarse grid's coordinates at a Null neighbour.)
    """
    return result.stats["isis_saturated"] >= 10 and result.stats["isis_only"] <= 1


def test_settings_re_render_the_viewport(app, galileo):
    before = app.result
    app.interp = "nearest"
    after = app.result
    assert after.request > before.request
    assert after.viewport == before.viewport
    nearest_projector = galileo.projector.with_settings(interp="nearest")
    nearest = nearest_projector.as_data(nearest_projector.project(after.viewport.window))
    assert _same(after.csm, nearest)
    # Saturated input pixels picked by nearest are data (255), as in the ISIS product.
    assert r_saturated_is_data(after)
    assert not _same(after.csm, before.csm)
    # The displayed values follow the new result.
    assert _same(_pixels(app.csm_dmap[()]), nearest)
    app.param.update(step=4, dense=True)
    dense = galileo.projector.with_settings(interp="nearest", step=4, dense=True)
    assert _same(app.result.csm, dense.as_data(dense.project(app.result.viewport.window)))


def test_unreadable_dem_says_so_and_keeps_the_previous_settings(app, tmp_path):
    bad = tmp_path / "not_a_dem.cub"
    bad.write_text("this is not a cube")
    good = app.result
    app.shape_model = str(bad)
    assert app.error and "previous settings" in app.error
    assert app.shape_model == "auto"
    app.interp = "bilinear"  # still working
    assert app.result.request > good.request and not app.error


def test_tracking_reports_both_products_and_the_raw_pixel(galileo, isis_product):
    from viewer.app import Csm2MapViewer

    product, grid = isis_product
    viewer = Csm2MapViewer(galileo)  # with the whole product
    try:
        row, col = 440, 640
        x = grid.ulx + (col + 0.5) * grid.resolution
        y = grid.uly - (row + 0.5) * grid.resolution
        viewer._pointers[2].event(x=x, y=y)  # the pointer over the difference pane
        t = viewer.track
        assert (t.row, t.col) == (row, col)
        assert t.ref_dn == float(product.values[row, col])
        assert t.csm_dn == float(viewer.full.csm[row, col])
        assert t.difference == pytest.approx(t.csm_dn - t.ref_dn)
        line, sample = galileo.projector.map_to_image(np.array([x]), np.array([y]))
        assert (t.line, t.sample) == pytest.approx((line[0], sample[0]))
        assert t.raw_dn == float(galileo.raw[math.floor(t.line), math.floor(t.sample)])
        lat, lon = grid.projection.to_latlon(np.array([x]), np.array([y]))
        assert (t.lat, t.lon) == pytest.approx((lat[0], lon[0]))
        marker = viewer._cursor_element(track=t)
        assert marker.array().tolist() == [[pytest.approx(t.sample), pytest.approx(t.line)]]
        # Whole-product statistics are compare_arrays on the whole product.
        assert viewer.full.stats["both_valid"] > 900_000
        assert f"{viewer.full.stats['both_valid']:,}" in viewer._stats_text()
    finally:
        viewer.close()


def test_tracking_without_the_whole_product_reads_the_product_pixel(app, galileo):
    g = galileo.grid
    vp = app.result.viewport  # stride 3: most product pixels are not in the viewport
    for row, col in ((vp.row0 + 3 * 100, vp.col0 + 3 * 150), (401, 602)):
        x = g.ulx + (col + 0.5) * g.resolution
        y = g.uly - (row + 0.5) * g.resolution
        app._pointers[0].event(x=x, y=y)
        want = galileo.projector.project(g.subgrid(row, col, 1, 1)).values[0, 0]
        assert app.track.csm_dn == pytest.approx(float(want))


def test_raw_pane_outline_is_the_viewport_through_the_sensor(app, galileo):
    outline = app._raw_outline_element(result=app.result)
    pts = np.vstack(outline.split(datatype="array"))
    assert len(pts) > 100
    left, bottom, right, top = app.result.bounds
    x, y = galileo.projector.image_to_map(pts[:, 1], pts[:, 0])
    ok = np.isfinite(x)
    on_edge = (np.isclose(x[ok], left, atol=1.0) | np.isclose(x[ok], right, atol=1.0)
               | np.isclose(y[ok], bottom, atol=1.0) | np.isclose(y[ok], top, atol=1.0))
    assert ok.mean() > 0.5 and on_edge.mean() > 0.99


def test_stretch_is_shared_and_swipe_blink(app):
    csm = _image(app.csm_dmap[()])
    ref = _image(app.ref_dmap[()])
    for img in (csm, ref):
        opts = img.opts.get().kwargs
        assert tuple(opts["clim"]) == app.stretch.clim
    assert app.raw_clim == app.stretch.clim
    app.stretch_mode = "minmax"
    valid = app.result.csm[np.isfinite(app.result.csm)]
    assert app.stretch.clim == (float(valid.min()), float(valid.max()))
    app.swipe_position = 0.25
    ab = _pixels(app.ab_dmap[()])
    cut = round(0.25 * app.result.csm.shape[1])
    assert _same(ab[:, :cut], app.result.csm[:, :cut])
    assert _same(ab[:, cut:], app.result.reference[:, cut:])
    app.ab_mode = "blink"
    assert _same(_pixels(app.ab_dmap[()]), app.result.csm)
    app.blink_phase = 1
    assert _same(_pixels(app.ab_dmap[()]),
                 app.result.reference)


def test_exports_geotiff_and_png(app):
    import rasterio
    from PIL import Image

    r = app.result
    with rasterio.MemoryFile(app._geotiff_file().getvalue()) as mem, mem.open() as ds:
        assert ds.count == 2 and (ds.width, ds.height) == (r.viewport.samples, r.viewport.lines)
        assert _same(ds.read(1), r.difference)
        assert np.array_equal(ds.read(2).astype(np.uint8), r.mask)
        assert ds.transform.almost_equals(r.viewport.window.transform)
    png = Image.open(io.BytesIO(app._png_file().getvalue()))
    assert png.size == (4 * r.viewport.samples + 3 * 8, r.viewport.lines)


def test_stale_viewport_requests_are_dropped(app, galileo):
    grid = galileo.grid
    xmin, xmax, ymin, ymax = grid.bounds
    first = ((xmin, (xmin + xmax) / 2), (ymin, ymax))
    last = (((xmin + xmax) / 2, xmax), ((ymin + ymax) / 2, ymax))

    async def pan_twice():
        app._ranges.event(x_range=first[0], y_range=first[1])
        app._ranges.event(x_range=last[0], y_range=last[1])
        for _ in range(400):
            await asyncio.sleep(0.01)
            if not app.busy and app.result.request == app._seq["view"]:
                return

    before = app.dropped
    asyncio.run(pan_twice())
    assert app.dropped == before + 1
    vp = app.result.viewport
    assert vp.window.bounds[0] >= (xmin + xmax) / 2 - grid.resolution * vp.stride
    assert _same(app.result.csm, galileo.projector.as_data(galileo.projector.project(vp.window)))


def test_whole_layout_builds_bokeh_models(app):
    from bokeh.models import Row

    assert isinstance(app.__panel__().get_root(), Row)


def test_without_isis_the_isis_panes_say_so(data_dir):
    from conftest import need

    from viewer.app import Csm2MapViewer
    from viewer.model import ViewerData

    folder = data_dir / "galileo"
    data = ViewerData.load(need(folder / "5165r.cub"), None,
                           kernels=[str(folder / k) for k in GALILEO_KERNELS],
                           map_file=folder / "5165r.map.cub", matchmap=True)
    assert any("No ISIS product given" in m for m in data.messages)
    viewer = Csm2MapViewer(data, whole_product=False)
    try:
        assert viewer.result.reference is None and np.isfinite(viewer.result.csm).any()
        assert len(viewer.map_layout) == 1  # csm2map only: no ISIS, difference, mask, A/B
        texts = [e.text for e in viewer.ref_dmap[()] if isinstance(e, hv.Text)]
        assert texts and "No ISIS product" in texts[0]
        assert "need a reference" in viewer._stats_text()
    finally:
        viewer.close()


def test_isis_product_on_another_grid_is_compared_on_its_grid(data_dir, tmp_path,
                                                              isis_product):
    """A crop of the ISIS product (another grid): csm2map is computed on the crop's grid."""
    from csm2map_core.cube.writer import write_cube
    from viewer.app import Csm2MapViewer
    from viewer.model import ViewerData

    product, grid = isis_product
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
    viewer = Csm2MapViewer(data, whole_product=False)
    try:
        r = viewer.result
        assert _same(r.reference, product.values[rows, cols][r.viewport.index])
        assert r.stats["both_valid"] > 10000
    finally:
        viewer.close()


def test_cube_without_spice_shows_the_message_and_the_isis_product(data_dir):
    from conftest import need

    from viewer.app import Csm2MapViewer
    from viewer.model import ViewerData

    cube = need(data_dir / "formats" / "FC21B0037339_15142232818F1C_3bands_truncated.cub")
    data = ViewerData.load(cube, data_dir / "galileo" / "5165r.map.cub")
    assert data.projector is None
    assert any("cannot project" in m or "failed" in m for m in data.messages)
    viewer = Csm2MapViewer(data)
    try:
        assert viewer.result is None
        assert isinstance(viewer.ref_dmap[()], hv.Image)  # the ISIS product alone
        texts = [e.text for e in viewer.csm_dmap[()] if isinstance(e, hv.Text)]
        assert "No csm2map projection" in texts[0]
        viewer.__panel__().get_root()
    finally:
        viewer.close()


def test_footprint_overlay_in_map_and_image_space(galileo):
    """With a footprint polygon (here: a box inside the product) both overlays draw it,
    the image one through the sensor model; without one the overlay is off."""
    from dataclasses import replace

    from shapely.geometry import box

    from viewer.app import Csm2MapViewer
    from viewer.model import _image_footprint

    assert not galileo.has_footprint
    assert any("no footprint polygon" in m for m in galileo.messages)
    g = galileo.grid
    fp = box(g.ulx + 400 * g.resolution, g.uly - 600 * g.resolution,
             g.ulx + 800 * g.resolution, g.uly - 300 * g.resolution)
    data = replace(galileo, footprint=fp,
                   image_footprint=_image_footprint(galileo.projector, fp))
    viewer = Csm2MapViewer(data, whole_product=False)
    try:
        assert viewer.show_footprint
        ring = viewer._footprint_element(show_footprint=True).split(datatype="array")[0]
        np.testing.assert_allclose(ring, np.asarray(fp.exterior.coords))
        img = viewer._raw_footprint_element(show_footprint=True).split(datatype="array")[0]
        line, sample = galileo.projector.map_to_image(ring[:, 0], ring[:, 1])
        np.testing.assert_allclose(img, np.column_stack([sample, line]))
        assert len(viewer._footprint_element(show_footprint=False).split()) == 0
    finally:
        viewer.close()


def test_demo_compares_with_the_dense_exact_projection_and_clips_to_the_footprint():
    from viewer.app import Csm2MapViewer
    from viewer.demo import demo_data

    data = demo_data()
    assert data.demo and data.reference is not None
    assert any("dense, exact projection" in m for m in data.messages)
    dense = data.projector.with_settings(dense=True, warp="exact").project()
    assert _same(data.reference.values, data.projector.as_data(dense))
    assert data.has_footprint and data.image_footprint
    viewer = Csm2MapViewer(data, whole_product=False)
    try:
        assert viewer.show_footprint
        before = np.isfinite(viewer.result.csm).sum()
        viewer.clip_to_footprint = True
        clipped = data.projector.with_settings(clip_to_footprint=True)
        expected = clipped.as_data(clipped.project(viewer.result.viewport.window))
        assert _same(viewer.result.csm, expected)
        assert np.isfinite(viewer.result.csm).sum() <= before
        assert viewer.result.stats["both_valid"] > 0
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
