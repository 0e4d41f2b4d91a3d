"""The viewer in a real browser: Debian's chromium driven by Playwright (no download).

The server runs in this process (``pn.serve(threaded=True)``) so that the test can read
what it computed and compare it with what the page holds (BokehJS's models: the shared
image source, titles, tooltips) and where the page puts things (Bokeh's own layout
boxes, through the shadow DOM). Screenshots go to ``test-artifacts/``. Deselect with
``-m "not browser"``.
"""

from __future__ import annotations

import logging
import re
import time
from pathlib import Path

import numpy as np
import panel as pn
import pytest
from playwright import sync_api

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


# The shared image source of the map panes as BokehJS holds it.
_SOURCE_JS = """() => {
  for (const doc of Bokeh.documents) {
    for (const m of doc.all_models) {
      if (m.data && m.data.csm && m.data.seq) {
        const img = m.data.csm[0];
        let sum = 0;
        for (const v of img) { if (Number.isFinite(v)) sum += v; }
        return {shape: Array.from(img.shape), x: m.data.x[0], sum: sum};
      }
    }
  }
  return null;
}"""

# Visible text of the first element with a CSS class, looking into shadow roots.
_TEXT_JS = """(cls) => {
  const walk = (root) => {
    for (const el of root.querySelectorAll('*')) {
      if (el.classList && el.classList.contains(cls)) {
        const r = el.shadowRoot || el;
        const divs = r.querySelectorAll('div');
        return (divs.length ? divs[divs.length - 1] : r).innerText || r.textContent;
      }
      if (el.shadowRoot) { const t = walk(el.shadowRoot); if (t !== null) return t; }
    }
    return null;
  };
  return walk(document);
}"""

# Rows (label -> value) of the tracking table.
_TRACK_JS = """() => {
  const walk = (root) => {
    for (const el of root.querySelectorAll('*')) {
      if (el.classList && el.classList.contains('csm2map-track')) {
        const out = {};
        for (const tr of (el.shadowRoot || el).querySelectorAll('tr')) {
          const th = tr.querySelector('th'), td = tr.querySelector('td');
          if (th && td) out[th.innerText.trim()] = td.innerText.trim();
        }
        return out;
      }
      if (el.shadowRoot) { const t = walk(el.shadowRoot); if (t) return t; }
    }
    return null;
  };
  return walk(document);
}"""

# Rows of the visible Bokeh tooltip.
_TOOLTIP_JS = """() => {
  const out = [];
  const walk = (root) => {
    for (const el of root.querySelectorAll('*')) {
      if (el.classList && el.classList.contains('bk-Tooltip') && el.shadowRoot
          && el.getBoundingClientRect().width > 0) {
        const labels = el.shadowRoot.querySelectorAll('.bk-tooltip-row-label');
        const values = el.shadowRoot.querySelectorAll('.bk-tooltip-row-value');
        if (labels.length) {
          const row = {};
          labels.forEach((l, i) => { row[l.innerText.replace(/:\\s*$/, '').trim()] =
                                      values[i].innerText.trim(); });
          out.push(row);
        }
      }
      if (el.shadowRoot) walk(el.shadowRoot);
    }
  };
  walk(document);
  return out;
}"""

# Every plot's frame, canvas and colour bar boxes in page coordinates.
_BOXES_JS = """() => {
  const out = [];
  const walk = (v) => {
    if (v.frame && v.model.x_range && v.canvas_view) {
      const c = v.canvas_view.el.getBoundingClientRect();
      const f = v.frame.bbox;
      const bars = [];
      for (const r of v.renderer_views ? v.renderer_views.values() : []) {
        if (r.model.type == 'ColorBar' && r.bbox) {
          bars.push([c.left + r.bbox.left, c.top + r.bbox.top, c.left + r.bbox.right,
                     c.top + r.bbox.bottom]);
        }
      }
      out.push({name: v.model.name, title: v.model.title ? v.model.title.text : '',
                canvas: [c.left, c.top, c.right, c.bottom],
                frame: [c.left + f.left, c.top + f.top, f.width, f.height],
                mx: Math.abs(v.model.x_range.end - v.model.x_range.start) / f.width,
                my: Math.abs(v.model.y_range.end - v.model.y_range.start) / f.height,
                bars: bars});
    }
    for (const c of v.child_views || []) walk(c);
  };
  for (const v of Object.values(Bokeh.index)) walk(v);
  return out;
}"""

