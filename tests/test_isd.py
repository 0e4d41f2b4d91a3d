"""ISD from the cube: CTX against ale's ISD, AlphaCube timing, LRO NAC, Galileo SSI
(ISIS 3.1, text kernels), bad input, and loading ISDs made elsewhere."""

from __future__ import annotations

import json
import math
import re
import shutil
import struct
from pathlib import Path

import numpy as np
import pytest
from conftest import need
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from csm2map_core.cube.reader import open_cube
from csm2map_core.cube.writer import TableSpec, write_cube
from csm2map_core.errors import (
    Csm2MapError,
    IsdError,
    KernelError,
    NotSpiceinitError,
    UnsupportedInstrumentError,
)
from csm2map_core.isd.builder import isd_from_cube, load_isd, save_isd
from csm2map_core.isd.instruments.lro_nac import along_track_direction

CTX_1x1 = "ctx/B10_013341_1010_XN_79S172W.cub"


def differences(ours, ref, rtol=1e-9, path=""):
    """Every place where two ISD trees differ: keys, lengths, numbers beyond rtol."""
    out = []
    if isinstance(ref, dict):
        if not isinstance(ours, dict):
            return [f"{path}: not a dict"]
        out += [f"{path}.{k}: missing" for k in ref if k not in ours]
        out += [f"{path}.{k}: extra" for k in ours if k not in ref]
        for k in ref:
            if k in ours:
                out += differences(ours[k], ref[k], rtol, f"{path}.{k}")
    elif isinstance(ref, list):
        if not isinstance(ours, list) or len(ours) != len(ref):
            return [f"{path}: length {len(ours) if isinstance(ours, list) else '-'} != {len(ref)}"]
        for i, (a, b) in enumerate(zip(ours, ref, strict=True)):
            out += differences(a, b, rtol, f"{path}[{i}]")
    elif isinstance(ref, bool) or isinstance(ref, str):
        if ours != ref:
            out.append(f"{path}: {ours!r} != {ref!r}")
    elif isinstance(ref, int | float):
        if not (isinstance(ours, int | float) and abs(ours - ref) <= rtol * abs(ref)):
            out.append(f"{path}: {ours!r} != {ref!r}")
    elif ours != ref:
        out.append(f"{path}: {ours!r} != {ref!r}")
    return out


def edited_copy(src: Path, dst: Path, replacements: dict[str, str]) -> Path:
    """Copy a cube, replacing label text by text of the same length (offsets unchanged)."""
    data = bytearray(src.read_bytes())
    for old, new in replacements.items():
        assert len(old) == len(new)
        i = data.find(old.encode())
        assert i >= 0, old
        data[i:i + len(old)] = new.encode()
    dst.write_bytes(bytes(data))
    return dst


def label_clock_et(path: Path, count: str) -> float:
    """The CLOCK_ET_..._COMPUTED of a label, decoded here by hand from the raw text."""
    text = path.read_bytes()[:65536].decode("latin-1")
    m = re.search(r"CLOCK_ET_-?\d+_" + re.escape(count) + r"_COMPUTED\s*=\s*([0-9a-f]{16})", text)
    assert m is not None
    return struct.unpack("<d", bytes.fromhex(m.group(1)))[0]


@pytest.fixture
def no_isisdata(monkeypatch):
    monkeypatch.delenv("ISISDATA", raising=False)
    monkeypatch.delenv("ISIS3DATA", raising=False)


# ----------------------------------------------------------------------------- CTX


def test_ctx_equals_ales_isd(data_dir):
    cube = need(data_dir / CTX_1x1)
    ours = isd_from_cube(cube)
    ref = json.loads((data_dir / "ctx" / "ctx_isis_isd.json").read_text())
    assert differences(ours, ref) == []
    # ale ignores SampleFirstPixel and SpatialSumming (docs/conventions.md); this cube has
    # SampleFirstPixel = 0 and SpatialSumming = 1, so both conventions coincide here
    # (see test_ctx_sampling_differences_from_ale for a cube where they do not).
    instrument = open_cube(cube).group("Instrument")
    assert instrument["SampleFirstPixel"] == 0 and instrument["SpatialSumming"] == 1
    json.dumps(ours)  # plain JSON types only


