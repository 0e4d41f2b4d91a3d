"""Sensor models of ale's expected ISDs for the instrument set (``instruments/``): every
grid point that image_to_ground puts on the body comes back through ground_to_image.

Only cases whose ``case.json`` names an expected ISD are read (held-back answers are not).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import data_root, need

from csm2map_core.camera import sensor_from_isd
from csm2map_core.camera.base import pixel_to_focal
from csm2map_core.camera.linescan import _G_FOLDS


def _expected(case: str) -> dict:
    folder = data_root() / "instruments" / case
    meta = json.loads(need(folder / "case.json").read_text())
    if not meta.get("expected"):
        pytest.skip(f"{case}: the expected ISD is held back")
    return json.loads(need(folder / meta["expected"]).read_text())


def _grid_round_trip(model, n: int = 15, tolerance: float = 1e-6) -> tuple[int, float]:
    """(points on the body, largest image -> ground -> image distance px) over an n x n
    grid of CSM image points, edges included, at height 0; NaN on the way back fails."""
    lines, samples = model.image_size
    ll, ss = np.meshgrid(np.linspace(0, lines, n), np.linspace(0, samples, n), indexing="ij")
    ground = model.image_to_ground(ll, ss).reshape(-1, 3)
    hit = np.all(np.isfinite(ground), axis=1)
    back = model.ground_to_image(ground[hit], tolerance=tolerance)
    assert np.all(np.isfinite(back)), f"{np.isnan(back[:, 0]).sum()} points did not invert"
    err = np.hypot(back[:, 0] - ll.ravel()[hit], back[:, 1] - ss.ravel()[hit])
    return int(hit.sum()), float(err.max())


def test_moc_wa_every_grid_point_inverts():
    # ale's MOC WA radial polynomial [0, -0.007, 0.007] turns at r = 2.4 mm; the detector
    # lies at r = 2.9 ... 7.4 mm, where the principal inverse finds the wrong root (15 of
    # the grid's points came back NaN, 60 more far off the image).
    model = sensor_from_isd(_expected("ab102401"))
    assert model._proj[_G_FOLDS] == 1.0
    dist, f = model.focal.distortion, model.focal.focal_length
    for sample in (365.7, 548.6):  # the principal inverse misses the detector (NaN or far)
        x, y = pixel_to_focal(0.0, sample, model._P)
        bx, by = dist.apply(*dist.remove(x, y, f), f)
        assert not np.hypot(bx - x, by - y) < 1e-3
    hit, err = _grid_round_trip(model)
    assert hit == 135  # the rest of the wide-angle grid misses Mars
    assert err <= 1e-6
    _, err = _grid_round_trip(model, tolerance=1e-8)
    assert err <= 1e-8


def test_moc_wa_table_route_isd_inverts():
    model = sensor_from_isd(need(data_root() / "instruments" / "cubes"
                                 / "mocImage.expected_isd.json"))
    hit, err = _grid_round_trip(model)
    assert hit > 100 and err <= 1e-6


def test_unfolded_line_scanners_keep_the_secant_path():
    model = sensor_from_isd(need(data_root() / "ctx" / "ctxLineScan.json"))
    assert model._proj[_G_FOLDS] == 0.0


def test_lunar_orbiter_hrc_lunarorbiter_distortion():
    # ale's block holds the perspective factors and the point of symmetry; k0, k1 come
    # from the ISD's naif_keywords INS-533001_OD_K (lo02.ti), as ISIS's LoHighDistortionMap
    isd = _expected("3133_high_res_1")
    model = sensor_from_isd(isd)
    np.testing.assert_array_equal(model.focal.distortion.coeffs[:6],
                                  [-3e-06, 8e-07, -1.11, 0.3, 0.00027963, -2.869e-08])
    hit, err = _grid_round_trip(model)
    assert hit > 200 and err <= 1e-6
    # the distortion matters: 0.028 mm (4 px) at the first pixel, 117 mm off the axis
    x, y = pixel_to_focal(0.0, 0.0, model._P)
    ux, uy = model.focal.distortion.remove(x, y, model.focal.focal_length)
    assert 0.02 < np.hypot(ux - x, uy - y) < 0.04


def test_new_horizons_mvic_tdi_legendre_distortion():
    model = sensor_from_isd(_expected("mc3_0034948318_0x536_sci_1"))
    assert model.focal.distortion.name == "legendre"
    assert model.focal.distortion.coeffs[2] == 1.0  # the TDI (line-scan) form
    hit, err = _grid_round_trip(model)
    assert hit > 50 and err <= 1e-6  # Jupiter fills part of the frame


def test_new_horizons_mvic_frame_legendre_round_trip():
    # ale's framing ISD has 129 position records, which usgscsm's frame model (and ours)
    # refuses; its distortion block is checked over the detector instead
    from csm2map_core.camera.distortion import distortion_from_isd
    from csm2map_core.camera.isd_access import IsdReader

    isd = _expected("mpf_0295610274_0x539_sci")
    d = distortion_from_isd(IsdReader(isd))
    assert d.coeffs[:3].tolist() == pytest.approx([32.5, 0.832, 0.0])
    x, y = np.meshgrid(np.linspace(-32.5, 32.5, 201), np.linspace(-0.832, 0.832, 15))
    ux, uy = d.remove(x, y, 657.5)
    bx, by = d.apply(ux, uy, 657.5)
    assert np.max(np.hypot(bx - x, by - y)) <= 1e-9
    assert np.max(np.hypot(ux - x, uy - y)) > 0.03  # a few pixels of distortion


def test_themisir_distortion_on_a_line_scanner():
    # No ISD in the set carries ``themisir`` (ale writes none for THEMIS IR): ISIS's
    # band-10 constants on the CTX geometry (x scaled by 1.2 %)
    isd = json.loads(need(data_root() / "ctx" / "ctxLineScan.json").read_text())
    isd["optical_distortion"] = {"themisir": {"k": 0.9877, "alpha1": 0.00447623,
                                              "alpha2": 0.00107556}}
    model = sensor_from_isd(isd)
    assert model.focal.distortion.name == "themisir"
    hit, err = _grid_round_trip(model)
    assert hit == 225 and err <= 1e-6
