"""Lens distortion maps that ISIS's cameras define and usgscsm does not hold.

Each model is ISIS's map as its source writes it (docs/distortion.md gives the formulas,
the ISD blocks and the figures): ``remove`` is ISIS's ``SetFocalPlane`` (distorted ->
undistorted mm, image -> ground), ``apply`` its ``SetUndistortedFocalPlane``
(undistorted -> distorted, ground -> image, the direction cam2map projects with).
Where ISIS has a closed form we evaluate it; where ISIS iterates we solve the same
equation to ~1e-13 mm (Newton's method, or ISIS's own fixed point, tightened) instead
of its loose stopping rules, NaN where it does not converge; where ISIS fits each
direction on its own (its undistorted -> distorted is not the inverse of the other
direction) ``apply`` is ISIS's fit, so that ground_to_image gives cam2map's pixels, and
``remove`` stays ISIS's forward map.

The models, by ISD block: the ISIS file (under isis/src/) and function, then what
``remove`` and ``apply`` do.

- ``themisir``: odyssey/objs/ThemisIrCamera/ThemisIrDistortionMap.cpp; remove the
  closed-form root, apply closed form.
- ``legendre``: newhorizons/objs/NewHorizonsMvicFrameCamera/
  NewHorizonsMvicFrameCameraDistortionMap.cpp and NewHorizonsMvicTdiCamera/
  NewHorizonsMvicTdiCameraDistortionMap.cpp; remove closed form, apply solved.
- ``lunarorbiter``: lo/objs/LoHighCamera/LoHighDistortionMap.cpp; remove closed form,
  apply ISIS's closed-form approximation of the inverse.
- ``lomedium``: lo/objs/LoMediumCamera/LoMediumDistortionMap.cpp; remove ISIS's fixed
  point for the undistorted radius, solved; apply closed form.
- ``chandrayaan1m3`` and ``clementineuvvis`` (one formula):
  chandrayaan1/objs/Chandrayaan1M3Camera/Chandrayaan1M3DistortionMap.cpp and
  clementine/objs/UvvisCamera/ClementineUvvisDistortionMap.cpp; remove closed form,
  apply ISIS's fixed point (about the origin, then shifted by the principal point), solved.
- ``kaguyami``: kaguya/objs/KaguyaMiCamera/KaguyaMiCameraDistortionMap.cpp; remove closed
  form, apply solved (ISIS: the polynomial's nearest real root, the same point).
- ``mocwa``: mgs/objs/MocWideAngleCamera/MocWideAngleDistortionMap.cpp; remove closed form
  (p_coefs), apply ISIS's fitted inverse (p_icoefs).
- ``cassis``: tgo/objs/TgoCassisCamera/TgoCassisDistortionMap.cpp; remove the CORR
  rational form, apply ISIS's fitted DIST form.
- ``ocams``: osirisrex/objs/OsirisRexOcamsCamera/OsirisRexDistortionMap.cpp; remove solved
  (ISIS iterates), apply closed form.
- ``lrowac``: lro/objs/LroWideAngleCamera/LroWideAngleCameraDistortionMap.cpp; remove
  closed form, apply solved.
- ``themisvis``: odyssey/objs/ThemisVisCamera/ThemisVisDistortionMap.cpp; remove solved
  (ISIS iterates), apply closed form.
- ``apollometric``: apollo/objs/ApolloMetricCamera/ApolloMetricDistortionMap.cpp; remove
  closed form, apply solved.
- ``nhlorri``: newhorizons/objs/NewHorizonsLorriCamera/NewHorizonsLorriDistortionMap.cpp;
  remove closed form, apply solved.
- ``hyb2onc``: hayabusa2/objs/Hyb2OncCamera/Hyb2OncDistortionMap.cpp; remove closed form
  (a scale), apply the identity (ISIS's loop never runs).
- ``reseau``: base/objs/ReseauDistortionMap/ReseauDistortionMap.cpp (:mod:`.isis_reseau`);
  remove and apply ISIS's two local fits.

Paths are under isis/src/ of the ISIS repository. ``apply`` and ``remove`` therefore
invert each other to ~1e-13 mm except where ISIS's own pair does not: ``lunarorbiter``,
``mocwa``, ``cassis``, ``hyb2onc``, ``reseau``, and ``chandrayaan1m3`` /
``clementineuvvis`` with a principal point off the origin (:data:`FITTED`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping

import numpy as np

from ..jit import ngjit
from .isd_access import IsdReader
from .isis_reseau import pack_reseau, reseau_apply, reseau_remove

__all__ = ["pack_themisir", "pack_legendre", "pack_lunarorbiter", "pack_m3", "pack_kaguyami",
           "pack_mocwa", "pack_cassis", "pack_ocams", "pack_lrowac", "pack_themisvis",
           "pack_apollometric", "pack_nhlorri", "pack_lomedium", "pack_hyb2onc", "pack_reseau",
           "pack_marci",
           "isis_model", "exact_inverse", "THEMISIR", "LEGENDRE", "LUNARORBITER", "M3",
           "KAGUYAMI", "MOCWA", "CASSIS", "OCAMS", "LROWAC", "THEMISVIS", "APOLLOMETRIC",
           "NHLORRI", "LOMEDIUM", "HYB2ONC", "RESEAU", "MARCI"]

#: The models, numbered as ``isis_model`` takes them.
THEMISIR, LEGENDRE, LUNARORBITER, M3, KAGUYAMI, MOCWA, CASSIS, OCAMS = 0, 1, 2, 3, 4, 5, 6, 7
LROWAC, THEMISVIS, APOLLOMETRIC, NHLORRI, LOMEDIUM, HYB2ONC, RESEAU = 8, 9, 10, 11, 12, 13, 14
MARCI = 15
#: Models whose ``apply`` is ISIS's own fit or approximation, not the inverse of ``remove``.
FITTED = frozenset({LUNARORBITER, MOCWA, CASSIS, HYB2ONC, RESEAU})
#: _branch's codes for the functions Newton's method inverts besides the ``remove`` maps.
_LEGENDRE_BRANCH, _M3_CENTRED, _THEMISVIS_APPLY = 100, 101, 102

_TOL = 1e-13  # mm; relative (1e-15 of the point's |x| + |y|) past 100 mm
_MAXIT = 60
#: Offsets into the packed Legendre vector.
_L_HX, _L_HY, _L_LINE, _L_PITCH, _L_X, _L_Y, _L_COL, _L_ROW = 0, 1, 2, 3, 5, 25, 45, 51
_EDGE = 1e-9  # mm; a root this close to the detector's edge lies on it (rounding)
_LO_SKIP_R2 = 1.0e-6  # mm^2; ISIS leaves the point of symmetry's neighbourhood alone
_MOC_SMALL_S2 = 1.0e-6  # mm^2; MOC WA and Hayabusa2 ONC leave the centre alone
#: LoMediumDistortionMap: its reference radius (pixels) and the focal plane it accepts (mm)
_LOM_SREF = 5000.0
_LOM_REMOVE_X, _LOM_APPLY_X, _LOM_Y = 45.79142767, 41.85, 35.09


# ------------------------------------------------------------------------- THEMIS IR


@ngjit
def themisir_remove(dx, dy, c):
    """Distorted -> undistorted mm (ThemisIrDistortionMap::SetFocalPlane)."""
    rad = (1.0 + c[1]) * (1.0 + c[1]) + 4.0 * c[2] * dy
    if rad < 0.0:
        return math.nan, math.nan
    den = 1.0 + c[1] + math.sqrt(rad)
    if den == 0.0:
        return math.nan, math.nan
    return dx / c[0], 2.0 * dy / den


@ngjit
def themisir_apply(ux, uy, c):
    """Undistorted -> distorted mm (ThemisIrDistortionMap::SetUndistortedFocalPlane)."""
    return ux * c[0], uy + c[1] * uy + c[2] * uy * uy


# ------------------------------------------------------------------ New Horizons MVIC


@ngjit
def _legendre(t):
    """P_1 ... P_5 at t (P_0 = 1)."""
    t2 = t * t
    return (t, 0.5 * (3.0 * t2 - 1.0), 0.5 * t * (5.0 * t2 - 3.0),
            0.125 * ((35.0 * t2 - 30.0) * t2 + 3.0), 0.125 * t * ((63.0 * t2 - 70.0) * t2 + 15.0))


@ngjit
def _legendre_sum(c, o, x1, x2, x3, x4, x5, y1, y2, y3, y4, y5):
    """ISIS's 20 products P_i(x) P_j(y), i + j = 1 ... 5, weighted by c[o:o + 20]."""
    return (c[o] * y1 + c[o + 1] * x1
            + c[o + 2] * y2 + c[o + 3] * x1 * y1 + c[o + 4] * x2
            + c[o + 5] * y3 + c[o + 6] * x1 * y2 + c[o + 7] * x2 * y1 + c[o + 8] * x3
            + c[o + 9] * y4 + c[o + 10] * x1 * y3 + c[o + 11] * x2 * y2 + c[o + 12] * x3 * y1
            + c[o + 13] * x4
            + c[o + 14] * y5 + c[o + 15] * x1 * y4 + c[o + 16] * x2 * y3 + c[o + 17] * x3 * y2
            + c[o + 18] * x4 * y1 + c[o + 19] * x5)