def test_ctx_sampling_differences_from_ale(data_dir, tmp_path):
    """With SpatialSumming 2 and SampleFirstPixel 8 our ISD departs from ale's exactly
    where ISIS's CTXCamera uses those keywords, and nowhere else."""
    cube = edited_copy(need(data_dir / CTX_1x1), tmp_path / "sum2.cub", {
        "SpatialSumming        = 1": "SpatialSumming        = 2",
        "SampleFirstPixel      = 0": "SampleFirstPixel      = 8",
    })
    ours = isd_from_cube(cube)
    ref = json.loads((data_dir / "ctx" / "ctx_isis_isd.json").read_text())
    start = ref["starting_ephemeris_time"]
    rate = 0.001877 * 2  # CTXCamera: line rate = LineExposureDuration x SpatialSumming
    expected = {
        # summed pixels are read twice as slowly; ale keeps the unsummed rate
        "line_scan_rate": [[0.5, start - (start + (start + rate)) / 2, rate]],
        "center_ephemeris_time": (start + (start + rate)) / 2,
        # usgscsm detector sample = sample x summing + starting sample (ale: 1 and 0)
        "detector_sample_summing": 2,
        "detector_line_summing": 2,
        "starting_detector_sample": 8,
    }
    for key, value in expected.items():
        assert differences(ours[key], value, rtol=1e-12) == [], key
        assert differences(ref[key], value, rtol=1e-12) != [], key  # ale differs here
    rest = {k: v for k, v in ours.items() if k not in expected}
    assert differences(rest, {k: v for k, v in ref.items() if k not in expected}) == []


def test_ctx_test_image_first_pixel_and_alpha_cube_timing(data_dir, tmp_path):
    src = need(data_dir / "ctx" / "ctxTestImage.cub")
    isd = isd_from_cube(src)
    instrument = open_cube(src).group("Instrument")
    assert isd["starting_detector_sample"] == instrument["SampleFirstPixel"] == 480
    et = label_clock_et(src, "0848384217:216")
    rate = 1.880 / 1000.0
    # AlphaCube: lines 0.5 ... 20.5 of the parent, so the first line's time is the clock's
    assert isd["starting_ephemeris_time"] == pytest.approx(et + (0.5 - 0.5) * rate, abs=1e-7)
    # ISIS cached the SPICE from that very time: the position table starts there
    pos = open_cube(src).table("InstrumentPosition")
    assert isd["starting_ephemeris_time"] == pytest.approx(pos["ET"][0], abs=1e-6)
    assert isd["line_scan_rate"][0][2] == pytest.approx(rate, rel=1e-15)
    assert isd["center_ephemeris_time"] == pytest.approx(et + 10 * rate, abs=1e-7)

    # A crop starting at parent line 5 / sample 3, and reduced 2x along track
    moved = edited_copy(src, tmp_path / "crop.cub", {
        "AlphaStartingSample = 0.5": "AlphaStartingSample = 2.5",
        "AlphaEndingSample   = 20.5": "AlphaEndingSample   = 22.5",
        "AlphaStartingLine   = 0.5": "AlphaStartingLine   = 4.5",
        "AlphaEndingLine     = 20.5": "AlphaEndingLine     = 44.5",
    })
    crop = isd_from_cube(moved)
    assert crop["starting_ephemeris_time"] == pytest.approx(et + 4 * rate, abs=1e-7)
    assert crop["line_scan_rate"][0][2] == pytest.approx(2 * rate, rel=1e-12)
    assert crop["center_ephemeris_time"] == pytest.approx(et + 4 * rate + 10 * 2 * rate,
                                                          abs=1e-7)
    assert crop["starting_detector_sample"] == 480 + 2
    assert crop["detector_sample_summing"] == 1


# ----------------------------------------------------------------------------- LRO NAC


