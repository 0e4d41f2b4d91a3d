"""Batches on dask.distributed: the ISIS batchlist form and csm2map-batch, with real and
broken cubes in one batch, resume, errlists, and a worker killed mid-batch."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rasterio

from csm2map_core.cli import main
from csm2map_core.cli.isis_batch import batch_argv, read_batchlist, substitute
from csm2map_core.cube.writer import write_cube
from csm2map_core.demo import demo_cube
from csm2map_core.errors import OptionError
from csm2map_core.job import completion
from csm2map_core.job.params import Cam2MapParameters

REPO = Path(__file__).resolve().parents[1]

OFF_RANGE_MAP = """Group = Mapping
  ProjectionName     = Sinusoidal
  TargetName         = Europa
  EquatorialRadius   = 1564130.0 <meters>
  PolarRadius        = 1560930.0 <meters>
  LatitudeType       = Planetocentric
  LongitudeDirection = PositiveEast
  LongitudeDomain    = 360
  CenterLongitude    = 0.0
  MinimumLatitude    = 40.0
  MaximumLatitude    = 50.0
  MinimumLongitude   = 0.0
  MaximumLongitude   = 10.0
End_Group
End
"""


@pytest.fixture(scope="module")
def kernels(data_dir) -> list[str]:
    g = data_dir / "galileo"
    return [f"--kernel={g / 'ssiAddendum005.ti'}", f"--kernel={g / 'pck00008_europa.tpc'}"]


@pytest.fixture(scope="module")
def cubes(tmp_path_factory, data_dir) -> Path:
    """Two real cubes (Galileo 5165r, the demo) and two broken ones: cut short, and never
    spiceinit'd."""
    folder = tmp_path_factory.mktemp("cubes")
    galileo = (data_dir / "galileo" / "5165r.cub").read_bytes()
    (folder / "5165r.cub").write_bytes(galileo)
    shutil.copy(demo_cube(), folder / "demo.cub")
    (folder / "cut.cub").write_bytes(galileo[: len(galileo) // 2])
    write_cube(folder / "raw.cub", np.ones((8, 8), np.float32),
               groups={"Instrument": {"SpacecraftName": "X", "InstrumentId": "Y",
                                      "TargetName": "Mars"}})
    return folder


def _single(out: Path, *argv: str) -> np.ndarray:
    """The product of one ``isistools csm2map`` call."""
    assert main(["csm2map", *argv, f"to={out}" if argv[0].startswith("from=") else str(out),
                 "-q"]) == 0
    with rasterio.open(out) as ds:
        return ds.read()


def _bits(a: np.ndarray) -> np.ndarray:
    return np.asarray(a, np.float32).view(np.uint32)


def _same_product(path: Path, reference: Path) -> None:
    with rasterio.open(path) as a, rasterio.open(reference) as b:
        np.testing.assert_array_equal(_bits(a.read()), _bits(b.read()))
        assert a.transform == b.transform and a.crs == b.crs
    # the Mapping group; the provenance records each run's own parameters (a batch gives
    # every line its kernels, even one projected through an ISD)
    def mapping(p: Path) -> str:
        return p.with_suffix(".pvl").read_text().split("Group = Csm2mapProvenance")[0]

    assert mapping(path) == mapping(reference)


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith((".tmp", ".aux.xml")))


# ------------------------------------------------------------ the GNU form


@pytest.fixture(scope="module")
def gnu_batch(cubes, kernels, dask_cluster, tmp_path_factory):
    """csm2map-batch over the folder's four cubes, on the shared 2-worker cluster."""
    out = tmp_path_factory.mktemp("gnu")
    argv = ["csm2map-batch", str(cubes / "*.cub"), "--out-dir", str(out / "products"),
            *kernels, "--scheduler", dask_cluster.scheduler_address, "--workers", "2", "-q",
            "--errlist", str(out / "failed.lis")]
    assert main(argv) == 1  # two cubes failed
    return argv, out


def _report(path: Path) -> dict[str, dict]:
    data = json.loads(path.read_text())
    return data, {Path(item["input"]).name: item for item in data["items"]}


def test_gnu_batch_projects_the_good_cubes_and_records_the_bad(gnu_batch, cubes, kernels,
                                                               tmp_path):
    _, out = gnu_batch
    products = out / "products"
    data, items = _report(products / "csm2map-batch.json")
    assert {n: i["status"] for n, i in items.items()} == {
        "5165r.cub": "done", "demo.cub": "done", "cut.cub": "failed", "raw.cub": "failed"}
    assert "truncated" in items["cut.cub"]["error"]
    assert "spiceinit" in items["raw.cub"]["error"]
    assert all("\n" not in (i["error"] or "") for i in items.values())
    assert data["counts"] == {"done": 2, "skipped": 0, "failed": 2, "not run": 0}
    assert items["5165r.cub"]["seconds"] > 0 and items["5165r.cub"]["worker"].startswith("tcp://")
    assert len(data["workers"]) == 2
    assert all(w["peak_rss_mb"] > 50 for w in data["workers"].values())
    # The cubes that gave no product, one a line: a --list for a re-run.
    assert (out / "failed.lis").read_text().split() == [str(cubes / "cut.cub"),
                                                        str(cubes / "raw.cub")]
    # Each product is the one a single csm2map call makes, sidecar included.
    for name in ("5165r", "demo"):
        _single(tmp_path / f"{name}.tif", str(cubes / f"{name}.cub"), *kernels)
        _same_product(products / f"{name}.tif", tmp_path / f"{name}.tif")
    assert not (products / "cut.tif").exists() and not (products / "raw.tif").exists()
    assert _leftovers(products) == []


def test_a_rerun_skips_complete_products_and_redoes_broken_ones(gnu_batch, cubes, tmp_path,
                                                                capsys):
    argv, out = gnu_batch
    products = out / "products"
    reference = tmp_path / "demo.tif"
    shutil.copy(products / "demo.tif", reference)
    shutil.copy(products / "demo.pvl", reference.with_suffix(".pvl"))
    before = {p: p.stat().st_mtime_ns for p in products.glob("*.tif")}
    capsys.readouterr()
    assert main([a for a in argv if a != "-q"]) == 1
    err = capsys.readouterr().err.splitlines()
    assert "dashboard http" in err[0]  # then one line per failed cube, and the summary
    assert "cut.cub" in err[1] and "truncated" in err[1] and "raw.cub" in err[2]
    assert err[3].endswith(f"2 skipped, 2 failed in {err[3].split(' in ')[1].split()[0]} s "
                           f"(0.0 cubes/min); report {products / 'csm2map-batch.json'}")
    assert len(err) == 4  # off a terminal: no progress bar
    _, items = _report(products / "csm2map-batch.json")
    assert items["5165r.cub"]["status"] == items["demo.cub"]["status"] == "skipped"
    assert items["cut.cub"]["status"] == "failed"
    assert {p: p.stat().st_mtime_ns for p in products.glob("*.tif")} == before
    # A product cut short (say, copied over) and one whose sidecar is gone are made again.
    data = (products / "demo.tif").read_bytes()
    (products / "demo.tif").write_bytes(data[: len(data) // 2])
    (products / "5165r.pvl").unlink()
    assert main(argv) == 1
    _, items = _report(products / "csm2map-batch.json")
    assert items["5165r.cub"]["status"] == items["demo.cub"]["status"] == "done"
    _same_product(products / "demo.tif", reference)
    assert (products / "5165r.pvl").exists()
    # --overwrite makes everything again.
    assert main([*argv, "--overwrite"]) == 1
    _, items = _report(products / "csm2map-batch.json")
    assert items["5165r.cub"]["status"] == items["demo.cub"]["status"] == "done"


def test_completion_needs_the_same_job_and_untouched_files(tmp_path):
    out = tmp_path / "p.tif"
    params = Cam2MapParameters(input=demo_cube(), output=out)
    assert not completion.is_complete(params)
    out.write_bytes(b"x" * 100)
    out.with_suffix(".pvl").write_text("Group = Mapping\nEnd_Group\nEnd\n")
    completion.mark_complete(params)
    assert completion.is_complete(params)
    assert completion.is_complete(Cam2MapParameters(input=demo_cube(), output=out, jobs=3))
    assert not completion.is_complete(Cam2MapParameters(input=demo_cube(), output=out,
                                                        interp="nearest"))
    os.utime(out, ns=(1, 1))
    assert not completion.is_complete(params)
    completion.mark_complete(params)
    (tmp_path / ".p.tif.part123.tmp").write_bytes(b"")
    (tmp_path / ".p.pvl.part123.tmp").write_bytes(b"")
    gone = completion.remove_leftovers(params)
    assert sorted(p.name for p in gone) == [".p.pvl.part123.tmp", ".p.tif.done.json",
                                            ".p.tif.part123.tmp"]
    assert not completion.is_complete(params)


# ------------------------------------------------------------ the ISIS form


def test_batchlist_columns_as_isis_reads_them(tmp_path):
    listing = tmp_path / "cubes.lis"
    listing.write_text("# cube, product\n"
                       "a.cub b.tif\n"
                       "c.cub\td.tif\n"
                       "'e.cub' , \"f.tif\"\n"
                       "\n"
                       "g.cub,\n")
    assert read_batchlist(listing) == [["a.cub", "b.tif"], ["c.cub", "d.tif"],
                                       ["e.cub", "f.tif"], ["g.cub", ""]]
    listing.write_text("a b\nc d e\n")
    with pytest.raises(OptionError, match="number of columns must be constant"):
        read_batchlist(listing)
    listing.write_text("# nothing\n")
    with pytest.raises(OptionError, match="does not contain any data"):
        read_batchlist(listing)
    assert substitute("out/$2.tif", ["a", "b"]) == "out/b.tif"
    assert substitute("$1$2-$x$", ["a", "b"]) == "ab-$x$"
    with pytest.raises(OptionError, match=r"\$3, but the batchlist has 2"):
        substitute("$3", ["a", "b"])


def test_isis_reserved_options_as_isis_takes_them():
    argv = batch_argv(["from=$1", "to=$2", "-BATCH=l.lis", "-e=err.lis", "-OnError=Continue",
                       "-r", "5", "--workers", "2", "-q"])
    assert argv[:4] == ["--batchlist", "l.lis", "--on-error", "continue"]
    assert ["--workers", "2"] == argv[4:6] and ["--errlist", "err.lis"] == argv[6:8]
    assert "--quiet" in argv
    assert [a for a in argv if a.startswith("--template=")] == [
        "--template=from=$1", "--template=to=$2", "--template=-r", "--template=5",
        "--template=-q"]
    assert batch_argv(["from=a", "to=b"]) is None
    with pytest.raises(OptionError, match="cannot be used without"):
        batch_argv(["from=a", "to=b", "-errlist=e.lis"])
    with pytest.raises(OptionError, match="invalid value for -ONERROR"):
        batch_argv(["-batchlist=l", "-onerror=retry"])
    assert main(["csm2map", "from=a", "to=b", "-onerror=continue"]) == 2


@pytest.fixture(scope="module")
def isis_batch(cubes, ctx_cube, data_dir, kernels, dask_cluster, tmp_path_factory):
    """cam2map's batch call over real cubes, broken ones and a line with a wrong value."""
    out = tmp_path_factory.mktemp("isis")
    off = out / "off.map"
    off.write_text(OFF_RANGE_MAP)
    ctx_map, ctx_isd = data_dir / "maps/bench_ctx_equi.map", data_dir / "ctx/ctxLineScan.json"
    ctx = f"{ctx_map}, map, {ctx_isd}"
    lines = [f"{cubes / '5165r.cub'}, {out / '5165r.tif'}, , , , ,",
             f"{cubes / 'demo.cub'}, {out / 'demo.tif'}, , , , ,",
             f"{ctx_cube}, {out / 'ctx.tif'}, {ctx}, mpp, 24",
             f"{cubes / 'cut.cub'}, {out / 'cut.tif'}, , , , ,",
             f"{cubes / 'raw.cub'}, {out / 'raw.tif'}, , , , ,",
             f"{cubes / '5165r.cub'}, {out / 'off.tif'}, {off}, map, , ,",
             f"{cubes / 'demo.cub'}, {out / 'bad.tif'}, , , , mpp, fine"]
    (out / "cubes.lis").write_text("\n".join(lines) + "\n")
    template = ["from=$1", "to=$2", "map=$3", "defaultrange=$4", "--isd=$5", "pixres=$6",
                "resolution=$7", *kernels]
    argv = ["csm2map", *template, f"-batchlist={out / 'cubes.lis'}",
            f"-errlist={out / 'err.lis'}", "-onerror=continue", "--report",
            str(out / "report.json"), "--scheduler", dask_cluster.scheduler_address, "-q"]
    assert main(argv) == 1
    return argv, out, template


def test_isis_batchlist_runs_every_line(isis_batch, cubes, ctx_cube, data_dir, kernels,
                                        tmp_path):
    _, out, _ = isis_batch
    data = json.loads((out / "report.json").read_text())
    status = {Path(i["output"] or i["input"]).name: i["status"] for i in data["items"]}
    assert status == {"5165r.tif": "done", "demo.tif": "done", "ctx.tif": "done",
                      "cut.tif": "failed", "raw.tif": "failed", "off.tif": "failed",
                      "demo.cub": "failed"}
    errors = {Path(i["output"] or i["input"]).name: i["error"] for i in data["items"]}
    assert "overlap" in errors["off.tif"] and "truncated" in errors["cut.tif"]
    assert "resolution" in errors["demo.cub"] and "fine" in errors["demo.cub"]
    # ISIS style: from=/to= calls get cam2map's defaults (sinusoidal template).
    _single(tmp_path / "g.tif", f"from={cubes / '5165r.cub'}", *kernels)
    _same_product(out / "5165r.tif", tmp_path / "g.tif")
    _single(tmp_path / "c.tif", f"from={ctx_cube}",
            f"map={data_dir / 'maps' / 'bench_ctx_equi.map'}", "defaultrange=map",
            f"--isd={data_dir / 'ctx' / 'ctxLineScan.json'}", "pixres=mpp", "resolution=24")
    _same_product(out / "ctx.tif", tmp_path / "c.tif")
    assert _leftovers(out) == []
    # The errlist holds the failed lines, in order and as a batchlist ISIS can read.
    failed = [c for c in read_batchlist(out / "cubes.lis") if Path(c[1]).name in
              ("cut.tif", "raw.tif", "off.tif", "bad.tif")]
    assert read_batchlist(out / "err.lis") == failed


def test_the_errlist_is_a_batchlist_and_abort_stops(isis_batch, dask_cluster, monkeypatch):
    _, out, template = isis_batch
    assert main(["csm2map", *template, f"-batchlist={out / 'err.lis'}",
                 f"-errlist={out / 'err2.lis'}", "-onerror=continue", "--scheduler",
                 dask_cluster.scheduler_address, "-q"]) == 1
    assert read_batchlist(out / "err2.lis") == read_batchlist(out / "err.lis")
    # -onerror=abort (ISIS's default): lines after a failure are not run.
    listing = out / "abort.lis"
    lines = (out / "cubes.lis").read_text().splitlines()
    listing.write_text("\n".join([lines[0], lines[6], lines[1]]) + "\n")
    report = out / "abort.json"
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", dask_cluster.scheduler_address)
    assert main(["csm2map", *template, f"-batchlist={listing}", f"-errlist={out / 'e3.lis'}",
                 "--report", str(report), "-q"]) == 1
    assert json.loads(report.read_text())["scheduler"] == dask_cluster.scheduler_address
    items = json.loads(report.read_text())["items"]
    assert [i["status"] for i in items] == ["skipped", "failed", "not run"]
    assert read_batchlist(out / "e3.lis") == read_batchlist(listing)[1:]


# ------------------------------------------------------------ a worker dies


@pytest.mark.slow
def test_a_killed_worker_costs_only_a_retry(data_dir, kernels, tmp_path):
    """Kill the worker process that is writing a product: the batch still finishes
    with every product complete and equal to a single-cube run."""
    folder = tmp_path / "in"
    folder.mkdir()
    for k in range(6):
        shutil.copy(data_dir / "galileo" / "5165r.cub", folder / f"g{k}.cub")
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "csm2map_core", "csm2map-batch", str(folder / "*.cub"),
         "--out-dir", str(out), *kernels, "--workers", "2"],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    killed = None
    deadline = time.monotonic() + 240
    while killed is None and proc.poll() is None and time.monotonic() < deadline:
        for tmp in out.glob(".*.part*.tmp") if out.exists() else ():
            match = re.search(r"\.part(\d+)\.tmp$", tmp.name)
            if match and int(match.group(1)) != proc.pid:
                killed = int(match.group(1))
                os.kill(killed, signal.SIGKILL)
                break
        time.sleep(0.005)
    _, err = proc.communicate(timeout=240)
    assert killed is not None, "no product was being written to interrupt"
    assert proc.returncode == 0, err[-2000:]
    assert "Restarting worker" in err  # dask's nanny saw its worker die
    items = json.loads((out / "csm2map-batch.json").read_text())["items"]
    assert [i["status"] for i in items] == ["done"] * 6
    assert len({i["worker"] for i in items}) < 6  # a worker process took several cubes
    _single(tmp_path / "ref.tif", str(data_dir / "galileo" / "5165r.cub"), *kernels)
    for k in range(6):
        _same_product(out / f"g{k}.tif", tmp_path / "ref.tif")
    assert _leftovers(out) == []