# A model property by the model's name (titles, renderer visibility).
_PLOT_JS = """(name) => {
  for (const doc of Bokeh.documents) {
    for (const m of doc.all_models) {
      if (m.name === name && m.title) {
        return {title: m.title.text,
                visible: m.renderers.filter(r => r.visible).map(r => r.name)};
      }
    }
  }
  return null;
}"""


class _Records(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)


@pytest.fixture(autouse=True)
def _stop_servers():
    yield
    pn.state.kill_all_servers()


@pytest.fixture()
def galileo(data_dir):
    # One data set per test: a module-wide one carried the previous tests' background
    # product builds (one builder thread) into the next test's first view.
    from conftest import need

    from viewer.data import ViewerData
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
    records = _Records()
    logging.getLogger("bokeh").addHandler(records)

    def factory():
        app = make_app(galileo)
        apps.append(app)
        return app

    port = free_port()
    pn.serve({"/": factory}, port=port, show=False, threaded=True,
             websocket_origin=[f"localhost:{port}"])
    yield f"http://localhost:{port}/", apps, records
    logging.getLogger("bokeh").removeHandler(records)
    for app in apps:
        app.close()


# Generous: a loaded 2-core machine can take tens of seconds for a view (speed is measured
# by benchmarks/bench_viewer.py, not here).
def _wait(predicate, timeout: float = 90.0, what: str = "condition"):
    t0 = time.time()
    while time.time() - t0 < timeout:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


def _open(browser, url: str, width: int = 1600, height: int = 1000):
    page = browser.new_page(viewport={"width": width, "height": height})
    errors: list[str] = []
    requests: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("request", lambda r: requests.append(r.url))
    page.goto(url)
    page.wait_for_selector("canvas", timeout=60_000)
    _wait(lambda: "view #" in (page.evaluate(_TEXT_JS, "csm2map-status") or ""), 60,
          "the status line")
    return page, errors, requests


def _status(page) -> str:
    return page.evaluate(_TEXT_JS, "csm2map-status") or ""


def _shown(page, result) -> bool:
    """True when the page's shared image source holds exactly ``result``'s view."""
    vp = result.viewport
    src = page.evaluate(_SOURCE_JS)
    return bool(src) and src["shape"] == [vp.lines, vp.samples] and \
        src["x"] == pytest.approx(vp.bounds[0]) and \
        src["sum"] == pytest.approx(float(np.nansum(result.csm)), rel=1e-6)


def _settled(app) -> bool:
    return app.result is not None and app.result.request == app._seq.get("view") and \
        not app.busy


def _canvas_of(page, css: str):
    return page.locator(f".{css} canvas").first.bounding_box()


def test_page_loads_toggles_a_setting_zooms_and_says_how_fast(served, browser):
    url, apps, records = served
    ARTIFACTS.mkdir(exist_ok=True)
    page, errors, requests = _open(browser, url)
    try:
        app = apps[0]
        _wait(lambda: _settled(app) and _shown(page, app.result), what="the first view")
        page.screenshot(path=str(ARTIFACTS / "viewer_loaded.png"))
        first = app.result

        # A setting: nearest-neighbour interpolation re-renders the view.
        page.locator(".csm2map-interp select").select_option("nearest")
        second = _wait(lambda: app.result if app.result.params.interp == "nearest"
                       and _settled(app) else None, what="the view with interp=nearest")
        nearest = app.data.projector.with_params(interp="nearest")
        engine = nearest.as_data(nearest.project())
        assert not np.array_equal(second.csm, first.csm, equal_nan=True)
        _wait(lambda: _shown(page, second), what="the nearest view on the page")
        _wait(lambda: f"view #{second.request} " in _status(page), what="its status line")

        # Zoom with the mouse wheel over the csm2map pane, into 1:1.
        box = _canvas_of(page, "csm2map-csm2map")
        page.mouse.move(box["x"] + box["width"] * 0.5, box["y"] + box["height"] * 0.55)
        for _ in range(4):
            page.mouse.wheel(0, -400)
            time.sleep(0.3)
        _wait(lambda: _settled(app) and app.result.viewport.stride == 1, 30, "a 1:1 view")
        third = app.result
        rows, cols = third.viewport.block_index
        assert np.array_equal(third.csm, engine[rows, cols], equal_nan=True)
        (x0, x1), (y0, y1) = app._view[0], app._view[1]
        left, bottom, right, top = third.bounds
        res = app.data.grid.resolution
        assert left <= min(x0, x1) + res and right >= max(x0, x1) - res
        assert bottom <= min(y0, y1) + res and top >= max(y0, y1) - res
        _wait(lambda: _shown(page, third), what="the zoomed view on the page")
        # The status says how long the page took to show it after the zoom.
        text = _wait(lambda: _status(page) if "on screen" in _status(page) else None,
                     what="the on-screen time in the status")
        assert "ms after your pan/zoom" in text and "1:1" in text
        # ... for the view last asked for, as the page measured it
        ms = float(re.search(r"on screen (\d+) ms", text).group(1))
        page_shown = page.evaluate("() => [window.__csm2map.shown, window.__csm2map.seq]")
        assert page_shown[0]["seq"] == page_shown[1]
        assert 0 < ms < 10_000 and abs(ms - page_shown[0]["ms"]) <= 1
        page.screenshot(path=str(ARTIFACTS / "viewer_zoomed.png"))
        assert not errors, f"console errors: {errors}"
        origin = url.rstrip("/")
        assert all(r.startswith((origin, "blob:", "data:")) for r in requests), \
            [r for r in requests if not r.startswith((origin, "blob:", "data:"))]
        warnings = [r.getMessage() for r in records.records if "W-1" in r.getMessage()
                    or "E-1" in r.getMessage()]
        assert not warnings, warnings
    finally:
        page.close()