def test_lro_nac_line_scan_isd(data_dir):
    src = need(data_dir / "formats" / "M143947267L.cal.echo.crop.cub")
    ours = isd_from_cube(src)
    ale = json.loads((data_dir / "isds" / "lrolroc_isd.json").read_text())
    assert set(ours) == set(ale)
    assert ours["name_model"] == "USGS_ASTRO_LINE_SCANNER_SENSOR_MODEL"
    # the same camera: constants agree with ale's ISD of another NACL image
    for key in ("name_platform", "name_sensor", "optical_distortion", "focal_length_model",
                "detector_center", "focal2pixel_samples", "radii", "isis_camera_version",
                "reference_height", "interpolation_method", "starting_detector_line",
                "detector_line_summing", "detector_sample_summing"):
        assert differences(ours[key], ale[key]) == [], key
    assert ours["optical_distortion"] == {"lrolrocnac": {"coefficients": [1.81e-05]}}
    # line rate 0.3632 ms x (1 + MULTIPLI_LINE_ERROR 0.0045), as in ISIS and ale
    rate = 0.3632e-3 * 1.0045
    assert ours["line_scan_rate"][0][2] == pytest.approx(rate, rel=1e-15)
    # start: preroll clock + 1024 preroll lines, then the AlphaCube crop (parent line 16000)
    et = label_clock_et(src, "1/311000799:63569")
    assert ours["starting_ephemeris_time"] == pytest.approx(et + (1024 + 15999) * rate,
                                                            abs=1e-7)
    # ... which is where spiceinit started the cache (label value, 5 decimals)
    assert ours["starting_ephemeris_time"] == pytest.approx(342580072.37562, abs=1e-5)
    assert ours["starting_detector_sample"] == 2999.0  # AlphaStartingSample 2999.5
    assert ours["image_lines"] == ours["image_samples"] == 400
    assert ours["naif_keywords"]["BODY301_RADII"] == [1737.4, 1737.4, 1737.4]
    assert ours["naif_keywords"]["BODY_CODE"] == 301
    # focal2pixel_lines: ale negates ITRANSL when LRO flies backwards. Our rule flags
    # ale's image as backwards (its sign is flipped) and ours as forwards (not flipped).
    ip, pos = ale["instrument_pointing"], ale["instrument_position"]
    ale_direction = along_track_direction(ip["quaternions"][0], ip["constant_rotation"],
                                          pos["velocities"][0])
    assert ale_direction < 0 and ale["focal2pixel_lines"][1] == -142.857
    ip, pos = ours["instrument_pointing"], ours["instrument_position"]
    assert along_track_direction(ip["quaternions"][0], ip["constant_rotation"],
                                 pos["velocities"][0]) > 0
    assert ours["focal2pixel_lines"] == [0.0, 142.857, 0.0]


# ----------------------------------------------------------------------------- Galileo


def galileo(data_dir, **kwargs):
    d = data_dir / "galileo"
    kernels = kwargs.pop("kernels", [d / "ssiAddendum005.ti", d / "pck00008_europa.tpc"])
    return isd_from_cube(need(d / "5165r.cub"), kernels=kernels)


def test_galileo_with_explicit_kernels(data_dir, no_isisdata):
    isd = galileo(data_dir)
    assert isd["name_model"] == "USGS_ASTRO_FRAME_SENSOR_MODEL"
    assert isd["focal_length_model"]["focal_length"] == 1500.46655964  # no cover after 1994-04
    assert isd["detector_center"] == {"line": 399.5, "sample": 399.5}
    k1 = -0.000024976983626
    assert isd["optical_distortion"]["radial"]["coefficients"] == [0.0, -k1, 0.0]
    assert isd["radii"] == {"semimajor": 1564.13, "semiminor": 1560.93, "unit": "km"}
    assert isd["naif_keywords"]["BODY502_RADII"] == [1564.13, 1561.23, 1560.93]
    assert isd["naif_keywords"]["BODY_CODE"] == 502
    table_et = open_cube(data_dir / "galileo" / "5165r.cub").table("InstrumentPointing")["ET"]
    assert isd["center_ephemeris_time"] == table_et[0]
    assert isd["image_lines"] == isd["image_samples"] == 800
    assert isd["starting_detector_sample"] == isd["starting_detector_line"] == 0


def isis_ssi_focal_plane(s_isis, l_isis, k1):
    """ISIS SsiCamera, written out: detector = ISIS pixel (summing 1), focal plane from
    TRANSX/TRANSY about the boresight (400, 400), RadialDistortionMap u = d (1 + K1 r^2)."""
    x = 0.01524 * (s_isis - 400.0)
    y = 0.01524 * (l_isis - 400.0)
    f = 1.0 + k1 * (x * x + y * y)
    return x * f, y * f


