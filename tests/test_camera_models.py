"""Native sensor models: round trips on real ISDs, API shapes, bad input, immutability."""

from __future__ import annotations

import copy
import json
import threading

import numpy as np
import pytest
from conftest import data_root, need

from csm2map_core.camera import FrameModel, LineScanModel, sensor_from_isd
from csm2map_core.camera.ellipsoid import geodetic_height_biaxial
from csm2map_core.errors import IsdError, SensorModelError

ROUND_TRIP = ["hirise_isd.json", "mexhrsc_isd.json", "kaguyatc_isd.json", "lrolroc_isd.json",
              "clem_uvvis_isd.json", "nhlorri_isd.json", "f704b28_isd.json",
              "knoten_F02_036648_2021_XN_22N022W.json", "toughLroNacLineScan.json",
              "messmdis_isd.json", "cassiniiss_isd.json", "galileossi_isd.json"]


def _isd(name: str) -> dict:
    for sub in ("isds", "ctx"):
        p = data_root() / sub / name
        if p.exists():
            return json.loads(p.read_text())
    need(data_root() / "isds" / name)
    raise AssertionError("unreachable")


@pytest.fixture(scope="module")
def ctx():
    return sensor_from_isd(need(data_root() / "ctx" / "ctxLineScan.json"))


@pytest.mark.parametrize("name", ROUND_TRIP)
def test_round_trip(name):
    model = sensor_from_isd(_isd(name))
    lines, samples = model.image_size
    rng = np.random.default_rng(7)
    ll = np.concatenate([rng.uniform(0, lines, 400), [0, 0, lines, lines, lines / 2]])
    ss = np.concatenate([rng.uniform(0, samples, 400), [0, samples, 0, samples, samples / 2]])
    hh = rng.uniform(-2000, 2000, ll.size)
    ground = model.image_to_ground(ll, ss, hh)
    hit = np.all(np.isfinite(ground), axis=1)
    assert hit.sum() >= 20, "too few rays meet the body to test"
    for tol in (1e-6, 1e-8):
        back = model.ground_to_image(ground[hit], tolerance=tol)
        err = np.hypot(back[:, 0] - ll[hit], back[:, 1] - ss[hit])
        assert err.max() <= tol, f"{name}: round trip {err.max():.2e} px at tolerance {tol}"


def test_round_trip_dawnfc_follows_usgscsm():
    # usgscsm's DAWNFC removal stops at 1e-6 mm: round trips close to ~1e-4 px only
    model = sensor_from_isd(_isd("dawnfc_isd.json"))
    ll, ss = np.meshgrid(np.linspace(0, 1024, 9), np.linspace(0, 1024, 9))
    back = model.ground_to_image(model.image_to_ground(ll.ravel(), ss.ravel()))
    err = np.hypot(back[:, 0] - ll.ravel(), back[:, 1] - ss.ravel())
    assert 1e-7 < err.max() < 2e-4


def test_kinds_and_types(ctx):
    assert isinstance(ctx, LineScanModel) and ctx.kind == "linescan"
    frame = sensor_from_isd(_isd("clem_uvvis_isd.json"))
    assert isinstance(frame, FrameModel) and frame.kind == "frame"
    assert ctx.image_size == (11264, 5000)
    assert ctx.radii == (3396190.0, 3376200.0)


def test_broadcasting_and_shapes(ctx):
    one = ctx.image_to_ground(100.5, 200.5)
    assert one.shape == (1, 3)
    grid = ctx.image_to_ground(np.arange(4.0)[:, None], np.arange(3.0)[None, :], 10.0)
    assert grid.shape == (4, 3, 3)
    np.testing.assert_allclose(grid[2, 1], ctx.image_to_ground(2.0, 1.0, 10.0)[0], atol=1e-9)
    assert ctx.ground_to_image(one[0]).shape == (1, 2)
    assert ctx.look_vector([1.0, 2.0], 5.0).shape == (2, 3)
    np.testing.assert_allclose(np.linalg.norm(ctx.look_vector([1.0, 2.0], 5.0), axis=1), 1.0)


