"""TProjection::xyRangeOblique: ISIS's search of a lat/lon range's boundary for x/y extremes,
reproduced step by step (ObliqueCylindrical and oblique LambertAzimuthalEqualArea use it).
"""

from __future__ import annotations

from collections.abc import Callable

from .base import DBL_DIG, DBL_EPSILON, DBL_MAX, MapProjection, XYRange

__all__ = [
    "oblique_xy_range",
]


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


def oblique_xy_range(proj: MapProjection, r: XYRange, min_lat: float, max_lat: float,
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
