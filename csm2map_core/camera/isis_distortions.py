"""Lens distortion models that ISIS defines and usgscsm does not (numba kernels).

Each model maps distorted focal-plane mm to undistorted mm (``*_remove``) and back
(``*_apply``), exactly as the ISIS distortion map of its camera does; where ISIS
iterates with a loose tolerance we solve the same equation to ~1e-13 mm, and report
a failure as NaN. Packed coefficients (see :mod:`csm2map_core.camera.distortion`):

- CASSIS (TgoCassisDistortionMap): c[0:18] the three CORR rows (distorted ->
  undistorted), c[18:36] the three DIST rows (undistorted -> distorted), c[36], c[37]
  the half width and height (mm) of the region where the rational forms hold (identity
  outside). ISIS fits the two directions separately, so apply(remove(p)) is p only to
  the fit's precision (~1e-3 px), in ISIS as here.
- MOCWA (MocWideAngleDistortionMap): c[0:6] the field-angle polynomial that removes
  the distortion, c[6:12] the one that applies it, c[12] the y scale.
- OCAMS (OsirisRexDistortionMap): c[0:5] k0..k4 of dr = k0 + k1 r + ... + k4 r^4 (r in
  undistorted mm from the centre), c[5], c[6] the centre (mm); distorted = u + dr (u - c).
"""

from __future__ import annotations

import math

from ..jit import ngjit

__all__ = ["CASSIS", "MOCWA", "OCAMS", "isis_remove", "isis_apply", "cassis_remove",
           "cassis_apply", "mocwa_remove", "mocwa_apply", "ocams_remove", "ocams_apply"]

# kind numbers in distortion.KINDS (7..9 are left for lunarorbiter, legendre, themisir)
CASSIS = 10
MOCWA = 11
OCAMS = 12

_TOL = 1e-13
_MAXIT = 60


@ngjit
def _chi_dot(x, y, c, i):
    return (c[i] * x * x + c[i + 1] * x * y + c[i + 2] * y * y + c[i + 3] * x
            + c[i + 4] * y + c[i + 5])


@ngjit
def _rational(x, y, c, i):
    """(A1 . chi, A2 . chi) / A3 . chi with the rows at c[i], c[i + 6], c[i + 12]."""
    if abs(x) > c[36] or abs(y) > c[37]:
        return x, y
    den = _chi_dot(x, y, c, i + 12)
    if den == 0.0:
        return math.nan, math.nan
    return _chi_dot(x, y, c, i) / den, _chi_dot(x, y, c, i + 6) / den


@ngjit
def cassis_remove(dx, dy, c):
    """CaSSIS: distorted mm -> undistorted mm (ISIS SetFocalPlane)."""
    return _rational(dx, dy, c, 0)


@ngjit
def cassis_apply(ux, uy, c):
    """CaSSIS: undistorted mm -> distorted mm (ISIS SetUndistortedFocalPlane)."""
    return _rational(ux, uy, c, 18)


@ngjit
def _odd_angle(angle, c, i):
    """angle * P(angle^2), P's six coefficients at c[i:i + 6] (Horner, as ISIS)."""
    a2 = angle * angle
    p = c[i + 5]
    for k in range(4, -1, -1):
        p = p * a2 + c[i + k]
    return p * angle


@ngjit
def mocwa_remove(dx, dy, c, f):
    """MOC WA: distorted mm -> undistorted mm (ISIS SetFocalPlane)."""
    sdy = dy / c[12]
    s = math.sqrt(dx * dx + sdy * sdy)
    if s == 0.0:
        return dx, sdy
    sp = f * math.tan(_odd_angle(math.atan(s / f), c, 0))
    return dx * sp / s, sdy * sp / s


@ngjit
def mocwa_apply(ux, uy, c, f):
    """MOC WA: undistorted mm -> distorted mm (ISIS SetUndistortedFocalPlane)."""
    sp = math.sqrt(ux * ux + uy * uy)
    if sp == 0.0:
        return ux, uy * c[12]
    s = f * math.tan(_odd_angle(math.atan(sp / f), c, 6))
    return ux * s / sp, uy * s / sp * c[12]


@ngjit
def _ocams_dr(x, y, c):
    rx, ry = x - c[5], y - c[6]
    r = math.sqrt(rx * rx + ry * ry)
    return c[0] + r * (c[1] + r * (c[2] + r * (c[3] + r * c[4]))), rx, ry, r


@ngjit
def ocams_apply(ux, uy, c):
    """OCAMS: undistorted mm -> distorted mm (closed form, ISIS SetUndistortedFocalPlane)."""
    dr, rx, ry, r = _ocams_dr(ux, uy, c)
    if r <= 1e-6:
        return ux, uy
    return ux + dr * rx, uy + dr * ry


@ngjit
def ocams_remove(dx, dy, c):
    """OCAMS: distorted mm -> undistorted mm: solve apply(u) = d (ISIS iterates the same
    fixed point, to 1e-6 mm)."""
    ux, uy = dx, dy
    for _ in range(_MAXIT):
        dr, rx, ry, r = _ocams_dr(ux, uy, c)
        nx, ny = dx - dr * rx, dy - dr * ry
        if r <= 1e-6:
            nx, ny = dx, dy
        if abs(nx - ux) <= _TOL and abs(ny - uy) <= _TOL:
            return nx, ny
        ux, uy = nx, ny
    return math.nan, math.nan


@ngjit
def isis_remove(kind, dx, dy, c, f):
    """Distorted mm -> undistorted mm for the models of this module."""
    if kind == CASSIS:
        return cassis_remove(dx, dy, c)
    if kind == MOCWA:
        return mocwa_remove(dx, dy, c, f)
    return ocams_remove(dx, dy, c)


@ngjit
def isis_apply(kind, ux, uy, c, f):
    """Undistorted mm -> distorted mm for the models of this module."""
    if kind == CASSIS:
        return cassis_apply(ux, uy, c)
    if kind == MOCWA:
        return mocwa_apply(ux, uy, c, f)
    return ocams_apply(ux, uy, c)
