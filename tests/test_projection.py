"""Map projections against ISIS's own numbers, real labels, GDAL/PROJ and round trips."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from conftest import need
from hypothesis import given, settings
from hypothesis import strategies as st
from pyproj import CRS, Transformer

from csm2map_core.errors import MapFileError, ProjectionError
from csm2map_core.projection import registry
from csm2map_core.projection.mapfile import load_mapping
from csm2map_core.projection.names import SUPPORTED_PROJECTIONS
from csm2map_core.projection.registry import (
    projection_from_mapping,
    to_180_domain,
    to_360_domain,
    to_planetocentric,
    to_planetographic,
)

MARS = dict(TargetName="Mars", EquatorialRadius=3396190.0, PolarRadius=3376200.0)


def _mapping(name: str, lat_type="Planetocentric", direction="PositiveEast", domain=360,
             body=MARS, **kw):
    return dict(body, ProjectionName=name, LatitudeType=lat_type,
                LongitudeDirection=direction, LongitudeDomain=domain, **kw)


# Each projection with parameters and a lat/lon window it projects well.
# (name, keywords, (lat_lo, lat_hi), (dlon_lo, dlon_hi) about the centre longitude 30)
CASES = [
    ("Sinusoidal", dict(CenterLongitude=30.0), (-80, 80), (-60, 60)),
    ("SimpleCylindrical", dict(CenterLongitude=30.0), (-85, 85), (-170, 170)),
    ("Equirectangular", dict(CenterLongitude=30.0, CenterLatitude=35.0), (-85, 85), (-170, 170)),
    ("Mercator", dict(CenterLongitude=30.0, CenterLatitude=10.0), (-80, 80), (-170, 170)),
    ("TransverseMercator", dict(CenterLongitude=30.0, CenterLatitude=10.0, ScaleFactor=0.9996),
     (-70, 70), (-2, 2)),
    ("LambertConformal", dict(CenterLongitude=30.0, CenterLatitude=30.0,
                              FirstStandardParallel=20.0, SecondStandardParallel=50.0),
     (0, 80), (-90, 90)),
    ("PolarStereographic", dict(CenterLongitude=30.0, CenterLatitude=90.0), (20, 89.9),
     (-179, 179)),
    ("PolarStereographic", dict(CenterLongitude=30.0, CenterLatitude=-75.0), (-89.9, -10),
     (-179, 179)),
    ("Orthographic", dict(CenterLongitude=30.0, CenterLatitude=20.0), (-10, 60), (-60, 60)),
    ("LambertAzimuthalEqualArea", dict(CenterLongitude=30.0, CenterLatitude=20.0), (-40, 80),
     (-90, 90)),
    ("LambertAzimuthalEqualArea", dict(CenterLongitude=30.0, CenterLatitude=90.0), (10, 89.9),
     (-179, 179)),
    ("PointPerspective", dict(CenterLongitude=30.0, CenterLatitude=20.0, Distance=20000.0),
     (0, 40), (-20, 20)),
    ("ObliqueCylindrical", dict(PoleLatitude=40.0, PoleLongitude=60.0, PoleRotation=25.0),
     (-60, 60), (-60, 60)),
]
CONVENTIONS = [(t, d, dom) for t in ("Planetocentric", "Planetographic")
               for d in ("PositiveEast", "PositiveWest") for dom in (180, 360)]


def _case_points(case, n=200, seed=0):
    _name, _kw, (la0, la1), (dl0, dl1) = case
    rng = np.random.default_rng(seed)
    return rng.uniform(la0, la1, n), 30.0 + rng.uniform(dl0, dl1, n)


def _user(proj, lat, lon):
    """Sampled points, read in the mapping's own conventions (centre longitude 30)."""
    return np.asarray(lat, dtype=float), np.asarray(lon, dtype=float)


def _lon_diff(a, b):
    return np.abs((np.asarray(a) - np.asarray(b) + 180.0) % 360.0 - 180.0)


# --------------------------------------------------------------------------------------
# ISIS's own unit-test numbers (isis/src/base/objs/<Projection>/<Projection>.truth)
# --------------------------------------------------------------------------------------

