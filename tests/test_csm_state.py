"""CSM model states: formats, the camera they give, adjustments, csminit, provenance.

Fixtures are made here from shared data (states written from ISDs, csminit'd copies of
spiceinit'd cubes in tmp folders). Expected figures come from the definitions: the
state of an ISD must give that ISD's camera (to the bit where the code paths are the
same), csminit's label rules as read in ISIS's csminit.cpp, and the ground shift of a
position bias or a roll from the geometry of the ray (a tangent plane at the point).
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import data_root, golden_root, need
from instrument_cases import case_names, grid_points, load_case
from test_history import appended_entry

from csm2map_core.camera import sensor_from_isd
from csm2map_core.camera.state import (
    CsmState,
    format_state,
    parse_state,
    read_state,
    sensor_from_state,
    state_from_isd,
    write_state,
)
from csm2map_core.cube import open_cube
from csm2map_core.errors import Csm2MapError, StateError

REPO = Path(__file__).resolve().parents[1]

# --------------------------------------------------------------------- helpers


def _isd_cases() -> list[tuple[str, Path | None]]:
    """(id, source) of every ISD to round-trip: instrument cases with an expected ISD,
    our ISDs of the real spiceinit'd cubes, and the ISDs the usgscsm golden vectors name."""
    out = [(f"case:{n}", None) for n in case_names() if not load_case(n).held_back]
    cubes = data_root() / "instruments" / "cubes"
    out += [(f"cube:{p.name}", p) for p in sorted(cubes.glob("*.cub"))]
    if golden_root().exists():
        for ref in sorted(golden_root().glob("*.usgscsm.json")):
            name = json.loads(ref.read_text())["isd"]
            for sub in ("ctx", "isds", ""):
                if (data_root() / sub / name).exists():
                    out.append((f"golden:{name}", data_root() / sub / name))
                    break
    return out


def _load(ident: str, path: Path | None) -> dict:
    if ident.startswith("cube:"):
        return _isd_of_cube(path)
    if path is not None:
        return json.loads(path.read_text())
    return load_case(ident.split(":", 1)[1]).expected()


def _isd_of_cube(cube: Path, kernels=None) -> dict:
    from csm2map_core.isd.builder import isd_from_cube

    return isd_from_cube(cube, kernels=kernels)


