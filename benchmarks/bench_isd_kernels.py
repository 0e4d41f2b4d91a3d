"""Benchmark: ISDs from NAIF kernels (issue 10), per kernel case, JSON on stdout.

For each case of ``instruments/`` that our drivers build: the wall time of
``isd_from_cube(label, kernels=kernels.txt)`` (open the label, furnish the kernels,
sample the ephemerides, write the ISD dict), the median of ``--repeat`` runs after one
warm-up run (imports, numba caches), wall and CPU seconds (the CPU time is what a busy
machine inflates least), with the number of ephemeris samples. Budget: 1 s per case.

    python benchmarks/bench_isd_kernels.py [--data DIR] [--repeat N] [--case NAME ...]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

BUDGET_S = 1.0


def kernels_of(folder: Path, meta: dict) -> list[Path]:
    text = (folder / meta.get("kernels_txt", "kernels.txt")).read_text()
    return [folder / line.strip() for line in text.splitlines() if line.strip()]


def label_of(folder: Path, meta: dict) -> Path:
    label = folder / meta["label"]
    if meta.get("label_kind") == "pds3":
        isis = sorted(folder.glob(f"{folder.name}*_isis*.lbl"))
        label = isis[0] if isis else label
    return label


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=os.environ.get("CSM2MAP_TEST_DATA",
                                                     REPO.parent / "shared" / "data"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--case", action="append", default=[])
    args = ap.parse_args()

    from csm2map_core.errors import Csm2MapError
    from csm2map_core.isd import isd_from_cube

    root = Path(args.data) / "instruments"
    names = args.case or sorted(p.parent.name for p in root.glob("*/case.json"))
    cases, skipped = {}, {}
    for name in names:
        folder = root / name
        meta = json.loads((folder / "case.json").read_text())
        label, kernels = label_of(folder, meta), kernels_of(folder, meta)
        try:
            isd = isd_from_cube(label, kernels=kernels)  # warm-up
        except Csm2MapError as exc:
            skipped[name] = f"{type(exc).__name__}: {str(exc)[:120]}"
            continue
        seconds, cpu = [], []
        for _ in range(args.repeat):
            start, start_cpu = time.perf_counter(), time.process_time()
            isd_from_cube(label, kernels=kernels)
            seconds.append(time.perf_counter() - start)
            cpu.append(time.process_time() - start_cpu)
        cases[name] = {"seconds": round(statistics.median(seconds), 4),
                       "cpu_seconds": round(statistics.median(cpu), 4),
                       "kernels": len(kernels),
                       "samples": len(isd["instrument_position"]["ephemeris_times"]),
                       "model": isd["name_model"].split("_")[2].lower()}
    worst = max((c["seconds"] for c in cases.values()), default=float("nan"))
    worst_cpu = max((c["cpu_seconds"] for c in cases.values()), default=float("nan"))
    print(json.dumps({"benchmark": "isd_from_kernels", "budget_s": BUDGET_S,
                      "repeat": args.repeat, "load": os.getloadavg()[0],
                      "max_seconds": worst, "max_cpu_seconds": worst_cpu,
                      "within_budget": worst <= BUDGET_S,
                      "cases": cases, "not_built": skipped}, indent=2))


if __name__ == "__main__":
    main()
