"""The embedded demo cube is ours, reproducible, and a complete spiceinit'd cube."""

from __future__ import annotations

import numpy as np
import pytest

from csm2map_core.camera import sensor_from_isd
from csm2map_core.cli import main
from csm2map_core.cube.reader import open_cube
from csm2map_core.demo import DEMO_NAME, LINES, SAMPLES, demo_cube, make_demo_cube
from csm2map_core.isd.builder import isd_from_cube


def test_the_shipped_demo_is_what_the_generator_makes(tmp_path):
    fresh = open_cube(make_demo_cube(tmp_path / DEMO_NAME))
    shipped = open_cube(demo_cube())
    # Pixels, label and tables byte for byte; the footprint goes through the camera
    # (numba with FMA contraction), whose last digit may differ between processors.
    assert fresh.read_raw().tobytes() == shipped.read_raw().tobytes()
    for key in ("IsisCube", "NaifKeywords"):
        assert fresh.label[key] == shipped.label[key]
    assert fresh.table_names() == shipped.table_names()
    for name in fresh.table_names():
        t, u = fresh.table(name), shipped.table(name)
        assert list(t.fields) == list(u.fields) and t.keywords == u.keywords
        for f in t.fields:
            assert np.array_equal(t[f], u[f]), (name, f)
    a, b = fresh.footprint(), shipped.footprint()
    assert len(a.geoms) == len(b.geoms) == 1
    np.testing.assert_allclose(np.asarray(a.geoms[0].exterior.coords),
                               np.asarray(b.geoms[0].exterior.coords), rtol=0, atol=1e-9)


def test_demo_is_a_complete_spiceinitd_frame_cube():
    cube = open_cube(demo_cube())
    assert cube.shape == (1, LINES, SAMPLES) and cube.pixel_type == "UnsignedByte"
    for table in ("InstrumentPointing", "InstrumentPosition", "BodyRotation", "SunPosition"):
        assert cube.has_table(table)
    assert cube.naif_keywords()["BODY499_RADII"] == pytest.approx([3396.19, 3396.19, 3376.2])
    values, special = cube.read()
    assert (special == 1).sum() == 3 * SAMPLES  # three Null lines
    assert (special == 5).sum() == 6 * 30  # the saturated streak
    sensor = sensor_from_isd(isd_from_cube(demo_cube()))
    # The footprint polygon is the image outline on the ground.
    footprint = cube.footprint()
    g = sensor.image_to_ground([LINES / 2], [SAMPLES / 2], 0.0, ellipsoid="triaxial")
    lon = np.degrees(np.arctan2(g[0, 1], g[0, 0])) % 360
    lat = np.degrees(np.arctan2(g[0, 2], np.hypot(g[0, 0], g[0, 1])))
    from shapely.geometry import Point

    assert footprint.contains(Point(lon, lat))
    # Round trip through the camera, to 1e-6 px.
    back = sensor.ground_to_image(g)
    np.testing.assert_allclose(back, [[LINES / 2, SAMPLES / 2]], atol=1e-6)


def test_demo_command_writes_both_products(tmp_path, capsys):
    assert main(["demo", "--output-dir", str(tmp_path), "-q"]) == 0
    assert (tmp_path / "demo.tif").exists() and (tmp_path / "demo.cub").exists()
    out = open_cube(tmp_path / "demo.cub")
    assert out.mapping()["ProjectionName"] == "Sinusoidal"
    values, special = out.read()
    assert (special != 1).sum() > 300000
