"""Conformal ISIS projections on the ellipsoid (planetographic latitudes): Mercator,
TransverseMercator, LambertConformal, PolarStereographic.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import MapFileError, ProjectionError
from .base import (
    DBL_EPSILON,
    HALFPI,
    PI,
    MapProjection,
    e4_compute,
    fuzzy_equal,
    m_compute,
    phi2_compute,
    t_compute,
)

__all__ = [
    "Mercator",
    "TransverseMercator",
    "LambertConformal",
    "PolarStereographic",
]


class Mercator(MapProjection):
    """Mercator on the ellipsoid, true scale at CenterLatitude (planetographic)."""

    name = "Mercator"
    _required = ("CenterLongitude", "CenterLatitude")
    _defaults = {"CenterLongitude": "lon", "CenterLatitude": "lat"}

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
        t = t_compute(latr, np.sin(latr), self._e)
        y = -self._a * self._k * np.log(t)
        return x, y, good

    def _inverse(self, x, y):
        t = np.exp(-y / (self._a * self._k))
        lat = phi2_compute(t, self._e)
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
    _defaults = {"CenterLongitude": "lon", "CenterLatitude": "lat", "ScaleFactor": 1.0}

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
    _defaults = {"CenterLongitude": "lon", "CenterLatitude": "lat"}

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
        m1, m2 = m_compute(s1, c1, e), m_compute(s2, c2, e)
        t1 = float(t_compute(np.float64(self._p1), np.float64(s1), e))
        t2 = float(t_compute(np.float64(self._p2), np.float64(s2), e))
        tc = float(t_compute(np.float64(self._clat), np.float64(math.sin(self._clat)), e))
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
        t = t_compute(latr, np.sin(latr), self._e)
        rh = np.where(pole, 0.0, self._a * self._f * np.power(t, self._n))
        theta = self._n * (lonr - self._clon)
        return rh * np.sin(theta), self._rho - rh * np.cos(theta), good

    def _inverse(self, x, y):
        sign = 1.0 if self._n >= 0 else -1.0
        temp = self._rho - y
        rh = sign * np.sqrt(x * x + temp * temp)
        theta = np.where(rh != 0, np.arctan2(sign * x, sign * temp), 0.0)
        t = np.power(rh / (self._a * self._f), 1.0 / self._n)
        lat = np.where((rh != 0) | (self._n > 0), phi2_compute(t, self._e), -HALFPI)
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
    _defaults = {"CenterLongitude": "lon", "CenterLatitude": "lat"}

    @classmethod
    def isis_defaults(cls, m):
        """As the base, but the default CenterLatitude is the pole on the range's side."""
        out = super().isis_defaults(m)
        if "CenterLatitude" in out:
            out["CenterLatitude"] = 90.0 if out["CenterLatitude"] > 0.0 else -90.0
        return out

    def _setup(self, m):
        clat = float(m["CenterLatitude"])
        if clat == 0:
            raise MapFileError("Mapping keyword CenterLatitude cannot be 0 for "
                               "PolarStereographic; use 90 or -90 (or a latitude of true "
                               "scale)")
        clat = self._graphic_deg(clat)
        self._clon = self._center_lon(m)
        self._clat = clat * PI / 180.0
        self._e4 = e4_compute(self._e)
        self._sign = -1.0 if self._clat < 0.0 else 1.0
        self._mm = 0.0
        self._t = 0.0
        self._pole_flag = False
        if HALFPI - abs(self._clat) > DBL_EPSILON:
            self._pole_flag = True
            phi = self._sign * self._clat
            self._mm = m_compute(math.sin(phi), math.cos(phi), self._e)
            self._t = float(t_compute(np.float64(phi), np.float64(math.sin(phi)), self._e))
            if abs(self._t) < DBL_EPSILON:
                self._pole_flag = False

    def _true_scale_latitude(self):
        return self._clat * 180.0 / PI

    def _forward(self, lat, lon):
        lonr = self._lon_rad(lon)
        latr = self._graphic_lat_rad(lat)
        lam = self._sign * (lonr - self._clon)
        phi = self._sign * latr
        t = t_compute(phi, np.sin(phi), self._e)
        if self._pole_flag:
            dist = self._a * self._mm * t / self._t
        else:
            dist = self._a * 2.0 * t / self._e4
        x = self._sign * dist * np.sin(lam)
        y = -(self._sign * dist * np.cos(lam))
        # So that the opposite pole is not projected (as ISIS).
        good = ~fuzzy_equal(lat * self._sign, -90.0)
        return x, y, good

    def _inverse(self, x, y):
        east = self._sign * x
        north = self._sign * y
        dist = np.sqrt(east * east + north * north)
        if self._pole_flag:
            t = dist * self._t / (self._mm * self._a)
        else:
            t = dist * self._e4 / (2.0 * self._a)
        lat = self._sign * phi2_compute(t, self._e)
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
