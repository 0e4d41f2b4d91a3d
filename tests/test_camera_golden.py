"""Native sensor models against usgscsm 2.1.0 reference vectors (../shared/golden).

Every ``*.usgscsm.json`` is checked against the ISD it names: ground_to_image within
1e-4 px and image_to_ground within 1 mm (usgscsm's closest-approach points included for
rays that miss; those are NaN by default, which is checked too).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import data_root, golden_root, need

from csm2map_core.camera import sensor_from_isd

GOLDEN = sorted(golden_root().glob("*.usgscsm.json")) if golden_root().exists() else []


def _isd_path(name: str) -> Path:
    for sub in ("ctx", "isds", ""):
        p = data_root() / sub / name
        if p.exists():
            return p
    return need(data_root() / "isds" / name)


@pytest.fixture(scope="module", params=GOLDEN or [None], ids=lambda p: p.name if p else "none")
def case(request):
    if request.param is None:
        need(golden_root())  # absent: skips, or fails a strict run
        pytest.fail(f"no usgscsm reference vectors (*.json) in {golden_root()}")
    ref = json.loads(request.param.read_text())
    model = sensor_from_isd(_isd_path(ref["isd"]))
    return ref, model


def test_model_kind_and_size(case):
    ref, model = case
    assert model.image_size == (int(ref["image_lines"]), int(ref["image_samples"]))
    want = "linescan" if "LINE_SCANNER" in ref["model"] else "frame"
    assert model.kind == want


def test_image_to_ground_within_1mm(case):
    ref, model = case
    i2g = ref["image_to_ground"]
    line, sample, h = (np.asarray(i2g[k]) for k in ("line", "sample", "height_m"))
    want = np.asarray(i2g["xyz_m"])
    got = model.image_to_ground(line, sample, h, miss="closest")
    err = np.linalg.norm(got - want, axis=1)
    assert np.all(np.isfinite(err))
    assert err.max() <= 1e-3, f"max image_to_ground error {err.max():.3e} m"
    # by default rays that miss the body are NaN and every other point is unchanged
    default = model.image_to_ground(line, sample, h)
    hit = np.all(np.isfinite(default), axis=1)
    assert np.array_equal(default[hit], got[hit])
    if not hit.all():
        # usgscsm's points for misses are not on the (a + h, b + h) ellipsoid
        a, b = model.radii
        x, y, z = want[~hit].T
        r = (x * x + y * y) / (a + h[~hit]) ** 2 + z * z / (b + h[~hit]) ** 2
        assert np.all(r > 1 + 1e-9)


def test_ground_to_image_within_1e4_px(case):
    ref, model = case
    g2i = ref["ground_to_image"]
    xyz = np.asarray(g2i["xyz_m"])
    want = np.column_stack([g2i["line"], g2i["sample"]])
    got = model.ground_to_image(xyz, tolerance=1e-8)
    err = np.hypot(*(got - want).T)
    assert np.all(np.isfinite(err))
    assert err.max() <= 1e-4, f"max ground_to_image error {err.max():.3e} px"
