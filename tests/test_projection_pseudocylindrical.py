"""Robinson and Mollweide against ISIS's own numbers, independent derivations and PROJ."""

from __future__ import annotations

import math
from decimal import Decimal, localcontext

import numpy as np
import pytest
from projection_checks import (
    CONVENTIONS,
    EUROPA,
    MARS,
        make,
    range_gaps,
    round_trip,
    tolerance,
)
from pyproj import CRS, Transformer

from csm2map_core.errors import MapFileError
from csm2map_core.projection.registry import projection_class, projection_from_mapping

# Robinson's table (Snyder 1990): latitude -> (length of the parallel, distance from the
# equator), as fractions of the equator's length and of the pole's distance.
ROBINSON_TABLE = {
    0: (1.0000, 0.0000), 5: (0.9986, 0.0620), 10: (0.9954, 0.1240), 15: (0.9900, 0.1860),
    20: (0.9822, 0.2480), 25: (0.9730, 0.3100), 30: (0.9600, 0.3720), 35: (0.9427, 0.4340),
    40: (0.9216, 0.4958), 45: (0.8962, 0.5571), 50: (0.8679, 0.6176), 55: (0.8350, 0.6769),
    60: (0.7986, 0.7346), 65: (0.7597, 0.7903), 70: (0.7186, 0.8435), 75: (0.6732, 0.8936),
    80: (0.6213, 0.9394), 85: (0.5722, 0.9761), 90: (0.5322, 1.0000),
}


def _table(lat: int) -> tuple[float, float]:
    """The table extended by symmetry to -5 degrees (x even, y odd in latitude)."""
    if lat < 0:
        x, y = ROBINSON_TABLE[-lat]
        return x, -y
    return ROBINSON_TABLE[lat]


def _robinson_by_parabola(lat: float, dlon_deg: float, a: float) -> tuple[float, float]:
    """Robinson as the parabola through the table's three nodes about the 5-degree
    step below |lat| (ISIS's Stirling formula to second differences), in Lagrange form."""
    alat = abs(lat)
    i = min(max(math.ceil(alat / 5.0) - 1, 0), 17)   # (5 i, 5 (i + 1)] holds |lat|
    nodes = [5 * (i - 1), 5 * i, 5 * (i + 1)]
    values = [_table(n) for n in nodes]

    def lagrange(k: int) -> float:
        total = 0.0
        for j, nj in enumerate(nodes):
            w = 1.0
            for m, nm in enumerate(nodes):
                if m != j:
                    w *= (alat - nm) / (nj - nm)
            total += w * values[j][k]
        return total

    x = 0.8487 * a * lagrange(0) * math.radians(dlon_deg)
    y = 1.3523 * a * lagrange(1)
    return x, math.copysign(y, lat) if lat else y


# --------------------------------------------------------------------------- Robinson

def test_robinson_isis_truth():
    """ISIS's Robinson unit test (Robinson.truth) and its Snyder 1990 example."""
    unit = make("Robinson", dict(EquatorialRadius=1.0, PolarRadius=1.0), domain=180,
                CenterLongitude=0.0)
    x, y = unit.to_map(30.0, 50.0)
    assert float(x) == pytest.approx(0.7110052493604421, rel=1e-15)
    assert float(y) == pytest.approx(0.5030556, rel=1e-15)
    lat, lon = unit.to_latlon(0.7110052493604421, 0.5030556)
    assert (float(lat), float(lon)) == (pytest.approx(30.0, abs=1e-12),
                                        pytest.approx(50.0, abs=1e-12))
    np.testing.assert_allclose(unit.xy_range(-90, 90, -180, 180),
                               [-2.666269685101657, 2.666269685101657, -1.3523, 1.3523],
                               rtol=1e-15)
    earth = make("Robinson", dict(EquatorialRadius=6370997.0, PolarRadius=6370997.0),
                 domain=180, CenterLongitude=0.0)
    x, y = earth.to_map(-47.0, -102.0)
    assert (float(x), float(y)) == (pytest.approx(-8521072.970798777, abs=1e-8),
                                    pytest.approx(-5009016.797941369, abs=1e-8))
    assert float(earth.to_map(0.0, 360.0)[0]) == pytest.approx(33973592.32994721, abs=1e-7)
    # ISIS's inverse iterates to |dy| <= 1e-5 m; ours solves the quadratic exactly, so
    # the two agree to that (1e-10 degree here) and ours maps back onto the input.
    lat, lon = earth.to_latlon(-8521076.0, -5009012.0)
    assert float(lat) == pytest.approx(-46.99995403627828, abs=1e-9)
    assert float(lon) == pytest.approx(-102.0000065914941, abs=1e-9)
    back = earth.to_map(lat, lon)
    assert np.hypot(back[0] + 8521076.0, back[1] + 5009012.0) < 1e-8


