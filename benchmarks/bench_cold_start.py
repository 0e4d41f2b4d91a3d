"""Benchmark: the first run against the second (issue 11), JSON on stdout.

Each command runs as a child process, first with an empty ``NUMBA_CACHE_DIR`` (cold:
numba compiles what the command needs, as on a fresh install, a CI runner or a new
dask worker), then again on the cache it left (warm): wall and CPU seconds of the
child, and the job's own stage times. Commands: ``isistools demo``, the Galileo 5165r
job (ISIS style, exact warp and ``--warp isis``) and ``isistools warmup``. With
``--forkserver N``, each command also runs N times as a plain ``isistools`` process
while ``isistools forkserver`` serves the warm cache (wall seconds per caller). The cold
warm-up also reports what numba compiled, per kernel: CPU seconds of its own (callees
excluded) and in all; every cold run reports the same for the kernels it compiled in
its own process (a job's background compile, csm2map_core.job.precompile, runs in a
process of its own and is not counted there). ``--repo`` runs another tree (e.g. a git
worktree of an older revision). Targets: Galileo job <= 6 s cold, demo <= 4 s cold.

    python benchmarks/bench_cold_start.py [--data DIR] [--repeat N] [--commands a,b]
        [--repo DIR] [--forkserver N]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

#: Run in the child: numba's compile events timed per kernel (thread CPU time, since a
#: job compiles on its block threads) and logged as they end, then the command itself
#: as ``isistools`` runs it (cli.run leaves without interpreter teardown).
_CHILD = """
import json, os, sys, time
from numba.core import event
stack, own, total = [], {}, {}
LOG = os.environ["BENCH_COMPILE_LOG"]
class Timer(event.Listener):
    def on_start(self, ev):
        f = ev.data["dispatcher"].py_func
        stack.append([f"{f.__module__}.{f.__qualname__}", time.thread_time(), 0.0])
    def on_end(self, ev):
        name, t0, inner = stack.pop()
        dt = time.thread_time() - t0
        own[name] = own.get(name, 0.0) + dt - inner
        total[name] = total.get(name, 0.0) + dt
        if stack:
            stack[-1][2] += dt
        with open(LOG, "w") as f:
            json.dump({"own": own, "total": total}, f)
