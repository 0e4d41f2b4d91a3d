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
    assert meta.get("expected"), f"{case}: the expected ISD is held back; test another case"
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
    # ground -> image is ISIS's closed-form approximation of the inverse
    # (LoHighDistortionMap::SetUndistortedFocalPlane), 0.007 px from closing, as in cam2map
    assert hit > 200 and 1e-3 < err <= 0.01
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
    # ale's framing ISD has 129 position records: usgscsm's frame model refuses it, ours
    # interpolates at the centre time (camera/frame.py); the distortion over the detector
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
    model = sensor_from_isd(isd)
    assert model.kind == "frame" and model.focal.distortion.name == "legendre"
    assert model.exposure_time == isd["center_ephemeris_time"]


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


# ------------------------------------------------------------------------ push frame


@pytest.mark.parametrize("case, framelet_lines, framelets", [
    ("wac0000a1c4.uv.even", 4, 260),  # LRO WAC UV: 16 detector lines summed by 4
    ("V46475015EDR", 192, 19),  # THEMIS VIS, framelets flipped
])
def test_push_frame_round_trip(case, framelet_lines, framelets):
    isd = _expected(case)
    model = sensor_from_isd(data_root() / "instruments" / case / "expected_isd.json")
    assert model.kind == "pushframe"
    assert model._geo[:2].tolist() == [framelet_lines, framelets]
    # framelet k is exposed at start + exposure / 2 + k * interframe_delay
    k = np.array([0, 1, framelets - 1])
    np.testing.assert_allclose(
        model.line_time(k * framelet_lines + 0.25),
        isd["starting_ephemeris_time"] + 0.5 * isd["exposure_duration"]
        + k * isd["interframe_delay"], rtol=0, atol=1e-6)
    lines, samples = model.image_size
    ll, ss = np.meshgrid(np.linspace(0, lines, 15), np.linspace(0, samples, 15), indexing="ij")
    ll, ss = ll.ravel(), ss.ravel()
    ground = model.image_to_ground(ll, ss)
    assert np.all(np.isfinite(ground))
    back = model.ground_to_image(ground)
    # every answer is an image point of the same ground point (framelets overlap on the
    # ground: a point near a framelet's edge may come back in the neighbour) ...
    res = model.ground_resolution(ll, ss)[0]
    again = model.image_to_ground(back[:, 0], back[:, 1])
    assert np.all(np.linalg.norm(again - ground, axis=1) <= 1e-6 * res)
    # ... and the image point itself where it is nearer its own framelet's middle
    within = np.fmod(ll, framelet_lines)
    middle = np.abs(within - framelet_lines / 2) <= framelet_lines / 4
    err = np.hypot(back[:, 0] - ll, back[:, 1] - ss)
    assert middle.sum() > 50 and err[middle].max() <= 1e-6


def test_push_frame_flip_and_order():
    # framelets_flipped reads a framelet's rows bottom up; framelet_order_reversed takes
    # the framelets' times last first
    isd = _expected("wac0000a1c4.uv.even")
    plain = sensor_from_isd(isd)
    flipped = sensor_from_isd({**isd, "framelets_flipped": True})
    reversed_ = sensor_from_isd({**isd, "framelet_order_reversed": True})
    h, n = 4, 260
    k, row = np.array([3, 100, 200]), np.array([0.3, 1.7, 2.9])
    s = np.array([10.5, 64.0, 120.25])
    np.testing.assert_allclose(flipped.look_vector(k * h + row, s),
                               plain.look_vector(k * h + (h - row), s), rtol=0, atol=1e-12)
    np.testing.assert_allclose(reversed_.sensor_position(k * h + row, s),
                               plain.sensor_position((n - 1 - k) * h + row, s), rtol=0,
                               atol=1e-6)
    middle = np.array([1.2, 2.0, 2.8])  # rows nearer this framelet's middle than others'
    for model in (flipped, reversed_):
        ground = model.image_to_ground(k * h + middle, s)
        back = model.ground_to_image(ground)
        np.testing.assert_allclose(back, np.column_stack([k * h + middle, s]), rtol=0,
                                   atol=1e-6)