def usgscsm_focal_plane(isd, line, sample):
    """usgscsm's frame model on the ISD: detector pixel, focal2pixel inverse, radial."""
    det_s = sample * isd["detector_sample_summing"] + isd["starting_detector_sample"]
    det_l = line * isd["detector_line_summing"] + isd["starting_detector_line"]
    s0, s1, s2 = isd["focal2pixel_samples"]
    l0, l1, l2 = isd["focal2pixel_lines"]
    m = np.array([[l1, l2], [s1, s2]])
    rhs = np.array([det_l - isd["detector_center"]["line"] - l0,
                    det_s - isd["detector_center"]["sample"] - s0])
    x, y = np.linalg.solve(m, rhs)
    c = isd["optical_distortion"]["radial"]["coefficients"]
    rr = x * x + y * y
    dr = c[0] + rr * (c[1] + rr * c[2])
    return x * (1 - dr), y * (1 - dr)


def test_galileo_reproduces_isis_ssi_geometry(data_dir, no_isisdata):
    isd = galileo(data_dir)
    k1 = -0.000024976983626
    worst = 0.0
    for s_isis in (0.5, 1.0, 200.0, 400.0, 612.25, 800.5):
        for l_isis in (0.5, 37.0, 400.0, 799.0, 800.5):
            ux, uy = isis_ssi_focal_plane(s_isis, l_isis, k1)
            cx, cy = usgscsm_focal_plane(isd, l_isis - 0.5, s_isis - 0.5)  # ISIS = CSM + 0.5
            worst = max(worst, abs(ux - cx), abs(uy - cy))
    # mm; 1 px = 0.01524 mm. ISIS maps detector -> focal plane with TRANSX/Y, usgscsm
    # inverts ITRANSS/L; the kernel's 65.6167979 is 1 / 0.01524 to 1e-10 only.
    assert worst < 1e-9
    # The two traps of ale-style Galileo ISDs, measured on the corner pixel: the
    # boresight as CSM centre is half a pixel off, and [K1] is a constant term.
    ale_style = dict(isd, detector_center={"line": 400.0, "sample": 400.0},
                     optical_distortion={"radial": {"coefficients": [k1, 0.0, 0.0]}})
    ux, uy = isis_ssi_focal_plane(0.5, 0.5, k1)
    ax, ay = usgscsm_focal_plane(ale_style, 0.0, 0.0)
    assert abs(ax - ux) / 0.01524 > 0.4


def test_galileo_ground_range_matches_isis_cam2map(data_dir, no_isisdata):
    """End to end through our sensor model: the image boundary on Europa's triaxial
    ellipsoid spans exactly the latitude/longitude range ISIS cam2map wrote into
    5165r.map.cub (DEFAULTRANGE=MINIMIZE walks the same pixel edges)."""
    from csm2map_core.camera import sensor_from_isd

    isd = galileo(data_dir)
    mapping = open_cube(need(data_dir / "galileo" / "5165r.map.cub")).mapping()
    edge = np.linspace(0.0, 800.0, 801)  # CSM pixel edges = ISIS 0.5 ... 800.5
    zero, full = np.zeros_like(edge), np.full_like(edge, 800.0)
    lines = np.concatenate([zero, full, edge, edge])
    samples = np.concatenate([edge, edge, zero, full])

    def ground_range(model_isd):
        xyz = sensor_from_isd(model_isd).image_to_ground(lines, samples, ellipsoid="triaxial")
        lat = np.degrees(np.arctan2(xyz[:, 2], np.hypot(xyz[:, 0], xyz[:, 1])))
        lon = np.degrees(np.arctan2(xyz[:, 1], xyz[:, 0])) % 360.0
        return np.array([lat.min(), lat.max(), lon.min(), lon.max()])

    isis = np.array([mapping["MinimumLatitude"], mapping["MaximumLatitude"],
                     mapping["MinimumLongitude"], mapping["MaximumLongitude"]])
    # measured 2e-11 deg (Europa: 1 deg = 27 km, so well under a millimetre)
    np.testing.assert_allclose(ground_range(isd), isis, rtol=0, atol=1e-8)
    # the ale-style traps (centre 400, radial [K1]) move the range by about 0.01 deg
    ale_style = dict(isd, detector_center={"line": 400.0, "sample": 400.0},
                     optical_distortion={"radial": {"coefficients": [-2.4976983626e-05]}})
    assert np.abs(ground_range(ale_style) - isis).max() > 5e-3


