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
    "themisir": {"themisir": {"k": 0.992389, "alpha1": 0.00447623, "alpha2": 0.00107556}},
    "lunarorbiter": {"lunarorbiter": {  # LO3 HRC (lo02.ti), OD_K given in the block
        "perspective_x": -3e-06, "perspective_y": 8e-07, "center_point_x": -1.11,
        "center_point_y": 0.3, "coefficients": [0.00027963, -2.869e-08]}},
    "chandrayaan1m3": {"chandrayaan1m3": {  # m3Addendum005.ti, PP moved off the origin
        "principal_point": [0.1, -0.2],
        "coefficients": [0.000379921103637315, 0.000213226448051461, -4.01862878758592e-08],
        "decentering": [0.004047, -5e-06]}},
    "kaguyami": {"kaguyami": {  # SEL_MI_V01.TI, MI-NIR1 (4 terms)
        "x": [-9.0474e-4, -2.4390e-3, -2.5248e-5, 2.8753e-5],
        "y": [-1.7747e-4, 2.4504e-3, 1.0338e-4, -4.7280e-5],
        "boresight_x": -1.5114, "boresight_y": -0.0084}},
}


def _model(name: str) -> Distortion:
    return distortion_from_isd(IsdReader({"optical_distortion": MODELS[name]}, "t.json"))


@pytest.mark.parametrize("name", sorted(MODELS))
def test_apply_inverts_remove(name):
    d = _model(name)
    # ISIS's own undistorted -> distorted maps that are not the inverse (docs/distortion.md):
    # LoHigh's closed-form approximation, M3's fixed point about the origin (pp = (0.1, -0.2))
    assert d.exact_inverse == (name not in ("lunarorbiter", "chandrayaan1m3"))
    if not d.exact_inverse:
        return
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


# ----------------------------------------------- ISIS-defined models (not in usgscsm)

# New Horizons MVIC, INS-98900_DISTORTION_COEF_X / _Y of mvicAddendum004.ti
MVIC_X = [-2.184e-05, 0.00032911, -2.43e-06, 7.444e-05, -0.00019201, -2.18e-06, 6.86e-06,
          -5.02e-06, -0.0014441, 6.62e-06, -1.94e-06, 5.37e-06, -8.43e-06, 2.01e-06, -2.89e-06,
          -1.53e-06, -2.09e-06, -6.7e-07, -4.9e-06, -0.00012455]
MVIC_Y = [0.0019459, 0.0016936, 1.1e-05, -3.5e-05, 0.0060964, -4.3e-05, 4e-06, -0.002871,
          -0.001149, -5.1e-05, 0.000336, -0.000414, -0.000388, -0.001225, 0.000373, 0.000415,
          4.5e-05, 0.000113, -0.0006, 0.000409]


def _legendre(x=None, y=None, line=False, lines=128, **extra) -> Distortion:
    """An MVIC-like legendre model: 5000 x ``lines`` pixels of 0.013 mm (hx = 32.5 mm)."""
    block = {"x_coefficients": x if x is not None else [0.0] * 20,
             "y_coefficients": y if y is not None else [0.0] * 20, **extra}
    return distortion_from_isd(IsdReader({
        "optical_distortion": {"legendre": block},
        "name_model": "USGS_ASTRO_LINE_SCANNER_SENSOR_MODEL" if line
        else "USGS_ASTRO_FRAME_SENSOR_MODEL",
        "focal2pixel_samples": [0.0, -1 / 0.013, 0.0], "focal2pixel_lines": [0.0, 0.0, 1 / 0.013],
        "image_samples": 5000, "image_lines": lines}))


def _one(i, v=1.0):
    c = [0.0] * 20
    c[i] = v
    return c


