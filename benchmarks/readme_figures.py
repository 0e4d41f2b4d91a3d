"""The README's Galileo figures, recomputed: JSON on stdout.

Each case is the call that 5165r.map.cub's History records (``from= map=sinusoidal.map
pixres=camera defaultrange=minimize interp=cubicconvolution``, csm2map's defaults
otherwise: ``--step 16 --warp exact``, GeoTIFF) with one change, compared with the ISIS
product by ``csm2map-compare`` at tolerance 1 DN. ``tests/test_readme_figures.py`` checks
that the README says what these give.

    python benchmarks/readme_figures.py [--data DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

#: name -> (what the README calls it, extra options, output suffix).
CASES = {
    "default": ("csm2map defaults (GeoTIFF)", [], ".tif"),
    "format_isis": ("--format isis (8-bit cube, ISIS rounding)", [], ".cub"),
    "warp_isis": ("--warp isis --warp-tile 128 (ISIS format)", ["--warp", "isis",
                                                                "--warp-tile", "128"], ".cub"),
}
KERNELS = ("ssiAddendum005.ti", "pck00008_europa.tpc")


def history_call(folder: Path, out: Path, *extra: str) -> list[str]:
    """The ISIS call of 5165r.map.cub's History, for ``isistools``."""
    return ["csm2map", f"from={folder / '5165r.cub'}", f"to={out}", "map=sinusoidal.map",
            "pixres=camera", "defaultrange=minimize", "interp=cubicconvolution",
            *[f"--kernel={folder / k}" for k in KERNELS], "-q", *extra]


def _mapping_rel_diff(a: dict, b: dict) -> float:
    """Largest relative difference between the numeric keywords two Mapping groups share."""
    worst = 0.0
    for key, va in a.items():
        try:
            x, y = float(va), float(b[key])
        except (KeyError, TypeError, ValueError):
            continue
        if x != y:
            worst = max(worst, abs(x - y) / max(abs(x), abs(y)))
    return worst


def galileo_figures(data: Path, work: Path, cases=tuple(CASES)) -> dict:
    """csm2map-compare statistics of each case against the ISIS product."""
    from csm2map_core.cli import main
    from csm2map_core.compare.comparison import compare_products
    from csm2map_core.compare.products import load_product

    folder = data / "galileo"
    isis = folder / "5165r.map.cub"
    shutil.copy(data / "maps" / "sinusoidal.map", work / "sinusoidal.map")
    here = Path.cwd()
    out: dict = {}
    os.chdir(work)  # MAP=sinusoidal.map, as the History names it
    try:
        for name in cases:
            label, extra, suffix = CASES[name]
            product = work / f"5165r.{name}{suffix}"
            if main(history_call(folder, product, *extra)) != 0:
                raise SystemExit(f"csm2map failed for {name}")
            s = compare_products(isis, product, tolerance=1.0).stats
            out[name] = {
                "settings": label, "isis_only": s["isis_only"], "csm_only": s["csm_only"],
                "identical_pct": round(100 * s["identical"], 2),
                "within_0.5_pct": round(100 * s["frac_within"]["0.5"], 2),
                "within_1_pct": round(100 * s["frac_within"]["1"], 2),
                "within_5_pct": round(100 * s["frac_within"]["5"], 2),
                "mean_dn": round(s["mean"], 4), "rms_dn": round(s["rms"], 4),
                "max_abs_dn": round(s["max_abs"], 2),
                "isis_saturated": s["isis_saturated"], "csm_saturated": s["csm_saturated"],
            }
            if name == "default":
                grid = load_product(product).grid.mapping
                out[name]["grid"] = f"{load_product(product).grid.samples} x " \
                                    f"{load_product(product).grid.lines}"
                out[name]["mapping_max_rel_diff"] = _mapping_rel_diff(
                    load_product(isis).grid.mapping, grid)
    finally:
        os.chdir(here)
    return out


def main_() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=os.environ.get("CSM2MAP_TEST_DATA",
                                                     REPO.parent / "shared" / "data"))
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        print(json.dumps(galileo_figures(Path(args.data), Path(tmp)), indent=2))


if __name__ == "__main__":
    main_()