def test_galileo_label_kernels_from_isisdata(data_dir, tmp_path, monkeypatch):
    # The label names ssiAddendum003.ti and pck00008.tpc under $ISISDATA.
    iak = tmp_path / "galileo" / "kernels" / "iak"
    pck = tmp_path / "base" / "kernels" / "pck"
    iak.mkdir(parents=True)
    pck.mkdir(parents=True)
    shutil.copyfile(data_dir / "galileo" / "ssiAddendum005.ti", iak / "ssiAddendum003.ti")
    shutil.copyfile(data_dir / "galileo" / "pck00008_europa.tpc", pck / "pck00008.tpc")
    monkeypatch.setenv("ISISDATA", str(tmp_path))
    from_isisdata = galileo(data_dir, kernels=None)
    monkeypatch.delenv("ISISDATA")
    explicit = galileo(data_dir)
    assert differences(from_isisdata, explicit, rtol=0) == []


def test_galileo_without_kernels_is_a_kernel_error(data_dir, no_isisdata):
    with pytest.raises(KernelError) as info:
        galileo(data_dir, kernels=None)
    message = str(info.value)
    assert "ssiAddendum003.ti" in message and "--kernel" in message and "\n" not in message
    with pytest.raises(KernelError, match="pck00008.tpc"):
        galileo(data_dir, kernels=[data_dir / "galileo" / "ssiAddendum005.ti"])


# ----------------------------------------------------------------------------- bad input


def test_never_spiceinited_real_cube(data_dir):
    src = need(data_dir / "formats" / "FC21B0037339_15142232818F1C_3bands_truncated.cub")
    with pytest.raises(NotSpiceinitError) as info:
        isd_from_cube(src)
    message = str(info.value)
    assert "InstrumentPointing" in message and "spiceinit" in message
    assert "attach=true" in message and "--isd" in message and "\n" not in message


def test_never_spiceinited_written_cube(tmp_path):
    path = write_cube(tmp_path / "bare.cub", np.zeros((3, 4), np.float32), groups={
        "Instrument": {"SpacecraftName": "Mars_Reconnaissance_Orbiter", "InstrumentId": "CTX"},
        "Kernels": {"NaifFrameCode": -74021},
    })
    with pytest.raises(NotSpiceinitError, match="bare.cub: no InstrumentPointing"):
        isd_from_cube(path)


def test_unsupported_instrument_lists_supported(data_dir, tmp_path):
    # MOC-WA has a driver now: the same cube with an InstrumentId nobody supports
    cube = tmp_path / "unknown.cub"
    data = need(data_dir / "formats" / "e0902065.cal.sub.cub").read_bytes()
    cube.write_bytes(data.replace(b"InstrumentId          = MOC-WA",
                                  b"InstrumentId          = MOC-XX", 1))
    with pytest.raises(UnsupportedInstrumentError) as info:
        isd_from_cube(cube)
    message = str(info.value)
    assert "MOC-XX" in message and "MRO CTX" in message and "LRO NAC" in message
    assert "Galileo SSI" in message and "\n" not in message


def test_no_registered_instrument_is_listed_as_unsupported():
    from csm2map_core.isd.instruments import REGISTRY, UNSUPPORTED, Builder, lookup

    assert not set(REGISTRY) & set(UNSUPPORTED)
    for spacecraft, instrument in REGISTRY:
        assert isinstance(lookup(spacecraft, instrument), Builder)
    for spacecraft, instrument in UNSUPPORTED:
        assert isinstance(lookup(spacecraft.lower(), instrument.replace(" ", "_")), str)
    assert lookup("NOBODY", "NOTHING") is None


