"""LunarAzimuthalEqualArea and UpturnedEllipsoidTransverseAzimuthal against ISIS's own
numbers, ISIS's formulas as written, properties derived independently, and PROJ."""

from __future__ import annotations

import math

import numpy as np
import pytest
from projection_checks import (
    CONVENTIONS,
    ITOKAWA,
    MARS,
    MOON,
        make,
    range_gaps,
    round_trip,
)
from pyproj import CRS, Transformer

from csm2map_core.errors import MapFileError
from csm2map_core.projection.registry import (
    check_isis_keywords,
    projection_class,
    to_planetocentric,
    to_planetographic,
)

LAEA = "LunarAzimuthalEqualArea"
UETA = "UpturnedEllipsoidTransverseAzimuthal"
UNIT = dict(EquatorialRadius=1.0, PolarRadius=1.0)


# ------------------------------------------------------------- LunarAzimuthalEqualArea

def _lunar_as_isis_writes_it(lat_g, lon, a, libration):
    """LunarAzimuthalEqualArea::SetGround's expressions, transcribed (planetographic lat);
    and ISIS's asin argument (the direction's east part)."""
    phi, lam = np.radians(lat_g), np.radians(lon)
    e = np.arccos(np.cos(phi) * np.cos(lam))
    test = np.clip(np.sin(lam) * np.cos(phi) / np.sin(e), -1.0, 1.0)
    d = np.pi / 2 - np.arcsin(test)
    d = np.where(phi < 0.0, -d, d)
    rp = a * np.sin(e / ((np.pi / 2 + math.radians(libration)) / (np.pi / 2)))
    return rp * np.cos(d), rp * np.sin(d), test


def test_lunar_isis_truth():
    """LunarAzimuthalEqualArea.truth: its XYRange, and its 45-degree round trips."""
    p = make(LAEA, dict(EquatorialRadius=6378206.4, PolarRadius=42.0), "Planetographic",
             domain=180, MaximumLibration=1.0)
    np.testing.assert_allclose(p.xy_range(-30, -15, -30, -15),
                               [-3050406.2705, -1415698.4769, -3160283.3444, -1633473.9958],
                               atol=5e-5)
    sphere = make(LAEA, dict(EquatorialRadius=6378206.4, PolarRadius=6378206.4),
                  "Planetographic", domain=180, MaximumLibration=1.0)
    lat, lon = np.meshgrid(np.arange(-90.0, 91.0, 45.0), np.arange(-90.0, 91.0, 45.0))
    lat2, lon2 = sphere.to_latlon(*sphere.to_map(lat, lon))
    np.testing.assert_allclose(lat2, lat, atol=1e-9)
    inner = np.abs(lat) < 90.0   # the longitude of a pole is 0, as ISIS sets it
    np.testing.assert_allclose(lon2[inner], lon[inner], atol=1e-9)
    assert np.all(lon2[~inner] == 0.0)


def test_lunar_is_isis_formula():
    """Ours (unit vectors) equals ISIS's acos/asin expressions where those are precise:
    not near the centre (acos of nearly 1) nor near the equator (asin of nearly +-1,
    off by 1.4e-7 m there)."""
    rng = np.random.default_rng(11)
    lat, lon = rng.uniform(-85, 85, 4000), rng.uniform(-95, 95, 4000)
    p = make(LAEA, MOON, MaximumLibration=8.5)
    ix, iy, test = _lunar_as_isis_writes_it(lat, lon, MOON["EquatorialRadius"], 8.5)
    z = np.degrees(np.arccos(np.cos(np.radians(lat)) * np.cos(np.radians(lon))))
    ok = (z > 5.0) & (z < 95.0) & (np.abs(test) < 0.95)
    assert ok.sum() > 2000
    x, y = p.to_map(lat[ok], lon[ok])
    assert np.max(np.hypot(x - ix[ok], y - iy[ok])) < 1e-8


