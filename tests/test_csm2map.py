"""csm2map end to end on the real Galileo pair, output formats, and bad input."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import rasterio

from csm2map_core.cli import main
from csm2map_core.compare.comparison import compare_products
from csm2map_core.cube.reader import open_cube
from csm2map_core.cube.writer import write_cube
from csm2map_core.grid.parallel import BLOCK
from csm2map_core.projection.mapfile import load_mapping


@pytest.fixture(scope="module")
def galileo(data_dir):
    g = data_dir / "galileo"
    return {"cube": g / "5165r.cub", "isis": g / "5165r.map.cub",
            "kernels": [f"--kernel={g / 'ssiAddendum005.ti'}",
                        f"--kernel={g / 'pck00008_europa.tpc'}"]}


def _history_call(galileo, to, *extra):
    """The call 5165r.map.cub's History records, ISIS style."""
    return ["csm2map", f"from={galileo['cube']}", f"to={to}", "map=sinusoidal.map",
            "pixres=camera", "defaultrange=minimize", "interp=cubicconvolution",
            *galileo["kernels"], "-q", *extra]


@pytest.fixture(scope="module")
def sinusoidal_map(tmp_path_factory, data_dir):
    """A folder holding ISIS's sinusoidal.map, the file the History's MAP= names."""
    folder = tmp_path_factory.mktemp("maps")
    shutil.copy(data_dir / "maps" / "sinusoidal.map", folder / "sinusoidal.map")
    return folder


def test_isis_template_names_resolve_to_the_shipped_templates(monkeypatch, tmp_path):
    from csm2map_core.projection.mapfile import default_map_file, find_map_file

    monkeypatch.delenv("ISISDATA", raising=False)
    monkeypatch.chdir(tmp_path)
    assert find_map_file("$base/templates/maps/sinusoidal.map") == default_map_file()
    assert find_map_file("sinusoidal.map") == default_map_file()
    # A path into a folder is the user's file, not our template.
    assert find_map_file("elsewhere/sinusoidal.map") == Path("elsewhere/sinusoidal.map")


@pytest.fixture(scope="module")
def exact_cube(galileo, sinusoidal_map, tmp_path_factory, monkeypatch_module):
    out = tmp_path_factory.mktemp("exact") / "5165r.csm.cub"
    monkeypatch_module.chdir(sinusoidal_map)
    assert main(_history_call(galileo, out)) == 0
    return out


@pytest.fixture(scope="module")
def monkeypatch_module():
    mp = pytest.MonkeyPatch()
    yield mp
    mp.undo()


def test_exact_warp_matches_isis_within_its_quad_tree_error(galileo, exact_cube):
    """Issue 4 acceptance: mask within 10 px; DN statistics of the exact geometry."""
    c = compare_products(galileo["isis"], exact_cube)
    s = c.stats
    assert s["isis_only"] + s["csm_only"] <= 10
    assert s["both_valid"] >= 902279 - 10
    assert abs(s["mean"]) <= 0.05
    assert s["rms"] <= 1.8
    assert s["frac_within"]["1"] >= 0.75
    assert s["frac_within"]["5"] >= 0.985


def test_exact_cube_label_is_cam2map_like(galileo, exact_cube):
    out, isis = open_cube(exact_cube), open_cube(galileo["isis"])
    assert out.shape == isis.shape and out.pixel_type == "UnsignedByte"
    mine, theirs = out.mapping(), isis.mapping()
    for key, value in theirs.items():
        if isinstance(value, float):
            assert mine[key] == pytest.approx(value, rel=1e-9, abs=1e-9), key
        else:
            assert str(mine[key]).upper() == str(value).upper(), key
    alpha = out.alpha_cube()
    assert alpha["AlphaSamples"] == 800 and alpha["AlphaEndingLine"] == 800.5
    # The disk-backed scratch arrays are gone; only the cube is left.
    assert [p.name for p in exact_cube.parent.iterdir()] == [exact_cube.name]


def test_isis_warp_reproduces_isis_3_1(galileo, sinusoidal_map, tmp_path, monkeypatch):
    """Issue 4 acceptance for --warp isis --warp-tile 128."""
    monkeypatch.chdir(sinusoidal_map)
    out = tmp_path / "5165r.isiswarp.cub"
    assert main(_history_call(galileo, out, "--warp", "isis", "--warp-tile", "128")) == 0
    s = compare_products(galileo["isis"], out).stats
    assert s["isis_only"] + s["csm_only"] <= 10
    assert s["identical"] >= 0.995
    assert s["frac_within"]["1"] == 1.0


