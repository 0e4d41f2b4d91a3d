"""Native line-scan (pushbroom) sensor model, equivalent to usgscsm's UsgsAstroLsSensorModel.

State construction (done once, as usgscsm 2.x does):

- positions: ``instrument_position`` resampled to max(n, 25) equally spaced times over
  its span (cubic Hermite with velocities, linear without), each rotated into the body
  frame with the SLERP-interpolated ``body_rotation`` and converted to metres;
- orientation: the sensor -> body rotation ``body(t) * inverse(constant * pointing(t))``
  evaluated on the union of both tables' times, then SLERP-resampled to as many equally
  spaced times;
- at run time both are interpolated with usgscsm's uniform Lagrange rule (order 8, lower
  near the ends, extrapolating); quaternions component-wise, then normalised.

Imaging: the time of CSM line ``l`` is ``center + t_k + rate_k * (l - line_k + 0.5)``
for the ``line_scan_rate`` row k in effect; a pixel's look vector comes from detector
sample ``sample * summing + starting_sample`` on detector line ``starting_line``, through
the inverse iTrans, lens-distortion removal and the camera ray (-x, -y, -f).

``ground_to_image`` solves, per point, for the line whose exposure puts the point on the
detector line, as usgscsm's groundToImage does: the detector-line residual r(line) is
driven to zero by secant steps (from a projective first guess and a modelled slope),
each point stopping on its own once its error is below ``tolerance`` pixels. Typically
two or three evaluations of the model per point. Where the lens distortion folds over the
detector (its principal inverse misses the detector line, as on ale's MOC WA ISD) that
residual has no usable inverse distortion; ground_to_image then solves for (line, sample)
by Newton's method in the undistorted focal plane instead (``_g2i_folded_kernel``).
usgscsm has no such path (its radial applyDistortion iteration diverges there).

What numba compiles for a job: the rays (``_rays_kernel``), the first guess's slopes and
curvature (``_slopes_kernel``, ``_curvature_kernel``, at construction), ``_g2i_kernel``
(or ``_g2i_folded_kernel`` where the distortion folds), the positions and line times;
each once for the camera's distortion model (its kernel tag,
:func:`.distortion.kernel_tag`: one model's functions compiled in) and once more for a
camera with usgscsm's adjustments (``adj`` not empty), which an ISD never has.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..isd.quaternions import matrix_to_quaternion, quaternion_to_matrix
from ..jit import ngjit
from .base import (
    P_F,
    NativeSensorModel,
    focal_to_pixel,
    frozen_array,
    pixel_to_focal,
)
from .distortion import RADIAL, apply_one, remove_one
from .interpolation import (
    _lagrange_eval,
    hermite_resample,
    hermite_velocity,
    linear_resample,
    make_continuous,
    quat_conjugate,
    quat_multiply,
    slerp_series,
)
from .isd_access import IsdReader, unit_to_metres

__all__ = ["LineScanModel", "Adjustment", "trajectory_velocities", "orientation_table",
           "body_rotation_at", "sensor_to_body_table", "trajectory"]

log = logging.getLogger(__name__)

MIN_POSITION_NODES = 25
_MAX_SECANT = 40


def orientation_table(r: IsdReader, key: str) -> tuple[np.ndarray, np.ndarray]:
    """(times, quaternions [w, x, y, z]) of a rotation table, constant rotation folded in.

    The quaternions rotate vectors from J2000 into the table's final frame:
    ``constant_rotation (3x3, row-major) * R(q(t))``.
    """
    times = r.times(f"{key}.ephemeris_times")
    q = r.array(f"{key}.quaternions", (times.size, 4))
    norms = np.linalg.norm(q, axis=1)
    if np.any(norms == 0):
        raise r.error(f"{key}.quaternions", "holds a zero quaternion")
    q = q / norms[:, None]
    if r.has(f"{key}.constant_rotation"):
        c = r.array(f"{key}.constant_rotation", (9,)).reshape(3, 3)
        q = quat_multiply(matrix_to_quaternion(c)[None, :], q)
    return times, make_continuous(q)


def sensor_to_body_table(r: IsdReader) -> tuple[np.ndarray, np.ndarray]:
    """(times, [w, x, y, z]) of the sensor -> body rotation on the union of the times of
    ``body_rotation`` and ``instrument_pointing`` (ale's Orientations product, SLERP)."""
    bt, bq = orientation_table(r, "body_rotation")
    it, iq = orientation_table(r, "instrument_pointing")
    union = np.union1d(bt, it)
    merged = quat_multiply(slerp_series(bt, bq, union), quat_conjugate(slerp_series(it, iq, union)))
    return union, make_continuous(merged)


def body_rotation_at(r: IsdReader, t: np.ndarray) -> np.ndarray:
    """J2000 -> body-fixed rotation matrices (N, 3, 3) at absolute times ``t`` (SLERP)."""
    bt, bq = orientation_table(r, "body_rotation")
    return quaternion_to_matrix(slerp_series(bt, bq, t))


def _positions(r: IsdReader, key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    times = r.times(f"{key}.ephemeris_times")
    scale = unit_to_metres(r.get(f"{key}.unit", "km"))
    pos = r.array(f"{key}.positions", (times.size, 3)) * scale
    vel = None
    if r.has(f"{key}.velocities") and len(r.get(f"{key}.velocities")) > 0:
        vel = r.array(f"{key}.velocities", (times.size, 3)) * scale
    return times, pos, vel


def trajectory(r: IsdReader, center: float) -> dict[str, Any]:
    """usgscsm's sensor state tables, as the model attributes the kernels take.

    ``_pos``, ``_t0e``, ``_dte``: ``instrument_position`` resampled to max(n, 25) equally
    spaced times (cubic Hermite with velocities, linear without), rotated to the body
    frame, metres; ``_quat``, ``_t0q``, ``_dtq``, ``_qorder``: the sensor -> body rotation
    on the union of times SLERP-resampled uniformly ([x, y, z, w]). Times are relative to
    ``center``.
    """
    pt, pp, pv = _positions(r, "instrument_position")
    n_nodes = max(pt.size, MIN_POSITION_NODES)
    if pt.size == 1:
        t_nodes = np.full(n_nodes, pt[0])
        step = 1.0
    else:
        step = (pt[-1] - pt[0]) / (n_nodes - 1)
        t_nodes = pt[0] + step * np.arange(n_nodes)
    if pv is not None:
        p_j2000 = hermite_resample(pt, pp, pv, t_nodes)
    else:
        p_j2000 = linear_resample(pt, pp, t_nodes)
    body = body_rotation_at(r, t_nodes)
    union, merged = sensor_to_body_table(r)
    if union.size == 1:
        qstep = 1.0
        q_nodes = merged
    else:
        qstep = (union[-1] - union[0]) / (union.size - 1)
        q_nodes = make_continuous(
            slerp_series(union, merged, union[0] + qstep * np.arange(union.size)))
    return {
        "_pos": frozen_array(np.einsum("nij,nj->ni", body, p_j2000)),
        "_t0e": float(pt[0] - center), "_dte": float(step),
        "_quat": frozen_array(q_nodes[:, [1, 2, 3, 0]]),  # usgscsm's [x, y, z, w]
        "_t0q": float(union[0] - center), "_dtq": float(qstep),
        "_qorder": 8 if union.size > 1 else 4,
    }


def trajectory_velocities(r: IsdReader) -> np.ndarray:
    """Body-fixed sensor velocities (m/s) on :func:`trajectory`'s position nodes, as
    usgscsm writes a state's m_velocities: ale's resampled velocity (the Hermite
    derivative, the linear one without velocities) rotated into the body frame, plus the
    rotation's own term from ``body_rotation.angular_velocities`` where the ISD has them."""
    pt, pp, pv = _positions(r, "instrument_position")
    n_nodes = max(pt.size, MIN_POSITION_NODES)
    t_nodes = (np.full(n_nodes, pt[0]) if pt.size == 1
               else pt[0] + (pt[-1] - pt[0]) / (n_nodes - 1) * np.arange(n_nodes))
    p_j2000 = hermite_resample(pt, pp, pv, t_nodes) if pv is not None else linear_resample(
        pt, pp, t_nodes)
    v_j2000 = hermite_velocity(pt, pp, pv, t_nodes)
    body = body_rotation_at(r, t_nodes)
    out = np.einsum("nij,nj->ni", body, v_j2000)
    if r.has("body_rotation.angular_velocities"):
        bt = r.times("body_rotation.ephemeris_times")
        av = r.array("body_rotation.angular_velocities", (bt.size, 3))
        w = linear_resample(bt, av, t_nodes)
        # ale: R (v + S(w) p), S(w) p = p x w (its skew matrix is NAIF's transposed)
        out = out + np.einsum("nij,nj->ni", body, np.cross(p_j2000, w))
    return out


# ------------------------------------------------------------------------------ kernels


@ngjit
def _line_time(line, lsr):
    k = 0
    for i in range(lsr.shape[0]):
        if lsr[i, 0] <= line:
            k = i
    return lsr[k, 1] + lsr[k, 2] * (line - lsr[k, 0] + 0.5)


@ngjit
def _state(t, pos, t0e, dte, quat, t0q, dtq, qorder, p_out, q_out, R):
    """usgscsm's state at time t: Lagrange position, normalised Lagrange quaternion.

    ``q_out`` has 12 slots: the quaternion, then 8 weights of scratch (no allocation).
    """
    # The constant order specialises the positions' _lagrange_eval (numba types it
    # literally): a second compiled copy, 0.5 s once, for 3-6 % of the camera's speed.
    _lagrange_eval(pos, t0e, dte, t, 8, p_out, q_out, 4)
    _lagrange_eval(quat, t0q, dtq, t, qorder, q_out, q_out, 4)
    x, y, z, w = q_out[0], q_out[1], q_out[2], q_out[3]
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x /= n
    y /= n
    z /= n
    w /= n
    R[0, 0] = w * w + x * x - y * y - z * z
    R[0, 1] = 2.0 * (x * y - w * z)
    R[0, 2] = 2.0 * (x * z + w * y)
    R[1, 0] = 2.0 * (x * y + w * z)
    R[1, 1] = w * w - x * x + y * y - z * z
    R[1, 2] = 2.0 * (y * z - w * x)
    R[2, 0] = 2.0 * (x * z - w * y)
    R[2, 1] = 2.0 * (y * z + w * x)
    R[2, 2] = w * w - x * x - y * y + z * z


#: Layout of the adjustment vector of an adjusted camera (``adj = (velocities, a)``):
#: usgscsm's 16 parameter values (m_currentParameterValue), then the scales it divides
#: them by. See docs/csm_state.md.
A_HALF_TIME, A_FLYING_HEIGHT, A_HALF_SWATH, A_SIZE = 16, 17, 18, 19


@ngjit
def _adjust_position(t, vel, a, t0e, dte, p, q):
    """usgscsm's getAdjSensorPosVel: the in-track, cross-track and radial biases and
    their rates added to the position ``p`` at time ``t`` (``q``: 12 slots of scratch)."""
    _lagrange_eval(vel, t0e, dte, t, 8, q, q, 4)
    vx, vy, vz = q[0], q[1], q[2]
    px, py, pz = p[0], p[1], p[2]
    rm = math.sqrt(px * px + py * py + pz * pz)
    rx, ry, rz = px / rm, py / rm, pz / rm
    cx, cy, cz = py * vz - pz * vy, pz * vx - px * vz, px * vy - py * vx
    cm = math.sqrt(cx * cx + cy * cy + cz * cz)
    cx, cy, cz = cx / cm, cy / cm, cz / cm
    ix, iy, iz = cy * rz - cz * ry, cz * rx - cx * rz, cx * ry - cy * rx
    at = t - t0e
    ht = a[A_HALF_TIME]
    di = a[0] + a[3] / ht * at
    dc = a[1] + a[4] / ht * at
    dr = a[2] + a[5] / ht * at
    p[0] = px + ix * di + cx * dc + rx * dr
    p[1] = py + iy * di + cy * dc + ry * dr
    p[2] = pz + iz * di + cz * dc + rz * dr


@ngjit
def _attitude(t, a, t0q, x, y, z, inverse):
    """usgscsm's attitude correction (calculateAttitudeCorrection) applied to the camera
    vector (x, y, z), or its transpose with ``inverse``."""
    n = (t - t0q) / a[A_HALF_TIME]
    n2 = n * n
    h, w = a[A_FLYING_HEIGHT], a[A_HALF_SWATH]
    e0 = (a[6] + a[9] * n + a[12] * n2) / h
    e1 = (a[7] + a[10] * n + a[13] * n2) / h
    e2 = (a[8] + a[11] * n + a[14] * n2) / w
    ca, sa = math.cos(e0), math.sin(e0)
    cb, sb = math.cos(e1), math.sin(e1)
    cc, sc = math.cos(e2), math.sin(e2)
    m0, m1, m2 = cb * cc, -ca * sc + sa * sb * cc, sa * sc + ca * sb * cc
    m3, m4, m5 = cb * sc, ca * cc + sa * sb * sc, -sa * cc + ca * sb * sc
    m6, m7, m8 = -sb, sa * cb, ca * cb
    if inverse:
        return (m0 * x + m3 * y + m6 * z, m1 * x + m4 * y + m7 * z,
                m2 * x + m5 * y + m8 * z)
    return m0 * x + m1 * y + m2 * z, m3 * x + m4 * y + m5 * z, m6 * x + m7 * y + m8 * z


@ngjit
def _rays_kernel(lines, samples, dlines, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P, dkind,
                 dcoef, disis, zs, adj, out_pos, out_look):
    """Rays of image (line, sample) seen on detector line ``dlines`` (0: a line scanner)."""
    f = P[P_F]
    fz = f
    if len(adj):  # usgscsm's losToEcf scales the camera ray's focal length by the bias
        fz = f * (1.0 - adj[1][15] / adj[1][18])
    p = np.empty(3)
    q = np.empty(12)
    R = np.empty((3, 3))
    for i in range(lines.size):
        t = _line_time(lines[i], lsr)
        _state(t, pos, t0e, dte, quat, t0q, dtq, qorder, p, q, R)
        if len(adj):
            _adjust_position(t, adj[0], adj[1], t0e, dte, p, q)
        x, y = pixel_to_focal(dlines[i], samples[i], P)
        ux, uy = remove_one(x, y, dkind, dcoef, disis, f)
        cx, cy, cz = -ux * zs, -uy * zs, -fz * zs
        norm = math.sqrt(cx * cx + cy * cy + cz * cz)
        cx /= norm
        cy /= norm
        cz /= norm
        if len(adj):
            cx, cy, cz = _attitude(t, adj[1], t0q, cx, cy, cz, False)
        for j in range(3):
            out_pos[i, j] = p[j]
            out_look[i, j] = R[j, 0] * cx + R[j, 1] * cy + R[j, 2] * cz


@ngjit
def _positions_kernel(lines, lsr, pos, t0e, dte, out_pos):
    """The positions of :func:`_rays_kernel` alone (the same interpolation, no attitude)."""
    w = np.empty(12)
    for i in range(lines.size):
        _lagrange_eval(pos, t0e, dte, _line_time(lines[i], lsr), 8, out_pos[i], w, 4)


@ngjit
def _detector(line, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P, dkind, dcoef, disis,
              zs, adj, p, q, R):
    """(detector-line residual, image sample) of a ground point seen at image ``line``."""
    t = _line_time(line, lsr)
    _state(t, pos, t0e, dte, quat, t0q, dtq, qorder, p, q, R)
    if len(adj):
        _adjust_position(t, adj[0], adj[1], t0e, dte, p, q)
    bx, by, bz = gx - p[0], gy - p[1], gz - p[2]
    cx = R[0, 0] * bx + R[1, 0] * by + R[2, 0] * bz
    cy = R[0, 1] * bx + R[1, 1] * by + R[2, 1] * bz
    cz = R[0, 2] * bx + R[1, 2] * by + R[2, 2] * bz
    f = P[P_F]
    fl = f
    if len(adj):  # usgscsm's computeDetectorView: inverse attitude, focal length + bias
        cx, cy, cz = _attitude(t, adj[1], t0q, cx, cy, cz, True)
        fl = f + adj[1][15]
    if cz * fl * zs >= 0.0:  # behind the camera (it looks along -zs * z for f > 0)
        return math.nan, math.nan
    fx = cx * fl / cz
    fy = cy * fl / cz
    dx, dy = apply_one(fx, fy, dkind, dcoef, disis, f)
    return focal_to_pixel(dx, dy, P)


# layout of the first-guess vector built by LineScanModel._fit_first_guess
_G_LINE, _G_SAMP, _G_CENTRE, _G_SCALE, _G_SLOPE, _G_KAPPA, _G_FOLDS, _G_SIZE = (
    0, 7, 14, 17, 18, 24, 25, 26)


@ngjit
def _projective(c, x, y, z, fallback):
    # c: the 7 coefficients of one fit (a view: the same type for the line's and the
    # sample's, so one compiled function)
    den = 1.0 + c[4] * x + c[5] * y + c[6] * z
    if den == 0.0:
        return fallback
    g = (c[0] + c[1] * x + c[2] * y + c[3] * z) / den
    return g if math.isfinite(g) else fallback


@ngjit
def _guess(gx, gy, gz, proj):
    """(line, sample, residual slope) first guesses for a ground point."""
    nl, ns = proj[_G_SIZE], proj[_G_SIZE + 1]
    sc = proj[_G_SCALE]
    x = (gx - proj[_G_CENTRE]) / sc
    y = (gy - proj[_G_CENTRE + 1]) / sc
    z = (gz - proj[_G_CENTRE + 2]) / sc
    line = min(max(_projective(proj[_G_LINE:_G_SAMP], x, y, z, 0.5 * nl), 0.0), nl)
    samp = min(max(_projective(proj[_G_SAMP:_G_CENTRE], x, y, z, 0.5 * ns), 0.0), ns)
    u = line / nl - 0.5
    v = samp / ns - 0.5
    o = _G_SLOPE
    slope = (proj[o] + proj[o + 1] * u + proj[o + 2] * v + proj[o + 3] * u * u
             + proj[o + 4] * u * v + proj[o + 5] * v * v)
    if not (abs(slope) > 1e-6) or not math.isfinite(slope):
        slope = 1.0
    return line, samp, slope


@ngjit
def _piece(line, lsr, t0e, dte, t0q, dtq):
    """(line-rate row, position node, quaternion node) in effect at ``line``."""
    k = 0
    for i in range(lsr.shape[0]):
        if lsr[i, 0] <= line:
            k = i
    t = lsr[k, 1] + lsr[k, 2] * (line - lsr[k, 0] + 0.5)
    return k, int(math.floor((t - t0e) / dte)), int(math.floor((t - t0q) / dtq))


@ngjit
def _same_piece(la, lb, lc, lsr, t0e, dte, t0q, dtq):
    a = _piece(la, lsr, t0e, dte, t0q, dtq)
    b = _piece(lb, lsr, t0e, dte, t0q, dtq)
    c = _piece(lc, lsr, t0e, dte, t0q, dtq)
    return a == b and b == c


@ngjit
def _curvature_kernel(lines, ground, h, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P, dkind,
                      dcoef, disis, zs, adj, out):
    """max(|r''| / 2|r'|, |sample''| / 2) per line by central differences of step h,
    NaN where the stencil crosses a node of the state tables."""
    p = np.empty(3)
    q = np.empty(12)
    R = np.empty((3, 3))
    for i in range(lines.size):
        out[i] = math.nan
        la, lb, lc = lines[i] - h, lines[i], lines[i] + h
        if not _same_piece(la, lb, lc, lsr, t0e, dte, t0q, dtq):
            continue
        gx, gy, gz = ground[i, 0], ground[i, 1], ground[i, 2]
        ra, sa = _detector(la, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P,
                           dkind, dcoef, disis, zs, adj, p, q, R)
        rb, sb = _detector(lb, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P,
                           dkind, dcoef, disis, zs, adj, p, q, R)
        rc, sc = _detector(lc, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P,
                           dkind, dcoef, disis, zs, adj, p, q, R)
        d1 = abs(rc - ra) / (2 * h)
        d2 = abs(rc - 2 * rb + ra) / (h * h)
        s2 = abs(sc - 2 * sb + sa) / (h * h)
        if d1 > 0:
            out[i] = max(0.5 * d2 / d1, 0.5 * s2)


@ngjit
def _g2i_kernel(ground, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P, dkind, dcoef, disis, zs,
                adj, proj, tol, out):
    """Per point: secant iterations on the detector-line residual r(line).

    r(l) ~ slope * (l* - l). The first step uses the modelled slope; then secants. A
    point stops when the next step is below ``tol`` lines, or when the secant error
    bound kappa * |e0| * |e1| (kappa: the image's relative curvature of r, measured at
    build time with a safety factor) is.
    """
    kappa = proj[_G_KAPPA]
    p = np.empty(3)
    q = np.empty(12)
    R = np.empty((3, 3))
    for i in range(ground.shape[0]):
        gx, gy, gz = ground[i, 0], ground[i, 1], ground[i, 2]
        out[i, 0] = math.nan
        out[i, 1] = math.nan
        l0, _, sl = _guess(gx, gy, gz, proj)
        r0, s0 = _detector(l0, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P,
                           dkind, dcoef, disis, zs, adj, p, q, R)
        if not math.isfinite(r0):
            l0 = 0.5 * proj[_G_SIZE]
            r0, s0 = _detector(l0, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder,
                               P, dkind, dcoef, disis, zs, adj, p, q, R)
            if not math.isfinite(r0):
                continue
        if abs(r0 / sl) <= tol:
            out[i, 0] = l0 + r0 / sl
            out[i, 1] = s0
            continue
        l1 = l0 + r0 / sl
        for _ in range(_MAX_SECANT):
            r1, s1 = _detector(l1, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder,
                               P, dkind, dcoef, disis, zs, adj, p, q, R)
            if not math.isfinite(r1):
                break
            if r1 == r0:
                if abs(r1 / sl) <= tol:
                    out[i, 0] = l1 + r1 / sl
                    out[i, 1] = s1
                break
            sec = (r0 - r1) / (l1 - l0)
            step = r1 / sec
            lr = l1 + step
            # Stop when the step is below tol, or when the secant error bound is and the
            # residual is one polynomial over [l0, l1, lr] (no node of the Lagrange
            # tables or line-rate change in between: there its derivative jumps).
            if abs(step) <= tol or (abs(step) <= 0.5
                                    and kappa * abs(lr - l0) * abs(step) <= tol
                                    and _same_piece(l0, l1, lr, lsr, t0e, dte, t0q, dtq)):
                out[i, 0] = lr
                out[i, 1] = s1 + (s1 - s0) * step / (l1 - l0)
                break
            l0, r0, s0 = l1, r1, s1
            l1 = l1 + step


@ngjit
def _undistorted_detector(s, P, dkind, dcoef, disis):
    """Image sample ``s`` on the detector line, undistorted, as image (line, sample)."""
    x, y = pixel_to_focal(0.0, s, P)
    ux, uy = remove_one(x, y, dkind, dcoef, disis, P[P_F])
    return focal_to_pixel(ux, uy, P)


@ngjit
def _folded_point(gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P, dkind, dcoef, disis,
                  zs, adj, proj, tol, none, p, q, R):
    """(line, sample) of one ground point by _g2i_folded_kernel's method, or NaNs."""
    ln, sm, _ = _guess(gx, gy, gz, proj)
    pl, ps = _detector(ln, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P, RADIAL,
                       none, (), zs, adj, p, q, R)
    al, as_ = _detector(ln + 0.01, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P,
                        RADIAL, none, (), zs, adj, p, q, R)
    gll, gls = (al - pl) / 0.01, (as_ - ps) / 0.01  # dG / dline
    ul, us = _undistorted_detector(sm, P, dkind, dcoef, disis)
    res = abs(ul - pl) + abs(us - ps)
    for _ in range(_MAX_SECANT):
        if not math.isfinite(res):
            break
        bl, bs = _undistorted_detector(sm + 0.01, P, dkind, dcoef, disis)
        usl, uss = (bl - ul) / 0.01, (bs - us) / 0.01  # dU / dsample
        # Newton step (dl, ds) from dU/ds ds - dG/dl dl = -(U - G)
        fl, fs = ul - pl, us - ps
        det = usl * -gls + gll * uss
        if det == 0.0 or not math.isfinite(det):
            break
        ds = -(-gls * fl + gll * fs) / det
        dl = -(usl * fs - uss * fl) / det
        small = max(abs(dl), abs(ds))
        if small <= tol:  # Newton: the error is far below the step
            return ln + dl, sm + ds
        step = 1.0
        for _ in range(30):  # halve the step until |U - G| drops
            l2, s2 = ln + step * dl, sm + step * ds
            ql, qs = _detector(l2, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P,
                               RADIAL, none, (), zs, adj, p, q, R)
            vl, vs = _undistorted_detector(s2, P, dkind, dcoef, disis)
            nres = abs(vl - ql) + abs(vs - qs)
            if nres < res:
                break
            step *= 0.5
        else:
            if small <= 1e-6:  # |U - G| at its rounding floor: nothing better exists
                return ln + dl, sm + ds
            break
        if abs(l2 - ln) > 1e-4:  # shorter secants are rounding noise
            gll, gls = (ql - pl) / (l2 - ln), (qs - ps) / (l2 - ln)
        ln, sm, pl, ps, ul, us, res = l2, s2, ql, qs, vl, vs, nres
    return math.nan, math.nan


@ngjit
def _g2i_folded_kernel(ground, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P, dkind, dcoef, disis,
                       zs, adj, proj, tol, out):
    """ground_to_image where the distortion folds over the detector (see _folds).

    There the inverse distortion has several roots and is ill-conditioned near the fold,
    so none is taken: Newton's method solves U(sample) = G(line) for (line, sample), U
    the undistorted detector line (closed form), G the ground point's undistorted
    projection at the line's exposure (both as image coordinates, through the iTrans);
    G's line derivative by secants, first by a difference of 0.01 line; damped so that
    |U - G| decreases. A point stops when both steps are below ``tol`` pixels.
    """
    none = np.zeros(3)  # radial, all zero: _detector then projects without distortion
    p = np.empty(3)
    q = np.empty(12)
    R = np.empty((3, 3))
    for i in range(ground.shape[0]):
        out[i, 0], out[i, 1] = _folded_point(
            ground[i, 0], ground[i, 1], ground[i, 2], lsr, pos, t0e, dte, quat, t0q, dtq,
            qorder, P, dkind, dcoef, disis, zs, adj, proj, tol, none, p, q, R)


@ngjit
def _slopes_kernel(lines, ground, lsr, pos, t0e, dte, quat, t0q, dtq, qorder, P, dkind,
                   dcoef, disis, zs, adj, out):
    """Slope -dr/dl of the detector-line residual at (line, ground point) pairs."""
    p = np.empty(3)
    q = np.empty(12)
    R = np.empty((3, 3))
    for i in range(lines.size):
        gx, gy, gz = ground[i, 0], ground[i, 1], ground[i, 2]
        ra, _ = _detector(lines[i] - 0.5, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq,
                          qorder, P, dkind, dcoef, disis, zs, adj, p, q, R)
        rb, _ = _detector(lines[i] + 0.5, gx, gy, gz, lsr, pos, t0e, dte, quat, t0q, dtq,
                          qorder, P, dkind, dcoef, disis, zs, adj, p, q, R)
        out[i] = ra - rb


@ngjit
def _times_kernel(lines, lsr, out):
    for i in range(lines.size):
        out[i] = _line_time(lines[i], lsr)


# -------------------------------------------------------------------------------- model


@dataclass(frozen=True)
class Adjustment:
    """usgscsm's adjustable parameters of a line scanner or push frame (a state's
    ``m_currentParameterValue``) and what the model divides them by.

    ``values``: the 16 parameters (metres; see docs/csm_state.md); ``half_time`` (s),
    ``flying_height`` and ``half_swath`` (m): the state's m_halfTime, m_flyingHeight,
    m_halfSwath; ``velocities``: body-fixed sensor velocities (m/s) on the position
    nodes, which define the in-track and cross-track directions.
    """

    values: tuple[float, ...]
    half_time: float
    flying_height: float
    half_swath: float
    velocities: np.ndarray

    def kernel_args(self) -> tuple[np.ndarray, np.ndarray]:
        """(velocities, packed vector) as the kernels take them (``A_*`` indices)."""
        return (frozen_array(self.velocities),
                frozen_array([*self.values, self.half_time, self.flying_height,
                              self.half_swath]))


class LineScanModel(NativeSensorModel):
    """usgscsm-compatible pushbroom model built from an ISD (see the module docstring)."""

    kind = "linescan"
    _root = "smaller"
    # The numba kernels' state (see trajectory and _kernel_state), set in __init__:
    _lsr: np.ndarray
    _pos: np.ndarray
    _t0e: float
    _dte: float
    _quat: np.ndarray
    _t0q: float
    _dtq: float
    _qorder: int
    _proj: np.ndarray
    #: usgscsm's adjustable parameters of a state camera (None: none, or from an ISD)
    adjustment: Adjustment | None
    _adj: tuple[Any, ...]

    def __init__(self, reader: IsdReader) -> None:
        super().__init__(reader)
        lsr = reader.array("line_scan_rate", (None, 3))
        if lsr.shape[0] == 0:
            raise reader.error("line_scan_rate", "is empty")
        if lsr.shape[0] > 1 and not np.all(np.diff(lsr[:, 0]) > 0):
            raise reader.error("line_scan_rate", "start lines are not increasing")
        self._set("_lsr", frozen_array(lsr))
        self._set_state(trajectory(reader, self.center_time), _sun_table(reader), None)
        self._finish()

    def _set_state(self, tables: dict[str, Any], sun: Any, adjustment: Adjustment | None
                   ) -> None:
        """The state tables (see :func:`trajectory`), the sun and the adjustments."""
        for name, value in tables.items():
            self._set(name, value)
        self._set("adjustment", adjustment)
        # () prunes every adjustment branch of the kernels: an unadjusted camera runs the
        # code it ran before adjustments existed (see Distortion.isis for the trick)
        self._set("_adj", () if adjustment is None else adjustment.kernel_args())
        self._set_optics(sun)

    def _finish(self) -> None:
        self._set("_proj", self._fit_first_guess())
        if self._proj[_G_FOLDS]:
            log.info("%s: the distortion folds over the detector; ground_to_image solves in "
                     "the undistorted focal plane", self.name)
        log.debug("line scanner %s: %d position nodes, %d quaternion nodes", self.name,
                  self._pos.shape[0], self._quat.shape[0])

    # -- internals -----------------------------------------------------------------------
    def _kernel_state(self) -> tuple[Any, ...]:
        return (self._lsr, self._pos, self._t0e, self._dte, self._quat, self._t0q, self._dtq,
                self._qorder, self._P, self._dkind, self._dcoef, self._disis, self._zsign,
                self._adj)

    def _rays(self, line: np.ndarray, sample: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = line.size
        pos = np.empty((n, 3))
        look = np.empty((n, 3))
        _rays_kernel(np.ascontiguousarray(line), np.ascontiguousarray(sample), np.zeros(n),
                     *self._kernel_state(), pos, look)
        return pos, look

    def _positions(self, line: np.ndarray, sample: np.ndarray) -> np.ndarray:
        out = np.empty((line.size, 3))
        _positions_kernel(np.ascontiguousarray(line), self._lsr, self._pos, self._t0e,
                          self._dte, out)
        return out

    def _fit_first_guess(self) -> np.ndarray:
        """First guesses for ground_to_image (only the start of the iteration, never the
        answer, depends on them).

        - line and sample ~ (u . [1, X]) / (1 + v . X), projective fits in centred and
          scaled ground coordinates X over a 7 x 7 grid at two heights;
        - the slope of the detector-line residual, quadratic in the guessed (line, sample);
        - kappa, ten times the largest curvature (|r''| / 2|r'| and |sample''| / 2 per
          line) found along three image columns, which bounds the secant error where the
          residual is one polynomial piece.
        """
        lines, samples = self.image_size
        proj = np.zeros(_G_SIZE + 2)
        proj[_G_SCALE] = 1.0
        proj[_G_SLOPE] = 1.0
        proj[_G_KAPPA] = 1.0
        proj[_G_FOLDS] = float(self._folds())
        proj[_G_SIZE:] = lines, samples
        grid_l, grid_s = np.meshgrid(np.linspace(0, lines, 7), np.linspace(0, samples, 7),
                                     indexing="ij")
        ll, ss = grid_l.ravel(), grid_s.ravel()
        g = np.concatenate([self.image_to_ground(ll, ss, 0.0),
                            self.image_to_ground(ll, ss, max(self.reference_height[1], 100.0))])
        ll, ss = np.concatenate([ll, ll]), np.concatenate([ss, ss])
        ok = np.all(np.isfinite(g), axis=1)
        if ok.sum() < 10:
            proj[_G_LINE] = 0.5 * lines  # mid-image start, slope 1
            proj[_G_SAMP] = 0.5 * samples
            return frozen_array(proj)
        g, ll, ss = g[ok], ll[ok], ss[ok]
        centre = g.mean(axis=0)
        scale = float(np.abs(g - centre).max()) or 1.0
        X = (g - centre) / scale
        for offset, y in ((_G_LINE, ll), (_G_SAMP, ss)):
            A = np.column_stack([np.ones(len(y)), X, -y[:, None] * X])
            proj[offset:offset + 7], *_ = np.linalg.lstsq(A, y, rcond=None)
        proj[_G_CENTRE:_G_CENTRE + 3] = centre
        proj[_G_SCALE] = scale
        slopes = np.empty(ll.size)
        _slopes_kernel(ll, np.ascontiguousarray(g), *self._kernel_state(), slopes)
        fine = np.isfinite(slopes)
        if fine.sum() >= 6:
            u, v = ll[fine] / lines - 0.5, ss[fine] / samples - 0.5
            A = np.column_stack([np.ones(u.size), u, v, u * u, u * v, v * v])
            proj[_G_SLOPE:_G_SLOPE + 6], *_ = np.linalg.lstsq(A, slopes[fine], rcond=None)
        # curvature of the residual and of the sample along the line, within table pieces
        col = np.linspace(0.0, lines, 257) + 0.37  # off the nodes of synthetic tables
        kappa = 0.0
        for samp in (0.0, samples / 2.0, float(samples)):
            gc = self.image_to_ground(col, np.full(col.size, samp))
            kc = np.empty(col.size)
            _curvature_kernel(col, np.ascontiguousarray(gc), 0.05, *self._kernel_state(), kc)
            if np.any(np.isfinite(kc)):
                kappa = max(kappa, float(np.nanmax(kc)))
        proj[_G_KAPPA] = 10.0 * kappa + 1e-6
        return frozen_array(proj)

    def _folds(self) -> bool:
        """True when the distortion's principal inverse misses the detector line somewhere
        on the image (+- 10 %), i.e. the model folds there: ale's MOC WA radial polynomial
        turns at r = 2.4 mm while its detector spans r = 2.9 ... 7.4 mm. A model whose
        undistorted -> distorted map is ISIS's own fit (ISIS's MOC WA) is that map, which
        cam2map projects with: no fold."""
        if not self.focal.distortion.exact_inverse:
            return False
        samples = self.image_size[1]
        det = [pixel_to_focal(0.0, s, self._P) for s in np.linspace(-0.1, 1.1, 241) * samples]
        x, y = np.array(det).T
        dist, f = self.focal.distortion, self.focal.focal_length
        bx, by = dist.apply(*dist.remove(x, y, f), f)
        return not bool(np.all(np.hypot(bx - x, by - y) <= 1e-9))

    # -- public API -----------------------------------------------------------------------
    def line_time(self, line: Any) -> np.ndarray:
        """Ephemeris time (s) of the middle of the exposure of CSM ``line`` (any shape)."""
        arr = np.asarray(line, dtype=np.float64)
        flat = np.ascontiguousarray(arr.reshape(-1))
        out = np.empty(flat.size)
        _times_kernel(flat, self._lsr, out)
        return out.reshape(arr.shape) + self.center_time

    def ground_to_image(self, xyz: Any, tolerance: float = 1e-6) -> np.ndarray:
        """Body-fixed xyz (N, 3) m -> CSM [line, sample] (N, 2); NaN rows: no solution.

        ``tolerance`` (pixels) bounds the error of the returned line: a point stops
        iterating once its next secant step (or the secant error bound) is below a
        quarter of it. 1e-8 is reachable.
        """
        g = self._ground(xyz)
        tol = 0.25 * self._check_tolerance(tolerance)
        out = np.empty((g.shape[0], 2))
        kernel = _g2i_folded_kernel if self._proj[_G_FOLDS] else _g2i_kernel
        kernel(g, *self._kernel_state(), self._proj, tol, out)
        return out

    def sun_position(self, line: Any = None) -> np.ndarray:
        """Body-fixed sun position (N, 3) m at CSM ``line`` (default: image centre).

        Linear interpolation of the ISD's sun table rotated to the body frame (one record:
        extrapolated with its velocity). Used for illumination only.
        """
        if line is None:
            line = self.image_size[0] / 2.0
        t = np.atleast_1d(self.line_time(line)).reshape(-1)
        return _sun_at(self._sun, t)


def _sun_table(r: IsdReader) -> tuple[np.ndarray, np.ndarray, np.ndarray | None] | None:
    """Body-fixed sun positions (times, pos m, vel m/s or None), or None without a table."""
    if not r.has("sun_position"):
        return None
    t, p, v = _positions(r, "sun_position")
    rot = body_rotation_at(r, t)
    pb = np.einsum("nij,nj->ni", rot, p)
    vb = None if v is None else np.einsum("nij,nj->ni", rot, v)
    return frozen_array(t), frozen_array(pb), None if vb is None else frozen_array(vb)


def _sun_at(table: Any, t: np.ndarray) -> np.ndarray:
    if table is None:
        return np.full((t.size, 3), np.nan)
    times, pos, vel = table
    if times.size == 1:
        if vel is None:
            return np.repeat(pos[:1], t.size, axis=0)
        return pos[0] + np.outer(t - times[0], vel[0])
    return linear_resample(times, pos, t)
