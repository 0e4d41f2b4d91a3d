"""Azimuthal ISIS projections: Orthographic, PointPerspective, LambertAzimuthalEqualArea."""

from __future__ import annotations

import math

import numpy as np

from ..errors import MapFileError, ProjectionError
from .base import (
    DBL_EPSILON,
    HALFPI,
    PI,
    MapProjection,
    XYRange,
    fuzzy_equal,
    local_radius,
    m_compute,
    q_compute,
    to_180_domain,
    to_360_domain,
    to_planetocentric,
    to_planetographic,
)
from .range_search import oblique_xy_range

__all__ = [
    "Orthographic",
    "PointPerspective",
    "LambertAzimuthalEqualArea",
]


class _Perspective(MapProjection):
    """What ISIS's Orthographic and PointPerspective share (sphere a, ographic centre)."""

    # atan2 sign of x for a south-polar centre: ISIS's two classes differ here.
    _south_x_sign = 1.0

    def _setup_centre(self, m: dict) -> None:
        clat = self._graphic_deg(float(m["CenterLatitude"]))
        self._clon = self._center_lon(m)
        self._clat = clat * PI / 180.0
        self._sinph0 = math.sin(self._clat)
        self._cosph0 = math.cos(self._clat)

    def _true_scale_latitude(self):
        return self._clat * 180.0 / PI

    def _angles(self, lat, lon):
        """cos/sin of latitude, the longitude difference and Snyder's cos c (g)."""
        latr = self._graphic_lat_rad(lat)
        dlon = self._lon_rad(lon) - self._clon
        sinphi, cosphi, coslon = np.sin(latr), np.cos(latr), np.cos(dlon)
        g = self._sinph0 * sinphi + self._cosph0 * cosphi * coslon
        return dlon, sinphi, cosphi, coslon, g

    def _finish_inverse(self, x, y, rho, z, good):
        """Lat/lon from the angular distance z of (x, y) from the centre."""
        eps = 1.0e-10
        sinz, cosz = np.sin(z), np.cos(z)
        con = np.clip(cosz * self._sinph0 + y * sinz * self._cosph0 / rho, -1.0, 1.0)
        lat = np.arcsin(con)
        lon = np.full(x.shape, self._clon)
        if abs(abs(self._clat) - HALFPI) <= eps:
            if self._clat >= 0.0:
                lon = lon + np.arctan2(x, -y)
            else:
                lon = lon + np.arctan2(self._south_x_sign * x, y)
        else:
            con = cosz - self._sinph0 * np.sin(lat)
            add = (np.abs(con) >= eps) | (np.abs(x) >= eps)
            lon = np.where(add, lon + np.arctan2(x * sinz * self._cosph0, con * rho), lon)
        centre = np.abs(rho) <= eps
        lat = np.where(centre, self._clat, lat)
        lon = np.where(centre, self._clon, lon)
        return self._finish_graphic_lat(lat), self._finish_lon(lon, wrap=True), good


class Orthographic(_Perspective):
    """Orthographic on a sphere of radius a, planetographic latitudes (as ISIS)."""

    name = "Orthographic"
    _required = ("CenterLongitude", "CenterLatitude")
    _defaults = {"CenterLongitude": "lon", "CenterLatitude": "lat"}

    def _setup(self, m):
        clon = float(m["CenterLongitude"])
        if clon < -360.0 or clon > 360.0:
            raise MapFileError(f"Mapping keyword CenterLongitude = {clon} must be within "
                               "[-360, 360] for Orthographic")
        self._setup_centre(m)

    def _forward(self, lat, lon):
        dlon, sinphi, cosphi, coslon, g = self._angles(lat, lon)
        good = ~((g <= 0.0) & (np.abs(g) > 1.0e-10))
        x = self._a * cosphi * np.sin(dlon)
        y = self._a * (self._cosph0 * sinphi - self._sinph0 * cosphi * coslon)
        return x, y, good

    def _inverse(self, x, y):
        rho = np.sqrt(x * x + y * y)
        good = ~(rho > self._a)
        z = np.arcsin(np.clip(rho / self._a, -1.0, 1.0))
        return self._finish_inverse(x, y, rho, z, good)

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


def _walk_edges(r: XYRange, min_lat: float, max_lat: float, min_lon: float,
                max_lon: float) -> None:
    """The 0.01-degree walks along the edges of the range (Orthographic::XYRange)."""
    lats = _accumulate(min_lat, 0.01, max_lat)
    r.check(np.concatenate((lats, lats)),
            np.concatenate((np.full(lats.size, min_lon), np.full(lats.size, max_lon))))
    lons = _accumulate(min_lon, 0.01, max_lon)
    r.check(np.concatenate((np.full(lons.size, min_lat), np.full(lons.size, max_lat))),
            np.concatenate((lons, lons)))


