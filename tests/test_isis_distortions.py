"""ISIS's distortion maps (camera/isis_distortion.py) against the formulas of their ISIS
source files written out in numpy: CaSSIS, OSIRIS-REx MapCam, Apollo Metric, Clementine
UVVIS, LORRI, Lunar Orbiter, Hayabusa2 ONC, MOC WA, THEMIS VIS (the reseau map:
tests/test_isis_reseau.py)."""

from __future__ import annotations

import numpy as np
import pytest

from csm2map_core.camera.distortion import distortion_from_isd
from csm2map_core.camera.isd_access import IsdReader
from csm2map_core.errors import IsdError

# TGO CaSSIS IK values as the cubes of instruments/cubes carry them (INS-143400_OD_A*)
CORR = [[0.0037613053094827, -0.013415415606581, -1.86749521007237e-05, 1.0002135268184,
         -0.000432362371703953, -0.000948065735350123],
        [9.9842559363676e-05, 0.0037354370795816, -0.013329991887393, -0.000215311328389359,
         0.99529601553729, -0.018354271771078],
        [-3.13320167004204e-05, -7.35655125749807e-06, -1.57664245066771e-05,
         0.0037354946543915, -0.014167194693093, 1.0]]
DIST = [[0.0021365879556062, -0.007117857650642, 1.10355974742147e-05, 0.57360718262538,
         0.000250884350194894, 0.000550623913037132],
        [-5.69725741015406e-05, 0.0021515590567915, -0.0071639299176719, 0.000124152787728634,
         0.57645954439243, 0.010576940564854],
        [1.78250771483506e-05, 4.24592743471094e-06, 9.51220699036653e-06, 0.0021515842542074,
         -0.0066835595774833, 0.57374154097161]]


def _model(block: dict, **isd) -> object:
    return distortion_from_isd(IsdReader({"optical_distortion": block, **isd}))


def _chi(x, y):
    return np.stack([x * x, x * y, y * y, x, y, np.ones_like(x)])


def test_cassis_is_isis_rational_pair():
    model = _model({"cassis": {"correction": CORR, "distortion": DIST, "half_width": 10.44,
                               "half_height": 10.44}})
    x = np.array([0.0, 3.0, -6.0, 9.9, 12.0])
    y = np.array([0.0, -2.0, 5.0, 9.9, 0.5])
    ux, uy = model.remove(x, y, 880.0)
    chi = _chi(x, y)
    a = np.array(CORR)
    inside = (np.abs(x) <= 10.44) & (np.abs(y) <= 10.44)
    assert np.allclose(ux[inside], (a[0] @ chi / (a[2] @ chi))[inside], rtol=0, atol=1e-14)
    assert np.allclose(uy[inside], (a[1] @ chi / (a[2] @ chi))[inside], rtol=0, atol=1e-14)
    assert (ux[~inside], uy[~inside]) == (x[~inside], y[~inside])  # identity off the CCD
    dx, dy = model.apply(x, y, 880.0)
    b = np.array(DIST)
    assert np.allclose(dx[inside], (b[0] @ chi / (b[2] @ chi))[inside], rtol=0, atol=1e-14)
    # the two fits invert each other to ~1e-3 px (10 um pixels) across the detector
    bx, by = model.apply(ux, uy, 880.0)
    assert np.max(np.hypot(bx - x, by - y)[inside]) / 0.01 < 0.02


def test_ocams_is_isis_offset_radial_polynomial():
    k = [2.21e-05, 0.000171, 5.96e-05, 0.0, 0.0]
    x0, y0 = -0.5287, -0.22355
    model = _model({"ocams": {"coefficients": k, "center_x": x0, "center_y": y0}})
    ux = np.array([0.0, 2.0, -4.0, 3.5])
    uy = np.array([0.0, -3.0, 1.0, 3.5])
    r = np.hypot(ux - x0, uy - y0)
    dr = k[0] + k[1] * r + k[2] * r ** 2 + k[3] * r ** 3 + k[4] * r ** 4
    dx, dy = model.apply(ux, uy, 125.2)
    assert np.allclose(dx, ux + dr * (ux - x0), rtol=0, atol=1e-15)
    assert np.allclose(dy, uy + dr * (uy - y0), rtol=0, atol=1e-15)
    bx, by = model.remove(dx, dy, 125.2)  # ISIS iterates this to 1e-6 mm; we to 1e-13
    assert np.max(np.hypot(bx - ux, by - uy)) < 1e-12


