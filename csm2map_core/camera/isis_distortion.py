"""Lens distortion models that ale writes and ISIS defines but usgscsm does not: THEMIS IR
(``themisir``), New Horizons MVIC (``legendre``) and Lunar Orbiter HRC (``lunarorbiter``);
and five that ale does not write at all, Chandrayaan-1 M3 (``chandrayaan1m3``), Kaguya MI
(``kaguyami``), MGS MOC wide angle (``mocwa``), TGO CaSSIS (``cassis``), OSIRIS-REx
MapCam (``ocams``), LRO WAC (``lrowac``), THEMIS VIS (``themisvis``) and MRO MARCI
(``marci``).

usgscsm has no ``themisir`` or ``legendre`` model (src/Utilities.cpp getDistortionModel
knows radial, transverse, kaguyalism, dawnfc, lrolrocnac, cahvor, lunarorbiter, radtan
and, in forks, kplo_shadowcam and cassis); ``lunarorbiter`` is a name in its enum with no
coefficients parsed (getDistortionCoeffs) and no case in removeDistortion /
applyDistortion, i.e. no distortion at all. The forms here are therefore ISIS's camera
distortion maps (SetFocalPlane = ``remove``, distorted -> undistorted mm):

- ThemisIrDistortionMap: x_u = x / k, y_u = 2 y / (1 + a1 + sqrt((1 + a1)^2 + 4 a2 y)),
  the root of y = y_u (1 + a1) + a2 y_u^2 (its SetUndistortedFocalPlane = ``apply``).
- NewHorizonsMvicFrameCameraDistortionMap: x_s = -x / hx, y_s = -y / hy (hx, hy half the
  image in mm: samples (lines) x pixel pitch / 2), u = -(s + delta(s)) h with delta the
  20 Legendre products P_i(x_s) P_j(y_s), i + j = 1 ... 5, in ISIS's order; identity
  off the detector (|x| > hx or |y| > hy). NewHorizonsMvicTdiCameraDistortionMap (the
  line scanner): y_s = 0, y unchanged, identity only for |x| > hx, plus ISIS's residual
  column / row polynomials in the detector sample s = hx / pitch + 0.5 - x / pitch.
- LoHighDistortionMap: p = (x, y) (1 + px x + py y), d = p - (x0, y0), r^2 = |d|^2,
  u = p - (k0 + k1 r^2) d (u = p where r^2 <= 1e-6 mm^2).
- Chandrayaan1M3DistortionMap: (x, y) = d - pp, r^2 = x^2 + y^2, dr = k1 + k2 r^2 + k3 r^4,
  u = d + (x, y) dr + (p1 (r^2 + 2 x^2) + 2 p2 x y, 2 p1 x y + p2 (r^2 + 2 y^2)).
- KaguyaMiCameraDistortionMap: polynomials in the distorted y only (the detector's long
  axis), u = d + (bx + P_x(y), by + P_y(y)), P of degree 2 (VIS) or 3 (NIR). usgscsm's
  ``kaguyalism`` takes them in r = |d| instead, which flips the odd terms where y < 0.
- LroWideAngleCameraDistortionMap: r^2 = x^2 + y^2 of the distorted point,
  u = d (1 + k1 r^2 + k2 r^4 + k3 r^6) (the filter's OD_K). ale writes the three as
  usgscsm ``radial`` [-k1, -k2, -k3], i.e. at r^0, r^2, r^4, which is another model.
- ThemisVisDistortionMap: in IR pixels (pitch p_ir) j = y / p_ir,
  dj = cy0 - cy1 j + cy2 j^2, c = cx0 (-j + line_offset - dj) (line_offset: ISIS's IR
  boresight line 109.5 less band 5's effective line 102.5), u = (x (1 + c / (1 - c)),
  (j - dj) p_ir).
- MocWideAngleDistortionMap: y_s = y / scale, s = |(x, y_s)|, a = atan(s / f), a' = a P(a^2)
  (P of degree 5), u = (x, y_s) f tan(a') / s.
- TgoCassisDistortionMap: two rational forms of chi = (x^2, xy, y^2, x, y, 1), one per
  direction, u = (A1_CORR . chi(d), A2_CORR . chi(d)) / A3_CORR . chi(d) and d = the same
  with A*_DIST at chi(u), each the identity more than 0.2 mm off the detector. ISIS fits
  the two separately, so ``apply`` is ISIS's own DIST form, not an inverse of ``remove``:
  they close to ~1e-3 px (0.01 px at the detector's corners), in ISIS as here.
- MarciDistortionMap (MRO MARCI, isis/src/mro/objs/MarciCamera/MarciDistortionMap.cpp), in
  pixels (p = x / pitch): r^2 = |p|^2, u = p (k0 + k1 r^2 + k2 r^4 + k3 r^6), the identity
  where r^2 <= 1e-3 px^2 (SetFocalPlane). ``apply`` is ISIS's own Newton iteration
  (SetUndistortedFocalPlane) on f(R) = k0 + k1 R^2 + k2 R^4 + k3 R^6 - R_u / R from ISIS's
  per-filter first guess (GuessDx: a logarithm of |u_x| fitted per filter, or u_x itself
  below 1 px; y starts at u_y), stopping once a step is at most 1e-9 px, NaN after 50
  steps; the identity where R_u <= 1e-6 px.
- OsirisRexDistortionMap (MapCam): d = u + dr (u - c), dr = k0 + k1 r + ... + k4 r^4 with
  r = |u - c| in undistorted mm (ISIS's SetUndistortedFocalPlane, closed form; ``remove``
  inverts it, where ISIS iterates the fixed point to 1e-6 mm).

``apply`` inverts ``remove`` exactly (Newton's method to ~1e-13 mm, forward-difference
Jacobian) where ISIS iterates loosely (MVIC: at most 50 fixed-point steps, stopping once
a step is below 1e-6 of the half width, 3e-5 mm = 2.5e-3 px in x) or approximates in
closed form (LO: the distortion at the undistorted radius and 1 - p for 1 / (1 + p); on
ale's LO3 HRC ISD up to 5e-5 mm = 0.007 px from the exact inverse). A Legendre
root off the detector falls back to the identity of ISIS's off-detector branch when the
undistorted point lies off it too, else NaN (ISIS's map is not one-to-one there).

ISD layouts (``optical_distortion``) and packed vectors:

- ``themisir``: ``k`` (ISIS's band factor, 0.996005 for band 1 ... 0.9877 for band 10),
  ``alpha1`` and ``alpha2`` (ISIS: 0.00447623, 0.00107556) -> [k, a1, a2].
- ``legendre`` (ale): ``x_coefficients``, ``y_coefficients`` (20 each, the IK's
  INS-98900_DISTORTION_COEF_X/Y); for line scanners optionally
  ``residual_col_coefficients`` / ``residual_row_coefficients`` (6 each, the IK's
  RESIDUAL_COL/ROW_DIST_COEF; ale leaves them out) -> [hx, hy, line scanner, pitch,
  0, x (20), y (20), col (6), row (6)].
- ``lunarorbiter`` (ale): ``perspective_x``, ``perspective_y``, ``center_point_x``,
  ``center_point_y``, and ``coefficients`` [k0, k1] -- ale leaves these out, so they are
  otherwise taken from the ISD's ``naif_keywords`` INS<code>_OD_K of the instrument
  whose PERSPECTIVE_FACTORS are the block's -> [px, py, x0, y0, k0, k1].
- ``chandrayaan1m3`` (ours): ``principal_point`` [xp, yp] (INS<ik>_PP), ``coefficients``
  [k1, k2, k3] (INS<ik>_OD_K), ``decentering`` [p1, p2] (INS<ik>_DECENTER) -> the 7 values.
- ``kaguyami`` (ours): ``boresight_x``, ``boresight_y`` (INS<ik>_BORESIGHT x, y), ``x``, ``y``
  (INS<ik>_DISTORTION_COEF_X / _Y, 3 or 4 each) -> [bx, by, x0..x3, y0..y3].
- ``mocwa`` (ours): ``coefficients`` (6, ISIS's p_coefs of the filter), ``y_scale``
  (ISIS's p_scale) and the ISD's focal length -> [f, scale, c0..c5]; ``apply`` solves for
  the field angle (ISIS's own inverse, p_icoefs, is an approximation).
- ``cassis`` (ours): ``correction`` and ``distortion`` (3 rows of 6: the IK's
  OD_A1..A3_CORR and _DIST), ``half_width``, ``half_height`` (mm, the region where they
  hold) -> [CORR (18), DIST (18), half width, half height].
- ``ocams`` (ours): ``coefficients`` [k0..k4] (the IK's OD_K_<filter>), ``center_x``,
  ``center_y`` (mm, from OD_CENTER_<filter> as ISIS pairs them) -> [k0..k4, x0, y0].
- ``marci`` (ours): ``coefficients`` [k0..k3] (INS<ik>_DISTORTION_COEFFS), ``pixel_pitch``
  (mm, INS<ik>_PIXEL_SIZE) and ``filter`` (ISIS's filter number, BLUE 0 ... NIR 4, which
  picks the first guess) -> [pitch, k0..k3, filter].
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping

import numpy as np

from ..jit import ngjit
from .isd_access import IsdReader

__all__ = ["pack_themisir", "pack_legendre", "pack_lunarorbiter", "pack_m3", "pack_kaguyami",
           "pack_mocwa", "pack_cassis", "pack_ocams", "pack_lrowac", "pack_themisvis",
           "pack_marci", "isis_model", "THEMISIR", "LEGENDRE", "LUNARORBITER", "M3",
           "KAGUYAMI", "MOCWA", "CASSIS", "OCAMS", "LROWAC", "THEMISVIS", "MARCI"]

#: The models, numbered as ``isis_model`` takes them.
THEMISIR, LEGENDRE, LUNARORBITER, M3, KAGUYAMI, MOCWA, CASSIS, OCAMS = 0, 1, 2, 3, 4, 5, 6, 7
LROWAC, THEMISVIS = 8, 9
#: MRO MARCI (MarciDistortionMap), numbered apart from the others so that models added
#: beside it elsewhere cannot take its number.
MARCI = 20

_TOL = 1e-13  # mm, relative to the point's size past 1 mm
_MAXIT = 60
#: Offsets into the packed Legendre vector.
_L_HX, _L_HY, _L_LINE, _L_PITCH, _L_X, _L_Y, _L_COL, _L_ROW = 0, 1, 2, 3, 5, 25, 45, 51
_EDGE = 1e-9  # mm; a root this close to the detector's edge lies on it (rounding)
_LO_SKIP_R2 = 1.0e-6  # mm^2; ISIS leaves the point of symmetry's neighbourhood alone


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
    x, y = _solve(ux, uy, c, 0)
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
    """Undistorted -> distorted mm: ``lunarorbiter_remove`` inverted by Newton's method."""
    return _solve(ux, uy, c, 1)


