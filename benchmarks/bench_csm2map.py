"""Benchmark: the full-size CTX csm2map job, paired against another revision; JSON on stdout.

The job: a generated 11264 x 5000 Real cube with the geometry of ctx/ctxLineScan.json
(passed as ``--isd``), ``map=maps/bench_ctx_equi.map defaultrange=map pixres=map``,
cubic convolution, ZSTD GeoTIFF (an 88 Mpx product). ``--job dem`` runs the same job
with a DEM shape model: a synthetic radius DEM cube of the job's area made as ISIS's
MOLA DEM is (SimpleCylindrical, 463.0836 m/px = 128 pixels/degree, SignedWord radii with
Base 3396000 m; hills and craters of up to a few hundred metres).

Every run is a child process, timed whole (wall, CPU of the process, peak RSS). With
``--against REV`` the revision is checked out into a temporary git worktree and given
its own virtual environment (the running environment's third-party packages, so that
only csm2map's code differs; this tree runs from one made the same way; each is first
run once to fill its numba cache), and the two
run alternately (AB BA AB ...) on the same job under each numba threading layer of
``--layers``: medians per side and the pair-by-pair ratio (this tree / REV) of wall and
CPU time, so that a change is judged against a fixed baseline in one run, whatever the
machine's load does meanwhile. The products of both sides are compared pixel for pixel.

This tree's runs write their job report (``isistools csm2map --report``): the stage
table gives CPU seconds and share per stage (start-up, setup, camera, shape, warp,
decode, resample, write, GDAL's compression threads, other), each thread's idle time,
and the "limit": decode + resample + write + compress (the work no design avoids: every
input pixel decoded once, every output pixel resampled and compressed) spread over the
cores.

    python benchmarks/bench_csm2map.py [--against REV] [--repeat N] [--job ctx|dem]
        [--layers default,workqueue] [--wait-load 1.5] [--keep-baseline] [--table]
        [--forkserver] [--data DIR] [--workdir DIR]

``--forkserver`` runs this tree's jobs through ``isistools forkserver`` (docs/forkserver.md):
their CPU is then the job report's, their peak RSS is not measured.
"""

from __future__ import annotations

import argparse
import compileall
import datetime
import hashlib
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

#: ISIS's MOLA radius DEM: 128 pixels per degree on the Mars sphere of its label.
DEM_RESOLUTION = 463.0836
DEM_BASE = 3396000.0


def synthetic_image(lines: int, samples: int, seed: int = 0) -> np.ndarray:
    """Textured float32 DNs: smooth structure plus noise, so that nothing is trivial."""
    rng = np.random.default_rng(seed)
    y = np.linspace(0, 40 * np.pi, lines, dtype=np.float32)[:, None]
    x = np.linspace(0, 17 * np.pi, samples, dtype=np.float32)[None, :]
    image = 1000 + 200 * np.sin(y) * np.cos(x)
    image += rng.normal(0, 20, (lines, samples)).astype(np.float32)
    return image.astype(np.float32)


def make_cube(path: Path, lines: int, samples: int) -> Path:
    from csm2map_core.cube.writer import write_cube

    if path.exists():
        return path
    write_cube(path, synthetic_image(lines, samples), pixel_type="Real",
               groups={"Instrument": {"SpacecraftName": "MARS_RECONNAISSANCE_ORBITER",
                                      "InstrumentId": "CTX", "TargetName": "Mars"}},
               tile=(512, 512))
    return path


def make_ctx_cube(data: Path, work: Path) -> Path:
    """The benchmark's input cube in ``work`` (made once)."""
    meta = json.loads((data / "ctx" / "ctxLineScan.json").read_text())
    return make_cube(work / "ctx_bench.cub", meta["image_lines"], meta["image_samples"])


def ctx_job_argv(data: Path, cube: Path, out: Path, interp: str = "cubicconvolution"
                 ) -> list[str]:
    """``isistools`` arguments of the CTX benchmark job."""
    return ["csm2map", f"from={cube}", f"to={out}",
            f"map={data / 'maps' / 'bench_ctx_equi.map'}", "defaultrange=map", "pixres=map",
            f"interp={interp}", f"--isd={data / 'ctx' / 'ctxLineScan.json'}"]


