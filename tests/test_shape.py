"""Shape models: the triaxial local radius, DEM radii, the 0/360 seam, ray hits."""

from __future__ import annotations

import numpy as np
import pytest

from csm2map_core.cube.reader import open_cube
from csm2map_core.cube.writer import write_cube
from csm2map_core.errors import ShapeModelError
from csm2map_core.projection.registry import projection_from_mapping
from csm2map_core.shape.models import (
    DemShape,
    EllipsoidShape,
    latlon_to_xyz,
    shape_from_option,
    xyz_to_latlon,
)

EROS = (16000.0, 8000.0, 6000.0)
MARS = (3396190.0, 3396190.0, 3376200.0)


def test_triaxial_radius_on_the_axes_and_off_them():
    shape = EllipsoidShape(EROS)
    r = shape.radius(np.array([0.0, 0.0, 90.0, -90.0]), np.array([0.0, 90.0, 0.0, 123.0]))
    np.testing.assert_allclose(r, [16000.0, 8000.0, 6000.0, 6000.0], rtol=1e-15)
    # A point on the surface satisfies x^2/a^2 + y^2/b^2 + z^2/c^2 = 1.
    lat, lon = np.array([31.0, -47.0]), np.array([211.0, 17.5])
    p = latlon_to_xyz(lat, lon, shape.radius(lat, lon))
    np.testing.assert_allclose(((p / np.array(EROS)) ** 2).sum(axis=1), 1.0, rtol=1e-14)


