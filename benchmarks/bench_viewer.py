"""Benchmark: the viewer (issues 5 and 13), JSON on stdout.

On the full-size CTX geometry (a generated 11264 x 5000 cube with ctx/ctxLineScan.json
as its ISD, map=maps/bench_ctx_equi.map defaultrange=map pixres=map: a 7318 x 11969
product grid at 6 m/px), compared with a reference that is the csm2map product itself
but for 10 planted pixels 50 DN off (so that the comparison path is measured and the
planted pixels must show at every zoom):

1. Server compute of one view of 1000 x 800 screen pixels (``viewer.views.compute_view``,
   median of ``--repeat``): from the whole product (built once per settings, in the
   background in the viewer) for the whole product on the plot (blocks of 16 x 16
   product pixels: means, largest |d|, most severe class) and at 1:1; live (before the
   whole product exists) at 1:1 and, for information, the whole view as a preview.
   Target: <= 100 ms. ``planted_found`` counts the planted pixels whose block shows
   |d| = 50 in the whole view.
2. The whole product: build time and memory; the whole view's and a 1:1 view's
   statistics (``compare_arrays`` over every product pixel in view).
3. In headless chromium (Playwright, /usr/bin/chromium), ``serve_viewer`` started in a
   child process: seconds to the first page (from the server listening; target <= 3 s),
   until the page says the exact overview is ready, and the page's own event-to-display
   times (from the last range change of a wheel zoom or a drag to the new images
   painted, median and max of 5 + 5; target <= 300 ms), in a 1920 x 1080 window.

    python benchmarks/bench_viewer.py [--data DIR] [--workdir DIR] [--repeat N] [--no-page]
                                      [--window WxH]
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

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]
PLANTED, PLANTED_DN = 10, 50.0


def ctx_projector(data: Path, work: Path):
    """The full-size CTX projector (cube generated once in ``work``)."""
    from bench_csm2map import make_cube

    from csm2map_core.job.pipeline import Projector

    isd = data / "ctx" / "ctxLineScan.json"
    meta = json.loads(isd.read_text())
    cube = make_cube(work / "ctx_bench.cub", meta["image_lines"], meta["image_samples"])
    projector = Projector.from_cube(cube, isd=isd, map_file=data / "maps" / "bench_ctx_equi.map",
                                    defaultrange="map", pixres="map")
    # As the viewer holds it (viewer.data.ViewerData.load): input decoded once.
    return cube, isd, projector.with_input_cache()


def _ms(f, repeat: int) -> dict:
    f()  # JIT and caches
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        times.append((time.perf_counter() - t) * 1e3)
    return {"median_ms": round(statistics.median(times), 1), "min_ms": round(min(times), 1),
            "max_ms": round(max(times), 1), "repeat": repeat}


def compute_side(projector, repeat: int) -> tuple[dict, np.ndarray]:
    from viewer.data import Reference
    from viewer.product import build_product
    from viewer.viewport import viewport_for
    from viewer.views import compute_view, view_stats

    g = projector.grid
    t = time.perf_counter()
    plain = build_product(projector, None)
    plain_s = time.perf_counter() - t
    values = plain.csm.copy()
    rng = np.random.default_rng(13)
    picks = rng.choice(np.flatnonzero(np.isfinite(values)), PLANTED, replace=False)
    values.reshape(-1)[picks] -= PLANTED_DN  # csm2map - reference = +50 there
    del plain
    ref = Reference(values, g, "planted", "csm2map product with planted pixels")
    t = time.perf_counter()
    product = build_product(projector, ref)
    build_s = time.perf_counter() - t
    xmin, xmax, ymin, ymax = g.bounds
    cx, cy, res = (xmin + xmax) / 2, (ymin + ymax) / 2, g.resolution
    whole = viewport_for(g, (xmin, xmax), (ymin, ymax), 1000, 800)
    one = viewport_for(g, (cx - 500 * res, cx + 500 * res), (cy - 400 * res, cy + 400 * res),
                       1000, 800)
    r = compute_view(g, ref, projector, product, whole)
    rows, cols = np.unravel_index(picks, g.shape)
    found = sum(r.diff[(rr - whole.row0) // whole.stride, (cc - whole.col0) // whole.stride]
                == PLANTED_DN for rr, cc in zip(rows, cols, strict=True))
    t = time.perf_counter()
    whole_stats = view_stats(ref, product, whole, 1.0)
    whole_stats_s = time.perf_counter() - t
    live_one = compute_view(g, ref, projector, None, one)
    out = {
        "product_build_s": round(build_s, 2),
        "product_build_without_reference_s": round(plain_s, 2),
        "product_mb": round(product.nbytes / 1e6),
        "view_1000x800_whole_product_from_product": {
            "blocks_px": whole.stride, "window": f"{whole.samples} x {whole.lines}",
            **_ms(lambda: compute_view(g, ref, projector, product, whole), repeat)},
        "view_1000x800_1to1_from_product": _ms(
            lambda: compute_view(g, ref, projector, product, one), repeat),
        "view_1000x800_1to1_live": _ms(lambda: compute_view(g, ref, projector, None, one),
                                        max(3, repeat // 3)),
        "view_1000x800_whole_product_live_preview": _ms(
            lambda: compute_view(g, ref, projector, None, whole), max(3, repeat // 3)),
        "planted_found": f"{found}/{PLANTED}",
        "planted_max_abs_whole_stats": whole_stats["max_abs"],
        "stats_whole_product_s": round(whole_stats_s, 2),
        "stats_1to1_view_ms": _ms(lambda: view_stats(ref, None, one, 1.0, live_one.live), 3),
    }
    if found != PLANTED:
        raise SystemExit(f"planted pixels lost in the whole view: {out}")
    return out, values


_SERVE = """
import sys, time, logging
import numpy as np
t0 = time.time()
print("T_START", t0, flush=True)
from viewer.serve import serve_viewer
import panel as pn
logging.basicConfig(level=logging.WARNING)
orig = pn.serve
def serve(*a, **k):
    print("T_LISTEN", time.time(), flush=True)
    return orig(*a, **k)