@pytest.mark.parametrize("size", [(1280, 800), (1600, 1000)])
def test_layout_fits_the_window(served, browser, size):
    """Every pane and its colour bar on screen, no horizontal scrolling, frames of one
    size with square pixels; at 1600x1000 tracking and statistics are above the fold;
    a pane can be maximised."""
    url, apps, _ = served
    w, h = size
    page, errors, _ = _open(browser, url, w, h)
    try:
        app = apps[0]
        try:
            _wait(lambda: _settled(app), what="the first view")
        except AssertionError:
            raise AssertionError((app.result and app.result.request, dict(app._seq),
                                  app.busy, app._jobs.pending, app.status)) from None
        time.sleep(0.5)
        boxes = page.evaluate(_BOXES_JS)
        maps = [b for b in boxes if b["name"] and b["name"] != "csm2map-histogram"]
        assert len(maps) == 6, [b["name"] for b in boxes]
        for b in maps:
            left, top, right, bottom = b["canvas"]
            assert left >= 0 and top >= 0 and right <= w + 0.5 and bottom <= h + 0.5, b
            assert b["bars"], b["name"]
            for bar in b["bars"]:
                assert bar[0] >= 0 and bar[2] <= w + 0.5 and bar[3] <= h + 0.5, (b["name"], bar)
        frames = [b for b in maps if b["name"] != "csm2map-raw"]
        widths = {round(b["frame"][2]) for b in frames}
        heights = {round(b["frame"][3]) for b in frames}
        assert max(widths) - min(widths) <= 1 and max(heights) - min(heights) <= 1, boxes
        for b in frames:  # square pixels
            assert abs(b["mx"] - b["my"]) <= 0.01 * b["mx"], b
        scroll_w = page.evaluate("document.scrollingElement.scrollWidth")
        assert scroll_w <= w
        if size == (1600, 1000):
            for css in ("csm2map-track", "csm2map-stats"):
                box = page.locator(f".{css}").first.bounding_box()
                assert box is not None and box["y"] + box["height"] <= h, (css, box)
        side = page.locator(".csm2map-sidebar").first.bounding_box()
        for el in page.locator(".csm2map-sidebar input, .csm2map-sidebar select").all():
            b = el.bounding_box()
            if b is not None and b["width"] > 0:
                assert b["x"] + b["width"] <= side["x"] + side["width"] + 0.5, b
        page.screenshot(path=str(ARTIFACTS / f"viewer_layout_{w}x{h}.png"))
        # Maximise the difference pane.
        page.locator(".csm2map-focus select").select_option("difference")
        _wait(lambda: (page.locator(".csm2map-difference canvas").first.bounding_box()
                       or {"width": 0})["width"] >= 0.8 * (w - side["width"] - 20),
              what="the maximised difference pane")
        assert page.locator(".csm2map-csm2map canvas").first.is_hidden()
        assert not errors, errors
    finally:
        page.close()