# ---------------------------------------------------------- Chandrayaan-1 M3, Kaguya MI


@ngjit
def m3_remove(dx, dy, c):
    """Distorted -> undistorted mm (Chandrayaan1M3DistortionMap::SetFocalPlane)."""
    x, y = dx - c[0], dy - c[1]
    rr = x * x + y * y
    dr = c[2] + c[3] * rr + c[4] * rr * rr
    dtx = c[5] * (rr + 2.0 * x * x) + 2.0 * c[6] * x * y
    dty = 2.0 * c[5] * x * y + c[6] * (rr + 2.0 * y * y)
    return dx + x * dr + dtx, dy + y * dr + dty


@ngjit
def lrowac_remove(dx, dy, c):
    """Distorted -> undistorted mm (LroWideAngleCameraDistortionMap::SetFocalPlane)."""
    rr = dx * dx + dy * dy
    dr = 1.0 + rr * (c[0] + rr * (c[1] + rr * c[2]))
    return dx * dr, dy * dr


@ngjit
def themisvis_remove(dx, dy, c):
    """Distorted -> undistorted mm (ThemisVisDistortionMap::SetFocalPlane); c = [IR pitch,
    line offset, cx0, cy0, cy1, cy2]."""
    j = dy / c[0]
    dj = c[3] - c[4] * j + c[5] * j * j
    cb = c[2] * (-j + c[1] - dj)
    return dx * (1.0 + cb / (1.0 - cb)), (j - dj) * c[0]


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
    """Undistorted -> distorted mm: the field angle a of the distorted point solves
    a P(a^2) = atan(|u| / f) (bisection on [0, pi/2), the angle of the first root; the
    direction is the undistorted one). ISIS's p_icoefs inverse is approximate."""
    f = c[0]
    sp = math.sqrt(ux * ux + uy * uy)
    if sp == 0.0:
        return ux, uy
    target = math.atan(sp / f)
    lo, hi = 0.0, 0.5 * math.pi - 1e-9
    if _mocwa_angle(hi, c, 2) < target:
        return math.nan, math.nan
    hi = target
    while _mocwa_angle(hi, c, 2) < target:  # the first bracket from 0 upwards
        hi = min(hi * 1.25 + 1e-12, 0.5 * math.pi - 1e-9)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        if _mocwa_angle(mid, c, 2) < target:
            lo = mid
        else:
            hi = mid
    s = f * math.tan(0.5 * (lo + hi))
    return ux * s / sp, uy * s / sp * c[1]