def test_robinson_is_the_parabola_through_three_nodes():
    rng = np.random.default_rng(3)
    lat = np.concatenate([rng.uniform(-90, 90, 400), np.arange(-90, 91, 5.0),
                          np.arange(-90, 90, 5.0) + 1e-9])
    dlon = rng.uniform(-180, 180, lat.size)
    for body in (MARS, EUROPA):
        p = make("Robinson", body, CenterLongitude=30.0)
        x, y = p.to_map(lat, 30.0 + dlon)
        expect = np.array([_robinson_by_parabola(la, dl, body["EquatorialRadius"])
                           for la, dl in zip(lat, dlon, strict=True)])
        assert np.max(np.hypot(x - expect[:, 0], y - expect[:, 1])) < 1e-8


def test_robinson_segments_are_monotonic():
    """The inverse's quadratic has one root per segment: y grows along every segment."""
    ys = [_table(n)[1] for n in range(-5, 95, 5)]
    for i in range(18):
        lo, mid, hi = ys[i], ys[i + 1], ys[i + 2]
        for p in (0.0, 1.0):
            assert (hi - lo) / 2 + p * (hi - 2 * mid + lo) > 0.0


def test_robinson_is_not_projs_robin():
    """PROJ's robin is the same table but not the same formula: cubic splines with single-
    precision coefficients. At the nodes they agree to the float32 rounding; between them
    they differ by up to 0.14 % of the radius (4.76 km on Mars), so no PROJ CRS."""
    a = MARS["EquatorialRadius"]
    p = make("Robinson", MARS, CenterLongitude=0.0)
    proj = Transformer.from_crs(CRS.from_proj4(f"+proj=longlat +R={a}"),
                                CRS.from_proj4(f"+proj=robin +R={a}"), always_xy=True)
    lat = np.linspace(0.0, 90.0, 9001)
    x, y = p.to_map(lat, 180.0)
    px, py = proj.transform(np.full(lat.size, 180.0), lat)
    d = np.hypot(px - x, py - y)
    nodes = np.isclose(lat % 5.0, 0.0) | np.isclose(lat % 5.0, 5.0)
    assert d[nodes].max() < 0.3
    assert 4.7e3 < d.max() < 4.8e3
    assert d.max() / a < 0.0015
    crs = p.crs
    assert crs.is_engineering and "no PROJ equivalent" in crs.remarks
    assert "Robinson" in crs.name and p.geometric_crs == crs


@pytest.mark.parametrize("conv", CONVENTIONS, ids=lambda c: f"{c[0][6:9]}-{c[1][8:]}-{c[2]}")
def test_robinson_round_trip_over_the_whole_map(conv):
    rng = np.random.default_rng(4)
    lat = np.concatenate([rng.uniform(-90, 90, 3000), [-90.0, 90.0, 0.0]])
    lon = 30.0 + np.concatenate([rng.uniform(-180, 180, 3000), [0.0, 180.0, -180.0]])
    for body in (MARS, EUROPA):
        p = make("Robinson", body, *conv, CenterLongitude=30.0)
        ground, mapped, tol = round_trip(p, lat, lon)
        assert np.all(mapped <= tol)
        assert np.max(ground) < 1e-8
    assert np.isnan(p.to_latlon(0.0, 1.3523 * EUROPA["EquatorialRadius"] * 1.001)[0])


# --------------------------------------------------------------------------- Mollweide

_PI = Decimal("3.14159265358979323846264338327950288419716939937510582097494459231")


def _dsin(x: Decimal) -> Decimal:
    term = total = x
    n = 1
    while abs(term) > Decimal(10) ** -60:
        term = -term * x * x / ((2 * n) * (2 * n + 1))
        total += term
        n += 1
    return total