def test_transverse_mercator_isis_truth_sphere_and_ellipsoid():
    m = dict(ProjectionName="TransverseMercator", EquatorialRadius=1.0, PolarRadius=1.0,
             LatitudeType="Planetographic", LongitudeDirection="PositiveEast",
             LongitudeDomain=180, CenterLongitude=-75.0, CenterLatitude=0.0, ScaleFactor=1.0)
    p = projection_from_mapping(m)
    x, y = p.to_map(40.5, -73.5)
    assert x == pytest.approx(0.0199077372, abs=5e-11)
    assert y == pytest.approx(0.707027609, abs=5e-10)
    lat, lon = p.to_latlon(0.0199077372, 0.707027609)
    assert (lat, lon) == (pytest.approx(40.5, abs=1e-7), pytest.approx(-73.5, abs=1e-7))
    np.testing.assert_allclose(p.xy_range(-70, 70, -90, -60),
                               [-0.264842248, 0.264842248, -1.23272509, 1.23272509], atol=5e-9)
    p = p.with_values(EquatorialRadius=6378206.4, PolarRadius=6356583.8, ScaleFactor=0.9996)
    x, y = p.to_map(40.5, -73.5)
    assert x == pytest.approx(127106.467, abs=5e-4)
    assert y == pytest.approx(4484124.43, abs=5e-3)
    np.testing.assert_allclose(p.xy_range(-70, 70, -90, -60),
                               [-1688672.35, 1688672.35, -7836006.29, 7836006.29], atol=5e-3)


def test_lambert_conformal_isis_truth():
    m = dict(ProjectionName="LambertConformal", EquatorialRadius=1.0, PolarRadius=1.0,
             LatitudeType="Planetographic", LongitudeDirection="PositiveEast",
             LongitudeDomain=180, CenterLatitude=23.0, CenterLongitude=-96.0,
             FirstStandardParallel=33.0, SecondStandardParallel=45.0)
    p = projection_from_mapping(m)
    x, y = p.to_map(35.0, -75.0)
    assert (x, y) == (pytest.approx(0.29667846, abs=5e-9), pytest.approx(0.246211229, abs=5e-10))
    np.testing.assert_allclose(p.xy_range(20, 80, -180, 180),
                               [-1.24648325, 1.56158542, -0.0544425349, 3.06020748], atol=5e-9)
    assert p.true_scale_latitude == 33.0


def test_polar_stereographic_isis_truth():
    m = dict(ProjectionName="PolarStereographic", EquatorialRadius=6378388.0,
             PolarRadius=6356911.9, LatitudeType="Planetographic",
             LongitudeDirection="PositiveEast", LongitudeDomain=180, CenterLongitude=-100.0,
             CenterLatitude=-71.0)
    p = projection_from_mapping(m)
    x, y = p.to_map(-75.0, 150.0)
    assert x == pytest.approx(-1540033.6209707, abs=1e-6)
    assert y == pytest.approx(-560526.39780253, abs=1e-6)
    lat, lon = p.to_latlon(-1540033.620970689, -560526.3978025292)
    assert (lat, lon) == (pytest.approx(-75.0, abs=1e-10), pytest.approx(150.0, abs=1e-10))
    # The opposite pole does not project (ISIS's SetGround returns false).
    assert np.isnan(p.to_map(90.0, 0.0)[0])
    np.testing.assert_allclose(p.xy_range(-90, 0, -180, 180),
                               [-12367708.016158, 12367708.016158] * 2, atol=1e-6)
    assert p.true_scale_latitude == -71.0


def test_oblique_cylindrical_isis_truth_including_the_boundary_search():
    m = dict(ProjectionName="ObliqueCylindrical", EquatorialRadius=2575000.0,
             PolarRadius=2575000.0, PoleLatitude=22.858149, PoleLongitude=297.158602,
             PoleRotation=45.7832, LatitudeType="Planetocentric",
             LongitudeDirection="PositiveWest", LongitudeDomain=360)
    p = projection_from_mapping(m)
    lat, lon = p.to_latlon(-2646.237039, -537.814519)
    assert lat == pytest.approx(-40.04353207704, abs=1e-11)
    assert lon == pytest.approx(227.8893979987, abs=1e-10)
    x, y = p.to_map(-40.04353208, 227.889398)
    assert (x, y) == (pytest.approx(-2646.237039, abs=0.5), pytest.approx(-537.814519, abs=0.5))
    np.testing.assert_allclose(p.xy_range(-90, 0.92523, -0.8235, 180.5),
                               [-8089601.1, 8089601.1, -3113684.5, 1169055.3], atol=0.05)


