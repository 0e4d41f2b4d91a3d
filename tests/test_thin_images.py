"""Images of any shape: ISIS's 4096 x 3 line-scan fixture, 1- and 2-line crops of it,
1 x N and N x 1 crops of the demo frame, and a strip that covers a sliver of a large
user range all project, with the same pixels under every threading layer and job count.

The line scanner is ISIS's LineScannerCube fixture (``isis_tests/LineScannerImage``):
its label, its SPICE (ISIS's JSON form) written as the cube's tables, and generated
pixels. We have no Kaguya TC ISD builder, so the test registers one, set up as ISIS's
KaguyaTcCamera sets the camera up (start time of the clock count, LineSamplingInterval,
detector origin at the boresight, Kaguya's LISM distortion with the boresight offset),
and passes the ISD to the job with ``--isd``. ISIS's own cam2map output of the fixture
(``projDefaultLineScanner.pvl``) is the reference for the grid.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rasterio
from conftest import need

from csm2map_core.cube.label import get_object, parse_label, plain
from csm2map_core.cube.reader import open_cube
from csm2map_core.cube.writer import TableSpec, write_cube
from csm2map_core.isd import instruments
from csm2map_core.isd.builder import isd_from_cube, save_isd
from csm2map_core.isd.instruments.base import clock_et, label_float
from csm2map_core.isd.instruments.line_scan_isd import line_scan_isd
from csm2map_core.job.params import Cam2MapParameters
from csm2map_core.job.pipeline import Projector
from csm2map_core.shape.ground import inside_image

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "assets" / "demo_frame.cub"
SPICE_TABLES = ("InstrumentPointing", "InstrumentPosition", "BodyRotation", "SunPosition")


# --------------------------------------------------------------------------- fixtures


def _kaguya_tc(ctx: instruments.BuildContext) -> dict:
    """The camera part of a Kaguya TC ISD, as ISIS's KaguyaTcCamera builds the camera."""
    ik = ctx.ikid
    boresight = ctx.pool.require_list(f"INS{ik}_BORESIGHT", 2)
    return line_scan_isd(
        ctx, sensor_name="TERRAIN CAMERA 2",
        start_et=clock_et(ctx, "SpacecraftClockStartCount"),
        line_rate=label_float(ctx, "LineSamplingInterval") / 1000.0, summing=1.0,
        first_sample=0.0,  # SwathModeId FULL: starting detector sample 1
        focal_length=ctx.pool.require_float(f"INS{ik}_FOCAL_LENGTH"),
        distortion={"kaguyalism": {
            "x": ctx.pool.require_list(f"INS{ik}_DISTORTION_COEF_X", 4),
            "y": ctx.pool.require_list(f"INS{ik}_DISTORTION_COEF_Y", 4),
            "boresight_x": boresight[0], "boresight_y": boresight[1]}})


def _rotation_table(name: str, t: dict) -> TableSpec:
    q = np.asarray(t["quaternions"], float)
    av = np.asarray(t["angular_velocity"], float)
    fields = {f"J2000Q{k}": q[:, k] for k in range(4)}
    fields.update({f"AV{k + 1}": av[:, k] for k in range(3)})
    fields["ET"] = np.asarray(t["ephemeris_times"], float)
    return TableSpec(name, fields, {
        "TimeDependentFrames": t["time_dependent_frames"],
        "ConstantFrames": t["constant_frames"],
        "ConstantRotation": [float(v) for v in np.ravel(t["constant_rotation"])],
        "CkTableStartTime": t["ck_table_start_time"], "CkTableEndTime": t["ck_table_end_time"],
        "CkTableOriginalSize": t["ck_table_original_size"]})


