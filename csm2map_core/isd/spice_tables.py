"""What the SPICE tables of a spiceinit'd cube mean, and their usgscsm ISD form.

spiceinit ATTACH=TRUE (and jigsaw) store four tables: ``InstrumentPosition`` and
``SunPosition`` (J2000 positions of the spacecraft / Sun relative to the target, km,
optional velocities km/s), ``InstrumentPointing`` and ``BodyRotation`` (quaternions
[w, x, y, z] of the rotation from J2000 to the first time-dependent frame, optional
angular velocities rad/s). Each comes in the forms ISIS itself reads
(SpicePosition.cpp / SpiceRotation.cpp ``LoadCache(Table)``):

- tabular positions: fields X, Y, Z[, XV, YV, ZV], ET (4 or 7 fields; the
  ``CacheType`` keyword says Linear or HermiteSpline, both tabulated states);
- polynomial positions (``CacheType = PolyFunction``, fields J2000SVX/Y/Z): rows
  0..n-2 are the coefficients c_k, the last row is [baseTime, timeScale, degree];
  position = sum c_k t^k with t = (et - baseTime) / timeScale;
- tabular rotations: fields Q0..Q3[, AV1..AV3], ET (5 or 8 fields);
- Euler-polynomial rotations (fields J2000Ang1/2/3, same coefficient layout):
  CJ = [a3]_3 [a2]_1 [a1]_3 (NAIF frame rotations, ``eul2m``) with a_i polynomials.

Polynomial forms are tabulated the way ISIS's ``LineCache`` does it: at
``size`` equally spaced times from the table's Spk/CkTableStartTime to
Spk/CkTableEndTime, ``size`` = Spk/CkTableOriginalSize (a float size counts every
i < size); a size of 1 forces degree 0 and a size of 2 degree 1, as in ISIS.

The tables are read through any object with ``.fields`` (ordered dict: name ->
array of shape (records,) or (records, size)) and ``.keywords`` (the table object's
other label keywords), which is what :mod:`csm2map_core.cube.tables` provides.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ..errors import TableError
from .quaternions import matrix_to_quaternion

__all__ = [
    "TableLike",
    "PositionStates",
    "RotationStates",
    "frame_rotation",
    "euler_to_matrix",
    "cache_times",
    "evaluate_position_polynomial",
    "evaluate_euler_polynomial",
    "read_position_table",
    "read_rotation_table",
    "position_isd",
    "rotation_isd",
]

J2000 = 1


class TableLike(Protocol):
    """What this module needs from a table: its fields and its label keywords."""

    fields: Mapping[str, np.ndarray]
    keywords: Mapping[str, Any]


@dataclass
class PositionStates:
    """Tabulated states: J2000, km and km/s, relative to the target body centre."""

    times: np.ndarray  # (n,) ephemeris seconds past J2000
    positions: np.ndarray  # (n, 3) km
    velocities: np.ndarray | None  # (n, 3) km/s, None when the table has none
    cache_type: str = "Linear"


@dataclass
class RotationStates:
    """Tabulated rotations from J2000 to ``time_dependent_frames[0]``.

    ``quaternions`` are [w, x, y, z] with w >= 0 where ISIS wrote them so;
    ``constant_rotation`` (3x3) goes from ``time_dependent_frames[0]`` to
    ``constant_frames[0]``, so the full rotation J2000 -> frame is TC @ CJ(t).
    """

    times: np.ndarray  # (n,)
    quaternions: np.ndarray  # (n, 4)
    angular_velocities: np.ndarray | None  # (n, 3) rad/s
    time_dependent_frames: list[int]
    constant_frames: list[int] | None = None
    constant_rotation: np.ndarray | None = None  # (3, 3)


# --------------------------------------------------------------------------- rotations


def frame_rotation(axis: int, angle: np.ndarray | float) -> np.ndarray:
    """NAIF ``rotate``: the frame rotation [angle]_axis (axis 1, 2 or 3), shape (..., 3, 3)."""
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(a), np.zeros_like(a)
    if axis == 1:
        rows = [[one, zero, zero], [zero, c, s], [zero, -s, c]]
    elif axis == 2:
        rows = [[c, zero, -s], [zero, one, zero], [s, zero, c]]
    elif axis == 3:
        rows = [[c, s, zero], [-s, c, zero], [zero, zero, one]]
    else:
        raise ValueError(f"rotation axis must be 1, 2 or 3, not {axis!r}")
    return np.moveaxis(np.array(rows), (0, 1), (-2, -1))


def _frame_rotation_derivative(axis: int, angle: np.ndarray) -> np.ndarray:
    """d/dangle of :func:`frame_rotation`."""
    return frame_rotation(axis, np.asarray(angle) + math.pi / 2) - np.where(
        np.arange(3) + 1 == axis, 1.0, 0.0
    )[:, None] * np.where(np.arange(3) + 1 == axis, 1.0, 0.0)[None, :]


def euler_to_matrix(
    angle1: np.ndarray | float,
    angle2: np.ndarray | float,
    angle3: np.ndarray | float,
    axes: Sequence[int] = (3, 1, 3),
) -> np.ndarray:
    """NAIF ``eul2m(angle3, angle2, angle1, axis3, axis2, axis1)``: [a3] [a2] [a1].

    ``axes`` = (axis1, axis2, axis3); ISIS pointing polynomials use (3, 1, 3).
    Angles in radians; returns (..., 3, 3).
    """
    ax1, ax2, ax3 = axes
    return (
        frame_rotation(ax3, angle3) @ frame_rotation(ax2, angle2) @ frame_rotation(ax1, angle1)
    )


# --------------------------------------------------------------------------- polynomials


def cache_times(start: float, end: float, size: float) -> np.ndarray:
    """ISIS's time cache: ``start + i (end - start) / (size - 1)`` for every i < size."""
    count = max(int(math.ceil(size - 1e-12)), 1)
    if size > 1:
        slope = (end - start) / (size - 1.0)
        return start + np.arange(count) * slope
    return np.full(count, float(start))


