"""SPICE table semantics: tabular and polynomial positions and rotations.

Synthetic tables have closed-form answers written here independently of the code
(rotation matrices spelled out element by element); the tabular forms are checked on
real spiceinit'd cubes against their raw table fields.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import need

from csm2map_core.cube.reader import open_cube
from csm2map_core.cube.writer import TableSpec, write_cube
from csm2map_core.errors import TableError
from csm2map_core.isd.quaternions import matrix_to_quaternion, quaternion_to_matrix
from csm2map_core.isd.spice_tables import (
    cache_times,
    euler_to_matrix,
    evaluate_euler_polynomial,
    position_isd,
    read_position_table,
    read_rotation_table,
    rotation_isd,
)


def table(fields: dict, **keywords) -> SimpleNamespace:
    return SimpleNamespace(fields={k: np.asarray(v, dtype=float) for k, v in fields.items()},
                           keywords=keywords)


def rz(a: float) -> np.ndarray:
    """NAIF frame rotation about z by a (vectors are expressed in the rotated frame)."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]])


# ----------------------------------------------------------------------------- rotations


def test_quaternion_matrix_known_and_round_trip():
    # A frame turned by +30 deg about z: SPICE quaternion (cos 15, 0, 0, -sin 15)
    # (q2m of (c, 0, 0, s) is the rotation of vectors by +2*15 deg; the frame matrix is
    # its transpose).
    h = math.radians(15)
    q = np.array([math.cos(h), 0.0, 0.0, -math.sin(h)])
    np.testing.assert_allclose(quaternion_to_matrix(q), rz(math.radians(30)), atol=1e-15)
    rng = np.random.default_rng(7)
    qs = rng.normal(size=(500, 4))
    qs /= np.linalg.norm(qs, axis=1, keepdims=True)
    qs[qs[:, 0] < 0] *= -1
    back = matrix_to_quaternion(quaternion_to_matrix(qs))
    np.testing.assert_allclose(back, qs, atol=1e-14)
    assert np.all(back[:, 0] >= 0)


def test_euler_to_matrix_is_eul2m_313():
    a1, a2, a3 = 0.3, -1.1, 2.0
    expected = rz(a3) @ rx(a2) @ rz(a1)
    np.testing.assert_allclose(euler_to_matrix(a1, a2, a3), expected, atol=1e-15)


@pytest.mark.parametrize(
    ("size", "count", "last"),
    [(5.0, 5, 14.0), (1.0, 1, 10.0), (2.5, 3, 10.0 + 2 * 4.0 / 1.5), (4097.0, 4097, 14.0)],
)
def test_cache_times_follow_isis_load_time_cache(size, count, last):
    # ISIS: et_i = start + i (end - start) / (size - 1) for every integer i < size.
    t = cache_times(10.0, 14.0, size)
    assert t.size == count
    assert t[0] == 10.0
    assert t[-1] == pytest.approx(last, abs=1e-12)


# ----------------------------------------------------------------------------- positions


def poly_position_table(degree: float, size: float) -> SimpleNamespace:
    # X = 1 + 2 t + 3 t^2, Y = -4 + 0.5 t, Z = 7 t^2 with t = (et - 100) / 8 (km)
    coeffs = np.array([[1.0, -4.0, 0.0], [2.0, 0.5, 0.0], [3.0, 0.0, 7.0]])
    rows = np.vstack([coeffs, [100.0, 8.0, degree]])
    return table(
        {"J2000SVX": rows[:, 0], "J2000SVY": rows[:, 1], "J2000SVZ": rows[:, 2]},
        CacheType="PolyFunction", SpkTableStartTime=92.0, SpkTableEndTime=108.0,
        SpkTableOriginalSize=size,
    )


def test_polyfunction_position_known_answer():
    states = read_position_table(poly_position_table(2.0, 5.0))
    np.testing.assert_allclose(states.times, [92.0, 96.0, 100.0, 104.0, 108.0])
    t = (states.times - 100.0) / 8.0
    np.testing.assert_allclose(states.positions[:, 0], 1 + 2 * t + 3 * t**2, rtol=1e-15)
    np.testing.assert_allclose(states.positions[:, 1], -4 + 0.5 * t, rtol=1e-15)
    np.testing.assert_allclose(states.positions[:, 2], 7 * t**2, atol=1e-15)
    # velocity = d/det = (d/dt) / timeScale, km/s
    np.testing.assert_allclose(states.velocities[:, 0], (2 + 6 * t) / 8.0, rtol=1e-15)
    np.testing.assert_allclose(states.velocities[:, 1], 0.5 / 8.0, rtol=1e-15)
    np.testing.assert_allclose(states.velocities[:, 2], 14 * t / 8.0, atol=1e-15)
    assert states.cache_type == "PolyFunction"
    block = position_isd(states)
    assert block["spk_table_original_size"] == 5 and block["reference_frame"] == 1


