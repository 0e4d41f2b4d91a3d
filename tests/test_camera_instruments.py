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