def _poly(coeffs: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Value and d/dt of sum c_k t^k for coefficient rows (degree+1, m) at times (n,)."""
    value = np.zeros((t.size, coeffs.shape[1]))
    deriv = np.zeros_like(value)
    for k in range(coeffs.shape[0] - 1, -1, -1):  # Horner for value and derivative
        deriv = deriv * t[:, None] + value
        value = value * t[:, None] + coeffs[k]
    return value, deriv


def _effective_coefficients(coeffs: np.ndarray, degree: float, size: float | None) -> np.ndarray:
    deg = int(degree)
    if size is not None and size == 1:
        deg = 0
    elif size is not None and size == 2:
        deg = 1
    if deg < 0 or coeffs.shape[0] < deg + 1:
        raise TableError(
            f"polynomial table has {coeffs.shape[0]} coefficient rows for degree {deg}; "
            "re-run spiceinit or jigsaw to rewrite the table"
        )
    return coeffs[: deg + 1]


def evaluate_position_polynomial(
    coeffs: np.ndarray,
    base_time: float,
    time_scale: float,
    times: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities of an ISIS PolyFunction position at ``times``.

    ``coeffs`` (degree+1, 3): row k holds c_k for X, Y, Z (km). Returns
    (positions (n, 3) km, velocities (n, 3) km/s), velocity = d/dt / time_scale.
    """
    scale = time_scale if time_scale != 0 else 1.0
    t = (np.asarray(times, dtype=float) - base_time) / scale
    value, deriv = _poly(np.asarray(coeffs, dtype=float), t)
    return value, deriv / scale


def evaluate_euler_polynomial(
    coeffs: np.ndarray,
    base_time: float,
    time_scale: float,
    times: np.ndarray,
    axes: Sequence[int] = (3, 1, 3),
) -> tuple[np.ndarray, np.ndarray]:
    """Quaternions and angular velocities of an ISIS Euler-angle pointing polynomial.

    ``coeffs`` (degree+1, 3): row k holds c_k for angles 1, 2, 3 (radians). The
    matrix is CJ = [a3]_axis3 [a2]_axis2 [a1]_axis1 (J2000 -> frame). The angular
    velocity is ISIS's: omega = (dCJ/dt)^T CJ, av = (omega[2,1], omega[0,2],
    omega[1,0]) rad/s. Returns (quaternions (n, 4) [w, x, y, z], av (n, 3)).
    """
    scale = time_scale if time_scale != 0 else 1.0
    t = (np.asarray(times, dtype=float) - base_time) / scale
    angles, rates = _poly(np.asarray(coeffs, dtype=float), t)
    rates = rates / scale
    a1 = angles[:, 0]
    # ISIS brings the first angle into [-pi, pi] before building the matrix.
    a1 = np.where(a1 < -math.pi, a1 + 2 * math.pi, np.where(a1 > math.pi, a1 - 2 * math.pi, a1))
    a2, a3 = angles[:, 1], angles[:, 2]
    ax1, ax2, ax3 = axes
    r1, r2, r3 = frame_rotation(ax1, a1), frame_rotation(ax2, a2), frame_rotation(ax3, a3)
    cj = r3 @ r2 @ r1
    dcj = (
        _frame_rotation_derivative(ax3, a3) @ r2 @ r1 * rates[:, 2, None, None]
        + r3 @ _frame_rotation_derivative(ax2, a2) @ r1 * rates[:, 1, None, None]
        + r3 @ r2 @ _frame_rotation_derivative(ax1, a1) * rates[:, 0, None, None]
    )
    omega = np.swapaxes(dcj, -1, -2) @ cj
    av = np.stack([omega[:, 2, 1], omega[:, 0, 2], omega[:, 1, 0]], axis=-1)
    return matrix_to_quaternion(cj), av


# --------------------------------------------------------------------------- tables


def _columns(table: TableLike, name: str) -> tuple[list[str], np.ndarray]:
    """Field names and a (records, columns) float matrix in field order."""
    names: list[str] = []
    cols: list[np.ndarray] = []
    for field_name, values in table.fields.items():
        arr = np.asarray(values)
        if arr.dtype.kind not in "fiu":
            raise TableError(f"table {name}: field {field_name} is not numeric; not a SPICE table")
        arr = arr.astype(float).reshape(arr.shape[0], -1)
        for j in range(arr.shape[1]):
            names.append(field_name)
            cols.append(arr[:, j])
    if not cols or cols[0].size == 0:
        raise TableError(f"table {name} has no records; re-run spiceinit attach=true")
    return names, np.stack(cols, axis=1)


def _keyword(table: TableLike, *names: str) -> Any:
    for key in names:
        if key in table.keywords:
            value = table.keywords[key]
            return value
    return None


def _number(value: Any, what: str, table_name: str) -> float:
    if isinstance(value, list | tuple):
        value = value[0] if value else None
    try:
        return float(value)
    except (TypeError, ValueError) as exc:
        raise TableError(f"table {table_name}: {what} = {value!r} is not a number") from exc


def _cache_range(
    table: TableLike, name: str, prefixes: Sequence[str]
) -> tuple[float, float, float]:
    for prefix in prefixes:
        start = _keyword(table, f"{prefix}TableStartTime")
        end = _keyword(table, f"{prefix}TableEndTime")
        size = _keyword(table, f"{prefix}TableOriginalSize")
        if start is not None and end is not None and size is not None:
            return (
                _number(start, f"{prefix}TableStartTime", name),
                _number(end, f"{prefix}TableEndTime", name),
                _number(size, f"{prefix}TableOriginalSize", name),
            )
    wanted = "/".join(f"{p}TableStartTime, EndTime, OriginalSize" for p in prefixes)
    raise TableError(
        f"table {name} holds a polynomial but no {wanted} keywords; re-run spiceinit or jigsaw"
    )


def read_position_table(table: TableLike, name: str = "InstrumentPosition") -> PositionStates:
    """Decode an InstrumentPosition / SunPosition table into tabulated J2000 states."""
    cache_type = str(_keyword(table, "CacheType") or "Linear")
    names, data = _columns(table, name)
    if cache_type.lower() == "polyfunction":
        if data.shape[1] != 3 or data.shape[0] < 2:
            raise TableError(
                f"table {name}: a PolyFunction table needs 3 fields and at least 2 records, "
                f"found {data.shape[1]} fields and {data.shape[0]} records"
            )
        base, scale, degree = data[-1]
        start, end, size = _cache_range(table, name, ("Spk",))
        coeffs = _effective_coefficients(data[:-1], degree, size)
        times = cache_times(start, end, size)
        pos, vel = evaluate_position_polynomial(coeffs, base, scale, times)
        return PositionStates(times, pos, vel if coeffs.shape[0] > 1 else None, "PolyFunction")
    if data.shape[1] == 7:
        return PositionStates(
            data[:, 6].copy(), data[:, 0:3].copy(), data[:, 3:6].copy(), cache_type
        )
    if data.shape[1] == 4:
        return PositionStates(data[:, 3].copy(), data[:, 0:3].copy(), None, cache_type)
    raise TableError(
        f"table {name} has {data.shape[1]} fields ({', '.join(names)}); a position table has "
        "4 or 7 (or 3 with CacheType = PolyFunction)"
    )


def _int_list(value: Any, what: str, table_name: str) -> list[int]:
    values = value if isinstance(value, list | tuple) else [value]
    try:
        return [int(v) for v in values]
    except (TypeError, ValueError) as exc:
        raise TableError(
            f"table {table_name}: {what} = {value!r} is not a list of integers"
        ) from exc


def read_rotation_table(
    table: TableLike, name: str = "InstrumentPointing", default_frame: int | None = None
) -> RotationStates:
    """Decode an InstrumentPointing / BodyRotation table into tabulated rotations.

    ``default_frame`` is the frame assumed when the table has no TimeDependentFrames
    (old cubes): ISIS then takes [frame, J2000].
    """
    tdf_value = _keyword(table, "TimeDependentFrames")
    if tdf_value is not None:
        tdf = _int_list(tdf_value, "TimeDependentFrames", name)
    elif default_frame is not None:
        tdf = [int(default_frame), J2000]
    else:
        raise TableError(f"table {name} has no TimeDependentFrames keyword; re-run spiceinit")
    constant_frames = None
    constant_rotation = None
    if _keyword(table, "ConstantRotation") is not None:
        try:
            rot = np.asarray(_keyword(table, "ConstantRotation"), dtype=float).ravel()
        except (TypeError, ValueError) as exc:
            raise TableError(f"table {name}: ConstantRotation is not a list of numbers") from exc
        if rot.size != 9:
            raise TableError(f"table {name}: ConstantRotation holds {rot.size} values, not 9")
        frames = _keyword(table, "ConstantFrames")
        if frames is None:
            raise TableError(f"table {name} has ConstantRotation but no ConstantFrames")
        constant_frames = _int_list(frames, "ConstantFrames", name)
        constant_rotation = rot.reshape(3, 3)

    names, data = _columns(table, name)
    av: np.ndarray | None
    if data.shape[1] == 3:
        if data.shape[0] < 2:
            raise TableError(f"table {name}: an Euler-polynomial table needs at least 2 records")
        base, scale, degree = data[-1]
        start, end, size = _cache_range(table, name, ("Ck", "Spk"))
        coeffs = _effective_coefficients(data[:-1], degree, size)
        times = cache_times(start, end, size)
        quats, av = evaluate_euler_polynomial(coeffs, base, scale, times)
        return RotationStates(
            times, quats, av if coeffs.shape[0] > 1 else None, tdf, constant_frames,
            constant_rotation,
        )
    if data.shape[1] == 8:
        quats, av, times = data[:, 0:4], data[:, 4:7], data[:, 7]
    elif data.shape[1] == 5:
        quats, av, times = data[:, 0:4], None, data[:, 4]
    else:
        raise TableError(
            f"table {name} has {data.shape[1]} fields ({', '.join(names)}); a rotation table has "
            "5 or 8 (or 3 for Euler-angle polynomials)"
        )
    return RotationStates(
        times.copy(), quats.copy(), None if av is None else av.copy(), tdf, constant_frames,
        constant_rotation,
    )


# --------------------------------------------------------------------------- ISD form


def _time_keys(prefix: str, times: np.ndarray) -> dict[str, Any]:
    """``<prefix>_table_start_time/end_time/original_size`` and ``ephemeris_times``."""
    return {
        f"{prefix}_table_start_time": float(times[0]),
        f"{prefix}_table_end_time": float(times[-1]),
        f"{prefix}_table_original_size": int(times.size),
        "ephemeris_times": times.tolist(),
    }


def position_isd(states: PositionStates) -> dict[str, Any]:
    """usgscsm ISD block for a position table (km, km/s, J2000).

    The ``spk_table_*`` keys describe the tabulated states as given (first time, last
    time, count), which is what ale writes and what ISIS reads back.
    """
    out = _time_keys("spk", states.times)
    out["positions"] = states.positions.tolist()
    if states.velocities is not None:
        out["velocities"] = states.velocities.tolist()
    out["reference_frame"] = J2000
    return out


def rotation_isd(states: RotationStates, *, always_constant: bool = False) -> dict[str, Any]:
    """usgscsm ISD block for a rotation table.

    Frame chains are reduced to their end frames, as ale's table-based path writes
    them: time_dependent_frames [first, last], constant_frames [first, last]. With
    ``always_constant`` (instrument pointing) a table without a constant rotation
    gets constant_frames [first time-dependent frame] and the identity.
    """
    tdf = states.time_dependent_frames
    out: dict[str, Any] = {
        "time_dependent_frames": [tdf[0], tdf[-1]] if len(tdf) > 1 else list(tdf),
        **_time_keys("ck", states.times),
        "quaternions": states.quaternions.tolist(),
    }
    if states.angular_velocities is not None:
        out["angular_velocities"] = states.angular_velocities.tolist()
    out["reference_frame"] = tdf[-1]
    if states.constant_frames is not None and states.constant_rotation is not None:
        cf = states.constant_frames
        out["constant_frames"] = [cf[0], cf[-1]] if len(cf) > 1 else list(cf)
        out["constant_rotation"] = states.constant_rotation.ravel().tolist()
    elif always_constant:
        out["constant_frames"] = [tdf[0]]
        out["constant_rotation"] = np.eye(3).ravel().tolist()
    return out
