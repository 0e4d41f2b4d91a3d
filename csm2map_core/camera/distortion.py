"""Lens distortion models of usgscsm, forward (apply) and inverse (remove).

Focal-plane coordinates are millimetres. ``remove`` maps a distorted (measured) focal
plane point to the undistorted (ideal pinhole) one; ``apply`` is its inverse. The forms
are those of usgscsm's Distortion.cpp; where usgscsm solves an equation iteratively we
solve the same equation to ~1e-13 mm instead of its loose fixed tolerances, and report a
failure as NaN instead of silently returning the undistorted point. The exception is
DAWNFC removal: there usgscsm's 1e-6 mm stopping rule moves points by up to ~7e-5 px,
so we keep its loop exactly (image -> ground -> image of a Dawn FC frame therefore
closes to ~1e-4 px only, as in usgscsm).

ISD layout (``optical_distortion``) and our packed coefficient vector:

- ``radial.coefficients`` [k0, k1, k2]: dr = k0 + r^2 (k1 + k2 r^2), undistorted =
  distorted * (1 - dr). Missing trailing terms are zero.
- ``transverse.x`` / ``.y`` (10 each): cubic polynomials in undistorted (x, y) giving
  the distorted point; packed x then y.
- ``kaguyalism``: ``boresight_x``, ``x`` (4), ``boresight_y``, ``y`` (4); packed as
  usgscsm does [bx, x0..x3, by, y0..y3].
- ``dawnfc.coefficients`` [k]: distorted = undistorted * (1 + k r_u^2).
- ``lrolrocnac.coefficients`` [k]: undistorted y = y / (1 + k y^2), x unchanged.
- ``cahvor.coefficients`` [k0, k1, k2, x0, y0]: radial about the offset centre.
- ``radtan.coefficients`` [k1, k2, p1, p2, k3]: OpenCV form on coordinates / focal length.
- ``themisir``, ``legendre`` and ``lunarorbiter``, which usgscsm does not define, and
  ours for ISIS's other maps (``chandrayaan1m3``, ``clementineuvvis``, ``kaguyami``,
  ``mocwa``, ``cassis``, ``ocams``, ``lrowac``, ``themisvis``, ``apollometric``,
  ``nhlorri``, ``lomedium``, ``hyb2onc``, ``reseau``, ``marci``): ISIS's forms, see
  :mod:`.isis_distortion` and docs/distortion.md.

What numba compiles: each model is a small function of its own (``_remove_radial``,
``_apply_radial``, ...). The camera kernels get the model as a kernel tag
(:func:`kernel_tag`, a tuple whose length numba knows when it compiles), and
:func:`remove_one` / :func:`apply_one` compile to that model's functions alone, so a job
compiles its camera's kernels once, for its camera's model. Measured on the Galileo
5165r job (a frame camera, radial model): 8 functions and 1.9 s of compile CPU, against 12
and 3.9 s with all seven of usgscsm's models compiled in behind a run-time switch. ISIS's
models share one tag, and ``isis`` (a tuple too, see :attr:`Distortion.isis`) chooses
among them at run time: a camera with one of them compiles all of them. The array forms
(:meth:`Distortion.apply` / :meth:`Distortion.remove`, the line scanner's fold test)
compile per model the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import types
from numba.core.errors import TypingError
from numba.extending import overload, register_jitable

from ..jit import ngjit
from .isd_access import IsdReader
from .isis_distortion import (
    exact_inverse,
    isis_model,
    pack_apollometric,
    pack_cassis,
    pack_hyb2onc,
    pack_kaguyami,
    pack_legendre,
    pack_lomedium,
    pack_lrowac,
    pack_lunarorbiter,
    pack_m3,
    pack_marci,
    pack_mocwa,
    pack_nhlorri,
    pack_ocams,
    pack_reseau,
    pack_themisir,
    pack_themisvis,
)

__all__ = [
    "Distortion",
    "distortion_from_isd",
    "KERNEL_KINDS",
    "kernel_kind",
    "kernel_tag",
    "no_distortion",
    "apply_one",
    "remove_one",
    "RADIAL",
    "TRANSVERSE",
    "KAGUYALISM",
    "DAWNFC",
    "LROLROCNAC",
    "CAHVOR",
    "RADTAN",
    "THEMISIR",
    "LEGENDRE",
    "LUNARORBITER",
    "M3",
    "KAGUYAMI",
    "MOCWA",
    "CASSIS",
    "OCAMS",
    "LROWAC",
    "THEMISVIS",
    "APOLLOMETRIC",
    "NHLORRI",
    "LOMEDIUM",
    "HYB2ONC",
    "RESEAU",
    "MARCI",
    "KINDS",
    "USGSCSM_TYPES",
    "distortion_from_usgscsm",
    "usgscsm_distortion",
]

RADIAL = 0
TRANSVERSE = 1
KAGUYALISM = 2
DAWNFC = 3
LROLROCNAC = 4
CAHVOR = 5
RADTAN = 6
THEMISIR = 7  # ISIS's models, in isis_distortion's order (its model = kind - THEMISIR)
LEGENDRE = 8
LUNARORBITER = 9
M3 = 10
KAGUYAMI = 11
MOCWA = 12
CASSIS = 13
OCAMS = 14
LROWAC = 15
THEMISVIS = 16
APOLLOMETRIC = 17
NHLORRI = 18
LOMEDIUM = 19
HYB2ONC = 20
RESEAU = 21
MARCI = 22

KINDS = {
    "radial": RADIAL,
    "transverse": TRANSVERSE,
    "kaguyalism": KAGUYALISM,
    "dawnfc": DAWNFC,
    "lrolrocnac": LROLROCNAC,
    "cahvor": CAHVOR,
    "radtan": RADTAN,
    "themisir": THEMISIR,
    "legendre": LEGENDRE,
    "lunarorbiter": LUNARORBITER,
    "chandrayaan1m3": M3,
    "kaguyami": KAGUYAMI,
    "mocwa": MOCWA,
    "cassis": CASSIS,
    "ocams": OCAMS,
    "lrowac": LROWAC,
    "themisvis": THEMISVIS,
    "clementineuvvis": M3,  # ClementineUvvisDistortionMap: Chandrayaan1M3's formula
    "apollometric": APOLLOMETRIC,
    "nhlorri": NHLORRI,
    "lomedium": LOMEDIUM,
    "hyb2onc": HYB2ONC,
    "reseau": RESEAU,
    "marci": MARCI,
}
#: Length of the packed coefficient vectors (the reseau model's are as long as it needs).
_NCOEF = 64

_TOL = 1e-13  # mm; well below 1e-8 px for any pixel pitch in use
DAWNFC_TOL = 1e-6  # mm; usgscsm's removeDistortion default, kept for DAWNFC (see remove_one)
_MAXIT = 60


@dataclass(frozen=True)
class Distortion:
    """A distortion model: ``kind`` (one of the module constants), packed ``coeffs``."""

    name: str
    kind: int
    coeffs: np.ndarray

    @property
    def isis(self) -> tuple[int, ...]:
        """``(ISIS's model number,)`` (see :func:`isis_model`) for ISIS's models, else ``()``.

        The kernels take it as an argument of its own. Numba knows a tuple's length when
        it compiles and drops the branch that ``len(isis)`` rules out, so a camera with a
        usgscsm model does not compile ISIS's models (9 s of a cold Galileo job,
        measured). A None argument prunes the same way, but passed down to the
        line scanner's per-iteration function it made ground_to_image 30 % slower
        (measured); an empty tuple costs nothing.
        """
        return (self.kind - THEMISIR,) if self.kind >= THEMISIR else ()

    @property
    def exact_inverse(self) -> bool:
        """True when ``apply`` inverts ``remove``; False where ISIS's undistorted ->
        distorted map is its own fit or approximation (:mod:`.isis_distortion`)."""
        return not self.isis or exact_inverse(self.isis[0], self.coeffs)

    def apply(self, x: Any, y: Any, focal_length: float) -> tuple[np.ndarray, np.ndarray]:
        """Undistorted focal-plane mm -> distorted mm (NaN where it does not converge)."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, np.float64))
        ox, oy = np.empty(x.shape), np.empty(x.shape)
        _apply_many(x.ravel(), y.ravel(), kernel_tag(self.kind), self.coeffs, self.isis,
                    float(focal_length), ox.reshape(-1), oy.reshape(-1))
        return ox, oy

    def remove(self, x: Any, y: Any, focal_length: float) -> tuple[np.ndarray, np.ndarray]:
        """Distorted focal-plane mm -> undistorted mm (NaN where it does not converge)."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, np.float64))
        ox, oy = np.empty(x.shape), np.empty(x.shape)
        _remove_many(x.ravel(), y.ravel(), kernel_tag(self.kind), self.coeffs, self.isis,
                     float(focal_length), ox.reshape(-1), oy.reshape(-1))
        return ox, oy


def _coeff_list(reader: IsdReader, key: str, size: int | None = None,
                at_most: int | None = None) -> np.ndarray:
    arr = reader.array(key, (None,))
    if size is not None and arr.size != size:
        raise reader.error(key, f"has {arr.size} values, the model needs {size}")
    if at_most is not None and arr.size > at_most:
        raise reader.error(key, f"has {arr.size} values, the model takes at most {at_most}")
    return arr


def distortion_from_isd(reader: IsdReader) -> Distortion:
    """Parse ``optical_distortion`` of an ISD; unknown or malformed models raise IsdError."""
    block = reader.get("optical_distortion")
    if not isinstance(block, dict) or len(block) != 1:
        raise reader.error("optical_distortion", "must hold exactly one model",
                           f"use one of {sorted(KINDS)}")
    name = next(iter(block))
    kind = KINDS.get(str(name).lower())
    if kind is None:
        raise reader.error(f"optical_distortion.{name}", "is an unknown distortion type",
                           f"use one of {sorted(KINDS)}")
    base = f"optical_distortion.{name}"
    c = np.zeros(_NCOEF)
    if kind == RADIAL:
        v = _coeff_list(reader, base + ".coefficients", at_most=3)
        c[: v.size] = v
    elif kind == TRANSVERSE:
        vx = _coeff_list(reader, base + ".x", at_most=10)
        vy = _coeff_list(reader, base + ".y", at_most=10)
        c[: vx.size] = vx
        c[10 : 10 + vy.size] = vy
    elif kind == KAGUYALISM:
        c[0] = reader.float(base + ".boresight_x")
        c[1:5] = _coeff_list(reader, base + ".x", size=4)
        c[5] = reader.float(base + ".boresight_y")
        c[6:10] = _coeff_list(reader, base + ".y", size=4)
    elif kind in (DAWNFC, LROLROCNAC):
        c[0] = _coeff_list(reader, base + ".coefficients", size=1)[0]
    elif kind == CAHVOR:
        v = _coeff_list(reader, base + ".coefficients", at_most=5)
        c[: v.size] = v
    elif kind == RADTAN:
        c[:5] = _coeff_list(reader, base + ".coefficients", size=5)
    else:
        pack = {THEMISIR: pack_themisir, LEGENDRE: pack_legendre,
                LUNARORBITER: pack_lunarorbiter, M3: pack_m3, KAGUYAMI: pack_kaguyami,
                MOCWA: pack_mocwa, CASSIS: pack_cassis, OCAMS: pack_ocams,
                LROWAC: pack_lrowac, THEMISVIS: pack_themisvis,
                APOLLOMETRIC: pack_apollometric, NHLORRI: pack_nhlorri,
                LOMEDIUM: pack_lomedium, HYB2ONC: pack_hyb2onc, RESEAU: pack_reseau,
                MARCI: pack_marci}[kind]
        v = pack(reader, base)
        if v.size > c.size:
            c = np.zeros(v.size)
        c[: v.size] = v
    c.setflags(write=False)
    return Distortion(str(name).lower(), kind, c)


#: usgscsm's DistortionType numbers (its Distortion.h enum) of the models we share with
#: it, and how many coefficients its state holds for each (docs/csm_state.md).
USGSCSM_TYPES = {RADIAL: 0, TRANSVERSE: 1, KAGUYALISM: 2, DAWNFC: 3, LROLROCNAC: 4, CAHVOR: 5,
                 RADTAN: 7}
_USGSCSM_SIZES = {RADIAL: 3, TRANSVERSE: 20, KAGUYALISM: 10, DAWNFC: 1, LROLROCNAC: 1,
                  CAHVOR: 5, RADTAN: 5}
_USGSCSM_NAMES = {0: "radial", 1: "transverse", 2: "kaguyalism", 3: "dawnfc", 4: "lrolrocnac",
                  5: "cahvor", 6: "lunarorbiter", 7: "radtan", 8: "kplo_shadowcam"}


def distortion_from_usgscsm(kind: int, coeffs: Any) -> Distortion:
    """The model of a state's ``m_distortionType`` and ``m_opticalDistCoeffs`` (packed as
    usgscsm packs them); ValueError for a type we do not evaluate as usgscsm does."""
    ours = {v: k for k, v in USGSCSM_TYPES.items()}.get(int(kind))
    if ours is None:
        name = _USGSCSM_NAMES.get(int(kind), "unknown")
        raise ValueError(f"m_distortionType {kind} ({name}) is not one csm2map evaluates; "
                         f"supported: {sorted(USGSCSM_TYPES.values())}")
    v = np.asarray(coeffs, dtype=np.float64).ravel()
    if v.size > _NCOEF or not np.all(np.isfinite(v)):
        raise ValueError(f"m_opticalDistCoeffs holds {v.size} values or non-finite ones")
    c = np.zeros(_NCOEF)
    c[: v.size] = v
    c.setflags(write=False)
    return Distortion({v: k for k, v in KINDS.items()}[ours], ours, c)


def usgscsm_distortion(distortion: Distortion) -> tuple[int, list[float]]:
    """(m_distortionType, m_opticalDistCoeffs) of a model; ValueError for ISIS's models,
    which usgscsm's state cannot express."""
    kind = USGSCSM_TYPES.get(distortion.kind)
    if kind is None:
        raise ValueError(f"the {distortion.name} distortion is ISIS's; usgscsm's state has "
                         "no form for it")
    return kind, [float(x) for x in distortion.coeffs[: _USGSCSM_SIZES[distortion.kind]]]