import viewer.serve as s
s.pn.serve = serve
serve_viewer(sys.argv[1], isis=sys.argv[5], port=int(sys.argv[2]), open_browser=False,
             isd=sys.argv[3], map_file=sys.argv[4], defaultrange="map", pixres="map")
"""

#: The statistics table's "whole product" cell of its first row ("–" until computed).
_WHOLE_JS = """() => {
  const walk = (root) => {
    for (const el of root.querySelectorAll('*')) {
      if (el.classList && el.classList.contains('csm2map-stats')) {
        const rows = (el.shadowRoot || el).querySelectorAll('tr');
        return rows.length > 1 ? rows[1].querySelectorAll('td')[0].innerText : '–';
      }
      if (el.shadowRoot) { const t = walk(el.shadowRoot); if (t !== null) return t; }
    }
    return null;
  };
  return walk(document) || '–';
}"""

_STATUS_JS = """() => {
  const walk = (root) => {
    for (const el of root.querySelectorAll('*')) {
      if (el.classList && el.classList.contains('csm2map-status')) {
        const r = el.shadowRoot || el; const d = r.querySelectorAll('div');
        return (d.length ? d[d.length - 1] : r).innerText;
      }
      if (el.shadowRoot) { const t = walk(el.shadowRoot); if (t !== null) return t; }
    }
    return null;
  };
  return walk(document) || '';
}"""


def page_side(cube: Path, isd: Path, map_file: Path, reference: Path,
              window: tuple[int, int] = (1920, 1080)) -> dict:
    """First page, exact overview, and event-to-display times in the browser (the
    viewer of the CTX cube against ``reference``, an ISIS cube on the product grid),
    in a browser window of ``window`` (width, height) pixels."""
    from playwright.sync_api import sync_playwright

    from viewer.serve import free_port

    port = free_port()
    with sync_playwright() as p:
        # The browser is up first: a user's browser is already running.
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": window[0], "height": window[1]})
        t_spawn = time.time()
        proc = subprocess.Popen([sys.executable, "-c", _SERVE, str(cube), str(port), str(isd),
                                 str(map_file), str(reference)], cwd=REPO, stdout=subprocess.PIPE,
                                stderr=subprocess.DEVNULL, text=True)
        marks = {}
        shown: list[float] = []
        try:
            for line in proc.stdout:
                key, _, value = line.partition(" ")
                if key in ("T_START", "T_LISTEN"):
                    marks[key] = float(value)
                if key == "T_LISTEN":
                    break
            for _ in range(400):  # the port opens just after T_LISTEN
                try:
                    page.goto(f"http://localhost:{port}/")
                    break
                except Exception:  # noqa: BLE001 - not listening yet: try again
                    time.sleep(0.05)
            page.wait_for_selector("canvas", timeout=120_000)
            page.wait_for_function(f"() => ({_STATUS_JS})().includes('view #')",
                                   timeout=120_000)
            t_ready = time.time()
            page.wait_for_function(f"() => !({_STATUS_JS})().includes('building') && "
                                   f"!({_STATUS_JS})().includes('PREVIEW')", timeout=300_000)
            t_exact = time.time()
            status = page.evaluate(_STATUS_JS)
            # The whole product's statistics and QA run in the background: measure the
            # display times once they are done (as a user zooming after the first look).
            page.wait_for_function(f"() => ({_WHOLE_JS})() !== '–'", timeout=300_000)
            t_stats = time.time()
            time.sleep(1.0)
            box = page.locator(".csm2map-csm2map canvas").first.bounding_box()
            cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
            page.mouse.move(cx, cy)
            for k in range(10):
                before = page.evaluate("() => (window.__csm2map.shown || {}).seq || 0")
                if k < 5:  # wheel zooms, in and out
                    page.mouse.wheel(0, -240 if k % 2 == 0 else 240)
                else:  # drags
                    page.mouse.move(cx, cy)
                    page.mouse.down()
                    page.mouse.move(cx + 40 * (1 if k % 2 else -1), cy + 25, steps=5)
                    page.mouse.up()
                ms = page.wait_for_function(
                    f"() => {{ const s = window.__csm2map.shown; return s && s.seq > {before}"
                    " && s.ms !== undefined && s.ms; }", timeout=30_000).json_value()
                shown.append(float(ms))
                time.sleep(0.8)
        finally:
            browser.close()
            proc.terminate()
            proc.wait(timeout=30)
    return {"window": f"{window[0]} x {window[1]}",
            "first_page": {"from_server_listening_s": round(t_ready - marks["T_LISTEN"], 2),
                           "from_process_start_s": round(t_ready - t_spawn, 2),
                           "startup_before_listening_s": round(marks["T_LISTEN"]
                                                               - marks["T_START"], 2)},
            "exact_overview_on_page_after_listening_s": round(t_exact - marks["T_LISTEN"], 1),
            "whole_product_statistics_on_page_after_listening_s":
                round(t_stats - marks["T_LISTEN"], 1),
            "status_then": status,
            "event_to_page_ms": {"median": round(statistics.median(shown)),
                                 "max": round(max(shown)), "all": [round(v) for v in shown]}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=os.environ.get("CSM2MAP_TEST_DATA",
                                                     REPO.parent / "shared" / "data"))
    ap.add_argument("--workdir", default=Path(tempfile.gettempdir()) / "csm2map-bench")
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--no-page", action="store_true", help="skip the browser measurement")
    ap.add_argument("--window", default="1920x1080", metavar="WxH",
                    help="the browser window for the page measurements")
    args = ap.parse_args()
    data, work = Path(args.data), Path(args.workdir)
    work.mkdir(parents=True, exist_ok=True)
    load0 = os.getloadavg()[0]
    t = time.perf_counter()
    cube, isd, projector = ctx_projector(data, work)
    setup_s = time.perf_counter() - t
    g = projector.grid
    compute, planted = compute_side(projector, args.repeat)
    reference = work / "ctx_planted.map.cub"
    if not args.no_page:
        from csm2map_core.cube.writer import write_cube

        write_cube(reference, planted, pixel_type="Real", groups={"Mapping": g.mapping})
    del planted
    result = {
        "benchmark": "viewer: views of the full-size CTX product, first page, display time",
        "cores": os.cpu_count(),
        "load_avg_1min_start": round(load0, 2),
        "product_grid": f"{g.samples} x {g.lines} at {g.resolution:g} m",
        "projector_setup_s": round(setup_s, 2),
        **compute,
        "targets": {"view_ms": 100, "event_to_page_ms": 300, "first_page_s": 3},
    }
    if not args.no_page and Path(CHROMIUM).exists():
        w, h = (int(v) for v in args.window.lower().split("x"))
        result.update(page_side(cube, isd, data / "maps" / "bench_ctx_equi.map", reference,
                                (w, h)))
    result["load_avg_1min_end"] = round(os.getloadavg()[0], 2)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