def test_orthographic_isis_truth():
    m = dict(ProjectionName="Orthographic", EquatorialRadius=1.0, PolarRadius=1.0,
             LatitudeType="Planetographic", LongitudeDirection="PositiveEast",
             LongitudeDomain=180, CenterLatitude=40.0, CenterLongitude=-100.0)
    p = projection_from_mapping(m)
    x, y = p.to_map(30.0, -110.0)
    assert (x, y) == (pytest.approx(-0.150383733, abs=5e-10),
                      pytest.approx(-0.165191103, abs=5e-10))
    # Latitude range clamped to the visible side, then edge and limb walks.
    np.testing.assert_allclose(p.xy_range(-70, 70, -180, 180), [-1, 1, -1, 1], atol=1e-12)


LAEA = dict(ProjectionName="LambertAzimuthalEqualArea", LatitudeType="Planetographic",
            LongitudeDirection="PositiveEast", LongitudeDomain=180, PixelResolution=0.001)


@pytest.mark.parametrize("radii, clat, clon, domain, rng, expect", [
    ((1.0, 1.0), 0.0, 0.0, 180, (20, 80, -180, 180),
     [-1.6223191, 1.6223191, 0.3472964, 1.9696155]),
    ((1.0, 1.0), 0.0, 0.0, 180, (-90, 90, -179.99999, 179.99999),
     [-1.9999981, 1.9999981, -1.9999998, 1.9999998]),
    ((3.0, 3.0), 40.0, -100.0, 360, (-90, 90, -110, 70),
     [-0.5693461, 5.9864862, -5.7660188, 5.4590915]),
    ((6378206.4, 6356583.7935914), 40.0, -100.0, 180, (-50, 90, -190, -10),
     [-9590683.8360315, 9590683.8360315, -8983861.4797311, 5394277.8222559]),
    ((6378388.0, 6356911.9461994), 90.0, -100.0, 180, (-89.99999, 0, -55, -10),
     [6371227.7113583, 12742455.4227165, -9010276.6383701, 0.0]),
])
def test_laea_isis_truth_xy_range(radii, clat, clon, domain, rng, expect):
    """ISIS's boundary search (xyRangeOblique) and polar range logic, to 7 decimals."""
    p = projection_from_mapping(dict(LAEA, EquatorialRadius=radii[0], PolarRadius=radii[1],
                                     CenterLatitude=clat, CenterLongitude=clon,
                                     LongitudeDomain=domain))
    np.testing.assert_allclose(p.xy_range(*rng), expect, atol=1e-7 * max(1.0, radii[0] / 1e3))


def test_laea_isis_truth_points():
    p = projection_from_mapping(dict(LAEA, EquatorialRadius=6378206.4,
                                     PolarRadius=6356583.7935914, CenterLatitude=40.0,
                                     CenterLongitude=-100.0))
    x, y = p.to_map(30.0, -110.0)
    assert (x, y) == (pytest.approx(-965932.1106040, abs=1e-6),
                      pytest.approx(-1056814.9254147, abs=1e-6))
    sphere = projection_from_mapping(dict(LAEA, EquatorialRadius=1.0, PolarRadius=1.0,
                                          CenterLatitude=0.0, CenterLongitude=0.0))
    lat, lon = sphere.to_latlon(0.03941, 1.28702)
    assert (lat, lon) == (pytest.approx(79.9997992, abs=1e-7), pytest.approx(10.0005406, abs=1e-7))
    assert np.isnan(sphere.to_map(0.0, 180.0)[0])  # the antipode
    with pytest.raises(ProjectionError, match="antipode"):
        sphere.xy_range(-10, 10, 170, 190)


# --------------------------------------------------------------------------------------
# Real ISIS labels
# --------------------------------------------------------------------------------------

LABELS = ["galileo/5165r.map.cub", "formats/isis3_unit_test.cub", "formats/dawnEqui1.cub",
          "formats/E0201461.tiny.cub", "isis_tests/defaultImage/projDefaultCube.pvl",
          "isis_tests/LineScannerImage/projDefaultLineScanner.pvl"]


@pytest.mark.parametrize("name", LABELS)
def test_label_scale_from_true_scale_radius(data_dir, name):
    m = load_mapping(need(data_dir / name))
    p = projection_from_mapping(m)
    assert p.scale(m["PixelResolution"]) == pytest.approx(m["Scale"], rel=1e-12)
    if "CenterLatitudeRadius" in m:
        assert p.center_latitude_radius == pytest.approx(m["CenterLatitudeRadius"], rel=1e-13)


