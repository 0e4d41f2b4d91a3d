"""ISIS's TProjection: conventions, conversions, Snyder helpers and the projection base class.

Latitudes/longitudes are degrees in a Mapping group's conventions unless a name says
otherwise; x/y are projection metres. The projections themselves live in
``cylindrical``, ``conformal`` and ``azimuthal``; the factory in ``registry``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import cached_property
from typing import Any

import numpy as np

from ..errors import MapFileError, ProjectionError
from .crs import build_crs, local_crs
from .mapfile import update_mapping

__all__ = [
    "MapProjection",
    "XYRange",
    "to_planetographic",
    "to_planetocentric",
    "to_360_domain",
    "to_180_domain",
    "fuzzy_equal",
    "local_radius",
    "t_compute",
    "m_compute",
    "phi2_compute",
    "e4_compute",
    "q_compute",
    "require_keyword",
    "PI",
    "HALFPI",
    "DBL_EPSILON",
    "DBL_MAX",
    "DBL_DIG",
]


PI = math.pi
HALFPI = math.pi / 2.0
DBL_EPSILON = float(np.finfo(np.float64).eps)
DBL_MAX = float(np.finfo(np.float64).max)
DBL_DIG = 15

ArrayLike = Any


# ---------------------------------------------------------------------------------------
# Conversions shared by all projections (TProjection's static helpers)
# ---------------------------------------------------------------------------------------

def fuzzy_equal(p1: Any, p2: Any) -> Any:
    """Qt's qFuzzyCompare, which ISIS uses in several tests."""
    return np.abs(p1 - p2) * 1e12 <= np.minimum(np.abs(p1), np.abs(p2))


def to_planetographic(lat: ArrayLike, a: float, b: float) -> np.ndarray:
    """Planetocentric -> planetographic latitude in degrees (NaN beyond +-90)."""
    lat = np.asarray(lat, dtype=np.float64)
    lat = np.where(fuzzy_equal(np.abs(lat), 90.0), np.round(lat), lat)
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
    return np.where(fuzzy_equal(lon, 360.0), 360.0, lon - 360.0 * np.floor(lon / 360.0))


def to_360_domain(lon: ArrayLike) -> np.ndarray:
    """ISIS's To360Domain: values already in [0, 360] (or fuzzily 0/360) are kept."""
    lon = np.asarray(lon, dtype=np.float64)
    outside = (lon < 0.0) | (lon > 360.0)
    if not outside.any():  # the common case, without the fuzzy tests
        return lon.copy()
    outside &= ~fuzzy_equal(lon, 0.0) & ~fuzzy_equal(lon, 360.0)
    return np.where(outside, _force_360(lon), lon)


def to_180_domain(lon: ArrayLike) -> np.ndarray:
    """ISIS's To180Domain (Longitude::force180Domain)."""
    lon = _force_360(np.asarray(lon, dtype=np.float64))
    return np.where(lon > 180.0, lon - 360.0, lon)


def local_radius(lat_deg: float, a: float, c: float) -> float:
    """TProjection::LocalRadius: the ellipse radius at a latitude taken as given."""
    if a - c < DBL_EPSILON:
        return a
    lat = lat_deg * PI / 180.0
    return a * c / math.sqrt((c * math.cos(lat)) ** 2 + (a * math.sin(lat)) ** 2)


# ---------------------------------------------------------------------------------------
# Snyder helpers (TProjection::tCompute, mCompute, phi2Compute, e4Compute, qCompute)
# ---------------------------------------------------------------------------------------

def t_compute(phi: np.ndarray, sinphi: np.ndarray, e: float) -> np.ndarray:
    esin = e * sinphi
    den = np.power((1.0 - esin) / (1.0 + esin), 0.5 * e)
    t = np.tan(0.5 * (HALFPI - phi)) / den
    return np.where(HALFPI - np.abs(phi) < DBL_EPSILON, 0.0, t)


def m_compute(sinphi: Any, cosphi: Any, e: float) -> Any:
    esin = e * sinphi
    return cosphi / np.sqrt(1.0 - esin * esin)


def phi2_compute(t: np.ndarray, e: float) -> np.ndarray:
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


def e4_compute(e: float) -> float:
    return math.sqrt(math.pow(1.0 + e, 1.0 + e) * math.pow(1.0 - e, 1.0 - e))


def q_compute(sinphi: Any, e: float) -> Any:
    esin = e * sinphi
    return (1 - e * e) * (sinphi / (1 - esin * esin)
                          - 1 / (2 * e) * np.log((1 - esin) / (1 + esin)))


# ---------------------------------------------------------------------------------------
# Base class
# ---------------------------------------------------------------------------------------

def require_keyword(mapping: Mapping[str, Any], key: str, projection: str) -> Any:
    if key not in mapping:
        raise MapFileError(f"Mapping keyword {key} is missing: {projection} needs it; "
                           "add it to the map file")
    return mapping[key]