@ngjit
def _legendre_branch(dx, dy, c):
    """The on-detector branch of ``legendre_remove``, without the detector test."""
    hx, hy, line = c[_L_HX], c[_L_HY], c[_L_LINE] > 0.0
    xs = -dx / hx
    ys = 0.0 if line else -dy / hy
    x1, x2, x3, x4, x5 = _legendre(xs)
    y1, y2, y3, y4, y5 = _legendre(ys)
    ux = -(xs + _legendre_sum(c, _L_X, x1, x2, x3, x4, x5, y1, y2, y3, y4, y5)) * hx
    if not line:
        dely = _legendre_sum(c, _L_Y, x1, x2, x3, x4, x5, y1, y2, y3, y4, y5)
        return ux, -(ys + dely) * hy
    pitch = c[_L_PITCH]
    s = hx / pitch + 0.5 - dx / pitch  # ISIS's detector sample (2500.5 - x / 0.013)
    rx = 0.0
    ry = 0.0
    sk = 1.0
    for k in range(1, 6):
        sk *= s
        rx += c[_L_COL + k] * sk
        ry += c[_L_ROW + k] * sk
    return ux - rx * pitch, dy + ry * pitch


@ngjit
def _on_legendre_detector(x, y, c, slack):
    return abs(x) <= c[_L_HX] + slack and (c[_L_LINE] > 0.0 or abs(y) <= c[_L_HY] + slack)


