"""Benchmark: the viewer (issue 5), JSON on stdout.

1. Server-side compute of one viewport re-projection, 1000 x 800 screen pixels, on the
   full-size CTX geometry (a generated 11264 x 5000 cube with ctx/ctxLineScan.json as
   its ISD, map=maps/bench_ctx_equi.map defaultrange=map pixres=map, so the product grid
   is 6 m/px): the median of ``compute_viewport`` (Projector.project on the window, and
   the comparison when there is a reference) at 1:1 zoom and for the whole product on
   the plot. Target: <= 100 ms median.
2. Time to first page ready: ``serve_viewer`` started in a child process, the page
   loaded in headless chromium (Playwright, /usr/bin/chromium) until its canvases and
   status line are up. Reported from the child's start and from the moment the server
   listens. Target: <= 3 s after the server starts.

    python benchmarks/bench_viewer.py [--data DIR] [--workdir DIR] [--repeat N] [--no-page]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]


def ctx_projector(data: Path, work: Path):
    """The full-size CTX projector (cube generated once in ``work``)."""
    from bench_csm2map import make_cube

    from csm2map_core.job.pipeline import Projector

    isd = data / "ctx" / "ctxLineScan.json"
    meta = json.loads(isd.read_text())
    cube = make_cube(work / "ctx_bench.cub", meta["image_lines"], meta["image_samples"])
    projector = Projector.from_cube(cube, isd=isd, map_file=data / "maps" / "bench_ctx_equi.map",
                                    defaultrange="map", pixres="map")
    # As the viewer holds it (viewer.model.ViewerData.load): input decoded once.
    return cube, isd, projector.with_input_cache()


def time_viewport(projector, x_range, y_range, repeat: int) -> dict:
    from viewer.model import compute_viewport
    from viewer.viewport import viewport_for

    vp = viewport_for(projector.grid, x_range, y_range, 1000, 800)
    compute_viewport(projector, vp, None)  # JIT and caches
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        compute_viewport(projector, vp, None)
        times.append((time.perf_counter() - t) * 1e3)
    return {"window": f"{vp.samples} x {vp.lines}", "stride_px": vp.stride,
            "median_ms": round(statistics.median(times), 1), "min_ms": round(min(times), 1),
            "max_ms": round(max(times), 1), "repeat": repeat}


_SERVE = """
import sys, time, logging
t0 = time.time()
print("T_START", t0, flush=True)
from viewer.serve import serve_viewer
import panel as pn
logging.basicConfig(level=logging.WARNING)
orig = pn.serve
def serve(*a, **k):
    print("T_LISTEN", time.time(), flush=True)
    return orig(*a, **k)
pn.serve = serve
import viewer.serve as s
s.pn.serve = serve
serve_viewer(sys.argv[1], port=int(sys.argv[2]), open_browser=False, isd=sys.argv[3],
             map_file=sys.argv[4], defaultrange="map", pixres="map")
"""


def time_first_page(cube: Path, isd: Path, map_file: Path) -> dict:
    """Seconds from the child's start (and from the server listening) to page ready."""
    from playwright.sync_api import sync_playwright

    from viewer.serve import free_port

    port = free_port()
    with sync_playwright() as p:
        # The browser is up first: a user's browser is already running.
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1700, "height": 1250})
        t_spawn = time.time()
        proc = subprocess.Popen([sys.executable, "-c", _SERVE, str(cube), str(port), str(isd),
                                 str(map_file)], cwd=REPO, stdout=subprocess.PIPE,
                                stderr=subprocess.DEVNULL, text=True)
        marks = {}
        try:
            for line in proc.stdout:
                key, _, value = line.partition(" ")
                if key in ("T_START", "T_LISTEN"):
                    marks[key] = float(value)
                if key == "T_LISTEN":
                    break
            for _ in range(200):  # the port opens just after T_LISTEN
                try:
                    page.goto(f"http://localhost:{port}/")
                    break
                except Exception:
                    time.sleep(0.05)
            page.wait_for_selector("canvas", timeout=120_000)
            page.locator(".csm2map-status").filter(has_text="request #").wait_for(
                timeout=120_000)
            t_ready = time.time()
        finally:
            browser.close()
            proc.terminate()
            proc.wait(timeout=30)
    return {"from_process_start_s": round(t_ready - t_spawn, 2),
            "from_server_listening_s": round(t_ready - marks["T_LISTEN"], 2),
            "startup_before_listening_s": round(marks["T_LISTEN"] - marks["T_START"], 2)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=os.environ.get("CSM2MAP_TEST_DATA",
                                                     REPO.parent / "shared" / "data"))
    ap.add_argument("--workdir", default=Path(tempfile.gettempdir()) / "csm2map-bench")
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--no-page", action="store_true", help="skip the browser measurement")
    args = ap.parse_args()
    data, work = Path(args.data), Path(args.workdir)
    work.mkdir(parents=True, exist_ok=True)
    t = time.perf_counter()
    cube, isd, projector = ctx_projector(data, work)
    setup_s = time.perf_counter() - t
    g = projector.grid
    xmin, xmax, ymin, ymax = g.bounds
    cx, cy = (xmin + xmax) / 2, (ymin + ymax) / 2
    res = g.resolution
    zoom = time_viewport(projector, (cx - 500 * res, cx + 500 * res),
                         (cy - 400 * res, cy + 400 * res), args.repeat)
    whole = time_viewport(projector, (xmin, xmax), (ymin, ymax), args.repeat)
    result = {
        "benchmark": "viewer: viewport re-projection (full-size CTX) and first page",
        "cores": os.cpu_count(),
        "load_avg_1min": round(os.getloadavg()[0], 2),
        "product_grid": f"{g.samples} x {g.lines} at {res:g} m",
        "projector_setup_s": round(setup_s, 2),
        "viewport_1000x800_at_1to1": zoom,
        "viewport_1000x800_whole_product": whole,
        "targets": {"viewport_median_ms": 100, "first_page_after_server_start_s": 3},
    }
    if not args.no_page and Path(CHROMIUM).exists():
        result["first_page"] = time_first_page(cube, isd, data / "maps" / "bench_ctx_equi.map")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