class XYRange:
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
    #: What ISIS's constructor puts in for a missing keyword when it may (allowDefaults):
    #: "lon" / "lat" the middle of the longitude / latitude range, or a number.
    _defaults: Mapping[str, str | float] = {}
    #: Why the GeoTIFF gets a local CRS, for projections PROJ has no equal of.
    _no_proj: str = ""

    def __init__(self, mapping: Mapping[str, Any]) -> None:
        m = dict(mapping)
        name = self.name
        a = float(require_keyword(m, "EquatorialRadius", name))
        b = float(require_keyword(m, "PolarRadius", name))
        if not (a > 0.0 and b > 0.0):
            raise MapFileError(f"EquatorialRadius {a} and PolarRadius {b} must be > 0")
        if a < b:
            raise MapFileError(f"EquatorialRadius {a} must be >= PolarRadius {b}")
        lat_type = require_keyword(m, "LatitudeType", name)
        direction = require_keyword(m, "LongitudeDirection", name)
        domain = int(require_keyword(m, "LongitudeDomain", name))
        for key in self._required:
            require_keyword(m, key, name)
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

    @classmethod
    def isis_defaults(cls, m: Mapping[str, Any]) -> dict[str, float]:
        """The keywords ISIS's constructor fills in (allowDefaults) that ``m`` lacks.

        A middle of a range needs that range's Minimum/Maximum keywords; without them
        nothing is filled (and the projection then says which keyword is missing).
        """
        out: dict[str, float] = {}
        for key, how in cls._defaults.items():
            if key in m:
                continue
            if how in ("lon", "lat"):
                ends = ("MinimumLongitude", "MaximumLongitude") if how == "lon" else (
                    "MinimumLatitude", "MaximumLatitude")
                if all(k in m for k in ends):
                    out[key] = (float(m[ends[0]]) + float(m[ends[1]])) / 2.0
            else:
                out[key] = float(how)
        return out

    @classmethod
    def keywords_without_default(cls) -> tuple[str, ...]:
        """The keywords this projection needs that ISIS cannot put in by itself."""
        return tuple(k for k in cls._required if k not in cls._defaults)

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

    def _xy_range(self, r: XYRange, min_lat: float, max_lat: float, min_lon: float,
                  max_lon: float) -> None:
        raise NotImplementedError

    def _proj4(self, gdal: bool) -> tuple[str, float, float] | None:
        """A PROJ string of the conversion and the (a, b) of the base ellipsoid.

        ``gdal``: the parameters GDAL's ISIS3 driver derives from the label (it takes
        centre latitudes as written); otherwise the ones ISIS computes with. None when
        PROJ has no conversion equal to ISIS's formulas (``_no_proj`` says why).
        """
        return None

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
        r = XYRange(self)
        self._xy_range(r, min_lat, max_lat, min_lon, max_lon)
        return r.result(self.name)

    def _corners(self, r: XYRange, min_lat: float, max_lat: float, min_lon: float,
                 max_lon: float) -> None:
        r.check([min_lat, max_lat, min_lat, max_lat], [min_lon, min_lon, max_lon, max_lon])

    def _corners_and_equator(self, r: XYRange, min_lat: float, max_lat: float,
                             min_lon: float, max_lon: float) -> None:
        """The corners, and the range's ends on the equator when it crosses it."""
        self._corners(r, min_lat, max_lat, min_lon, max_lon)
        if min_lat < 0.0 < max_lat:
            r.check([0.0, 0.0], [min_lon, max_lon])

    def with_values(self, **keywords: Any) -> MapProjection:
        """A new projection of the same kind with Mapping keywords set (``None`` removes one).

        A different ProjectionName is a different projection: build it with
        ``projection_from_mapping``.
        """
        if "ProjectionName" in keywords:
            raise ProjectionError("with_values keeps the projection; use "
                                  "projection_from_mapping for another ProjectionName")
        return type(self)(update_mapping(self._mapping, **keywords))

    @cached_property
    def crs(self) -> Any:
        """The pyproj CRS GDAL's ISIS3 driver gives this Mapping group (body radii, IAU code).

        As GDAL: a sphere of radius a for Sinusoidal, SimpleCylindrical, Orthographic,
        PointPerspective and ObliqueCylindrical, of the CenterLatitude radius for
        Equirectangular, the ellipsoid for Planetographic Mercator, TransverseMercator,
        LambertConformal and PolarStereographic and a sphere (radius a; b for
        PolarStereographic) when they are Planetocentric. See :attr:`geometric_crs`.
        GDAL reads none of Robinson, Mollweide, LunarAzimuthalEqualArea and
        UpturnedEllipsoidTransverseAzimuthal: Mollweide is PROJ's moll on the sphere of
        radius a, a spherical UpturnedEllipsoidTransverseAzimuthal PROJ's equatorial
        stere; the others (and an ellipsoidal UpturnedEllipsoidTransverseAzimuthal) have
        no PROJ equal and get a local metric CRS whose remarks say so (docs/projections.md).
        """
        return self._build_crs(gdal=True)

    @cached_property
    def geometric_crs(self) -> Any:
        """A CRS whose PROJ transform of planetographic lat/lon gives ISIS's x/y.

        Equal to :attr:`crs` except for Planetocentric Mercator, TransverseMercator,
        LambertConformal, PolarStereographic (ISIS computes them on the ellipsoid),
        Orthographic and PointPerspective (ISIS converts CenterLatitude to planetographic).
        """
        return self._build_crs(gdal=False)

    def _build_crs(self, gdal: bool) -> Any:
        target = self._mapping.get("TargetName")
        found = self._proj4(gdal)
        if found is None:
            return local_crs(target, self.name, self._no_proj)
        proj4, a, b = found
        return build_crs(proj4, target, a, b, self.name)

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