@ngjit
def legendre_remove(dx, dy, c):
    """Distorted -> undistorted mm (NewHorizonsMvic{Frame,Tdi}CameraDistortionMap)."""
    if not _on_legendre_detector(dx, dy, c, 0.0):
        return dx, dy
    return _legendre_branch(dx, dy, c)


@ngjit
def legendre_apply(ux, uy, c):
    """Undistorted -> distorted mm: the on-detector root, else the off-detector identity."""
    x, y = _solve(ux, uy, c, _LEGENDRE_BRANCH)
    if math.isfinite(x) and _on_legendre_detector(x, y, c, _EDGE):
        hx, hy = c[_L_HX], c[_L_HY]  # onto the detector, where legendre_remove takes it
        if c[_L_LINE] > 0.0:
            return min(max(x, -hx), hx), y
        return min(max(x, -hx), hx), min(max(y, -hy), hy)
    if not _on_legendre_detector(ux, uy, c, 0.0):
        return ux, uy
    return math.nan, math.nan


# --------------------------------------------------------------------- Lunar Orbiter


@ngjit
def lunarorbiter_remove(dx, dy, c):
    """Distorted -> undistorted mm (LoHighDistortionMap::SetFocalPlane)."""
    factor = 1.0 + c[0] * dx + c[1] * dy
    pcx, pcy = dx * factor, dy * factor
    ex, ey = pcx - c[2], pcy - c[3]
    r2 = ex * ex + ey * ey
    if r2 <= _LO_SKIP_R2:
        return pcx, pcy
    g = c[4] + c[5] * r2
    return pcx - g * ex, pcy - g * ey


@ngjit
def lunarorbiter_apply(ux, uy, c):
    """Undistorted -> distorted mm (LoHighDistortionMap::SetUndistortedFocalPlane): ISIS's
    closed-form approximation, the radial term at the undistorted point and 1 - p for
    1 / (1 + p) of the perspective factor (up to 0.007 px from the exact inverse on LO3)."""
    ex, ey = ux - c[2], uy - c[3]
    r2 = ex * ex + ey * ey
    pcx, pcy = ux, uy
    if r2 > _LO_SKIP_R2:
        g = c[4] + r2 * c[5]
        pcx, pcy = ux + ex * g, uy + ey * g
    factor = 1.0 - c[0] * pcx - c[1] * pcy
    return pcx * factor, pcy * factor


# ---------------------------------------------------------- Chandrayaan-1 M3, Kaguya MI


@ngjit
def _m3_terms(x, y, c):
    """The radial and decentering terms of Chandrayaan1M3DistortionMap at (x, y) taken
    from the principal point."""
    rr = x * x + y * y
    dr = c[2] + c[3] * rr + c[4] * rr * rr
    return (x * dr + c[5] * (rr + 2.0 * x * x) + 2.0 * c[6] * x * y,
            y * dr + 2.0 * c[5] * x * y + c[6] * (rr + 2.0 * y * y))


@ngjit
def m3_remove(dx, dy, c):
    """Distorted -> undistorted mm (Chandrayaan1M3DistortionMap::SetFocalPlane, and
    ClementineUvvisDistortionMap's): u = d + terms(d - pp)."""
    tx, ty = _m3_terms(dx - c[0], dy - c[1], c)
    return dx + tx, dy + ty


@ngjit
def m3_apply(ux, uy, c):
    """Undistorted -> distorted mm (their SetUndistortedFocalPlane): ISIS's fixed point
    t = u - terms(t), taken about the origin, then d = t + pp (the inverse of ``remove``
    only where pp = 0)."""
    tx, ty = _solve(ux, uy, c, _M3_CENTRED)
    return tx + c[0], ty + c[1]


@ngjit
def lrowac_remove(dx, dy, c):
    """Distorted -> undistorted mm (LroWideAngleCameraDistortionMap::SetFocalPlane)."""
    rr = dx * dx + dy * dy
    dr = 1.0 + rr * (c[0] + rr * (c[1] + rr * c[2]))
    return dx * dr, dy * dr