def test_panes_grow_with_the_window(served, browser):
    url, apps, _ = served
    widths = []
    for w, h in ((1280, 800), (1600, 1000)):
        page, _, _ = _open(browser, url, w, h)
        try:
            widths.append(_canvas_of(page, "csm2map-csm2map")["width"])
        finally:
            page.close()
    assert widths[1] >= 1.1 * widths[0], widths


def test_hover_and_tracking_agree(served, browser):
    """The tooltip and the tracking table name the same pixel (ISIS 1-based) and the
    same values, on map panes at block and 1:1 zoom and on the raw pane at a sub-pixel
    position; a negative tolerance typed in is refused, not ignored."""
    url, apps, _ = served
    page, errors, _ = _open(browser, url)
    try:
        app = apps[0]
        _wait(lambda: _settled(app), what="the first view")
        for name, fx, fy in (("difference", 0.47, 0.52), ("mask", 0.61, 0.4),
                             ("csm2map", 0.55, 0.6)):
            box = _canvas_of(page, f"csm2map-{name}")
            px, py = box["x"] + fx * box["width"], box["y"] + fy * box["height"]
            page.mouse.move(px - 3, py - 3)
            page.mouse.move(px, py)
            tip = _wait(lambda: page.evaluate(_TOOLTIP_JS), what=f"a tooltip on {name}")[-1]
            want = tip["csm2map"]
            _wait(lambda: (t := page.evaluate(_TRACK_JS)) and t.get("shown: csm2map")
                  == want, 10, f"the table to show the hovered block ({name})")  # noqa: B023
            track = page.evaluate(_TRACK_JS)
            block = track["shown: block"]
            assert block == f"{tip['ISIS sample']}, {tip['ISIS line']}", (tip, track)
            assert track["shown: ISIS"] == tip["ISIS"]
            assert track["shown: d"] == tip["d"] and track["shown: class"] == tip["class"]
        # The hotspot list's first row (the worst pixel): a click goes there, at 1:1,
        # and there the tooltip names the product pixel itself.
        page.locator(".slick-cell").nth(1).click()
        _wait(lambda: _settled(app) and app.result.viewport.stride == 1, what="a 1:1 view")
        box = _canvas_of(page, "csm2map-reference")
        fb = next(b for b in page.evaluate(_BOXES_JS)
                  if b["name"] == "csm2map-reference")["frame"]
        page.mouse.move(fb[0] + fb[2] / 2 - 3, fb[1] + fb[3] / 2 - 3)
        page.mouse.move(fb[0] + fb[2] / 2, fb[1] + fb[3] / 2)
        tip = _wait(lambda: page.evaluate(_TOOLTIP_JS), what="a 1:1 tooltip")[-1]
        _wait(lambda: (t := page.evaluate(_TRACK_JS)) and t.get("ISIS sample, line")
              == f"{tip['ISIS sample']}, {tip['ISIS line']}", 10, "the table's pixel")
        track = page.evaluate(_TRACK_JS)
        assert tip["ISIS sample"] == "874" and tip["ISIS line"] == "855", tip
        assert tip["ISIS"] == "255" and track["ISIS DN"].startswith("255 (Hrs")
        assert tip["d"] == track["d = csm2map − ISIS"] == "-184.000"
        assert tip["class"] == track["class"] == "DN differs, saturated"
        assert box is not None
        # The raw pane, zoomed to 1 raw pixel per 20+ screen pixels, at CSM sample 334.088.
        page.evaluate("""() => { for (const d of Bokeh.documents) for (const m of d.all_models)
            if (m.name === 'csm2map-raw') { m.x_range.setv({start: 330, end: 340});
                                           m.y_range.setv({start: 210, end: 200}); } }""")
        _wait(lambda: app._raw_result is not None and app._raw_result[0].stride == 1,
              what="the raw pane at 1:1")
        box = _canvas_of(page, "csm2map-raw")
        fb = next(b for b in page.evaluate(_BOXES_JS) if b["name"] == "csm2map-raw")["frame"]
        sx = fb[0] + (334.088 - 330) / 10 * fb[2]
        sy = fb[1] + (205.6 - 200) / 10 * fb[3]
        page.mouse.move(sx - 2, sy)
        page.mouse.move(sx, sy)
        tip = _wait(lambda: page.evaluate(_TOOLTIP_JS), what="the raw tooltip")[-1]
        track = _wait(lambda: (t := page.evaluate(_TRACK_JS)) and
                      t.get("Raw sample, line", "").startswith("335, 206") and t, 10,
                      "the table at the raw point")
        assert tip["ISIS sample"] == "335" and tip["ISIS line"] == "206", tip
        assert tip["raw DN"] == track["Raw DN"] == track["shown: raw DN"]
        assert tip["raw DN"].isdigit()  # an 8-bit cube's DN, as stored
        assert box is not None
        # A negative tolerance: refused, with a message, the input back at 1.
        field = page.locator(".csm2map-tolerance input")
        field.fill("-1")
        field.press("Enter")
        _wait(lambda: "must be a number" in (page.evaluate(_TEXT_JS, "csm2map-error") or ""),
              what="the tolerance error")
        _wait(lambda: field.input_value() in ("1", "1.0"), what="the input reset to 1")
        assert app.tolerance == 1.0
        assert not errors, errors
    finally:
        page.close()