@pytest.mark.parametrize("name", ["formats/dawnEqui1.cub",
                                  "isis_tests/defaultImage/projDefaultCube.pvl",
                                  "isis_tests/LineScannerImage/projDefaultLineScanner.pvl"])
def test_label_corner_is_the_snapped_xy_range(data_dir, name):
    """cam2map's UpperLeftCorner = xy_range of the label's lat/lon range snapped to res."""
    m = load_mapping(need(data_dir / name))
    p = projection_from_mapping(m)
    res = m["PixelResolution"]
    min_x, _max_x, _min_y, max_y = p.xy_range(m["MinimumLatitude"], m["MaximumLatitude"],
                                               m["MinimumLongitude"], m["MaximumLongitude"])
    assert math.floor(min_x / res) * res == pytest.approx(m["UpperLeftCornerX"], abs=1e-7)
    assert math.ceil(max_y / res) * res == pytest.approx(m["UpperLeftCornerY"], abs=1e-7)


def test_galileo_sinusoidal_corner(data_dir):
    m = load_mapping(need(data_dir / "galileo/5165r.map.cub"))
    p = projection_from_mapping(m)
    res = m["PixelResolution"]
    _x, y = p.to_map(m["MaximumLatitude"], m["CenterLongitude"])
    assert math.ceil(y / res) * res == pytest.approx(m["UpperLeftCornerY"], abs=1e-7)
    # The upper-left pixel centre lies inside the label's ground range.
    lat, lon = p.to_latlon(m["UpperLeftCornerX"] + res / 2, m["UpperLeftCornerY"] - res / 2)
    assert m["MinimumLatitude"] <= lat <= m["MaximumLatitude"]
    assert m["MinimumLongitude"] <= lon <= m["MaximumLongitude"]
    # Sinusoidal on the equatorial sphere: y = a * lat.
    assert y == pytest.approx(1564130.0 * math.radians(m["MaximumLatitude"]), rel=1e-15)


@pytest.mark.parametrize("name", ["galileo/5165r.map.cub", "formats/isis3_unit_test.cub",
                                  "formats/dawnEqui1.cub", "formats/E0201461.tiny.cub"])