def test_lunar_geometry():
    """Independent properties: the disc's rim at 90 + L degrees, the equator, the centre,
    and with no libration PROJ's equatorial orthographic."""
    a = MOON["EquatorialRadius"]
    p = make(LAEA, MOON, MaximumLibration=10.0)
    pfac = 100.0 / 90.0
    lon = np.linspace(-100.0, 100.0, 41)
    x, y = p.to_map(np.zeros_like(lon), lon)
    np.testing.assert_allclose(x, a * np.sin(np.radians(lon) / pfac), rtol=0, atol=1e-8)
    np.testing.assert_allclose(y, 0.0, atol=1e-9)
    x, y = p.to_map(np.array([0.0, 80.0, -80.0]), np.array([-100.0, 180.0, 180.0]))
    np.testing.assert_allclose(np.hypot(x, y), a, rtol=1e-15)   # z = 90 + L: the rim
    assert p.to_map(0.0, 0.0) == (0.0, 0.0)
    assert np.isnan(p.to_latlon(a * 1.000001, 0.0)[0])
    ortho = make(LAEA, MOON, "Planetographic", MaximumLibration=0.0)
    proj = Transformer.from_crs(CRS.from_proj4(f"+proj=longlat +R={a}"),
                                CRS.from_proj4(f"+proj=ortho +lat_0=0 +lon_0=0 +R={a}"),
                                always_xy=True)
    rng = np.random.default_rng(12)
    lat, lon = rng.uniform(-89, 89, 2000), rng.uniform(-89, 89, 2000)
    x, y = ortho.to_map(lat, lon)
    px, py = proj.transform(lon, lat)
    assert np.max(np.hypot(px - x, py - y)) < 1e-6


@pytest.mark.parametrize("conv", CONVENTIONS, ids=lambda c: f"{c[0][6:9]}-{c[1][8:]}-{c[2]}")
def test_lunar_round_trip(conv):
    """x/y -> lat/lon -> x/y over the whole disc (z <= 90 + L); back on the body, out to
    90 + L / 2 degrees from the centre. Towards the rim the radius a sin(z / P) stops
    growing and x/y hold ever less of z: 2e-7 m 0.1 degree from it on the Moon, a
    property of the projection, not of the inverse."""
    libration = 10.0
    rng = np.random.default_rng(13)
    lat, lon = rng.uniform(-90, 90, 6000), rng.uniform(-180, 180, 6000)
    for body in (MOON, MARS):
        p = make(LAEA, body, *conv, MaximumLibration=libration)
        a, b = body["EquatorialRadius"], body["PolarRadius"]
        lat_g = to_planetographic(lat, a, b) if conv[0] == "Planetocentric" else lat
        z = np.degrees(np.arccos(np.cos(np.radians(lat_g)) * np.cos(np.radians(lon))))
        user_lon = -lon if conv[1] == "PositiveWest" else lon
        disc = z <= 90.0 + libration
        ground, mapped, tol = round_trip(p, lat[disc], user_lon[disc])
        assert np.all(mapped <= tol)
        if body is MOON:
            assert np.max(ground[z[disc] <= 90.0 + libration / 2]) < 1e-8


def test_lunar_positive_west_inverse_is_west():
    """ISIS's SetCoordinate never negates the longitude for PositiveWest (its SetGround
    does): a PositiveWest product from ISIS is mirrored about the centre meridian. Ours
    inverts its forward."""
    west = make(LAEA, MOON, "Planetocentric", "PositiveWest", 180, MaximumLibration=5.0)
    x, y = west.to_map(10.0, 30.0)       # 30 degrees west
    assert float(x) < 0.0
    lat, lon = west.to_latlon(x, y)
    assert (float(lat), float(lon)) == (pytest.approx(10.0, abs=1e-12),
                                        pytest.approx(30.0, abs=1e-12))
    assert float(west.to_ocentric_east(lat, lon)[1]) == pytest.approx(-30.0, abs=1e-12)


@pytest.mark.parametrize("box", [(-30, -15, -30, -15), (-60, 60, -80, 80), (10, 80, 20, 90),
                                 (-85, -40, -89, -10), (-10, 10, -5, 5)])
def test_lunar_xy_range_is_the_dense_extent(box):
    """On the near side (z <= 90) ISIS's corners, equator and meridian 0 are the
    extremes."""
    p = make(LAEA, MOON, MaximumLibration=10.0)
    gaps = range_gaps(p, *box)
    assert np.all(gaps >= -1e-9) and np.all(gaps < 1e-6)