def test_ray_hits_the_near_side_of_the_triaxial_body():
    shape = EllipsoidShape(EROS)
    origin = np.array([[100000.0, 0.0, 0.0], [0.0, 50000.0, 10.0]])
    direction = np.array([[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    hit = shape.intersect(origin, direction)
    np.testing.assert_allclose(hit[0], [16000.0, 0.0, 0.0], atol=1e-9)
    assert hit[1, 1] == pytest.approx(np.sqrt(8000.0**2 * (1 - (10.0 / 6000.0) ** 2)), abs=1e-6)
    miss = shape.intersect(np.array([[0.0, 0.0, 1e6]]), np.array([[1.0, 0.0, 0.0]]))
    assert np.isnan(miss).all()


def test_latlon_xyz_round_trip():
    lat = np.array([-89.0, -10.0, 0.0, 45.0, 89.9])
    lon = np.array([0.0, 359.5, 180.0, 90.0, 12.0])
    lat2, lon2, r = xyz_to_latlon(latlon_to_xyz(lat, lon, np.full(5, 1000.0)))
    np.testing.assert_allclose(lat2, lat, atol=1e-12)
    np.testing.assert_allclose(lon2, lon, atol=1e-12)
    np.testing.assert_allclose(r, 1000.0)


@pytest.fixture()
def mola(data_dir):
    return data_dir / "dem" / "mola_compressed_prep.cub"


def test_dem_radius_at_pixel_centres_equals_the_pixels(mola):
    cube = open_cube(mola)
    values, special = cube.read()
    proj = projection_from_mapping(cube.mapping())
    shape = DemShape(mola, MARS)
    res = cube.mapping()["PixelResolution"]
    rows, cols = np.nonzero(special == 0)
    x = cube.mapping()["UpperLeftCornerX"] + (cols + 0.5) * res
    y = cube.mapping()["UpperLeftCornerY"] - (rows + 0.5) * res
    lat, lon = proj.to_ocentric_east(*proj.to_latlon(x, y))
    inside = (lon >= 0) & (lon < 360) & np.isfinite(lat)
    r = shape.radius(lat[inside], lon[inside])
    expected = values[rows[inside], cols[inside]].astype(np.float64)
    ok = np.isfinite(r)
    assert ok.mean() > 0.9
    # float32 storage of radii near 3.4e6 m: 0.25 m steps.
    np.testing.assert_allclose(r[ok], expected[ok], atol=0.25)


def test_dem_is_continuous_across_the_seam(mola):
    shape = DemShape(mola, MARS)
    lat = np.full(5, -20.0)
    east = shape.radius(lat, np.array([359.9, 359.99, 0.0, 0.01, 0.1]))
    assert np.isfinite(east).all()
    assert shape.radius(np.array([-20.0]), np.array([0.0]))[0] == pytest.approx(
        shape.radius(np.array([-20.0]), np.array([360.0 - 1e-9]))[0], abs=1e-3)
    assert np.abs(np.diff(east)).max() < 100.0


def test_dem_special_pixels_have_no_radius(tmp_path):
    mapping = {"ProjectionName": "SimpleCylindrical", "CenterLongitude": 0.0,
               "TargetName": "Mars", "EquatorialRadius": 1000.0, "PolarRadius": 1000.0,
               "LatitudeType": "Planetocentric", "LongitudeDirection": "PositiveEast",
               "LongitudeDomain": 180, "MinimumLatitude": -10.0, "MaximumLatitude": 10.0,
               "MinimumLongitude": -10.0, "MaximumLongitude": 10.0,
               "UpperLeftCornerX": -1000 * np.radians(10),
               "UpperLeftCornerY": 1000 * np.radians(10),
               "PixelResolution": 1000 * np.radians(10) / 2}
    data = np.array([[1000.0, 1001.0, 1002.0, 1003.0]] * 4, np.float32)
    data[0, 0] = np.nan
    path = write_cube(tmp_path / "dem.cub", data, groups={"Mapping": mapping})
    shape = DemShape(path, (1000.0, 1000.0, 1000.0))
    # Centre of pixel (1, 1) and (1, 2): exact values; next to the Null pixel: nearest.
    lat = np.array([2.5, 2.5])
    lon = np.array([-2.5, 2.5])
    np.testing.assert_allclose(shape.radius(lat, lon), [1001.0, 1002.0])
    assert np.isnan(shape.radius(np.array([7.5]), np.array([-7.5])))[0]


def test_shape_option_rules(tmp_path, monkeypatch):
    monkeypatch.delenv("ISISDATA", raising=False)
    assert isinstance(shape_from_option("ellipsoid", None, MARS), EllipsoidShape)
    assert isinstance(shape_from_option("auto", {"ShapeModel": "Null"}, MARS), EllipsoidShape)
    with pytest.raises(ShapeModelError, match="ISISDATA"):
        shape_from_option("auto", {"ShapeModel": "$base/dems/nothere.cub"}, MARS)
    with pytest.raises(ShapeModelError, match="no such file"):
        shape_from_option(str(tmp_path / "missing.cub"), None, MARS)
    bad = tmp_path / "notadem.cub"
    write_cube(bad, np.zeros((2, 2), np.float32))
    with pytest.raises(ShapeModelError, match="not a map-projected"):
        shape_from_option(str(bad), None, MARS)


# --------------------------------------------------------------------------- wrong DEMs

EUROPA = (1564130.0, 1564130.0, 1560930.0)


def _dem(path, target, radii_m, lat=(-30.0, 0.0), lon=(150.0, 190.0), size=(16, 32)):
    """A small SimpleCylindrical radius DEM of ``target`` over lat/lon (degrees)."""
    a = radii_m if np.isscalar(radii_m) else float(np.max(radii_m))
    res = a * np.radians(lon[1] - lon[0]) / size[1]
    mapping = {"ProjectionName": "SimpleCylindrical", "CenterLongitude": 180.0,
               "TargetName": target, "EquatorialRadius": a, "PolarRadius": a,
               "LatitudeType": "Planetocentric", "LongitudeDirection": "PositiveEast",
               "LongitudeDomain": 360, "MinimumLatitude": lat[0], "MaximumLatitude": lat[1],
               "MinimumLongitude": lon[0], "MaximumLongitude": lon[1],
               "UpperLeftCornerX": a * np.radians(lon[0] - 180.0),
               "UpperLeftCornerY": a * np.radians(lat[1]), "PixelResolution": res}
    values = np.broadcast_to(np.asarray(radii_m, np.float32), size).copy()
    return write_cube(path, values, groups={"Mapping": mapping})


def test_a_dem_of_another_target_is_refused(mola):
    """cam2map refuses a map file of another target; a DEM of another target is refused
    the same way (ISIS's DemShape would intersect the rays with Mars's radii)."""
    with pytest.raises(ShapeModelError, match="DEM of MARS but the image is of EUROPA"):
        shape_from_option(str(mola), None, EUROPA, "Europa")
    assert isinstance(shape_from_option(str(mola), None, MARS, "MARS"), DemShape)


def test_a_dem_of_heights_or_dns_is_refused(tmp_path):
    heights = _dem(tmp_path / "heights.cub", "Europa", np.linspace(-900, 1200, 32))
    with pytest.raises(ShapeModelError, match=r"-900\.\.1200, not radii of EUROPA"):
        DemShape(heights, EUROPA, "EUROPA")
    radii = _dem(tmp_path / "radii.cub", "Europa", 1561000.0 + np.linspace(-900, 1200, 32))
    assert DemShape(radii, EUROPA, "EUROPA").name == "DEM radii.cub"


def test_a_dem_that_misses_the_image_is_refused_and_one_that_covers_it_is_not(data_dir,
                                                                              tmp_path):
    """ISIS's DemShape meets no surface where the DEM has no radius: none anywhere under
    the image is an error, with the grid given (matchmap) as without."""
    from conftest import need

    from csm2map_core.job.pipeline import Projector
    from csm2map_core.shape.ground import require_surface

    folder = data_dir / "galileo"
    kernels = [str(need(folder / k)) for k in ("ssiAddendum005.ti", "pck00008_europa.tpc")]
    projector = Projector.from_cube(need(folder / "5165r.cub"), kernels=kernels,
                                    map_file=folder / "5165r.map.cub", matchmap=True)
    far = _dem(tmp_path / "far.cub", "Europa", 1561000.0, lat=(50.0, 70.0), lon=(10.0, 40.0))
    with pytest.raises(ShapeModelError, match="meets no surface of the DEM far.cub"):
        projector.with_params(shape_model=str(far))
    with pytest.raises(ShapeModelError, match="meets no surface"):
        Projector.from_cube(folder / "5165r.cub", kernels=kernels, shape_model=str(far),
                            map_file=folder / "5165r.map.cub", matchmap=True)
    near = _dem(tmp_path / "near.cub", "Europa", 1561000.0)
    require_surface(projector.sensor, DemShape(near, EUROPA, "EUROPA"))
    assert projector.with_params(shape_model=str(near)).shape.name == "DEM near.cub"


def test_the_cli_refuses_a_mars_dem_under_europa(data_dir, mola, tmp_path, capsys):
    """Before: a product written and exit 0. Now one line, exit 1, no file."""
    from conftest import need

    from csm2map_core.cli import main

    folder = data_dir / "galileo"
    out = tmp_path / "europa_on_mars.tif"
    argv = ["csm2map", str(need(folder / "5165r.cub")), str(out), f"--shape-model={mola}",
            "-q", *[a for k in ("ssiAddendum005.ti", "pck00008_europa.tpc")
                    for a in ("--kernel", str(folder / k))]]
    assert main(argv) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "DEM of MARS but the image is of EUROPA" in err
    assert not out.exists() and not list(tmp_path.iterdir())