def _position_table(name: str, t: dict, cache_type: str) -> TableSpec:
    p = np.asarray(t["positions"], float)
    v = np.asarray(t["velocities"], float)
    fields = {"J2000X": p[:, 0], "J2000Y": p[:, 1], "J2000Z": p[:, 2], "J2000XV": v[:, 0],
              "J2000YV": v[:, 1], "J2000ZV": v[:, 2], "ET": np.asarray(t["ephemeris_times"])}
    return TableSpec(name, fields, {
        "CacheType": cache_type, "SpkTableStartTime": t["spk_table_start_time"],
        "SpkTableEndTime": t["spk_table_end_time"],
        "SpkTableOriginalSize": t["spk_table_original_size"]})


def _crop_groups(groups: dict, shape: tuple[int, int], lines: tuple[int, int],
                 samples: tuple[int, int]) -> dict:
    """``groups`` plus the AlphaCube of a crop (0-based half-open ranges) of the parent."""
    (l0, l1), (s0, s1) = lines, samples
    alpha = {"AlphaSamples": shape[1], "AlphaLines": shape[0], "AlphaStartingSample": s0 + 0.5,
             "AlphaStartingLine": l0 + 0.5, "AlphaEndingSample": s1 + 0.5,
             "AlphaEndingLine": l1 + 0.5, "BetaSamples": s1 - s0, "BetaLines": l1 - l0}
    return {**groups, "AlphaCube": alpha}


@pytest.fixture(scope="module")
def kaguya(data_dir, tmp_path_factory):
    """ISIS's LineScannerCube (4096 x 3) and 1- and 2-line crops of it, with their ISDs."""
    d = data_dir / "isis_tests" / "LineScannerImage"
    for name in ("defaultLineScanner.pvl", "defaultLineScanner.isd", "projDefaultLineScanner.pvl"):
        need(d / name)
    label = parse_label((d / "defaultLineScanner.pvl").read_text())
    spice = json.loads((d / "defaultLineScanner.isd").read_text())
    isis = get_object(label, "IsisCube")
    groups = {g: plain(get_object(isis, g)) for g in ("Instrument", "Archive", "BandBin",
                                                        "Kernels")}
    groups["Kernels"]["ShapeModel"] = "Null"  # as in ISIS's projected output's label
    tables = [_rotation_table("InstrumentPointing", spice["instrument_pointing"]),
              _position_table("InstrumentPosition", spice["instrument_position"],
                              "HermiteSpline"),
              _rotation_table("BodyRotation", spice["body_rotation"]),
              _position_table("SunPosition", spice["sun_position"], "Linear")]
    dims = get_object(get_object(isis, "Core"), "Dimensions")
    lines, samples = int(dims["Lines"]), int(dims["Samples"])
    rng = np.random.default_rng(11)
    dn = 6.5 + 2.6 * np.sin(np.arange(samples) / 37.0)[None, :] + rng.normal(0, 0.07,
                                                                             (lines, samples))
    folder = tmp_path_factory.mktemp("kaguya")
    cubes = {}
    with pytest.MonkeyPatch.context() as mp:
        mp.setitem(instruments.REGISTRY, ("KAGUYA", "TC2"),
                   instruments.Builder("Kaguya TC (test)", _kaguya_tc))
        for name, rows in (("strip", (0, 3)), ("line", (1, 2)), ("two_lines", (0, 2))):
            g = groups if rows == (0, 3) else _crop_groups(groups, (lines, samples), rows,
                                                           (0, samples))
            cube = write_cube(folder / f"{name}.cub", dn[rows[0]:rows[1]].astype(np.float32),
                              pixel_type="SignedWord", multiplier=0.013, groups=g,
                              objects={"NaifKeywords": plain(get_object(label, "NaifKeywords"))},
                              tables=tables, tile=(3, 1024))
            cubes[name] = (cube, save_isd(isd_from_cube(cube), folder / f"{name}.json"))
    return cubes, parse_label((d / "projDefaultLineScanner.pvl").read_text())