def _mollweide_by_bisection(lat: float, dlon_deg: float, a: float) -> tuple[float, float]:
    """x, y from 2 theta + sin 2 theta = pi sin(lat), solved by bisection at 50 digits."""
    with localcontext() as ctx:
        ctx.prec = 50
        phi = Decimal(lat) * _PI / 180
        target = _PI * _dsin(phi)
        lo, hi = -_PI / 2, _PI / 2
        for _ in range(190):
            mid = (lo + hi) / 2
            if 2 * mid + _dsin(2 * mid) < target:
                lo = mid
            else:
                hi = mid
        theta = (lo + hi) / 2
        root2 = Decimal(2).sqrt()
        cos_theta = _dsin(_PI / 2 - theta)
        x = 2 * root2 / _PI * Decimal(a) * (Decimal(dlon_deg) * _PI / 180) * cos_theta
        y = root2 * Decimal(a) * _dsin(theta)
        return float(x), float(y)


def test_mollweide_isis_truth():
    """ISIS's Mollweide unit test (Mollweide.truth): a sphere of radius 1/sqrt(2)."""
    p = make("Mollweide", dict(EquatorialRadius=0.70710678118655, PolarRadius=0.70710678118655),
             domain=180, CenterLongitude=0.0)
    lat = np.arange(90.0, -1.0, -5.0)
    x, y = p.to_map(lat, 90.0)
    truth_x = [0.0, 0.206844, 0.325934, 0.423159, 0.507061, 0.581112, 0.647122, 0.706170,
               0.758943, 0.805907, 0.847389, 0.883620, 0.914771, 0.940965, 0.962293,
               0.978822, 0.990597, 0.997651, 1.0]
    truth_y = [1.0, 0.978374, 0.945393, 0.906055, 0.861910, 0.813824, 0.762386, 0.708043,
               0.651158, 0.592042, 0.530973, 0.468204, 0.403973, 0.338504, 0.272015,
               0.204715, 0.136811, 0.068506, 0.0]
    np.testing.assert_allclose(x, truth_x, atol=5.1e-7)
    np.testing.assert_allclose(y, truth_y, atol=5.1e-7)
    lat, lon = p.to_latlon([0.0, 1.0, 0.8059072939585296690978566],
                           [1.0, 0.0, 0.5920417498322624316742235])
    np.testing.assert_allclose(lat, [90.0, 0.0, 45.0], atol=1e-9)
    np.testing.assert_allclose(lon, [0.0, 90.0, 90.0], atol=1e-9)
    np.testing.assert_allclose(p.xy_range(-90, 90, -180, 180), [-2, 2, -1, 1], atol=1e-13)


def test_mollweide_against_the_equation_solved_at_50_digits():
    lat = np.concatenate([np.linspace(-90, 90, 37), [89.9, 89.99, 89.999, 89.9999, 89.99999,
                                                     -89.999, 1e-7, 44.999999]])
    dlon = np.linspace(-180, 180, lat.size)
    a = MARS["EquatorialRadius"]
    p = make("Mollweide", MARS, CenterLongitude=0.0)
    x, y = p.to_map(lat, dlon)
    expect = np.array([_mollweide_by_bisection(la, dl, a)
                       for la, dl in zip(lat, dlon, strict=True)])
    assert np.all(np.abs(x - expect[:, 0]) <= tolerance(a, expect[:, 0]))
    assert np.all(np.abs(y - expect[:, 1]) <= tolerance(a, expect[:, 1]))


def _isis_newton(phi: np.ndarray) -> np.ndarray:
    """ISIS's Mollweide::newton_rapheson, vectorised, with its derivative 2 + 2 cos(theta)."""
    theta = np.arcsin(2 * phi / np.pi)
    active = np.ones(phi.shape, bool)
    for _ in range(200000):
        residual = 2 * theta + np.sin(2 * theta) - np.pi * np.sin(phi)
        new = theta - residual / (2 + 2 * np.cos(theta))
        step = np.abs(new - theta)
        theta = np.where(active, new, theta)
        active &= step > np.finfo(float).eps
        if not active.any():
            return theta
    raise AssertionError("ISIS's iteration did not finish")


