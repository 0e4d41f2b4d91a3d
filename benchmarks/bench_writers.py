"""Benchmark of the GeoTIFF writer on a CTX-job-sized product.

A 7322 x 11976 float32 raster (the output of the issue-4 CTX job; 350 MB), about a third
NaN, written strip by strip through GeoTiffBlockWriter as the pipeline does, once per
setting: the default (deflate level 1 + floating-point predictor), zstd level 1, no
compression and a COG. Prints JSON: wall and CPU seconds, file size, load average (the
machine is shared: wall time includes waiting for a core).

    python benchmarks/bench_writers.py [--rows 11976] [--cols 7322] [--folder /tmp]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time

import numpy as np

from csm2map_core.writers import GeoTiffBlockWriter

SETTINGS = {
    "deflate (default)": {},
    "zstd": {"compress": "zstd"},
    "none": {"compress": "none"},
    "cog (deflate)": {"cog": True},
}


def _product(rows: int, cols: int) -> np.ndarray:
    rng = np.random.default_rng(0)
    r = np.arange(rows, dtype=np.float32)[:, None]
    c = np.arange(cols, dtype=np.float32)[None, :]
    v = 100 + 30 * np.sin(c / 50) * np.cos(r / 70) + rng.normal(0, 3, (rows, cols))
    v = v.astype(np.float32)
    v[np.broadcast_to(c > 0.6 * cols + 0.1 * r, v.shape)] = np.nan
    return v


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=11976)
    ap.add_argument("--cols", type=int, default=7322)
    ap.add_argument("--strip", type=int, default=512)
    ap.add_argument("--folder", default=tempfile.gettempdir())
    args = ap.parse_args()
    values = _product(args.rows, args.cols)
    out = {"benchmark": "GeoTiffBlockWriter", "shape": [args.rows, args.cols],
           "nan_fraction": round(float(np.isnan(values).mean()), 3), "results": {}}
    path = os.path.join(args.folder, f"bench_writers_{os.getpid()}.tif")
    transform = (0.0, 6.0, 0.0, 0.0, 0.0, -6.0)
    for name, options in SETTINGS.items():
        t, c = time.perf_counter(), time.process_time()
        with GeoTiffBlockWriter(path, width=args.cols, height=args.rows, transform=transform,
                               crs="+proj=eqc +R=3396190 +units=m +type=crs",
                               **options) as writer:
            for r0 in range(0, args.rows, args.strip):
                writer.write(r0, 0, values[r0:r0 + args.strip])
        out["results"][name] = {"wall_s": round(time.perf_counter() - t, 2),
                                "cpu_s": round(time.process_time() - c, 2),
                                "MiB": round(os.path.getsize(path) / 2**20, 1)}
        os.remove(path)
    out["load_average"] = [round(v, 2) for v in os.getloadavg()]
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