def test_geotiff_output_grid_crs_and_sidecar(galileo, sinusoidal_map, tmp_path, monkeypatch):
    monkeypatch.chdir(sinusoidal_map)
    out = tmp_path / "5165r.tif"
    assert main(_history_call(galileo, out)) == 0
    isis = open_cube(galileo["isis"]).mapping()
    with rasterio.open(out) as ds:
        assert (ds.width, ds.height) == (1278, 886)
        assert ds.dtypes[0] == "float32" and np.isnan(ds.nodata)
        t = ds.transform
        assert t.a == pytest.approx(isis["PixelResolution"], rel=1e-9)
        assert t.c == pytest.approx(isis["UpperLeftCornerX"], rel=1e-9)
        assert t.f == pytest.approx(isis["UpperLeftCornerY"], rel=1e-9)
        assert ds.crs.to_dict().get("R") == pytest.approx(1564130.0) or "1564130" in ds.crs.to_wkt()
        assert ds.profile["tiled"] and ds.compression is not None
        data = ds.read(1)
    sidecar = load_mapping(out.with_suffix(".pvl"))
    assert sidecar["ProjectionName"] == "Sinusoidal"
    assert sidecar["UpperLeftCornerX"] == pytest.approx(isis["UpperLeftCornerX"], rel=1e-9)
    # Saturated input (DN 255 = Hrs) is data in the GeoTIFF.
    assert np.nanmax(data) == 255.0
    assert np.isfinite(data).sum() == pytest.approx(902279, abs=10)
    # No temporary left beside the product.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["5165r.pvl", "5165r.tif"]


def test_json_compare_cli(galileo, exact_cube, tmp_path, capsys):
    mask = tmp_path / "mask.tif"
    assert main(["csm2map-compare", str(galileo["isis"]), str(exact_cube), "--json",
                 "--mask-out", str(mask)]) == 0
    stats = json.loads(capsys.readouterr().out)
    assert stats["both_valid"] >= 902269
    with rasterio.open(mask) as ds:
        counts = np.bincount(ds.read(1).ravel(), minlength=5)
    assert counts[1] + counts[2] == stats["both_valid"]


# ------------------------------------------------------------------ bad input


def _assert_fails_cleanly(argv, folder, capsys, needle, code=1):
    before = set(folder.iterdir())
    assert main(argv) == code
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert needle.lower() in err.lower(), err
    assert set(folder.iterdir()) == before, "a partial output was left behind"


def test_cube_never_spiceinitd(tmp_path, capsys):
    cube = write_cube(tmp_path / "raw.cub", np.ones((8, 8), np.float32),
                      groups={"Instrument": {"SpacecraftName": "X", "InstrumentId": "Y",
                                             "TargetName": "Mars"}})
    _assert_fails_cleanly(["csm2map", str(cube), str(tmp_path / "o.tif"), "-q"], tmp_path,
                          capsys, "spiceinit")