def test_themisir_closed_form():
    # ThemisIrDistortionMap: distorted = (k x, y (1 + a1) + a2 y^2)
    d = distortion_from_isd(IsdReader({"optical_distortion": {"themisir": {
        "k": 0.99, "alpha1": 0.004, "alpha2": 0.001}}}))
    np.testing.assert_allclose(d.apply(10.0, 2.0, 1.0), [9.9, 2.012], rtol=0, atol=1e-15)
    # the root of 0.001 y^2 + 1.004 y = 2.012: sqrt(1.004^2 + 0.008048) = 1.008
    np.testing.assert_allclose(d.remove(9.9, 2.012, 1.0), [10.0, 2.0], rtol=0, atol=1e-14)


def test_chandrayaan1m3_closed_form():
    # Chandrayaan1M3DistortionMap::SetFocalPlane: u = d + (d - pp) dr + decentering
    pp, k, p = (0.1, -0.2), (1e-3, 1e-4, 2e-6), (1e-3, 2e-3)
    d = distortion_from_isd(IsdReader({"optical_distortion": {"chandrayaan1m3": {
        "principal_point": list(pp), "coefficients": list(k), "decentering": list(p)}}}))
    x, y = 1.0 - pp[0], 2.0 - pp[1]  # 0.9, 2.2
    rr = x * x + y * y
    dr = k[0] + k[1] * rr + k[2] * rr * rr
    want = (1.0 + x * dr + p[0] * (rr + 2 * x * x) + 2 * p[1] * x * y,
            2.0 + y * dr + 2 * p[0] * x * y + p[1] * (rr + 2 * y * y))
    np.testing.assert_allclose(d.remove(1.0, 2.0, 1.0), want, rtol=0, atol=1e-15)
    # SetUndistortedFocalPlane: the fixed point t = u - terms(t) about the origin, d = t + pp
    # (ISIS's; the inverse of SetFocalPlane only where pp = 0)
    t = np.array(d.apply(*want, 1.0)) - pp
    rr = t @ t
    dr = k[0] + k[1] * rr + k[2] * rr * rr
    terms = (t[0] * dr + p[0] * (rr + 2 * t[0] ** 2) + 2 * p[1] * t[0] * t[1],
             t[1] * dr + 2 * p[0] * t[0] * t[1] + p[1] * (rr + 2 * t[1] ** 2))
    np.testing.assert_allclose(t + terms, want, rtol=0, atol=1e-13)
    centred = distortion_from_isd(IsdReader({"optical_distortion": {"chandrayaan1m3": {
        "principal_point": [0.0, 0.0], "coefficients": list(k), "decentering": list(p)}}}))
    assert centred.exact_inverse
    np.testing.assert_allclose(centred.apply(*centred.remove(1.0, 2.0, 1.0), 1.0), [1.0, 2.0],
                               rtol=0, atol=1e-13)


def test_kaguyami_is_a_polynomial_in_y_not_r():
    # KaguyaMiCameraDistortionMap (VIS, 3 terms): u = d + (bx + P_x(y), by + P_y(y))
    block = {"x": [1e-3, 2e-3, 3e-4], "y": [-1e-3, 4e-3, -2e-4], "boresight_x": 0.5,
             "boresight_y": -0.1}
    mi = distortion_from_isd(IsdReader({"optical_distortion": {"kaguyami": block}}))
    for y in (3.0, -3.0):
        want = (0.2 + 0.5 + 1e-3 + 2e-3 * y + 3e-4 * y * y,
                y - 0.1 - 1e-3 + 4e-3 * y - 2e-4 * y * y)
        np.testing.assert_allclose(mi.remove(0.2, y, 1.0), want, rtol=0, atol=1e-15)
    lism = distortion_from_isd(IsdReader({"optical_distortion": {"kaguyalism": {
        **block, "x": block["x"] + [0.0], "y": block["y"] + [0.0]}}}))
    # usgscsm's kaguyalism takes the same terms in r: equal for y > 0 (x = 0), not below
    np.testing.assert_allclose(lism.remove(0.0, 3.0, 1.0), mi.remove(0.0, 3.0, 1.0),
                               rtol=0, atol=1e-15)
    assert abs(lism.remove(0.0, -3.0, 1.0)[0] - mi.remove(0.0, -3.0, 1.0)[0]) > 0.01