def no_distortion() -> Distortion:
    """The identity model (radial with zero coefficients)."""
    c = np.zeros(_NCOEF)
    c.setflags(write=False)
    return Distortion("radial", RADIAL, c)


# --------------------------------------------------------------------------- kernels


@ngjit
def _transverse(ux, uy, c):
    f0, f1, f2 = 1.0, ux, uy
    f3, f4, f5 = ux * ux, ux * uy, uy * uy
    f6, f7, f8, f9 = ux * ux * ux, ux * ux * uy, ux * uy * uy, uy * uy * uy
    dx = (c[0] * f0 + c[1] * f1 + c[2] * f2 + c[3] * f3 + c[4] * f4 + c[5] * f5
          + c[6] * f6 + c[7] * f7 + c[8] * f8 + c[9] * f9)
    dy = (c[10] * f0 + c[11] * f1 + c[12] * f2 + c[13] * f3 + c[14] * f4 + c[15] * f5
          + c[16] * f6 + c[17] * f7 + c[18] * f8 + c[19] * f9)
    # Jacobian d(dx, dy) / d(ux, uy)
    jxx = (c[1] + 2 * ux * c[3] + uy * c[4] + 3 * ux * ux * c[6] + 2 * ux * uy * c[7]
           + uy * uy * c[8])
    jxy = (c[2] + ux * c[4] + 2 * uy * c[5] + ux * ux * c[7] + 2 * ux * uy * c[8]
           + 3 * uy * uy * c[9])
    jyx = (c[11] + 2 * ux * c[13] + uy * c[14] + 3 * ux * ux * c[16] + 2 * ux * uy * c[17]
           + uy * uy * c[18])
    jyy = (c[12] + ux * c[14] + 2 * uy * c[15] + ux * ux * c[17] + 2 * ux * uy * c[18]
           + 3 * uy * uy * c[19])
    return dx, dy, jxx, jxy, jyx, jyy


