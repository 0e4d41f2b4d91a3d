"""Helpers shared by the projection tests: Mapping groups, round trips, dense ranges."""

from __future__ import annotations

import math

import numpy as np

from csm2map_core.projection.registry import projection_from_mapping

MARS = dict(TargetName="Mars", EquatorialRadius=3396190.0, PolarRadius=3376200.0)
EUROPA = dict(TargetName="Europa", EquatorialRadius=1564130.0, PolarRadius=1560930.0)
MOON = dict(TargetName="Moon", EquatorialRadius=1737400.0, PolarRadius=1737400.0)
ITOKAWA = dict(TargetName="Itokawa", EquatorialRadius=274.0, PolarRadius=138.0)
CONVENTIONS = [(t, d, dom) for t in ("Planetocentric", "Planetographic")
               for d in ("PositiveEast", "PositiveWest") for dom in (180, 360)]


def make(name, body=MARS, lat_type="Planetocentric", direction="PositiveEast", domain=360,
         **keywords):
    """The projection of a Mapping group built from its parts."""
    return projection_from_mapping(dict(body, ProjectionName=name, LatitudeType=lat_type,
                                        LongitudeDirection=direction,
                                        LongitudeDomain=domain, **keywords))


def tolerance(radius: float, *coordinates) -> np.ndarray:
    """What a round trip can come back to: 1e-9 m, or what double precision leaves.

    A map x of 1e7 m (Mars) is itself only known to 1.9e-9 m (one unit in its last
    place), and a round trip goes through a few dozen roundings: 16 units (3.6e-15 of
    the coordinate). Latitudes and longitudes in degrees are known to a unit in the last
    place of 360 degrees (9.9e-16 rad), and a longitude goes through the domain's
    wrapping and back: 4 of them on the body's radius, 1.35e-8 m on Mars.
    """
    size = np.max([np.abs(np.asarray(c, dtype=float)) for c in coordinates], axis=0)
    angle = math.radians(float(np.spacing(360.0)))
    return np.maximum(max(1e-9, 4.0 * angle * radius), 16.0 * np.spacing(size))


def unit_vectors(lat_deg, lon_deg) -> np.ndarray:
    """Unit vectors of points on a sphere (latitudes taken as given)."""
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)
    return np.stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)])


def round_trip(p, lat, lon):
    """(ground distance in metres, map distance in metres, map tolerance) of
    lat/lon -> x/y -> lat/lon -> x/y; the ground distance on the equatorial sphere."""
    x, y = p.to_map(lat, lon)
    assert np.isfinite(x).all() and np.isfinite(y).all()
    lat2, lon2 = p.to_latlon(x, y)
    assert np.isfinite(lat2).all() and np.isfinite(lon2).all()
    x2, y2 = p.to_map(lat2, lon2)
    ground = np.linalg.norm(unit_vectors(lat, lon) - unit_vectors(lat2, lon2), axis=0)
    return (ground * p.equatorial_radius, np.hypot(x2 - x, y2 - y),
            tolerance(p.equatorial_radius, x, y))


def range_gaps(p, min_lat, max_lat, min_lon, max_lon, n=801) -> np.ndarray:
    """How far inside xy_range the box's dense sampling (n x n, edges included) stays, on
    each side (min x, max x, min y, max y), as fractions of the range's larger span:
    >= 0 where xy_range covers the box, about 0 where it is the box's extreme."""
    got = np.array(p.xy_range(min_lat, max_lat, min_lon, max_lon))
    lat, lon = np.meshgrid(np.linspace(min_lat, max_lat, n), np.linspace(min_lon, max_lon, n))
    x, y = p.to_map(lat, lon)
    dense = np.array([np.nanmin(x), np.nanmax(x), np.nanmin(y), np.nanmax(y)])
    span = max(got[1] - got[0], got[3] - got[2])
    return (dense - got) * np.array([1.0, -1.0, 1.0, -1.0]) / span