@ngjit
def themisvis_apply(ux, uy, c):
    """Undistorted -> distorted mm (ThemisVisDistortionMap::SetUndistortedFocalPlane);
    c = [IR pitch, line offset, cx0, cy0, cy1, cy2]: in IR pixels j = y / pitch,
    dj = cy0 - cy1 j + cy2 j^2, d = (x (1 + cx0 (line offset - j)), (j + dj) pitch)."""
    j = uy / c[0]
    dj = c[3] - c[4] * j + c[5] * j * j
    return ux * (1.0 + c[2] * (c[1] - j)), (j + dj) * c[0]


@ngjit
def kaguyami_remove(dx, dy, c):
    """Distorted -> undistorted mm (KaguyaMiCameraDistortionMap::SetFocalPlane)."""
    px = c[2] + dy * (c[3] + dy * (c[4] + dy * c[5]))
    py = c[6] + dy * (c[7] + dy * (c[8] + dy * c[9]))
    return dx + c[0] + px, dy + c[1] + py


@ngjit
def _mocwa_angle(a, c, first):
    a2 = a * a
    out = c[first + 5]
    for i in range(first + 4, first - 1, -1):
        out = out * a2 + c[i]
    return out * a


@ngjit
def mocwa_apply(ux, uy, c):
    """Undistorted -> distorted mm (MocWideAngleDistortionMap::SetUndistortedFocalPlane):
    ISIS's fitted inverse, the field angle a' -> a' Q(a'^2) (p_icoefs)."""
    sp2 = ux * ux + uy * uy
    if sp2 <= _MOC_SMALL_S2:
        return ux, uy * c[1]
    sp = math.sqrt(sp2)
    s = c[0] * math.tan(_mocwa_angle(math.atan(sp / c[0]), c, 8))
    return ux * s / sp, uy * s / sp * c[1]


@ngjit
def mocwa_remove(dx, dy, c):
    """Distorted -> undistorted mm (MocWideAngleDistortionMap::SetFocalPlane, p_coefs)."""
    f, sdy = c[0], dy / c[1]
    s2 = dx * dx + sdy * sdy
    if s2 <= _MOC_SMALL_S2:
        return dx, sdy
    s = math.sqrt(s2)
    sp = f * math.tan(_mocwa_angle(math.atan(s / f), c, 2))
    return dx * sp / s, sdy * sp / s


# ------------------------------------------------------------------ TGO CaSSIS, OCAMS


@ngjit
def _chi_dot(x, y, c, i):
    return (c[i] * x * x + c[i + 1] * x * y + c[i + 2] * y * y + c[i + 3] * x
            + c[i + 4] * y + c[i + 5])


@ngjit
def cassis_rational(x, y, c, i):
    """(A1 . chi, A2 . chi) / A3 . chi, rows at c[i], c[i + 6], c[i + 12]; identity off
    the detector (TgoCassisDistortionMap: CORR rows at 0 remove, DIST rows at 18 apply)."""
    if abs(x) > c[36] or abs(y) > c[37]:
        return x, y
    den = _chi_dot(x, y, c, i + 12)
    if den == 0.0:
        return math.nan, math.nan
    return _chi_dot(x, y, c, i) / den, _chi_dot(x, y, c, i + 6) / den


@ngjit
def _ocams_dr(x, y, c):
    rx, ry = x - c[5], y - c[6]
    r = math.sqrt(rx * rx + ry * ry)
    return c[0] + r * (c[1] + r * (c[2] + r * (c[3] + r * c[4]))), rx, ry, r


@ngjit
def ocams_apply(ux, uy, c):
    """Undistorted -> distorted mm (OsirisRexDistortionMap::SetUndistortedFocalPlane)."""
    dr, rx, ry, r = _ocams_dr(ux, uy, c)
    if r <= 1e-6:
        return ux, uy
    return ux + dr * rx, uy + dr * ry


@ngjit
def ocams_remove(dx, dy, c):
    """Distorted -> undistorted mm: the fixed point u = d - dr(u) (u - c) that ISIS's
    SetFocalPlane iterates, to ~1e-13 mm (NaN: no convergence)."""
    ux, uy = dx, dy
    for _ in range(_MAXIT):
        dr, rx, ry, r = _ocams_dr(ux, uy, c)
        nx, ny = (dx, dy) if r <= 1e-6 else (dx - dr * rx, dy - dr * ry)
        if abs(nx - ux) <= _TOL and abs(ny - uy) <= _TOL:
            return nx, ny
        ux, uy = nx, ny
    return math.nan, math.nan


# ------------------------------------------ Apollo Metric, LORRI, LO medium, Hayabusa2


@ngjit
def apollometric_remove(dx, dy, c):
    """Distorted -> undistorted mm (ApolloMetricDistortionMap::SetFocalPlane); c = [xp, yp,
    k1, k2, k3, j1, j2, t0]: about the principal point, u = x (1 + k1 r^2 + k2 r^4 +
    k3 r^6) + (j1 r^2 + j2 r^4) (-sin t0, cos t0). ISIS's undistorted point stays taken
    from the principal point."""
    x, y = dx - c[0], dy - c[1]
    rr = x * x + y * y
    dr = 1.0 + rr * (c[2] + rr * (c[3] + rr * c[4]))
    dt = rr * (c[5] + rr * c[6])
    return dr * x - dt * math.sin(c[7]), dr * y + dt * math.cos(c[7])


