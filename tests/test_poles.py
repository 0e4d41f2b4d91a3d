"""Images whose footprint holds a pole, projected to PolarStereographic, Orthographic,
LambertAzimuthalEqualArea and Equirectangular with DEFAULTRANGE=MINIMIZE and CAMERA.

Fixtures: Clementine UVVIS (frame, the Moon: a sphere) and MRO CTX (line scanner,
Mars, cut to 512 detector columns) from the real ISDs, the body turned so that the
image centre sees a pole (tests/geometry_cases.py); ramp pixels give back the input
coordinates. The grid keywords are derived here from cam2map's rules: Camera::
GroundRangeResolution's pole test (the pole seen inside the image makes the range
MaximumLatitude 90 (or MinimumLatitude -90) and longitudes 0..360), the projections'
defaults (CenterLatitude the middle of the range, +-90 for PolarStereographic;
CenterLongitude 180), CreateForCube's MINIMIZE walk (outline and pole through the
projection) and XYRange for CAMERA, with PolarStereographic's and Equirectangular's
formulas written out; the pixels and the mask are checked against the exact
projection to 0.01 px.
"""

from __future__ import annotations

import math

import geometry_cases as gc
import numpy as np
import pytest
from conftest import need

from csm2map_core.job.params import Cam2MapParameters
from csm2map_core.job.pipeline import Projector

PROJECTIONS = ("PolarStereographic", "Orthographic", "LambertAzimuthalEqualArea",
               "Equirectangular")
FRAME_RES = 121.0  # m, about the camera's
LINE_SCAN_RES = 5.0


@pytest.fixture(scope="module")
def pole_cubes(data_dir, tmp_path_factory):
    """(camera, pole latitude) -> (cube, ISD path, ISD) with the image centre on the pole."""
    folder = tmp_path_factory.mktemp("poles")
    frame = gc.load_isd_json(need(data_dir / "isds" / "clem_uvvis_isd.json"))
    line_scan = gc.narrowed_line_scan_isd(
        gc.load_isd_json(need(data_dir / "ctx" / "ctx_isd.json")), 2272, 512)
    out = {}
    for name, isd, target in (("frame", frame, "MOON"), ("linescan", line_scan, "MARS")):
        for pole in (90.0, -90.0):
            moved = gc.moved_isd(isd, pole, 0.0)
            cube, isd_path = gc.ramp_cube(folder / f"{name}_{int(pole)}.cub", moved, target)
            out[name, pole] = (cube, isd_path, moved)
    return out


def _projector(pole_cubes, camera, pole, projection, defaultrange,
               res: float | None = None) -> Projector:
    cube, isd_path, _ = pole_cubes[camera, pole]
    res = res or (FRAME_RES if camera == "frame" else LINE_SCAN_RES)
    return Projector.from_params(Cam2MapParameters(
        input=cube, isd=isd_path, projection=projection, defaultrange=defaultrange,
        pixres="mpp", resolution=res, interp="bilinear"))


def _ground_range(isd, pole: float) -> tuple[float, float]:
    lat, _ = gc.outline_latlon(isd)
    return (float(lat.min()), 90.0) if pole > 0 else (-90.0, float(lat.max()))


def _assert_pixels(projector: Projector, window=None) -> dict:
    r = gc.against_dense(projector, window)
    assert r["mask_vs_exact"] == 0 and r["mask_vs_dense"] == 0, r
    assert r["line_error"] <= 0.01 and r["sample_error"] <= 0.01, r
    assert r["dense_error"] <= 1e-4, r
    assert r["valid"] > 0
    return r


@pytest.mark.parametrize("pole", [90.0, -90.0])
@pytest.mark.parametrize("defaultrange", ["minimize", "camera"])
@pytest.mark.parametrize("projection", PROJECTIONS)
def test_frame_over_a_pole(pole_cubes, pole, defaultrange, projection):
    projector = _projector(pole_cubes, "frame", pole, projection, defaultrange)
    isd = pole_cubes["frame", pole][2]
    _assert_range(projector, isd, pole)
    _assert_xy(projector, isd, pole, defaultrange, FRAME_RES)
    _assert_pixels(projector)


