"""Shape models: the body's radius at a ground point, and rays meeting the surface.

Two shapes, as ISIS has them for cam2map:

* :class:`EllipsoidShape`, the triaxial ellipsoid of the target (ISIS intersects all
  three radii; docs/conventions.md, "Body-fixed frames", says what a biaxial body
  costs);
* :class:`DemShape`, an ISIS DEM cube whose pixels are radii in metres (Base and
  Multiplier applied, special pixels unknown), interpolated bilinearly as ISIS's
  DemShape does, with the 0/360 seam of global DEMs wrapped.

A DEM is refused in one line when it cannot be the surface of the image's target
(docs/shape_models.md): not map-projected (as ISIS refuses it), of another target (as
cam2map refuses a map file of another target), or holding values that are not radii
of the target (heights, DNs). A DEM with no radius anywhere under the image is refused
by :func:`csm2map_core.shape.ground.require_surface`.

Latitudes here are planetocentric degrees and longitudes positive east; ground points
are body-fixed metres.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Protocol

import numpy as np

from ..camera.ellipsoid import intersect_triaxial
from ..errors import Csm2MapError, ShapeModelError
from ..isd.isisdata import resolve_isis_path

__all__ = [
    "ShapeModel",
    "EllipsoidShape",
    "SphereShape",
    "DemShape",
    "shape_from_option",
    "latlon_to_xyz",
    "xyz_to_latlon",
]

log = logging.getLogger(__name__)

_MAX_DEM_ITERATIONS = 50
_DEM_TOLERANCE_M = 1e-4
#: A DEM's radii must reach into [RADIUS_FACTORS[0] x the smallest, RADIUS_FACTORS[1] x
#: the largest] radius of the target to be a DEM of it (docs/shape_models.md).
RADIUS_FACTORS = (0.5, 2.0)


def latlon_to_xyz(lat_c: np.ndarray, lon_e: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Body-fixed xyz (..., 3), metres, from ocentric lat, east lon (deg) and radius (m)."""
    lat = np.radians(lat_c)
    lon = np.radians(lon_e)
    cos_lat = np.cos(lat)
    return np.stack(
        [radius * cos_lat * np.cos(lon), radius * cos_lat * np.sin(lon), radius * np.sin(lat)],
        axis=-1,
    )


def xyz_to_latlon(xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ocentric latitude, east longitude in [0, 360), radius) of body-fixed points."""
    x, y, z = xyz[..., 0], xyz[..., 1], xyz[..., 2]
    lat = np.degrees(np.arctan2(z, np.hypot(x, y)))
    lon = np.mod(np.degrees(np.arctan2(y, x)), 360.0)
    return lat, lon, np.sqrt(x * x + y * y + z * z)


class ShapeModel(Protocol):
    """What the grid and transform need of a shape."""

    name: str
    radii: tuple[float, float, float]

    def radius(self, lat_c: np.ndarray, lon_e: np.ndarray) -> np.ndarray:
        """Local radius in metres (NaN where the shape has none)."""

    def intersect(self, origin: np.ndarray, direction: np.ndarray) -> np.ndarray:
        """First surface point (N, 3) along rays from ``origin`` (N, 3) towards ``direction``."""


@dataclass(frozen=True)
class EllipsoidShape:
    """The triaxial ellipsoid (a, b, c) of the target, metres."""

    radii: tuple[float, float, float]
    name: str = "ellipsoid"

    def radius(self, lat_c: np.ndarray, lon_e: np.ndarray) -> np.ndarray:
        """ISIS's local radius of the triaxial ellipsoid at (ocentric lat, east lon)."""
        a, b, c = self.radii
        lat = np.radians(lat_c)
        lon = np.radians(lon_e)
        cl = np.cos(lat)
        return (a * b * c) / np.sqrt(
            (b * c * cl * np.cos(lon)) ** 2 + (a * c * cl * np.sin(lon)) ** 2
            + (a * b * np.sin(lat)) ** 2
        )

    def intersect(self, origin: np.ndarray, direction: np.ndarray) -> np.ndarray:
        return intersect_triaxial(origin, direction, self.radii)


@dataclass
class SphereShape:
    """The sphere of one radius (metres) about the body's centre: a DEM's height layer
    for the coarse grid (warp/coarse_grid.py). ``radii`` stay the body's, for the
    back-facing test (which ISIS judges on the ellipsoid)."""

    sphere_radius: float
    radii: tuple[float, float, float]
    name: str = "sphere"

    def radius(self, lat_c: np.ndarray, lon_e: np.ndarray) -> np.ndarray:
        return np.full(np.shape(lat_c), self.sphere_radius)

    def intersect(self, origin: np.ndarray, direction: np.ndarray) -> np.ndarray:
        r = self.sphere_radius
        return intersect_triaxial(origin, direction, (r, r, r))


