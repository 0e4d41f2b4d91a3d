"""Benchmark: batches (issue 12), JSON on stdout.

Two sets of jobs, each run as a shell loop of ``isistools csm2map`` calls and as one
``isistools csm2map-batch`` (a LocalCluster of process workers, one per core, started
by the command itself and counted in its time), in the same run:

* 24 Galileo-size cubes (copies of galileo/5165r.cub; ``--map sinusoidal.map`` and the
  two text kernels, as in tests/test_csm2map.py);
* 4 full-size CTX jobs (the benchmark job of bench_csm2map.py: a generated 11264 x 5000
  cube for ctx/ctxLineScan.json, map=bench_ctx_equi.map defaultrange=map pixres=map,
  cubic convolution; the four inputs are links to one cube).

And the lazy API on the CTX job, in a fresh process: building the DataArray (first
in the process, and again), computing it with dask's threaded scheduler, writing it
with ``rio.to_raster``; against the CLI job's own project+write time.

    python benchmarks/bench_batch.py [--data DIR] [--workdir DIR] [--repeat N]
"""

from __future__ import annotations

import json
import os
import re
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

from bench_csm2map import bench_parser, make_cube  # noqa: E402 - the CTX benchmark's

CLI = [sys.executable, "-m", "csm2map_core"]

LAZY = r"""
import json, sys, time
t = time.perf_counter()
import csm2map_core
import numpy as np
import dask.array, rioxarray, xarray  # what project() imports on first use
csm2map_core.project  # the engine: numba, GDAL, pyproj
imported = time.perf_counter() - t
cube, out, kw = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
t = time.perf_counter(); da = csm2map_core.project(cube, **kw); first = time.perf_counter() - t
t = time.perf_counter(); da = csm2map_core.project(cube, **kw); again = time.perf_counter() - t
t = time.perf_counter(); values = da.compute(scheduler="threads"); compute = time.perf_counter() - t
t = time.perf_counter(); da.compute(scheduler="threads"); again_c = time.perf_counter() - t
t = time.perf_counter(); da.rio.to_raster(out, tiled=True, compress="zstd", recalc_transform=False)
to_raster = time.perf_counter() - t
print(json.dumps({"import_s": imported, "build_first_s": first, "build_again_s": again,
                  "compute_s": compute, "compute_again_s": again_c, "to_raster_s": to_raster,
                  "valid_pixels": int(np.isfinite(values.values).sum())}))
"""


def _run(command: list[str], **kwargs) -> subprocess.CompletedProcess:
    proc = subprocess.run(command, capture_output=True, text=True, cwd=REPO, **kwargs)
    if proc.returncode not in (0,):
        sys.exit(f"{' '.join(map(str, command[:6]))} ... failed: {proc.stderr.strip()[-2000:]}")
    return proc