def _assert_range(projector: Projector, isd, pole: float) -> None:
    """The ground range and centre keywords of an image holding a pole."""
    m = projector.grid.mapping
    minlat, maxlat = _ground_range(isd, pole)
    assert float(m["MinimumLatitude"]) == pytest.approx(minlat, abs=1e-9)
    assert float(m["MaximumLatitude"]) == pytest.approx(maxlat, abs=1e-9)
    assert (float(m["MinimumLongitude"]), float(m["MaximumLongitude"])) == (0.0, 360.0)
    assert float(m["CenterLongitude"]) == 180.0
    clat = math.copysign(90.0, pole) if projector.grid.projection.name == \
        "PolarStereographic" else (minlat + maxlat) / 2
    assert float(m["CenterLatitude"]) == pytest.approx(clat, abs=1e-9)


def _assert_xy(projector: Projector, isd, pole: float, defaultrange: str, res: float) -> None:
    """ULX, ULY and the size: the outline (and the pole) through the projection for
    MINIMIZE; the lat/lon cap's extent for CAMERA, written out where it is simple."""
    g = projector.grid
    proj = g.projection
    minlat, maxlat = _ground_range(isd, pole)
    a = proj.equatorial_radius
    sphere = proj.polar_radius == a
    clat = (minlat + maxlat) / 2
    r_c = gc.local_radius(clat, a, proj.polar_radius)  # Equirectangular's sphere
    if defaultrange == "minimize":
        lat, lon = gc.outline_latlon(isd)
        lat, lon = np.append(lat, pole), np.append(lon, 0.0)  # the pole is in the image
        if proj.name == "PolarStereographic" and sphere:
            rho = 2 * a * np.tan(np.radians(45.0 - np.abs(lat) / 2))
            dl = np.radians(lon - 180.0)
            x, y = rho * np.sin(dl), (-1 if pole > 0 else 1) * rho * np.cos(dl)
        elif proj.name == "Equirectangular":
            x = r_c * math.cos(math.radians(clat)) * np.radians(lon - 180.0)
            y = r_c * np.radians(lat)
        else:
            x, y = proj.to_map(lat, lon)
        want = gc.snapped(x.min(), x.max(), y.min(), y.max(), res)
    elif proj.name == "PolarStereographic" and sphere:
        rho = 2 * a * math.tan(math.radians(45.0 - min(abs(minlat), abs(maxlat)) / 2))
        want = gc.snapped(-rho, rho, -rho, rho, res)
    elif proj.name == "Equirectangular":
        w = math.pi * r_c * math.cos(math.radians(clat))
        want = gc.snapped(-w, w, r_c * math.radians(minlat), r_c * math.radians(maxlat), res)
    else:
        # ISIS's oblique XYRange search: the cap's extent holds the image's
        want = None
        lat, lon = gc.outline_latlon(isd)
        x, y = proj.to_map(lat, lon)
        assert g.ulx <= x.min() and g.ulx + g.samples * res >= x.max()
        assert g.uly >= y.max() and g.uly - g.lines * res <= y.min()
    if want is not None:
        ulx, uly, samples, lines = want
        assert g.ulx == pytest.approx(ulx, abs=1e-6) and g.uly == pytest.approx(uly, abs=1e-6)
        assert (g.samples, g.lines) == (samples, lines)


@pytest.mark.parametrize("pole", [90.0, -90.0])
@pytest.mark.parametrize("projection", ["PolarStereographic", "Orthographic",
                                        "Equirectangular"])
def test_line_scanner_over_a_pole(pole_cubes, pole, projection):
    projector = _projector(pole_cubes, "linescan", pole, projection, "minimize")
    isd = pole_cubes["linescan", pole][2]
    _assert_range(projector, isd, pole)
    _assert_xy(projector, isd, pole, "minimize", LINE_SCAN_RES)
    _assert_pixels(projector)