@ngjit
def mocwa_remove(dx, dy, c):
    """Distorted -> undistorted mm (MocWideAngleDistortionMap::SetFocalPlane)."""
    f, sdy = c[0], dy / c[1]
    s = math.sqrt(dx * dx + sdy * sdy)
    if s == 0.0:
        return dx, sdy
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
    """``model`` (THEMISIR, LEGENDRE, LUNARORBITER, M3, KAGUYAMI, MOCWA, CASSIS, OCAMS,
    LROWAC, THEMISVIS, MARCI) at
    focal-plane (x, y) mm: ``apply`` (undistorted -> distorted, NaN where it has no
    solution) or remove."""
    if model == THEMISIR:
        return themisir_apply(x, y, c) if apply else themisir_remove(x, y, c)
    if model == LEGENDRE:
        return legendre_apply(x, y, c) if apply else legendre_remove(x, y, c)
    if model == LUNARORBITER:
        return lunarorbiter_apply(x, y, c) if apply else lunarorbiter_remove(x, y, c)
    if model == CASSIS:
        return cassis_rational(x, y, c, 18 if apply else 0)
    if model == OCAMS:
        return ocams_apply(x, y, c) if apply else ocams_remove(x, y, c)
    if model == MARCI:
        return marci_apply(x, y, c) if apply else marci_remove(x, y, c)
    if apply and model == MOCWA:
        return mocwa_apply(x, y, c)
    if apply:  # M3, KAGUYAMI, LROWAC, THEMISVIS: Newton's method on the closed-form remove
        return _solve(x, y, c, model)
    return _branch(x, y, c, model)  # M3, KAGUYAMI, MOCWA, LROWAC, THEMISVIS: closed form


