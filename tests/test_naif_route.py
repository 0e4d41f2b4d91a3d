"""The kernel route: furnishing, the pool, light time, frame chains, route selection.

Numbers are held against ale's expected ISDs of the instrument test set (positions,
quaternions and body rotations at ale's own times) and against direct CSPICE calls.
"""

from __future__ import annotations

import json
import threading

import numpy as np
import pytest
import spiceypy
from conftest import need
from instrument_cases import instruments_root, load_case

from csm2map_core.cube import open_cube, write_cube
from csm2map_core.errors import KernelError, NotSpiceinitError
from csm2map_core.isd import isd_from_cube, isd_route
from csm2map_core.isd.naif.frame_chain import frame_chain
from csm2map_core.isd.naif.furnish import (
    SPICE_LOCK,
    furnished,
    kernel_format,
    label_kernels,
)
from csm2map_core.isd.naif.live_pool import LivePool
from csm2map_core.isd.naif.naif_source import NaifSource, naif_ids, spacecraft_code
from csm2map_core.isd.quaternions import quaternion_to_matrix


def case(name):
    need(instruments_root() / name)
    return load_case(name)


def source_for(c):
    """A NaifSource on the case's label ids (call inside ``furnished``)."""
    cube = open_cube(c.label)
    ikid = int(cube.group("Kernels").get("NaifFrameCode") or cube.group("Kernels")["NaifIkCode"])
    pool = LivePool.collect([f"*{ikid}*"], cube.naif_keywords(), cube=str(c.label))
    ids = naif_ids(ikid, cube.group("Instrument")["TargetName"], lambda: 0)
    return NaifSource(ids, pool, str(c.label))


def angle_deg(q1, q2):
    m = quaternion_to_matrix(np.asarray(q1)) @ quaternion_to_matrix(np.asarray(q2)).T
    return float(np.degrees(np.arccos(np.clip((np.trace(m) - 1) / 2, -1, 1))))


# ------------------------------------------------------------------ light time and positions


@pytest.mark.parametrize("name, corrections", [
    ("B10_013341_1010_XN_79S172W", "LT+S"),                     # plain
    ("LUA3107H.161", "NONE, swap (surface ignored without LT)"),
    ("m0126888978f7_2p", "LT+S, swap"),
    ("TC1S2B0_01_06691S820E0465", "LT+S, swap, light time to the surface"),
    ("CAS-MCO-2016-11-26T22.32.14.582-RED-01000-B1", "LT+S, swap, surface"),
])
def test_positions_follow_the_instrument_kernel(name, corrections):
    c = case(name)
    expected = c.expected()
    times = np.asarray(expected["instrument_position"]["ephemeris_times"])
    with furnished(c.kernels, name):
        states = source_for(c).instrument_position(times)
    got = np.asarray(expected["instrument_position"]["positions"])
    # MANIFEST: ale's positions are reproduced to < 4 mm with these formulas (CaSSIS 3.7 mm,
    # MSI 0.14 m: its expected ISD rounds the light time differently); metres:
    tolerance_m = {"m0126888978f7_2p": 0.2, "CAS-MCO-2016-11-26T22.32.14.582-RED-01000-B1": 5e-3}
    err = np.abs(states.positions - got).max() * 1000.0
    assert err < tolerance_m.get(name, 1e-5), (corrections, err)
    assert states.velocities is not None
    v = np.asarray(expected["instrument_position"]["velocities"])
    assert np.abs(states.velocities - v).max() < 1e-6


def test_surface_light_time_is_not_the_plain_correction():
    # Without LT_SURFACE_CORRECT the Kaguya TC position moves by metres: the test above
    # can tell the two formulas apart.
    c = case("TC1S2B0_01_06691S820E0465")
    t = np.asarray(c.expected()["instrument_position"]["ephemeris_times"][:1])
    with furnished(c.kernels):
        src = source_for(c)
        surface = src.instrument_position(t).positions
        plain = -np.asarray(spiceypy.spkezr("MOON", t, "J2000", "LT+S", "SELENE")[0])[:, :3]
    assert 1e-3 < np.abs(surface - plain).max() < 0.1  # km