def test_polyfunction_size_two_forces_degree_one_like_isis():
    # ISIS SetPolynomialDegree: an original size of 2 means degree 1 whatever the table says.
    states = read_position_table(poly_position_table(2.0, 2.0))
    t = (states.times - 100.0) / 8.0
    np.testing.assert_allclose(states.positions[:, 0], 1 + 2 * t, rtol=1e-15)


def test_polyfunction_position_written_to_a_cube(tmp_path):
    spec = TableSpec(
        "InstrumentPosition",
        {k: v for k, v in poly_position_table(2.0, 5.0).fields.items()},
        {"CacheType": "PolyFunction", "SpkTableStartTime": 92.0, "SpkTableEndTime": 108.0,
         "SpkTableOriginalSize": 5.0},
    )
    path = write_cube(tmp_path / "poly.cub", np.zeros((2, 2), np.float32), tables=[spec])
    states = read_position_table(open_cube(path).table("InstrumentPosition"))
    t = (states.times - 100.0) / 8.0
    np.testing.assert_allclose(states.positions[:, 2], 7 * t**2, atol=1e-15)


def test_polyfunction_without_time_range_is_a_table_error():
    bad = poly_position_table(2.0, 5.0)
    del bad.keywords["SpkTableEndTime"]
    with pytest.raises(TableError, match="SpkTableStartTime"):
        read_position_table(bad, "InstrumentPosition")


def test_tabular_position_without_velocities():
    states = read_position_table(table(
        {"J2000X": [1.0, 2.0], "J2000Y": [3.0, 4.0], "J2000Z": [5.0, 6.0], "ET": [10.0, 11.0]}
    ))
    assert states.velocities is None
    np.testing.assert_array_equal(states.positions, [[1, 3, 5], [2, 4, 6]])
    assert "velocities" not in position_isd(states)


def test_position_table_with_wrong_field_count():
    with pytest.raises(TableError, match="4 or 7"):
        read_position_table(table({"A": [1.0], "B": [2.0]}), "SunPosition")


# ----------------------------------------------------------------------------- Euler


def euler_table(coeffs: np.ndarray, base: float, scale: float, degree: float, size: float,
                **extra) -> SimpleNamespace:
    rows = np.vstack([coeffs, [base, scale, degree]])
    return table(
        {"J2000Ang1": rows[:, 0], "J2000Ang2": rows[:, 1], "J2000Ang3": rows[:, 2]},
        TimeDependentFrames=[-1000, 1], CkTableStartTime=0.0, CkTableEndTime=10.0,
        CkTableOriginalSize=size, **extra,
    )


def test_euler_polynomial_spin_about_z_known_answer():
    # angle1 = 0.2 + 0.05 t rad with t = (et - 5) / 2.5; angles 2 and 3 fixed
    coeffs = np.array([[0.2, 0.4, -0.7], [0.05, 0.0, 0.0]])
    states = read_rotation_table(euler_table(coeffs, 5.0, 2.5, 1.0, 11.0))
    np.testing.assert_allclose(states.times, np.arange(11.0))
    for et, q, av in zip(states.times, states.quaternions, states.angular_velocities,
                         strict=True):
        a1 = 0.2 + 0.05 * (et - 5.0) / 2.5
        expected = rz(-0.7) @ rx(0.4) @ rz(a1)
        np.testing.assert_allclose(quaternion_to_matrix(q), expected, atol=1e-14)
        # A pure angle1 rate w spins the frame about its last rotation's z axis:
        # ISIS's av = (omega21, omega02, omega10) of omega = dCJ^T CJ gives w times the
        # J2000 z axis.
        np.testing.assert_allclose(av, [0.0, 0.0, 0.05 / 2.5], atol=1e-15)
    assert states.time_dependent_frames == [-1000, 1]


def test_euler_polynomial_angular_velocity_matches_finite_difference():
    coeffs = np.array([[0.3, -0.2, 1.0], [0.01, 0.02, -0.03], [1e-3, -2e-3, 5e-4]])
    t = np.array([3.0, 4.5])
    _, av = evaluate_euler_polynomial(coeffs, 4.0, 10.0, t)
    h = 1e-3
    for i, ti in enumerate(t):
        mats = [quaternion_to_matrix(evaluate_euler_polynomial(coeffs, 4.0, 10.0,
                                                               np.array([ti + d]))[0][0])
                for d in (-h, 0.0, h)]
        omega = ((mats[2] - mats[0]) / (2 * h)).T @ mats[1]
        np.testing.assert_allclose(av[i], [omega[2, 1], omega[0, 2], omega[1, 0]], atol=1e-9)