# -------------------------------------------------------------------------- inversion


@ngjit
def _branch(x, y, c, which):
    if which == 0:
        return _legendre_branch(x, y, c)
    if which == M3:
        return m3_remove(x, y, c)
    if which == KAGUYAMI:
        return kaguyami_remove(x, y, c)
    if which == MOCWA:
        return mocwa_remove(x, y, c)
    if which == LROWAC:
        return lrowac_remove(x, y, c)
    if which == THEMISVIS:
        return themisvis_remove(x, y, c)
    return lunarorbiter_remove(x, y, c)


@ngjit
def _solve(ux, uy, c, which):
    """Solve _branch(d) = u for d by Newton's method from d = u (NaN: no convergence)."""
    tol = _TOL * max(1.0, abs(ux) + abs(uy))
    x, y = ux, uy
    for _ in range(_MAXIT):
        gx, gy = _branch(x, y, c, which)
        rx, ry = ux - gx, uy - gy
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
    """[f, scale, c0..c5] of a ``mocwa`` block (f: the ISD's focal length)."""
    scale = reader.float(base + ".y_scale")
    if scale == 0.0:
        raise reader.error(base + ".y_scale", "is 0", "give ISIS's p_scale (about 1)")
    return np.concatenate([[reader.float("focal_length_model.focal_length"), scale],
                           reader.array(base + ".coefficients", (6,))])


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
                           reader.array(base + ".x", (1,)), reader.array(base + ".y", (3,))])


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
