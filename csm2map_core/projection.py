"""ISIS map projections, vectorised, with ISIS's own formulas and conventions.

Each class reproduces one ``isis/src/base/objs/<Projection>`` class: ``to_map`` is
``SetGround`` (latitude/longitude in degrees in the Mapping group's own conventions ->
projection x/y in metres, rotated by the ``Rotation`` keyword), ``to_latlon`` is
``SetCoordinate`` and ``xy_range`` is ``XYRange``. ISIS mixes sphere and ellipsoid
formulas per projection and converts latitudes to planetographic where its formulas
need that; the same is done here, including ISIS's quirks (each is commented where it
is reproduced), because csm2map must produce cam2map's grids.

Points ISIS cannot project come back as NaN (ISIS's ``IsGood() == false``).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping
from functools import cached_property, lru_cache
from typing import Any

import numpy as np

from .errors import MapFileError, ProjectionError
from .mapfile import normalise_mapping, update_mapping

__all__ = [
    "MapProjection",
    "projection_from_mapping",
    "canonical_projection_name",
    "SUPPORTED_PROJECTIONS",
    "to_planetographic",
    "to_planetocentric",
    "to_360_domain",
    "to_180_domain",
]

log = logging.getLogger(__name__)

PI = math.pi
HALFPI = math.pi / 2.0
DBL_EPSILON = float(np.finfo(np.float64).eps)
DBL_MAX = float(np.finfo(np.float64).max)
DBL_DIG = 15

ArrayLike = Any


# ---------------------------------------------------------------------------------------
# Conversions shared by all projections (TProjection's static helpers)
# ---------------------------------------------------------------------------------------

def _fuzzy_equal(p1: Any, p2: Any) -> Any:
    """Qt's qFuzzyCompare, which ISIS uses in several tests."""
    return np.abs(p1 - p2) * 1e12 <= np.minimum(np.abs(p1), np.abs(p2))


def to_planetographic(lat: ArrayLike, a: float, b: float) -> np.ndarray:
    """Planetocentric -> planetographic latitude in degrees (NaN beyond +-90)."""
    lat = np.asarray(lat, dtype=np.float64)
    lat = np.where(_fuzzy_equal(np.abs(lat), 90.0), np.round(lat), lat)
    with np.errstate(invalid="ignore"):
        inner = np.abs(lat) < 90.0
        conv = np.arctan(np.tan(lat * PI / 180.0) * (a / b) * (a / b)) * 180.0 / PI
    out = np.where(inner, conv, lat)
    return np.where(np.abs(lat) > 90.0, np.nan, out)


