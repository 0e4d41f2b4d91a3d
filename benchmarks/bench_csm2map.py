"""Benchmark: the full-size CTX csm2map job (issue 4), JSON on stdout.

A generated 11264 x 5000 Real cube with the geometry of ctx/ctxLineScan.json (passed
as ``--isd``), ``map=maps/bench_ctx_equi.map defaultrange=map``, cubic convolution, as
a child process so that its wall time per stage and peak RSS are its own. Each repeat
runs once under every numba threading layer of ``--layers`` (alternating, so that the
machine's load falls on all of them alike): the kernels are serial, so the layer should
make no difference.

    python benchmarks/bench_csm2map.py [--data DIR] [--workdir DIR] [--repeat N]
        [--layers default,workqueue]
"""

from __future__ import annotations

import argparse
import compileall
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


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


def bench_parser(doc: str) -> argparse.ArgumentParser:
    """The options every CTX benchmark takes: --data, --workdir, --repeat."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--data", default=os.environ.get("CSM2MAP_TEST_DATA",
                                                     REPO.parent / "shared" / "data"))
    ap.add_argument("--workdir", default=Path(tempfile.gettempdir()) / "csm2map-bench")
    ap.add_argument("--repeat", type=int, default=1)
    return ap


def main() -> None:
    ap = bench_parser(__doc__)
    ap.add_argument("--interp", default="cubicconvolution")
    ap.add_argument("--layers", default="default,workqueue",
                    help="NUMBA_THREADING_LAYER values to run under ('default': unset)")
    args = ap.parse_args()
    layers = args.layers.split(",")
    data, work = Path(args.data), Path(args.workdir)
    work.mkdir(parents=True, exist_ok=True)
    isd = data / "ctx" / "ctxLineScan.json"
    meta = json.loads(isd.read_text())
    cube = make_cube(work / "ctx_bench.cub", meta["image_lines"], meta["image_samples"])
    out = work / "ctx_bench.tif"
    command = [sys.executable, "-m", "csm2map_core", "csm2map", f"from={cube}", f"to={out}",
               f"map={data / 'maps' / 'bench_ctx_equi.map'}", "defaultrange=map",
               "pixres=map", f"interp={args.interp}", f"--isd={isd}"]
    compileall.compile_dir(REPO / "csm2map_core", quiet=1)
    warm = subprocess.run(command, capture_output=True, text=True, cwd=REPO)
    if warm.returncode != 0:
        sys.exit(f"csm2map failed: {warm.stderr.strip()}")
    runs: dict[str, list[dict]] = {layer: [] for layer in layers}
    for _ in range(args.repeat):
        for layer in layers:
            env = dict(os.environ)
            env.pop("NUMBA_THREADING_LAYER", None)
            if layer != "default":
                env["NUMBA_THREADING_LAYER"] = layer
            out.unlink(missing_ok=True)
            before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
            t = time.perf_counter()
            proc = subprocess.run(command, capture_output=True, text=True, cwd=REPO, env=env)
            wall = time.perf_counter() - t
            if proc.returncode != 0:
                sys.exit(f"csm2map failed: {proc.stderr.strip()}")
            rss_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
            stages = dict(re.findall(r"(\w[\w+]*) ([0-9.]+) s", proc.stderr.splitlines()[-1]))
            runs[layer].append({"wall_s": round(wall, 3),
                                "stages_s": {k: float(v) for k, v in stages.items()},
                                "peak_rss_mb": round(max(rss_kb, before) / 1024, 1)})
    import rasterio

    with rasterio.open(out) as ds:
        width, height = ds.width, ds.height
    in_bytes = meta["image_lines"] * meta["image_samples"] * 4
    out_bytes = width * height * 4
    by_layer = {layer: {"best": min(r, key=lambda x: x["wall_s"]),
                        "median_wall_s": float(np.median([x["wall_s"] for x in r])),
                        "runs": r} for layer, r in runs.items()}
    first = by_layer[layers[0]]
    print(json.dumps({
        "benchmark": "csm2map full-size CTX (ctxLineScan.json, bench_ctx_equi.map)",
        "cores": os.cpu_count(),
        "load_avg_1min": round(os.getloadavg()[0], 2),
        "output": f"{width} x {height}",
        "input_mb": round(in_bytes / 2**20, 1),
        "output_mb": round(out_bytes / 2**20, 1),
        "rss_limit_mb": round(1.5 * (in_bytes + out_bytes) / 2**20, 1),
        "best": first["best"],
        "median_wall_s": first["median_wall_s"],
        "threading_layers": by_layer,
        "targets": {"wall_s": 2.5, "rss": "<= 1.5 x (input + output)"},
    }, indent=2))


if __name__ == "__main__":
    main()
