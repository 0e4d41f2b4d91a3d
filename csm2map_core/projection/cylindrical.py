"""Cylindrical ISIS projections on a sphere: Sinusoidal, SimpleCylindrical, Equirectangular,
ObliqueCylindrical (see ``base`` for conventions).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import MapFileError
from .base import (
    DBL_EPSILON,
    HALFPI,
    PI,
    MapProjection,
    local_radius,
    to_planetographic,
)
from .range_search import oblique_xy_range

__all__ = [
    "Sinusoidal",
    "SimpleCylindrical",
    "Equirectangular",
    "ObliqueCylindrical",
]


class Sinusoidal(MapProjection):
    """Sinusoidal on a sphere of the equatorial radius (ISIS Sinusoidal)."""

    name = "Sinusoidal"
    _required = ("CenterLongitude",)
    _defaults = {"CenterLongitude": "lon"}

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
        self._corners_and_equator(r, min_lat, max_lat, min_lon, max_lon)

    def _proj4(self, gdal):
        return f"+proj=sinu +lon_0={self._center_lon_east_deg()!r} +R={self._a!r}", self._a, self._a


class SimpleCylindrical(MapProjection):
    """Simple cylindrical (plate carree) on a sphere of the equatorial radius."""

    name = "SimpleCylindrical"
    _required = ("CenterLongitude",)
    _defaults = {"CenterLongitude": "lon"}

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
    _defaults = {"CenterLongitude": "lon", "CenterLatitude": "lat"}

    def _setup(self, m):
        self._clon = self._center_lon(m)
        clat = float(m["CenterLatitude"])
        # ISIS takes the radius at CenterLatitude as given (whatever its LatitudeType).
        self._r = local_radius(clat, self._a, self._b)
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
        oblique_xy_range(self, r, min_lat, max_lat, min_lon, max_lon)

    def _proj4(self, gdal):
        # PROJ's ob_tran with an eqc on the rotated sphere; the parameter mapping
        # (o_lon_p = 180 - PoleRotation, lon_0 = PoleLongitude + 180) was checked
        # numerically against the ISIS formulas (tests/test_projection.py).
        plat = self._plat * 180.0 / PI
        plon = self._plon * 180.0 / PI
        prot = self._prot * 180.0 / PI
        return (f"+proj=ob_tran +o_proj=eqc +o_lat_p={plat!r} +o_lon_p={180.0 - prot!r} "
                f"+lon_0={plon + 180.0!r} +R={self._a!r}", self._a, self._a)