event.register("numba:compile", Timer())
from csm2map_core.cli import run
run(sys.argv[1:])
"""


def per_kernel(compiled: dict) -> dict:
    """kernel -> compile CPU seconds, its own and with its callees, largest first."""
    own, total = compiled["own"], compiled["total"]
    return {k: {"own": round(own[k], 3), "with_callees": round(total[k], 3)}
            for k in sorted(own, key=own.get, reverse=True) if own[k] >= 0.01}


def forked(argv: list[str], cache: Path, repeat: int, repo: Path = REPO) -> dict:
    """The command as a plain ``isistools`` process while ``isistools forkserver`` runs
    on the same cache (a private socket folder): wall and CPU seconds of each caller
    (the child's work is the server's child, not counted in CPU), and the server's
    start-up wall time."""
    run_dir = Path(tempfile.mkdtemp(prefix="fs-", dir="/tmp"))  # short: a socket's path
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(repo),
               XDG_RUNTIME_DIR=str(run_dir))
    cli = [sys.executable, "-m", "csm2map_core"]
    t = time.perf_counter()
    subprocess.run([*cli, "forkserver", "start", "-q"], cwd=repo, env=env, check=True)
    started = time.perf_counter() - t
    walls = []
    try:
        for _ in range(repeat):
            t = time.perf_counter()
            proc = subprocess.run([*cli, *argv], cwd=repo, env=env, capture_output=True,
                                  text=True)
            walls.append(round(time.perf_counter() - t, 3))
            if proc.returncode != 0:
                sys.exit(f"{' '.join(argv)} failed: {proc.stderr.strip()[-2000:]}")
    finally:
        subprocess.run([*cli, "forkserver", "stop", "-q"], cwd=repo, env=env)
    return {"server_start_s": round(started, 2), "wall_s": walls,
            "median_wall_s": sorted(walls)[len(walls) // 2]}


def run(argv: list[str], cache: Path, log: Path, repo: Path = REPO) -> dict:
    """One child run: wall, CPU (user + sys) seconds, stage times, compile times."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), BENCH_COMPILE_LOG=str(log),
               PYTHONPATH=str(repo))
    log.unlink(missing_ok=True)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", _CHILD, *argv], cwd=repo, env=env,
                          capture_output=True, text=True)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        sys.exit(f"{' '.join(argv)} failed: {proc.stderr.strip()[-2000:]}")
    first = next((ln for ln in proc.stderr.splitlines() if " valid pixels; " in ln), "")
    compiled = json.loads(log.read_text()) if log.exists() else {"own": {}, "total": {}}
    return {
        "load_avg_1min": round(os.getloadavg()[0], 2),
        "wall_s": round(wall, 2),
        "cpu_s": round(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime, 2),
        "stages_s": {k: float(v) for k, v in re.findall(r"(\w[\w+]*) ([0-9.]+) s", first)},
        "compile_cpu_s": round(sum(compiled["own"].values()), 2),
        "kernels_compiled": len([k for k in compiled["own"] if k.startswith("csm2map_core")]),
        "_compiled": compiled,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=os.environ.get("CSM2MAP_TEST_DATA",
                                                     REPO.parent / "shared" / "data"))
    ap.add_argument("--repeat", type=int, default=1, help="cold/warm pairs per command")
    ap.add_argument("--commands", default="demo,galileo_exact,galileo_warp_isis,warmup",
                    help="which commands, comma-separated")
    ap.add_argument("--repo", type=Path, default=REPO, help="the tree to run")
    ap.add_argument("--forkserver", type=int, default=0, metavar="N",
                    help="also run each command N times through `isistools forkserver` "
                    "on the warm cache")
    args = ap.parse_args()
    g = Path(args.data) / "galileo"
    work = Path(tempfile.mkdtemp(prefix="csm2map-cold-"))
    galileo = ["csm2map", f"from={g / '5165r.cub'}", "map=sinusoidal.map", "pixres=camera",
               "defaultrange=minimize", "interp=cubicconvolution",
               f"--kernel={g / 'ssiAddendum005.ti'}", f"--kernel={g / 'pck00008_europa.tpc'}"]
    commands = {
        "demo": ["demo", f"--output-dir={work / 'demo'}"],
        "galileo_exact": [*galileo, f"to={work / 'g_exact.tif'}"],
        "galileo_warp_isis": [*galileo, f"to={work / 'g_isis.tif'}", "--warp", "isis"],
        "warmup": ["warmup"],
    }
    wanted = args.commands.split(",")
    have_galileo = (g / "5165r.cub").exists()
    commands = {k: v for k, v in commands.items()
                if k in wanted and (have_galileo or not k.startswith("galileo"))}
    out: dict = {"benchmark": "cold (empty NUMBA_CACHE_DIR) and warm runs per command",
                 "cores": os.cpu_count(), "load_avg_before": [round(v, 2) for v in
                                                              os.getloadavg()],
                 "commands": {}}
    out["repo"] = str(args.repo.resolve())
    warmup_compiled = None
    for name, argv in commands.items():
        runs = []
        for k in range(args.repeat):
            cache = work / f"numba-{name}-{k}"
            cold = run(argv, cache, work / "compile.json", args.repo)
            warm = run(argv, cache, work / "compile.json", args.repo)
            if name == "warmup" and warmup_compiled is None:
                warmup_compiled = cold["_compiled"]
            runs.append({"cold": cold, "warm": warm})
            if args.forkserver and name != "warmup":
                runs[-1]["warm_forkserver"] = forked(argv, cache, args.forkserver, args.repo)
        for r in runs:
            r["cold"]["compile_cpu_s_per_kernel"] = per_kernel(r["cold"].pop("_compiled"))
            r["warm"].pop("_compiled")
        out["commands"][name] = runs
    if warmup_compiled is not None:
        out["warmup_compile_cpu_s_per_kernel"] = per_kernel(warmup_compiled)
    out["load_avg_after"] = [round(v, 2) for v in os.getloadavg()]
    out["targets"] = {"galileo_cold_wall_s": 6.0, "demo_cold_wall_s": 4.0}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