def test_light_time_override_by_a_driver():
    c = case("B10_013341_1010_XN_79S172W")
    t = np.asarray(c.expected()["instrument_position"]["ephemeris_times"][:3])
    with furnished(c.kernels):
        got = source_for(c).instrument_position(t, abcorr="NONE").positions
        want = np.asarray(spiceypy.spkezr("-74", t, "J2000", "NONE", "MARS")[0])[:, :3]
    assert np.abs(got - want).max() < 1e-9


def test_sun_and_body_rotation_match_ale():
    c = case("LHA0775Q.001")  # Moon: a PCK frame behind a chain of fixed frames
    expected = c.expected()
    with furnished(c.kernels):
        src = source_for(c)
        t = np.asarray(expected["body_rotation"]["ephemeris_times"])
        body = src.body_rotation(t)
        sun = src.sun_position(np.asarray(expected["sun_position"]["ephemeris_times"]))
    er = expected["body_rotation"]
    assert body.constant_frames == er["constant_frames"]
    assert body.time_dependent_frames[0] == er["time_dependent_frames"][0]
    assert np.abs(body.constant_rotation.ravel() - er["constant_rotation"]).max() < 1e-14
    assert angle_deg(body.quaternions[0], er["quaternions"][0]) < 1e-10
    assert np.abs(sun.positions - expected["sun_position"]["positions"]).max() < 1e-3  # km


@pytest.mark.parametrize("name", ["B10_013341_1010_XN_79S172W", "EN1072174528M",
                                  "c1637937", "LUA3107H.161"])
def test_frame_chain_and_pointing_match_ale(name):
    c = case(name)
    ip = c.expected()["instrument_pointing"]
    with furnished(c.kernels):
        src = source_for(c)
        chain = frame_chain(ip["constant_frames"][0])
        t = np.asarray(ip["ephemeris_times"][:5])
        pointing = src.instrument_pointing(t, sensor_frame=ip["constant_frames"][0])
    assert list(chain.constant_frames) == ip["constant_frames"]
    assert pointing.time_dependent_frames[0] == ip["time_dependent_frames"][0]
    assert np.abs(pointing.constant_rotation.ravel() - ip["constant_rotation"]).max() < 1e-14
    for got, want in zip(pointing.quaternions, ip["quaternions"], strict=False):
        assert angle_deg(got, want) < 1e-10
    want_av = np.asarray(ip["angular_velocities"][:5])
    assert np.abs(pointing.angular_velocities - want_av).max() < 1e-15  # rad/s


def test_ck_time_bias_shifts_the_pointing():
    # mocAddendum004.ti: INS-94031_CK_TIME_BIAS = -1.15 (MGS MOC); the ISD time stays t.
    c = case("m0402852")
    with furnished(c.kernels):
        src = source_for(c)
        assert src.pool.require_float("INS-94031_CK_TIME_BIAS") == -1.15
        t0 = spiceypy.str2et(open_cube(c.label).group("Instrument")["StartTime"]) + 5.0
        pointing = src.instrument_pointing(np.array([t0]))
        frame = spiceypy.frmnam(pointing.time_dependent_frames[0])
        want = spiceypy.pxform("J2000", frame, t0 - 1.15)
        unbiased = spiceypy.pxform("J2000", frame, t0)
    got = quaternion_to_matrix(pointing.quaternions[0])
    assert np.abs(got - want).max() < 1e-12
    assert np.abs(unbiased - want).max() > 1e-6  # the bias is visible
    assert pointing.times[0] == t0


# ------------------------------------------------------------------ furnishing and the pool


