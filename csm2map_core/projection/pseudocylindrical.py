"""Pseudocylindrical ISIS projections on the sphere of the equatorial radius: Robinson and
Mollweide (see ``base`` for conventions, docs/projections.md for the formulas' sources).

Both use the latitude as given (no planetographic conversion) and do not wrap
longitudes, as ISIS's classes do.
"""

from __future__ import annotations

import math

import numpy as np

from .base import DBL_EPSILON, PI, MapProjection

__all__ = [
    "Robinson",
    "Mollweide",
]


# Robinson's table every 5 degrees of latitude from -5 to 90 (ISIS's m_pr and m_xlr:
# the parallel's distance from the equator and its length, as fractions of the
# pole's and of the equator's).
_PR = np.array([-.062, 0.0, .062, .124, .186, .248, .310, .372, .434, .4958, .5571, .6176,
                .6769, .7346, .7903, .8435, .8936, .9394, .9761, 1.0])
_XLR = np.array([.9986, 1.0, .9986, .9954, .99, .9822, .973, .96, .9427, .9216, .8962, .8679,
                 .835, .7986, .7597, .7186, .6732, .6213, .5722, .5322])
_FX = 0.8487
_FY = 1.3523
_ROBINSON_EPS = 1.0e-10   # ISIS's EPSILON in Robinson.cpp: where a node's segment ends