def test_lunar_xy_range_misses_what_isis_misses():
    """In the libration zone (90 < z <= 90 + L) the map turns back towards the rim, and
    an x extreme can lie inside an edge, which ISIS's checks do not reach: reproduced
    (0.42 % of this range's span), so that CAMERA and MAP ranges give cam2map's grids."""
    p = make(LAEA, MOON, MaximumLibration=10.0)
    box = (78.58557228, 87.680627, -45.5501665, 98.50967801)
    assert range_gaps(p, *box).min() == pytest.approx(-0.0042, abs=0.0002)


def test_lunar_keywords_and_crs():
    cls = projection_class(LAEA)
    assert cls.keywords_without_default() == ("MaximumLibration",)
    assert cls.isis_defaults({"MinimumLongitude": 0.0, "MaximumLongitude": 10.0}) == {}
    with pytest.raises(MapFileError, match="MaximumLibration"):
        make(LAEA, MOON)
    with pytest.raises(MapFileError, match="MaximumLibration is missing.*no default"):
        check_isis_keywords({"ProjectionName": LAEA}, "moon.map")
    with pytest.raises(MapFileError, match="MaximumLibration = 95"):
        make(LAEA, MOON, MaximumLibration=95.0)
    p = make(LAEA, MOON, MaximumLibration=10.0)
    assert p.crs.is_engineering and "MaximumLibration" in p.crs.remarks
    assert "CenterLongitude" not in p.mapping


# ------------------------------------------------- UpturnedEllipsoidTransverseAzimuthal

# UpturnedEllipsoidTransverseAzimuthal.truth, unit sphere, Planetographic, PositiveWest,
# domain 180, CenterLongitude 0: x/y at longitudes 0, 72 and 144 degrees west (x is odd
# in the longitude, y even); None: ISIS's inverse fails there.
_UETA_TRUTH = {
    90.0: [(0.0, 2.0), (0.0, 2.0), (0.0, 2.0)],
    72.0: [(0.0, 1.45309), (-0.53655, 1.73631), (-0.48436, 2.53615)],
    54.0: [(0.0, 1.01905), (-0.94617, 1.36932), (-1.31748, 3.08507)],
    36.0: [(0.0, 0.64984), (-1.23107, 0.94046), (-2.75276, 3.40260)],
    18.0: [(0.0, 0.31677), (-1.39812, 0.47765), (-4.84881, 2.68036)],
    0.0: [(0.0, 0.0), (-1.45309, 0.0), (-6.15537, 0.0)],
}
_UETA_FAILS = {(18.0, 144.0), (-18.0, 144.0)}


def test_upturned_isis_truth_sphere():
    p = make(UETA, UNIT, "Planetographic", "PositiveWest", 180, CenterLongitude=0.0)
    for lat, row in _UETA_TRUTH.items():
        for sign_lat in (1.0, -1.0):
            for lon, (tx, ty) in zip((0.0, 72.0, 144.0), row, strict=True):
                for west, sx in ((lon, 1.0), (lon - 360.0, 1.0), (-lon, -1.0),
                                 (360.0 - lon, -1.0)):
                    x, y = p.to_map(sign_lat * lat, west)
                    assert float(x) == pytest.approx(sx * tx, abs=5.1e-6)
                    assert float(y) == pytest.approx(sign_lat * ty, abs=5.1e-6)
                    lat2, lon2 = p.to_latlon(x, y)
                    if (sign_lat * lat, lon) in _UETA_FAILS:
                        assert np.isnan(lat2)   # ISIS's Newton iteration fails here too
                    else:
                        assert float(lat2) == pytest.approx(sign_lat * lat, abs=1e-9)
                        if abs(lat) < 90.0:
                            d = (float(lon2) - west + 180.0) % 360.0 - 180.0
                            assert abs(d) < 1e-9
    x, y = p.to_map(-20.0, 100.0)
    assert (float(x), float(y)) == (pytest.approx(-2.21174, abs=5e-6),
                                    pytest.approx(-0.81742, abs=5e-6))
    assert p.to_map(0.0, 0.0) == (0.0, 0.0)
    assert p.to_latlon(0.0, 0.0) == (0.0, 0.0)
    np.testing.assert_allclose(p.xy_range(20, 80, -90, 90),
                               [-1.8793852, 1.8793852, 0.3526540, 1.9696155], atol=5e-8)
    np.testing.assert_allclose(p.xy_range(-90, 90, -80, -30),
                               [0.0, 1.6781993, -2.0, 2.0], atol=5e-8)
    np.testing.assert_allclose(p.xy_range(-90, 90, -90, 90), [-2, 2, -2, 2], atol=5e-8)