def isistools(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "csm2map_core", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd,
                          env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"})


def _ctx_cube() -> Path:
    return need(data_root() / "ctx" / "ctxTestImage.cub")


def _galileo() -> tuple[Path, list[Path]]:
    g = data_root() / "galileo"
    return need(g / "5165r.cub"), [need(g / "ssiAddendum005.ti"),
                                   need(g / "pck00008_europa.tpc")]


def _lronac() -> Path:
    return need(data_root() / "formats" / "M143947267L.cal.echo.crop.cub")


# ------------------------------------------------------------------- round trips

def _round_trip(ident: str, isd: dict) -> str:
    """'' when the ISD's state gives its camera (and its text survives a round), else
    what differs; 'no usgscsm form' for a camera that has no usgscsm state."""
    model = sensor_from_isd(isd)
    try:
        state = state_from_isd(isd, ident)
    except StateError as exc:
        # ISIS's own distortion maps and ISIS's framelet layouts of push-frame crops and
        # even/odd cubes have no usgscsm form: the refusals allowed
        assert ((model.focal.distortion.isis and "usgscsm's state has no form" in str(exc))
                or (model.kind == "pushframe" and "have no form in it" in str(exc))), exc
        return "no usgscsm form"
    text = format_state(state)
    again = parse_state(text, ident)
    if format_state(again) != text:
        return "text changed"
    ours = sensor_from_state(again)
    if ours.image_size != model.image_size or type(ours) is not type(model):
        return "another model"
    line, sample = grid_points(isd)
    ground = model.image_to_ground(line, sample, 0.0)
    hit = np.isfinite(ground).all(axis=1)
    if hit.any():
        direct = model.ground_to_image(ground[hit], tolerance=1e-10)
        back = ours.ground_to_image(ground[hit], tolerance=1e-10)
        both = np.isfinite(direct).all(axis=1)
        worst = float(np.max(np.abs(back[both] - direct[both]), initial=0.0))
        if not np.isfinite(back[both]).all() or worst > 1e-9:
            return f"ground_to_image differs by {worst:.3g} px"
    look = np.max(np.abs(model.look_vector(line, sample) - ours.look_vector(line, sample)))
    return "" if look <= 1e-12 else f"look vectors differ by {look:.3g}"


def test_isd_state_model_round_trip_on_every_isd_that_builds():
    cases = _isd_cases()
    need(data_root() / "instruments")
    done, refused, failed = [], [], []
    for ident, path in cases:
        try:
            isd = _load(ident, path)
            sensor_from_isd(isd)
        except Csm2MapError:
            continue  # no ISD or no camera to compare: not a case of this test
        outcome = _round_trip(ident, isd)
        (done if not outcome else refused if outcome == "no usgscsm form" else
         failed).append(f"{ident}: {outcome}" if outcome else ident)
    assert not failed, failed
    kinds = {k.split(":")[0] for k in done}
    assert len(done) >= 30 and kinds >= {"case", "cube"}, (done, refused)


def test_msgpack_state_reads_as_the_text_state(tmp_path):
    import msgpack

    isd = json.loads(need(data_root() / "ctx" / "ctx_isd.json").read_text())
    state = state_from_isd(isd, "ctx")
    binary = tmp_path / "ctx.isd"
    binary.write_bytes(msgpack.packb(dict(state.data), use_bin_type=True))
    assert binary.read_bytes()[0] in (0xDE, 0xDF) or 0x80 <= binary.read_bytes()[0] <= 0x8F
    back = read_state(binary)
    assert back.model_name == state.model_name
    assert format_state(back) == format_state(state)


def test_asp_adjusted_state_file_reads(tmp_path):
    # ASP's *.adjusted_state.json is getModelState() and a newline: the text form
    isd = json.loads(need(data_root() / "ctx" / "ctx_isd.json").read_text())
    state = state_from_isd(isd, "ctx")
    path = tmp_path / "run-ctx.adjusted_state.json"
    path.write_text(state.model_name + "\n" + json.dumps(dict(state.data), indent=4) + "\n")
    assert format_state(read_state(path)) == format_state(state)


def test_isd_state_out_writes_usgscsm_text(tmp_path):
    cube = _ctx_cube()
    out = tmp_path / "ctx.state.json"
    r = isistools("isd", cube, "-o", tmp_path / "ctx.json", "--state-out", out)
    assert r.returncode == 0, r.stderr
    text = out.read_text()
    first, rest = text.split("\n", 1)
    assert first == "USGS_ASTRO_LINE_SCANNER_SENSOR_MODEL"
    data = json.loads(rest)
    assert list(data) == sorted(data)  # usgscsm's (nlohmann's) key order
    for key in ("m_positions", "m_velocities", "m_quaternions", "m_intTimeLines",
                "m_currentParameterValue", "m_halfTime", "m_flyingHeight", "m_halfSwath",
                "m_gsd", "m_covariance", "m_referencePointXyz", "m_parameterType"):
        assert key in data
    assert data["m_currentParameterValue"] == [0.0] * 16
    assert data["m_numPositions"] == len(data["m_positions"])
    isd = json.loads((tmp_path / "ctx.json").read_text())
    # units: metres (the ISD's radii are km)
    assert data["m_majorAxis"] == pytest.approx(isd["radii"]["semimajor"] * 1000.0)
    # usgscsm's updateState: the half swath is gsd * samples / 2
    assert data["m_halfSwath"] == pytest.approx(data["m_gsd"] * data["m_nSamples"] / 2)


#: The keys of usgscsm's getModelMap (what its getModelState writes), as read in its
#: UsgsAstroLsSensorModel.cpp, UsgsAstroPushFrameSensorModel.cpp, UsgsAstroFrameSensorModel.cpp.
USGSCSM_SCANNER_KEYS = {
    "m_modelName", "m_startingDetectorSample", "m_startingDetectorLine", "m_imageIdentifier",
    "m_sensorName", "m_nLines", "m_nSamples", "m_platformFlag", "m_startingEphemerisTime",
    "m_centerEphemerisTime", "m_detectorSampleSumming", "m_detectorLineSumming", "m_ikCode",
    "m_focalLength", "m_zDirection", "m_distortionType", "m_opticalDistCoeffs", "m_iTransS",
    "m_iTransL", "m_detectorSampleOrigin", "m_detectorLineOrigin", "m_majorAxis",
    "m_minorAxis", "m_platformIdentifier", "m_sensorIdentifier", "m_minElevation",
    "m_maxElevation", "m_dtEphem", "m_t0Ephem", "m_dtQuat", "m_t0Quat", "m_numPositions",
    "m_numQuaternions", "m_positions", "m_velocities", "m_quaternions",
    "m_currentParameterValue", "m_parameterType", "m_gsd", "m_flyingHeight", "m_halfSwath",
    "m_halfTime", "m_covariance", "m_referencePointXyz", "m_sunPosition", "m_sunVelocity"}
USGSCSM_KEYS = {
    "USGS_ASTRO_LINE_SCANNER_SENSOR_MODEL": USGSCSM_SCANNER_KEYS | {
        "m_intTimeLines", "m_intTimeStartTimes", "m_intTimes"},
    "USGS_ASTRO_PUSH_FRAME_SENSOR_MODEL": USGSCSM_SCANNER_KEYS | {
        "m_exposureDuration", "m_interframeDelay", "m_frameletHeight", "m_frameletsFlipped",
        "m_frameletsOrderReversed", "m_numLinesOverlap", "m_reducedframeletHeight",
        "m_nReducedLines"},
    "USGS_ASTRO_FRAME_SENSOR_MODEL": {
        "m_modelName", "m_sensorName", "m_platformName", "m_focalLength", "m_iTransS",
        "m_iTransL", "m_boresight", "m_transX", "m_transY", "m_lineJitter", "m_sampleJitter",
        "m_lineTimes", "m_majorAxis", "m_minorAxis", "m_spacecraftVelocity", "m_sunPosition",
        "m_startingDetectorSample", "m_startingDetectorLine", "m_detectorSampleSumming",
        "m_detectorLineSumming", "m_targetName", "m_ifov", "m_instrumentID",
        "m_focalLengthEpsilon", "m_ccdCenter", "m_minElevation", "m_maxElevation",
        "m_distortionType", "m_opticalDistCoeffs", "m_originalHalfLines",
        "m_originalHalfSamples", "m_spacecraftName", "m_pixelPitch", "m_ephemerisTime",
        "m_nLines", "m_nSamples", "m_currentParameterValue", "m_imageIdentifier",
        "m_collectionIdentifier", "m_referencePointXyz", "m_currentParameterCovariance"},
}


def test_written_states_hold_the_keys_usgscsm_writes():
    seen = set()
    isds = [json.loads(need(data_root() / "ctx" / "ctx_isd.json").read_text()),
            json.loads(need(data_root() / "isds" / "galileossi_isd.json").read_text())]
    for state in [state_from_isd(isd, "x") for isd in isds] + [_push_frame_state()]:
        assert set(state.data) == USGSCSM_KEYS[state.model_name], state.model_name
        seen.add(state.model_name)
    assert seen == set(USGSCSM_KEYS)


# ------------------------------------------------------------ adjusted parameters


def _ctx_state() -> CsmState:
    return state_from_isd(_isd_of_cube(_ctx_cube()), "ctx")


def _with_params(state: CsmState, values: dict[str, float]) -> CsmState:
    from csm2map_core.camera.state import SCANNER_PARAMETERS

    names = [n.strip() for n in SCANNER_PARAMETERS]
    params = list(state.parameters)
    for name, v in values.items():
        params[names.index(name)] = v
    data = {**state.data, "m_currentParameterValue": params}
    return CsmState(state.model_name, data, state.source)


def _tangent_plane_shift(pos, look, ground, radii):
    """Where the ray (pos, look) meets the tangent plane of the biaxial ellipsoid at
    ``ground``, minus ``ground``."""
    a, b = radii
    n = ground / np.array([a * a, a * a, b * b])
    n /= np.linalg.norm(n)
    t = np.dot(ground - pos, n) / np.dot(look, n)
    return pos + t * look - ground


def _unit(v):
    return v / np.linalg.norm(v)


def _push_frame_state() -> CsmState:
    """The state of the first instrument case with a push-frame ISD whose state exists."""
    for name in case_names():
        case = load_case(name)
        if case.held_back:
            continue
        isd = case.expected()
        if isd.get("name_model") == "USGS_ASTRO_PUSH_FRAME_SENSOR_MODEL":
            try:
                return state_from_isd(isd, name)
            except StateError:
                continue
    need(data_root() / "instruments" / "a push-frame case")
    raise AssertionError("unreachable")


@pytest.mark.parametrize("which", ["line scanner", "push frame"])
def test_in_track_bias_moves_the_centre_ground_point_along_track(which):
    state = _ctx_state() if which == "line scanner" else _push_frame_state()
    base = sensor_from_state(state)
    moved = sensor_from_state(_with_params(state, {"IT Pos. Bias": 100.0}))
    nl, ns = base.image_size
    c = (nl / 2.0, ns / 2.0)
    g0 = base.image_to_ground(*c)[0]
    g1 = moved.image_to_ground(*c)[0]
    # in-track direction from usgscsm's definition: (r x v) x ... = c x r_hat
    pos, vel = base.sensor_position(*c)[0], _velocity_at(state, base, c[0])
    r_hat = _unit(pos)
    cross = _unit(np.cross(pos, vel))
    in_track = np.cross(cross, r_hat)
    look = base.look_vector(*c)[0]
    want = _tangent_plane_shift(pos + 100.0 * in_track, look, g0, base.radii)
    shift = g1 - g0
    assert np.linalg.norm(shift) == pytest.approx(np.linalg.norm(want), rel=0.01)
    assert np.dot(_unit(shift), _unit(want)) > 0.9999
    assert 99.0 < np.linalg.norm(shift) < 101.0 * 1.05
    # and the point seen there comes back to the centre pixel through the moved camera
    back = moved.ground_to_image(g1[None, :], tolerance=1e-9)[0]
    assert np.allclose(back, c, atol=1e-6 if which == "line scanner" else 1e-4)


def _velocity_at(state: CsmState, model, line: float) -> np.ndarray:
    from csm2map_core.camera.interpolation import lagrange_uniform

    vel = np.asarray(state.data["m_velocities"]).reshape(-1, 3)
    t = float(model.line_time(line)) - model.center_time
    return lagrange_uniform(vel, state.data["m_t0Ephem"], state.data["m_dtEphem"], [t])[0]


def test_roll_offset_moves_the_centre_ground_point_across_track_by_range_times_angle():
    from csm2map_core.camera.interpolation import lagrange_uniform
    from csm2map_core.isd.quaternions import quaternion_to_matrix

    state = _ctx_state()
    base = sensor_from_state(state)
    theta = 2e-4  # rad: omega = Omega Bias / m_flyingHeight (usgscsm)
    moved = sensor_from_state(_with_params(
        state, {"Omega Bias": theta * state.data["m_flyingHeight"]}))
    nl, ns = base.image_size
    c = (nl / 2.0, ns / 2.0)
    g0, g1 = base.image_to_ground(*c)[0], moved.image_to_ground(*c)[0]
    pos, look = base.sensor_position(*c)[0], base.look_vector(*c)[0]
    # camera -> body rotation at the line's time from the state's quaternions (x,y,z,w)
    q = np.asarray(state.data["m_quaternions"]).reshape(-1, 4)
    t = float(base.line_time(c[0])) - base.center_time
    x, y, z, w = lagrange_uniform(q, state.data["m_t0Quat"], state.data["m_dtQuat"], [t])[0]
    axis = quaternion_to_matrix(np.array([w, x, y, z]))[:, 0]  # omega: about camera x
    rotated = (look * np.cos(theta) + np.cross(axis, look) * np.sin(theta)
               + axis * np.dot(axis, look) * (1 - np.cos(theta)))
    want = _tangent_plane_shift(pos, rotated, g0, base.radii)
    shift = g1 - g0
    assert np.linalg.norm(shift) == pytest.approx(np.linalg.norm(want), rel=0.01)
    assert np.dot(_unit(shift), _unit(want)) > 0.9999
    # across track: along the cross-track axis, by range * angle / cos(emission)
    cross = _unit(np.cross(pos, _velocity_at(state, base, c[0])))
    assert abs(np.dot(_unit(shift), cross)) > 0.99
    slant = np.linalg.norm(g0 - pos)
    normal = _unit(g0 / np.array([base.radii[0] ** 2, base.radii[0] ** 2, base.radii[1] ** 2]))
    assert np.linalg.norm(shift) == pytest.approx(slant * theta / abs(np.dot(look, normal)),
                                                  rel=0.02)


def test_zero_adjustments_take_the_unadjusted_kernels():
    state = _ctx_state()
    assert sensor_from_state(state)._adj == ()
    assert sensor_from_state(_with_params(state, {"IT Pos. Bias": 1.0}))._adj != ()


def test_product_of_an_adjusted_state_is_shifted_by_the_bias(tmp_path):
    from csm2map_core.job.pipeline import Projector

    cube = _ctx_cube()
    state = _ctx_state()
    plain, biased = tmp_path / "plain.json", tmp_path / "biased.json"
    write_state(state, plain)
    write_state(_with_params(state, {"IT Pos. Bias": 100.0}), biased)
    a = Projector.from_cube(cube, state=plain, shape_model="ellipsoid")
    b = Projector.from_cube(cube, state=biased, shape_model="ellipsoid", map_file=None)
    b = b.with_grid(a.grid)  # the same map grid: the image moves under it
    nl, ns = a.sensor.image_size
    c = (nl / 2.0, ns / 2.0)
    x, y = a.image_to_map(np.array([c[0]]), np.array([c[1]]))
    # the map point the unadjusted centre pixel sees: the biased camera sees it where
    # the 100 m ground shift, in lines of the unadjusted camera, puts it
    line_b, sample_b = b.map_to_image(x, y)
    g0 = a.sensor.image_to_ground(*c)[0]
    g1 = b.sensor.image_to_ground(*c)[0]
    per_line = (a.sensor.image_to_ground(c[0] + 1, c[1])[0]
                - a.sensor.image_to_ground(c[0] - 1, c[1])[0]) / 2.0
    want = -np.dot(g1 - g0, per_line) / np.dot(per_line, per_line)
    assert line_b[0] - c[0] == pytest.approx(want, rel=0.01)
    assert abs(want) * np.linalg.norm(per_line) == pytest.approx(100.0, rel=0.05)
    pa, pb = a.project(), b.project()
    assert not np.array_equal(pa.values, pb.values, equal_nan=True)


# ---------------------------------------------------------------------- csminit

#: From ISIS's csminit.cpp: the Kernels keywords it deletes, and the blobs it deletes
#: before writing Object = String / Name = CSMState (ModelName, PluginName).
CSMINIT_DELETED_KERNEL_KEYWORDS = [
    "LeapSecond", "TargetAttitudeShape", "TargetPosition", "InstrumentPointing",
    "InstrumentPointingQuality", "Instrument", "SpacecraftClock", "InstrumentPositionQuality",
    "InstrumentPosition", "InstrumentAddendum", "EXTRA", "Source", "SpacecraftPointing",
    "SpacecraftPosition", "CameraVersion", "ElevationModel", "Frame", "StartPadding",
    "EndPadding", "RayTraceEngine", "OnError", "Tolerance"]
CSMINIT_DELETED_TABLES = ["InstrumentPointing", "InstrumentPosition", "BodyRotation",
                          "SunPosition", "CameraStatistics"]


def _check_csminit_label(src: Path, out: Path, isd: dict) -> None:
    before, after = open_cube(src), open_cube(out)
    # groups: Instrument kept (TargetName, InstrumentId present), CsmInfo written
    inst_b, inst_a = before.group("Instrument"), after.group("Instrument")
    for key, value in inst_b.items():
        assert inst_a[key] == value
    info = after.group("CsmInfo")
    assert set(info) == {"CSMPlatformID", "CSMInstrumentId", "ReferenceTime",
                         "ModelParameterNames", "ModelParameterUnits", "ModelParameterTypes"}
    state = read_blob_state(out)
    frame = state.model_name == "USGS_ASTRO_FRAME_SENSOR_MODEL"
    assert info["CSMPlatformID"] == isd["name_platform"]
    assert info["CSMInstrumentId"] == isd["name_sensor"]
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z", info["ReferenceTime"])
    n = 7 if frame else 16
    assert len(info["ModelParameterNames"]) == len(info["ModelParameterUnits"]) == n
    assert info["ModelParameterTypes"] == ["REAL"] * n
    if not frame:  # usgscsm's names keep their padding in the label text
        assert '"IT Pos. Bias   ", "CT Pos. Bias   ", "Rad Pos. Bias  "' in after.label_text
        assert info["ModelParameterUnits"] == ["m"] * 16
    else:
        assert info["ModelParameterUnits"] == ["m"] * 3 + ["radians"] * 4
    # Kernels: ShapeModel Null, spiceinit's keywords gone, the rest kept
    kb, ka = before.group("Kernels") or {}, after.group("Kernels")
    assert "ShapeModel" in ka and ka["ShapeModel"] is None  # the text Null
    assert re.search(r"(?m)^\s*ShapeModel\s*=\s*Null\s*$", after.label_text)
    for key in CSMINIT_DELETED_KERNEL_KEYWORDS:
        assert key not in ka
    for key in set(kb) - set(CSMINIT_DELETED_KERNEL_KEYWORDS) - {"ShapeModel"}:
        assert ka[key] == kb[key]
    # objects: SPICE tables gone, other tables kept, the blob, NaifKeywords from the ISD
    for name in CSMINIT_DELETED_TABLES:
        assert not after.has_table(name)
    kept = [t for t in before.table_names() if t not in CSMINIT_DELETED_TABLES]
    assert after.table_names() == kept
    for name in kept:
        ta, tb = after.table(name), before.table(name)
        assert ta.records == tb.records and list(ta.fields) == list(tb.fields)
        for key in tb.fields:
            assert np.array_equal(ta.fields[key], tb.fields[key])
    blob = re.search(r"(?ms)^Object = String\n(.*?)^End_Object", after.label_text).group(1)
    keys = re.findall(r"(?m)^\s*(\w+)\s*=", blob)
    assert keys == ["Name", "StartByte", "Bytes", "ModelName", "PluginName"]
    assert re.search(r"Name\s*=\s*CSMState", blob)
    assert re.search(r"PluginName\s*=\s*UsgsAstroPluginCSM", blob)
    assert re.search(rf"ModelName\s*=\s*{state.model_name}", blob)
    assert after.label_text.count("Object = NaifKeywords") == 1
    naif = after.naif_keywords()
    for key, value in isd["naif_keywords"].items():
        got = naif[key]
        if isinstance(value, list) and all(isinstance(v, (int, float)) for v in value):
            assert np.array_equal(np.asarray(got, float), np.asarray(value, float))
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            assert float(got) == float(value)
        else:
            assert str(got) == str(value) or got == value
    # the pixels are the same bytes
    assert np.array_equal(before.read_raw(), after.read_raw())
    params = appended_entry(before.history(), after.history(), "csminit")
    assert params["FROM"] == str(src) and params["TO"] == str(out)


def read_blob_state(cube: Path) -> CsmState:
    from csm2map_core.camera.source import cube_state

    return cube_state(open_cube(cube))


def _csminit(src: Path, out: Path, *extra) -> Path:
    r = isistools("csminit", src, out, *extra)
    assert r.returncode == 0, r.stderr
    return out


def _product(cube: Path, out: Path, *extra) -> np.ndarray:
    import rasterio

    r = isistools("csm2map", cube, out, "-q", *extra)
    assert r.returncode == 0, r.stderr
    with rasterio.open(out) as ds:
        return ds.read()


@pytest.mark.parametrize("which", ["ctx", "lronac"])
def test_csminit_line_scanner_projects_bit_for_bit(tmp_path, which):
    src = _ctx_cube() if which == "ctx" else _lronac()
    out = _csminit(src, tmp_path / f"{which}.csm.cub")
    isd = _isd_of_cube(src)
    _check_csminit_label(src, out, isd)
    a = _product(src, tmp_path / "spice.tif", "--shape-model", "ellipsoid")
    b = _product(out, tmp_path / "csm.tif")  # ShapeModel Null: the state's ellipsoid
    assert np.array_equal(a, b, equal_nan=True)
    # the camera itself: bit for bit on the 15 x 15 grid, both ways
    spice = sensor_from_isd(isd)
    csm = sensor_from_state(read_blob_state(out))
    line, sample = grid_points(isd)
    ga, gb = spice.image_to_ground(line, sample), csm.image_to_ground(line, sample)
    assert np.array_equal(ga, gb, equal_nan=True)
    ok = np.isfinite(ga).all(axis=1)
    assert np.array_equal(spice.ground_to_image(ga[ok]), csm.ground_to_image(ga[ok]))


def test_csminit_galileo_frame(tmp_path):
    src, kernels = _galileo()
    args = [x for k in kernels for x in ("--kernel", k)]
    out = _csminit(src, tmp_path / "5165r.csm.cub", *args)
    isd = _isd_of_cube(src, kernels)
    _check_csminit_label(src, out, isd)
    spice = sensor_from_isd(isd)
    csm = sensor_from_state(read_blob_state(out))
    line, sample = grid_points(isd)
    ga = spice.image_to_ground(line, sample)
    assert np.array_equal(ga, csm.image_to_ground(line, sample), equal_nan=True)
    ok = np.isfinite(ga).all(axis=1)
    assert np.array_equal(spice.ground_to_image(ga[ok]), csm.ground_to_image(ga[ok]))
    # Europa is triaxial in the PCK but a state's target is its biaxial ellipsoid (as
    # ISIS's CSMCamera): the same camera is the spiceinit'd cube seen through the state
    assert csm.triaxial_radii == (csm.radii[0], csm.radii[0], csm.radii[1])
    state = tmp_path / "5165r.state.json"
    r = isistools("isd", src, "--state-out", state, "-o", tmp_path / "5165r.json", *args)
    assert r.returncode == 0, r.stderr
    a = _product(src, tmp_path / "spice.tif", "--state", state, "--map",
                 "sinusoidal.map")
    b = _product(out, tmp_path / "csm.tif", "--map", "sinusoidal.map")
    assert np.array_equal(a, b, equal_nan=True)


def test_csminit_in_place_and_with_state(tmp_path):
    import shutil

    src = tmp_path / "ctx.cub"
    shutil.copy(_ctx_cube(), src)
    state = tmp_path / "ctx.state.json"
    write_state(_with_params(_ctx_state(), {"IT Pos. Bias": 5.0}), state)
    r = isistools("csminit", src, "--in-place", "--state", state, "--shape-model", "Null")
    assert r.returncode == 0, r.stderr
    st = read_blob_state(src)
    assert st.adjusted_parameters() == {"IT Pos. Bias": 5.0}
    assert not open_cube(src).has_table("InstrumentPointing")
    info = isistools("cube-info", src)
    assert ("camera           CSM state, model USGS_ASTRO_LINE_SCANNER_SENSOR_MODEL, "
            "adjusted parameters: IT Pos. Bias = 5") in info.stdout


def test_isis_warp_of_a_csm_camera_is_the_reverse_driver_from_128(tmp_path):
    # cam2map gives ISIS's CSMCamera (type Csm) no driver of its own: the reverse
    # driver with Camera's default tiling hint, SetGeometricTilingHint(128, 8)
    from csm2map_core.job.pipeline import Projector

    out = _csminit(_ctx_cube(), tmp_path / "ctx.csm.cub")
    csm = Projector.from_cube(out, warp="isis").isis_warper
    spice = Projector.from_cube(_ctx_cube(), warp="isis", shape_model="ellipsoid").isis_warper
    assert (csm.driver, csm.tile) == ("reverse", 128)
    assert spice.driver == "forward"


def test_batch_takes_one_state_per_cube(tmp_path):
    import shutil

    from csm2map_core.cli import build_parser
    from csm2map_core.cli.batch_cmd import _cube_items

    for stem in ("a", "b"):
        shutil.copy(_ctx_cube(), tmp_path / f"{stem}.cub")
    args = build_parser().parse_args(["csm2map-batch", str(tmp_path / "*.cub"), "--out-dir",
                                      str(tmp_path / "maps"), "--state",
                                      str(tmp_path / "ba" / "run-{stem}.adjusted_state.json")])
    items = _cube_items(args)
    assert [i.params.state.name for i in items] == ["run-a.adjusted_state.json",
                                                    "run-b.adjusted_state.json"]


def test_provenance_in_the_product(tmp_path):
    import rasterio

    out = _csminit(_ctx_cube(), tmp_path / "ctx.csm.cub")
    tif = tmp_path / "ctx.tif"
    _product(out, tif)
    with rasterio.open(tif) as ds:
        tags = ds.tags()
    st = read_blob_state(out)
    assert tags["CAMERA_SOURCE"] == "state"
    assert tags["CAMERA_MODEL_NAME"] == st.model_name
    assert tags["CAMERA_STATE_SHA256"] == st.digest
    assert tags["CAMERA_MODEL_TYPE"] == "csm" and tags["BUNDLE_ADJUST_PREFIX"] == "NONE"
    assert tags["INPUT_IMAGE_FILE"] == str(out) and tags["CAMERA_FILE"] == str(out)
    assert tags["SHAPE_MODEL"].startswith("ellipsoid 3396190.0 3396190.0 3376200.0")
    assert json.loads(tags["CSM2MAP_PARAMETERS"])["input"] == str(out)
    spice_tif = tmp_path / "spice.tif"
    _product(_ctx_cube(), spice_tif, "--shape-model", "ellipsoid")
    with rasterio.open(spice_tif) as ds:
        spice = ds.tags()
    assert (spice["CAMERA_SOURCE"], spice["CAMERA_MODEL_TYPE"]) == ("tables", "isis")
    assert spice["CAMERA_FILE"] == str(_ctx_cube())
    side = (tmp_path / "ctx.pvl").read_text()
    assert 'CAMERA_STATE_SHA256  = "' + st.digest + '"' in side
    from csm2map_core.projection.mapfile import load_mapping

    assert load_mapping(tmp_path / "ctx.pvl")["ProjectionName"] == "Equirectangular"
    compared = isistools("csm2map-compare", tif, tif)
    assert compared.returncode == 0, compared.stderr
    assert "CAMERA_SOURCE = state" in compared.stdout
    assert f"CAMERA_STATE_SHA256 = {st.digest}" in compared.stdout


# -------------------------------------------------------------------- bad input


def _state_text(**changes) -> str:
    data = {**_ctx_state().data, **changes}
    return "USGS_ASTRO_LINE_SCANNER_SENSOR_MODEL\n" + json.dumps(data)


def _fails(tmp_path, *args) -> str:
    out = tmp_path / "out.tif"
    r = isistools("csm2map", *args, out, "-q")
    assert r.returncode == 1
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not out.exists() and not (tmp_path / "out.pvl").exists()
    assert not list(tmp_path.glob(".out*"))
    return r.stderr


def test_truncated_blob_is_one_line(tmp_path):
    out = _csminit(_ctx_cube(), tmp_path / "ctx.csm.cub")
    from csm2map_core.cube.tables import find_object

    blob = find_object(open_cube(out).label, "String", "CSMState")
    end = int(blob["StartByte"]) - 1 + int(blob["Bytes"])
    cut = tmp_path / "cut.cub"
    cut.write_bytes(out.read_bytes()[:end - 500])  # into the state's blob
    err = _fails(tmp_path, cut)
    assert "CSMState" in err and "truncated" in err


def test_unknown_model_name_is_one_line(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(_state_text(m_modelName="USGS_ASTRO_TELESCOPE_MODEL"))
    err = _fails(tmp_path, _ctx_cube(), "--state", bad)
    assert "model name 'USGS_ASTRO_TELESCOPE_MODEL' is unknown" in err
    sar = tmp_path / "sar.json"
    sar.write_text(_state_text(m_modelName="USGS_ASTRO_SAR_SENSOR_MODEL"))
    assert "SAR model state" in _fails(tmp_path, _ctx_cube(), "--state", sar)


def test_json_without_model_name_is_one_line(tmp_path):
    data = dict(_ctx_state().data)
    del data["m_modelName"]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    assert "no m_modelName" in _fails(tmp_path, _ctx_cube(), "--state", bad)
    isd = tmp_path / "isd.json"
    isd.write_text(need(data_root() / "ctx" / "ctx_isd.json").read_text())
    assert "is an ISD" in _fails(tmp_path, _ctx_cube(), "--state", isd)


def test_image_size_mismatch_is_one_line(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(_state_text(m_nLines=4096))
    err = _fails(tmp_path, _ctx_cube(), "--state", bad)
    assert "the state is of a 20 x 4096 image" in err
    r = isistools("csminit", _ctx_cube(), tmp_path / "x.cub", "--state", bad)
    assert r.returncode == 1 and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.cub").exists()
