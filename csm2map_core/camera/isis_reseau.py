"""ISIS's reseau distortion map (ReseauDistortionMap), Viking, Mariner 10 and Voyager.

isis/src/base/objs/ReseauDistortionMap/ReseauDistortionMap.cpp: the image's refined
reseau positions (the label's Reseaus group) and the camera's master positions (the
MasterReseaus file under ``$ISISDATA``) pin the distorted focal plane to the undistorted
one. Each direction is ISIS's own local fit, not an inverse of the other
(docs/distortion.md, "Reseau"): the five reseaus nearest the point, weighted by the
nearest one's squared distance over theirs, give an affine least-squares map
``target = a + b sample + c line`` evaluated at the point. ``SetFocalPlane`` (remove)
fits master on refined positions, ``SetUndistortedFocalPlane`` (apply) refined on
master positions; both refuse a point whose five reseaus' lines or samples have a
standard deviation below 10 pixels, or whose result lies outside the undistorted image.

The ``reseau`` ISD block (ours): ``pixel_pitch`` (mm), ``detector_origin_sample`` /
``_line`` (ISIS's focal-plane origin, ISIS pixels), ``undistorted_samples`` / ``_lines``
(the master file's Dimensions), ``master_samples`` / ``master_lines`` and
``refined_samples`` / ``refined_lines`` (ISIS pixels, one per reseau). Packed as
[pitch, origin s, origin l, undistorted samples, undistorted lines, n, master s (n),
master l (n), refined s (n), refined l (n)].
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import ngjit
from .isd_access import IsdReader

__all__ = ["reseau_remove", "reseau_apply", "pack_reseau", "RESEAU_HEADER"]

#: Values before the four position arrays in the packed vector.
RESEAU_HEADER = 6
_NEAREST = 5
_MIN_SPREAD = 10.0  # pixels: ISIS's smallest standard deviation of the five's lines/samples


@ngjit
def _fit(px, py, from_s, from_l, to_s, to_l, check_s, check_l, n):
    """ISIS's local fit at (px, py): the five points of (from_s, from_l) nearest to it,
    weighted least squares of to_s and to_l on (1, s, l), and whether it was fitted
    (False: the point is a reseau, its own target); NaN where ISIS refuses.

    The design is centred on (px, py), so the value at the point is the intercept (the
    same least-squares solution, better conditioned than ISIS's raw coordinates).
    """
    dist = np.empty(n)
    for i in range(n):
        ds = px - from_s[i]
        dl = py - from_l[i]
        dist[i] = dl * dl + ds * ds
    near = np.empty(_NEAREST, dtype=np.int64)
    d2 = np.empty(_NEAREST)
    for k in range(_NEAREST):
        best = 0
        for i in range(n):
            if dist[i] < dist[best]:
                best = i
        near[k] = best
        d2[k] = dist[best]
        dist[best] = np.inf
    if _spread(check_l, near) < _MIN_SPREAD or _spread(check_s, near) < _MIN_SPREAD:
        return math.nan, math.nan, True
    if d2[0] <= 0.0:
        return to_s[near[0]], to_l[near[0]], False
    # weighted normal equations N a = r for the basis (1, s - px, l - py)
    n00 = n01 = n02 = n11 = n12 = n22 = 0.0
    rs0 = rs1 = rs2 = rl0 = rl1 = rl2 = 0.0
    for k in range(_NEAREST):
        j = near[k]
        w = d2[0] / d2[k]
        a = from_s[j] - px
        b = from_l[j] - py
        n00 += w
        n01 += w * a
        n02 += w * b
        n11 += w * a * a
        n12 += w * a * b
        n22 += w * b * b
        rs0 += w * to_s[j]
        rs1 += w * a * to_s[j]
        rs2 += w * b * to_s[j]
        rl0 += w * to_l[j]
        rl1 += w * a * to_l[j]
        rl2 += w * b * to_l[j]
    c00 = n11 * n22 - n12 * n12  # first row of the adjugate: the intercept only
    c01 = n02 * n12 - n01 * n22
    c02 = n01 * n12 - n02 * n11
    det = n00 * c00 + n01 * c01 + n02 * c02
    if det == 0.0 or not math.isfinite(det):
        return math.nan, math.nan, True
    return ((c00 * rs0 + c01 * rs1 + c02 * rs2) / det,
            (c00 * rl0 + c01 * rl1 + c02 * rl2) / det, True)


@ngjit
def _spread(values, near):
    """Sample standard deviation of values[near] (ISIS's Statistics, n - 1)."""
    mean = 0.0
    for k in range(_NEAREST):
        mean += values[near[k]]
    mean /= _NEAREST
    ss = 0.0
    for k in range(_NEAREST):
        d = values[near[k]] - mean
        ss += d * d
    return math.sqrt(ss / (_NEAREST - 1))


@ngjit
def _arrays(c):
    n = int(c[5])
    o = RESEAU_HEADER
    return (n, c[o:o + n], c[o + n:o + 2 * n], c[o + 2 * n:o + 3 * n],
            c[o + 3 * n:o + 4 * n])


@ngjit
def _refused(s, ln, fitted, c):
    """NaN, or ISIS's bounds test on a fitted position (the undistorted image's, in both
    directions; a reseau's own target is not tested)."""
    if not math.isfinite(s):
        return True
    return fitted and not (0.5 <= s <= c[3] + 0.5 and 0.5 <= ln <= c[4] + 0.5)


@ngjit
def reseau_remove(dx, dy, c):
    """Distorted -> undistorted mm (ReseauDistortionMap::SetFocalPlane)."""
    n, ms, ml, rs, rl = _arrays(c)
    s = dx / c[0] + c[1]
    ln = dy / c[0] + c[2]
    us, ul, fitted = _fit(s, ln, rs, rl, ms, ml, rs, rl, n)
    if _refused(us, ul, fitted, c):
        return math.nan, math.nan
    return (us - c[3] / 2.0) * c[0], (ul - c[4] / 2.0) * c[0]


@ngjit
def reseau_apply(ux, uy, c):
    """Undistorted -> distorted mm (ReseauDistortionMap::SetUndistortedFocalPlane): its
    own fit of the refined on the master positions. ISIS judges the spread on the
    refined positions of the five master reseaus nearest the point, as here."""
    n, ms, ml, rs, rl = _arrays(c)
    s = ux / c[0] + c[3] / 2.0
    ln = uy / c[0] + c[4] / 2.0
    ds, dl, fitted = _fit(s, ln, ms, ml, rs, rl, rs, rl, n)
    if _refused(ds, dl, fitted, c):
        return math.nan, math.nan
    return (ds - c[1]) * c[0], (dl - c[2]) * c[0]


def pack_reseau(reader: IsdReader, base: str) -> np.ndarray:
    """The packed vector of a ``reseau`` block (see the module docstring)."""
    arrays = [reader.array(f"{base}.{name}", (None,)) for name in (
        "master_samples", "master_lines", "refined_samples", "refined_lines")]
    n = arrays[0].size
    if n < _NEAREST or any(a.size != n for a in arrays):
        raise reader.error(base, f"holds {[a.size for a in arrays]} master / refined "
                           "samples and lines", f"give {_NEAREST} or more reseaus, the same "
                           "number in each list")
    pitch = reader.float(base + ".pixel_pitch")
    if pitch <= 0.0:
        raise reader.error(base + ".pixel_pitch", "is not positive", "give the camera's mm "
                           "per pixel")
    head = [pitch, reader.float(base + ".detector_origin_sample"),
            reader.float(base + ".detector_origin_line"),
            reader.float(base + ".undistorted_samples"),
            reader.float(base + ".undistorted_lines"), float(n)]
    return np.concatenate([head, *arrays])