def test_kernel_formats():
    c = case("LUA3107H.161")
    kinds = {p.name: kernel_format(p) for p in c.kernels}
    assert kinds["clem_5sc_0_sliced_-40000.bc"] == "binary"
    assert kinds["lunar_de403_1950-2199_pa.bpc"] == "binary"
    assert kinds["naif0012.tls"] == "text"


def test_meta_kernel_is_furnished_and_detected(tmp_path):
    c = case("B10_013341_1010_XN_79S172W")
    meta = tmp_path / "ctx.tm"
    listed = ",\n".join(f"'$K/{p.name}'" for p in c.kernels)  # strings <= 80 characters
    meta.write_text(f"KPL/MK\n\\begindata\nPATH_VALUES = ('{c.kernels[0].parent}')\n"
                    f"PATH_SYMBOLS = ('K')\nKERNELS_TO_LOAD = (\n{listed}\n)\n\\begintext\n")
    assert kernel_format(meta) == "meta"
    by_files = isd_from_cube(c.label, kernels=c.kernels)
    by_meta = isd_from_cube(c.label, kernels=[meta])
    assert by_meta["instrument_position"] == by_files["instrument_position"]
    assert by_meta["instrument_pointing"] == by_files["instrument_pointing"]


def test_furnished_leaves_an_empty_pool_and_holds_the_lock():
    c = case("LUA3107H.161")
    seen = []
    with furnished(c.kernels):
        assert spiceypy.ktotal("ALL") == len(c.kernels)
        other = threading.Thread(target=lambda: seen.append(SPICE_LOCK.acquire(timeout=0.05)))
        other.start()
        other.join()
    assert seen == [False]  # another thread cannot use CSPICE meanwhile
    assert spiceypy.ktotal("ALL") == 0


def test_later_kernels_win(tmp_path):
    c = case("LUA3107H.161")
    override = tmp_path / "override.ti"
    override.write_text("\\begindata\nINS-40021_FOCAL_LENGTH = 12.5\n\\begintext\n")
    with furnished([*c.kernels, override]):
        pool = LivePool.collect(["INS-40021_*"], {"INS-40021_FOCAL_LENGTH": 1.0})
        assert pool.require_float("INS-40021_FOCAL_LENGTH") == 12.5  # kernels > NaifKeywords
        assert pool.values["INS-40021_PIXEL_PITCH"] == 0.023
        assert "INS-40021_NOT_THERE" not in pool


def test_missing_kernel_file_is_one_line():
    with pytest.raises(KernelError) as info:
        with furnished(["/nowhere/x.bsp"], "cube.lbl"):
            pass
    assert "/nowhere/x.bsp" in str(info.value) and "\n" not in str(info.value)


def test_cspice_failure_is_a_kernel_error():
    c = case("LUA3107H.161")
    with furnished(c.kernels), pytest.raises(KernelError) as info:
        source_for(c).instrument_position(np.array([0.0]))  # far outside the SPK
    message = str(info.value)
    assert "SPKINSUFFDATA" in message or "CSPICE" in message
    assert "\n" not in message