def test_upturned_isis_truth_ellipsoid():
    """a = 3, b = 1, Planetocentric: ISIS's forward, XYRange, and its inverse's wrong
    latitude conversion (ographic -> ocentric applied to the ocentric result)."""
    p = make(UETA, dict(EquatorialRadius=3.0, PolarRadius=1.0), CenterLongitude=180.0)
    x, y = p.to_map(-20.0, 100.0)
    assert (float(x), float(y)) == (pytest.approx(-0.6743679, abs=5e-8),
                                    pytest.approx(-0.2492363, abs=5e-8))
    np.testing.assert_allclose(p.xy_range(-90, 90, 100, 110),
                               [-0.7179923, 0.0, -0.7336148, 0.7336148], atol=5e-8)
    np.testing.assert_allclose(p.to_map(90.0, 180.0), [0.0, 0.7336148], atol=5e-8)
    np.testing.assert_allclose(p.to_map(0.0, 100.0), [-0.7179923, 0.0], atol=5e-8)
    lat, lon = p.to_latlon(-4.2339303, 4.0257775)
    assert float(lon) == pytest.approx(1.2950601, abs=5e-8)
    # ISIS printed 0.1368093: our latitude after ISIS's extra conversion
    assert float(to_planetocentric(lat, 3.0, 1.0)) == pytest.approx(0.1368093, abs=5e-8)
    assert p.to_map(lat, lon) == (pytest.approx(-4.2339303, abs=1e-12),
                                  pytest.approx(4.0257775, abs=1e-12))


def test_upturned_isis_constructor_errors():
    """ISIS's range check against the centre, and its default centre 0."""
    rng = dict(MinimumLatitude=-90.0, MaximumLatitude=90.0)
    with pytest.raises(MapFileError, match="MinimumLongitude = 0.0 is more than 90"):
        make(UETA, MARS, CenterLongitude=180.0, MinimumLongitude=0.0,
             MaximumLongitude=200.0, **rng)
    with pytest.raises(MapFileError, match="MaximumLongitude = 360.0 is more than 90"):
        make(UETA, MARS, CenterLongitude=180.0, MinimumLongitude=100.0,
             MaximumLongitude=360.0, **rng)
    cls = projection_class(UETA)
    assert cls.isis_defaults({"MinimumLongitude": 100.0, "MaximumLongitude": 120.0}) == {
        "CenterLongitude": 0.0}
    assert cls.keywords_without_default() == ()


def _upturned_as_isis_writes_it(p, phi_c, lam):
    """UpturnedEllipsoidTransverseAzimuthal::SetGround's two branches, transcribed
    (planetocentric latitude and longitude from the centre, radians)."""
    t, t1, k = p._t, p._t1, p._k
    cosz = np.cos(phi_c) * np.cos(lam)
    sinz = np.sqrt(1 - cosz * cosz)
    near = cosz > 0.5
    phi = np.where(near, np.pi / 2 - np.arctan2(sinz, t * cosz), np.arctan2(t * cosz, sinz))
    sp = np.sin(phi)
    ex = np.exp(t1 * np.arctan(t1 * sp))
    over_tan = k * sp / ((1 + sp) * t * ex)
    over_sin = k * np.cos(phi) / ((1 + sp) * sinz * ex)
    x = np.where(near, over_tan * np.tan(lam), over_sin * np.cos(phi_c) * np.sin(lam))
    y = np.where(near, over_tan * np.sin(phi_c) / cosz, over_sin * np.sin(phi_c))
    return x, y