def test_height_is_height_above_the_ellipsoid(ctx):
    ll, ss = np.array([0.0, 5000.0, 11264.0]), np.array([0.0, 2500.0, 5000.0])
    for h in (-3000.0, 0.0, 2500.0):
        g = ctx.image_to_ground(ll, ss, h)
        # usgscsm's (a + h, b + h) ellipsoid is not a constant geodetic height: at Mars's
        # flattening the two agree to a few mm for heights of a few km
        got = geodetic_height_biaxial(g, *ctx.radii)
        np.testing.assert_allclose(got, h, atol=0.02)


def test_line_time_follows_line_scan_rate(ctx):
    isd = _isd("ctxLineScan.json")
    t0 = isd["center_ephemeris_time"]
    start_line, start_time, rate = isd["line_scan_rate"][0]
    lines = np.array([0.0, 0.5, 100.25, 11264.0])
    want = t0 + start_time + rate * (lines - start_line + 0.5)
    np.testing.assert_allclose(ctx.line_time(lines), want, rtol=0, atol=1e-9)
    # the top edge of the image is the starting ephemeris time
    assert abs(ctx.line_time(0.0) - isd["starting_ephemeris_time"]) < 1e-6


def test_look_vector_points_from_sensor_to_ground(ctx):
    ll, ss = np.array([10.0, 6000.0]), np.array([20.0, 4000.0])
    pos = ctx.sensor_position(ll, ss)
    look = ctx.look_vector(ll, ss)
    ground = ctx.image_to_ground(ll, ss)
    d = (ground - pos) / np.linalg.norm(ground - pos, axis=1, keepdims=True)
    np.testing.assert_allclose(d, look, atol=1e-12)


def test_ground_resolution_ctx(ctx):
    line_res, samp_res = ctx.ground_resolution(np.array([5632.0]), np.array([2500.0]))
    pos = ctx.sensor_position(5632.0, 2500.0)
    ground = ctx.image_to_ground(5632.0, 2500.0)
    dist = np.linalg.norm(ground - pos)
    want = dist / (352.927 * 142.857)  # ISIS: distance / (focal / pixel pitch), 7 um pixels
    assert abs(samp_res[0] - want) < 1e-9
    assert abs(line_res[0] - want) < 1e-9
    assert 5.0 < want < 7.0  # CTX is about 6 m/px


def test_frame_line_time_is_constant():
    model = sensor_from_isd(_isd("clem_uvvis_isd.json"))
    t = model.line_time(np.array([0.0, 100.0]))
    assert np.all(t == _isd("clem_uvvis_isd.json")["center_ephemeris_time"])


def test_behind_camera_and_far_points_are_nan(ctx):
    pos = ctx.sensor_position(5000.0, 2500.0)[0]
    look = ctx.look_vector(5000.0, 2500.0)[0]
    behind = pos - 1e5 * look
    assert np.all(np.isnan(ctx.ground_to_image(behind)))
    # a ray into empty space has no ground point
    assert np.all(np.isnan(ctx.image_to_ground(-1e7, -1e7)))


def test_sun_position_is_far(ctx):
    sun = ctx.sun_position()
    assert sun.shape == (1, 3)
    assert 1.5e11 < np.linalg.norm(sun) < 2.6e11  # Mars-Sun distance


def test_triaxial_radii_from_naif_keywords(ctx):
    assert ctx.triaxial_radii == (3396190.0, 3396190.0, 3376200.0)
    isd = _isd("orbitalFramer.json")  # no naif_keywords: biaxial radii
    assert sensor_from_isd(isd).triaxial_radii == (1e6, 1e6, 1e6)