def test_cassis_block_needs_three_rows_of_six():
    with pytest.raises(IsdError, match="correction"):
        _model({"cassis": {"correction": CORR[:2], "distortion": DIST, "half_width": 10.44,
                           "half_height": 10.44}})


# ---------------------------------------------------------------------------------------
# The maps ISIS defines and usgscsm does not hold, each against its ISIS source file's
# formula written out here (isis/src/.../*DistortionMap.cpp; docs/distortion.md): a grid
# over the detector, both directions, and the round trip where ISIS's pair is an inverse.
# Where ISIS iterates, its loop is run as written (its own start and update) until it
# stops moving; ISIS itself stops at 1e-6 mm (or 1e-6 px), within 1e-6 px of that point.


def _grid(half_x, half_y, n=41):
    x, y = np.meshgrid(np.linspace(-half_x, half_x, n), np.linspace(-half_y, half_y, n))
    return x.ravel(), y.ravel()


def _fixed_point(step, ux, uy, iterations=200):
    """ISIS's SetUndistortedFocalPlane loops: (xt, yt) <- step(xt, yt) from (ux, uy)."""
    xt, yt = np.array(ux, float), np.array(uy, float)
    for _ in range(iterations):
        xt, yt = step(xt, yt)
    return xt, yt


def _px(dx, dy, pitch):
    return float(np.max(np.hypot(dx, dy)) / pitch)


# AS15-M-1450's IK (apollo15_metric_v01.ti): PP, OD_K, DECENTER (j1, j2, t0); 5 um pixels
APOLLO = {"principal_point": [-0.006, -0.002],
          "coefficients": [-0.13361854e-5, 0.52261757e-9, -0.50728336e-13],
          "decentering": [-0.54958195e-6, -0.46089420e-10, 2.9659070]}


def test_apollometric_is_isis_map():
    d = _model({"apollometric": APOLLO})
    (xp, yp), (k1, k2, k3), (j1, j2, t0) = (APOLLO[k] for k in APOLLO)
    dx, dy = _grid(64.5, 63.4)  # the 25798 x 25356 scan at 5 um
    x, y = dx - xp, dy - yp
    rr = x * x + y * y
    dr = 1 + k1 * rr + k2 * rr ** 2 + k3 * rr ** 3
    dt = j1 * rr + j2 * rr ** 2
    ux, uy = d.remove(dx, dy, 76.054)  # SetFocalPlane: about PP, PP not added back
    assert _px(ux - (dr * x - dt * np.sin(t0)), uy - (dr * y + dt * np.cos(t0)), 0.005) < 1e-9
    assert _px(ux - dx, uy - dy, 0.005) > 50  # pixel-level and more at the corners

    def step(xt, yt):  # SetUndistortedFocalPlane's loop
        rr = xt * xt + yt * yt
        dr = k1 * rr + k2 * rr ** 2 + k3 * rr ** 3
        dt = j1 * rr + j2 * rr ** 2
        return ux - (xt * dr - dt * np.sin(t0)), uy - (yt * dr + dt * np.cos(t0))

    xt, yt = _fixed_point(step, ux, uy)
    bx, by = d.apply(ux, uy, 76.054)
    assert _px(bx - (xt + xp), by - (yt + yp), 0.005) < 1e-6
    assert _px(bx - dx, by - dy, 0.005) <= 1e-9  # ISIS's pair is an inverse


# LUA3107H.161's IK (clem_uvvis_beta_ik_v04.ti, INS-40021): 23 um pixels
UVVIS = {"principal_point": [0.0, 0.0], "coefficients": [0.0, -2.422842e-05, 0.0],
         "decentering": [2.255006e-05, 2.108941e-05]}