@ngjit
def _radtan(x, y, c):
    k1, k2, p1, p2, k3 = c[0], c[1], c[2], c[3], c[4]
    r2 = x * x + y * y
    rad = 1.0 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
    drad = k1 + 2.0 * k2 * r2 + 3.0 * k3 * r2 * r2  # d rad / d r2
    dx = x * rad + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    dy = y * rad + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    jxx = rad + x * drad * 2.0 * x + 2.0 * p1 * y + 6.0 * p2 * x
    jxy = x * drad * 2.0 * y + 2.0 * p1 * x + 2.0 * p2 * y
    jyx = y * drad * 2.0 * x + 2.0 * p1 * x + 2.0 * p2 * y
    jyy = rad + y * drad * 2.0 * y + 6.0 * p1 * y + 2.0 * p2 * x
    return dx, dy, jxx, jxy, jyx, jyy


@ngjit
def _newton(dx, dy, kind, c):
    """Solve forward(u) = d for u by Newton's method (transverse and radtan)."""
    ux, uy = dx, dy
    for _ in range(_MAXIT):
        if kind == TRANSVERSE:
            fx, fy, jxx, jxy, jyx, jyy = _transverse(ux, uy, c)
        else:
            fx, fy, jxx, jxy, jyx, jyy = _radtan(ux, uy, c)
        rx, ry = dx - fx, dy - fy
        if abs(rx) + abs(ry) <= _TOL:
            return ux, uy
        det = jxx * jyy - jxy * jyx
        if det == 0.0 or not math.isfinite(det):
            return math.nan, math.nan
        ux += (jyy * rx - jxy * ry) / det
        uy += (jxx * ry - jyx * rx) / det
    return math.nan, math.nan


