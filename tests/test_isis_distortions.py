"""CaSSIS and OSIRIS-REx MapCam lens models (camera/isis_distortion.py, ``cassis`` and
``ocams``) against the formulas of their ISIS distortion maps written out in numpy."""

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


def _model(block: dict) -> object:
    return distortion_from_isd(IsdReader({"optical_distortion": block}))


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