def test_lunarorbiter_closed_form():
    # LoHighDistortionMap: p = d (1 + px x + py y), u = p - (k0 + k1 r^2)(p - c)
    def lo(px, py, x0, y0, k0, k1):
        return distortion_from_isd(IsdReader({"optical_distortion": {"lunarorbiter": {
            "perspective_x": px, "perspective_y": py, "center_point_x": x0,
            "center_point_y": y0, "coefficients": [k0, k1]}}}))
    # radial only: r^2 = 25, dr/r = 1e-3 + 2.5e-4
    np.testing.assert_allclose(lo(0, 0, 0, 0, 1e-3, 1e-5).remove(3.0, 4.0, 1.0),
                               [3 * (1 - 1.25e-3), 4 * (1 - 1.25e-3)], rtol=0, atol=1e-15)
    # perspective 1 + 0.002 + 0.006 -> p = (2.016, 3.024); 1 % of p - (1, 1) taken off
    np.testing.assert_allclose(lo(1e-3, 2e-3, 1, 1, 0.01, 0).remove(2.0, 3.0, 1.0),
                               [2.00584, 3.00376], rtol=0, atol=1e-14)
    # within 1e-3 mm of the point of symmetry ISIS skips the radial term
    np.testing.assert_array_equal(lo(0, 0, 1, 1, 0.01, 0).remove(1.0005, 1.0, 1.0),
                                  [1.0005, 1.0])


def test_lunarorbiter_od_k_from_naif_keywords():
    isd = {"optical_distortion": {"lunarorbiter": {
        "perspective_x": -3e-06, "perspective_y": 8e-07, "center_point_x": -1.11,
        "center_point_y": 0.3}},
        "naif_keywords": {"INS-533001_PERSPECTIVE_FACTORS": [-3e-06, 8e-07],
                          "INS-533001_OD_K": [0.00027963, -2.869e-08, 0.0],
                          "INS-533002_PERSPECTIVE_FACTORS": [1e-6, 0.0],
                          "INS-533002_OD_K": [9.0, 9.0, 9.0]}}
    d = distortion_from_isd(IsdReader(isd))
    np.testing.assert_array_equal(d.coeffs[:6], [-3e-06, 8e-07, -1.11, 0.3, 0.00027963,
                                                 -2.869e-08])
    del isd["naif_keywords"]["INS-533001_OD_K"]
    with pytest.raises(IsdError, match="lunarorbiter.coefficients"):
        distortion_from_isd(IsdReader(isd))


def test_legendre_polynomials_match_numpy():
    from numpy.polynomial import legendre as npleg

    from csm2map_core.camera.isis_distortion import _legendre

    for t in np.linspace(-1, 1, 11):
        np.testing.assert_allclose(_legendre(t), [npleg.legval(t, _one(n)) for n in range(1, 6)],
                                   rtol=0, atol=1e-15)


def test_legendre_frame_closed_form():
    # NewHorizonsMvicFrameCameraDistortionMap: s = -d / h, u = -(s + delta(s)) h,
    # h = (32.5, 0.832) mm for 5000 x 128 pixels of 0.013 mm
    np.testing.assert_allclose(_legendre(x=_one(1, 1e-3)).remove(10.0, 0.3, 1.0),
                               [10.01, 0.3], rtol=0, atol=1e-14)  # a P1(x): u = x (1 + a)
    np.testing.assert_allclose(_legendre(y=_one(0, 1e-2)).remove(10.0, 0.3, 1.0),
                               [10.0, 0.303], rtol=0, atol=1e-14)  # b P1(y): u = y (1 + b)
    # a P2(x) at x = 0: delta = -a / 2, u = a h / 2
    np.testing.assert_allclose(_legendre(x=_one(4, 2e-3)).remove(0.0, 0.0, 1.0),
                               [0.0325, 0.0], rtol=0, atol=1e-15)
    # b P3(x) P1(y) at s = (-0.5, -0.5): P3 = 0.4375, P1 = -0.5, u_y = (0.5 + 0.21875 b) hy
    np.testing.assert_allclose(_legendre(y=_one(12, 1e-2)).remove(16.25, 0.416, 1.0),
                               [16.25, 0.416 + 0.832 * 0.0021875], rtol=0, atol=1e-15)
    # off the detector: the identity
    np.testing.assert_array_equal(_legendre(x=_one(1, 1e-3)).remove(33.0, 0.1, 1.0),
                                  [33.0, 0.1])
    np.testing.assert_array_equal(_legendre(x=_one(1, 1e-3)).remove(3.0, 0.9, 1.0), [3.0, 0.9])