def _cpu() -> float:
    """CPU seconds of this process's finished children and their descendants."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _loop(jobs: list[list[str]], rss_file: Path) -> float:
    """Wall time of a shell loop over the jobs, each a separate process (peak RSS of each
    appended to ``rss_file`` by /usr/bin/time)."""
    rss_file.unlink(missing_ok=True)
    lines = [" ".join(["/usr/bin/time", "-f", "%M", "-a", "-o", str(rss_file),
                       *map(_quote, job)]) for job in jobs]
    script = "set -e\n" + "\n".join(lines) + "\n"
    t = time.perf_counter()
    _run(["bash", "-c", script])
    return time.perf_counter() - t


def _quote(text: str) -> str:
    return "'" + str(text).replace("'", "'\\''") + "'"


def _batch(inputs: list[Path], out: Path, params: list[str]) -> tuple[float, dict]:
    shutil.rmtree(out, ignore_errors=True)
    command = [*CLI, "csm2map-batch", *map(str, inputs), "--out-dir", str(out), *params, "-q"]
    t = time.perf_counter()
    _run(command)
    wall = time.perf_counter() - t
    report = json.loads((out / "csm2map-batch.json").read_text())
    if report["counts"]["done"] != len(inputs):
        sys.exit(f"batch did not project every cube: {report['counts']}")
    return wall, report


def _compare(name: str, inputs: list[Path], params: list[str], work: Path) -> dict:
    out = work / f"{name}-loop"
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    jobs = [[*CLI, "csm2map", str(c), str(out / f"{c.stem}.tif"), *params, "-q"]
            for c in inputs]
    load_before = os.getloadavg()[0]
    cpu = _cpu()
    loop_s = _loop(jobs, work / f"{name}-loop.rss")
    loop_cpu, cpu = _cpu() - cpu, _cpu()
    loop_rss = [int(v) / 1024 for v in (work / f"{name}-loop.rss").read_text().split()]
    batch_s, report = _batch(inputs, work / f"{name}-batch", params)
    batch_cpu = _cpu() - cpu
    n = len(inputs)
    return {
        "cubes": n,
        "loop_s": round(loop_s, 2), "batch_s": round(batch_s, 2),
        "loop_cubes_per_min": round(60 * n / loop_s, 1),
        "batch_cubes_per_min": round(60 * n / batch_s, 1),
        "ratio": round(loop_s / batch_s, 2),
        "batch_inside_s": report["seconds"],
        "task_s": [i["seconds"] for i in report["items"]],
        # CPU seconds (user + sys) of all processes: what the load of other programs
        # on the machine does not change.
        "cpu_s": {"loop": round(loop_cpu, 1), "batch": round(batch_cpu, 1),
                  "ratio": round(loop_cpu / batch_cpu, 2)},
        "peak_rss_mb": {"loop_job_max": round(max(loop_rss), 1),
                        "batch_workers": [w["peak_rss_mb"] for w in report["workers"].values()]},
        "load_avg_1min": [round(load_before, 2), round(os.getloadavg()[0], 2)],
    }


def _lazy(cube: Path, ctx_params: dict, cli_params: list[str], work: Path) -> dict:
    proc = _run([sys.executable, "-c", LAZY, str(cube), str(work / "lazy.tif"),
                 json.dumps(ctx_params)], env={**os.environ, "PYTHONPATH": str(REPO)})
    lazy = json.loads(proc.stdout.strip().splitlines()[-1])
    cli = _run([*CLI, "csm2map", str(cube), str(work / "cli.tif"), *cli_params])
    stages = dict(re.findall(r"(\w[\w+]*) ([0-9.]+) s", cli.stderr.splitlines()[-1]))
    project_write = float(stages["project+write"])
    return {**{k: round(v, 3) if isinstance(v, float) else v for k, v in lazy.items()},
            "cli_setup_s": float(stages["setup"]), "cli_project_write_s": project_write,
            "compute_over_cli_project_write": round(lazy["compute_s"] / project_write, 3),
            "compute_again_over_cli_project_write": round(lazy["compute_again_s"]
                                                          / project_write, 3),
            "to_raster_over_cli_project_write": round(lazy["to_raster_s"] / project_write, 3),
            "load_avg_1min": round(os.getloadavg()[0], 2)}


def main() -> None:
    ap = bench_parser(__doc__)
    ap.add_argument("--only", choices=["galileo", "ctx", "lazy"], action="append")
    args = ap.parse_args()
    data, work = Path(args.data), Path(args.workdir)
    sets = args.only or ["galileo", "ctx", "lazy"]
    (work / "in").mkdir(parents=True, exist_ok=True)
    galileo = []
    for k in range(24):
        path = work / "in" / f"g{k:02d}.cub"
        if not path.exists():
            shutil.copy(data / "galileo" / "5165r.cub", path)
        galileo.append(path)
    g_params = ["--map", "sinusoidal.map", "--kernel", str(data / "galileo/ssiAddendum005.ti"),
                "--kernel", str(data / "galileo/pck00008_europa.tpc")]
    isd = data / "ctx" / "ctxLineScan.json"
    meta = json.loads(isd.read_text())
    ctx_cube = make_cube(work / "ctx_bench.cub", meta["image_lines"], meta["image_samples"])
    ctx = []
    for k in range(4):
        link = work / "in" / f"ctx{k}.cub"
        if not link.exists():
            link.symlink_to(ctx_cube)
        ctx.append(link)
    ctx_map = data / "maps" / "bench_ctx_equi.map"
    c_params = ["--map", str(ctx_map), "--defaultrange", "map", "--pixres", "map",
                "-i", "cubicconvolution", "--isd", str(isd)]
    # Warm numba's cache and the page cache once, outside the measurements.
    _run([*CLI, "csm2map", str(galileo[0]), str(work / "warm.tif"), *g_params, "-q"])
    _run([*CLI, "csm2map", str(ctx_cube), str(work / "warm.tif"), *c_params, "-q"])
    runs = []
    for _ in range(args.repeat):
        run: dict = {}
        if "galileo" in sets:
            run["galileo_24"] = _compare("galileo", galileo, g_params, work)
        if "ctx" in sets:
            run["ctx_4"] = _compare("ctx", ctx, c_params, work)
        if "lazy" in sets:
            run["lazy_ctx"] = _lazy(ctx_cube, {"map": str(ctx_map), "defaultrange": "map",
                                              "pixres": "map", "interp": "cubicconvolution",
                                              "isd": str(isd)}, c_params, work)
        runs.append(run)
    print(json.dumps({
        "benchmark": "csm2map batches: csm2map-batch (LocalCluster) vs a shell loop; lazy API",
        "cores": os.cpu_count(),
        "workers": "LocalCluster default: one process per core, one thread each",
        "runs": runs,
        "targets": {"galileo_ratio": ">= 2", "ctx_ratio": ">= 1.0",
                    "lazy_build_again_s": "<= 0.5",
                    "compute_over_cli_project_write": "<= 1.15",
                    "rss": "batch workers within the single job's peak"},
    }, indent=2))


if __name__ == "__main__":
    main()
