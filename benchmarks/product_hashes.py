"""Hashes of the products that must stay bit-identical across engine changes: JSON.

Each product is made by ``isistools`` in a child process of the tree being checked, and
hashed over what a user gets: the pixels as stored (every band; GeoTIFF through GDAL,
ISIS cubes as their stored values), the grid (size, geotransform) and the Mapping
group. Products: the Galileo 5165r job of its History (exact warp as GeoTIFF and as an
8-bit ISIS cube; ``--warp isis`` with ISIS 3.1's tile and with the default one), the
full-size CTX benchmark job (cubic, bilinear and nearest, and cubic on one thread), and
``isistools demo``'s two products.

    python benchmarks/product_hashes.py --save before.json      # on the old code
    python benchmarks/product_hashes.py --check before.json     # on the new: exit 1 if any differs
        [--repo DIR] [--python EXE] [--only NAME,...] [--data DIR] [--workdir DIR]

``--repo``/``--python`` make the products with another tree (e.g. a git worktree of an
older revision) and interpreter; the hashing always runs here.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench_csm2map import ctx_job_argv, make_ctx_cube  # noqa: E402

GALILEO_KERNELS = ("ssiAddendum005.ti", "pck00008_europa.tpc")


def cases(data: Path, work: Path) -> dict[str, tuple[list[list[str]], list[Path]]]:
    """name -> (isistools argv lists to run, products to hash)."""
    g = data / "galileo"
    galileo = ["csm2map", f"from={g / '5165r.cub'}", "map=sinusoidal.map", "pixres=camera",
               "defaultrange=minimize", "interp=cubicconvolution", "-q",
               *[f"--kernel={g / k}" for k in GALILEO_KERNELS]]
    cube = make_ctx_cube(data, work)
    out: dict[str, tuple[list[list[str]], list[Path]]] = {
        "galileo_exact": ([[*galileo, f"to={work / 'g_exact.tif'}"]], [work / "g_exact.tif"]),
        "galileo_exact_isis_format": ([[*galileo, f"to={work / 'g_exact.cub'}"]],
                                      [work / "g_exact.cub"]),
        "galileo_warp_isis_128": ([[*galileo, f"to={work / 'g_isis128.cub'}", "--warp", "isis",
                                    "--warp-tile", "128"]], [work / "g_isis128.cub"]),
        "galileo_warp_isis": ([[*galileo, f"to={work / 'g_isis.tif'}", "--warp", "isis"]],
                              [work / "g_isis.tif"]),
        "demo": ([["demo", f"--output-dir={work / 'demo'}", "-q"]],
                 [work / "demo" / "demo.tif", work / "demo" / "demo.cub"]),
    }
    for interp in ("cubicconvolution", "bilinear", "nearestneighbor"):
        tif = work / f"ctx_{interp}.tif"
        out[f"ctx_{interp}"] = ([[*ctx_job_argv(data, cube, tif, interp), "-q"]], [tif])
    tif = work / "ctx_jobs1.tif"
    out["ctx_cubicconvolution_jobs1"] = (
        [[*ctx_job_argv(data, cube, tif, "cubicconvolution"), "-q", "--jobs", "1"]], [tif])
    return {k: v for k, v in out.items() if not k.startswith("galileo") or g.is_dir()}


def product_hash(path: Path) -> dict[str, object]:
    """sha256 of a product's stored pixels, grid and Mapping group."""
    digest = hashlib.sha256()
    if path.suffix.lower() == ".cub":
        from csm2map_core.cube.reader import open_cube

        cube = open_cube(path)
        for band in range(1, cube.shape[0] + 1):
            digest.update(np.ascontiguousarray(cube.read_raw(band)).tobytes())
        mapping = cube.mapping() or {}
        size = list(cube.shape)
    else:
        import rasterio

        with rasterio.open(path) as ds:
            digest.update(np.ascontiguousarray(ds.read()).tobytes())
            digest.update(repr(tuple(ds.transform)).encode())
            size = [ds.count, ds.height, ds.width]
        from csm2map_core.projection.mapfile import load_mapping

        mapping = load_mapping(path.with_suffix(".pvl"))
    digest.update(repr(sorted((k, str(v)) for k, v in mapping.items())).encode())
    return {"sha256": digest.hexdigest(), "size": size}


def make(argv: list[str], repo: Path, python: str) -> None:
    env = dict(os.environ, PYTHONPATH=str(repo))
    proc = subprocess.run([python, "-m", "csm2map_core", *argv], cwd=repo, env=env,
                          capture_output=True, text=True)
    if proc.returncode != 0:
        sys.exit(f"{' '.join(argv)} failed: {proc.stderr.strip()[-2000:]}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=os.environ.get("CSM2MAP_TEST_DATA",
                                                     REPO.parent / "shared" / "data"))
    ap.add_argument("--workdir", default=Path(tempfile.gettempdir()) / "csm2map-hashes")
    ap.add_argument("--repo", default=REPO, help="the tree that makes the products")
    ap.add_argument("--python", default=sys.executable, help="its interpreter")
    ap.add_argument("--only", help="comma-separated case names")
    group = ap.add_mutually_exclusive_group()
    group.add_argument("--save", metavar="FILE", help="write the hashes to FILE")
    group.add_argument("--check", metavar="FILE", help="compare with the hashes in FILE")
    args = ap.parse_args()
    work = Path(args.workdir)
    work.mkdir(parents=True, exist_ok=True)
    todo = cases(Path(args.data), work)
    if args.only:
        todo = {k: v for k, v in todo.items() if k in args.only.split(",")}
    result: dict[str, list[dict[str, object]]] = {}
    for name, (runs, products) in todo.items():
        for p in products:
            p.unlink(missing_ok=True)
        for argv in runs:
            make(argv, Path(args.repo), args.python)
        result[name] = [product_hash(p) for p in products]
    report: dict[str, object] = {"products": result}
    status = 0
    if args.check:
        expected = json.loads(Path(args.check).read_text())["products"]
        differ = sorted(k for k in result if k in expected and result[k] != expected[k])
        report["differ"] = differ
        report["unchecked"] = sorted(k for k in result if k not in expected)
        status = 1 if differ else 0
    if args.save:
        Path(args.save).write_text(json.dumps(report, indent=1) + "\n")
    print(json.dumps(report, indent=1))
    sys.exit(status)


if __name__ == "__main__":
    main()