def to_planetocentric(lat: ArrayLike, a: float, b: float) -> np.ndarray:
    """Planetographic -> planetocentric latitude in degrees (NaN beyond +-90)."""
    lat = np.asarray(lat, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        inner = np.abs(lat) < 90.0
        conv = np.arctan(np.tan(lat * PI / 180.0) * (b / a) * (b / a)) * 180.0 / PI
    out = np.where(inner, conv, lat)
    return np.where(np.abs(lat) > 90.0, np.nan, out)


def _force_360(lon: np.ndarray) -> np.ndarray:
    return np.where(_fuzzy_equal(lon, 360.0), 360.0, lon - 360.0 * np.floor(lon / 360.0))


def to_360_domain(lon: ArrayLike) -> np.ndarray:
    """ISIS's To360Domain: values already in [0, 360] (or fuzzily 0/360) are kept."""
    lon = np.asarray(lon, dtype=np.float64)
    outside = (lon < 0.0) | (lon > 360.0)
    if not outside.any():  # the common case, without the fuzzy tests
        return lon.copy()
    outside &= ~_fuzzy_equal(lon, 0.0) & ~_fuzzy_equal(lon, 360.0)
    return np.where(outside, _force_360(lon), lon)


def to_180_domain(lon: ArrayLike) -> np.ndarray:
    """ISIS's To180Domain (Longitude::force180Domain)."""
    lon = _force_360(np.asarray(lon, dtype=np.float64))
    return np.where(lon > 180.0, lon - 360.0, lon)


def _local_radius(lat_deg: float, a: float, c: float) -> float:
    """TProjection::LocalRadius: the ellipse radius at a latitude taken as given."""
    if a - c < DBL_EPSILON:
        return a
    lat = lat_deg * PI / 180.0
    return a * c / math.sqrt((c * math.cos(lat)) ** 2 + (a * math.sin(lat)) ** 2)


# ---------------------------------------------------------------------------------------
# Snyder helpers (TProjection::tCompute, mCompute, phi2Compute, e4Compute, qCompute)
# ---------------------------------------------------------------------------------------

def _t_compute(phi: np.ndarray, sinphi: np.ndarray, e: float) -> np.ndarray:
    esin = e * sinphi
    den = np.power((1.0 - esin) / (1.0 + esin), 0.5 * e)
    t = np.tan(0.5 * (HALFPI - phi)) / den
    return np.where(HALFPI - np.abs(phi) < DBL_EPSILON, 0.0, t)


def _m_compute(sinphi: Any, cosphi: Any, e: float) -> Any:
    esin = e * sinphi
    return cosphi / np.sqrt(1.0 - esin * esin)


def _phi2_compute(t: np.ndarray, e: float) -> np.ndarray:
    """Snyder (7-9), iterated per element as ISIS does; NaN where it does not converge."""
    t = np.asarray(t, dtype=np.float64)
    shape = t.shape
    t = t.reshape(-1)
    phi = HALFPI - 2.0 * np.arctan(t)
    half = 0.5 * e
    active = np.isfinite(phi)
    done = ~active
    for _ in range(45):
        if not active.any():
            break
        esin = e * np.sin(phi[active])
        new = HALFPI - 2.0 * np.arctan(t[active] * np.power((1.0 - esin) / (1.0 + esin), half))
        diff = np.abs(new - phi[active])
        phi[active] = new
        conv = ~(diff > 1e-10)
        idx = np.flatnonzero(active)
        done[idx[conv]] = True
        active[idx[conv]] = False
    return np.where(done & ~active, phi, np.nan).reshape(shape)


def _e4_compute(e: float) -> float:
    return math.sqrt(math.pow(1.0 + e, 1.0 + e) * math.pow(1.0 - e, 1.0 - e))


def _q_compute(sinphi: Any, e: float) -> Any:
    esin = e * sinphi
    return (1 - e * e) * (sinphi / (1 - esin * esin)
                          - 1 / (2 * e) * np.log((1 - esin) / (1 + esin)))


# ---------------------------------------------------------------------------------------
# Base class
# ---------------------------------------------------------------------------------------

def _require(mapping: Mapping[str, Any], key: str, projection: str) -> Any:
    if key not in mapping:
        raise MapFileError(f"Mapping keyword {key} is missing: {projection} needs it; "
                           "add it to the map file")
    return mapping[key]


class _XYRange:
    """The running minimum/maximum of TProjection::XYRangeCheck."""

    def __init__(self, proj: MapProjection) -> None:
        self.proj = proj
        self.min_x = DBL_MAX
        self.max_x = -DBL_MAX
        self.min_y = DBL_MAX
        self.max_y = -DBL_MAX

    def check(self, lat: ArrayLike, lon: ArrayLike) -> None:
        x, y = self.proj.to_map(lat, lon)
        x = np.atleast_1d(x)
        y = np.atleast_1d(y)
        good = np.isfinite(x) & np.isfinite(y)
        if good.any():
            self.add(x[good], y[good])

    def add(self, x: ArrayLike, y: ArrayLike) -> None:
        self.min_x = min(self.min_x, float(np.min(x)))
        self.max_x = max(self.max_x, float(np.max(x)))
        self.min_y = min(self.min_y, float(np.min(y)))
        self.max_y = max(self.max_y, float(np.max(y)))

    def result(self, name: str) -> tuple[float, float, float, float]:
        if self.min_x >= self.max_x or self.min_y >= self.max_y:
            raise ProjectionError(f"{name}: the latitude/longitude range has no x/y extent "
                                  "(empty or unprojectable range); widen MINLAT..MAXLON")
        return self.min_x, self.max_x, self.min_y, self.max_y


class MapProjection:
    """An ISIS map projection built from a normalised Mapping group (immutable).

    Latitudes/longitudes are degrees in the mapping's conventions (LatitudeType,
    LongitudeDirection, LongitudeDomain); x/y are projection metres (x east, y north).
    """

    name: str = ""
    _required: tuple[str, ...] = ()

    def __init__(self, mapping: Mapping[str, Any]) -> None:
        m = dict(mapping)
        name = self.name
        a = float(_require(m, "EquatorialRadius", name))
        b = float(_require(m, "PolarRadius", name))
        if not (a > 0.0 and b > 0.0):
            raise MapFileError(f"EquatorialRadius {a} and PolarRadius {b} must be > 0")
        if a < b:
            raise MapFileError(f"EquatorialRadius {a} must be >= PolarRadius {b}")
        lat_type = _require(m, "LatitudeType", name)
        direction = _require(m, "LongitudeDirection", name)
        domain = int(_require(m, "LongitudeDomain", name))
        for key in self._required:
            _require(m, key, name)
        self._a = a
        self._b = b
        self._e = math.sqrt(1.0 - (b * b) / (a * a))
        self._ocentric = lat_type == "Planetocentric"
        self._west = direction == "PositiveWest"
        self._domain = domain
        self._rotation = float(m.get("Rotation", 0.0))
        self._pixres = float(m.get("PixelResolution", 1.0))
        self._mapping = m
        self._setup(m)
        self._frozen = True

    def __setattr__(self, key: str, value: Any) -> None:
        if getattr(self, "_frozen", False):
            raise AttributeError(f"{type(self).__name__} is immutable; use with_values()")
        object.__setattr__(self, key, value)

    def __repr__(self) -> str:
        return f"<{type(self).__name__} a={self._a} b={self._b} {self._mapping!r}>"

    # -- per-projection hooks -----------------------------------------------------------
    def _setup(self, m: dict[str, Any]) -> None:
        raise NotImplementedError

    def _forward(self, lat: np.ndarray, lon: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                   np.ndarray]:
        """Unrotated x, y and a validity mask from user-convention lat/lon (degrees)."""
        raise NotImplementedError

    def _inverse(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                               np.ndarray]:
        """User-convention lat/lon (degrees) and a validity mask from unrotated x, y."""
        raise NotImplementedError

    def _true_scale_latitude(self) -> float:
        return 0.0

    def _xy_range(self, r: _XYRange, min_lat: float, max_lat: float, min_lon: float,
                  max_lon: float) -> None:
        raise NotImplementedError

    def _proj4(self, gdal: bool) -> tuple[str, float, float]:
        """A PROJ string of the conversion and the (a, b) of the base ellipsoid.

        ``gdal``: the parameters GDAL's ISIS3 driver derives from the label (it takes
        centre latitudes as written); otherwise the ones ISIS computes with.
        """
        raise ProjectionError(f"{self.name}: no PROJ equivalent to build a CRS from")

    def _param_lat(self, key: str, gdal: bool) -> float:
        """A latitude keyword as GDAL reads it (as written) or as ISIS uses it (ographic)."""
        value = float(self._mapping[key])
        return value if gdal else self._graphic_deg(value)

    def _ellipsoid(self, gdal: bool, sphere: float | None = None) -> tuple[str, float, float]:
        """PROJ size parameters: GDAL forces a sphere for planetocentric ellipsoidal maps."""
        if gdal and self._ocentric:
            r = self._a if sphere is None else sphere
            return f"+R={r!r}", r, r
        return f"+a={self._a!r} +b={self._b!r}", self._a, self._b

    # -- public API ------------------------------------------------------------------------
    @property
    def mapping(self) -> dict[str, Any]:
        """A copy of the normalised Mapping group."""
        return dict(self._mapping)

    @property
    def equatorial_radius(self) -> float:
        """Equatorial radius in metres."""
        return self._a

    @property
    def polar_radius(self) -> float:
        """Polar radius in metres."""
        return self._b

    @property
    def eccentricity(self) -> float:
        """Eccentricity of the body ellipse."""
        return self._e

    @property
    def true_scale_latitude(self) -> float:
        """Latitude of true scale in degrees (TProjection::TrueScaleLatitude)."""
        return self._true_scale_latitude()

    @property
    def true_scale_radius(self) -> float:
        """Radius at the true-scale latitude (metres): Scale = 2 pi R / (360 res)."""
        lat = self._true_scale_latitude() * PI / 180.0
        p = self._b * math.cos(lat)
        q = self._a * math.sin(lat)
        return self._a * self._b / math.sqrt(p * p + q * q)

    def scale(self, resolution: float) -> float:
        """ISIS's Scale keyword (pixels/degree) for a resolution in metres/pixel."""
        return self.true_scale_radius / resolution * PI / 180.0

    def to_map(self, lat: ArrayLike, lon: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Projection x, y (metres) of lat/lon in the mapping's conventions (SetGround)."""
        lat = np.asarray(lat, dtype=np.float64)
        lon = np.asarray(lon, dtype=np.float64)
        lat, lon = np.broadcast_arrays(lat, lon)
        with np.errstate(all="ignore"):
            x, y, good = self._forward(lat, lon)
            good = good & np.isfinite(x) & np.isfinite(y)
            if self._rotation != 0.0:
                rot = self._rotation * PI / 180.0
                x, y = x * math.cos(rot) + y * math.sin(rot), y * math.cos(rot) - x * math.sin(rot)
        return np.where(good, x, np.nan), np.where(good, y, np.nan)

    def to_latlon(self, x: ArrayLike, y: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Lat/lon (degrees, the mapping's conventions) of projection x, y (SetCoordinate).

        NaN outside the projection's valid domain. Longitudes are wrapped into the
        domain only by the projections ISIS wraps (the azimuthal and conic ones).
        """
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        x, y = np.broadcast_arrays(x, y)
        with np.errstate(all="ignore"):
            if self._rotation != 0.0:
                rot = self._rotation * PI / 180.0
                x, y = x * math.cos(rot) - y * math.sin(rot), y * math.cos(rot) + x * math.sin(rot)
            lat, lon, good = self._inverse(np.array(x, dtype=np.float64),
                                           np.array(y, dtype=np.float64))
            good = good & np.isfinite(lat) & np.isfinite(lon)
        return np.where(good, lat, np.nan), np.where(good, lon, np.nan)

    def to_ocentric_east(self, lat: ArrayLike, lon: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Mapping-convention lat/lon -> planetocentric latitude, positive-east longitude.

        The longitude is put in the mapping's LongitudeDomain (0..360 or -180..180).
        """
        lat = np.asarray(lat, dtype=np.float64)
        lon = np.asarray(lon, dtype=np.float64)
        lat_c = lat if self._ocentric else to_planetocentric(lat, self._a, self._b)
        lon_e = -lon if self._west else lon
        lon_e = to_180_domain(lon_e) if self._domain == 180 else to_360_domain(lon_e)
        return np.asarray(lat_c, dtype=np.float64), lon_e

    def from_ocentric_east(self, lat_c: ArrayLike, lon_e: ArrayLike
                           ) -> tuple[np.ndarray, np.ndarray]:
        """Planetocentric latitude, positive-east longitude -> mapping conventions.

        As ISIS's SetUniversalGround: the longitude is negated for PositiveWest and put
        in the mapping's domain; the latitude is converted for Planetographic.
        """
        lat_c = np.asarray(lat_c, dtype=np.float64)
        lon = np.asarray(lon_e, dtype=np.float64)
        if self._west:
            lon = -lon
        lon = to_180_domain(lon) if self._domain == 180 else to_360_domain(lon)
        lat = lat_c if self._ocentric else to_planetographic(lat_c, self._a, self._b)
        return np.asarray(lat, dtype=np.float64), lon

    def xy_range(self, min_lat: float, max_lat: float, min_lon: float, max_lon: float
                 ) -> tuple[float, float, float, float]:
        """(min_x, max_x, min_y, max_y) in metres covering a lat/lon range (XYRange).

        The range is in the mapping's conventions, as ISIS's MinimumLatitude... keywords.
        """
        min_lat, max_lat, min_lon, max_lon = map(float, (min_lat, max_lat, min_lon, max_lon))
        if not (-90.0 <= min_lat <= 90.0 and -90.0 <= max_lat <= 90.0):
            raise ProjectionError(f"{self.name}: latitude range [{min_lat}, {max_lat}] is "
                                  "outside [-90, 90]")
        if min_lat >= max_lat or min_lon >= max_lon:
            raise ProjectionError(f"{self.name}: range lat [{min_lat}, {max_lat}] lon "
                                  f"[{min_lon}, {max_lon}] is not properly ordered")
        r = _XYRange(self)
        self._xy_range(r, min_lat, max_lat, min_lon, max_lon)
        return r.result(self.name)

    def _corners(self, r: _XYRange, min_lat: float, max_lat: float, min_lon: float,
                 max_lon: float) -> None:
        r.check([min_lat, max_lat, min_lat, max_lat], [min_lon, min_lon, max_lon, max_lon])

    def with_values(self, **keywords: Any) -> MapProjection:
        """A new projection with Mapping keywords set (``None`` removes one)."""
        return projection_from_mapping(update_mapping(self._mapping, **keywords))

    @cached_property
    def crs(self) -> Any:
        """The pyproj CRS GDAL's ISIS3 driver gives this Mapping group (body radii, IAU code).

        As GDAL: a sphere of radius a for Sinusoidal, SimpleCylindrical, Orthographic,
        PointPerspective and ObliqueCylindrical, of the CenterLatitude radius for
        Equirectangular, the ellipsoid for Planetographic Mercator, TransverseMercator,
        LambertConformal and PolarStereographic and a sphere (radius a; b for
        PolarStereographic) when they are Planetocentric. See :attr:`geometric_crs`.
        """
        proj4, a, b = self._proj4(gdal=True)
        return _build_crs(proj4, self._mapping.get("TargetName"), a, b, self.name)

    @cached_property
    def geometric_crs(self) -> Any:
        """A CRS whose PROJ transform of planetographic lat/lon gives ISIS's x/y.

        Equal to :attr:`crs` except for Planetocentric Mercator, TransverseMercator,
        LambertConformal, PolarStereographic (ISIS computes them on the ellipsoid),
        Orthographic and PointPerspective (ISIS converts CenterLatitude to planetographic).
        """
        proj4, a, b = self._proj4(gdal=False)
        return _build_crs(proj4, self._mapping.get("TargetName"), a, b, self.name)

    # Scalar helpers for ISIS's stateful range searches.
    def _ground1(self, lat: float, lon: float) -> tuple[float, float] | None:
        x, y = self.to_map(lat, lon)
        if not (np.isfinite(x) and np.isfinite(y)):
            return None
        return float(x), float(y)

    def _coord1(self, x: float, y: float) -> tuple[float, float] | None:
        lat, lon = self.to_latlon(x, y)
        if not (np.isfinite(lat) and np.isfinite(lon)):
            return None
        return float(lat), float(lon)

    # Latitude/longitude pre-processing shared by the projections.
    def _lon_rad(self, lon: np.ndarray) -> np.ndarray:
        lonr = lon * PI / 180.0
        return -lonr if self._west else lonr

    def _graphic_lat_rad(self, lat: np.ndarray) -> np.ndarray:
        latd = to_planetographic(lat, self._a, self._b) if self._ocentric else lat
        return latd * PI / 180.0

    def _finish_lon(self, lon_rad: np.ndarray, wrap: bool) -> np.ndarray:
        lon = lon_rad * 180.0 / PI
        if self._west:
            lon = -lon
        if wrap:
            lon = to_360_domain(lon)
            if self._domain == 180:
                lon = to_180_domain(lon)
        return lon

    def _finish_graphic_lat(self, lat_rad: np.ndarray) -> np.ndarray:
        lat = lat_rad * 180.0 / PI
        return to_planetocentric(lat, self._a, self._b) if self._ocentric else lat

    def _center_lon(self, m: Mapping[str, Any]) -> float:
        clon = float(m["CenterLongitude"]) * PI / 180.0
        return -clon if self._west else clon

    def _center_lon_east_deg(self) -> float:
        clon = float(self._mapping["CenterLongitude"])
        return -clon if self._west else clon

    def _graphic_deg(self, lat: float) -> float:
        return float(to_planetographic(lat, self._a, self._b)) if self._ocentric else lat


# ---------------------------------------------------------------------------------------
# Cylindrical projections on a sphere
# ---------------------------------------------------------------------------------------

class Sinusoidal(MapProjection):
    """Sinusoidal on a sphere of the equatorial radius (ISIS Sinusoidal)."""

    name = "Sinusoidal"
    _required = ("CenterLongitude",)

    def _setup(self, m: dict[str, Any]) -> None:
        self._clon = self._center_lon(m)

    def _forward(self, lat, lon):
        latr = lat * PI / 180.0
        dlon = self._lon_rad(lon) - self._clon
        return self._a * dlon * np.cos(latr), self._a * latr, np.ones(lat.shape, bool)

    def _inverse(self, x, y):
        lat = y / self._a
        beyond = np.abs(lat) > HALFPI
        good = ~(beyond & (np.abs(HALFPI - np.abs(lat)) > DBL_EPSILON))
        lat = np.where(beyond, np.copysign(HALFPI, lat), lat)
        coslat = np.cos(lat)
        lon = np.where(coslat <= DBL_EPSILON, self._clon, self._clon + x / (self._a * coslat))
        lon = self._finish_lon(lon, wrap=False)
        return lat * 180.0 / PI, lon, good & (np.abs(lon) < 1e10)

    def _xy_range(self, r, min_lat, max_lat, min_lon, max_lon):
        self._corners(r, min_lat, max_lat, min_lon, max_lon)
        if min_lat < 0.0 < max_lat:
            r.check([0.0, 0.0], [min_lon, max_lon])

    def _proj4(self, gdal):
        return f"+proj=sinu +lon_0={self._center_lon_east_deg()!r} +R={self._a!r}", self._a, self._a


class SimpleCylindrical(MapProjection):
    """Simple cylindrical (plate carree) on a sphere of the equatorial radius."""

    name = "SimpleCylindrical"
    _required = ("CenterLongitude",)

    def _setup(self, m):
        self._clon = self._center_lon(m)

    def _forward(self, lat, lon):
        latr = lat * PI / 180.0
        dlon = self._lon_rad(lon) - self._clon
        return self._a * dlon, self._a * latr, np.ones(lat.shape, bool)

    def _inverse(self, x, y):
        lat = y / self._a
        good = ~((np.abs(lat) - HALFPI) > DBL_EPSILON)
        lon = self._finish_lon(self._clon + x / self._a, wrap=False)
        return lat * 180.0 / PI, lon, good

    def _xy_range(self, r, min_lat, max_lat, min_lon, max_lon):
        self._corners(r, min_lat, max_lat, min_lon, max_lon)

    def _proj4(self, gdal):
        return (f"+proj=eqc +lat_ts=0 +lat_0=0 +lon_0={self._center_lon_east_deg()!r} "
                f"+R={self._a!r}", self._a, self._a)


class Equirectangular(MapProjection):
    """Equirectangular on a sphere of the local radius at CenterLatitude."""

    name = "Equirectangular"
    _required = ("CenterLongitude", "CenterLatitude")

    def _setup(self, m):
        self._clon = self._center_lon(m)
        clat = float(m["CenterLatitude"])
        # ISIS takes the radius at CenterLatitude as given (whatever its LatitudeType).
        self._r = _local_radius(clat, self._a, self._b)
        self._clat = clat * PI / 180.0
        self._cos_clat = math.cos(self._clat)
        if abs(self._cos_clat) < DBL_EPSILON:
            raise MapFileError(f"Mapping keyword CenterLatitude = {clat} is too close to the "
                               "pole for Equirectangular; choose another center latitude")

    def _true_scale_latitude(self):
        return self._clat * 180.0 / PI

    def _forward(self, lat, lon):
        latr = lat * PI / 180.0
        dlon = self._lon_rad(lon) - self._clon
        return self._r * self._cos_clat * dlon, self._r * latr, np.ones(lat.shape, bool)

    def _inverse(self, x, y):
        lat = y / self._r
        good = ~((np.abs(lat) - HALFPI) > DBL_EPSILON)
        lon = self._finish_lon(self._clon + x / (self._r * self._cos_clat), wrap=False)
        return lat * 180.0 / PI, lon, good

    def _xy_range(self, r, min_lat, max_lat, min_lon, max_lon):
        self._corners(r, min_lat, max_lat, min_lon, max_lon)

    @property
    def center_latitude_radius(self) -> float:
        """ISIS's CenterLatitudeRadius keyword: the sphere radius used (metres)."""
        return self._r

    def _proj4(self, gdal):
        clat = float(self._mapping["CenterLatitude"])
        return (f"+proj=eqc +lat_ts={clat!r} +lat_0=0 +lon_0={self._center_lon_east_deg()!r} "
                f"+R={self._r!r}", self._r, self._r)


class ObliqueCylindrical(MapProjection):
    """Oblique simple cylindrical about a rotated pole, on a sphere of radius a."""

    name = "ObliqueCylindrical"
    _required = ("PoleLatitude", "PoleLongitude", "PoleRotation")

    def _setup(self, m):
        plat = float(m["PoleLatitude"])
        if self._ocentric:
            plat = float(to_planetographic(plat, self._a, self._b))
        if not -90.0 <= plat <= 90.0:
            raise MapFileError("Mapping keyword PoleLatitude must be between -90 and 90")
        plon = float(m["PoleLongitude"])
        prot = float(m["PoleRotation"])
        if not (-360.0 <= plon <= 360.0 and -360.0 <= prot <= 360.0):
            raise MapFileError("Mapping keywords PoleLongitude/PoleRotation must be within "
                               "[-360, 360]")
        if self._west:
            plon = -plon
        self._plat = plat * PI / 180.0
        self._plon = plon * PI / 180.0
        self._prot = prot * PI / 180.0

    def _forward(self, lat, lon):
        # ISIS uses the latitude as given here (no planetographic conversion).
        phi = lat * PI / 180.0
        lam = self._lon_rad(lon)
        sp, cp = math.sin(self._plat), math.cos(self._plat)
        olat = np.arcsin(sp * np.sin(phi) + cp * np.cos(phi) * np.cos(lam - self._plon))
        olon = np.arctan2(np.cos(phi) * np.sin(lam - self._plon),
                          sp * np.cos(phi) * np.cos(lam - self._plon) - cp * np.sin(phi))
        olon = olon - self._prot
        while np.any(olon < -PI):
            olon = np.where(olon < -PI, olon + 2.0 * PI, olon)
        while np.any(olon >= PI):
            olon = np.where(olon >= PI, olon - 2.0 * PI, olon)
        return self._a * olon, self._a * olat, np.ones(lat.shape, bool)

    def _inverse(self, x, y):
        lat = y / self._a
        good = ~(np.abs(np.abs(lat) - HALFPI) < DBL_EPSILON)
        lon = x / self._a
        sp, cp = math.sin(self._plat), math.cos(self._plat)
        olat = np.arcsin(sp * np.sin(lat) - cp * np.cos(lat) * np.cos(lon + self._prot))
        olon = np.arctan2(np.cos(lat) * np.sin(lon + self._prot),
                          sp * np.cos(lat) * np.cos(lon + self._prot) + cp * np.sin(lat))
        olon = olon + self._plon
        lon_deg = olon * 180.0 / PI
        if self._west:
            lon_deg = -lon_deg
        return olat * 180.0 / PI, lon_deg, good

    def _xy_range(self, r, min_lat, max_lat, min_lon, max_lon):
        _oblique_xy_range(self, r, min_lat, max_lat, min_lon, max_lon)

    def _proj4(self, gdal):
        # PROJ's ob_tran with an eqc on the rotated sphere; the parameter mapping
        # (o_lon_p = 180 - PoleRotation, lon_0 = PoleLongitude + 180) was checked
        # numerically against the ISIS formulas (tests/test_projection.py).
        plat = self._plat * 180.0 / PI
        plon = self._plon * 180.0 / PI
        prot = self._prot * 180.0 / PI
        return (f"+proj=ob_tran +o_proj=eqc +o_lat_p={plat!r} +o_lon_p={180.0 - prot!r} "
                f"+lon_0={plon + 180.0!r} +R={self._a!r}", self._a, self._a)


# ---------------------------------------------------------------------------------------
# Conformal projections on the ellipsoid (planetographic latitudes)
# ---------------------------------------------------------------------------------------

class Mercator(MapProjection):
    """Mercator on the ellipsoid, true scale at CenterLatitude (planetographic)."""

    name = "Mercator"
    _required = ("CenterLongitude", "CenterLatitude")

    def _setup(self, m):
        clat = self._graphic_deg(float(m["CenterLatitude"]))
        self._clon = self._center_lon(m)
        self._clat = clat * PI / 180.0
        s, c = math.sin(self._clat), math.cos(self._clat)
        self._k = c / math.sqrt(1.0 - self._e * self._e * s * s)

    def _true_scale_latitude(self):
        return self._clat * 180.0 / PI

    def _forward(self, lat, lon):
        latr = self._graphic_lat_rad(lat)
        good = ~(np.abs(np.abs(lat) - 90.0) <= DBL_EPSILON)
        dlon = self._lon_rad(lon) - self._clon
        x = self._a * dlon * self._k
        t = _t_compute(latr, np.sin(latr), self._e)
        y = -self._a * self._k * np.log(t)
        return x, y, good

    def _inverse(self, x, y):
        t = np.exp(-y / (self._a * self._k))
        lat = _phi2_compute(t, self._e)
        beyond = np.abs(lat) > HALFPI
        good = ~(beyond & (np.abs(HALFPI - np.abs(lat)) > DBL_EPSILON))
        lat = np.where(beyond, np.copysign(HALFPI, lat), lat)
        lon = np.where(np.cos(lat) <= DBL_EPSILON, self._clon,
                       self._clon + x / (self._a * self._k))
        return self._finish_graphic_lat(lat), self._finish_lon(lon, wrap=False), good

    def _xy_range(self, r, min_lat, max_lat, min_lon, max_lon):
        self._corners(r, min_lat, max_lat, min_lon, max_lon)

    def _proj4(self, gdal):
        size, a, b = self._ellipsoid(gdal)
        return (f"+proj=merc +lat_ts={self._param_lat('CenterLatitude', gdal)!r} "
                f"+lon_0={self._center_lon_east_deg()!r} {size}", a, b)


class TransverseMercator(MapProjection):
    """Transverse Mercator, Snyder's series on the ellipsoid (sphere when e < 1e-5)."""

    name = "TransverseMercator"
    _required = ("CenterLongitude", "CenterLatitude", "ScaleFactor")

    def _setup(self, m):
        clat = float(m["CenterLatitude"])
        clon = float(m["CenterLongitude"])
        if abs(clat) >= 90.0:
            raise MapFileError("Mapping keyword CenterLatitude must be between -90 and 90 "
                               "for TransverseMercator")
        if abs(clon) > 360.0:
            raise MapFileError("Mapping keyword CenterLongitude must be between -360 and 360 "
                               "for TransverseMercator")
        clat = self._graphic_deg(clat)
        if self._west:
            clon = -clon
        self._clat = clat * PI / 180.0
        self._clon = clon * PI / 180.0
        es = self._e * self._e
        self._es = es
        self._e0 = 1.0 - 0.25 * es * (1.0 + es / 16.0 * (3.0 + 1.25 * es))
        self._e1 = 0.375 * es * (1.0 + 0.25 * es * (1.0 + 0.468750 * es))
        self._e2 = 0.058593750 * es * es * (1.0 + 0.750 * es)
        self._e3 = es * es * es * (35.0 / 3072.0)
        self._ml0 = self._meridian(self._clat)
        self._sph = self._e < 0.00001
        self._esp = es if self._sph else es / (1.0 - es)
        self._k0 = float(m["ScaleFactor"])

    def _meridian(self, phi):
        return self._a * (self._e0 * phi - self._e1 * np.sin(2.0 * phi)
                          + self._e2 * np.sin(4.0 * phi) - self._e3 * np.sin(6.0 * phi))

    def _forward(self, lat, lon):
        lonu = -lon if self._west else lon
        dlon = lonu - self._clon * 180.0 / PI
        dlon = _wrap_pm360(dlon)
        dl = dlon * PI / 180.0
        phi = self._graphic_lat_rad(lat)
        a, k0 = self._a, self._k0
        eps = 1.0e-10
        good = np.ones(lat.shape, bool)
        if self._sph:
            cosphi = np.cos(phi)
            b = cosphi * np.sin(dl)
            good = ~(np.abs(np.abs(b) - 1.0) <= eps)
            x = 0.5 * a * k0 * np.log((1.0 + b) / (1.0 - b))
            con = cosphi * np.cos(dl) / np.sqrt(1.0 - b * b)
            con = np.where(np.abs(con) > 1.0, 0.0, np.arccos(np.clip(con, -1.0, 1.0)))
            con = np.where(lat < 0.0, -con, con)
            y = a * k0 * (con - self._clat)
            return x, y, good
        big_m = self._meridian(phi)
        pole = np.abs(HALFPI - np.abs(phi)) < eps
        sinphi, cosphi, tanphi = np.sin(phi), np.cos(phi), np.tan(phi)
        aa = cosphi * dl
        a2 = aa * aa
        c = self._esp * cosphi * cosphi
        t = tanphi * tanphi
        n = a / np.sqrt(1.0 - self._es * sinphi * sinphi)
        esp = self._esp
        x = k0 * n * aa * (1.0 + a2 / 6.0 * (1.0 - t + c + a2 / 20.0
                                             * (5.0 - 18.0 * t + t * t + 72.0 * c - 58.0 * esp)))
        y = k0 * (big_m - self._ml0 + n * tanphi * (a2 * (0.5 + a2 / 24.0 * (
            5.0 - t + 9.0 * c + 4.0 * c * c + a2 / 30.0
            * (61.0 - 58.0 * t + t * t + 600.0 * c - 330.0 * esp)))))
        x = np.where(pole, 0.0, x)
        y = np.where(pole, k0 * (big_m - self._ml0), y)
        return x, y, good

    def _inverse(self, x, y):
        a, k0 = self._a, self._k0
        eps = 1.0e-10
        if self._sph:
            f = np.exp(x / (a * k0))
            g = 0.5 * (f - 1.0 / f)
            temp = self._clat + y / (a * k0)
            h = np.cos(temp)
            con = np.clip(np.sqrt((1.0 - h * h) / (1.0 + g * g)), -1.0, 1.0)
            lat = np.arcsin(con)
            lat = np.where(temp < 0.0, -lat, lat)
            lon = np.where((g != 0.0) | (h != 0.0), np.arctan2(g, h) + self._clon, self._clon)
            good = np.ones(x.shape, bool)
        else:
            con = (self._ml0 + y / k0) / a
            phi = con.copy()
            dphi = np.zeros_like(phi)
            active = np.ones(phi.shape, bool)
            for _ in range(1, 7):
                d = ((con + self._e1 * np.sin(2.0 * phi) - self._e2 * np.sin(4.0 * phi)
                      + self._e3 * np.sin(6.0 * phi)) / self._e0) - phi
                dphi = np.where(active, d, dphi)
                phi = np.where(active, phi + d, phi)
                active &= ~(np.abs(d) <= eps)
                if not active.any():
                    break
            good = ~(np.abs(dphi) > eps)
            pole = np.abs(phi) >= HALFPI
            sinphi, cosphi, tanphi = np.sin(phi), np.cos(phi), np.tan(phi)
            c = self._esp * cosphi * cosphi
            cs = c * c
            t = tanphi * tanphi
            ts = t * t
            cn = 1.0 - self._es * sinphi * sinphi
            n = a / np.sqrt(cn)
            rp = n * (1.0 - self._es) / cn
            d = x / (n * k0)
            ds = d * d
            esp = self._esp
            lat = phi - (n * tanphi * ds / rp) * (0.5 - ds / 24.0 * (
                5.0 + 3.0 * t + 10.0 * c - 4.0 * cs - 9.0 * esp - ds / 30.0
                * (61.0 + 90.0 * t + 298.0 * c + 45.0 * ts - 252.0 * esp - 3.0 * cs)))
            good &= pole | ~(np.abs(lat) > HALFPI)
            lon = self._clon + (d * (1.0 - ds / 6.0 * (1.0 + 2.0 * t + c - ds / 20.0 * (
                5.0 - 2.0 * c + 28.0 * t - 3.0 * cs + 8.0 * esp + 24.0 * ts))) / cosphi)
            lat = np.where(pole, np.where(y >= 0.0, HALFPI, -HALFPI), lat)
            lon = np.where(pole, self._clon, lon)
        return self._finish_graphic_lat(lat), self._finish_lon(lon, wrap=True), good

    def _xy_range(self, r, min_lat, max_lat, min_lon, max_lon):
        self._corners(r, min_lat, max_lat, min_lon, max_lon)
        # ISIS compares its internal (planetographic, sign-adjusted) centre with the
        # user-convention range; reproduced as is.
        clat = self._clat * 180.0 / PI
        if min_lat < clat < max_lat:
            r.check([clat, clat], [min_lon, max_lon])
        clon = self._clon * 180.0 / PI
        if min_lon < clon < max_lon:
            r.check([min_lat, max_lat], [clon, clon])

    def _proj4(self, gdal):
        clon = self._clon * 180.0 / PI
        size, a, b = self._ellipsoid(gdal)
        # +approx selects PROJ's Snyder series, the formulas ISIS uses.
        return (f"+proj=tmerc +approx +lat_0={self._param_lat('CenterLatitude', gdal)!r} "
                f"+lon_0={clon!r} +k_0={self._k0!r} {size}", a, b)


def _wrap_pm360(d: np.ndarray) -> np.ndarray:
    """ISIS's while-loops bringing a longitude difference into [-360, 360]."""
    d = np.where(d < -360.0, d + 360.0 * np.ceil((-360.0 - d) / 360.0), d)
    return np.where(d > 360.0, d - 360.0 * np.ceil((d - 360.0) / 360.0), d)


class LambertConformal(MapProjection):
    """Lambert conformal conic with two standard parallels, on the ellipsoid."""

    name = "LambertConformal"
    _required = ("CenterLongitude", "CenterLatitude", "FirstStandardParallel",
                 "SecondStandardParallel")

    def _setup(self, m):
        clat = self._graphic_deg(float(m["CenterLatitude"]))
        clon = float(m["CenterLongitude"])
        if abs(clon) > 360.0:
            raise MapFileError(f"Mapping keyword CenterLongitude = {clon} must be between "
                               "-360 and 360 for LambertConformal")
        self._clon = self._center_lon(m)
        p1 = self._graphic_deg(float(m["FirstStandardParallel"]))
        p2 = self._graphic_deg(float(m["SecondStandardParallel"]))
        if abs(p1) > 90.0 or abs(p2) > 90.0:
            raise MapFileError("Mapping keywords First/SecondStandardParallel must be "
                               "between -90 and 90")
        if abs(p1 + p2) < DBL_EPSILON:
            raise MapFileError("Mapping keywords First/SecondStandardParallel cannot be "
                               "symmetric about the equator")
        if abs(p1) > abs(p2):
            p1, p2 = p2, p1
        if (p2 < 0.0 and abs(90.0 - clat) < DBL_EPSILON) or (
                p2 > 0.0 and abs(-90.0 - clat) < DBL_EPSILON):
            raise MapFileError(f"Mapping keyword CenterLatitude = {clat} projects to infinity "
                               f"for standard parallels {p1}, {p2}")
        self._clat = clat * PI / 180.0
        self._p1 = p1 * PI / 180.0
        self._p2 = p2 * PI / 180.0
        e = self._e
        s1, c1 = math.sin(self._p1), math.cos(self._p1)
        s2, c2 = math.sin(self._p2), math.cos(self._p2)
        m1, m2 = _m_compute(s1, c1, e), _m_compute(s2, c2, e)
        t1 = float(_t_compute(np.float64(self._p1), np.float64(s1), e))
        t2 = float(_t_compute(np.float64(self._p2), np.float64(s2), e))
        tc = float(_t_compute(np.float64(self._clat), np.float64(math.sin(self._clat)), e))
        if abs(self._p1 - self._p2) >= DBL_EPSILON:
            self._n = math.log(m1 / m2) / math.log(t1 / t2)
        else:
            self._n = s1
        self._f = m1 / (self._n * math.pow(t1, self._n))
        self._rho = self._a * self._f * math.pow(tc, self._n)

    def _true_scale_latitude(self):
        return min(self._p1, self._p2) * 180.0 / PI

    def _forward(self, lat, lon):
        lonr = self._lon_rad(lon)
        latr = self._graphic_lat_rad(lat)
        pole = np.abs(np.abs(latr) - HALFPI) < DBL_EPSILON
        good = ~(pole & (latr * self._n <= 0.0))
        t = _t_compute(latr, np.sin(latr), self._e)
        rh = np.where(pole, 0.0, self._a * self._f * np.power(t, self._n))
        theta = self._n * (lonr - self._clon)
        return rh * np.sin(theta), self._rho - rh * np.cos(theta), good

    def _inverse(self, x, y):
        sign = 1.0 if self._n >= 0 else -1.0
        temp = self._rho - y
        rh = sign * np.sqrt(x * x + temp * temp)
        theta = np.where(rh != 0, np.arctan2(sign * x, sign * temp), 0.0)
        t = np.power(rh / (self._a * self._f), 1.0 / self._n)
        lat = np.where((rh != 0) | (self._n > 0), _phi2_compute(t, self._e), -HALFPI)
        lon = theta / self._n + self._clon
        return (self._finish_graphic_lat(lat), self._finish_lon(lon, wrap=False),
                np.ones(x.shape, bool))

    def _xy_range(self, r, min_lat, max_lat, min_lon, max_lon):
        r.check([min_lat, min_lat, max_lat, max_lat], [min_lon, max_lon, min_lon, max_lon])
        north = not (self._p2 < 0.0 or (self._p1 == self._p2 and self._p1 < 0.0))
        clon = self._clon * 180.0 / PI
        if self._west:
            clon = -clon
        fail = ProjectionError(f"{self.name}: cannot find the x/y range of lat "
                               f"[{min_lat}, {max_lat}] (a pole does not project)")
        pole_lat, edge_lat = (90.0, min_lat) if north else (-90.0, max_lat)
        pole = self._ground1(pole_lat, clon)
        edge = self._ground1(edge_lat, clon)
        if pole is None or edge is None:
            raise fail
        y = edge[1] + 2.0 * (pole[1] - edge[1])
        opposite = self._coord1(edge[0], y)
        if opposite is None:
            raise fail
        londiff = abs(clon - opposite[1]) / 2.0
        lon = clon - londiff
        for _ in range(3):
            if min_lon <= lon <= max_lon:
                r.check(edge_lat, lon)
            lon += londiff

    def _proj4(self, gdal):
        size, a, b = self._ellipsoid(gdal)
        p1 = self._param_lat("FirstStandardParallel", gdal)
        p2 = self._param_lat("SecondStandardParallel", gdal)
        return (f"+proj=lcc +lat_1={p1!r} +lat_2={p2!r} "
                f"+lat_0={self._param_lat('CenterLatitude', gdal)!r} "
                f"+lon_0={self._center_lon_east_deg()!r} {size}", a, b)


class PolarStereographic(MapProjection):
    """Polar stereographic on the ellipsoid, true scale at CenterLatitude."""

    name = "PolarStereographic"
    _required = ("CenterLongitude", "CenterLatitude")

    def _setup(self, m):
        clat = float(m["CenterLatitude"])
        if clat == 0:
            raise MapFileError("Mapping keyword CenterLatitude cannot be 0 for "
                               "PolarStereographic; use 90 or -90 (or a latitude of true "
                               "scale)")
        clat = self._graphic_deg(clat)
        self._clon = self._center_lon(m)
        self._clat = clat * PI / 180.0
        self._e4 = _e4_compute(self._e)
        self._sign = -1.0 if self._clat < 0.0 else 1.0
        self._mm = 0.0
        self._t = 0.0
        self._pole_flag = False
        if HALFPI - abs(self._clat) > DBL_EPSILON:
            self._pole_flag = True
            phi = self._sign * self._clat
            self._mm = _m_compute(math.sin(phi), math.cos(phi), self._e)
            self._t = float(_t_compute(np.float64(phi), np.float64(math.sin(phi)), self._e))
            if abs(self._t) < DBL_EPSILON:
                self._pole_flag = False

    def _true_scale_latitude(self):
        return self._clat * 180.0 / PI

    def _forward(self, lat, lon):
        lonr = self._lon_rad(lon)
        latr = self._graphic_lat_rad(lat)
        lam = self._sign * (lonr - self._clon)
        phi = self._sign * latr
        t = _t_compute(phi, np.sin(phi), self._e)
        if self._pole_flag:
            dist = self._a * self._mm * t / self._t
        else:
            dist = self._a * 2.0 * t / self._e4
        x = self._sign * dist * np.sin(lam)
        y = -(self._sign * dist * np.cos(lam))
        # So that the opposite pole is not projected (as ISIS).
        good = ~_fuzzy_equal(lat * self._sign, -90.0)
        return x, y, good

    def _inverse(self, x, y):
        east = self._sign * x
        north = self._sign * y
        dist = np.sqrt(east * east + north * north)
        if self._pole_flag:
            t = dist * self._t / (self._mm * self._a)
        else:
            t = dist * self._e4 / (2.0 * self._a)
        lat = self._sign * _phi2_compute(t, self._e)
        good = ~(np.abs(lat) > HALFPI)
        lon = np.where(dist == 0.0, self._sign * self._clon,
                       self._sign * np.arctan2(east, -north) + self._clon)
        return self._finish_graphic_lat(lat), self._finish_lon(lon, wrap=True), good

    def _xy_range(self, r, min_lat, max_lat, min_lon, max_lon):
        self._corners(r, min_lat, max_lat, min_lon, max_lon)
        lon1 = self._clon * 180.0 / PI
        if self._west:
            lon1 *= -1.0
        while lon1 > min_lon:
            lon1 -= 90.0
        while lon1 < min_lon:
            lon1 += 90.0
        while lon1 <= max_lon:
            r.check([min_lat, max_lat], [lon1, lon1])
            lon1 += 90.0

    def _proj4(self, gdal):
        lat0 = 90.0 if self._sign > 0 else -90.0
        # GDAL: a sphere of the polar radius for planetocentric polar stereographic.
        size, a, b = self._ellipsoid(gdal, sphere=self._b)
        return (f"+proj=stere +lat_0={lat0!r} +lat_ts={self._param_lat('CenterLatitude', gdal)!r} "
                f"+lon_0={self._center_lon_east_deg()!r} {size}", a, b)


# ---------------------------------------------------------------------------------------
# Azimuthal projections
# ---------------------------------------------------------------------------------------

class Orthographic(MapProjection):
    """Orthographic on a sphere of radius a, planetographic latitudes (as ISIS)."""

    name = "Orthographic"
    _required = ("CenterLongitude", "CenterLatitude")

    def _setup(self, m):
        clon = float(m["CenterLongitude"])
        if clon < -360.0 or clon > 360.0:
            raise MapFileError(f"Mapping keyword CenterLongitude = {clon} must be within "
                               "[-360, 360] for Orthographic")
        clat = self._graphic_deg(float(m["CenterLatitude"]))
        self._clon = self._center_lon(m)
        self._clat = clat * PI / 180.0
        self._sinph0 = math.sin(self._clat)
        self._cosph0 = math.cos(self._clat)

    def _true_scale_latitude(self):
        return self._clat * 180.0 / PI

    def _forward(self, lat, lon):
        lonr = self._lon_rad(lon)
        latr = self._graphic_lat_rad(lat)
        dlon = lonr - self._clon
        sinphi, cosphi, coslon = np.sin(latr), np.cos(latr), np.cos(dlon)
        g = self._sinph0 * sinphi + self._cosph0 * cosphi * coslon
        good = ~((g <= 0.0) & (np.abs(g) > 1.0e-10))
        x = self._a * cosphi * np.sin(dlon)
        y = self._a * (self._cosph0 * sinphi - self._sinph0 * cosphi * coslon)
        return x, y, good

    def _inverse(self, x, y):
        eps = 1.0e-10
        rho = np.sqrt(x * x + y * y)
        good = ~(rho > self._a)
        con = np.clip(rho / self._a, -1.0, 1.0)
        z = np.arcsin(con)
        sinz, cosz = np.sin(z), np.cos(z)
        con = np.clip(cosz * self._sinph0 + y * sinz * self._cosph0 / rho, -1.0, 1.0)
        lat = np.arcsin(con)
        lon = np.full(x.shape, self._clon)
        if abs(abs(self._clat) - HALFPI) <= eps:
            if self._clat >= 0.0:
                lon = lon + np.arctan2(x, -y)
            else:
                lon = lon + np.arctan2(x, y)
        else:
            con = cosz - self._sinph0 * np.sin(lat)
            add = (np.abs(con) >= eps) | (np.abs(x) >= eps)
            lon = np.where(add, lon + np.arctan2(x * sinz * self._cosph0, con * rho), lon)
        centre = np.abs(rho) <= eps
        lat = np.where(centre, self._clat, lat)
        lon = np.where(centre, self._clon, lon)
        return self._finish_graphic_lat(lat), self._finish_lon(lon, wrap=True), good

    def _clamped_range(self, min_lat: float, max_lat: float, min_lon: float,
                       max_lon: float) -> tuple[float, float]:
        """The constructor's restriction of the latitude range to the visible hemisphere."""
        s0, c0 = self._sinph0, self._cosph0
        if s0 * math.sin(min_lat * PI / 180.0) + c0 * math.cos(min_lat * PI / 180.0) < 1e-10:
            new_min = math.atan2(-c0, s0) * 180.0 / PI
            if new_min > min_lat:
                min_lat = new_min
        if max_lon - min_lon > 360.0:
            raise ProjectionError("Orthographic: the longitude range cannot exceed 360 degrees")
        if s0 * math.sin(max_lat * PI / 180.0) + c0 * math.cos(max_lat * PI / 180.0) < 1e-10:
            # ISIS multiplies by 180.8 / PI here; reproduced so that ranges match cam2map.
            new_max = math.atan2(-c0, s0) * 180.8 / PI
            if min_lat < new_max < max_lat:
                max_lat = new_max
        return min_lat, max_lat

    def _xy_range(self, r, min_lat, max_lat, min_lon, max_lon):
        min_lat, max_lat = self._clamped_range(min_lat, max_lat, min_lon, max_lon)
        adj_min = float(to_360_domain(min_lon))
        adj_max = float(to_360_domain(max_lon))
        corrected = False
        if adj_min >= adj_max:
            adj_min -= 360.0
            corrected = True
        self._corners(r, min_lat, max_lat, min_lon, max_lon)
        _walk_edges(r, min_lat, max_lat, min_lon, max_lon)
        angles = _accumulate(0.0, 0.01, 360.0)
        x = self._a * np.cos(angles * PI / 180.0)
        y = self._a * np.sin(angles * PI / 180.0)
        lat, lon = self.to_latlon(x, y)
        ok = np.isfinite(lat)
        adj = to_360_domain(np.where(ok, lon, 0.0))
        if corrected:
            adj = np.where(adj > float(to_360_domain(min_lon)), adj - 360.0, adj)
        keep = ok & (lat <= max_lat) & (adj <= adj_max) & (lat >= min_lat) & (adj >= adj_min)
        if keep.any():
            r.add(x[keep], y[keep])
            r.check(lat[keep], adj[keep])

    def _proj4(self, gdal):
        clat = self._param_lat("CenterLatitude", gdal)
        return (f"+proj=ortho +lat_0={clat!r} +lon_0={self._center_lon_east_deg()!r} "
                f"+R={self._a!r}", self._a, self._a)


def _accumulate(start: float, step: float, stop: float) -> np.ndarray:
    """``for (v = start; v <= stop; v += step)`` with the same rounding as the C loop."""
    n = int(math.floor((stop - start) / step)) + 3
    vals = np.add.accumulate(np.concatenate(([start], np.full(n, step))))
    return vals[vals <= stop]


def _walk_edges(r: _XYRange, min_lat: float, max_lat: float, min_lon: float,
                max_lon: float) -> None:
    """The 0.01-degree walks along the edges of the range (Orthographic::XYRange)."""
    lats = _accumulate(min_lat, 0.01, max_lat)
    r.check(np.concatenate((lats, lats)),
            np.concatenate((np.full(lats.size, min_lon), np.full(lats.size, max_lon))))
    lons = _accumulate(min_lon, 0.01, max_lon)
    r.check(np.concatenate((np.full(lons.size, min_lat), np.full(lons.size, max_lat))),
            np.concatenate((lons, lons)))


class PointPerspective(MapProjection):
    """Vertical near-side perspective from Distance km above the surface (sphere a)."""

    name = "PointPerspective"
    _required = ("CenterLongitude", "CenterLatitude", "Distance")

    def _setup(self, m):
        clat = self._graphic_deg(float(m["CenterLatitude"]))
        self._clon = self._center_lon(m)
        self._clat = clat * PI / 180.0
        self._sinph0 = math.sin(self._clat)
        self._cosph0 = math.cos(self._clat)
        self._distance = float(m["Distance"]) * 1000.0
        self._p = 1.0 + self._distance / self._a

    def _true_scale_latitude(self):
        return self._clat * 180.0 / PI

    def _forward(self, lat, lon):
        lonr = self._lon_rad(lon)
        latr = self._graphic_lat_rad(lat)
        dlon = lonr - self._clon
        sinphi, cosphi, coslon = np.sin(latr), np.cos(latr), np.cos(dlon)
        g = self._sinph0 * sinphi + self._cosph0 * cosphi * coslon
        good = ~(g < 1.0 / self._p)
        ksp = (self._p - 1.0) / (self._p - g)
        x = self._a * ksp * cosphi * np.sin(dlon)
        y = self._a * ksp * (self._cosph0 * sinphi - self._sinph0 * cosphi * coslon)
        # ISIS's limit radius is a * sqrt((P + 1) / (P + 1)), i.e. a; reproduced.
        good &= ~(np.sqrt(x * x + y * y) > self._a)
        return x, y, good

    def _inverse(self, x, y):
        eps = 1.0e-10
        p = self._p
        rho = np.sqrt(x * x + y * y)
        rp = rho / self._a
        con = p - 1.0
        com = p + 1.0
        good = ~(rp > math.sqrt(con / com))
        sinz = np.where(rp <= eps, 0.0,
                        (p - np.sqrt(1.0 - rp * rp * com / con)) / (con / rp + rp / con))
        z = np.arcsin(sinz)
        sinz, cosz = np.sin(z), np.cos(z)
        c2 = np.clip(cosz * self._sinph0 + y * sinz * self._cosph0 / rho, -1.0, 1.0)
        lat = np.arcsin(c2)
        lon = np.full(x.shape, self._clon)
        if abs(abs(self._clat) - HALFPI) <= eps:
            if self._clat >= 0.0:
                lon = lon + np.arctan2(x, -y)
            else:
                lon = lon + np.arctan2(-x, y)
        else:
            c3 = cosz - self._sinph0 * np.sin(lat)
            add = (np.abs(c3) >= eps) | (np.abs(x) >= eps)
            lon = np.where(add, lon + np.arctan2(x * sinz * self._cosph0, c3 * rho), lon)
        centre = np.abs(rho) <= eps
        lat = np.where(centre, self._clat, lat)
        lon = np.where(centre, self._clon, lon)
        return self._finish_graphic_lat(lat), self._finish_lon(lon, wrap=True), good

    def _xy_range(self, r, min_lat, max_lat, min_lon, max_lon):
        radius = self._a * math.sqrt((self._p - 1.0) / (self._p + 1.0))
        r.add([-radius, radius], [-radius, radius])

    def _proj4(self, gdal):
        # ISIS's Distance is the height above the surface (P = 1 + Distance / a); GDAL
        # 3.x reads it as the distance from the centre, which does not match ISIS's x/y.
        clat = self._param_lat("CenterLatitude", gdal)
        return (f"+proj=nsper +h={self._distance!r} +lat_0={clat!r} "
                f"+lon_0={self._center_lon_east_deg()!r} +R={self._a!r}", self._a, self._a)


class LambertAzimuthalEqualArea(MapProjection):
    """Lambert azimuthal equal-area (Snyder), sphere or ellipsoid as ISIS decides."""

    name = "LambertAzimuthalEqualArea"
    _required = ("CenterLongitude", "CenterLatitude")

    def _setup(self, m):
        clon = float(m["CenterLongitude"])
        clat = float(m["CenterLatitude"])
        if abs(clon) > 360.0:
            raise MapFileError(f"Mapping keyword CenterLongitude = {clon} is outside "
                               "[-360, 360]")
        if abs(clat) > 90.0:
            raise MapFileError(f"Mapping keyword CenterLatitude = {clat} is outside [-90, 90]")
        clat = self._graphic_deg(clat)
        if self._west:
            clon = -clon
        self._lambda0 = clon * PI / 180.0
        phi1 = clat * PI / 180.0
        e = self._e
        self._spherical = bool(_fuzzy_equal(0.0, e)) or e == 0.0
        self._north = bool(_fuzzy_equal(HALFPI, phi1))
        self._south = bool(_fuzzy_equal(-HALFPI, phi1))
        self._equatorial = phi1 == 0.0
        if self._north:
            phi1 = HALFPI
        if self._south:
            phi1 = -HALFPI
        self._phi1 = phi1
        self._sin1 = math.sin(clat * PI / 180.0)
        self._cos1 = math.cos(clat * PI / 180.0)
        if self._spherical:
            self._e_used = 0.0
            return
        self._e_used = e
        self._qp = 1 - (1 - e * e) / (2 * e) * math.log((1 - e) / (1 + e))
        if not (self._north or self._south):
            q1 = float(_q_compute(self._sin1, e))
            m1 = float(_m_compute(self._sin1, self._cos1, e))
            self._beta1 = math.asin(q1 / self._qp)
            self._sinb1 = math.sin(self._beta1)
            self._cosb1 = math.cos(self._beta1)
            self._rq = self._a * math.sqrt(self._qp / 2)
            self._d = self._a * m1 / (self._rq * self._cosb1)

    def _true_scale_latitude(self):
        return self._phi1 * 180.0 / PI

    def _forward(self, lat, lon):
        good = ~(((np.abs(lat) - 90.0) > DBL_EPSILON) & ~_fuzzy_equal(90.0, np.abs(lat)))
        phi = lat * PI / 180.0
        lam = lon * PI / 180.0
        phi = np.where((lat > 90.0) & _fuzzy_equal(90.0, lat), HALFPI, phi)
        phi = np.where((lat < -90.0) & _fuzzy_equal(-90.0, lat), -HALFPI, phi)
        if self._west:
            lam = -lam
        if self._ocentric:
            # ISIS passes the latitude in RADIANS to ToPlanetographic (which expects
            # degrees); reproduced so that grids match cam2map. Only ellipsoids notice.
            phi = to_planetographic(phi, self._a, self._b)
        sinphi, cosphi = np.sin(phi), np.cos(phi)
        dl = lam - self._lambda0
        sdl, cdl = np.sin(dl), np.cos(dl)
        a = self._a
        if not self._spherical:
            return self._forward_ellipsoid(phi, sinphi, cosphi, sdl, cdl, good)
        if self._north:
            s = np.sin(PI / 4 - phi / 2)
            return 2 * a * s * sdl, -2 * a * s * cdl, good
        if self._south:
            c = np.cos(PI / 4 - phi / 2)
            return 2 * a * c * sdl, 2 * a * c * cdl, good
        antipode = (_fuzzy_equal(-self._phi1, phi) & (np.abs(np.fmod(dl, PI)) < DBL_EPSILON)
                    & (np.abs(np.fmod(dl, 2 * PI)) > DBL_EPSILON))
        if self._equatorial:
            trig = cosphi * cdl
        else:
            trig = self._sin1 * sinphi + self._cos1 * cosphi * cdl
        good = good & ~antipode & ~_fuzzy_equal(-1.0, trig)
        kp = np.sqrt(2 / (1 + trig))
        x = a * kp * cosphi * sdl
        if self._equatorial:
            y = a * kp * sinphi
        else:
            y = a * kp * (self._cos1 * sinphi - self._sin1 * cosphi * cdl)
        return x, y, good

    def _forward_ellipsoid(self, phi, sinphi, cosphi, sdl, cdl, good):
        e, a = self._e_used, self._a
        q = _q_compute(sinphi, e)
        q = np.where(_fuzzy_equal(PI / 2, phi), self._qp, q)
        q = np.where(_fuzzy_equal(-PI / 2, phi), -self._qp, q)
        if self._north:
            rho = a * np.sqrt(self._qp - q)
            return rho * sdl, -1.0 * rho * cdl, good
        if self._south:
            rho = a * np.sqrt(self._qp + q)
            return rho * sdl, rho * cdl, good
        beta = np.arcsin(q / self._qp)
        sb, cb = np.sin(beta), np.cos(beta)
        if self._equatorial:
            trig = cb * cdl
            good = good & ~_fuzzy_equal(-1.0, trig)
            den = 1 + trig
            return (a * cb * sdl * np.sqrt(2 / den),
                    (self._rq * self._rq / a) * sb * np.sqrt(2 / den), good)
        trig = self._sinb1 * sb + self._cosb1 * cb * cdl
        good = good & ~_fuzzy_equal(-1.0, trig)
        kp = np.sqrt(2 / (1 + trig))
        big_b = self._rq * kp
        x = big_b * self._d * cb * sdl
        y = (big_b / self._d) * (self._cosb1 * sb - self._sinb1 * cb * cdl)
        return x, y, good

    def _inverse(self, x, y):
        if not self._spherical:
            return self._inverse_ellipsoid(x, y)
        big_r = self._a
        rho = np.sqrt(x * x + y * y)
        ratio = np.abs(rho / (2 * big_r))
        good = ~(ratio > 1 + DBL_EPSILON)
        rho = np.where(ratio > 1, 2 * big_r, rho)
        c = 2 * np.arcsin(rho / (2 * big_r))
        sc, cc = np.sin(c), np.cos(c)
        arg = cc * self._sin1 + y * sc * self._cos1 / rho
        good &= ~(np.abs(arg) > 1)
        phi = np.arcsin(arg)
        if self._north:
            lam = self._lambda0 + np.arctan2(x, -y)
        elif self._south:
            lam = self._lambda0 + np.arctan2(x, y)
        else:
            lam = self._lambda0 + np.arctan2(x * sc, rho * self._cos1 * cc
                                             - y * self._sin1 * sc)
        centre = rho < DBL_EPSILON
        phi = np.where(centre, self._phi1, phi)
        lam = np.where(centre, self._lambda0, lam)
        good |= centre
        return self._finish_laea(phi, lam, good)

    def _inverse_ellipsoid(self, x, y):
        e, a = self._e_used, self._a
        rho = np.sqrt(x * x + y * y)
        good = np.ones(x.shape, bool)
        if self._north:
            q = self._qp - (rho * rho / (a * a))
            lam = self._lambda0 + np.arctan2(x, -y)
        elif self._south:
            q = -1.0 * (self._qp - (rho * rho / (a * a)))
            lam = self._lambda0 + np.arctan2(x, y)
        else:
            xd = x / self._d
            dy = self._d * y
            rho = np.sqrt(xd * xd + dy * dy)
            good = ~(np.abs(rho) > abs(2 * self._rq))
            ce = 2 * np.arcsin(rho / (2 * self._rq))
            sce, cce = np.sin(ce), np.cos(ce)
            q = self._qp * (cce * self._sinb1 + self._d * y * sce * self._cosb1 / rho)
            lam = self._lambda0 + np.arctan2(
                x * sce, self._d * rho * self._cosb1 * cce
                - self._d * self._d * y * self._sinb1 * sce)
            centre = rho < DBL_EPSILON
            q = np.where(centre, self._qp * self._sinb1, q)
            lam = np.where(centre, self._lambda0, lam)
        at_pole = _fuzzy_equal(np.abs(q), abs(self._qp))
        good &= at_pole | ~(np.abs(q) > 2)
        phi = np.arcsin(np.clip(q / 2, -1.0, 1.0))
        old = phi.copy()
        active = ~at_pole & good
        done = np.zeros(phi.shape, bool)
        for _ in range(101):
            if not active.any():
                break
            sp = np.sin(phi)
            esp = e * sp
            cp = np.cos(phi)
            om = 1 - esp * esp
            new = phi + om * om / (2 * cp) * (q / (1 - e * e) - sp / om
                                              + np.log((1 - esp) / (1 + esp)) / (2 * e))
            phi = np.where(active, new, phi)
            conv = active & (np.abs(old - phi) < 1e-10)
            done |= conv
            active &= ~conv
            old = phi.copy()
        good &= at_pole | done
        phi = np.where(at_pole, np.copysign(HALFPI, q), phi)
        return self._finish_laea(phi, lam, good)

    def _finish_laea(self, phi, lam, good):
        lon = lam * 180.0 / PI
        if self._west:
            lon = -lon
        lon = to_180_domain(lon) if self._domain == 180 else to_360_domain(lon)
        lat = phi * 180.0 / PI
        if self._ocentric:
            lat = to_planetocentric(lat, self._a, self._b)
        return lat, lon, good

    def _check_range(self, min_lat, max_lat, min_lon, max_lon):
        """The constructor's range checks of ISIS (they need the ground range)."""
        clon = self._lambda0 * 180.0 / PI
        if abs(min_lon - clon) > 360.0 or abs(max_lon - clon) > 360.0 or (
                max_lon - min_lon > 360.0):
            raise ProjectionError(f"{self.name}: longitude range [{min_lon}, {max_lon}] is "
                                  "invalid; at most 360 degrees wide and within 360 degrees "
                                  "of CenterLongitude")
        clat = self._phi1 * 180.0 / PI
        if not (self._north or self._south) and min_lat <= -clat <= max_lat and (
                min_lon <= clon - 180 <= max_lon or min_lon <= clon + 180 <= max_lon):
            raise ProjectionError(f"{self.name}: the range contains the antipode of the "
                                  "centre, which a non-polar LAEA cannot project; narrow it")

    def _xy_range(self, r, min_lat, max_lat, min_lon, max_lon):
        self._check_range(min_lat, max_lat, min_lon, max_lon)
        if ((self._north and bool(_fuzzy_equal(-90.0, min_lat)))
                or (self._south and bool(_fuzzy_equal(90.0, max_lat)))):
            a, b, e = self._a, self._b, self._e_used
            big = 2 * a if self._spherical else math.sqrt(
                2 * a * a + b * b * math.log((1 + e) / (1 - e)) / e)
            r.add([-big, big], [-big, big])
            return
        if self._north or self._south:
            self._corners(r, min_lat, max_lat, min_lon, max_lon)
            clon = self._lambda0 * 180.0 / PI
            if self._west:
                clon = -clon
            lon = clon
            while lon < clon + 360:
                self._check_longitude(r, lon, min_lat, max_lat, min_lon, max_lon)
                lon += 90
            return
        _oblique_xy_range(self, r, min_lat, max_lat, min_lon, max_lon)
        limit = 2 * _local_radius(-self._phi1 * 180 / PI, self._a, self._b)
        # ISIS clamps min_x twice and never min_y; reproduced.
        r.min_x = max(r.min_x, -limit)
        r.max_x = min(r.max_x, limit)
        r.max_y = min(r.max_y, limit)

    def _check_longitude(self, r, lon, min_lat, max_lat, min_lon, max_lon):
        clat = self._phi1 * 180.0 / PI
        inner, outer = (max_lat, min_lat) if self._north else (min_lat, max_lat)
        adj = float(to_360_domain(lon))
        amin = float(to_360_domain(min_lon))
        amax = float(to_360_domain(max_lon))
        if amin > amax:
            if adj > amin:
                adj -= 360
            amin -= 360
        if amin <= adj <= amax:
            r.check(outer, lon)
            return
        dmin = abs(amin - adj)
        dmax = abs(amax - adj)
        if dmin >= 180:
            dmin = abs(360 - dmin)
        if dmax >= 180:
            dmax = abs(360 - dmax)
        nearest = min_lon if dmin < dmax else max_lon
        if dmin <= 90 + DBL_EPSILON or dmax <= 90 + DBL_EPSILON:
            r.check(outer, nearest)
        elif bool(_fuzzy_equal(max_lat, clat)):
            r.check(clat, lon)
        else:
            r.check(inner, nearest)

    def _proj4(self, gdal):
        clat = self._phi1 * 180.0 / PI
        clon = self._lambda0 * 180.0 / PI
        if self._spherical:
            return (f"+proj=laea +lat_0={clat!r} +lon_0={clon!r} +R={self._a!r}",
                    self._a, self._a)
        return (f"+proj=laea +lat_0={clat!r} +lon_0={clon!r} +a={self._a!r} +b={self._b!r}",
                self._a, self._b)


# ---------------------------------------------------------------------------------------
# TProjection::xyRangeOblique: ISIS's boundary search, reproduced step by step
# ---------------------------------------------------------------------------------------

class _Search:
    """The stateful SetGround/XCoord/YCoord sequence of TProjection's search methods."""

    def __init__(self, proj: MapProjection) -> None:
        self.proj = proj
        self.good = False
        self.x = 0.0
        self.y = 0.0
        self.special_lat: list[float] = []
        self.special_lon: list[float] = []
        self.tolerance = proj._pixres / 2

    def set_ground(self, variable: float, const: float, variable_is_lat: bool) -> None:
        lat, lon = (variable, const) if variable_is_lat else (const, variable)
        xy = self.proj._ground1(lat, lon)
        self.good = xy is not None
        if xy is not None:
            self.x, self.y = xy

    def find_extreme(self, lo: float, hi: float, const: float, search_x: bool,
                     search_lon: bool, find_min: bool
                     ) -> tuple[float, float, float | None, float | None, float | None,
                                float | None]:
        if not search_lon and abs(abs(const) - 90.0) < DBL_EPSILON:
            # ISIS leaves maxBorderX unset here; x is constant along a pole anyway.
            self.set_ground(lo, const, search_lon)
            return lo, hi, self.x, self.y, self.x, self.y
        step = (hi - lo) / 10.0
        loop_end = hi + step / 2.0
        curr = lo
        self.set_ground(lo, const, search_lon)
        if not self.good:
            while not self.good and curr <= loop_end:
                curr += step
                if search_lon and curr - 90.0 > DBL_EPSILON:
                    curr = 90.0
                self.set_ground(curr, const, search_lon)
            if not self.good:
                return lo, hi, None, None, None, None
        b1 = b2 = b3 = curr
        v1 = self.x if search_x else self.y
        extreme = v1
        eb1 = eb3 = lo
        while curr <= loop_end:
            if search_lon and curr - 90.0 > DBL_EPSILON:
                curr = 90.0
            curr += step
            self.set_ground(curr, const, search_lon)
            if not self.good:
                continue
            b3, b2, b1 = b2, b1, curr
            v2 = v1
            v1 = self.x if search_x else self.y
            if (find_min and v2 < extreme) or (not find_min and v2 > extreme):
                extreme = v2
                eb3, eb1 = b3, b1
        lo = eb3
        if eb1 <= hi:
            hi = eb1
        self.set_ground(lo, const, search_lon)
        min_x, min_y = self.x, self.y
        self.set_ground(hi, const, search_lon)
        return lo, hi, min_x, min_y, self.x, self.y

    def do_search(self, lo: float, hi: float, const: float, search_x: bool,
                  search_lon: bool, find_min: bool) -> float:
        attempts = 0
        while True:
            lo, hi, mnx, mny, mxx, mxy = self.find_extreme(lo, hi, const, search_x,
                                                           search_lon, find_min)
            if mnx is None and mxx is None and mny is None and mxy is None:
                attempts = DBL_DIG
            else:
                attempts += 1
            def _far(p: float | None, q: float | None) -> bool:
                if p is None or q is None:
                    return True
                return abs(p - q) > self.tolerance
            if not ((_far(mnx, mxx) or _far(mny, mxy)) and attempts < DBL_DIG):
                break
        if attempts >= DBL_DIG:
            (self.special_lat if search_lon else self.special_lon).append(lo)
        pick: Callable[..., float] = min if find_min else max
        vals = [v for v in ((mnx, mxx) if search_x else (mny, mxy)) if v is not None]
        return pick(vals) if vals else (DBL_MAX if find_min else -DBL_MAX)


def _oblique_xy_range(proj: MapProjection, r: _XYRange, min_lat: float, max_lat: float,
                      min_lon: float, max_lon: float) -> None:
    s = _Search(proj)
    lat_edges = ((min_lat, max_lat, min_lon), (min_lat, max_lat, max_lon))
    lon_edges = ((min_lon, max_lon, min_lat), (min_lon, max_lon, max_lat))
    for find_min in (True, False):
        pick = min if find_min else max
        found_x = [s.do_search(lo, hi, c, True, True, find_min) for lo, hi, c in lat_edges]
        found_y = [s.do_search(lo, hi, c, False, True, find_min) for lo, hi, c in lat_edges]
        found_x += [s.do_search(lo, hi, c, True, False, find_min) for lo, hi, c in lon_edges]
        found_y += [s.do_search(lo, hi, c, False, False, find_min) for lo, hi, c in lon_edges]
        if find_min:
            r.min_x, r.min_y = pick(found_x), pick(found_y)
        else:
            r.max_x, r.max_y = pick(found_x), pick(found_y)
    for lat in list(s.special_lat):
        r.min_x = min(r.min_x, s.do_search(min_lon, max_lon, lat, True, False, True))
        r.min_y = min(r.min_y, s.do_search(min_lon, max_lon, lat, False, False, True))
        r.max_x = max(r.max_x, s.do_search(min_lon, max_lon, lat, True, False, False))
        r.max_y = max(r.max_y, s.do_search(min_lon, max_lon, lat, False, False, False))
    for lon in list(s.special_lon):
        r.min_x = min(r.min_x, s.do_search(min_lat, max_lat, lon, True, True, True))
        r.min_y = min(r.min_y, s.do_search(min_lat, max_lat, lon, False, True, True))
        r.max_x = max(r.max_x, s.do_search(min_lat, max_lat, lon, True, True, False))
        r.max_y = max(r.max_y, s.do_search(min_lat, max_lat, lon, False, True, False))


# ---------------------------------------------------------------------------------------
# Factory and CRS
# ---------------------------------------------------------------------------------------

_CLASSES: dict[str, type[MapProjection]] = {
    cls.name: cls for cls in (
        Equirectangular, Sinusoidal, SimpleCylindrical, PolarStereographic, Orthographic,
        Mercator, TransverseMercator, LambertConformal, LambertAzimuthalEqualArea,
        PointPerspective, ObliqueCylindrical)
}
SUPPORTED_PROJECTIONS: tuple[str, ...] = tuple(_CLASSES)


def canonical_projection_name(name: str) -> str:
    """ISIS's spelling of a projection name (case-insensitive); unknown names unchanged."""
    for known in SUPPORTED_PROJECTIONS:
        if known.lower() == str(name).strip().lower():
            return known
    return str(name).strip()


def _fill_defaults(cls: type[MapProjection], m: dict[str, Any]) -> dict[str, Any]:
    """ISIS's allowDefaults: centres from the middle of the Min/Max range keywords."""
    out = dict(m)
    have_range = all(k in m for k in ("MinimumLatitude", "MaximumLatitude",
                                       "MinimumLongitude", "MaximumLongitude"))
    if have_range:
        mid_lat = (m["MinimumLatitude"] + m["MaximumLatitude"]) / 2.0
        mid_lon = (m["MinimumLongitude"] + m["MaximumLongitude"]) / 2.0
        if "CenterLongitude" in cls._required and cls is not ObliqueCylindrical:
            out.setdefault("CenterLongitude", mid_lon)
        if "CenterLatitude" in cls._required:
            if cls is PolarStereographic:
                out.setdefault("CenterLatitude", 90.0 if mid_lat > 0.0 else -90.0)
            else:
                out.setdefault("CenterLatitude", mid_lat)
    if cls is TransverseMercator:
        out.setdefault("ScaleFactor", 1.0)
    return out


def projection_from_mapping(mapping: Mapping[str, Any], allow_defaults: bool = False
                            ) -> MapProjection:
    """Build the projection a Mapping group describes.

    ``allow_defaults`` fills centre keywords from the Minimum/Maximum range keywords
    (and ScaleFactor 1) as ISIS does; otherwise a missing keyword is a
    :class:`MapFileError` naming it. Unknown projections raise :class:`ProjectionError`.
    """
    m = normalise_mapping(mapping)
    name = m.get("ProjectionName")
    if name is None:
        raise MapFileError("Mapping keyword ProjectionName is missing; add it to the map file")
    cls = _CLASSES.get(name)
    if cls is None:
        raise ProjectionError(f"projection {name!r} is not supported; use one of "
                              f"{', '.join(SUPPORTED_PROJECTIONS)}")
    if allow_defaults:
        m = _fill_defaults(cls, m)
    return cls(m)


@lru_cache(maxsize=64)
def _iau_geodetic(target: str, a: float, b: float) -> tuple[str, str] | None:
    """The IAU_2015 geographic CRS of a body whose ellipsoid has exactly radii a, b.

    Only CRSs with an east-positive longitude axis qualify: the planetographic IAU
    CRSs of prograde bodies count longitude westward, which GDAL does not expect.
    """
    from pyproj import CRS
    from pyproj.database import query_crs_info
    from pyproj.enums import PJType

    prefix = f"{target.strip().lower()} (2015)"
    for info in query_crs_info(auth_name="IAU_2015", pj_types=PJType.GEOGRAPHIC_2D_CRS):
        if not info.name.lower().startswith(prefix):
            continue
        crs = CRS.from_authority("IAU_2015", info.code)
        ell = crs.ellipsoid
        if ell is None:
            continue
        if (abs(ell.semi_major_metre - a) <= 1e-6 * a
                and abs(ell.semi_minor_metre - b) <= 1e-6 * a):
            if any(ax.direction == "west" for ax in crs.axis_info):
                return "datum", info.code
            return "IAU_2015", info.code
    return None


def _build_crs(proj4: str, target: Any, a: float, b: float, projection: str) -> Any:
    from pyproj import CRS
    from pyproj.crs import GeographicCRS, ProjectedCRS
    from pyproj.crs.coordinate_system import Ellipsoidal2DCS
    from pyproj.crs.datum import CustomDatum, CustomEllipsoid

    body = str(target).strip().title() if target else "Unknown"
    code = _iau_geodetic(body, a, b) if target else None
    if code is not None and code[0] == "IAU_2015":
        base = CRS.from_authority(*code)
    elif code is not None:
        # Keep the IAU datum (and its identifier) but count longitude eastward.
        iau = CRS.from_authority("IAU_2015", code[1])
        base = GeographicCRS(name=f"{iau.datum.name} / Ographic, east",
                             datum=iau.datum, ellipsoidal_cs=Ellipsoidal2DCS())
    else:
        ellipsoid = CustomEllipsoid(name=body, semi_major_axis=a, semi_minor_axis=b)
        base = GeographicCRS(name=f"GCS_{body}",
                             datum=CustomDatum(name=f"D_{body}", ellipsoid=ellipsoid))
    conversion = CRS.from_proj4(proj4 + " +units=m +no_defs +type=crs").coordinate_operation
    return ProjectedCRS(conversion=conversion, geodetic_crs=base,
                        name=f"{body} {projection}")
