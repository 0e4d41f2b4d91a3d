"""Distortion models forward/inverse, interpolation kernels and the usgscsm backend."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from csm2map_core.camera.distortion import Distortion, distortion_from_isd
from csm2map_core.camera.interpolation import (
    hermite_resample,
    lagrange_uniform,
    quat_multiply,
    slerp_series,
)
from csm2map_core.camera.isd_access import IsdReader
from csm2map_core.errors import BackendUnavailableError, IsdError
from csm2map_core.isd.quaternions import matrix_to_quaternion, quaternion_to_matrix

MODELS = {
    "radial": {"radial": {"coefficients": [-0.0073, 2.8e-05, 1.3e-08]}},
    "transverse": {"transverse": {
        "x": [0.0, 1.0018, 0.0, 0.0, -5.1e-4, 0.0, 1.0e-5, 0.0, 1.0e-5, 0.0],
        "y": [0.0, 0.0, 1.0, 9.1e-4, 0.0, 3.6e-4, 0.0, 1.0e-5, 0.0, 1.0e-5]}},
    "kaguyalism": {"kaguyalism": {
        "x": [-9.6e-4, 9.8e-4, 8.6e-6, -3.7e-6], "y": [-1.4e-3, 1.4e-5, 2.7e-6, -6.2e-6],
        "boresight_x": -0.0725, "boresight_y": 0.0214}},
    "dawnfc": {"dawnfc": {"coefficients": [9.2e-06]}},
    "lrolrocnac": {"lrolrocnac": {"coefficients": [1.81e-05]}},
    "cahvor": {"cahvor": {"coefficients": [1e-4, 2e-5, 0.0, 0.1, -0.2]}},
    "radtan": {"radtan": {"coefficients": [0.01, -0.002, 1e-4, -2e-4, 1e-4]}},
}


def _model(name: str) -> Distortion:
    return distortion_from_isd(IsdReader({"optical_distortion": MODELS[name]}, "t.json"))


@pytest.mark.parametrize("name", sorted(MODELS))
def test_apply_inverts_remove(name):
    d = _model(name)
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-15, 15, (2, 2000))
    ux, uy = d.remove(x, y, 100.0)
    dx, dy = d.apply(ux, uy, 100.0)
    tol = 1.5e-6 if name == "dawnfc" else 1e-10  # usgscsm's 1e-6 mm stopping rule
    assert np.nanmax(np.hypot(dx - x, dy - y)) < tol
    assert np.all(np.isfinite(dx))


def test_radial_is_usgscsm_form():
    d = _model("radial")
    x, y = 10.0, -5.0
    rr = x * x + y * y
    dr = -0.0073 + rr * (2.8e-05 + rr * 1.3e-08)
    ux, uy = d.remove(x, y, 1.0)
    np.testing.assert_allclose([ux, uy], [x * (1 - dr), y * (1 - dr)], rtol=1e-15)


def test_short_radial_coefficients_are_padded():
    d = distortion_from_isd(IsdReader({"optical_distortion": {"radial": {
        "coefficients": [-2.5e-5]}}}))
    np.testing.assert_allclose(d.remove(3.0, 4.0, 1.0), [3.0 * (1 + 2.5e-5), 4 * (1 + 2.5e-5)])


def test_lrolrocnac_form():
    d = _model("lrolrocnac")
    ux, uy = d.remove(1.0, 10.0, 1.0)
    assert ux == 1.0 and uy == pytest.approx(10.0 / (1 + 1.81e-5 * 100))


def test_bad_distortion_blocks():
    with pytest.raises(IsdError, match="optical_distortion"):
        distortion_from_isd(IsdReader({"optical_distortion": {}}, "x.json"))
    with pytest.raises(IsdError, match="radtan.coefficients"):
        distortion_from_isd(IsdReader({"optical_distortion": {"radtan": {
            "coefficients": [1.0]}}}))
    with pytest.raises(IsdError, match="kaguyalism.boresight_x"):
        distortion_from_isd(IsdReader({"optical_distortion": {"kaguyalism": {
            "x": [0, 0, 0, 0], "y": [0, 0, 0, 0]}}}))


# ----------------------------------------------------------------- interpolation


def test_lagrange_is_exact_for_degree_7_and_uses_lower_orders_at_ends():
    t = np.arange(20) * 0.5 + 3.0
    f = lambda x: 1 + x - 0.3 * x**3 + 0.01 * x**7  # noqa: E731
    vals = f(t)[:, None]
    mid = np.array([7.3, 8.1])
    np.testing.assert_allclose(lagrange_uniform(vals, 3.0, 0.5, mid)[:, 0], f(mid), rtol=1e-12)
    # order 2 (linear) next to the first node: a cubic is not reproduced there
    edge = np.array([3.2])
    linear = vals[0, 0] + (vals[1, 0] - vals[0, 0]) * 0.4
    np.testing.assert_allclose(lagrange_uniform(vals, 3.0, 0.5, edge)[0, 0], linear)


@settings(max_examples=30, deadline=None)
@given(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(-3.0, 3.0))
def test_quaternion_matrix_round_trip(a, b, c):
    q = np.array([1.0, a, b, c])
    q /= np.linalg.norm(q)
    m = quaternion_to_matrix(q)
    np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-12)
    q2 = matrix_to_quaternion(m)
    np.testing.assert_allclose(np.abs(q2 @ q), 1.0, atol=1e-12)
    # the Hamilton product composes the matrices
    np.testing.assert_allclose(quaternion_to_matrix(quat_multiply(q, q2)), m @ m, atol=1e-12)


def test_slerp_midpoint_is_half_angle():
    q0 = np.array([1.0, 0.0, 0.0, 0.0])
    ang = 0.4
    q1 = np.array([np.cos(ang / 2), 0.0, 0.0, np.sin(ang / 2)])
    mid = slerp_series(np.array([0.0, 1.0]), np.stack([q0, q1]), np.array([0.5, 1.5]))
    np.testing.assert_allclose(mid[0], [np.cos(ang / 4), 0, 0, np.sin(ang / 4)], atol=1e-15)
    # extrapolation continues the rotation
    np.testing.assert_allclose(mid[1], [np.cos(ang * 0.75), 0, 0, np.sin(ang * 0.75)],
                               atol=1e-15)


def test_hermite_reproduces_cubic_motion():
    t = np.array([0.0, 2.0, 5.0])
    pos = np.column_stack([t**3, t, np.zeros(3)])
    vel = np.column_stack([3 * t**2, np.ones(3), np.zeros(3)])
    tt = np.array([0.7, 3.3])
    np.testing.assert_allclose(hermite_resample(t, pos, vel, tt)[:, 0], tt**3, rtol=1e-12)


# ------------------------------------------------------------------ usgscsm backend


def test_usgscsm_backend_unavailable_or_matches_native():
    from conftest import data_root, need

    from csm2map_core.camera import sensor_from_isd

    path = need(data_root() / "isds" / "orbitalLineScan.json")
    try:
        import csmapi  # noqa: F401
        import usgscsm  # noqa: F401
    except ImportError:
        with pytest.raises(BackendUnavailableError, match="csmapi|usgscsm"):
            sensor_from_isd(path, backend="usgscsm")
        pytest.skip("csmapi/usgscsm not importable")
    ref = sensor_from_isd(path, backend="usgscsm")
    nat = sensor_from_isd(path)
    ll, ss = np.meshgrid(np.linspace(0, 16, 5), np.linspace(0, 16, 5))
    np.testing.assert_allclose(ref.image_to_ground(ll, ss), nat.image_to_ground(ll, ss),
                               atol=1e-3)
