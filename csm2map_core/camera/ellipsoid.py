"""Ray / ellipsoid intersection, body-fixed metres.

``intersect_biaxial`` is usgscsm's ``losEllipsoidIntersect``: the ray meets the ellipsoid
of radii (a + h, a + h, b + h). The line-scan model takes the root of smaller magnitude,
the frame model the root ``(-B - sqrt(D)) / 2A``; both are the near side for a sensor
outside the body. ``intersect_triaxial`` meets x^2/A^2 + y^2/B^2 + z^2/C^2 = 1 with
(A, B, C) = radii + h, taking the first crossing in front of the sensor, as ISIS does for
triaxial bodies. Rays that miss (or meet the body only behind the sensor) give NaN;
usgscsm instead returns the point of closest approach.
"""

from __future__ import annotations

import numpy as np

__all__ = ["intersect_biaxial", "intersect_triaxial", "geodetic_height_biaxial"]


def intersect_biaxial(pos: np.ndarray, look: np.ndarray, a: float, b: float,
                      height: np.ndarray | float = 0.0, root: str = "smaller",
                      closest: bool = False) -> np.ndarray:
    """Intersect rays ``pos + s * look`` (N, 3) with the biaxial ellipsoid (a+h, b+h).

    ``root``: ``"smaller"`` (line scanner: root of smaller |s|), ``"minus"`` (frame:
    ``(-B - sqrt(D)) / 2A``) or ``"plus"`` (``(-B + sqrt(D)) / 2A``, the far side).
    Returns (N, 3); NaN where there is no intersection in front, unless ``closest``:
    then, as usgscsm, a miss gives the ray's point nearest the ellipsoid (discriminant set
    to 0) and no point is rejected.
    """
    h = np.asarray(height, dtype=np.float64)
    ap = a + h
    bp = b + h
    k = ap * ap / (bp * bp)
    cx, cy, cz = pos[..., 0], pos[..., 1], pos[..., 2]
    lx, ly, lz = look[..., 0], look[..., 1], look[..., 2]
    at = lx * lx + ly * ly + k * lz * lz
    bt = 2.0 * (lx * cx + ly * cy + k * lz * cz)
    ct = cx * cx + cy * cy + k * cz * cz - ap * ap
    disc = bt * bt - 4.0 * at * ct
    with np.errstate(invalid="ignore"):
        if closest:
            sq = np.sqrt(np.maximum(disc, 0.0))
        else:
            sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
        s1 = -bt - sq
        s2 = -bt + sq
        if root == "smaller":
            s = np.where(np.abs(s2) < np.abs(s1), s2, s1) / (2.0 * at)
        elif root == "plus":
            s = s2 / (2.0 * at)
        else:
            s = s1 / (2.0 * at)
        if not closest:
            s = np.where(s >= 0, s, np.nan)
    return pos + s[..., None] * look


def intersect_triaxial(pos: np.ndarray, look: np.ndarray, radii: tuple[float, float, float],
                       height: np.ndarray | float = 0.0) -> np.ndarray:
    """Intersect rays (N, 3) with the triaxial ellipsoid ``radii + height`` (metres).

    Returns the first crossing at s >= 0 (N, 3); NaN where the ray misses.
    """
    h = np.asarray(height, dtype=np.float64)
    A = radii[0] + h
    B = radii[1] + h
    C = radii[2] + h
    ix, iy, iz = 1.0 / (A * A), 1.0 / (B * B), 1.0 / (C * C)
    cx, cy, cz = pos[..., 0], pos[..., 1], pos[..., 2]
    lx, ly, lz = look[..., 0], look[..., 1], look[..., 2]
    at = lx * lx * ix + ly * ly * iy + lz * lz * iz
    bt = 2.0 * (lx * cx * ix + ly * cy * iy + lz * cz * iz)
    ct = cx * cx * ix + cy * cy * iy + cz * cz * iz - 1.0
    disc = bt * bt - 4.0 * at * ct
    with np.errstate(invalid="ignore"):
        sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
        s1 = (-bt - sq) / (2.0 * at)
        s2 = (-bt + sq) / (2.0 * at)
        s = np.where(s1 >= 0, s1, np.where(s2 >= 0, s2, np.nan))
    return pos + s[..., None] * look


def geodetic_height_biaxial(xyz: np.ndarray, a: float, b: float) -> np.ndarray:
    """Height (m) of body-fixed points above the biaxial ellipsoid (a, b), along the normal.

    Uses Bowring's iteration to machine precision; matches usgscsm's
    ``computeEllipsoidElevation`` for converged inputs.
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    x, y, z = xyz[..., 0], xyz[..., 1], xyz[..., 2]
    p = np.hypot(x, y)
    e2 = 1.0 - (b * b) / (a * a)
    lat = np.arctan2(z, p * (1.0 - e2))
    for _ in range(8):
        s = np.sin(lat)
        n = a / np.sqrt(1.0 - e2 * s * s)
        lat = np.arctan2(z + e2 * n * s, p)
    s, c = np.sin(lat), np.cos(lat)
    n = a / np.sqrt(1.0 - e2 * s * s)
    # choose the better conditioned expression near the poles / the equator
    with np.errstate(divide="ignore", invalid="ignore"):
        h_eq = p / c - n
        h_pole = z / s - n * (1.0 - e2)
    return np.where(np.abs(c) > 0.5, h_eq, h_pole)
