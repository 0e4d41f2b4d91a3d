"""Benchmark the native sensor models: ground -> image (and image -> ground) points/s.

Random on-image points at random heights within the ISD's reference heights are sent to
ground with ``image_to_ground`` and timed back through ``ground_to_image``. Prints one
JSON object. The kernels are serial (the engine runs tiles side by side for more
cores), so the figures are one core's:

    .venv/bin/python benchmarks/bench_sensor.py

Targets: >= 1,000,000 points/s (line scanner, ctx/ctxLineScan.json) and >= 5,000,000
points/s (frame camera) for ground_to_image at the default tolerance.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from csm2map_core.camera import sensor_from_isd  # noqa: E402

DATA = Path(os.environ.get("CSM2MAP_TEST_DATA", REPO.parent / "shared" / "data"))
CASES = {
    "linescan_ctx": DATA / "ctx" / "ctxLineScan.json",
    "frame_cassini": DATA / "isds" / "cassiniiss_isd.json",
    "frame_messenger_transverse": DATA / "isds" / "messmdis_isd.json",
}


def _best(fn, repeat: int) -> tuple[float, float]:
    """Best wall-clock and best process-CPU seconds of ``repeat`` runs (after a warm-up).

    On a shared machine the CPU time is the fairer single-core figure; both are printed.
    """
    fn()  # compile / warm
    wall = cpu = float("inf")
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall = min(wall, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    return wall, cpu


def run(case: str, path: Path, n: int, repeat: int, tolerance: float) -> dict:
    t0 = time.perf_counter()
    model = sensor_from_isd(path)
    build = time.perf_counter() - t0
    rng = np.random.default_rng(42)
    lines, samples = model.image_size
    ln = rng.uniform(0, lines, n)
    sm = rng.uniform(0, samples, n)
    lo, hi = model.reference_height
    h = rng.uniform(lo, hi, n)
    xyz = model.image_to_ground(ln, sm, h)
    ok = np.all(np.isfinite(xyz), axis=1)
    xyz, ln, sm = xyz[ok], ln[ok], sm[ok]
    out = model.ground_to_image(xyz, tolerance=tolerance)
    err = float(np.nanmax(np.hypot(out[:, 0] - ln, out[:, 1] - sm)))
    w_g2i, c_g2i = _best(lambda: model.ground_to_image(xyz, tolerance=tolerance), repeat)
    w_i2g, c_i2g = _best(lambda: model.image_to_ground(ln, sm, h[ok]), repeat)
    return {
        "case": case,
        "isd": path.name,
        "kind": model.kind,
        "points": int(ok.sum()),
        "tolerance_px": tolerance,
        "build_s": round(build, 4),
        "ground_to_image_points_per_s": round(ok.sum() / w_g2i),
        "ground_to_image_points_per_cpu_s": round(ok.sum() / c_g2i),
        "image_to_ground_points_per_s": round(ok.sum() / w_i2g),
        "image_to_ground_points_per_cpu_s": round(ok.sum() / c_i2g),
        "round_trip_max_px": err,
        "nan": int(np.isnan(out[:, 0]).sum()),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=1_000_000, help="points per case")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--tolerance", type=float, default=1e-6)
    args = ap.parse_args()
    results = [run(c, p, args.n, args.repeat, args.tolerance) for c, p in CASES.items()
               if p.exists()]
    print(json.dumps({
        "benchmark": "sensor_ground_to_image",
        "threads": 1,
        "load_average_1min": os.getloadavg()[0],
        "machine": platform.machine(),
        "python": platform.python_version(),
        "results": results,
    }, indent=2))


if __name__ == "__main__":
    main()
