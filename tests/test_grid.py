"""The output grid follows cam2map's rules: checked against the real ISIS product."""

from __future__ import annotations

import math

import numpy as np
import pytest

from csm2map_core.cube.reader import open_cube
from csm2map_core.errors import GridError, MapFileError
from csm2map_core.grid.build import GroundRange, _snap, isis_round
from csm2map_core.grid.map_grid import MapGrid, grid_from_mapping
from csm2map_core.job.params import Cam2MapParameters
from csm2map_core.job.pipeline import Projector
from csm2map_core.projection.mapfile import default_map_file

NUMERIC = ("CenterLongitude", "EquatorialRadius", "PolarRadius", "MinimumLatitude",
           "MaximumLatitude", "MinimumLongitude", "MaximumLongitude", "UpperLeftCornerX",
           "UpperLeftCornerY", "PixelResolution", "Scale")


@pytest.fixture(scope="module")
def galileo(data_dir):
    g = data_dir / "galileo"
    kernels = (g / "ssiAddendum005.ti", g / "pck00008_europa.tpc")
    return g / "5165r.cub", g / "5165r.map.cub", kernels


def _params(galileo, **kw) -> Cam2MapParameters:
    cube, _, kernels = galileo
    base = dict(input=cube, output=None, map_file=default_map_file(), pixres="camera",
                defaultrange="minimize", interp="cubicconvolution", kernels=kernels,
                isis_style=True)
    base.update(kw)
    return Cam2MapParameters(**base)


def test_galileo_grid_matches_isis_cam2map(galileo):
    """ISIS's own product: 1278 x 886, every Mapping keyword within 1e-9 relative."""
    projector = Projector.from_params(_params(galileo))
    grid = projector.grid
    isis = open_cube(galileo[1])
    expected = isis.mapping()
    assert (grid.samples, grid.lines) == (1278, 886)
    got = grid.mapping
    for key in NUMERIC:
        assert got[key] == pytest.approx(float(expected[key]), rel=1e-9, abs=1e-9), key
    for key in ("ProjectionName", "TargetName", "LatitudeType", "LongitudeDirection"):
        assert str(got[key]).upper() == str(expected[key]).upper()
    assert int(got["LongitudeDomain"]) == int(expected["LongitudeDomain"])


def test_matchmap_copies_the_grid_exactly(galileo):
    projector = Projector.from_params(_params(galileo, map_file=galileo[1], matchmap=True))
    isis = open_cube(galileo[1])
    ref = grid_from_mapping(isis.mapping(), isis.shape[2], isis.shape[1])
    g = projector.grid
    assert (g.ulx, g.uly, g.resolution, g.samples, g.lines) == (
        ref.ulx, ref.uly, ref.resolution, ref.samples, ref.lines)


def test_pixres_mpp_and_ppd(galileo):
    mpp = Projector.from_params(_params(galileo, pixres="mpp", resolution=500.0)).grid
    assert mpp.resolution == 500.0
    assert mpp.samples == pytest.approx(1278 * 230.75374211003 / 500, abs=2)
    ppd = Projector.from_params(_params(galileo, pixres="ppd", resolution=50.0)).grid
    assert ppd.resolution == pytest.approx(2 * math.pi * 1564130.0 / (360 * 50.0), rel=1e-12)


def test_user_range_that_misses_the_image_is_an_error(galileo):
    with pytest.raises(GridError, match="does not overlap"):
        Projector.from_params(_params(galileo, defaultrange="camera", minlat=40.0, maxlat=50.0))


def test_map_of_another_target_is_an_error(galileo, data_dir):
    with pytest.raises(MapFileError, match="TargetName MARS"):
        Projector.from_params(_params(galileo, map_file=data_dir / "maps" / "bench_ctx_equi.map"))


def test_snapping_rules():
    assert _snap(-1001.0, 1001.0, 10.0) == (-1010.0, 1010.0)
    # Already on a pixel boundary (to 1e-6 m): unchanged, no extra pixel.
    assert _snap(-1000.0000000001, 1000.0, 10.0) == (-1000.0000000001, 1000.0)
    assert isis_round(230.753742110031234) == 230.75374211003


def test_ground_range_conventions():
    gr = GroundRange(-20.0, 10.0, 350.0, 370.0, -10.0, 10.0, 100.0, 200.0)
    m = {"EquatorialRadius": 2.0, "PolarRadius": 1.0, "LatitudeType": "Planetographic",
         "LongitudeDirection": "PositiveWest", "LongitudeDomain": 180}
    minlat, maxlat, minlon, maxlon = gr.in_conventions(m)
    assert minlat == pytest.approx(math.degrees(math.atan(4 * math.tan(math.radians(-20)))))
    assert (minlon, maxlon) == (-10.0, 10.0)
    assert not gr.crosses_seam(m)


def test_window_keeps_square_pixels(galileo):
    isis = open_cube(galileo[1])
    grid = grid_from_mapping(isis.mapping(), isis.shape[2], isis.shape[1])
    xmin, xmax, ymin, ymax = grid.bounds
    w = grid.window(xmin, xmax, ymin, ymax, 400, 300)
    assert isinstance(w, MapGrid) and (w.samples, w.lines) == (400, 300)
    wx0, wx1, wy0, wy1 = w.bounds
    assert wx0 <= xmin + 1e-6 and wx1 >= xmax - 1e-6 and wy0 <= ymin + 1e-6
    assert wy1 >= ymax - 1e-6
    sub = grid.snapped_window(xmin + 10, xmin + 1000, ymax - 1000, ymax - 10)
    assert sub.resolution == grid.resolution and sub.ulx == grid.ulx
    x, y = sub.pixel_centres()
    np.testing.assert_allclose(x[0], grid.ulx + 0.5 * grid.resolution)