def test_cube_without_clock_conversion_says_how_to_fix(data_dir):
    # an ISIS 3.1 cube: no NaifKeywords, so no stored clock conversion
    with pytest.raises(KernelError, match="CLOCK_ET_.*688540926:0.*re-run spiceinit"):
        isd_from_cube(need(data_dir / "formats" / "e0902065.cal.sub.cub"))


def test_projected_cube_is_unsupported(data_dir):
    with pytest.raises(UnsupportedInstrumentError, match="no Instrument group"):
        isd_from_cube(need(data_dir / "formats" / "dawnEqui1.cub"))


# ----------------------------------------------------------------------------- load/save


def test_load_every_shared_isd(data_dir):
    paths = sorted((data_dir / "isds").glob("*.json")) + sorted((data_dir / "ctx").glob("*.json"))
    assert len(paths) >= 10
    for path in paths:
        isd = load_isd(path)
        assert isd["image_lines"] > 0


def test_save_and_load_round_trip(data_dir, tmp_path):
    isd = isd_from_cube(need(data_dir / CTX_1x1))
    back = load_isd(save_isd(isd, tmp_path / "ctx.json"))
    assert differences(back, isd, rtol=0) == []


@pytest.mark.parametrize(
    ("text", "match"),
    [("{not json", "not JSON"), ("[1, 2]", "not an ISD object"),
     ('{"name_model": "X"}', "name_model"),
     ('{"name_model": "USGS_ASTRO_FRAME_SENSOR_MODEL"}', "image_lines is missing")],
)
def test_load_bad_isd(tmp_path, text, match):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(IsdError, match=match) as info:
        load_isd(path)
    assert "\n" not in str(info.value)


def test_load_isd_with_mismatched_tables(data_dir, tmp_path):
    isd = json.loads((data_dir / "ctx" / "ctx_isis_isd.json").read_text())
    isd["instrument_pointing"]["quaternions"].pop()
    with pytest.raises(IsdError, match="instrument_pointing has 1 quaternions for 2"):
        load_isd(save_isd(isd, tmp_path / "x.json"))


# ----------------------------------------------------------------------------- fuzzing

_CTX_BYTES: dict[str, bytes] = {}


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(edits=st.lists(st.tuples(st.integers(0, 10**9), st.sampled_from(
    list(b"0123456789-+.,()=eE aZ\n\"'"))), min_size=1, max_size=4))
def test_corrupted_ctx_cube_raises_only_our_errors(data_dir, tmp_path, edits):
    """Random edits of the label text and the SPICE table bytes of a real cube never
    escape as anything but a csm2map error (or still give an ISD)."""
    if "ctx" not in _CTX_BYTES:
        _CTX_BYTES["ctx"] = need(data_dir / CTX_1x1).read_bytes()
    data = bytearray(_CTX_BYTES["ctx"])
    label_end = data.find(b"\nEnd\n")
    table_start, table_end = 66003, 66484  # the four SPICE tables (StartByte 66004 ...)
    for position, byte in edits:
        if position % 2:
            i = position // 2 % label_end
        else:
            i = table_start + position // 2 % (table_end - table_start)
        data[i] = byte
    path = tmp_path / "fuzz.cub"
    path.write_bytes(bytes(data))
    try:
        isd = isd_from_cube(path)
    except Csm2MapError as exc:
        assert "\n" not in str(exc)
    else:
        json.dumps(isd)


# ----------------------------------------------------------------------------- generic frame