def test_line_scanner_over_a_pole_camera_range(pole_cubes):
    """DEFAULTRANGE=CAMERA: the whole polar cap in the grid, the image exact in it."""
    projector = _projector(pole_cubes, "linescan", 90.0, "Equirectangular", "camera")
    _assert_xy(projector, pole_cubes["linescan", 90.0][2], 90.0, "camera", LINE_SCAN_RES)
    _assert_pixels(projector)


def test_planetocentric_lambert_azimuthal_on_an_ellipsoid_over_a_pole(pole_cubes):
    """ISIS's LambertAzimuthalEqualArea converts a planetocentric latitude to
    planetographic as if its radians were degrees in SetGround (not in SetCoordinate):
    on an ellipsoid its forward folds above about 88.9 degrees, and the MINIMIZE range
    of a 3 km image on Mars's pole is some 125 km across. csm2map keeps ISIS's grid
    (docs/seams_poles_crops.md); the pixels come from the inverse, which is right: the
    image is exact wherever the grid holds it, and the grid does not take long to build."""
    res = 2 * LINE_SCAN_RES
    projector = _projector(pole_cubes, "linescan", 90.0, "LambertAzimuthalEqualArea",
                           "minimize", res)
    g = projector.grid
    assert g.samples * res > 100e3 and g.lines * res > 100e3
    x, y = _map_point_of_pole(g.projection)
    col = round((x - g.ulx) / g.resolution)
    row = round((g.uly - y) / g.resolution)
    window = g.subgrid(row - 175, col - 175, 350, 350)  # the image is 2.5 x 2 km
    r = _assert_pixels(projector, window)
    assert r["valid"] > 25_000


def _map_point_of_pole(proj) -> tuple[float, float]:
    """Map x/y of the north pole, found through the inverse (Newton on the body-fixed
    x and y of the point, both 0 at the pole)."""
    from csm2map_core.shape.models import latlon_to_xyz

    def xy_of(p):
        lat, lon = proj.to_latlon(p[0], p[1])
        return latlon_to_xyz(np.array(lat), np.array(lon), np.array(1.0))[:2]

    p = np.zeros(2)
    for _ in range(20):
        f = xy_of(p)
        if np.hypot(*f) < 1e-8:  # 0.03 m on Mars (ISIS's inverse snaps to the pole closer)
            break
        jac = np.column_stack([(xy_of(p + d) - f) / 100.0 for d in 100.0 * np.eye(2)])
        p = p - np.linalg.solve(jac, f)
    return float(p[0]), float(p[1])


# --------------------------------------------------------------------------- bad input


def _fails_in_one_line(argv, out, capsys, *needles) -> None:
    from csm2map_core.cli import main

    assert main(argv) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    for needle in needles:
        assert needle in err, err
    assert not out.exists() and not list(out.parent.glob(f".{out.name}*"))


@pytest.mark.parametrize("defaultrange", ["minimize", "camera"])
def test_a_map_centred_on_the_other_side_cannot_reach_the_image(pole_cubes, tmp_path,
                                                                 capsys, defaultrange):
    cube, isd_path, _ = pole_cubes["frame", 90.0]
    far = tmp_path / "far.map"
    far.write_text("Group = Mapping\n  ProjectionName = Orthographic\n"
                   "  CenterLatitude = -90\n  CenterLongitude = 0\nEnd_Group\nEnd\n")
    out = tmp_path / "out.tif"
    _fails_in_one_line(["csm2map", str(cube), str(out), f"--isd={isd_path}", "--map",
                        str(far), f"defaultrange={defaultrange}", "-q"], out, capsys,
                       "cannot reach the map", "CenterLatitude")