def test_clementine_uvvis_is_isis_map():
    d = _model({"clementineuvvis": UVVIS})
    assert d.name == "clementineuvvis" and d.exact_inverse
    k, (p1, p2) = UVVIS["coefficients"], UVVIS["decentering"]
    dx, dy = _grid(4.42, 3.32)  # 384 x 288 pixels of 23 um
    rr = dx * dx + dy * dy
    dr = k[0] + k[1] * rr + k[2] * rr ** 2
    ux, uy = d.remove(dx, dy, 89.874444)  # ClementineUvvisDistortionMap::SetFocalPlane
    assert _px(ux - (dx + dx * dr + p1 * (rr + 2 * dx * dx) + 2 * p2 * dx * dy),
               uy - (dy + dy * dr + 2 * p1 * dx * dy + p2 * (rr + 2 * dy * dy)), 0.023) < 1e-9

    def step(xt, yt):
        rr = xt * xt + yt * yt
        dr = k[0] + k[1] * rr + k[2] * rr ** 2
        return (ux - (dr * xt + p1 * (rr + 2 * xt * xt) + 2 * p2 * xt * yt),
                uy - (dr * yt + 2 * p1 * xt * yt + p2 * (rr + 2 * yt * yt)))

    bx, by = d.apply(ux, uy, 89.874444)
    assert _px(bx - _fixed_point(step, ux, uy)[0], by - _fixed_point(step, ux, uy)[1],
               0.023) < 1e-6
    assert _px(bx - dx, by - dy, 0.023) <= 1e-9
    # the decentering terms alone: about 0.1 px at the corners (the 0.12 px)
    radial = _model({"radial": {"coefficients": [-v for v in k]}})
    rx, ry = radial.remove(dx, dy, 89.874444)
    assert 0.05 < _px(ux - rx, uy - ry, 0.023) < 0.2


# lor_0034974380_0x630_sci_1's IK (nh_lorri_v201.ti): INS-98301_OOC_EM; 13 um pixels
LORRI = [2.7172539725122488e-05, -1.9034392552127412e-05, -2.8806647687927977e-05]


def test_nhlorri_is_isis_map():
    d = _model({"nhlorri": {"coefficients": LORRI}})
    e2, e5, e6 = LORRI
    dx, dy = _grid(6.656, 6.656)  # 1024 x 1024 pixels of 13 um
    dr = 1 - (dx * dx + dy * dy) * e2 - dy * e5 - dx * e6
    ux, uy = d.remove(dx, dy, 2618.4776)  # NewHorizonsLorriDistortionMap::SetFocalPlane
    assert _px(ux - dx * dr, uy - dy * dr, 0.013) < 1e-9

    def step(xt, yt):
        rr = xt * xt + yt * yt
        return (ux + xt * rr * e2 + xt * yt * e5 + xt * xt * e6,
                uy + yt * rr * e2 + yt * yt * e5 + xt * yt * e6)

    xt, yt = _fixed_point(step, ux, uy)
    bx, by = d.apply(ux, uy, 2618.4776)
    assert _px(bx - xt, by - yt, 0.013) < 1e-6
    assert _px(bx - dx, by - dy, 0.013) <= 1e-9
    # the tilt terms e5, e6 alone: 0.23 px at the detector's corners
    radial = _model({"radial": {"coefficients": [0.0, e2, 0.0]}})
    rx, ry = radial.remove(dx, dy, 2618.4776)
    assert 0.2 < _px(ux - rx, uy - ry, 0.013) < 0.25


# 3133_med_res's IK (lo03.ti, INS-533002): POINT_OF_SYMMETRY (pixels), OD_K; iTrans of the
# ISD (144 px/mm, x reversed)
LO_MEDIUM = {"point_of_symmetry": [4.608, -4.608], "coefficients": [23.3145, 0.9998, -17.4798]}
LO_ITRANS = {"focal2pixel_samples": [0.0, -144.0, 0.0], "focal2pixel_lines": [0.0, 0.0, 144.0]}