@ngjit
def _radial_dr(c, rr):
    return c[0] + rr * (c[1] + rr * c[2])


# One function per model (usgscsm's seven, and ISIS's behind ``isis``), all with
# remove_one's or apply_one's arguments, so that a kernel compiled for one model compiles
# only that model (see remove_one). Compiled into their callers, never alone (not
# kernels of their own: register_jitable, not ngjit).

@register_jitable
def _remove_radial(dx, dy, kind, c, isis, f):
    dr = _radial_dr(c, dx * dx + dy * dy)
    return dx * (1.0 - dr), dy * (1.0 - dr)


@register_jitable
def _remove_transverse(dx, dy, kind, c, isis, f):
    return _newton(dx, dy, TRANSVERSE, c)


@register_jitable
def _remove_kaguyalism(dx, dy, kind, c, isis, f):
    r2 = dx * dx + dy * dy
    r = math.sqrt(r2)
    r3 = r2 * r
    return (dx + c[1] + c[2] * r + c[3] * r2 + c[4] * r3 + c[0],
            dy + c[6] + c[7] * r + c[8] * r2 + c[9] * r3 + c[5])


@register_jitable
def _remove_dawnfc(dx, dy, kind, c, isis, f):
    # usgscsm's own loop and stopping rule (1e-6 mm, 20 tries, else no correction):
    # its early stop leaves up to ~1e-6 mm, and its reference values depend on it.
    k = c[0]
    r2 = dx * dx + dy * dy
    for _ in range(20):
        gx = dx / (1.0 + k * r2)
        gy = dy / (1.0 + k * r2)
        r2 = gx * gx + gy * gy
        if (abs(gx * (1.0 + k * r2) - dx) < DAWNFC_TOL
                and abs(gy * (1.0 + k * r2) - dy) < DAWNFC_TOL):
            return gx, gy
    return dx, dy


