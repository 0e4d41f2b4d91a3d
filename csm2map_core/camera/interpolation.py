"""Interpolation for sensor states: uniform Lagrange, cubic Hermite and quaternion SLERP.

Quaternions here are scalar-first ``[w, x, y, z]`` (Hamilton product) unless a name says
otherwise; ``csm2map_core.isd.quaternions.quaternion_to_matrix(q)`` is the rotation matrix
that the ISD quaternion stands for (it rotates vectors from the reference frame into
the frame named by the table).
The line-scan state stores ``[x, y, z, w]`` like usgscsm, converted once at build time.

The Lagrange kernel reproduces usgscsm's rule (Utilities.cpp ``lagrangeInterp``): for a
time at fractional node index ``u`` the window has order 8, dropping to 6, 4 and 2 within
three nodes of either end, is centred on ``floor(u)`` (clamped to ``[0, n - 2]``) and is
allowed to extrapolate beyond the nodes.
"""

from __future__ import annotations

import numpy as np

from ..jit import ngjit

__all__ = [
    "lagrange_uniform",
    "hermite_resample",
    "hermite_velocity",
    "linear_resample",
    "quat_multiply",
    "quat_conjugate",
    "slerp",
    "slerp_series",
    "make_continuous",
]


def _inverse_denominators() -> np.ndarray:
    """1 / prod_{m != i} (i - m) for windows of 1..8 nodes (row = order)."""
    table = np.zeros((9, 8))
    for n in range(1, 9):
        for i in range(n):
            d = 1.0
            for m in range(n):
                if m != i:
                    d *= i - m
            table[n, i] = 1.0 / d
    return table


_INV_DEN = _inverse_denominators()


@ngjit
def _lagrange_eval(values, t0, dt, t, max_order, out, w, w0):
    """Interpolate row-vectors ``values[n, k]`` sampled at ``t0 + i*dt`` at time ``t``.

    ``w[w0:w0 + 8]`` is scratch space for the weights (passed in so that hot loops do
    not allocate; it may share an array with ``out``).
    """
    n = values.shape[0]
    k = values.shape[1]
    if n == 1:
        for j in range(k):
            out[j] = values[0, j]
        return
    fndex = (t - t0) / dt
    index = int(fndex)  # truncation toward zero, as usgscsm does
    if index < 0:
        index = 0
    if index > n - 2:
        index = n - 2
    if 3 <= index < n - 4:
        order = 8
    elif 2 <= index < n - 3:
        order = 6
    elif 1 <= index < n - 2:
        order = 4
    else:
        order = 2
    if order > max_order:
        order = max_order
    start = index - order // 2 + 1
    u = fndex - start
    # w_i = prod_{m != i} (u - m) / prod_{m != i} (i - m), via prefix and suffix products
    left = 1.0
    for i in range(order):
        w[w0 + i] = left
        left *= u - i
    right = 1.0
    for i in range(order - 1, -1, -1):
        w[w0 + i] *= right * _INV_DEN[order, i]
        right *= u - i
    for j in range(k):
        acc = 0.0
        for i in range(order):
            acc += w[w0 + i] * values[start + i, j]
        out[j] = acc


def lagrange_uniform(values: np.ndarray, t0: float, dt: float, t: np.ndarray,
                     max_order: int = 8) -> np.ndarray:
    """Lagrange-interpolate ``values`` (n, k) at nodes ``t0 + i*dt`` for times ``t`` (m,).

    Returns (m, k). Order 8 with usgscsm's lower orders near the ends; extrapolates.
    """
    values = np.ascontiguousarray(values, dtype=np.float64)
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    out = np.empty((t.size, values.shape[1]))
    w = np.empty(8)
    for i in range(t.size):
        _lagrange_eval(values, float(t0), float(dt), float(t[i]), int(max_order), out[i], w, 0)
    return out