@pytest.fixture(scope="module")
def demo_crops(tmp_path_factory):
    """One line (1 x 640) and one sample (512 x 1) of the demo frame, AlphaCube'd."""
    demo = open_cube(DEMO)
    _, lines, samples = demo.shape
    tables = [TableSpec(t.name, t.fields, t.keywords) for t in map(demo.table, SPICE_TABLES)]
    groups = {g: demo.group(g) for g in ("Instrument", "Kernels")}
    folder = tmp_path_factory.mktemp("crops")
    out = {}
    for name, rows, cols in (("line", (250, 251), (0, samples)),
                             ("sample", (0, lines), (320, 321))):
        values, special = demo.read(1, lines=rows, samples=cols)
        out[name] = write_cube(folder / f"{name}.cub", values, special=special,
                               pixel_type="UnsignedByte",
                               groups=_crop_groups(groups, (lines, samples), rows, cols),
                               objects={"NaifKeywords": demo.naif_keywords()}, tables=tables)
    return out


def _params(cube: Path, **kw) -> Cam2MapParameters:
    base = dict(input=cube, output=None, isis_style=True, pixres="camera",
                defaultrange="minimize")
    base.update(kw)
    return Cam2MapParameters(**base)


def _exact_inside(projector: Projector) -> np.ndarray:
    """Output pixels whose centres the camera sees inside the image (the exact mask)."""
    g = projector.grid
    x, y = g.pixel_centres()
    xx, yy = np.meshgrid(x, y)
    line, sample = projector.map_to_image(xx, yy)
    with np.errstate(invalid="ignore"):
        return inside_image(projector.sensor, np.stack([line, sample], -1)).reshape(g.shape)


# --------------------------------------------------------------------------- tests


def test_isis_line_scanner_fixture_grid_matches_isis_cam2map(kaguya):
    """ISIS's cam2map of the 4096 x 3 Kaguya strip: 4101 x 45 px, PIXRES=CAMERA."""
    cubes, isis_label = kaguya
    cube, isd = cubes["strip"]
    projector = Projector.from_params(_params(cube, isd=isd))
    grid = projector.grid
    isis = get_object(isis_label, "IsisCube")
    dims = get_object(get_object(isis, "Core"), "Dimensions")
    expected = plain(get_object(isis, "Mapping"))
    assert (grid.samples, grid.lines) == (int(dims["Samples"]), int(dims["Lines"])) == (4101, 45)
    got = grid.mapping
    assert got["PixelResolution"] == pytest.approx(expected["PixelResolution"], rel=1e-9)
    assert got["Scale"] == pytest.approx(expected["Scale"], rel=1e-9)
    for key in ("UpperLeftCornerX", "UpperLeftCornerY"):  # 1e-3 m: 1e-4 pixel
        assert got[key] == pytest.approx(expected[key], abs=1e-3), key
    for key in ("MinimumLatitude", "MaximumLatitude", "MinimumLongitude", "MaximumLongitude",
                "CenterLongitude"):  # 1e-8 degree: 0.3 mm on the Moon
        assert got[key] == pytest.approx(expected[key], abs=1e-8), key
    assert str(got["ProjectionName"]) == str(expected["ProjectionName"]) == "Sinusoidal"


@pytest.mark.parametrize("name", ["strip", "two_lines", "line"])
@pytest.mark.parametrize("warp", ["exact", "isis"])
def test_one_two_and_three_line_strips_project_with_an_exact_mask(kaguya, name, warp):
    cubes, _ = kaguya
    cube, isd = cubes[name]
    projector = Projector.from_params(_params(cube, isd=isd, warp=warp))
    projected = projector.project()
    inside = _exact_inside(projector)
    lines = open_cube(cube).shape[1]
    # the strip is about 4100 output pixels long and lines x 9.8 m wide at 8.9 m/px
    assert 4100 * lines * 0.8 < inside.sum() < 4100 * lines * 1.5
    if warp == "exact":  # the coarse grid is refined along the image edge: mask exact
        np.testing.assert_array_equal(projected.valid, inside)
    else:  # ISIS's forward patches miss at most a pixel along the strip's edges
        assert (projected.valid & ~inside).sum() == 0
        assert projected.valid.sum() > 0.9 * inside.sum()
    assert np.isfinite(projected.values[projected.valid]).all()


