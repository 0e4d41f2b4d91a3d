"""Cube I/O speed: label parse, write, full and windowed reads; prints JSON.

Usage: python benchmarks/bench_cube_io.py [--lines 12288] [--samples 5000]
A synthetic Real cube of CTX size is written to a temporary folder, then read back.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from csm2map_core.cube.reader import open_cube
from csm2map_core.cube.writer import write_cube

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def _best(fn, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--lines", type=int, default=12288)
    ap.add_argument("--samples", type=int, default=5000)
    args = ap.parse_args()
    out: dict[str, float | int | str] = {"lines": args.lines, "samples": args.samples}
    ctx = DATA / "ctx" / "B10_013341_1010_XN_79S172W.cub"
    if ctx.exists():
        out["open_ctx_label_s"] = _best(lambda: open_cube(ctx), 5)
        cube = open_cube(ctx)
        out["read_ctx_4_tables_s"] = _best(lambda: [cube.table(n) for n in cube.table_names()])
    data = np.random.default_rng(0).normal(100, 10, (args.lines, args.samples)).astype("f4")
    mb = data.nbytes / 1e6
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "big.cub"
        t = time.perf_counter()
        write_cube(path, data)
        out["write_real_s"] = time.perf_counter() - t
        out["write_real_MB_per_s"] = mb / out["write_real_s"]
        cube = open_cube(path)
        full = _best(lambda: cube.read(1))
        out["read_full_s"] = full
        out["read_full_MB_per_s"] = mb / full
        out["read_window_512_s"] = _best(lambda: cube.read(1, (6000, 6512), (2000, 2512)), 5)
        t = time.perf_counter()
        write_cube(Path(d) / "u1.cub", data, pixel_type="UnsignedByte")
        out["write_unsignedbyte_s"] = time.perf_counter() - t
    json.dump(out, sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    main()