def test_lomedium_is_isis_map():
    d = _model({"lomedium": LO_MEDIUM}, **LO_ITRANS)
    k0, k1, k2 = LO_MEDIUM["coefficients"]
    pos = LO_MEDIUM["point_of_symmetry"]
    pitch = 1 / 144.0
    dx, dy = _grid(40.9, 30.3)  # 11800 x 8750 pixels
    # ISIS's SetFocalPlane: detector pixels from the point of symmetry (sample0 = bore -
    # POS[0], line0 = bore + POS[1]), s = sp - dS(s) iterated from dS(sp) to 1e-6 px
    dists, distl = -144.0 * dx + pos[0], 144.0 * dy - pos[1]
    sp = np.hypot(dists, distl)

    def ds(s):
        n = s / 5000.0
        return k0 * n + k1 * n ** 3 + k2 * n ** 5

    dS, prev = ds(sp), np.inf
    for _ in range(15):
        prev, dS = dS, ds(sp - dS)
    ratio = (sp - dS) / sp
    ux_isis = (dists * ratio - pos[0]) / -144.0
    uy_isis = (distl * ratio + pos[1]) / 144.0
    ux, uy = d.remove(dx, dy, 79.833)
    assert np.all(np.abs(dS - prev) < 1e-6)  # ISIS's own stopping rule has been met
    assert _px(ux - ux_isis, uy - uy_isis, pitch) < 1e-6
    assert _px(ux - dx, uy - dy, pitch) > 50  # tens of pixels at the corners
    # SetUndistortedFocalPlane, closed form
    us, ul = -144.0 * ux + pos[0], 144.0 * uy - pos[1]
    rp2 = (us * us + ul * ul) / 5000.0 ** 2
    g = 1 + (k0 + rp2 * k1 + rp2 * rp2 * k2) / 5000.0
    bx, by = d.apply(ux, uy, 79.833)
    assert _px(bx - (us * g - pos[0]) / -144.0, by - (ul * g + pos[1]) / 144.0, pitch) < 1e-9
    assert _px(bx - dx, by - dy, pitch) <= 1e-9
    # ISIS's focal-plane limits: |x| > 45.79 / 41.85 mm (remove / apply), |y| > 35.09 mm
    assert np.isnan(d.remove(46.0, 0.0, 79.833)[0]) and np.isnan(d.apply(42.0, 0.0, 79.833)[0])
    assert np.isfinite(d.remove(45.0, 0.0, 79.833)[0])


def test_hyb2onc_is_isis_map_and_its_ground_to_image_is_the_identity():
    # hyb2_onc_20151203_084458_w2f_l2a's IK (hyb2_onc_v05.ti): INS-37120_OD_K; 13 um
    k = [1.014, 2.933e-07, -1.384e-13]
    d = _model({"hyb2onc": {"coefficients": k}})
    dx, dy = _grid(6.656, 6.656)
    q = dx * dx + dy * dy  # Hyb2OncDistortionMap's "r"
    dr = k[0] + k[1] * q ** 2 + k[2] * q ** 4
    ux, uy = d.remove(dx, dy, 10.44)
    assert _px(ux - dr * dx, uy - dr * dy, 0.013) < 1e-9
    # SetUndistortedFocalPlane: `while (!converged && |r - rPrevious| > tol)` with
    # rPrevious = r never runs: the undistorted point is returned
    np.testing.assert_array_equal(d.apply(ux, uy, 10.44), (ux, uy))
    assert not d.exact_inverse
    assert 11 < _px(ux - dx, uy - dy, 0.013) < 13  # 1.4 % and more: 12 px at the corners


# MocWideAngleDistortionMap, RED: p_coefs, p_scale, p_icoefs; focal length of the IAK
MOC_WA_RED = {"coefficients": [0.9993258, 0.4655529, -0.1548756, 1.827967, -3.057435,
                               2.226331], "y_scale": 1.0,
              "inverse_coefficients": [0.9995458, -0.4237090, 0.2810857, -0.1697522,
                                       0.068131536, -0.012665644]}
MOC_WA_F = 11.20537656


def _field_angle_map(x, y, which):
    """MocWideAngleDistortionMap's form (y scale 1): the field angle a -> a P(a^2)."""
    s = np.hypot(x, y)
    a = np.arctan(s / MOC_WA_F)
    scale = MOC_WA_F * np.tan(a * np.polyval(MOC_WA_RED[which][::-1], a * a)) / s
    return x * scale, y * scale