class DemShape:
    """An ISIS DEM cube of radii (metres), bilinear like ISIS's DemShape.

    ``target``: the image's target; a DEM whose Mapping group names another is refused.
    """

    def __init__(self, path: str | PathLike[str], radii: tuple[float, float, float],
                 target: str | None = None) -> None:
        from ..cube.reader import open_cube
        from ..projection.registry import projection_from_mapping

        self.path = Path(path)
        self.name = f"DEM {self.path.name}"
        self.radii = radii
        try:
            cube = open_cube(self.path)
            mapping = cube.mapping()
            if mapping is None:
                raise ShapeModelError(
                    f"{self.path}: not a map-projected cube (no Mapping group), so it cannot "
                    "be a DEM; pass an ISIS DEM cube or --shape-model ellipsoid"
                )
            _check_target(self.path, mapping, target)
            self._projection = projection_from_mapping(mapping)
            values, special = cube.read(band=1)
        except ShapeModelError:
            raise
        except Csm2MapError as exc:
            raise ShapeModelError(f"DEM {self.path} cannot be read: {exc}") from exc
        self._res = float(mapping["PixelResolution"])
        self._ulx = float(mapping["UpperLeftCornerX"])
        self._uly = float(mapping["UpperLeftCornerY"])
        span = float(mapping.get("MaximumLongitude", 0)) - float(mapping.get("MinimumLongitude", 0))
        self._global = span >= 360.0 - 1e-6
        self._values = np.ascontiguousarray(values, dtype=np.float32)
        good = values[special == 0]
        if good.size == 0:
            raise ShapeModelError(f"DEM {self.path} has no valid pixel")
        _check_radii(self.path, float(good.min()), float(good.max()), radii, target)
        self._radius_range = (float(good.max()) + 1.0, float(good.min()) - 1.0)
        self._special = np.ascontiguousarray(special)
        log.info("DEM %s: %d x %d pixels at %.1f m", self.path, *values.shape[::-1], self._res)

    def _pixel(self, lat: np.ndarray, lon: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x, y = self._projection.to_map(lat, lon)
        return (self._uly - np.asarray(y)) / self._res, (np.asarray(x) - self._ulx) / self._res

    @property
    def pixels(self) -> tuple[np.ndarray, np.ndarray]:
        """The DEM's radii (float32 metres, NaN where special) and pixel classes."""
        return self._values, self._special

    def radius_range(self, line: np.ndarray, sample: np.ndarray) -> tuple[float, float]:
        """(lowest, highest) radius the DEM's bilinear surface takes at DEM positions
        within the bounds of ``line``, ``sample`` (NaN, NaN if none is valid there)."""
        lines, samples = self._values.shape
        with np.errstate(invalid="ignore"):
            lo_l, hi_l = np.nanmin(line), np.nanmax(line)
            lo_s, hi_s = np.nanmin(sample), np.nanmax(sample)
        if not (np.isfinite(lo_l) and np.isfinite(lo_s)):
            return math.nan, math.nan
        # a position reads the pixels whose centres surround it (CSM: centre at i + 0.5)
        l0, l1 = max(0, int(math.floor(lo_l - 0.5))), min(lines, int(math.floor(hi_l + 0.5)) + 1)
        s0, s1 = max(0, int(math.floor(lo_s - 0.5))), min(samples, int(math.floor(hi_s + 0.5)) + 1)
        window = self._values[l0:l1, s0:s1][self._special[l0:l1, s0:s1] == 0]
        if window.size == 0:
            return math.nan, math.nan
        return float(window.min()), float(window.max())

    def pixel_of(self, lat_c: np.ndarray, lon_e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The DEM position (CSM line, sample) that :meth:`radius` reads at ocentric
        latitude, east longitude (degrees); across the seam of a global DEM, the
        equivalent longitude deepest inside it."""
        lat, lon = self._projection.from_ocentric_east(np.asarray(lat_c, np.float64),
                                                       np.asarray(lon_e, np.float64))
        line, sample = self._pixel(lat, lon)
        if self._global:
            # Across the 0/360 seam, use whichever equivalent longitude lies deepest
            # inside the DEM, so that bilinear reads real neighbours on both sides.
            n = self._values.shape[1]
            margin = np.minimum(sample - 0.5, n - 0.5 - sample)
            for shift in (-360.0, 360.0):
                _, s2 = self._pixel(lat, lon + shift)
                m2 = np.minimum(s2 - 0.5, n - 0.5 - s2)
                better = np.nan_to_num(m2, nan=-np.inf) > np.nan_to_num(margin, nan=-np.inf)
                sample = np.where(better, s2, sample)
                margin = np.where(better, m2, margin)
        return line, sample

    def radius(self, lat_c: np.ndarray, lon_e: np.ndarray) -> np.ndarray:
        from ..resample import interpolate

        line, sample = self.pixel_of(lat_c, lon_e)
        values, special = interpolate(self._values, self._special, line, sample, "bilinear")
        return np.where(special == 0, values, np.nan).astype(np.float64)

    def _height_above(self, origin, direction, t):
        """|P(t)| - R(P(t)) along rays (NaN where the DEM has no radius)."""
        p = origin + t[:, None] * direction
        lat, lon, r = xyz_to_latlon(p)
        return r - self.radius(lat, lon)

    def intersect(self, origin: np.ndarray, direction: np.ndarray) -> np.ndarray:
        """First crossing of the DEM surface along each ray (NaN where there is none).

        The ray is marched from the sphere of the DEM's highest radius in steps of half a
        DEM pixel until it is below the surface, then the crossing is bisected to
        :data:`_DEM_TOLERANCE_M`: steep slopes and ridges cannot make it jump to a
        surface point the ray does not reach first (which matters for OCCLUSION).
        """
        direction = direction / np.linalg.norm(direction, axis=1, keepdims=True)
        od = np.einsum("ij,ij->i", origin, direction)
        oo = np.einsum("ij,ij->i", origin, origin)
        top, bottom = self._radius_range

        def sphere(r: float, far: bool = False) -> np.ndarray:
            disc = od * od - (oo - r * r)
            with np.errstate(invalid="ignore"):
                t = -od + (1 if far else -1) * np.sqrt(disc)
            return np.where(disc >= 0, t, np.nan)

        t0 = np.maximum(sphere(top), 0.0)
        # Rays that pass above the lowest sphere leave the DEM's shell where they exit it.
        t_end = np.where(np.isfinite(sphere(bottom)), sphere(bottom), sphere(top, far=True))
        step = 0.5 * self._res
        lo = t0.copy()
        hi = np.full(len(origin), np.nan)
        active = np.isfinite(t0) & np.isfinite(t_end)
        t = t0.copy()
        while active.any():
            idx = np.flatnonzero(active)
            t[idx] = np.minimum(t[idx] + step, t_end[idx] + step)
            h = self._height_above(origin[idx], direction[idx], t[idx])
            below = h <= 0
            hi[idx[below]] = t[idx[below]]
            lo[idx[~below]] = t[idx[~below]]
            beyond = t[idx] > t_end[idx]
            active[idx[below | beyond]] = False
        found = np.isfinite(hi)
        idx = np.flatnonzero(found)
        a, b = lo[idx], hi[idx]
        for _ in range(_MAX_DEM_ITERATIONS):
            if idx.size == 0 or np.max(b - a) <= _DEM_TOLERANCE_M:
                break
            mid = 0.5 * (a + b)
            h = self._height_above(origin[idx], direction[idx], mid)
            below = ~(h > 0)
            b = np.where(below, mid, b)
            a = np.where(below, a, mid)
        out = np.full(origin.shape, np.nan)
        out[idx] = origin[idx] + (0.5 * (a + b))[:, None] * direction[idx]
        return out


def _check_target(path: Path, mapping: dict, target: str | None) -> None:
    """cam2map's rule for a map file of another target, applied to a DEM (ISIS itself
    would intersect the image's rays with the other body's radii)."""
    named = str(mapping.get("TargetName") or "").strip()
    if target and named and named.upper() != target.strip().upper():
        raise ShapeModelError(
            f"DEM {path.name} is a DEM of {named.upper()} but the image is of "
            f"{target.strip().upper()}; give a DEM of {target.strip().upper()} or "
            "--shape-model ellipsoid")


def _check_radii(path: Path, low: float, high: float, radii: tuple[float, float, float],
                 target: str | None) -> None:
    """Refuse a DEM whose valid pixels all lie far from the target's radii: heights
    above a datum, or a cube of DNs (ISIS's rays would meet no surface)."""
    lo, hi = RADIUS_FACTORS[0] * min(radii), RADIUS_FACTORS[1] * max(radii)
    if high < lo or low > hi:
        body = target.strip().upper() if target else "the target"
        raise ShapeModelError(
            f"DEM {path.name} holds {low:.6g}..{high:.6g}, not radii of {body} "
            f"({min(radii):.6g}..{max(radii):.6g} m): an ISIS DEM holds radii in metres "
            "(heights need the datum added, e.g. as the cube's Base); give a DEM of radii "
            "or --shape-model ellipsoid")


def shape_from_option(option: str, kernels_group: dict | None, radii: tuple[float, float, float],
                      target: str | None = None):
    """The shape model for ``--shape-model auto|ellipsoid|PATH``.

    ``auto`` follows the cube's Kernels group ShapeModel: Null or Ellipsoid -> the
    triaxial ellipsoid; a DEM named there must be found under ``$ISISDATA``, else a
    :class:`ShapeModelError` says how to fix it (there is no silent fallback).
    ``target`` (the image's) makes a DEM of another body an error.
    """
    choice = (option or "auto").strip()
    if choice.lower() == "ellipsoid":
        return EllipsoidShape(radii)
    if choice.lower() == "auto":
        named = str((kernels_group or {}).get("ShapeModel") or "Null").strip()
        if named.lower() in ("null", "ellipsoid", ""):
            return EllipsoidShape(radii)
        path = resolve_isis_path(named)
        if path is None:
            raise ShapeModelError(
                f"the cube's ShapeModel {named} was not found (set $ISISDATA to the folder "
                "holding it, pass --shape-model PATH, or --shape-model ellipsoid)"
            )
        return DemShape(path, radii, target)
    path = Path(choice)
    if not path.exists():
        raise ShapeModelError(
            f"--shape-model {choice}: no such file; give an ISIS DEM cube, 'auto' or 'ellipsoid'"
        )
    return DemShape(path, radii, target)
