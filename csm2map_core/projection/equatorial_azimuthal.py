"""Azimuthal ISIS projections centred on a point of the equator, for particular bodies:
LunarAzimuthalEqualArea (the Moon's near side and its libration zone) and
UpturnedEllipsoidTransverseAzimuthal (small bodies). See ``base`` for conventions and
docs/projections.md for the formulas' sources and where csm2map departs from ISIS.

Both place a point by its angular distance z from the centre and its direction
(cos(lat) sin(dlon), sin(lat)) / sin(z); z and the direction are computed from unit
vectors rather than ISIS's acos/asin expressions, which lose precision near the centre
and the poles (the same functions otherwise).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import MapFileError
from .base import (
    HALFPI,
    PI,
    MapProjection,
    fuzzy_equal,
    to_180_domain,
    to_360_domain,
    to_planetocentric,
    to_planetographic,
)

__all__ = [
    "LunarAzimuthalEqualArea",
    "UpturnedEllipsoidTransverseAzimuthal",
]


def _from_direction(cos_z, sin_z, x, y, rho):
    """Latitude and longitude difference (radians) of the point at angular distance z
    from the centre (lat 0, dlon 0) in the direction of (x, y)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        east = np.where(rho > 0.0, sin_z * x / rho, 0.0)
        north = np.where(rho > 0.0, sin_z * y / rho, 0.0)
    return np.arctan2(north, np.hypot(cos_z, east)), np.arctan2(east, cos_z)


class LunarAzimuthalEqualArea(MapProjection):
    """ISIS's modified azimuthal for the Moon: radius a sin(z / P), P = 1 + L / 90.

    Centred on latitude 0, longitude 0 (no CenterLongitude); L is MaximumLibration, so
    the near side and its libration zone (z <= 90 + L degrees) fill the disc of radius a.
    Planetographic latitudes, on the sphere of the equatorial radius.
    """

    name = "LunarAzimuthalEqualArea"
    _required = ("MaximumLibration",)
    _no_proj = "ISIS's modified azimuthal of radius a sin(z / (1 + MaximumLibration / 90))"

    def _setup(self, m):
        libration = float(m["MaximumLibration"])
        if not -90.0 < libration < 90.0:
            raise MapFileError(f"Mapping keyword MaximumLibration = {libration} must be "
                               "between -90 and 90 degrees for LunarAzimuthalEqualArea")
        self._pfac = (HALFPI + libration * PI / 180.0) / HALFPI

    def _forward(self, lat, lon):
        phi = self._graphic_lat_rad(lat)
        lam = self._lon_rad(lon)
        cos_phi = np.cos(phi)
        east, north, toward = cos_phi * np.sin(lam), np.sin(phi), cos_phi * np.cos(lam)
        sin_z = np.hypot(east, north)
        z = np.arctan2(sin_z, toward)
        rho = self._a * np.sin(z / self._pfac)
        # rho / sin z -> a / P at the centre; the antipode has no direction (NaN)
        with np.errstate(invalid="ignore", divide="ignore"):
            scale = np.where(z == 0.0, self._a / self._pfac, rho / sin_z)
        return scale * east, scale * north, np.isfinite(scale)

    def _inverse(self, x, y):
        rho = np.hypot(x, y)
        ratio = rho / self._a
        good = ~(np.abs(ratio) > 1.0)
        z = self._pfac * np.arcsin(np.minimum(ratio, 1.0))
        lat, lam = _from_direction(np.cos(z), np.sin(z), x, y, rho)
        # ISIS: longitude 0 at the poles
        lam = np.where(np.abs(HALFPI - np.abs(lat)) <= 1.0e-10, 0.0, lam)
        return self._finish_graphic_lat(lat), self._finish_lon(lam, wrap=True), good

    def _xy_range(self, r, min_lat, max_lat, min_lon, max_lon):
        self._corners_and_equator(r, min_lat, max_lat, min_lon, max_lon)
        if min_lon < 0.0 < max_lon:
            r.check([min_lat, max_lat], [0.0, 0.0])