def test_blink_alternates_on_the_page_and_stops(served, browser):
    """One control: A/B mode blink flips the pane between csm2map and the reference on
    the server's timer, the page's title and label say which is shown; swipe stops it."""
    url, apps, _ = served
    page, errors, _ = _open(browser, url)
    try:
        app = apps[0]
        _wait(lambda: _settled(app), what="the first view")
        page.locator(".csm2map-ab button", has_text="blink").click()
        _wait(lambda: app.ab_mode == "blink" and app._blink_cb is not None,
              what="blink mode on the server")
        titles, shown = set(), set()
        t0 = time.time()
        while time.time() - t0 < 20 and not ({"now csm2map", "now ISIS"} <= {
                t[t.index("now"):] for t in titles if "now" in t}):
            plot = page.evaluate(_PLOT_JS, "csm2map-ab")
            titles.add(plot["title"])
            shown.add(tuple(r for r in plot["visible"] if r in ("A", "B", "swipe")))
            time.sleep(0.1)
        assert any("now csm2map" in t for t in titles) and any("now ISIS" in t for t in titles)
        assert {("A",), ("B",)} <= shown <= {("A",), ("B",), ("swipe",)}, shown
        page.screenshot(path=str(ARTIFACTS / "viewer_blink.png"))
        page.locator(".csm2map-ab button", has_text="swipe").click()
        _wait(lambda: app._blink_cb is None, what="the blink timer to stop")
        time.sleep(2 * app.blink_ms / 1000)
        still = page.evaluate(_PLOT_JS, "csm2map-ab")
        time.sleep(3 * app.blink_ms / 1000)
        assert page.evaluate(_PLOT_JS, "csm2map-ab") == still and "swipe" in still["title"]
        assert not errors, f"page errors: {errors}"
    finally:
        page.close()


def test_a_link_reproduces_the_view(served, browser, galileo):
    url, apps, _ = served
    grid = galileo.grid
    cx, cy = grid.ulx + 640.5 * grid.resolution, grid.uly - 400.5 * grid.resolution
    link = f"{url}?x={cx}&y={cy}&zoom=1&interp=nearest&step=4&tol=2"
    page, errors, _ = _open(browser, link)
    try:
        app = apps[-1]
        _wait(lambda: _settled(app) and app.result.viewport.stride == 1
              and app.interp == "nearest", what="the linked view")
        assert (app.interp, app.step, app.tolerance) == ("nearest", 4, 2.0)
        (x0, x1), (y0, y1) = app._view[0], app._view[1]
        assert abs((x0 + x1) / 2 - cx) <= grid.resolution
        assert abs((y0 + y1) / 2 - cy) <= grid.resolution
        box = _canvas_of(page, "csm2map-csm2map")
        page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
        page.mouse.wheel(0, 600)  # zoom out
        _wait(lambda: _settled(app) and app.result.viewport.stride > 1, what="zoomed out")
        search = _wait(lambda: (s := page.evaluate("location.search")) and "zoom=1&" not in s
                       and f"zoom={app.view_scale}" in s and s, what="the URL to follow")
        key = app.result.viewport.key()
    finally:
        page.close()
    page, errors, _ = _open(browser, url + search)
    try:
        again = apps[-1]
        try:
            _wait(lambda: _settled(again) and again.result.viewport.stride ==
                  app.result.viewport.stride, what="the same view from the link")
        except AssertionError:
            raise AssertionError((search, again.result.viewport, app.result.viewport,
                                  again._view, app._view, again.error)) from None
        k2 = again.result.viewport.key()
        s = k2[2]
        assert abs(k2[0] - key[0]) <= s and abs(k2[1] - key[1]) <= s, (key, k2)
        assert not errors, errors
    finally:
        page.close()