@ngjit
def nhlorri_remove(dx, dy, c):
    """Distorted -> undistorted mm (NewHorizonsLorriDistortionMap::SetFocalPlane);
    c = [e2, e5, e6]: u = d (1 - e2 r^2 - e5 y - e6 x)."""
    dr = 1.0 - (dx * dx + dy * dy) * c[0] - dy * c[1] - dx * c[2]
    return dx * dr, dy * dr


@ngjit
def _lom_pixels(x, y, c):
    """Detector pixels from the distortion centre: A (p - centre), A the iTrans matrix."""
    ex, ey = x - c[4], y - c[5]
    return c[0] * ex + c[1] * ey, c[2] * ex + c[3] * ey


@ngjit
def _lom_ds(s, c):
    """LoMediumDistortionMap's radial distortion (pixels) at undistorted radius s."""
    n = s / _LOM_SREF
    return n * (c[6] + n * n * (c[7] + n * n * c[8]))


@ngjit
def lomedium_remove(dx, dy, c):
    """Distorted -> undistorted mm (LoMediumDistortionMap::SetFocalPlane); c = [iTrans
    matrix (4: sample row, line row), centre x, y (mm), k0, k1, k2]. In detector pixels
    from the point of symmetry, the undistorted radius s solves s + dS(s) = r (ISIS's
    fixed point s = r - dS(s), run to 1e-12 px here; NaN if it does not settle)."""
    if abs(dx) > _LOM_REMOVE_X or abs(dy) > _LOM_Y:
        return math.nan, math.nan
    ps, pl = _lom_pixels(dx, dy, c)
    r = math.sqrt(ps * ps + pl * pl)
    if r <= 1e-6:
        return dx, dy
    ds = _lom_ds(r, c)
    for _ in range(_MAXIT):
        last = ds
        ds = _lom_ds(r - ds, c)
        if abs(ds - last) <= 1e-12 * max(1.0, abs(ds)):
            ratio = (r - ds) / r
            return c[4] + (dx - c[4]) * ratio, c[5] + (dy - c[5]) * ratio
        if not abs(ds) < 1e9:
            break
    return math.nan, math.nan


@ngjit
def lomedium_apply(ux, uy, c):
    """Undistorted -> distorted mm (LoMediumDistortionMap::SetUndistortedFocalPlane):
    d = centre + (u - centre) (1 + (k0 + k1 r^2 + k2 r^4) / 5000), r = |A (u - centre)|
    / 5000 (closed form)."""
    if abs(ux) > _LOM_APPLY_X or abs(uy) > _LOM_Y:
        return math.nan, math.nan
    ps, pl = _lom_pixels(ux, uy, c)
    rp2 = ps * ps + pl * pl
    if rp2 < 1e-6:
        return ux, uy
    rp2 /= _LOM_SREF * _LOM_SREF
    g = 1.0 + (c[6] + rp2 * (c[7] + rp2 * c[8])) / _LOM_SREF
    return c[4] + (ux - c[4]) * g, c[5] + (uy - c[5]) * g


@ngjit
def hyb2onc_remove(dx, dy, c):
    """Distorted -> undistorted mm (Hyb2OncDistortionMap::SetFocalPlane): u = d (k0 +
    k1 q^2 + k2 q^4) with q = |d|^2 (ISIS's "r"), the identity where q <= 1e-6.
    Its SetUndistortedFocalPlane returns u unchanged (its loop starts with r equal to
    rPrevious), so ``apply`` is the identity (``isis_model``)."""
    q = dx * dx + dy * dy
    if q <= _MOC_SMALL_S2:
        return dx, dy
    q2 = q * q
    dr = c[0] + c[1] * q2 + c[2] * q2 * q2
    return dr * dx, dr * dy


# -------------------------------------------------------------------------- MRO MARCI


@ngjit
def marci_remove(dx, dy, c):
    """Distorted -> undistorted mm (MarciDistortionMap::SetFocalPlane); c = [pitch, k0..k3,
    filter]."""
    px, py = dx / c[0], dy / c[0]
    r2 = px * px + py * py
    if r2 <= 1.0e-3:
        return dx, dy
    g = c[1] + r2 * (c[2] + r2 * (c[3] + r2 * c[4]))
    return px * g * c[0], py * g * c[0]


@ngjit
def _marci_guess(ux, band):
    """MarciDistortionMap::GuessDx: the first guess of the distorted x (px), per filter."""
    if abs(ux) < 1.0:
        return ux
    if band == 0.0 or band == 4.0:  # BLUE, NIR
        return 1.4101 * math.log(abs(ux))
    if band == 1.0 or band == 3.0:  # GREEN, RED
        return 1.1039 * math.log(abs(ux))
    if band == 2.0:  # ORANGE
        return 0.8963 * math.log(abs(ux)) + 2.1644
    return ux