@register_jitable
def _remove_lroc(dx, dy, kind, c, isis, f):
    den = 1.0 + c[0] * dy * dy
    if den == 0.0:
        return math.nan, math.nan
    return dx, dy / den


@register_jitable
def _remove_cahvor(dx, dy, kind, c, isis, f):
    sx, sy = dx - c[3], dy - c[4]
    dr = _radial_dr(c, sx * sx + sy * sy)
    return sx * (1.0 - dr) + c[3], sy * (1.0 - dr) + c[4]


@register_jitable
def _remove_radtan(dx, dy, kind, c, isis, f):
    # RADTAN works on coordinates normalised by the focal length
    ux, uy = _newton(dx / f, dy / f, RADTAN, c)
    return ux * f, uy * f


@register_jitable
def _remove_isis(dx, dy, kind, c, isis, f):
    return isis_model(isis[0], False, dx, dy, c)


@ngjit
def _radial_apply(ux, uy, c):
    """Solve |d| (1 - dr(|d|^2)) = |u| for |d| (usgscsm iterates the same equation).

    Newton's method from |u| / (1 - dr(|u|^2)); it stops once the last step squared is
    below _TOL (quadratic convergence: the remaining error is then far below _TOL).
    """
    rp = math.sqrt(ux * ux + uy * uy)
    r = rp / (1.0 - _radial_dr(c, rp * rp))
    for _ in range(_MAXIT):
        rr = r * r
        dr = c[0] + rr * (c[1] + rr * c[2])
        g = r * (1.0 - dr) - rp
        dg = 1.0 - dr - 2.0 * rr * (c[1] + 2.0 * rr * c[2])
        if dg == 0.0 or not math.isfinite(g) or not (r < 1e9):
            break
        step = g / dg
        r -= step
        if step * step <= _TOL * 1e-3 or step == 0.0:
            rr = r * r
            f = 1.0 - (c[0] + rr * (c[1] + rr * c[2]))
            return ux / f, uy / f
    return math.nan, math.nan


