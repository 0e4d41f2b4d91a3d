"""Benchmark of the fused coarse-grid resampler (the fused numba kernel against
scipy.ndimage.map_coordinates).

A 31 MP float32 input (5600 x 5600, 1 % special pixels) resampled to a 46 MP output
(6800 x 6800) through a coarse grid every 16 output pixels of a rotated, scaled and
slightly curved mapping, as cam2map's cubic convolution would. The anchor: scipy
map_coordinates order 3 took 6.7 s; a fused numba kernel 0.66-0.72 s on 1 thread and
0.33 s on 2. The kernel is serial; two threads resample strips of output rows side by
side (grid.parallel.thread_map), as the engine does. Prints JSON: compile time, best-of
wall (and that run's CPU time) per method and thread count; the machine load is
printed too, as it inflates wall times.

    python benchmarks/bench_resample.py [--repeat 3] [--methods cubic,bilinear,nearest]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

from csm2map_core.grid.parallel import default_workers, thread_map
from csm2map_core.resample import resample_coarse

#: Output rows per strip when resampling on several threads (a multiple of the step).
STRIP_ROWS = 512


def _case(lines=5600, samples=5600, h=6800, w=6800, step=16, seed=0):
    rng = np.random.default_rng(seed)
    image = rng.random((lines, samples), dtype=np.float32) * 255.0
    special = np.zeros(image.shape, np.uint8)
    flag = rng.random(image.shape) < 0.01
    special[flag] = rng.integers(1, 6, int(flag.sum()), dtype=np.uint8)
    image[flag] = np.nan
    ny = -(-(h - 1) // step) + 2
    nx = -(-(w - 1) // step) + 2
    r, c = np.meshgrid(np.arange(ny) * step + 0.5, np.arange(nx) * step + 0.5, indexing="ij")
    ang = np.deg2rad(7.0)
    scale = lines / h * 1.02
    u, v = (r - h / 2) * scale, (c - w / 2) * scale
    node_line = lines / 2 + np.cos(ang) * u - np.sin(ang) * v + 1e-5 * v**2
    node_sample = samples / 2 + np.sin(ang) * u + np.cos(ang) * v
    return image, special, node_line, node_sample, step, (h, w)


def _resample(image, special, nl, ns, step, shape, method, threads):
    """The whole output on one thread, or strips of rows on ``threads`` threads."""
    if threads == 1:
        return resample_coarse(image, special, nl, ns, step, shape, method)
    h, w = shape

    def strip(r0: int):
        rows = min(STRIP_ROWS, h - r0)
        j0 = r0 // step
        nodes = slice(j0, j0 + max(2, -(-(rows - 1) // step) + 1))
        return resample_coarse(image, special, nl[nodes], ns[nodes], step, (rows, w), method)

    parts = thread_map(strip, range(0, h, STRIP_ROWS), threads)
    return (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--methods", default="cubic,bilinear,nearest")
    args = ap.parse_args()
    image, special, nl, ns, step, shape = _case()
    t0 = time.perf_counter()
    # a tiny call first: compilation (or loading numba's on-disk cache) is timed apart
    tiny = np.full((3, 3), 10.0)
    resample_coarse(image[:64, :64], special[:64, :64], tiny, tiny, step, (32, 32), "cubic")
    compile_s = time.perf_counter() - t0
    out = {
        "benchmark": "resample_coarse",
        "input": list(image.shape),
        "output": list(shape),
        "step": step,
        "machine": platform.machine(),
        "threads_available": default_workers(),
        "first_call_s (compile or cache load)": round(compile_s, 3),
        "wall_s": {},
        "cpu_s": {},
    }
    threads = sorted({1, min(2, default_workers())})
    for method in args.methods.split(","):
        for n in threads:
            best = cpu = np.inf
            for _ in range(args.repeat):
                t, c = time.perf_counter(), time.process_time()
                values, classes = _resample(image, special, nl, ns, step, shape, method, n)
                if time.perf_counter() - t < best:
                    best, cpu = time.perf_counter() - t, time.process_time() - c
            out["wall_s"][f"{method}/{n}t"] = round(best, 3)
            # CPU seconds of the best run: on a shared machine wall time also counts waits
            out["cpu_s"][f"{method}/{n}t"] = round(cpu, 3)
            out.setdefault("valid_fraction", {})[method] = round(float((classes == 0).mean()), 4)
    out["load_average"] = [round(v, 2) for v in os.getloadavg()]
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
