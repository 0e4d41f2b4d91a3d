"""The viewer in a real browser: Debian's chromium driven by Playwright (no download).

The server runs in this process (``pn.serve(threaded=True)``) so that the test can read
what it computed and compare it with what the page holds (BokehJS's image sources).
Screenshots go to ``test-artifacts/``. Deselect with ``-m "not browser"``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = Path("/usr/bin/chromium")
ARTIFACTS = Path(__file__).resolve().parents[1] / "test-artifacts"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]
GALILEO_KERNELS = ("ssiAddendum005.ti", "pck00008_europa.tpc")

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.exists(),
                       reason=f"{CHROMIUM} not installed (run .ci/install-browser)"),
]

pn = pytest.importorskip("panel")
sync_api = pytest.importorskip("playwright.sync_api")

# The image sources BokehJS holds: shape, left edge and sum of finite values.
_IMAGES_JS = """() => {
  const out = [];
  for (const doc of Bokeh.documents) {
    for (const m of doc.all_models) {
      if (m.data && m.data.image && m.data.image.length) {
        const img = m.data.image[0];
        let sum = 0;
        for (const v of img) { if (Number.isFinite(v)) sum += v; }
        out.push({shape: Array.from(img.shape), x: m.data.x[0], sum: sum});
      }
    }
  }
  return out;
}"""


@pytest.fixture(autouse=True)
def _stop_servers():
    yield
    pn.state.kill_all_servers()


@pytest.fixture(scope="module")
def galileo(data_dir):
    from conftest import need

    from viewer.model import ViewerData
    from viewer.serve import warm_up

    folder = data_dir / "galileo"
    cube, product = need(folder / "5165r.cub"), need(folder / "5165r.map.cub")
    data = ViewerData.load(cube, product, kernels=[str(need(folder / k)) for k in GALILEO_KERNELS],
                           map_file=product, matchmap=True)
    warm_up(data)  # as serve_viewer does: imports and JIT before the first session
    return data


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture()
def served(galileo):
    from viewer.serve import free_port, make_app

    apps = []

    def factory():
        app = make_app(galileo)
        apps.append(app)
        return app

    port = free_port()
    pn.serve({"/": factory}, port=port, show=False, threaded=True,
             websocket_origin=[f"localhost:{port}"])
    yield f"http://localhost:{port}/", apps
    for app in apps:
        app.close()


def _wait(predicate, timeout: float = 30.0, what: str = "condition"):
    t0 = time.time()
    while time.time() - t0 < timeout:
        value = predicate()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


def _shown(page, result) -> bool:
    """True when the page's csm2map image source holds exactly ``result``'s pixels."""
    vp = result.viewport
    want_sum = float(np.nansum(result.csm))
    for img in page.evaluate(_IMAGES_JS):
        if (img["shape"] == [vp.lines, vp.samples]
                and img["x"] == pytest.approx(vp.window.bounds[0])
                and img["sum"] == pytest.approx(want_sum, rel=1e-6)):
            return True
    return False


def test_page_loads_toggles_a_setting_and_zooms(served, browser):
    url, apps = served
    ARTIFACTS.mkdir(exist_ok=True)
    page = browser.new_page(viewport={"width": 1700, "height": 1250})
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    try:
        t0 = time.time()
        page.goto(url)
        page.wait_for_selector("canvas", timeout=60_000)
        page.locator(".csm2map-status").filter(has_text="request #").wait_for(timeout=60_000)
        ready_s = time.time() - t0
        app = apps[0]
        first = app.result
        _wait(lambda: _shown(page, first), what="the first viewport on the page")
        page.screenshot(path=str(ARTIFACTS / "viewer_loaded.png"), full_page=True)

        # A setting: nearest-neighbour interpolation re-renders the viewport.
        page.locator(".csm2map-interp select").select_option("nearest")
        second = _wait(lambda: app.result if app.result.settings.interp == "nearest" else None,
                       what="the server to recompute with interp=nearest")
        nearest = app.data.projector.with_settings(interp="nearest")
        engine = nearest.as_data(nearest.project(second.viewport.window))
        assert np.array_equal(second.csm, engine, equal_nan=True)
        assert not np.array_equal(second.csm, first.csm, equal_nan=True)
        _wait(lambda: _shown(page, second), what="the nearest viewport on the page")
        status = page.locator(".csm2map-status pre")
        _wait(lambda: f"request #{second.request}" in status.inner_text(),
              what="the status line to show the new request")

        # Zoom with the mouse wheel over the csm2map pane: a finer viewport, computed by
        # the server for the new ranges and shown on the page.
        box = page.locator("canvas").first.bounding_box()
        page.mouse.move(box["x"] + box["width"] * 0.5, box["y"] + box["height"] * 0.5)
        page.mouse.wheel(0, -500)
        third = _wait(lambda: app.result if app.result.request > second.request
                      and app.result.viewport.stride < second.viewport.stride else None,
                      what="the server to compute the zoomed viewport")
        _wait(lambda: app.result.request == app._seq["view"] and not app.busy,
              what="the last request to finish")
        third = app.result
        x_range, y_range = app._ranges.x_range, app._ranges.y_range
        xmin, xmax, ymin, ymax = third.viewport.window.bounds
        step = third.viewport.window.resolution
        assert xmin <= x_range[0] + step and xmax >= x_range[1] - step
        assert ymin <= y_range[0] + step and ymax >= y_range[1] - step
        engine = app._projector.as_data(app._projector.project(third.viewport.window))
        assert np.array_equal(third.csm, engine, equal_nan=True)
        _wait(lambda: _shown(page, third), what="the zoomed viewport on the page")
        _wait(lambda: f"request #{third.request}" in status.inner_text(),
              what="the status line after the zoom")
        # The busy indicator (Panel's spinner: classes "loader spin" while busy) is off.
        _wait(lambda: page.locator(".loader.spin").count() == 0, what="the spinner to stop")
        page.screenshot(path=str(ARTIFACTS / "viewer_zoomed.png"), full_page=True)
        assert not errors, f"console errors: {errors}"
        assert ready_s < 60
    finally:
        page.close()


def _image_sums(page) -> tuple[float, ...]:
    """What every image on the page holds, as one comparable snapshot."""
    return tuple(sorted(round(img["sum"], 3) for img in page.evaluate(_IMAGES_JS)))


def test_blink_alternates_on_the_page_and_stops(served, browser):
    """The Blink toggle: the server's timer flips the A/B pane between csm2map and the
    reference (the page's images change back and forth), and turning it off stops it."""
    url, apps = served
    page = browser.new_page(viewport={"width": 1700, "height": 1250})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    try:
        page.goto(url)
        page.wait_for_selector("canvas", timeout=60_000)
        page.locator(".csm2map-status").filter(has_text="request #").wait_for(timeout=60_000)
        app = apps[0]
        _wait(lambda: _shown(page, app.result), what="the first viewport on the page")
        assert app.result.reference is not None
        page.locator(".csm2map-blink button").click()
        _wait(lambda: app.ab_mode == "blink" and app._blink_cb is not None,
              what="blink mode on the server")
        phases, snapshots = set(), set()
        t0 = time.time()
        while time.time() - t0 < 20 and (len(phases) < 2 or len(snapshots) < 2):
            phases.add(app.blink_phase)
            snapshots.add(_image_sums(page))
            time.sleep(0.1)
        assert phases == {0, 1}, phases
        assert len(snapshots) >= 2, "the page's images never changed while blinking"
        page.screenshot(path=str(ARTIFACTS / "viewer_blink.png"), full_page=True)

        page.locator(".csm2map-blink button").click()
        _wait(lambda: app._blink_cb is None, what="the blink timer to stop")
        time.sleep(2 * app.blink_ms / 1000)  # let the last tick's image arrive
        phase, still = app.blink_phase, _image_sums(page)
        time.sleep(3 * app.blink_ms / 1000)
        assert app.blink_phase == phase and _image_sums(page) == still
        assert not errors, f"page errors: {errors}"
    finally:
        page.close()