def test_euler_polynomial_single_epoch_is_degree_zero():
    coeffs = np.array([[0.1, 0.2, 0.3], [5.0, 5.0, 5.0]])
    states = read_rotation_table(euler_table(coeffs, 0.0, 1.0, 1.0, 1.0))
    assert states.times.tolist() == [0.0]
    np.testing.assert_allclose(quaternion_to_matrix(states.quaternions[0]),
                               rz(0.3) @ rx(0.2) @ rz(0.1), atol=1e-15)
    assert states.angular_velocities is None


def test_rotation_table_without_frames_uses_default_frame():
    t = table({"J2000Q0": [1.0], "J2000Q1": [0.0], "J2000Q2": [0.0], "J2000Q3": [0.0],
               "ET": [5.0]})
    states = read_rotation_table(t, "InstrumentPointing", default_frame=-77001)
    assert states.time_dependent_frames == [-77001, 1]
    assert states.angular_velocities is None
    block = rotation_isd(states, always_constant=True)
    assert block["constant_frames"] == [-77001]
    assert block["constant_rotation"] == np.eye(3).ravel().tolist()
    with pytest.raises(TableError, match="TimeDependentFrames"):
        read_rotation_table(t, "BodyRotation")


def test_rotation_table_with_wrong_field_count():
    with pytest.raises(TableError, match="5 or 8"):
        read_rotation_table(table({"A": [1.0], "B": [1.0], "C": [1.0], "D": [1.0]},
                                  TimeDependentFrames=[1]), "BodyRotation")


# ----------------------------------------------------------------------------- real cubes


def test_ctx_tables_with_velocities_and_constant_rotation(data_dir):
    cube = open_cube(need(data_dir / "ctx" / "B10_013341_1010_XN_79S172W.cub"))
    raw = cube.table("InstrumentPointing")
    states = read_rotation_table(raw)
    np.testing.assert_array_equal(states.quaternions[:, 0], raw.fields["J2000Q0"])
    np.testing.assert_array_equal(states.angular_velocities[:, 2], raw.fields["AV3"])
    np.testing.assert_array_equal(states.times, raw.fields["ET"])
    assert states.time_dependent_frames == [-74000, -74900, 1]
    assert states.constant_frames == [-74021, -74020, -74699, -74690, -74000]
    rot = states.constant_rotation
    assert rot[0, 2] == pytest.approx(9.37021451059404e-04, rel=1e-14)
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
    block = rotation_isd(states, always_constant=True)
    # ale's table path keeps only the end frames of each chain
    assert block["time_dependent_frames"] == [-74000, 1]
    assert block["constant_frames"] == [-74021, -74000]

    pos = read_position_table(cube.table("InstrumentPosition"))
    raw_pos = cube.table("InstrumentPosition")
    np.testing.assert_array_equal(pos.velocities[:, 1], raw_pos.fields["J2000YV"])
    assert pos.cache_type == "Linear"
    hermite = read_position_table(
        open_cube(need(data_dir / "ctx" / "ctxTestImage.cub")).table("InstrumentPosition"))
    assert hermite.cache_type == "HermiteSpline" and hermite.times.size == 3


@pytest.mark.parametrize("name", ["e0902065.cal.sub.cub", "E1701676.reduce.cub"])
def test_tabular_rotations_without_angular_velocities(data_dir, name):
    # ISIS 3.1 cubes: no TimeDependentFrames either, so ISIS assumes [frame, J2000]
    cube = open_cube(need(data_dir / "formats" / name))
    frames = {"InstrumentPointing": cube.group("Kernels")["NaifFrameCode"], "BodyRotation": 10014}
    for table_name, frame in frames.items():
        raw = cube.table(table_name)
        states = read_rotation_table(raw, table_name, default_frame=frame)
        assert states.time_dependent_frames == [frame, 1]
        assert states.angular_velocities is None
        assert "angular_velocities" not in rotation_isd(states)
        np.testing.assert_array_equal(states.quaternions[:, 3], raw.fields["J2000Q3"])
        norms = np.linalg.norm(states.quaternions, axis=1)
        np.testing.assert_allclose(norms, 1.0, atol=1e-9)
    pos = read_position_table(cube.table("InstrumentPosition"))
    assert pos.velocities is not None and pos.times.size == cube.table("InstrumentPosition").records
