"""The coarse-grid transform against the exact per-pixel transform."""

from __future__ import annotations

import numpy as np
import pytest

from csm2map_core.camera import sensor_from_isd
from csm2map_core.grid.build import build_grid
from csm2map_core.job.params import Cam2MapParameters
from csm2map_core.shape.models import EllipsoidShape
from csm2map_core.warp.coarse_grid import (
    _second_difference_error,
    coordinate_field,
    expand_field,
)


@pytest.fixture(scope="module")
def ctx(data_dir):
    sensor = sensor_from_isd(data_dir / "ctx" / "ctxLineScan.json")
    shape = EllipsoidShape(sensor.triaxial_radii)
    params = Cam2MapParameters(input=data_dir / "ctx" / "ctxLineScan.json",
                               map_file=data_dir / "maps" / "bench_ctx_equi.map",
                               defaultrange="map", pixres="map")
    grid = build_grid(params.grid_request(), sensor, shape, "MARS")
    return sensor, shape, grid


def test_ctx_grid_is_6_m(ctx):
    _, _, grid = ctx
    assert grid.resolution == 6.0
    assert grid.samples > 7000 and grid.lines > 11000


@pytest.mark.parametrize("where", ["top-left", "centre", "right-edge"])
def test_coarse_equals_dense_within_a_hundredth_of_a_pixel(ctx, where):
    """Issue 4 acceptance: coarse (step 16) vs dense on CTX at 6 m/px, max <= 0.01 px."""
    sensor, shape, grid = ctx
    size = 400
    row, col = {"top-left": (0, 0), "centre": (grid.lines // 2, grid.samples // 2),
                "right-edge": (grid.lines // 3, grid.samples - size)}[where]
    window = grid.subgrid(row, col, size, size)
    coarse = expand_field(coordinate_field(sensor, shape, window, step=16))
    dense = expand_field(coordinate_field(sensor, shape, window, dense=True))
    lines, samples = sensor.image_size
    for c, d in zip(coarse, dense, strict=True):
        both = np.isfinite(c) & np.isfinite(d)
        assert both.mean() > 0.99
        assert np.abs(c[both] - d[both]).max() <= 0.01
    # The valid-pixel mask is the same.
    def inside(f):
        return (f[0] >= 0) & (f[0] <= lines) & (f[1] >= 0) & (f[1] <= samples)
    assert (inside(coarse) == inside(dense)).all()


def test_curvature_estimate_is_exact_for_a_parabola():
    x = np.arange(5, dtype=float) * 16
    nodes = np.tile(0.001 * x**2, (3, 1))  # f'' = 0.002 px / px^2
    err = _second_difference_error(nodes)
    # max bilinear error of a parabola over a 16 px cell: f'' h^2 / 8
    np.testing.assert_allclose(err, 0.002 * 16**2 / 8)


def test_cells_at_failed_nodes_are_exact_and_empty_cells_stay_empty(ctx):
    """A window reaching far outside the image: nodes fail, the mask stays exact."""
    sensor, shape, grid = ctx
    window = grid.window(*grid.bounds, 300, 300)
    window = window.window(window.ulx - 0.5 * (window.samples * window.resolution),
                           window.ulx + window.samples * window.resolution,
                           window.uly - window.lines * window.resolution, window.uly, 300, 300)
    field = coordinate_field(sensor, shape, window, step=16)
    dense = expand_field(coordinate_field(sensor, shape, window, dense=True))
    coarse = expand_field(field)
    finite_c, finite_d = np.isfinite(coarse[0]), np.isfinite(dense[0])
    lines, samples = sensor.image_size

    def inside(f, ok):
        with np.errstate(invalid="ignore"):
            return ok & (f[0] >= 0) & (f[0] <= lines) & (f[1] >= 0) & (f[1] <= samples)
    assert (inside(coarse, finite_c) == inside(dense, finite_d)).all()


@pytest.mark.parametrize("shape,step", [((37, 50), 16), ((33, 17), 8), ((16, 16), 16)])
def test_dense_pixels_follow_the_resampler_layout(shape, step):
    from csm2map_core.resample import cell_extent, dense_layout
    from csm2map_core.warp.coarse_grid import _dense_pixels

    h, w = shape
    ny, nx = max(2, -(-(h - 1) // step) + 1), max(2, -(-(w - 1) // step) + 1)
    need = np.random.default_rng(1).random((ny - 1, nx - 1)) < 0.5
    cell_dense, total = dense_layout(need, step, shape)
    rows, cols = _dense_pixels(need, step, shape, (ny, nx), total)
    for j, i in zip(*np.nonzero(need), strict=True):
        r0, r1 = cell_extent(j, step, h, ny)
        c0, c1 = cell_extent(i, step, w, nx)
        rr, cc = np.meshgrid(np.arange(r0, r1), np.arange(c0, c1), indexing="ij")
        k, n = cell_dense[j, i], (r1 - r0) * (c1 - c0)
        np.testing.assert_array_equal(rows[k:k + n], rr.ravel())
        np.testing.assert_array_equal(cols[k:k + n], cc.ravel())


def test_zoomed_out_windows_refine_in_output_pixels(ctx):
    """A viewer-style window 15x coarser than the product: few refinements, and errors of a
    few hundredths of an *output* pixel (nodes 240 input px apart cannot see the pointing's
    shorter wiggles that the 0.01 px estimate misses; 0.018 output px measured)."""
    sensor, shape, grid = ctx
    coarse = grid.window(*grid.bounds, 488, 798)
    ratio = coarse.resolution / grid.resolution
    assert ratio > 10
    field = coordinate_field(sensor, shape, coarse, step=16)
    dense = expand_field(coordinate_field(sensor, shape, coarse, dense=True))
    approx = expand_field(field)
    lines, samples = sensor.image_size
    with np.errstate(invalid="ignore"):
        inside = (dense[0] >= 0) & (dense[0] <= lines) & (dense[1] >= 0) & (dense[1] <= samples)
    both = inside & np.isfinite(approx[0])
    assert both.sum() > 100000
    err = np.hypot(approx[0] - dense[0], approx[1] - dense[1])[both]
    assert err.max() <= 0.03 * ratio
    assert field.evaluated < 0.2 * coarse.lines * coarse.samples


@pytest.fixture(scope="module")
def ctx_dem(ctx, tmp_path_factory):
    """A radius DEM of the CTX window's area as ISIS's MOLA DEM is made (SimpleCylindrical,
    463.0836 m/px, SignedWord radii on Base 3396000): hills and a crater 400 m deep."""
    from csm2map_core.cube.writer import write_cube
    from csm2map_core.shape.models import DemShape

    sensor, _, grid = ctx
    m = grid.mapping
    res, radius = 463.0836, float(m["EquatorialRadius"])
    per_deg = np.radians(1.0) * radius
    ulx = np.floor((float(m["MinimumLongitude"]) - 0.3 - 180.0) * per_deg / res) * res
    uly = np.ceil((float(m["MaximumLatitude"]) + 0.3) * per_deg / res) * res
    samples = int(np.ceil(((float(m["MaximumLongitude"]) + 0.3 - 180.0) * per_deg - ulx) / res))
    lines = int(np.ceil((uly - (float(m["MinimumLatitude"]) - 0.3) * per_deg) / res))
    lat = ((uly - (np.arange(lines) + 0.5) * res) / per_deg)[:, None]
    lon = (180.0 + (ulx + (np.arange(samples) + 0.5) * res) / per_deg)[None, :]
    height = 150.0 * np.sin(lat * 21.0) * np.cos(lon * 17.0) - 2500.0
    r = np.hypot(lat - 17.7, (lon - 77.3) * 0.95) / 0.08
    height = height + np.where(r < 1.0, -400.0 * (1.0 - r * r), 0.0)
    mapping = {"ProjectionName": "SimpleCylindrical", "CenterLongitude": 180.0,
               "TargetName": "Mars", "EquatorialRadius": radius,
               "PolarRadius": float(m["PolarRadius"]), "LatitudeType": "Planetocentric",
               "LongitudeDirection": "PositiveEast", "LongitudeDomain": 360,
               "MinimumLatitude": float(lat.min()), "MaximumLatitude": float(lat.max()),
               "MinimumLongitude": float(lon.min()), "MaximumLongitude": float(lon.max()),
               "UpperLeftCornerX": ulx, "UpperLeftCornerY": uly, "PixelResolution": res}
    path = write_cube(tmp_path_factory.mktemp("dem") / "ctx_dem.cub",
                      np.round(height) + 3396000.0, pixel_type="SignedWord", base=3396000.0,
                      groups={"Mapping": mapping})
    return DemShape(path, sensor.triaxial_radii)


def _edge_window(sensor, shape, grid, size):
    """A window along the row a third down that the image's edge crosses."""
    lines, samples = sensor.image_size
    for col in range(grid.samples - size, 0, -size // 2):
        window = grid.subgrid(grid.lines // 3, col, size, size)
        line, sample = expand_field(coordinate_field(sensor, shape, window, step=16))
        with np.errstate(invalid="ignore"):
            inside = ((line >= 0) & (line <= lines) & (sample >= 0) & (sample <= samples))
        if 0.05 < inside.mean() < 0.95:
            return window
    raise AssertionError("no window on the image's edge")


@pytest.mark.parametrize("where", ["centre", "crater", "edge", "bottom"])
def test_over_a_dem_the_coarse_grid_is_within_a_hundredth_of_a_pixel(ctx, ctx_dem, where):
    """The height terms (HeightLayers) against every pixel through the DEM, and fewer
    camera evaluations than nodes through the DEM would need."""
    sensor, ellipsoid, grid = ctx
    size = 400
    crater = grid.projection.to_map(np.array([17.7]), np.array([77.3]))
    crater_row = int((grid.uly - crater[1][0]) / grid.resolution) - size // 2
    crater_col = int((crater[0][0] - grid.ulx) / grid.resolution) - size // 2
    row, col = {"centre": (grid.lines // 2, grid.samples // 2),
                "crater": (crater_row, crater_col),
                "edge": (0, 0), "bottom": (grid.lines - size, 1000)}[where]
    window = (_edge_window(sensor, ctx_dem, grid, size) if where == "edge"
              else grid.subgrid(row, col, size, size))
    field = coordinate_field(sensor, ctx_dem, window, step=16)
    assert field.layers is not None
    coarse = expand_field(field)
    dense = expand_field(coordinate_field(sensor, ctx_dem, window, dense=True))
    lines, samples = sensor.image_size

    def inside(f):
        with np.errstate(invalid="ignore"):
            return (f[0] >= 0) & (f[0] <= lines) & (f[1] >= 0) & (f[1] <= samples)

    seen = inside(dense)
    assert seen.mean() > 0.05
    assert (inside(coarse) == seen).all()
    for c, d in zip(coarse, dense, strict=True):
        assert np.abs(c[seen] - d[seen]).max() <= 0.01
    plain = coordinate_field(sensor, ellipsoid, window, step=16)
    assert field.evaluated <= 1.3 * plain.evaluated