def test_label_kernels_in_isis_order(tmp_path, monkeypatch):
    monkeypatch.setenv("ISISDATA", str(tmp_path))
    for rel in ("base/kernels/lsk/naif0012.tls", "m/ck/a.bc", "m/spk/b_v2.bsp",
                "m/spk/b_v1.bsp", "m/ik/c.ti"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("x")
    group = {"LeapSecond": "$base/kernels/lsk/naif0012.tls", "Instrument": "$m/ik/c.ti",
             "InstrumentPointing": ["Table", "$m/ck/a.bc"],
             "InstrumentPosition": ["Table", "$m/spk/b_v?.bsp"], "ShapeModel": "$m/dem.cub"}
    names = [p.name for p in label_kernels(group)]
    assert names == ["b_v2.bsp", "a.bc", "c.ti", "naif0012.tls"]


def test_missing_label_kernels_name_the_files_and_isisdata(tmp_path, monkeypatch):
    monkeypatch.setenv("ISISDATA", str(tmp_path))
    group = {"InstrumentPointing": ["Table", "$mro/kernels/ck/x.bc"],
             "LeapSecond": "$base/kernels/lsk/naif0012.tls"}
    with pytest.raises(KernelError) as info:
        label_kernels(group, "cube.cub")
    message = str(info.value)
    assert "$mro/kernels/ck/x.bc" in message and "naif0012.tls" in message
    assert f"$ISISDATA is {tmp_path}" in message and "\n" not in message


def test_spacecraft_code_truncates_like_c():
    assert spacecraft_code(-74021) == -74 and spacecraft_code(-236820) == -236
    assert spacecraft_code(-27001) == -27


# ------------------------------------------------------------------ routes


def test_routes(tmp_path, monkeypatch):
    monkeypatch.delenv("ISISDATA", raising=False)
    c = case("B10_013341_1010_XN_79S172W")
    label = open_cube(c.label)
    assert isd_route(label, c.kernels) == "kernels (--kernel)"
    assert isd_route(label) == "kernels (label)"  # label-only: tables not held
    text_only = [p for p in c.kernels if kernel_format(p) == "text"]
    assert isd_route(label, text_only) == "kernels (label)"
    with pytest.raises(KernelError, match=r"\$ISISDATA is not set"):
        isd_from_cube(c.label)  # label kernels cannot be found

    bare = write_cube(tmp_path / "bare.cub", np.zeros((3, 4), np.float32), groups={
        "Instrument": {"SpacecraftName": "X", "InstrumentId": "Y"},
        "Kernels": {"NaifFrameCode": -74021, "InstrumentPointing": "Table"}})
    with pytest.raises(NotSpiceinitError) as info:
        isd_route(open_cube(bare))
    message = str(info.value)
    assert "spiceinit" in message and "--kernel" in message and "--isd" in message


def test_table_cube_stays_on_the_table_route(data_dir):
    cube = need(data_dir / "ctx" / "B10_013341_1010_XN_79S172W.cub")
    assert isd_route(open_cube(cube)) == "tables"
    c = case("B10_013341_1010_XN_79S172W")
    assert isd_route(open_cube(cube), c.kernels) == "kernels (--kernel)"


def test_cli_isd_from_kernels(tmp_path, capsys):
    from csm2map_core.cli import main

    c = case("B10_013341_1010_XN_79S172W")
    out = tmp_path / "ctx.json"
    argv = ["isd", str(c.label), "-o", str(out)]
    for k in c.kernels:
        argv += ["--kernel", str(k)]
    assert main(argv) == 0
    isd = json.loads(out.read_text())
    expected = c.expected()
    assert isd["starting_ephemeris_time"] == expected["starting_ephemeris_time"]
    assert len(isd["instrument_position"]["positions"]) == expected["image_lines"] + 1


def test_table_source_converts_utc_with_a_leap_seconds_kernel(data_dir, monkeypatch):
    from csm2map_core.isd.ephemeris import TableSource
    from csm2map_core.isd.naif_kernels import build_kernel_pool

    monkeypatch.delenv("ISISDATA", raising=False)
    cube_path = need(data_dir / "ctx" / "B10_013341_1010_XN_79S172W.cub")
    cube = open_cube(cube_path)
    pool = build_kernel_pool(cube.naif_keywords(), cube.group("Kernels"), cube=str(cube_path))
    lsk = [p for p in case("B10_013341_1010_XN_79S172W").kernels if p.suffix == ".tls"]
    source = TableSource(cube, pool, -74021, str(cube_path), lsk)
    text = "2009-06-01T00:38:16.057"
    with furnished(lsk):
        want = spiceypy.str2et(text)
    assert source.utc_to_et(text) == want
    assert source.clock_to_et("0928283918:060") == pytest.approx(want, abs=0.001)
    with pytest.raises(KernelError, match="leap-seconds kernel"):
        TableSource(cube, pool, -74021, str(cube_path)).utc_to_et(text)