@ngjit
def marci_apply(ux, uy, c):
    """Undistorted -> distorted mm (MarciDistortionMap::SetUndistortedFocalPlane): ISIS's
    Newton iteration on the distorted radius, from its per-filter guess."""
    pitch = c[0]
    upx, upy = ux / pitch, uy / pitch
    ru = math.sqrt(upx * upx + upy * upy)
    if ru <= 1.0e-6:
        return ux, uy
    gx = _marci_guess(upx, c[5])
    rd = math.sqrt(gx * gx + upy * upy)
    delta = 1.0
    it = 0
    while abs(delta) > 1.0e-9:
        if abs(delta) > 1.0e30 or it > 50 or rd == 0.0:
            return math.nan, math.nan
        rd2 = rd * rd
        f = c[1] + rd2 * (c[2] + rd2 * (c[3] + rd2 * c[4])) - ru / rd
        df = rd * (2.0 * c[2] + rd2 * (4.0 * c[3] + rd2 * 6.0 * c[4])) + ru / rd2
        delta = f / df
        rd -= delta
        it += 1
    return upx * rd / ru * pitch, upy * rd / ru * pitch


# --------------------------------------------------------------------------- dispatch


@ngjit
def isis_model(model, apply, x, y, c):
    """``model`` (one of the module's model numbers) at focal-plane (x, y) mm: ``apply``
    (undistorted -> distorted, NaN where it has no solution) or remove."""
    if model == THEMISIR:
        return themisir_apply(x, y, c) if apply else themisir_remove(x, y, c)
    if model == LEGENDRE:
        return legendre_apply(x, y, c) if apply else legendre_remove(x, y, c)
    if model == CASSIS:
        return cassis_rational(x, y, c, 18 if apply else 0)
    if model == OCAMS:
        return ocams_apply(x, y, c) if apply else ocams_remove(x, y, c)
    if model == RESEAU:
        return reseau_apply(x, y, c) if apply else reseau_remove(x, y, c)
    if model == THEMISVIS:
        return themisvis_apply(x, y, c) if apply else _solve(x, y, c, _THEMISVIS_APPLY)
    if model == MARCI:
        return marci_apply(x, y, c) if apply else marci_remove(x, y, c)
    if not apply:
        return _branch(x, y, c, model)  # the closed-form remove maps
    if model == LUNARORBITER:
        return lunarorbiter_apply(x, y, c)
    if model == MOCWA:
        return mocwa_apply(x, y, c)
    if model == M3:
        return m3_apply(x, y, c)
    if model == LOMEDIUM:
        return lomedium_apply(x, y, c)
    if model == HYB2ONC:
        return x, y
    # KAGUYAMI, LROWAC, APOLLOMETRIC, NHLORRI: Newton's method on the closed-form remove
    return _solve(x, y, c, model)


def exact_inverse(model: int, coeffs: np.ndarray) -> bool:
    """True when ``apply`` inverts ``remove`` (to ~1e-13 mm): not for ISIS's fitted or
    approximate inverses (:data:`FITTED`), nor for M3 / UVVIS with a principal point."""
    if model in FITTED:
        return False
    return not (model == M3 and (coeffs[0] != 0.0 or coeffs[1] != 0.0))


# -------------------------------------------------------------------------- inversion


@ngjit
def _branch(x, y, c, which):
    """The closed-form maps Newton's method inverts (``which``: a model number or one of
    the _*_BRANCH / _M3_CENTRED / _THEMISVIS_APPLY codes)."""
    if which == _LEGENDRE_BRANCH:
        return _legendre_branch(x, y, c)
    if which == _M3_CENTRED:
        tx, ty = _m3_terms(x, y, c)
        return x + tx, y + ty
    if which == _THEMISVIS_APPLY:
        return themisvis_apply(x, y, c)
    if which == M3:
        return m3_remove(x, y, c)
    if which == KAGUYAMI:
        return kaguyami_remove(x, y, c)
    if which == MOCWA:
        return mocwa_remove(x, y, c)
    if which == LROWAC:
        return lrowac_remove(x, y, c)
    if which == APOLLOMETRIC:
        return apollometric_remove(x, y, c)
    if which == NHLORRI:
        return nhlorri_remove(x, y, c)
    if which == LOMEDIUM:
        return lomedium_remove(x, y, c)
    if which == HYB2ONC:
        return hyb2onc_remove(x, y, c)
    return lunarorbiter_remove(x, y, c)