def synthetic_frame_cube(path: Path, instrument: dict) -> Path:
    """A frame camera cube written from scratch: Euler-polynomial pointing and
    PolyFunction position (single epoch, as spiceinit writes framing cameras)."""
    pointing = TableSpec("InstrumentPointing", {
        "J2000Ang1": np.array([0.3, 0.01, 100.0]), "J2000Ang2": np.array([1.2, 0.02, 1.0]),
        "J2000Ang3": np.array([-2.0, 0.03, 1.0]),
    }, {"TimeDependentFrames": [-1, 1], "CkTableStartTime": 100.0, "CkTableEndTime": 100.0,
        "CkTableOriginalSize": 1})
    position = TableSpec("InstrumentPosition", {
        "J2000SVX": np.array([4000.0, 1.0, 100.0]), "J2000SVY": np.array([10.0, 1.0, 1.0]),
        "J2000SVZ": np.array([-20.0, 1.0, 1.0]),
    }, {"CacheType": "PolyFunction", "SpkTableStartTime": 100.0, "SpkTableEndTime": 100.0,
        "SpkTableOriginalSize": 1.0})
    body = TableSpec("BodyRotation", {
        "J2000Q0": np.array([1.0]), "J2000Q1": np.array([0.0]), "J2000Q2": np.array([0.0]),
        "J2000Q3": np.array([0.0]), "ET": np.array([100.0])}, {"TimeDependentFrames": [10014, 1]})
    sun = TableSpec("SunPosition", {
        "J2000X": np.array([1e8]), "J2000Y": np.array([0.0]), "J2000Z": np.array([0.0]),
        "ET": np.array([100.0])}, {"CacheType": "Linear"})
    naif = {"INS-1_FOCAL_LENGTH": 50.0, "INS-1_ITRANSS": [0.0, 100.0, 0.0],
            "INS-1_ITRANSL": [0.0, 0.0, 100.0], "INS-1_BORESIGHT_SAMPLE": 16.5,
            "INS-1_BORESIGHT_LINE": 12.5, "INS-1_OD_K": [0.0, 1e-4],
            "BODY499_RADII": [3396.19, 3396.19, 3376.2]}
    return write_cube(path, np.zeros((24, 32), np.float32), groups={
        "Instrument": instrument, "Kernels": {"NaifFrameCode": -1, "CameraVersion": 1},
    }, objects={"NaifKeywords": naif}, tables=[pointing, position, body, sun])


def test_generic_frame_camera_from_naif_keywords(tmp_path):
    path = synthetic_frame_cube(tmp_path / "frame.cub", {
        "SpacecraftName": "TEST SPACECRAFT", "InstrumentId": "FRAMER", "TargetName": "Mars",
        "Summing": 2})
    isd = isd_from_cube(path)
    assert isd["name_model"] == "USGS_ASTRO_FRAME_SENSOR_MODEL"
    assert isd["name_sensor"] == "FRAMER" and isd["name_platform"] == "TEST SPACECRAFT"
    assert isd["center_ephemeris_time"] == 100.0
    assert isd["focal_length_model"] == {"focal_length": 50.0}
    assert isd["detector_center"] == {"line": 12.0, "sample": 16.0}  # ISIS -> CSM: -0.5
    assert isd["optical_distortion"] == {"radial": {"coefficients": [0.0, 1e-4, 0.0]}}
    assert isd["detector_sample_summing"] == isd["detector_line_summing"] == 2
    assert (isd["image_lines"], isd["image_samples"]) == (24, 32)
    # single epoch: degree 0, the constant coefficients only (ISIS SetPolynomialDegree)
    assert isd["instrument_position"]["positions"] == [[4000.0, 10.0, -20.0]]
    assert "velocities" not in isd["instrument_position"]
    c, s = math.cos, math.sin
    a1, a2, a3 = 0.3, 1.2, -2.0
    r3 = lambda a: np.array([[c(a), s(a), 0], [-s(a), c(a), 0], [0, 0, 1]])  # noqa: E731
    r1 = lambda a: np.array([[1, 0, 0], [0, c(a), s(a)], [0, -s(a), c(a)]])  # noqa: E731
    expected = r3(a3) @ r1(a2) @ r3(a1)
    w, x, y, z = isd["instrument_pointing"]["quaternions"][0]
    got = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    np.testing.assert_allclose(got, expected, atol=1e-14)
    assert isd["naif_keywords"]["BODY_CODE"] == 499
    assert isd["naif_keywords"]["BODY_FRAME_CODE"] == 10014
    assert isd["radii"] == {"semimajor": 3396.19, "semiminor": 3376.2, "unit": "km"}


def test_unknown_line_scanner_is_unsupported(tmp_path):
    path = synthetic_frame_cube(tmp_path / "ls.cub", {
        "SpacecraftName": "TEST SPACECRAFT", "InstrumentId": "PUSHBROOM", "TargetName": "Mars",
        "LineExposureDuration": 1.0})
    with pytest.raises(UnsupportedInstrumentError, match="'PUSHBROOM'; supported: "):
        isd_from_cube(path)