@ngjit
def _lroc_apply(uy, k):
    """Solve y = uy (1 + k y^2) for y by Newton's method (usgscsm iterates it)."""
    y = uy
    for _ in range(_MAXIT):
        g = y - uy * (1.0 + k * y * y)
        dg = 1.0 - 2.0 * uy * k * y
        if dg == 0.0 or not math.isfinite(g):
            break
        step = g / dg
        y -= step
        if step * step <= _TOL * 1e-3 or step == 0.0:
            return y
    return math.nan


@register_jitable
def _apply_radial(ux, uy, kind, c, isis, f):
    if c[0] == 0.0 and c[1] == 0.0 and c[2] == 0.0:
        return ux, uy
    return _radial_apply(ux, uy, c)


@register_jitable
def _apply_transverse(ux, uy, kind, c, isis, f):
    fx, fy, _a, _b, _c, _d = _transverse(ux, uy, c)
    return fx, fy


@register_jitable
def _apply_kaguyalism(ux, uy, kind, c, isis, f):
    xt, yt = ux - c[0], uy - c[5]
    xp, yp = 1e6, 1e6
    for _ in range(_MAXIT):
        r2 = xt * xt + yt * yt
        r = math.sqrt(r2)
        r3 = r2 * r
        xt = ux - (c[1] + c[2] * r + c[3] * r2 + c[4] * r3) - c[0]
        yt = uy - (c[6] + c[7] * r + c[8] * r2 + c[9] * r3) - c[5]
        if abs(xt - xp) <= _TOL and abs(yt - yp) <= _TOL:
            return xt, yt
        xp, yp = xt, yt
    return math.nan, math.nan


@register_jitable
def _apply_dawnfc(ux, uy, kind, c, isis, f):
    s = 1.0 + c[0] * (ux * ux + uy * uy)
    return ux * s, uy * s


@register_jitable
def _apply_lroc(ux, uy, kind, c, isis, f):
    if abs(uy) > 40.0:  # no root there (usgscsm's guard); far off the detector
        return math.nan, math.nan
    return ux, _lroc_apply(uy, c[0])


@register_jitable
def _apply_cahvor(ux, uy, kind, c, isis, f):
    # usgscsm takes r from the unshifted point here; we invert ``remove`` exactly.
    dx, dy = _radial_apply(ux - c[3], uy - c[4], c)
    return dx + c[3], dy + c[4]


@register_jitable
def _apply_radtan(ux, uy, kind, c, isis, f):
    x, y = ux / f, uy / f
    fx, fy, _a, _b, _c, _d = _radtan(x, y, c)
    return fx * f, fy * f


@register_jitable
def _apply_isis(ux, uy, kind, c, isis, f):
    return isis_model(isis[0], True, ux, uy, c)