class PointPerspective(_Perspective):
    """Vertical near-side perspective from Distance km above the surface (sphere a)."""

    name = "PointPerspective"
    _required = ("CenterLongitude", "CenterLatitude", "Distance")
    _defaults = {"CenterLongitude": "lon", "CenterLatitude": "lat"}

    _south_x_sign = -1.0

    def _setup(self, m):
        self._setup_centre(m)
        self._distance = float(m["Distance"]) * 1000.0
        self._p = 1.0 + self._distance / self._a

    def _forward(self, lat, lon):
        dlon, sinphi, cosphi, coslon, g = self._angles(lat, lon)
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
        return self._finish_inverse(x, y, rho, np.arcsin(sinz), good)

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
    _defaults = {"CenterLongitude": "lon", "CenterLatitude": "lat"}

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
        self._spherical = bool(fuzzy_equal(0.0, e)) or e == 0.0
        self._north = bool(fuzzy_equal(HALFPI, phi1))
        self._south = bool(fuzzy_equal(-HALFPI, phi1))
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
            q1 = float(q_compute(self._sin1, e))
            m1 = float(m_compute(self._sin1, self._cos1, e))
            self._beta1 = math.asin(q1 / self._qp)
            self._sinb1 = math.sin(self._beta1)
            self._cosb1 = math.cos(self._beta1)
            self._rq = self._a * math.sqrt(self._qp / 2)
            self._d = self._a * m1 / (self._rq * self._cosb1)

    def _true_scale_latitude(self):
        return self._phi1 * 180.0 / PI

    def _forward(self, lat, lon):
        good = ~(((np.abs(lat) - 90.0) > DBL_EPSILON) & ~fuzzy_equal(90.0, np.abs(lat)))
        phi = lat * PI / 180.0
        lam = lon * PI / 180.0
        phi = np.where((lat > 90.0) & fuzzy_equal(90.0, lat), HALFPI, phi)
        phi = np.where((lat < -90.0) & fuzzy_equal(-90.0, lat), -HALFPI, phi)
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
        antipode = (fuzzy_equal(-self._phi1, phi) & (np.abs(np.fmod(dl, PI)) < DBL_EPSILON)
                    & (np.abs(np.fmod(dl, 2 * PI)) > DBL_EPSILON))
        if self._equatorial:
            trig = cosphi * cdl
        else:
            trig = self._sin1 * sinphi + self._cos1 * cosphi * cdl
        good = good & ~antipode & ~fuzzy_equal(-1.0, trig)
        kp = np.sqrt(2 / (1 + trig))
        x = a * kp * cosphi * sdl
        if self._equatorial:
            y = a * kp * sinphi
        else:
            y = a * kp * (self._cos1 * sinphi - self._sin1 * cosphi * cdl)
        return x, y, good

    def _forward_ellipsoid(self, phi, sinphi, cosphi, sdl, cdl, good):
        e, a = self._e_used, self._a
        q = q_compute(sinphi, e)
        q = np.where(fuzzy_equal(PI / 2, phi), self._qp, q)
        q = np.where(fuzzy_equal(-PI / 2, phi), -self._qp, q)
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
            good = good & ~fuzzy_equal(-1.0, trig)
            den = 1 + trig
            return (a * cb * sdl * np.sqrt(2 / den),
                    (self._rq * self._rq / a) * sb * np.sqrt(2 / den), good)
        trig = self._sinb1 * sb + self._cosb1 * cb * cdl
        good = good & ~fuzzy_equal(-1.0, trig)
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
        # ISIS snaps to the pole when q is fuzzily qp (1e-12 relative: all points within
        # 4.8 m of Mars's pole); only a q at or past qp is the pole here, the rest
        # converge or take the series below.
        at_pole = np.abs(q) >= abs(self._qp)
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
        # ISIS's iteration (Snyder 3-16) divides by cos(phi): within a few pixels of a
        # pole it runs away and ISIS writes Null there. Those points take the
        # authalic-latitude series (Snyder 3-18) instead (docs/seams_poles_crops.md).
        stray = good & ~at_pole & ~(done & (np.abs(phi) <= HALFPI))
        phi = np.where(stray, _authalic_to_geographic(np.arcsin(np.clip(q / self._qp, -1, 1)),
                                                       e), phi)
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
        if ((self._north and bool(fuzzy_equal(-90.0, min_lat)))
                or (self._south and bool(fuzzy_equal(90.0, max_lat)))):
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
        oblique_xy_range(self, r, min_lat, max_lat, min_lon, max_lon)
        limit = 2 * local_radius(-self._phi1 * 180 / PI, self._a, self._b)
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
        elif bool(fuzzy_equal(max_lat, clat)):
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


def _authalic_to_geographic(beta: np.ndarray, e: float) -> np.ndarray:
    """Geographic latitude (radians) of authalic latitude ``beta`` (Snyder 3-18)."""
    e2 = e * e
    e4, e6 = e2 * e2, e2 * e2 * e2
    return (beta + (e2 / 3 + 31 * e4 / 180 + 517 * e6 / 5040) * np.sin(2 * beta)
            + (23 * e4 / 360 + 251 * e6 / 3780) * np.sin(4 * beta)
            + (761 * e6 / 45360) * np.sin(6 * beta))