def dem_heights(lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
    """Synthetic relief (m): a regional tilt, rolling hills and a few bowl craters."""
    h = 120.0 * (lat - 17.7) - 80.0 * (lon - 77.3)
    h += 150.0 * np.sin(lat * 21.0) * np.cos(lon * 17.0) + 60.0 * np.sin(lon * 53.0 + 1.0)
    for clat, clon, radius_deg, depth in ((17.9, 77.1, 0.12, 450.0), (17.4, 77.5, 0.07, 300.0),
                                         (17.75, 77.35, 0.04, 200.0)):
        r = np.hypot(lat - clat, (lon - clon) * np.cos(np.radians(clat))) / radius_deg
        h += np.where(r < 1.0, -depth * (1.0 - r * r), 40.0 * np.exp(-4.0 * (r - 1.0) ** 2))
    return h


def make_dem_cube(data: Path, work: Path) -> Path:
    """A radius DEM of the CTX job's area (0.3 degrees beyond it), as ISIS's MOLA DEM."""
    from csm2map_core.cube.writer import write_cube
    from csm2map_core.projection.mapfile import load_mapping

    path = work / "ctx_bench_dem.cub"
    if path.exists():
        return path
    m = load_mapping(data / "maps" / "bench_ctx_equi.map")
    radius = float(m["EquatorialRadius"])
    res = DEM_RESOLUTION
    minlat, maxlat = float(m["MinimumLatitude"]) - 0.3, float(m["MaximumLatitude"]) + 0.3
    minlon, maxlon = float(m["MinimumLongitude"]) - 0.3, float(m["MaximumLongitude"]) + 0.3
    center = 180.0
    metres = np.radians(1.0) * radius
    ulx = np.floor((minlon - center) * metres / res) * res
    uly = np.ceil(maxlat * metres / res) * res
    samples = int(np.ceil(((maxlon - center) * metres - ulx) / res))
    lines = int(np.ceil((uly - minlat * metres) / res))
    lat = (uly - (np.arange(lines) + 0.5) * res) / metres
    lon = center + (ulx + (np.arange(samples) + 0.5) * res) / metres
    heights = dem_heights(lat[:, None], lon[None, :]) - 2500.0
    mapping = {"ProjectionName": "SimpleCylindrical", "CenterLongitude": center,
               "TargetName": "Mars", "EquatorialRadius": radius,
               "PolarRadius": float(m["PolarRadius"]), "LatitudeType": "Planetocentric",
               "LongitudeDirection": "PositiveEast", "LongitudeDomain": 360,
               "MinimumLatitude": uly / metres - lines * res / metres,
               "MaximumLatitude": uly / metres, "MinimumLongitude": center + ulx / metres,
               "MaximumLongitude": center + (ulx + samples * res) / metres,
               "UpperLeftCornerX": ulx, "UpperLeftCornerY": uly, "PixelResolution": res,
               "Scale": metres / res}
    write_cube(path, np.round(heights) + DEM_BASE, pixel_type="SignedWord", base=DEM_BASE,
               multiplier=1.0, groups={"Mapping": mapping}, tile=(100, 100))
    return path


def job_argv(job: str, data: Path, work: Path, out: Path) -> list[str]:
    """``isistools`` arguments of ``job`` (``ctx`` or ``dem``)."""
    argv = ctx_job_argv(data, make_ctx_cube(data, work), out)
    if job == "dem":
        argv.append(f"--shape-model={make_dem_cube(data, work)}")
    return argv


def bench_parser(doc: str) -> argparse.ArgumentParser:
    """The options every CTX benchmark takes: --data, --workdir, --repeat."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--data", default=os.environ.get("CSM2MAP_TEST_DATA",
                                                     REPO.parent / "shared" / "data"))
    ap.add_argument("--workdir", default=Path(tempfile.gettempdir()) / "csm2map-bench")
    ap.add_argument("--repeat", type=int, default=1)
    return ap


# ------------------------------------------------------------------ the trees compared


class Tree:
    """A csm2map source tree and the interpreter that runs it."""

    def __init__(self, name: str, root: Path, python: str) -> None:
        self.name, self.root, self.python = name, root, python
        self.extra_env: dict[str, str] = {}
        compileall.compile_dir(root / "csm2map_core", quiet=1)  # as pip would

    def command(self, argv: list[str]) -> list[str]:
        return [self.python, "-m", "csm2map_core", *argv]

    def env(self, layer: str) -> dict[str, str]:
        env = dict(os.environ, **self.extra_env)
        env.pop("PYTHONPATH", None)  # the tree is on the environment's path
        env.pop("NUMBA_THREADING_LAYER", None)
        env.pop("NUMBA_CACHE_DIR", None)  # each tree's cache beside its own source
        if layer != "default":
            env["NUMBA_THREADING_LAYER"] = layer
        return env


def git(*args: str, cwd: Path = REPO) -> str:
    return subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True,
                          text=True).stdout.strip()


def tree_environment(tree: Path, venv: Path) -> str:
    """A virtual environment that runs ``tree``: the tree first on its path (as an
    editable install would put it), then this environment's packages; its python."""
    if not (venv / "bin" / "python").exists():
        subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    site = subprocess.run([str(venv / "bin" / "python"), "-c",
                           "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          check=True, capture_output=True, text=True).stdout.strip()
    ours = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    Path(site, "csm2map-bench.pth").write_text("\n".join([str(tree), *sorted(ours)]) + "\n")
    return str(venv / "bin" / "python")


def baseline_tree(rev: str, work: Path, keep: bool) -> tuple[Tree, Path]:
    """REV in a git worktree with a virtual environment of its own (see the docstring)."""
    sha = git("rev-parse", "--verify", f"{rev}^{{commit}}")
    home = work / f"baseline-{sha[:12]}" if keep else Path(tempfile.mkdtemp(
        prefix=f"csm2map-{sha[:8]}-", dir=work))
    tree = home / "tree"
    if not (tree / "csm2map_core").is_dir():
        shutil.rmtree(home, ignore_errors=True)
        home.mkdir(parents=True)
        git("worktree", "add", "--detach", str(tree), sha)
    return Tree(f"{rev} ({sha[:12]})", tree, tree_environment(tree, home / "venv")), home


def remove_baseline(home: Path) -> None:
    subprocess.run(["git", "worktree", "remove", "--force", str(home / "tree")], cwd=REPO,
                   capture_output=True)
    shutil.rmtree(home, ignore_errors=True)


# ---------------------------------------------------------------------------- running


def wait_for_quiet(limit: float | None, budget: dict[str, float]) -> float:
    """Sleep until the 1-minute load average is below ``limit`` (within the remaining
    ``budget["s"]`` seconds); returns the load average when the run starts."""
    while limit is not None and os.getloadavg()[0] >= limit and budget["s"] > 0:
        time.sleep(15)
        budget["s"] -= 15
    return round(os.getloadavg()[0], 2)


#: Runs one job and reports its rusage: a small process of its own, because a child's
#: peak RSS counts that of the process it was forked from (Linux keeps the high-water
#: mark across exec), and this benchmark holds the input image when it makes the cube.
_RUNNER = """
import json, os, subprocess, sys, time
spec = json.load(sys.stdin)
t = time.perf_counter()
proc = subprocess.Popen(spec["command"], cwd=spec["cwd"], env=spec["env"],
                        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
err = proc.stderr.read()
_, status, usage = os.wait4(proc.pid, 0)
json.dump({"wall_s": time.perf_counter() - t, "cpu_s": usage.ru_utime + usage.ru_stime,
           "peak_rss_mb": usage.ru_maxrss / 1024, "status": os.waitstatus_to_exitcode(status),
           "stderr": err.decode(errors="replace")[-2000:]}, sys.stdout)
"""


def run_once(tree: Tree, argv: list[str], layer: str, report: Path | None,
             load: float) -> dict:
    """One child run: wall, CPU (user + system) and peak RSS of that process alone."""
    extra = [f"--report={report}"] if report is not None else []
    if report is not None:
        report.unlink(missing_ok=True)
    spec = {"command": tree.command([*argv, *extra]), "cwd": str(tree.root),
            "env": tree.env(layer)}
    out = subprocess.run([sys.executable, "-S", "-c", _RUNNER], input=json.dumps(spec),
                         capture_output=True, text=True, check=True)
    result = json.loads(out.stdout)
    if result["status"] != 0:
        sys.exit(f"{tree.name}: csm2map failed: {result['stderr'].strip()}")
    run = {"wall_s": round(result["wall_s"], 3), "cpu_s": round(result["cpu_s"], 3),
           "peak_rss_mb": round(result["peak_rss_mb"], 1), "load_avg_1min": load}
    if report is not None:
        run["report"] = json.loads(report.read_text())
    if tree.extra_env.get("XDG_RUNTIME_DIR") and report is not None:
        # Through a forkserver the job is the server's child: its CPU is the report's
        # (every thread's, from the fork on), the caller's RSS is not the job's.
        run["cpu_s"] = round(run["cpu_s"] + sum(run["report"]["cpu_s"].values()), 3)
        run["peak_rss_mb"] = None
    return run


def start_forkserver(tree: Tree, layer: str) -> None:
    """``isistools forkserver`` for ``tree`` under ``layer``, in a private socket folder
    of its own (its commands go to it; see docs/forkserver.md)."""
    if not tree.extra_env:
        tree.extra_env["XDG_RUNTIME_DIR"] = tempfile.mkdtemp(prefix="fs-", dir="/tmp")
    subprocess.run(tree.command(["forkserver", "start", "-q", "--idle", "3600"]),
                   cwd=tree.root, env=tree.env(layer), check=True)


def stop_forkservers(tree: Tree, layers: list[str]) -> None:
    for layer in layers:
        subprocess.run(tree.command(["forkserver", "stop", "-q"]), cwd=tree.root,
                       env=tree.env(layer), capture_output=True)
    shutil.rmtree(tree.extra_env.pop("XDG_RUNTIME_DIR", ""), ignore_errors=True)


def summary(runs: list[dict]) -> dict:
    rss = [r["peak_rss_mb"] for r in runs if r["peak_rss_mb"] is not None]
    return {"median_wall_s": round(float(np.median([r["wall_s"] for r in runs])), 3),
            "median_cpu_s": round(float(np.median([r["cpu_s"] for r in runs])), 3),
            "peak_rss_mb": max(rss) if rss else None,
            "runs": [{k: v for k, v in r.items() if k != "report"} for r in runs]}


def pixels_hash(path: Path) -> str:
    import rasterio

    with rasterio.open(path) as ds:
        return hashlib.sha256(np.ascontiguousarray(ds.read()).tobytes()).hexdigest()


# ------------------------------------------------------------------------- the table


def stage_table(runs: list[dict], cores: int) -> dict:
    """Medians over runs of each stage's CPU seconds, each thread's idle seconds, the
    limit and the job's wall time against it."""
    from csm2map_core.timing import STAGES

    reports = [r["report"] for r in runs]
    cpu = {s: float(np.median([rep["cpu_s"].get(s, 0.0) for rep in reports])) for s in STAGES}
    total = sum(cpu.values())
    rows = [{"stage": s, "cpu_s": round(v, 3), "share": round(v / total, 3)}
            for s, v in cpu.items()]
    idle = {}
    for k in range(len(reports[0]["threads"])):
        name = reports[0]["threads"][k]["name"]
        values = [rep["threads"][k]["idle_s"] for rep in reports if len(rep["threads"]) > k]
        waits = [rep["threads"][k]["waiting_for_a_core_s"] or 0.0 for rep in reports
                 if len(rep["threads"]) > k]
        idle[name] = {"idle_s": round(float(np.median(values)), 3),
                      "waiting_for_a_core_s": round(float(np.median(waits)), 3)}
    limit = (cpu["decode"] + cpu["resample"] + cpu["write"] + cpu["compress"]) / cores
    wall = float(np.median([r["wall_s"] for r in runs]))
    return {"rows": rows, "total_cpu_s": round(total, 3), "threads_idle": idle,
            "limit_s": round(limit, 3), "job_wall_s": round(wall, 3),
            "job_over_limit": round(wall / limit, 3) if limit else None}


def markdown(table: dict) -> str:
    lines = ["| stage | CPU s | share |", "|---|---|---|"]
    lines += [f"| {r['stage']} | {r['cpu_s']:.3f} | {100 * r['share']:.1f} % |"
              for r in table["rows"]]
    lines += [f"| idle: {name} | {v['idle_s']:.3f} | (waiting for a core "
              f"{v['waiting_for_a_core_s']:.3f} s) |" for name, v in table["threads_idle"].items()]
    lines.append(f"| limit: (decode + resample + write + compress) / cores | "
                 f"{table['limit_s']:.3f} | job {table['job_wall_s']:.3f} s = "
                 f"{table['job_over_limit']}x |")
    return "\n".join(lines)


def main() -> None:
    ap = bench_parser(__doc__)
    ap.set_defaults(repeat=5)
    ap.add_argument("--job", choices=["ctx", "dem"], default="ctx")
    ap.add_argument("--against", metavar="REV", help="git revision to pair every run with")
    ap.add_argument("--layers", default="default",
                    help="NUMBA_THREADING_LAYER values to run under ('default': unset), "
                    "comma-separated")
    ap.add_argument("--wait-load", type=float, metavar="LOAD",
                    help="before each run, wait until the 1-minute load average is below LOAD")
    ap.add_argument("--wait-max", type=float, default=7200.0, metavar="S",
                    help="give up waiting for a quiet machine after S seconds in all")
    ap.add_argument("--keep-baseline", action="store_true",
                    help="keep REV's worktree and environment in --workdir for the next run")
    ap.add_argument("--table", action="store_true",
                    help="also print the stage table as Markdown on stderr")
    ap.add_argument("--forkserver", action="store_true",
                    help="run this tree's jobs through `isistools forkserver` (one per layer, "
                    "started before the runs): what a shell loop over cubes gets")
    args = ap.parse_args()
    data, work = Path(args.data), Path(args.workdir)
    work.mkdir(parents=True, exist_ok=True)
    layers = args.layers.split(",")
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    # this tree runs from an environment made the same way as the baseline's
    current = Tree("this tree", REPO, tree_environment(REPO, work / "current-venv"))
    sides: list[tuple[str, Tree]] = [("current", current)]
    home = None
    if args.against:
        baseline, home = baseline_tree(args.against, work, args.keep_baseline)
        sides.append(("baseline", baseline))
    outputs = {side: work / f"{args.job}_{side}.tif" for side, _ in sides}
    argvs = {side: job_argv(args.job, data, work, outputs[side]) for side, _ in sides}
    budget = {"s": args.wait_max}
    started = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
    load_before = round(os.getloadavg()[0], 2)
    try:
        for side, tree in sides:  # fill each tree's numba cache (untimed)
            for layer in layers:
                run_once(tree, argvs[side], layer, None, 0.0)
                if args.forkserver and side == "current":  # then the server loads it
                    start_forkserver(tree, layer)
        runs = {layer: {side: [] for side, _ in sides} for layer in layers}
        for k in range(args.repeat):
            for layer in layers:
                for side, tree in (sides if k % 2 == 0 else sides[::-1]):
                    report = work / "report.json" if side == "current" else None
                    load = wait_for_quiet(args.wait_load, budget)
                    runs[layer][side].append(run_once(tree, argvs[side], layer, report, load))
        identical = None
        if args.against:
            identical = pixels_hash(outputs["current"]) == pixels_hash(outputs["baseline"])
    finally:
        if args.forkserver:
            stop_forkservers(current, layers)
        if home is not None and not args.keep_baseline:
            remove_baseline(home)
    by_layer = {}
    for layer, per_side in runs.items():
        entry = {side: summary(r) for side, r in per_side.items()}
        if args.against:
            pairs = [{"wall_ratio": round(a["wall_s"] / b["wall_s"], 3),
                      "cpu_ratio": round(a["cpu_s"] / b["cpu_s"], 3)}
                     for a, b in zip(per_side["current"], per_side["baseline"], strict=True)]
            entry["pairs"] = pairs
            for key in ("wall_ratio", "cpu_ratio"):
                entry[f"median_{key}"] = round(float(np.median([p[key] for p in pairs])), 3)
        by_layer[layer] = entry
    result = {
        "benchmark": f"csm2map {args.job} job (ctxLineScan.json, bench_ctx_equi.map"
                     + (", synthetic MOLA-like DEM)" if args.job == "dem" else ")"),
        "date": started,
        "command": [Path(a).name if "/" in a else a for a in argvs["current"]],
        "cores": cores,
        "load_avg_1min": {"before": load_before, "after": round(os.getloadavg()[0], 2)},
        "this_tree": git("describe", "--always", "--dirty"),
        "this_tree_through_forkserver": args.forkserver,
        "against": ({"rev": args.against, "tree": sides[1][1].name} if args.against else None),
        "identical_products": identical,
        "layers": by_layer,
    }
    if len(layers) > 1:
        first = by_layer[layers[0]]["current"]["median_wall_s"]
        result["layer_wall_ratio"] = {layer: round(by_layer[layer]["current"]["median_wall_s"]
                                                   / first, 3) for layer in layers[1:]}
    table = stage_table(runs[layers[0]]["current"], cores)
    result["stages"] = table
    print(json.dumps(result, indent=1))
    if args.table:
        print(markdown(table), file=sys.stderr)


if __name__ == "__main__":
    main()
