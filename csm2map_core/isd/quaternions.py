"""Rotations as SPICE and the ISD hold them: quaternions [w, x, y, z] and 3x3 matrices.

A J2000 -> frame quaternion q stands for the matrix that NAIF's ``q2m`` gives: it turns
vectors given in J2000 into the rotated frame. Both directions are vectorised over
leading axes.
"""

from __future__ import annotations

import numpy as np

__all__ = ["quaternion_to_matrix", "matrix_to_quaternion"]


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """SPICE quaternions [w, x, y, z] (..., 4) -> rotation matrices (..., 3, 3).

    Same as NAIF ``q2m``: the matrix rotates vectors from the reference frame into the
    rotated frame when the quaternion is a J2000 -> frame table entry. Input need not
    be normalised (it is normalised here).
    """
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0] = 1 - 2 * (y * y + z * z)
    m[..., 0, 1] = 2 * (x * y - w * z)
    m[..., 0, 2] = 2 * (x * z + w * y)
    m[..., 1, 0] = 2 * (x * y + w * z)
    m[..., 1, 1] = 1 - 2 * (x * x + z * z)
    m[..., 1, 2] = 2 * (y * z - w * x)
    m[..., 2, 0] = 2 * (x * z - w * y)
    m[..., 2, 1] = 2 * (y * z + w * x)
    m[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return m


def matrix_to_quaternion(m: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) -> SPICE quaternions [w, x, y, z] with w >= 0."""
    m = np.asarray(m, dtype=float)
    tr = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    # Four algebraically equal forms; use the one with the largest divisor for accuracy.
    cand = np.stack(
        [1 + tr, 1 + 2 * m[..., 0, 0] - tr, 1 + 2 * m[..., 1, 1] - tr, 1 + 2 * m[..., 2, 2] - tr],
        axis=-1,
    )
    k = np.argmax(cand, axis=-1)
    s = np.sqrt(np.maximum(np.take_along_axis(cand, k[..., None], -1)[..., 0], 0.0)) * 2
    q = np.empty(m.shape[:-2] + (4,))
    for i, (a, b, c, d) in enumerate(
        [
            (s / 4, (m[..., 2, 1] - m[..., 1, 2]) / s, (m[..., 0, 2] - m[..., 2, 0]) / s,
             (m[..., 1, 0] - m[..., 0, 1]) / s),
            ((m[..., 2, 1] - m[..., 1, 2]) / s, s / 4, (m[..., 0, 1] + m[..., 1, 0]) / s,
             (m[..., 0, 2] + m[..., 2, 0]) / s),
            ((m[..., 0, 2] - m[..., 2, 0]) / s, (m[..., 0, 1] + m[..., 1, 0]) / s, s / 4,
             (m[..., 1, 2] + m[..., 2, 1]) / s),
            ((m[..., 1, 0] - m[..., 0, 1]) / s, (m[..., 0, 2] + m[..., 2, 0]) / s,
             (m[..., 1, 2] + m[..., 2, 1]) / s, s / 4),
        ]
    ):
        sel = k == i
        q[..., 0] = np.where(sel, a, q[..., 0]) if i else a
        q[..., 1] = np.where(sel, b, q[..., 1]) if i else b
        q[..., 2] = np.where(sel, c, q[..., 2]) if i else c
        q[..., 3] = np.where(sel, d, q[..., 3]) if i else d
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)