def _stirling(table: np.ndarray, i: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Stirling's formula to second differences about node i (latitude 5 i), p in [0, 1]."""
    lo, mid, hi = table[i], table[i + 1], table[i + 2]
    return mid + p * (hi - lo) / 2.0 + p * p * (hi - 2.0 * mid + lo) / 2.0


class Robinson(MapProjection):
    """Robinson's table interpolated as ISIS does (Stirling, 2nd differences), sphere a.

    Not PROJ's robin, which interpolates the same table with cubic splines of single-
    precision coefficients: the two differ by up to 0.14 % of the radius between the
    nodes (docs/projections.md), so the GeoTIFF gets a local CRS.
    """

    name = "Robinson"
    _required = ("CenterLongitude",)
    _defaults = {"CenterLongitude": "lon"}
    _no_proj = ("PROJ's robin interpolates Robinson's table with cubic splines, ISIS with "
                "Stirling's formula: up to 0.14 % of the radius apart")

    def _setup(self, m):
        self._clon = self._center_lon(m)

    def _forward(self, lat, lon):
        dlon = self._lon_rad(lon) - self._clon
        # ISIS: fabs(lat * DEG2RAD / 5 / DEG2RAD), truncated just below a node.
        p2 = np.abs(lat * PI / 180.0 / 5.0 / (PI / 180.0))
        ip1 = np.trunc(p2 - _ROBINSON_EPS)
        good = ~(ip1 > 17)
        i = np.clip(np.nan_to_num(ip1), 0, 17).astype(np.intp)
        p = p2 - i
        x = _FX * self._a * _stirling(_XLR, i, p) * dlon
        y = _FY * self._a * _stirling(_PR, i, p)
        return x, np.where(lat < 0.0, -y, y), good

    def _inverse(self, x, y):
        # The exact inverse of the forward (the segment's quadratic solved): ISIS
        # iterates to |dy| <= 1e-5 m instead (docs/projections.md).
        yy = np.abs(y / self._a / _FY)
        good = yy <= 1.0 + 4.0 * DBL_EPSILON
        yy = np.minimum(yy, 1.0)
        # segment i holds (node i, node i + 1]; nodes at _PR[1:]
        i = np.clip(np.searchsorted(_PR[1:], yy, side="left") - 1, 0, 17)
        lo, mid, hi = _PR[i], _PR[i + 1], _PR[i + 2]
        c0 = mid - yy
        c1 = (hi - lo) / 2.0
        c2 = (hi - 2.0 * mid + lo) / 2.0
        p = -2.0 * c0 / (c1 + np.sqrt(np.maximum(c1 * c1 - 4.0 * c2 * c0, 0.0)))
        lat = 5.0 * (i + p)
        lat = np.where(y < 0.0, -lat, lat)
        lonr = self._clon + x / self._a / _FX / _stirling(_XLR, i, p)
        lon = self._finish_lon(lonr, wrap=False)
        return lat, lon, good & (np.abs(lon) < 1e10)

    def _xy_range(self, r, min_lat, max_lat, min_lon, max_lon):
        self._corners_and_equator(r, min_lat, max_lat, min_lon, max_lon)


_SQRT2 = math.sqrt(2.0)
_POLAR_LAT = 60.0   # beyond it, theta in the polar form
_POLAR_S = 0.7      # |y| / (sqrt(2) a) beyond which the inverse takes the polar form (54 deg)
# u - sin u = sum_k (-1)^k u^(2k+3) / (2k+3)!, for u < 1 (no cancellation)
_SERIES = np.array([(-1.0) ** k / math.factorial(2 * k + 3) for k in range(9)])


def _u_minus_sin(u: np.ndarray) -> np.ndarray:
    """u - sin(u) to full relative precision, also where u is small."""
    u2 = u * u
    series = np.zeros_like(u)
    for c in _SERIES[::-1]:
        series = series * u2 + c
    return np.where(u < 1.0, series * u2 * u, u - np.sin(u))


class Mollweide(MapProjection):
    """Mollweide's equal-area ellipse on the sphere of the equatorial radius (as ISIS).

    The auxiliary angle theta solves 2 theta + sin 2 theta = pi sin(lat). ISIS iterates
    with 2 + 2 cos(theta) for the derivative (2 + 2 cos(2 theta)): the same root, found
    ever more slowly towards the poles, and given up (the point fails) within 0.00095
    degrees of them after 15 million steps. Here it is solved to full precision
    everywhere (docs/projections.md).
    """

    name = "Mollweide"
    _required = ("CenterLongitude",)
    _defaults = {"CenterLongitude": "lon"}

    def _setup(self, m):
        self._clon = self._center_lon(m)

    def _forward(self, lat, lon):
        dlon = self._lon_rad(lon) - self._clon
        alat = np.abs(lat)
        polar = alat > _POLAR_LAT
        # Towards the equator: Newton on theta itself (from ISIS's start, with the right
        # derivative). Towards the poles, in u = pi - 2|theta|: u - sin u = pi (1 - sin|lat|)
        # = 2 pi sin^2(colat / 2), from the colatitude in degrees, without cancellation.
        phi = np.where(polar, 0.0, alat) * PI / 180.0
        theta = np.arcsin(2.0 * phi / PI)
        target = PI * np.sin(phi)
        for _ in range(20):
            step = (2.0 * theta + np.sin(2.0 * theta) - target) / (2.0 + 2.0 * np.cos(2.0 * theta))
            theta = theta - step
            if not np.any(np.abs(step) > DBL_EPSILON * theta):
                break
        colat = (90.0 - np.where(polar, alat, 90.0)) * PI / 180.0
        k = 2.0 * PI * np.sin(colat / 2.0) ** 2
        u = np.cbrt(6.0 * k)   # left of the root (u - sin u <= u^3 / 6): Newton then converges
        for _ in range(20):
            slope = 2.0 * np.sin(u / 2.0) ** 2
            step = np.where(slope > 0.0, (_u_minus_sin(u) - k) / np.where(slope > 0.0, slope, 1.0),
                            0.0)
            u = u - step
            if not np.any(np.abs(step) > DBL_EPSILON * u):
                break
        cos_theta = np.where(polar, np.sin(u / 2.0), np.cos(theta))
        sin_theta = np.where(polar, np.cos(u / 2.0), np.sin(theta))
        x = (2.0 * _SQRT2 / PI) * self._a * dlon * cos_theta
        y = _SQRT2 * self._a * sin_theta
        return x, np.where(lat < 0.0, -y, y), ~(alat > 90.0)

    def _inverse(self, x, y):
        s = y / (self._a * _SQRT2)
        good = ~(np.abs(s) > 1.0)
        s = np.abs(np.clip(s, -1.0, 1.0))
        polar = s > _POLAR_S
        # Towards the equator ISIS's closed form; towards the poles the same in u = pi -
        # 2|theta| (cos(u / 2) = |s|) and the colatitude, without cancellation.
        theta = np.arcsin(np.where(polar, 0.0, s))
        lat = np.arcsin((2.0 * theta + np.sin(2.0 * theta)) / PI) * 180.0 / PI
        half_u = 2.0 * np.arcsin(np.sqrt((1.0 - np.where(polar, s, 1.0)) / 2.0))
        colat = 2.0 * np.arcsin(np.sqrt(_u_minus_sin(2.0 * half_u) / (2.0 * PI)))
        lat = np.where(polar, 90.0 - colat * 180.0 / PI, lat)
        lat = np.where(y < 0.0, -lat, lat)
        cos_theta = np.where(polar, np.sin(half_u), np.sqrt((1.0 - s) * (1.0 + s)))
        pole = np.cos(lat * PI / 180.0) <= DBL_EPSILON   # ISIS: the centre longitude there
        lonr = np.where(pole, self._clon,
                        self._clon + PI * x / (2.0 * self._a * _SQRT2
                                               * np.where(pole, 1.0, cos_theta)))
        lon = self._finish_lon(lonr, wrap=False)
        return lat, lon, good & (np.abs(lon) < 1e10)

    def _xy_range(self, r, min_lat, max_lat, min_lon, max_lon):
        self._corners_and_equator(r, min_lat, max_lat, min_lon, max_lon)

    def _proj4(self, gdal):
        return f"+proj=moll +lon_0={self._center_lon_east_deg()!r} +R={self._a!r}", self._a, self._a