def test_truncated_cube(galileo, tmp_path, capsys):
    data = galileo["cube"].read_bytes()
    cut = tmp_path / "cut.cub"
    cut.write_bytes(data[: len(data) // 2])
    _assert_fails_cleanly(["csm2map", str(cut), str(tmp_path / "o.tif"), "-q",
                           *galileo["kernels"]], tmp_path, capsys, "cut.cub")


def test_unknown_projection(galileo, tmp_path, capsys):
    _assert_fails_cleanly(["csm2map", str(galileo["cube"]), str(tmp_path / "o.tif"), "-q",
                           "--projection", "Bonne", *galileo["kernels"]], tmp_path, capsys,
                          "Bonne")


def test_invalid_map_file(galileo, tmp_path, capsys):
    bad = tmp_path / "bad.map"
    bad.write_text("Group = Mapping\n  ProjectionName = Sinusoidal\n  LatitudeType = Sideways\n"
                   "End_Group\nEnd\n")
    _assert_fails_cleanly(["csm2map", str(galileo["cube"]), str(tmp_path / "o.tif"), "-q",
                           f"--map={bad}", *galileo["kernels"]], tmp_path, capsys, "bad.map")


def test_map_of_another_target(galileo, data_dir, tmp_path, capsys):
    _assert_fails_cleanly(["csm2map", str(galileo["cube"]), str(tmp_path / "o.tif"), "-q",
                           f"--map={data_dir / 'maps' / 'bench_ctx_equi.map'}",
                           *galileo["kernels"]], tmp_path, capsys, "TargetName")


def test_range_that_misses_the_image(galileo, tmp_path, capsys):
    _assert_fails_cleanly(["csm2map", str(galileo["cube"]), str(tmp_path / "o.tif"), "-q",
                           "--defaultrange=camera", "--minlat=40", "--maxlat=50",
                           *galileo["kernels"]], tmp_path, capsys, "overlap")


def test_missing_dem(galileo, tmp_path, capsys):
    _assert_fails_cleanly(["csm2map", str(galileo["cube"]), str(tmp_path / "o.tif"), "-q",
                           f"--shape-model={tmp_path / 'nodem.cub'}", *galileo["kernels"]],
                          tmp_path, capsys, "nodem.cub")


def test_missing_kernel(galileo, tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("ISISDATA", raising=False)
    _assert_fails_cleanly(["csm2map", str(galileo["cube"]), str(tmp_path / "o.tif"), "-q"],
                          tmp_path, capsys, "kernel")


def test_output_in_missing_folder(galileo, tmp_path, capsys):
    _assert_fails_cleanly(["csm2map", str(galileo["cube"]), str(tmp_path / "no" / "o.tif"),
                           "-q", *galileo["kernels"]], tmp_path, capsys, "does not exist")


def _demo_run(out: Path, *extra: str, env: dict | None = None) -> np.ndarray:
    """The demo cube at 9 m/px (4 blocks) through the isistools program."""
    import os
    import subprocess
    import sys

    demo = Path(__file__).resolve().parents[1] / "assets" / "demo_frame.cub"
    res = subprocess.run([sys.executable, "-m", "csm2map_core", "csm2map", str(demo),
                          str(out), "-r", "9", "-q", *extra],
                         env={**os.environ, **(env or {})}, capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    with rasterio.open(out) as ds:
        assert ds.width > BLOCK and ds.height > BLOCK  # several blocks
        return ds.read(1)


def test_blocks_side_by_side_equal_one_at_a_time(tmp_path):
    """The job's block workers (default: one per core), one worker, and workers that
    must take turns (numba's workqueue layer) give the same pixels, bit for bit."""
    one = _demo_run(tmp_path / "one.tif", "--jobs", "1")
    many = _demo_run(tmp_path / "many.tif", "--jobs", "3")
    turns = _demo_run(tmp_path / "wq.tif", "--jobs", "2",
                      env={"NUMBA_THREADING_LAYER": "workqueue"})
    assert np.isfinite(one).sum() > 1_000_000
    for other in (many, turns):
        np.testing.assert_array_equal(one.view(np.uint32), other.view(np.uint32))


def test_iter_blocks_give_the_job_pixels(tmp_path):
    """``iter_blocks`` (the product in memory, block by block) holds the GeoTIFF's
    pixels bit for bit, on a grid of several blocks."""
    from csm2map_core.job.blocks import block_count, iter_blocks
    from csm2map_core.job.params import Cam2MapParameters
    from csm2map_core.job.pipeline import Projector, run_csm2map

    demo = Path(__file__).resolve().parents[1] / "assets" / "demo_frame.cub"
    params = Cam2MapParameters(input=demo, output=tmp_path / "demo.tif", pixres="mpp",
                               resolution=9.0)
    run_csm2map(params)
    with rasterio.open(params.output) as ds:
        written = ds.read(1)
    projector = Projector.from_params(params)
    assembled = np.full(written.shape, -1.0, np.float32)
    seen = 0
    for row0, col0, block in iter_blocks(projector):
        h, w = block.values.shape
        assembled[row0:row0 + h, col0:col0 + w] = projector.as_data(block)
        seen += 1
    assert seen == block_count(projector) >= 4
    assert np.isfinite(written).sum() > 1_000_000
    np.testing.assert_array_equal(assembled.view(np.uint32), written.view(np.uint32))


def test_as_data_saturated_pixels_and_no_copy():
    """Saturated classes become the input type's extremes (scaled by Base/Multiplier) in
    a copy; a piece without any is handed on as it is (no copy)."""
    from types import SimpleNamespace

    from csm2map_core.cube.special import HIS, HRS, LIS, LRS, NULL, VALID
    from csm2map_core.job.pipeline import Projected, Projector

    word = SimpleNamespace(cube=SimpleNamespace(pixel_type="SignedWord", base=1000.0,
                                                multiplier=2.0))
    nan = np.nan
    values = np.array([[1.5, nan, nan, nan], [nan, nan, 7.0, 8.0]], np.float32)
    classes = np.array([[VALID, NULL, LRS, LIS], [HIS, HRS, VALID, VALID]], np.uint8)
    got = Projector.as_data(word, Projected(values, classes, None))
    low, high = 1000.0 - 2 * 32768, 1000.0 + 2 * 32767
    np.testing.assert_array_equal(got, [[1.5, nan, low, low], [high, high, 7.0, 8.0]])
    assert np.isnan(values[0, 2]) and np.isnan(values[1, 0])  # the piece is unchanged
    for piece in (Projected(values[:1, 1:2], classes[:1, 1:2], None),    # Null only
                  Projected(values[1:, 2:], classes[1:, 2:], None),      # valid only
                  Projected(values[:0], classes[:0], None)):             # empty
        assert Projector.as_data(word, piece) is piece.values
    real = SimpleNamespace(cube=SimpleNamespace(pixel_type="Real", base=0.0, multiplier=1.0))
    p = Projected(values, classes, None)
    assert Projector.as_data(real, p) is p.values