#: The functions of each kernel kind (:func:`kernel_kind`): one model of usgscsm's, or ISIS's.
_REMOVE = {RADIAL: _remove_radial, TRANSVERSE: _remove_transverse,
           KAGUYALISM: _remove_kaguyalism, DAWNFC: _remove_dawnfc, LROLROCNAC: _remove_lroc,
           CAHVOR: _remove_cahvor, RADTAN: _remove_radtan, THEMISIR: _remove_isis}
_APPLY = {RADIAL: _apply_radial, TRANSVERSE: _apply_transverse,
          KAGUYALISM: _apply_kaguyalism, DAWNFC: _apply_dawnfc, LROLROCNAC: _apply_lroc,
          CAHVOR: _apply_cahvor, RADTAN: _apply_radtan, THEMISIR: _apply_isis}
#: Every kernel kind (name: kind), i.e. every camera kernel specialisation a job can compile.
KERNEL_KINDS = {"radial": RADIAL, "transverse": TRANSVERSE, "kaguyalism": KAGUYALISM,
                "dawnfc": DAWNFC, "lrolrocnac": LROLROCNAC, "cahvor": CAHVOR,
                "radtan": RADTAN, "isis": THEMISIR}


def kernel_kind(kind: int) -> int:
    """The kind a camera kernel is compiled for: the model's own for usgscsm's, one
    (THEMISIR) for all of ISIS's, which share their kernels (``isis`` tells them apart)."""
    return min(int(kind), THEMISIR)


def kernel_tag(kind: int) -> tuple[int, ...]:
    """The ``kind`` argument the camera kernels get: a tuple as long as the kernel kind
    plus one. Numba knows a tuple's length when it compiles, so remove_one / apply_one
    compile that model's function alone, and a kernel one specialisation per model (an
    int kind would compile every model: 1.6 s of a cold frame-camera job, measured). A
    tuple costs a kernel call 1-2 us more than an int; an IntEnum class per model, the
    other type numba tells apart, 40 us (measured)."""
    return (0,) * (kernel_kind(kind) + 1)


def _kind_of(kind: Any) -> int:
    """The kernel kind of a kind or kernel tag (plain Python, NUMBA_DISABLE_JIT)."""
    return len(kind) - 1 if isinstance(kind, tuple) else kernel_kind(kind)


def remove_one(dx, dy, kind, c, isis, f):
    """Distorted mm -> undistorted mm for one point (``isis``: :attr:`Distortion.isis`).

    ``kind``: the model's :func:`kernel_tag`, or in numba code a constant: numba then
    compiles that model's function alone (a run-time int does not compile).
    """
    return _REMOVE[_kind_of(kind)](dx, dy, kind, c, isis, f)


def apply_one(ux, uy, kind, c, isis, f):
    """Undistorted mm -> distorted mm for one point (NaN when not solvable); ``kind`` as
    for :func:`remove_one`."""
    return _APPLY[_kind_of(kind)](ux, uy, kind, c, isis, f)


def _compiled_kind(kind: Any) -> int:
    """The kernel kind numba's type of a ``kind`` argument fixes."""
    if isinstance(kind, types.BaseTuple):
        return len(kind) - 1
    if isinstance(kind, types.IntegerLiteral):
        return kernel_kind(kind.literal_value)
    raise TypingError(f"the distortion kind must be a kernel_tag or a constant, not {kind}")


@overload(remove_one, prefer_literal=True)
def _remove_typed(dx, dy, kind, c, isis, f):
    """numba's typing of remove_one: one model's function for a tag or constant ``kind``."""
    return _REMOVE[_compiled_kind(kind)]


@overload(apply_one, prefer_literal=True)
def _apply_typed(ux, uy, kind, c, isis, f):
    """numba's typing of apply_one, as :func:`_remove_typed`."""
    return _APPLY[_compiled_kind(kind)]


@ngjit
def _apply_many(x, y, kind, c, isis, f, ox, oy):
    for i in range(x.size):
        ox[i], oy[i] = apply_one(x[i], y[i], kind, c, isis, f)


@ngjit
def _remove_many(x, y, kind, c, isis, f, ox, oy):
    for i in range(x.size):
        ox[i], oy[i] = remove_one(x[i], y[i], kind, c, isis, f)