@ngjit
def _solve(tx, ty, c, which):
    """Solve _branch(p) = t for p by Newton's method from p = t (NaN: no convergence)."""
    tol = _TOL * max(1.0, 0.01 * (abs(tx) + abs(ty)))
    x, y = tx, ty
    for _ in range(_MAXIT):
        gx, gy = _branch(x, y, c, which)
        rx, ry = tx - gx, ty - gy
        if abs(rx) + abs(ry) <= tol:
            return x, y
        h = 1e-7 * (1.0 + abs(x) + abs(y))
        ax, ay = _branch(x + h, y, c, which)
        bx, by = _branch(x, y + h, c, which)
        jxx, jyx = (ax - gx) / h, (ay - gy) / h
        jxy, jyy = (bx - gx) / h, (by - gy) / h
        det = jxx * jyy - jxy * jyx
        if det == 0.0 or not math.isfinite(det):
            break
        x += (jyy * rx - jxy * ry) / det
        y += (jxx * ry - jyx * rx) / det
    return math.nan, math.nan


# --------------------------------------------------------------------------- parsing


def pack_themisir(reader: IsdReader, base: str) -> np.ndarray:
    """[k, alpha1, alpha2] of a ``themisir`` block."""
    k = reader.float(base + ".k")
    if k == 0.0:
        raise reader.error(base + ".k", "is 0", "give ISIS's band factor (about 0.99)")
    return np.array([k, reader.float(base + ".alpha1"), reader.float(base + ".alpha2")])


def pack_legendre(reader: IsdReader, base: str) -> np.ndarray:
    """The packed Legendre vector (see the module docstring) of a ``legendre`` block."""
    line = reader.get("name_model", "") == "USGS_ASTRO_LINE_SCANNER_SENSOR_MODEL"
    its = reader.array("focal2pixel_samples", (3,))
    scale = math.hypot(its[1], its[2])  # detector samples per mm
    if scale == 0.0:
        raise reader.error("focal2pixel_samples", "has no scale", "check the iTrans")
    pitch = 1.0 / scale
    c = np.zeros(_L_ROW + 6)
    c[_L_HX] = 0.5 * reader.float("image_samples") * pitch
    c[_L_HY] = 0.5 * reader.float("image_lines") * pitch
    c[_L_LINE] = float(line)
    c[_L_PITCH] = pitch
    c[_L_X:_L_X + 20] = reader.array(base + ".x_coefficients", (20,))
    c[_L_Y:_L_Y + 20] = reader.array(base + ".y_coefficients", (20,))
    for name, offset in (("col", _L_COL), ("row", _L_ROW)):
        key = f"{base}.residual_{name}_coefficients"
        if reader.has(key):
            if not line:
                raise reader.error(key, "is for MVIC TDI line scanners only",
                                   "drop it from a framing camera's ISD")
            c[offset:offset + 6] = reader.array(key, (6,))
    return c


def pack_lunarorbiter(reader: IsdReader, base: str) -> np.ndarray:
    """[px, py, x0, y0, k0, k1] of a ``lunarorbiter`` block (k from ``coefficients`` or
    the ISD's naif_keywords, see the module docstring)."""
    px, py = reader.float(base + ".perspective_x"), reader.float(base + ".perspective_y")
    x0, y0 = reader.float(base + ".center_point_x"), reader.float(base + ".center_point_y")
    if reader.has(base + ".coefficients"):
        k = reader.array(base + ".coefficients", (2,))
    else:
        k = _lo_od_k(reader, base, px, py)
    return np.array([px, py, x0, y0, k[0], k[1]])


def pack_m3(reader: IsdReader, base: str) -> np.ndarray:
    """[xp, yp, k1, k2, k3, p1, p2] of a ``chandrayaan1m3`` block."""
    return np.concatenate([reader.array(base + ".principal_point", (2,)),
                           reader.array(base + ".coefficients", (3,)),
                           reader.array(base + ".decentering", (2,))])


def pack_kaguyami(reader: IsdReader, base: str) -> np.ndarray:
    """[bx, by, x0..x3, y0..y3] of a ``kaguyami`` block (3 terms padded with 0)."""
    c = np.zeros(10)
    c[0], c[1] = reader.float(base + ".boresight_x"), reader.float(base + ".boresight_y")
    for name, offset in (("x", 2), ("y", 6)):
        v = np.asarray(reader.get(f"{base}.{name}"), dtype=float).ravel()
        if v.size not in (3, 4) or not np.all(np.isfinite(v)):
            raise reader.error(f"{base}.{name}", f"has {v.size} values",
                               "give the IK's 3 (VIS) or 4 (NIR) DISTORTION_COEF values")
        c[offset:offset + v.size] = v
    return c


def pack_mocwa(reader: IsdReader, base: str) -> np.ndarray:
    """[f, scale, c0..c5, ic0..ic5] of a ``mocwa`` block (f: the ISD's focal length)."""
    scale = reader.float(base + ".y_scale")
    if scale == 0.0:
        raise reader.error(base + ".y_scale", "is 0", "give ISIS's p_scale (about 1)")
    return np.concatenate([[reader.float("focal_length_model.focal_length"), scale],
                           reader.array(base + ".coefficients", (6,)),
                           reader.array(base + ".inverse_coefficients", (6,))])


def pack_cassis(reader: IsdReader, base: str) -> np.ndarray:
    """[CORR rows, DIST rows, half width, half height] of a ``cassis`` block."""
    return np.concatenate([reader.array(base + ".correction", (3, 6)).ravel(),
                           reader.array(base + ".distortion", (3, 6)).ravel(),
                           [reader.float(base + ".half_width"),
                            reader.float(base + ".half_height")]])