@pytest.mark.parametrize("projection", ["PolarStereographic", "Equirectangular"])
def test_a_range_around_the_other_pole_is_an_error(pole_cubes, tmp_path, capsys,
                                                   projection):
    cube, isd_path, _ = pole_cubes["frame", 90.0]
    out = tmp_path / "out.tif"
    _fails_in_one_line(["csm2map", str(cube), str(out), f"--isd={isd_path}", "--projection",
                        projection, "defaultrange=camera", "minlat=-90", "maxlat=-80", "-q"],
                       out, capsys, "does not overlap the image", "MINLAT")


def test_a_dem_without_the_pole_is_an_error(pole_cubes, data_dir, tmp_path, capsys):
    """The MOLA DEM of the test data stops 9 degrees short of the poles (its pad rows
    are Null): the camera meets no surface there, and says why."""
    dem = need(data_dir / "dem" / "mola_compressed_prep.cub")
    cube, isd_path, _ = pole_cubes["linescan", 90.0]
    out = tmp_path / "out.tif"
    _fails_in_one_line(["csm2map", str(cube), str(out), f"--isd={isd_path}",
                        f"--shape-model={dem}", "-q"], out, capsys,
                       "DEM mola_compressed_prep.cub", "--shape-model ellipsoid")


def test_line_scanner_over_a_pole_on_a_global_dem(pole_cubes, tmp_path):
    """ISIS3 #4420: cam2map ran for days on pole-crossing images with a global DEM.
    Here a global DEM padded past the poles (as demprep pads them): the grid and the
    product come out, the product exact against the camera on the DEM, and the camera
    meets the DEM's surface (not the ellipsoid's)."""
    from csm2map_core.shape.ground import image_points_to_ground
    from csm2map_core.shape.models import xyz_to_latlon

    cube, isd_path, _ = pole_cubes["linescan", 90.0]
    a, b = 3396190.0, 3376200.0
    dem = gc.global_dem(tmp_path / "dem.cub", a, b)
    projector = Projector.from_params(Cam2MapParameters(
        input=cube, isd=isd_path, projection="PolarStereographic", pixres="mpp",
        resolution=LINE_SCAN_RES, interp="bilinear", shape_model=str(dem)))
    assert float(projector.grid.mapping["MaximumLatitude"]) == 90.0
    _assert_pixels(projector)
    lines, samples = projector.sensor.image_size
    ground = image_points_to_ground(projector.sensor, projector.shape,
                                    np.linspace(0, lines, 9), np.linspace(0, samples, 9))
    lat, lon, radius = xyz_to_latlon(ground)
    # bilinear in a 2-degree DEM cell across the pole: within 20 m of the function
    assert np.abs(radius - gc.dem_radius(lat, lon, b)).max() < 20.0
    assert np.abs(radius - b).min() > 100.0  # and not on the ellipsoid


def test_lambert_azimuthal_inverse_on_an_ellipsoid_near_the_pole():
    """Within metres of the pole ISIS's latitude iteration runs away (it divides by
    cos(latitude)) and ISIS writes Null; the inverse here comes back to the point
    (to 1e-6 degree, 6 cm on Mars: a point that close takes the pole) and, further out,
    to ISIS's 1e-9 degree."""
    from csm2map_core.projection.registry import projection_from_mapping

    p = projection_from_mapping({
        "ProjectionName": "LambertAzimuthalEqualArea", "EquatorialRadius": 3396190.0,
        "PolarRadius": 3376200.0, "LatitudeType": "Planetographic",
        "LongitudeDirection": "PositiveEast", "LongitudeDomain": 360,
        "CenterLatitude": 89.9, "CenterLongitude": 180.0})
    lat = 90.0 - np.array([0.1, 1e-2, 1e-3, 1e-4, 1e-5, 5e-6, 1e-6, 0.0])
    lon = np.linspace(0.0, 350.0, lat.size)
    x, y = p.to_map(lat, lon)
    back, _ = p.to_latlon(x, y)
    assert np.isfinite(back).all()
    assert np.abs(back - lat).max() <= 1e-6
    assert np.abs(back - lat)[:4].max() <= 1e-9