def test_triaxial_intersection_hand_computed():
    # Camera at x = 2000 km looking along -x; body radii (1500, 1000, 800) km. The boresight
    # meets x^2/a^2 = 1 at x = 1500 km; the pixel one focal-plane mm off-axis (focal 50 mm)
    # has direction (-50, 0, 1)/|.| in body axes: x = 2000 - 50 s, z = s with
    # (2000 - 50 s)^2 / 1500^2 + s^2 / 800^2 = 1 (km), solved by hand below.
    isd = copy.deepcopy(_isd("orbitalFramer.json"))
    isd["instrument_position"]["positions"] = [[2000.0, 0.0, 0.0]]
    isd["naif_keywords"] = {"BODY999_RADII": [1500.0, 1000.0, 800.0]}
    isd["radii"] = {"semimajor": 1500.0, "semiminor": 800.0, "unit": "km"}
    model = sensor_from_isd(isd)
    assert model.triaxial_radii == (1.5e6, 1.0e6, 0.8e6)
    c = model.image_to_ground(8.0, 8.0, ellipsoid="triaxial")[0]
    np.testing.assert_allclose(c, [1.5e6, 0.0, 0.0], atol=1e-6)
    # one pixel off centre along the line axis is 0.1 mm on the focal plane
    look = model.look_vector(9.0, 8.0)[0]
    assert abs(look[1]) < 1e-15 and look[0] < 0
    k = look[2] / -look[0]  # z per unit of -x travel
    # (2000 - u)^2/1500^2 + (k u)^2/800^2 = 1 in km for the travel u along -x
    A = 1 / 1500**2 + k**2 / 800**2
    B = -2 * 2000 / 1500**2
    C = 2000**2 / 1500**2 - 1
    u = (-B - np.sqrt(B * B - 4 * A * C)) / (2 * A)
    want = np.array([2000 - u, 0.0, k * u]) * 1000
    got = model.image_to_ground(9.0, 8.0, ellipsoid="triaxial")[0]
    np.testing.assert_allclose(got, want, atol=1e-6)
    # off the x-z plane the biaxial ellipsoid (a = b = 1500 km) differs from the body
    tri = model.image_to_ground(8.0, 16.0, ellipsoid="triaxial")[0]
    bi = model.image_to_ground(8.0, 16.0)[0]
    assert np.linalg.norm(bi - tri) > 1.0
    assert abs((tri[0] / 1.5e6) ** 2 + (tri[1] / 1e6) ** 2 + (tri[2] / 0.8e6) ** 2 - 1) < 1e-12
    # and a height expands all three radii
    h = model.image_to_ground(8.0, 8.0, 100.0, ellipsoid="triaxial")[0]
    np.testing.assert_allclose(h, [1.5e6 + 100.0, 0.0, 0.0], atol=1e-6)


def test_models_are_immutable(ctx):
    with pytest.raises(AttributeError):
        ctx.image_size = (1, 1)
    with pytest.raises(ValueError):
        ctx._pos[0, 0] = 0.0
    with pytest.raises(AttributeError):
        del ctx.radii


def test_threads_get_identical_answers(ctx):
    rng = np.random.default_rng(3)
    ll, ss = rng.uniform(0, 11264, 3000), rng.uniform(0, 5000, 3000)
    ground = ctx.image_to_ground(ll, ss, 100.0)
    want = ctx.ground_to_image(ground)
    results = [None] * 4

    def work(i):
        results[i] = ctx.ground_to_image(ground)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for r in results:
        np.testing.assert_array_equal(r, want)


def test_tolerance_and_ellipsoid_arguments_checked(ctx):
    with pytest.raises(SensorModelError, match="tolerance"):
        ctx.ground_to_image([[0.0, 0.0, 3.4e6]], tolerance=0)
    with pytest.raises(SensorModelError, match="ellipsoid"):
        ctx.image_to_ground(1.0, 1.0, ellipsoid="sphere")
    with pytest.raises(SensorModelError, match="shape"):
        ctx.ground_to_image(np.zeros((3, 2)))


# ------------------------------------------------------------------------- bad input


def _broken(name, edit):
    isd = copy.deepcopy(_isd(name))
    edit(isd)
    return isd


@pytest.mark.parametrize("name", ["ctxLineScan.json", "clem_uvvis_isd.json"])
def test_missing_focal_length_names_key(name):
    isd = _broken(name, lambda d: d["focal_length_model"].pop("focal_length"))
    with pytest.raises(IsdError, match="focal_length_model.focal_length"):
        sensor_from_isd(isd)


@pytest.mark.parametrize("key", ["line_scan_rate", "instrument_position", "detector_center",
                                 "focal2pixel_lines", "image_lines", "radii"])
def test_missing_required_key_names_it(key):
    isd = _broken("ctxLineScan.json", lambda d: d.pop(key))
    with pytest.raises(IsdError, match=key):
        sensor_from_isd(isd)


def test_zero_focal_length():
    isd = _broken("ctxLineScan.json", lambda d: d["focal_length_model"].update(focal_length=0))
    with pytest.raises(IsdError, match="focal_length"):
        sensor_from_isd(isd)


@pytest.mark.parametrize("table", ["instrument_position", "instrument_pointing",
                                   "body_rotation"])