class UpturnedEllipsoidTransverseAzimuthal(MapProjection):
    """Fleis et al.'s transverse azimuthal for small bodies, as ISIS implements it.

    Centred on (latitude 0, CenterLongitude): the angular distance z from the centre
    becomes the latitude phi of an "upturned" ellipsoid, tan(phi) = (b/a)^2 cot z, and
    the radius rho = k cos(phi) / ((1 + sin phi) exp(t1 atan(t1 sin phi))). The
    equations take planetocentric latitudes. On a sphere this is the equatorial
    stereographic projection (PROJ's stere).
    """

    name = "UpturnedEllipsoidTransverseAzimuthal"
    _required = ("CenterLongitude",)
    _defaults = {"CenterLongitude": 0.0}
    _no_proj = "Fleis et al.'s projection of the upturned ellipsoid (PROJ has it only as "\
               "stere on a sphere)"
    _TOLERANCE = 0.0016       # ISIS's angular clamp (radians) around the antipode

    def _setup(self, m):
        clon = float(m["CenterLongitude"])
        for key, sign in (("MinimumLongitude", -1.0), ("MaximumLongitude", 1.0)):
            if key in m and sign * (float(m[key]) - clon) > 90.0:
                raise MapFileError(
                    f"Mapping keyword {key} = {float(m[key])} is more than 90 degrees from "
                    f"CenterLongitude = {clon} (UpturnedEllipsoidTransverseAzimuthal; ISIS "
                    "puts in 0 when it is missing); set CenterLongitude in the map file")
        # The centre east of the reference meridian: ISIS wraps it to the domain in
        # radians, which moves a negative centre of a 360-domain map (docs/projections.md).
        east = float(to_360_domain(-clon)) if self._west else clon
        self._lambda0 = east * PI / 180.0
        ratio = self._b / self._a
        self._t = ratio * ratio
        self._t1 = self._e * ratio
        self._k = 2.0 * self._a * math.exp(self._t1 * math.atan(self._t1)) * self._t
        self._cos_zmax = math.cos(PI - self._TOLERANCE)

    def _radius_over_sin_z(self, cos_z, sin_z):
        """rho / sin(z) of the formulas (finite at the centre)."""
        h = np.hypot(self._t * cos_z, sin_z)
        sin_phi = self._t * cos_z / h
        return self._k / (h * (1.0 + sin_phi) * np.exp(self._t1 * np.arctan(self._t1 * sin_phi)))

    def _forward(self, lat, lon):
        alat = np.abs(lat)
        beyond = alat > 90.0
        good = ~(beyond & ~fuzzy_equal(90.0, alat))
        deg = np.where(beyond, np.copysign(90.0, lat), lat)
        phi = (deg if self._ocentric else to_planetocentric(deg, self._a, self._b)) * PI / 180.0
        lon_e = to_360_domain(-lon) if self._west else lon
        lam = lon_e * PI / 180.0 - self._lambda0
        cos_phi, sin_phi = np.cos(phi), np.sin(phi)
        cos_z = cos_phi * np.cos(lam)
        sin_z = np.hypot(cos_phi * np.sin(lam), sin_phi)
        # ISIS's clamp: within TOLERANCE of the antipode z is held at pi - TOLERANCE and
        # a longitude difference within TOLERANCE of +-pi is pushed to +-pi +- TOLERANCE.
        clamp = cos_z < self._cos_zmax
        if clamp.any():
            tol = self._TOLERANCE
            mod = np.fmod(lam, 2.0 * PI)
            moved = np.select(
                [(-PI - tol < mod) & (mod <= -PI), (-PI < mod) & (mod <= -PI + tol),
                 (PI - tol < mod) & (mod <= PI), (PI < mod) & (mod < PI + tol)],
                [-PI - tol, -PI + tol, PI - tol, PI + tol], lam)
            lam = np.where(clamp, moved, lam)
            cos_z = np.where(clamp, self._cos_zmax, cos_z)
            sin_z = np.where(clamp, math.sqrt(1.0 - self._cos_zmax ** 2), sin_z)
        q = self._radius_over_sin_z(cos_z, sin_z)
        return q * cos_phi * np.sin(lam), q * sin_phi, good

    def _upturned_latitude(self, rho):
        """ISIS's Newton iteration for the upturned latitude of a radius (NaN: it fails)."""
        k, t1 = self._k, self._t1
        shape = rho.shape
        rho = rho.reshape(-1)
        phi0 = np.zeros(rho.shape)
        out = np.full(rho.shape, np.nan)
        active = np.flatnonzero(np.isfinite(rho))
        for _ in range(1000):
            if active.size == 0:
                break
            p, r = phi0[active], rho[active]
            sp = np.sin(p)
            ex = np.exp(t1 * np.arctan(t1 * sp))
            f = k * np.cos(p) / ((1.0 + sp) * ex) - r
            slope = -k * (1.0 + t1 * t1) / ((1.0 + sp) * ex * (1.0 + t1 * t1 * sp * sp))
            p1 = p - f / slope
            wrapped = np.abs(p1) > HALFPI
            if wrapped.any():
                deg = to_180_domain(p1 * 180.0 / PI)
                deg = np.where(deg > 90.0, deg - 90.0, deg)
                deg = np.where(deg < -180.0, deg + 90.0, deg)
                p1 = np.where(wrapped, deg * PI / 180.0, p1)
            done = np.abs(p - p1) < 10e-10
            out[active[done]] = p1[done]
            phi0[active] = p1
            # a NaN never converges: drop it now rather than after 1000 rounds
            active = active[~done & np.isfinite(p1)]
        return out.reshape(shape)

    def _inverse(self, x, y):
        rho = np.hypot(x, y)
        origin = fuzzy_equal(x + 1.0, 1.0) & fuzzy_equal(y + 1.0, 1.0)
        phi = self._upturned_latitude(np.where(origin, 0.0, rho))
        good = origin | np.isfinite(phi)
        # tan(phi) = t cot z  ->  (sin z, cos z) along (t cos phi, sin phi)
        u, v = self._t * np.cos(phi), np.sin(phi)
        h = np.hypot(u, v)
        lat, lam = _from_direction(v / h, u / h, x, y, rho)
        lat = np.where(origin, 0.0, lat)
        lam = np.where(origin, 0.0, lam)
        lat_deg = lat * 180.0 / PI
        # the equations give planetocentric latitudes (ISIS converts the wrong way here)
        if not self._ocentric:
            lat_deg = to_planetographic(lat_deg, self._a, self._b)
        lon = self._finish_lon(lam + self._lambda0, wrap=True)
        return lat_deg, lon, good

    @staticmethod
    def _in_lon_range(lon: float, lo: float, hi: float) -> bool:
        """TProjection::inLongitudeRange: is lon within [lo, hi] (modulo 360)?"""
        adj, amin, amax = (float(to_360_domain(v)) for v in (lon, lo, hi))
        if amin > amax:
            if adj > amin:
                adj -= 360.0
            amin -= 360.0
        return bool(fuzzy_equal(hi - lo, 360.0)) or amin <= adj <= amax

    def _xy_range(self, r, min_lat, max_lat, min_lon, max_lon):
        self._corners(r, min_lat, max_lat, min_lon, max_lon)
        # ISIS tests its (east) centre and the meridians 90, 180, 270 degrees from it
        # against the range as written, and checks them at the range's latitudes.
        clon = self._lambda0 * 180.0 / PI
        meridians = [clon + d for d in (0.0, 90.0, 180.0, 270.0)
                     if self._in_lon_range(clon + d, min_lon, max_lon)]
        for lon in meridians:
            r.check([min_lat, max_lat], [lon, lon])
        if max_lat - min_lat == 180.0 or min_lat <= 0.0 <= max_lat:
            lons = [min_lon, max_lon, *meridians]
            r.check(np.zeros(len(lons)), lons)

    def _proj4(self, gdal):
        if self._e != 0.0:
            return None
        clon = self._lambda0 * 180.0 / PI
        return (f"+proj=stere +lat_0=0 +lon_0={clon!r} +k_0=1 +R={self._a!r}",
                self._a, self._a)