def test_strip_in_a_sliver_of_a_large_user_range(kaguya):
    """A 30 m wide strip in a 3 x 3 degree range at 100 m/px: less than a pixel tall,
    between the points a sparse sample of the grid would test."""
    cubes, _ = kaguya
    cube, isd = cubes["strip"]
    projector = Projector.from_params(_params(
        cube, isd=isd, isis_style=False, defaultrange="camera", minlat=10.0, maxlat=13.0,
        minlon=337.0, maxlon=340.0, pixres="mpp", resolution=100.0))
    assert projector.grid.samples > 800 and projector.grid.lines > 800
    projected = projector.project()
    inside = _exact_inside(projector)
    assert 0 < inside.sum() < 500
    np.testing.assert_array_equal(projected.valid, inside)


def test_range_beside_a_strip_still_misses(kaguya):
    from csm2map_core.errors import GridError

    cubes, _ = kaguya
    cube, isd = cubes["strip"]
    with pytest.raises(GridError, match="does not overlap"):
        Projector.from_params(_params(cube, isd=isd, isis_style=False, defaultrange="camera",
                                      minlat=12.0, maxlat=13.0, minlon=337.0, maxlon=340.0))


@pytest.mark.parametrize("name", ["line", "sample"])
def test_frame_crops_one_pixel_wide_equal_the_whole_frame(demo_crops, name):
    """A 1 x 640 and a 512 x 1 crop of the demo frame, projected with nearest onto the
    whole frame's product grid: every output pixel whose nearest input pixel is in the
    crop has data, equal to the whole frame's product there."""
    whole = Projector.from_params(_params(DEMO, interp="nearest"))
    crop = Projector.from_params(_params(demo_crops[name], interp="nearest"),
                                 grid=whole.grid)
    got, want = crop.project(), whole.project()
    g = whole.grid
    x, y = g.pixel_centres()
    xx, yy = np.meshgrid(x, y)
    line, sample = whole.map_to_image(xx, yy)
    with np.errstate(invalid="ignore"):
        in_crop = (np.floor(line) == 250) if name == "line" else (np.floor(sample) == 320)
    in_crop = in_crop.reshape(g.shape) & want.valid
    assert in_crop.sum() > 500
    np.testing.assert_array_equal(got.valid, in_crop)
    np.testing.assert_array_equal(got.values[in_crop].view(np.uint32),
                                  want.values[in_crop].view(np.uint32))


def _run_job(cube: Path, out: Path, layer: str | None, jobs: int, *extra: str) -> np.ndarray:
    env = dict(os.environ)
    env.pop("NUMBA_THREADING_LAYER", None)
    if layer:
        env["NUMBA_THREADING_LAYER"] = layer
    res = subprocess.run([sys.executable, "-m", "csm2map_core", "csm2map", f"from={cube}",
                          f"to={out}", "-q", f"--jobs={jobs}", *extra], env=env, cwd=REPO,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    with rasterio.open(out) as ds:
        return ds.read(1)


@pytest.mark.parametrize("what", ["strip", "frame_line"])
def test_thin_products_identical_under_every_threading_layer_and_job_count(
        kaguya, demo_crops, tmp_path, what):
    """4101 x 45 (three blocks side by side) and 715 x 25: --jobs 1 and 2, numba's
    default threading layer and workqueue, bit for bit."""
    if what == "strip":
        cube, isd = kaguya[0]["strip"]
        extra = [f"--isd={isd}"]
    else:
        cube, extra = demo_crops["line"], []
    runs = [_run_job(cube, tmp_path / f"{layer}{jobs}.tif", layer, jobs, *extra)
            for layer in (None, "workqueue") for jobs in (1, 2)]
    assert np.isfinite(runs[0]).sum() > 700
    for other in runs[1:]:
        np.testing.assert_array_equal(runs[0].view(np.uint32), other.view(np.uint32))