def test_against_gdal_georeferencing(data_dir, name):
    import rasterio

    path = need(data_dir / name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with rasterio.open(path) as ds:
            transform, width, height = ds.transform, ds.width, ds.height
            gdal_crs = CRS.from_wkt(ds.crs.to_wkt())
    m = load_mapping(path)
    p = projection_from_mapping(m)
    res = m["PixelResolution"]
    assert tuple(transform)[:6] == pytest.approx(
        (res, 0.0, m["UpperLeftCornerX"], 0.0, -res, m["UpperLeftCornerY"]), rel=1e-12)
    s, line = np.meshgrid(np.linspace(0.5, width - 0.5, 7), np.linspace(0.5, height - 0.5, 5))
    s, line = s.ravel(), line.ravel()
    x = transform.c + transform.a * s + transform.b * line
    y = transform.f + transform.d * s + transform.e * line
    lat, lon = p.to_latlon(x, y)
    glon, glat = Transformer.from_crs(gdal_crs, gdal_crs.geodetic_crs,
                                      always_xy=True).transform(x, y)
    assert np.max(np.abs(lat - glat)) < 1e-9
    assert np.max(_lon_diff(lon, glon)) < 1e-9
    # Our CRS is the one GDAL reads: same projected x/y for the same ground points.
    ours = p.crs
    ox, oy = Transformer.from_crs(ours.geodetic_crs, ours, always_xy=True).transform(glon, glat)
    assert np.max(np.hypot(ox - x, oy - y)) < 1e-6
    a = ours.ellipsoid.semi_major_metre
    assert a == pytest.approx(gdal_crs.ellipsoid.semi_major_metre, rel=1e-13)


# --------------------------------------------------------------------------------------
# Round trips, conventions, CRS
# --------------------------------------------------------------------------------------

def _isis_round_trips(case, conv) -> bool:
    """False for the one combination whose ISIS forward is not the inverse's inverse:
    ISIS's ocentric LAEA converts radians as degrees (test_laea_quirk checks it)."""
    return not (case[0] == "LambertAzimuthalEqualArea" and conv[0] == "Planetocentric")


@pytest.mark.parametrize("case, conv", [
    pytest.param(case, conv, id=f"{case[0]}-{i}-{conv[0][6:9]}-{conv[1][8:]}-{conv[2]}")
    for i, case in enumerate(CASES) for conv in CONVENTIONS if _isis_round_trips(case, conv)])
def test_round_trip_all_conventions(case, conv):
    name, kw, _lat, _dlon = case
    p = projection_from_mapping(_mapping(name, *conv, **kw))
    lat_c, lon_e = _case_points(case)
    lat, lon = _user(p, lat_c, lon_e)
    x, y = p.to_map(lat, lon)
    assert np.isfinite(x).all() and np.isfinite(y).all()
    lat2, lon2 = p.to_latlon(x, y)
    tol = 1e-9
    if name == "TransverseMercator":
        tol = 2e-8  # Snyder's series (ISIS's formulas), 2 degrees off the meridian
    assert np.max(np.abs(lat2 - lat)) < tol
    assert np.max(_lon_diff(lon2, lon)) < tol


def test_laea_quirk_ocentric_forward_reproduces_isis():
    """ISIS's LAEA SetGround passes radians to ToPlanetographic (degrees): reproduced."""
    oc = projection_from_mapping(_mapping("LambertAzimuthalEqualArea", CenterLongitude=30.0,
                                          CenterLatitude=20.0))
    clat_g = float(to_planetographic(20.0, *MARS_RADII))
    og = projection_from_mapping(_mapping("LambertAzimuthalEqualArea", "Planetographic",
                                          CenterLongitude=30.0, CenterLatitude=clat_g))
    lat = np.array([-10.0, 15.0, 40.0])
    lon = np.array([10.0, 40.0, 70.0])
    equivalent = np.degrees(to_planetographic(np.radians(lat), *MARS_RADII))
    np.testing.assert_allclose(oc.to_map(lat, lon), og.to_map(equivalent, lon), atol=1e-6)
    # The inverse is ISIS's correct one.
    x, y = og.to_map(to_planetographic(lat, *MARS_RADII), lon)
    np.testing.assert_allclose(oc.to_latlon(x, y)[0], lat, atol=1e-9)


MARS_RADII = (MARS["EquatorialRadius"], MARS["PolarRadius"])


@settings(max_examples=60, deadline=None)
@given(case=st.sampled_from(CASES), conv=st.sampled_from(CONVENTIONS),
       u=st.floats(0.0, 1.0), v=st.floats(0.0, 1.0))
def test_round_trip_hypothesis(case, conv, u, v):
    name, kw, (la0, la1), (dl0, dl1) = case
    if not _isis_round_trips(case, conv):
        return
    p = projection_from_mapping(_mapping(name, *conv, **kw))
    lat, lon = _user(p, la0 + u * (la1 - la0), 30.0 + dl0 + v * (dl1 - dl0))
    x, y = p.to_map(lat, lon)
    lat2, lon2 = p.to_latlon(x, y)
    tol = 2e-8 if name == "TransverseMercator" else 1e-9
    assert abs(lat2 - lat) < tol
    assert _lon_diff(lon2, lon) < tol


@pytest.mark.parametrize("case", CASES, ids=[f"{c[0]}-{i}" for i, c in enumerate(CASES)])
def test_crs_reproduces_the_projection(case):
    """PROJ with our CRS gives ISIS's x/y (planetographic lat where ISIS uses it)."""
    name, kw, _lat, _dlon = case
    p = projection_from_mapping(_mapping(name, "Planetographic", **kw))
    lat, lon = _case_points(case, n=50)
    x, y = p.to_map(lat, lon)
    crs = p.crs
    px, py = Transformer.from_crs(crs.geodetic_crs, crs, always_xy=True).transform(lon, lat)
    # PROJ's +approx tmerc is a different truncation of the series than Snyder's (ISIS).
    tol = 1e-2 if name == "TransverseMercator" else 1e-6
    assert np.max(np.hypot(px - x, py - y)) < tol
    ell = crs.ellipsoid
    spherical = name in ("Sinusoidal", "SimpleCylindrical", "Orthographic", "PointPerspective",
                         "ObliqueCylindrical")
    if spherical:
        assert ell.semi_major_metre == ell.semi_minor_metre == MARS["EquatorialRadius"]
    elif name == "Equirectangular":
        assert ell.semi_major_metre == pytest.approx(p.true_scale_radius, rel=1e-15)
    else:
        assert ell.semi_major_metre == MARS["EquatorialRadius"]
        assert ell.semi_minor_metre == pytest.approx(MARS["PolarRadius"], rel=1e-12)


@pytest.mark.parametrize("case", CASES, ids=[f"{c[0]}-{i}" for i, c in enumerate(CASES)])
def test_geometric_crs_reproduces_planetocentric_maps(case):
    """With planetocentric labels, geometric_crs + planetographic lat gives ISIS's x/y."""
    name, kw, _lat, _dlon = case
    p = projection_from_mapping(_mapping(name, **kw))
    lat, lon = _case_points(case, n=50)
    x, y = p.to_map(lat, lon)
    crs = p.geometric_crs
    # ObliqueCylindrical uses the latitude as given (no planetographic conversion).
    lat_g = lat if name == "ObliqueCylindrical" else to_planetographic(lat, *MARS_RADII)
    if name == "LambertAzimuthalEqualArea":
        lat_g = np.degrees(to_planetographic(np.radians(lat), *MARS_RADII))  # ISIS quirk
    if name in ("Sinusoidal", "SimpleCylindrical", "Equirectangular"):
        lat_g = lat  # spherical formulas on the latitude as given
    px, py = Transformer.from_crs(crs.geodetic_crs, crs, always_xy=True).transform(lon, lat_g)
    ok = np.abs(lat_g) < 90.0  # the LAEA quirk can push latitudes past the pole
    assert ok.sum() >= 40
    tol = 1e-2 if name == "TransverseMercator" else 1e-6
    assert np.max(np.hypot(px - x, py - y)[ok]) < tol


def test_crs_follows_gdal_for_planetocentric_labels():
    a, b = MARS_RADII
    merc = projection_from_mapping(_mapping("Mercator", CenterLongitude=0.0, CenterLatitude=10.0))
    assert merc.crs.ellipsoid.semi_minor_metre == merc.crs.ellipsoid.semi_major_metre == a
    assert "+lat_ts=10" in merc.crs.to_proj4()
    assert merc.geometric_crs.ellipsoid.semi_minor_metre == pytest.approx(b, rel=1e-12)
    ps = projection_from_mapping(_mapping("PolarStereographic", CenterLongitude=0.0,
                                          CenterLatitude=-80.0))
    assert ps.crs.ellipsoid.semi_major_metre == b  # GDAL: the polar radius
    assert "+lat_ts=-80" in ps.crs.to_proj4()
    ortho = projection_from_mapping(_mapping("Orthographic", CenterLongitude=0.0,
                                             CenterLatitude=30.0))
    assert "+lat_0=30" in ortho.crs.to_proj4()
    og = float(to_planetographic(30.0, a, b))
    assert ortho.geometric_crs.to_dict()["lat_0"] == pytest.approx(og, abs=1e-12)


def test_crs_iau_codes_and_custom_bodies():
    sinu = projection_from_mapping(_mapping("Sinusoidal", CenterLongitude=0.0))
    assert sinu.crs.geodetic_crs.to_authority() == ("IAU_2015", "49900")
    merc = projection_from_mapping(_mapping("Mercator", "Planetographic", CenterLongitude=0.0,
                                            CenterLatitude=0.0))
    assert merc.crs.datum.name == "Mars (2015)"
    assert sorted(a.direction for a in merc.crs.geodetic_crs.axis_info) == ["east", "north"]
    europa = dict(TargetName="EUROPA", EquatorialRadius=1564130.0, PolarRadius=1560930.0)
    p = projection_from_mapping(_mapping("Sinusoidal", body=europa, CenterLongitude=171.6))
    assert p.crs.datum.name == "D_Europa"
    assert p.crs.ellipsoid.semi_major_metre == 1564130.0


def test_planetographic_conversion_by_hand():
    a, b = MARS_RADII
    lat_c = 45.0
    expect = math.degrees(math.atan((a / b) ** 2 * math.tan(math.radians(lat_c))))
    assert float(to_planetographic(lat_c, a, b)) == pytest.approx(expect, abs=1e-13)
    assert float(to_planetocentric(expect, a, b)) == pytest.approx(lat_c, abs=1e-12)
    assert float(to_planetographic(90.0, a, b)) == 90.0
    assert np.isnan(to_planetographic(91.0, a, b))
    og = projection_from_mapping(_mapping("Sinusoidal", "Planetographic", CenterLongitude=0.0))
    assert og.to_ocentric_east(expect, 10.0)[0] == pytest.approx(lat_c, abs=1e-12)
    # Sinusoidal uses the latitude as given: y = a * lat for either latitude type.
    assert og.to_map(expect, 0.0)[1] == pytest.approx(a * math.radians(expect), rel=1e-15)


def test_positive_west_and_domains():
    east = projection_from_mapping(_mapping("Sinusoidal", CenterLongitude=30.0))
    west = projection_from_mapping(_mapping("Sinusoidal", "Planetocentric", "PositiveWest",
                                            CenterLongitude=330.0))
    xe, ye = east.to_map(10.0, 40.0)
    xw, yw = west.to_map(10.0, 320.0)  # the same point: 40 E = 320 W
    assert xe == pytest.approx(xw, abs=1e-6) and ye == yw
    assert west.to_map(0.0, 320.0)[0] > west.to_map(0.0, 330.0)[0]  # x grows eastward
    lat, lon = west.from_ocentric_east(10.0, 40.0)
    assert (float(lat), float(lon)) == (10.0, 320.0)
    assert west.to_ocentric_east(10.0, 320.0)[1] == pytest.approx(40.0, abs=1e-12)
    e180 = projection_from_mapping(_mapping("PolarStereographic", domain=180,
                                            CenterLongitude=0.0, CenterLatitude=90.0))
    x, y = e180.to_map(70.0, 200.0)
    assert float(e180.to_latlon(x, y)[1]) == pytest.approx(-160.0, abs=1e-9)
    assert float(e180.from_ocentric_east(0.0, 350.0)[1]) == -10.0
    # Cylindrical projections do not wrap (ISIS comments the wrap out).
    x, _y = east.to_map(0.0, 400.0)
    assert float(east.to_latlon(x, 0.0)[1]) == pytest.approx(400.0, abs=1e-9)
    np.testing.assert_array_equal(to_360_domain([-10.0, 0.0, 360.0, 370.0]), [350, 0, 360, 10])
    np.testing.assert_array_equal(to_180_domain([190.0, -190.0, 180.0]), [-170, 170, 180])


def test_equirectangular_radius_at_center_latitude():
    p = projection_from_mapping(_mapping("Equirectangular", CenterLongitude=0.0,
                                         CenterLatitude=40.0))
    a, c = MARS_RADII
    phi = math.radians(40.0)
    r = a * c / math.sqrt((c * math.cos(phi)) ** 2 + (a * math.sin(phi)) ** 2)
    assert p.true_scale_radius == pytest.approx(r, rel=1e-15)
    x, y = p.to_map(10.0, 1.0)
    assert x == pytest.approx(r * math.cos(phi) * math.radians(1.0), rel=1e-14)
    assert y == pytest.approx(r * math.radians(10.0), rel=1e-14)


def test_invalid_points_are_nan():
    ortho = projection_from_mapping(_mapping("Orthographic", CenterLongitude=0.0,
                                             CenterLatitude=0.0))
    assert np.isnan(ortho.to_map(0.0, 120.0)[0])
    assert np.isnan(ortho.to_latlon(MARS["EquatorialRadius"] * 1.01, 0.0)[0])
    sinu = projection_from_mapping(_mapping("Sinusoidal", CenterLongitude=0.0))
    assert np.isnan(sinu.to_latlon(0.0, MARS["EquatorialRadius"] * 2.0)[0])
    persp = projection_from_mapping(_mapping("PointPerspective", CenterLongitude=0.0,
                                             CenterLatitude=0.0, Distance=1000.0))
    assert np.isnan(persp.to_map(0.0, 80.0)[0])


@pytest.mark.parametrize("name", ["Orthographic", "LambertAzimuthalEqualArea", "Mercator",
                                  "Equirectangular", "SimpleCylindrical", "PointPerspective"])
def test_xy_range_covers_the_range(name):
    case = next(c for c in CASES if c[0] == name)
    p = projection_from_mapping(_mapping(name, **case[1]))
    lat_lo, lat_hi, lon_lo, lon_hi = 5.0, 25.0, 20.0, 45.0
    min_x, max_x, min_y, max_y = p.xy_range(lat_lo, lat_hi, lon_lo, lon_hi)
    lat, lon = np.meshgrid(np.linspace(lat_lo, lat_hi, 21), np.linspace(lon_lo, lon_hi, 21))
    x, y = p.to_map(lat, lon)
    slack = 1e-6 * MARS["EquatorialRadius"]
    assert np.nanmin(x) >= min_x - slack and np.nanmax(x) <= max_x + slack
    assert np.nanmin(y) >= min_y - slack and np.nanmax(y) <= max_y + slack


def test_errors_and_defaults():
    with pytest.raises(ProjectionError, match="'Bonne' is not a projection ISIS knows.*Sinusoidal"):
        projection_from_mapping(_mapping("Bonne", CenterLongitude=0.0))
    with pytest.raises(ProjectionError, match="Planar is one of ISIS's ring-plane"):
        projection_from_mapping(_mapping("planar", CenterRingLongitude=0.0))
    with pytest.raises(MapFileError, match="CenterLongitude"):
        projection_from_mapping(_mapping("Sinusoidal"))
    with pytest.raises(MapFileError, match="PolarRadius"):
        projection_from_mapping(dict(ProjectionName="Sinusoidal", EquatorialRadius=1.0,
                                     LatitudeType="Planetocentric", CenterLongitude=0.0,
                                     LongitudeDirection="PositiveEast", LongitudeDomain=360))
    with pytest.raises(MapFileError, match="CenterLatitude"):
        projection_from_mapping(_mapping("PolarStereographic", CenterLongitude=0.0,
                                         CenterLatitude=0.0))
    rng = dict(MinimumLatitude=-30.0, MaximumLatitude=-10.0, MinimumLongitude=100.0,
               MaximumLongitude=120.0)
    ps = projection_from_mapping(_mapping("PolarStereographic", **rng), allow_defaults=True)
    assert ps.mapping["CenterLatitude"] == -90.0 and ps.mapping["CenterLongitude"] == 110.0
    tm = projection_from_mapping(_mapping("TransverseMercator", **rng), allow_defaults=True)
    assert tm.mapping["ScaleFactor"] == 1.0 and tm.mapping["CenterLatitude"] == -20.0
    sinu = projection_from_mapping(_mapping("sinusoidal", CenterLongitude=0.0))
    assert sinu.name == "Sinusoidal"
    moved = sinu.with_values(CenterLongitude=90.0)
    assert moved.mapping["CenterLongitude"] == 90.0 and sinu.mapping["CenterLongitude"] == 0.0
    with pytest.raises(AttributeError):
        sinu._a = 1.0  # immutable
    with pytest.raises(ProjectionError, match="ordered"):
        sinu.xy_range(10.0, 5.0, 0.0, 1.0)
    assert len(SUPPORTED_PROJECTIONS) == 15
    # The list of names mapfile reads is the registry's classes, in order.
    assert tuple(registry._CLASSES) == SUPPORTED_PROJECTIONS
    with pytest.raises(ProjectionError, match="projection_from_mapping"):
        sinu.with_values(ProjectionName="Equirectangular")


def test_rotation_keyword():
    p = projection_from_mapping(_mapping("SimpleCylindrical", CenterLongitude=0.0))
    r = p.with_values(Rotation=30.0)
    x, y = p.to_map(10.0, 20.0)
    xr, yr = r.to_map(10.0, 20.0)
    rot = math.radians(30.0)
    assert xr == pytest.approx(x * math.cos(rot) + y * math.sin(rot), rel=1e-14)
    assert yr == pytest.approx(y * math.cos(rot) - x * math.sin(rot), rel=1e-14)
    lat, lon = r.to_latlon(xr, yr)
    assert (lat, lon) == (pytest.approx(10.0, abs=1e-12), pytest.approx(20.0, abs=1e-12))


def test_vectorised_shapes():
    p = projection_from_mapping(_mapping("Mercator", CenterLongitude=0.0, CenterLatitude=0.0))
    lat = np.linspace(-60, 60, 12).reshape(3, 4)
    x, y = p.to_map(lat, 5.0)
    assert x.shape == y.shape == (3, 4)
    lat2, lon2 = p.to_latlon(x, y)
    np.testing.assert_allclose(lat2, lat, atol=1e-10)
    np.testing.assert_allclose(lon2, 5.0, atol=1e-10)