def test_times_out_of_order(table):
    def edit(d):
        t = d[table]["ephemeris_times"]
        t[0], t[1] = t[1], t[0]

    with pytest.raises(IsdError, match=f"{table}.ephemeris_times"):
        sensor_from_isd(_broken("ctxLineScan.json", edit))


def test_unknown_distortion_type():
    isd = _broken("ctxLineScan.json",
                  lambda d: d.update(optical_distortion={"fisheye": {"coefficients": [1.0]}}))
    with pytest.raises(IsdError, match="optical_distortion.fisheye"):
        sensor_from_isd(isd)


def test_wrong_coefficient_count():
    isd = _broken("lrolroc_isd.json",
                  lambda d: d["optical_distortion"]["lrolrocnac"].update(coefficients=[1, 2]))
    with pytest.raises(IsdError, match="lrolrocnac.coefficients"):
        sensor_from_isd(isd)


def test_unsupported_model_and_backend():
    isd = _broken("ctxLineScan.json", lambda d: d.update(name_model="USGS_ASTRO_SAR_MODEL"))
    with pytest.raises((SensorModelError, IsdError), match="USGS_ASTRO_SAR_MODEL"):
        sensor_from_isd(isd)
    with pytest.raises(SensorModelError, match="backend"):
        sensor_from_isd(_isd("ctxLineScan.json"), backend="spice")


def test_frame_with_several_records_is_interpolated_at_the_centre():
    # Beyond usgscsm (its frame model takes one record; ale's New Horizons MVIC framing ISD
    # has 129): the state at center_ephemeris_time, interpolated as the line scanner does.
    # Records off the centre: positions quadratic in time (exact through cubic Hermite and
    # Lagrange), pointing a constant-rate turn; the one-record ISD at the centre is the answer.
    from csm2map_core.camera.interpolation import quat_multiply

    one = _isd("clem_uvvis_isd.json")
    tc = one["center_ephemeris_time"]
    p0 = np.array(one["instrument_position"]["positions"][0])
    v0 = np.array(one["instrument_position"]["velocities"][0])
    acc = np.array([0.02, -0.01, 0.03])
    q0 = np.array(one["instrument_pointing"]["quaternions"][0])
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    dt = 2.0 * (np.arange(-4, 5) + 0.3)

    def edit(d):
        ip, pointing = d["instrument_position"], d["instrument_pointing"]
        ip["ephemeris_times"] = (tc + dt).tolist()
        ip["positions"] = (p0 + np.outer(dt, v0) + 0.5 * np.outer(dt * dt, acc)).tolist()
        ip["velocities"] = (v0 + np.outer(dt, acc)).tolist()
        half = 0.5 * 1e-3 * dt  # 1 mrad/s about ``axis``
        turn = np.column_stack([np.cos(half), np.outer(np.sin(half), axis)])
        pointing["ephemeris_times"] = (tc + dt).tolist()
        pointing["quaternions"] = quat_multiply(np.broadcast_to(q0, turn.shape), turn).tolist()
        pointing["angular_velocities"] = []

    many = sensor_from_isd(_broken("clem_uvvis_isd.json", edit))
    ref = sensor_from_isd(one)
    assert many.exposure_time == tc
    lines, samples = np.meshgrid(np.linspace(0, ref.image_size[0], 5),
                                 np.linspace(0, ref.image_size[1], 5))
    a = many.image_to_ground(lines.ravel(), samples.ravel())
    b = ref.image_to_ground(lines.ravel(), samples.ravel())
    assert np.all(np.isfinite(b))
    assert np.max(np.linalg.norm(a - b, axis=1)) < 1e-4  # m, of ~1 km moved across the table
    back = many.ground_to_image(b)
    assert np.max(np.hypot(back[:, 0] - lines.ravel(), back[:, 1] - samples.ravel())) < 1e-6


def test_json_text_and_path_inputs():
    path = need(data_root() / "isds" / "orbitalFramer.json")
    a = sensor_from_isd(path)
    b = sensor_from_isd(path.read_text())
    c = sensor_from_isd(str(path))
    pts = a.image_to_ground([1.0, 8.0], [2.0, 8.0])
    np.testing.assert_array_equal(pts, b.image_to_ground([1.0, 8.0], [2.0, 8.0]))
    np.testing.assert_array_equal(pts, c.image_to_ground([1.0, 8.0], [2.0, 8.0]))
    with pytest.raises(IsdError):
        sensor_from_isd("{not json")