@pytest.mark.parametrize("body", [ITOKAWA, MARS, MOON], ids=lambda b: b["TargetName"])
def test_upturned_is_isis_formula_and_undistorted_at_the_centre(body):
    p = make(UETA, body, CenterLongitude=40.0)
    rng = np.random.default_rng(14)
    lat, dlon = rng.uniform(-89, 89, 4000), rng.uniform(-170, 170, 4000)
    z = np.degrees(np.arccos(np.cos(np.radians(lat)) * np.cos(np.radians(dlon))))
    ok = (z > 3.0) & (z < 175.0)
    x, y = p.to_map(lat[ok], 40.0 + dlon[ok])
    ix, iy = _upturned_as_isis_writes_it(p, np.radians(lat[ok]), np.radians(dlon[ok]))
    size = np.maximum(np.abs(ix), np.abs(iy))
    assert np.max(np.hypot(x - ix, y - iy) / size) < 1e-13
    # k makes the scale 1 at the centre along both the equator and the meridian (on the
    # surface: there an ocentric degree is a degree of arc of radius a)
    a, d = body["EquatorialRadius"], 1e-7
    x, _ = p.to_map(0.0, 40.0 + math.degrees(d))
    _, y = p.to_map(math.degrees(d), 40.0)
    assert float(x) / (a * d) == pytest.approx(1.0, abs=1e-9)
    assert float(y) / (a * d) == pytest.approx(1.0, abs=1e-9)


def test_upturned_sphere_is_projs_stereographic():
    a = MOON["EquatorialRadius"]
    p = make(UETA, MOON, "Planetographic", CenterLongitude=20.0)
    crs = p.crs
    assert crs.to_dict()["proj"] == "stere" and crs.to_dict()["lat_0"] == 0
    rng = np.random.default_rng(15)
    lat, lon = rng.uniform(-89, 89, 4000), 20.0 + rng.uniform(-179, 179, 4000)
    z = np.arccos(np.cos(np.radians(lat)) * np.cos(np.radians(lon - 20.0)))
    ok = z < np.pi - 0.0016    # ISIS clamps within 0.0016 rad of the antipode
    x, y = p.to_map(lat[ok], lon[ok])
    px, py = Transformer.from_crs(crs.geodetic_crs, crs, always_xy=True).transform(lon[ok],
                                                                                    lat[ok])
    assert np.max(np.hypot(px - x, py - y)) < 1e-6
    assert crs.ellipsoid.semi_major_metre == crs.ellipsoid.semi_minor_metre == a
    ell = make(UETA, MARS, CenterLongitude=20.0).crs
    assert ell.is_engineering and "Fleis" in ell.remarks


@pytest.mark.parametrize("conv", CONVENTIONS, ids=lambda c: f"{c[0][6:9]}-{c[1][8:]}-{c[2]}")
def test_upturned_round_trip(conv):
    """Round trips over the range ISIS allows (90 degrees either side of the centre)."""
    rng = np.random.default_rng(16)
    lat = np.concatenate([rng.uniform(-90, 90, 4000), [90.0, -90.0, 0.0]])
    dlon = np.concatenate([rng.uniform(-90, 90, 4000), [0.0, 0.0, 90.0]])
    for body in (ITOKAWA, MARS, MOON):
        p = make(UETA, body, *conv, CenterLongitude=200.0)
        # 200 degrees west is 160 east: west longitudes count the other way
        lon = 200.0 + dlon if conv[1] == "PositiveEast" else 200.0 - dlon
        ground, mapped, tol = round_trip(p, lat, lon)
        assert np.all(mapped <= tol)
        assert np.max(ground) < 1e-8


@pytest.mark.parametrize("body, box", [
    (MOON, (20, 80, -90, 90)), (MOON, (-90, 90, -80, -30)), (MARS, (10, 60, -70, 40)),
    (MARS, (-70, -5, 5, 85)), (ITOKAWA, (-30, 30, -60, 60)),
], ids=["moon-north", "moon-west", "mars-north", "mars-south", "itokawa-equator"])
def test_upturned_xy_range_is_the_dense_extent(body, box):
    p = make(UETA, body, CenterLongitude=0.0)
    gaps = range_gaps(p, *box)
    assert np.all(gaps >= -1e-9) and np.all(gaps < 1e-6)


def test_upturned_xy_range_misses_what_isis_misses():
    """On a body as flat as Itokawa (b/a 0.5) the y extremes can lie inside an edge of
    the range, which ISIS's checks (corners, equator, the centre's meridians) do not
    reach: reproduced, so that CAMERA and MAP ranges give cam2map's grids."""
    p = make(UETA, ITOKAWA, CenterLongitude=0.0)
    box = (19.31018588, 28.35807641, -83.34450834, -0.34944618)
    gaps = range_gaps(p, *box)
    assert gaps[2] == pytest.approx(-0.0072, abs=0.0002)      # min y, inside the edge
    assert np.all(np.abs(gaps[[0, 1, 3]]) < 1e-6)