def test_mollweide_finds_isis_root():
    """Away from the poles ISIS's iteration ends on the same root. Nearer them it creeps
    (2922 steps at 89 degrees, 15 million and a failure within 0.00095 degrees) and
    stops short of the root by more than our last place (1e-8 m on Europa at 80, 2e-8 m
    at 85 degrees)."""
    lat = np.linspace(-70, 70, 281)
    theta = _isis_newton(np.radians(lat))
    a = EUROPA["EquatorialRadius"]
    p = make("Mollweide", EUROPA, CenterLongitude=0.0)
    x, y = p.to_map(lat, 180.0)
    assert np.max(np.abs(x - 2 * math.sqrt(2) * a * np.cos(theta))) < 1e-8
    assert np.max(np.abs(y - math.sqrt(2) * a * np.sin(theta))) < 1e-8


def test_mollweide_agrees_with_projs_moll():
    """PROJ's moll is the same formula on the same sphere; its iteration stops at 1e-7
    rad and falls back to the pole when it has not converged, so near the poles it
    differs (80 m on Mars 0.01 degree from them) while ours stays on the exact root."""
    a = MARS["EquatorialRadius"]
    p = make("Mollweide", MARS, "Planetographic", CenterLongitude=30.0)
    rng = np.random.default_rng(5)
    lat, lon = rng.uniform(-89, 89, 5000), rng.uniform(-150, 210, 5000)
    x, y = p.to_map(lat, lon)
    crs = p.crs
    assert crs.to_dict()["proj"] == "moll" and crs.ellipsoid.semi_minor_metre == a
    px, py = Transformer.from_crs(crs.geodetic_crs, crs, always_xy=True).transform(lon, lat)
    assert np.max(np.hypot(px - x, py - y)) < 1e-6
    assert p.geometric_crs == crs


@pytest.mark.parametrize("conv", CONVENTIONS, ids=lambda c: f"{c[0][6:9]}-{c[1][8:]}-{c[2]}")
def test_mollweide_round_trip(conv):
    rng = np.random.default_rng(6)
    lat = np.concatenate([rng.uniform(-89, 89, 3000), [0.0, 89.0, -89.0]])
    lon = 30.0 + np.concatenate([rng.uniform(-180, 180, 3000), [180.0, -180.0, 0.0]])
    for body in (MARS, EUROPA):
        p = make("Mollweide", body, *conv, CenterLongitude=30.0)
        ground, mapped, tol = round_trip(p, lat, lon)
        assert np.all(mapped <= tol)
        assert np.max(ground) < 1e-8
        # Within a degree of the poles y holds less of the latitude (the map squeezes
        # them): the round trip is as good as y's last place allows.
        near = np.concatenate([rng.uniform(89, 90, 300), [90.0, -90.0]])
        ground, mapped, _ = round_trip(p, near, 30.0 + rng.uniform(-180, 180, near.size))
        assert np.max(mapped) < 1e-7 and np.max(ground) < 1e-7
    assert np.isnan(p.to_latlon(0.0, math.sqrt(2) * EUROPA["EquatorialRadius"] * 1.0001)[0])


# --------------------------------------------------------------------------- both

@pytest.mark.parametrize("name", ["Robinson", "Mollweide"])
@pytest.mark.parametrize("box", [(-20, -12, 166, 177), (-30, 45, 100, 250), (50, 89, -10, 80),
                                 (-90, 90, -150, 210), (10, 20, 31, 40)])
def test_xy_range_is_the_dense_extent(name, box):
    """ISIS's corners and equator are the extremes of these pseudocylindrical maps."""
    p = make(name, MARS, CenterLongitude=30.0)
    gaps = range_gaps(p, *box)
    assert np.all(gaps >= -1e-9) and np.all(gaps < 1e-6)


def test_defaults_and_keywords():
    """CenterLongitude is the only keyword, and ISIS defaults it to the range's middle."""
    rng = dict(MinimumLatitude=-20.0, MaximumLatitude=-10.0, MinimumLongitude=160.0,
               MaximumLongitude=180.0)
    for name in ("Robinson", "Mollweide"):
        cls = projection_class(name)
        assert cls.isis_defaults(rng) == {"CenterLongitude": 170.0}
        assert cls.keywords_without_default() == ()
        with pytest.raises(MapFileError, match="CenterLongitude"):
            make(name, MARS)
        p = projection_from_mapping(dict(MARS, ProjectionName=name,
                                         LatitudeType="Planetocentric",
                                         LongitudeDirection="PositiveEast",
                                         LongitudeDomain=360, **rng), allow_defaults=True)
        assert p.mapping["CenterLongitude"] == 170.0
        assert p.true_scale_latitude == 0.0