def test_mocwa_is_isis_map_with_isis_fitted_inverse():
    d = _model({"mocwa": MOC_WA_RED}, focal_length_model={"focal_length": MOC_WA_F})
    assert not d.exact_inverse
    dx, dy = _grid(0.05, 11.5, 40)  # the detector line across y, 7 um pixels (not 0, 0)
    ux, uy = d.remove(dx, dy, MOC_WA_F)
    assert _px(*np.subtract((ux, uy), _field_angle_map(dx, dy, "coefficients")), 0.007) < 1e-9
    # SetUndistortedFocalPlane: ISIS's own fit, a' -> a' Q(a'^2)
    bx, by = d.apply(ux, uy, MOC_WA_F)
    assert _px(*np.subtract((bx, by), _field_angle_map(ux, uy, "inverse_coefficients")),
               0.007) < 1e-9
    # the fit is not the inverse: cam2map's pixels differ from the exact inverse's, here by
    # up to 0.28 px (at |y| = 11.5 mm; 0.17 px within 10 mm of the axis)
    gap = _px(bx - dx, by - dy, 0.007)
    assert 0.2 < gap < 0.3, gap
    # the centre: ISIS's s^2 <= 1e-6 branches (y scaled only)
    scaled = _model({"mocwa": {**MOC_WA_RED, "y_scale": 1.000452}},
                    focal_length_model={"focal_length": MOC_WA_F})
    np.testing.assert_array_equal(scaled.remove(0.0, 1e-4, MOC_WA_F), (0.0, 1e-4 / 1.000452))
    np.testing.assert_array_equal(scaled.apply(0.0, 1e-4, MOC_WA_F), (0.0, 1e-4 * 1.000452))


def test_lunarorbiter_apply_is_isis_closed_form():
    # LoHighDistortionMap::SetUndistortedFocalPlane (LO3 HRC, lo02.ti)
    px, py, x0, y0, k0, k1 = -3e-06, 8e-07, -1.11, 0.3, 0.00027963, -2.869e-08
    d = _model({"lunarorbiter": {"perspective_x": px, "perspective_y": py,
                                 "center_point_x": x0, "center_point_y": y0,
                                 "coefficients": [k0, k1]}})
    ux, uy = _grid(110.0, 27.0)
    ex, ey = ux - x0, uy - y0
    g = k0 + (ex * ex + ey * ey) * k1
    pcx, pcy = ux + ex * g, uy + ey * g
    corr = 1 - px * pcx - py * pcy
    bx, by = d.apply(ux, uy, 609.759)
    assert _px(bx - pcx * corr, by - pcy * corr, 0.005) < 1e-9
    # an approximation of SetFocalPlane's inverse: hundredths of a pixel off at the edges
    fx, fy = d.remove(bx, by, 609.759)
    assert 1e-3 < _px(fx - ux, fy - uy, 0.005) < 0.05


def test_themisvis_is_isis_map():
    # ThemisVisDistortionMap::SetUndistortedFocalPlane (vis_od_cx, vis_od_cy); ISIS's
    # SetFocalPlane iterates it back (the ISIS2 inverse polynomial it once used is
    # commented out of the source)
    from csm2map_core.isd.instruments.themis_vis import DISTORTION

    d = _model({"themisvis": DISTORTION})
    ux, uy = _grid(4.6, 4.6)
    j = uy / 0.05
    dj = -0.0178649 + -0.00727843 * -j + 5.65278e-5 * j * j
    cb1 = -4.02919e-5 * (-j + 109.5 - 102.5)
    bx, by = d.apply(ux, uy, 202.059)
    assert _px(bx - ux * (1 + cb1), by - 0.05 * (j + dj), 0.009) < 1e-9
    fx, fy = d.remove(bx, by, 202.059)
    assert _px(fx - ux, fy - uy, 0.009) <= 1e-9
    assert _px(bx - ux, by - uy, 0.009) > 3  # several VIS pixels at the edge