def test_legendre_line_scanner_closed_form():
    # NewHorizonsMvicTdiCameraDistortionMap: y_s = 0, y unchanged, only |x| > hx is off
    d = _legendre(x=_one(0, 1e-3), y=_one(0, 1e-2), line=True)
    np.testing.assert_array_equal(d.remove(10.0, 0.9, 1.0), [10.0, 0.9])  # P1(0) = 0
    d = _legendre(x=_one(4, 2e-3), line=True)
    np.testing.assert_allclose(d.remove(0.0, 5.0, 1.0), [0.0325, 5.0], rtol=0, atol=1e-15)
    # residuals in the detector sample s = 2500.5 - x / 0.013 (the first terms unused)
    d = _legendre(line=True, residual_col_coefficients=[9, 1e-3, 0, 0, 0, 0],
                  residual_row_coefficients=[9, 0, 1e-8, 0, 0, 0])
    np.testing.assert_allclose(d.remove(0.0, 0.0, 1.0),
                               [-0.013 * 1e-3 * 2500.5, 0.013 * 1e-8 * 2500.5**2],
                               rtol=1e-14, atol=0)
    with pytest.raises(IsdError, match="residual_col_coefficients"):
        _legendre(residual_col_coefficients=[0] * 6)


@pytest.mark.parametrize("line", [False, True])
def test_legendre_mvic_round_trip_to_1e9_mm(line):
    d = _legendre(MVIC_X, MVIC_Y, line=line)
    x, y = np.meshgrid(np.linspace(-32.5, 32.5, 101), np.linspace(-0.832, 0.832, 11))
    ux, uy = d.remove(x, y, 657.5)
    bx, by = d.apply(ux, uy, 657.5)
    assert np.max(np.hypot(bx - x, by - y)) <= 1e-9
    fx, fy = d.remove(*d.apply(ux, uy, 657.5), 657.5)
    assert np.max(np.hypot(fx - ux, fy - uy)) <= 1e-9
    # off the detector both ways are the identity
    np.testing.assert_array_equal(d.apply(40.0, 0.5, 657.5), [40.0, 0.5])


def test_lrowac_closed_form_and_round_trip():
    # LroWideAngleCameraDistortionMap::SetFocalPlane: u = d (1 + k1 r^2 + k2 r^4 + k3 r^6),
    # the UV filter 1 OD_K of lro_instrumentAddendum_v04.ti (-85641)
    k = [0.0258245827515546, 4.6613948359223396e-05, 0.000144650735580122]
    d = distortion_from_isd(IsdReader({"optical_distortion": {"lrowac": {"coefficients": k}}}))
    x, y = np.meshgrid(np.linspace(-4.6, 4.6, 41), np.linspace(-2.0, 2.0, 21))
    ux, uy = d.remove(x, y, 4.669)
    rr = x * x + y * y
    dr = 1.0 + k[0] * rr + k[1] * rr**2 + k[2] * rr**3
    np.testing.assert_allclose(ux, x * dr, rtol=1e-14, atol=0)
    np.testing.assert_allclose(uy, y * dr, rtol=1e-14, atol=0)
    bx, by = d.apply(ux, uy, 4.669)
    assert np.max(np.hypot(bx - x, by - y)) <= 1e-12
    with pytest.raises(IsdError, match="lrowac.coefficients"):
        distortion_from_isd(IsdReader({"optical_distortion": {"lrowac": {"coefficients": [1]}}}))