def pack_ocams(reader: IsdReader, base: str) -> np.ndarray:
    """[k0..k4, x0, y0] of an ``ocams`` block."""
    return np.concatenate([reader.array(base + ".coefficients", (5,)),
                           [reader.float(base + ".center_x"), reader.float(base + ".center_y")]])


def pack_lrowac(reader: IsdReader, base: str) -> np.ndarray:
    """[k1, k2, k3] of an ``lrowac`` block (the filter's OD_K; 2 values: k3 = 0)."""
    v = np.asarray(reader.get(base + ".coefficients"), dtype=float).ravel()
    if v.size not in (2, 3) or not np.all(np.isfinite(v)):
        raise reader.error(base + ".coefficients", f"has {v.size} values",
                           "give the filter's INS<code>_OD_K (2 or 3 values)")
    return np.concatenate([v, np.zeros(3 - v.size)])


def pack_themisvis(reader: IsdReader, base: str) -> np.ndarray:
    """[IR pitch, line offset, cx0, cy0, cy1, cy2] of a ``themisvis`` block."""
    pitch = reader.float(base + ".ir_pixel_pitch")
    if pitch == 0.0:
        raise reader.error(base + ".ir_pixel_pitch", "is 0", "give ISIS's 0.05 mm")
    return np.concatenate([[pitch, reader.float(base + ".line_offset")],
                           reader.array(base + ".cx", (1,)), reader.array(base + ".cy", (3,))])


def pack_apollometric(reader: IsdReader, base: str) -> np.ndarray:
    """[xp, yp, k1, k2, k3, j1, j2, t0] of an ``apollometric`` block (the IK's PP, OD_K and
    DECENTER: j1, j2 and the angle t0 in radians)."""
    return np.concatenate([reader.array(base + ".principal_point", (2,)),
                           reader.array(base + ".coefficients", (3,)),
                           reader.array(base + ".decentering", (3,))])


def pack_nhlorri(reader: IsdReader, base: str) -> np.ndarray:
    """[e2, e5, e6] of an ``nhlorri`` block (the IK's OOC_EM)."""
    return reader.array(base + ".coefficients", (3,))


def pack_lomedium(reader: IsdReader, base: str) -> np.ndarray:
    """[iTrans matrix (4), centre x, y (mm), k0, k1, k2] of a ``lomedium`` block: its
    ``point_of_symmetry`` (the IK's, detector pixels: sample offset subtracted from,
    line offset added to the boresight's) and ``coefficients`` (OD_K), with the ISD's
    own iTrans."""
    its = reader.array("focal2pixel_samples", (3,))
    itl = reader.array("focal2pixel_lines", (3,))
    matrix = np.array([[its[1], its[2]], [itl[1], itl[2]]])
    if np.linalg.det(matrix) == 0.0:
        raise reader.error("focal2pixel_samples", "and focal2pixel_lines are singular",
                           "check the iTrans")
    pos = reader.array(base + ".point_of_symmetry", (2,))
    centre = np.linalg.solve(matrix, [-pos[0], pos[1]])
    return np.concatenate([matrix.ravel(), centre, reader.array(base + ".coefficients", (3,))])


def pack_hyb2onc(reader: IsdReader, base: str) -> np.ndarray:
    """[k0, k1, k2] of a ``hyb2onc`` block (the IK's OD_K)."""
    return reader.array(base + ".coefficients", (3,))


def pack_marci(reader: IsdReader, base: str) -> np.ndarray:
    """[pitch, k0..k3, filter] of a ``marci`` block."""
    pitch = reader.float(base + ".pixel_pitch")
    if not pitch > 0.0:
        raise reader.error(base + ".pixel_pitch", f"is {pitch}", "give INS<ik>_PIXEL_SIZE (mm)")
    return np.concatenate([[pitch], reader.array(base + ".coefficients", (4,)),
                           [reader.float(base + ".filter")]])


def _lo_od_k(reader: IsdReader, base: str, px: float, py: float) -> np.ndarray:
    naif = reader.get("naif_keywords", {})
    found = []
    if isinstance(naif, Mapping):
        for key, value in naif.items():
            m = re.fullmatch(r"INS(-?\d+)_PERSPECTIVE_FACTORS", str(key))
            if m and np.allclose(np.asarray(value, float), [px, py], rtol=1e-12, atol=0.0):
                od = naif.get(f"INS{m.group(1)}_OD_K")
                if od is not None:
                    found.append(np.asarray(od, float).ravel())
    if len(found) != 1 or found[0].size < 2 or not np.all(np.isfinite(found[0][:2])):
        raise reader.error(base + ".coefficients", "missing, and naif_keywords hold no single "
                           "INS<code>_OD_K for these perspective factors",
                           "add [k0, k1] (the IK's OD_K) to the lunarorbiter block")
    return found[0][:2]