def _segment(times: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Index i of the interval [times[i], times[i+1]] used for t (ale's rule: clamped)."""
    idx = np.searchsorted(times, t, side="right") - 1
    return np.clip(idx, 0, times.size - 2)


def hermite_resample(times: np.ndarray, pos: np.ndarray, vel: np.ndarray,
                     t: np.ndarray) -> np.ndarray:
    """Cubic Hermite interpolation of positions ``pos`` (n, 3) with velocities ``vel``.

    Uses the two nodes around each time in ``t`` (extrapolating from the end intervals).
    """
    if times.size == 1:
        return pos[0] + np.outer(t - times[0], vel[0])
    i = _segment(times, t)
    h = (times[i + 1] - times[i])[:, None]
    s = ((t - times[i])[:, None]) / h
    s2, s3 = s * s, s * s * s
    h00 = 2 * s3 - 3 * s2 + 1
    h10 = s3 - 2 * s2 + s
    h01 = -2 * s3 + 3 * s2
    h11 = s3 - s2
    return h00 * pos[i] + h10 * h * vel[i] + h01 * pos[i + 1] + h11 * h * vel[i + 1]


def hermite_velocity(times: np.ndarray, pos: np.ndarray, vel: np.ndarray | None,
                     t: np.ndarray) -> np.ndarray:
    """The time derivative of :func:`hermite_resample` (of :func:`linear_resample`
    without velocities), as ale's States give a resampled state's velocity."""
    if times.size == 1:
        return np.repeat((np.zeros(3) if vel is None else vel)[:1], t.size, axis=0)
    i = _segment(times, t)
    h = (times[i + 1] - times[i])[:, None]
    if vel is None:
        return (pos[i + 1] - pos[i]) / h
    s = ((t - times[i])[:, None]) / h
    s2 = s * s
    return ((6 * s2 - 6 * s) / h * pos[i] + (3 * s2 - 4 * s + 1) * vel[i]
            + (6 * s - 6 * s2) / h * pos[i + 1] + (3 * s2 - 2 * s) * vel[i + 1])


def linear_resample(times: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Linear interpolation (and extrapolation from the end intervals) of rows of ``values``."""
    if times.size == 1:
        return np.repeat(values[:1], t.size, axis=0)
    i = _segment(times, t)
    s = ((t - times[i]) / (times[i + 1] - times[i]))[:, None]
    return (1 - s) * values[i] + s * values[i + 1]


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of [w, x, y, z] quaternions (broadcasts over leading axes)."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, dtype=np.float64), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, dtype=np.float64), -1, 0)
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=-1)


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Inverse of a unit [w, x, y, z] quaternion."""
    q = np.asarray(q, dtype=np.float64)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def slerp(q0: np.ndarray, q1: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Spherical interpolation between rows of q0 and q1 at fractions s (may be outside 0..1).

    Takes the shorter arc and keeps the sign of ``q0``; nearly equal quaternions are
    blended linearly. Results are normalised.
    """
    q0 = np.atleast_2d(q0)
    q1 = np.atleast_2d(q1)
    s = np.atleast_1d(np.asarray(s, dtype=np.float64))[:, None]
    d = np.sum(q0 * q1, axis=-1, keepdims=True)
    sign = np.where(d < 0, -1.0, 1.0)
    ad = np.minimum(np.abs(d), 1.0)
    theta = np.arccos(ad)
    sin_t = np.sin(theta)
    near = ad >= 1.0 - 1e-12
    safe = np.where(near, 1.0, sin_t)
    w0 = np.where(near, 1.0 - s, np.sin((1.0 - s) * theta) / safe)
    w1 = np.where(near, s, np.sin(s * theta) / safe) * sign
    out = w0 * q0 + w1 * q1
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def slerp_series(times: np.ndarray, quats: np.ndarray, t: np.ndarray) -> np.ndarray:
    """SLERP a time series of [w, x, y, z] quaternions at times ``t`` (extrapolates)."""
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    if times.size == 1:
        q = quats[0] / np.linalg.norm(quats[0])
        return np.repeat(q[None, :], t.size, axis=0)
    i = _segment(times, t)
    s = (t - times[i]) / (times[i + 1] - times[i])
    return slerp(quats[i], quats[i + 1], s)


def make_continuous(quats: np.ndarray) -> np.ndarray:
    """Flip signs so that consecutive quaternions have a positive dot product."""
    q = np.array(quats, dtype=np.float64, copy=True)
    for i in range(1, q.shape[0]):
        if np.dot(q[i], q[i - 1]) < 0:
            q[i] = -q[i]
    return q
