"""The viewer in a real browser: Debian's chromium driven by Playwright (no download).

The server runs in this process (``pn.serve(threaded=True)``) so that the test can read
what it computed and compare it with what the page holds (BokehJS's models: the shared
image source, titles, tooltips) and where the page puts things (Bokeh's own layout
boxes, through the shadow DOM). Screenshots go to ``test-artifacts/``. Deselect with
``-m "not browser"``.

Issue 21's defects each have a test here (``test_d1_...`` to ``test_d9_...``); the
command-line ones (``map=`` that does not exist, ``--help``) are in tests/test_cli.py.
"""

from __future__ import annotations

import gc
import io
import logging
import os
import re
import sys
import time
import urllib.error
import urllib.request
import weakref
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

#: Paths the server opened while ``_OPENS_WATCHED`` is set (an audit hook: every
#: open() of the process, whichever module asks).
_OPENED: list[str] = []
_OPENS_WATCHED: list[bool] = []


def _audit(event: str, args: tuple) -> None:
    if _OPENS_WATCHED and event in ("open", "os.listdir", "os.scandir") and args:
        _OPENED.append(str(args[0]))


sys.addaudithook(_audit)

# The shared image source of the map panes as BokehJS holds it (the csm2map pane's
# image's; the often hidden images have sources of their own with the same columns).
_SOURCE_JS = """() => {
  for (const doc of Bokeh.documents) {
    for (const p of doc.all_models) {
      if (p.name === 'csm2map-csm2map') {
        const m = p.renderers[0].data_source;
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

# From now on, at every frame the page draws, note which of the A/B pane's renderers are
# visible (each change of that set, in order): what the user saw, frame by frame.
_FRAMES_JS = """() => {
  let fig = null;
  for (const doc of Bokeh.documents) for (const m of doc.all_models)
    if (m.name === 'csm2map-ab') fig = m;
  const seen = window.__csm2map_ab_frames = [];
  let last = null;
  const sample = () => {
    const now = fig.renderers.filter(r => r.visible && ['A', 'B', 'swipe'].includes(r.name))
      .map(r => r.name).join('+');
    if (now !== last) { seen.push(now); last = now; }
    requestAnimationFrame(sample);
  };
  requestAnimationFrame(sample);
}"""

# The A/B pane's single sides draw from sources of their own (not the view's source,
# whose every image BokehJS colours at each view): for each side, whether it is shown,
# and whether its source holds the view's arrays now.
_SIDES_JS = """() => {
  const named = (name) => {
    for (const doc of Bokeh.documents) for (const m of doc.all_models)
      if (m.name === name) return m;
    return null;
  };
  const view = named('csm2map-csm2map').renderers[0].data_source;
  const out = {};
  for (const r of named('csm2map-ab').renderers) {
    if (r.name !== 'A' && r.name !== 'B') continue;
    const d = r.data_source.data;
    out[r.name] = {own: r.data_source !== view, visible: r.visible,
                   current: d.csm[0] === view.data.csm[0] && d.ref[0] === view.data.ref[0]};
  }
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


# Boxes (page coordinates) of the elements inside the first element with a CSS class:
# its own box, its table cells, and its Bokeh canvases' titles.
_INSIDE_JS = """([cls, sel]) => {
  const walk = (root) => {
    for (const el of root.querySelectorAll('*')) {
      if (el.classList && el.classList.contains(cls)) return el;
      if (el.shadowRoot) { const t = walk(el.shadowRoot); if (t) return t; }
    }
    return null;
  };
  const host = walk(document);
  if (!host) return null;
  const box = (e) => {
    const r = e.getBoundingClientRect();
    return [r.left, r.top, r.right, r.bottom];
  };
  const found = [];
  const collect = (root) => {
    for (const el of root.querySelectorAll(sel)) {
      found.push({box: box(el), text: el.innerText || ''});
    }
    for (const el of root.querySelectorAll('*')) if (el.shadowRoot) collect(el.shadowRoot);
  };
  collect(host.shadowRoot || host);
  return {box: box(host), items: found};
}"""

# All the text of the first element with a CSS class (shadow roots included).
_ALL_TEXT_JS = """(cls) => {
  const walk = (root) => {
    for (const el of root.querySelectorAll('*')) {
      if (el.classList && el.classList.contains(cls)) return (el.shadowRoot || el).textContent;
      if (el.shadowRoot) { const t = walk(el.shadowRoot); if (t !== null) return t; }
    }
    return null;
  };
  return walk(document);
}"""

# A Bokeh model's properties by the model's name.
_MODEL_JS = """([name, props]) => {
  for (const doc of Bokeh.documents) for (const m of doc.all_models)
    if (m.name === name) { const out = {}; for (const p of props) out[p] = m[p]; return out; }
  return null;
}"""

# The A/B pane's swipe as the page put it together: is each column csm2map's or the
# reference's, and where is the divider (screen fraction of the frame).
_SWIPE_JS = """() => {
  let src = null, ab = null, span = null, fig = null;
  for (const doc of Bokeh.documents) for (const m of doc.all_models) {
    if (m.name === 'csm2map-csm2map') src = m.renderers[0].data_source;
    if (m.data && m.data.ab) ab = m;
    if (m.name === 'swipe-divider') span = m;
    if (m.name === 'csm2map-ab') fig = m;
  }
  const csm = src.data.csm[0], ref = src.data.ref[0], out = ab.data.ab[0];
  if (!out || !out.shape || out.length !== csm.length) return null;
  const [h, w] = csm.shape;
  let cut = -1, bad = 0;
  for (let c = 0; c < w; c++) {
    let isCsm = true, isRef = true;
    for (let r = 0; r < h; r += 7) {
      const v = out[r * w + c], a = csm[r * w + c], b = ref[r * w + c];
      const eq = (x, y) => (x === y) || (Number.isNaN(x) && Number.isNaN(y));
      if (!eq(v, a)) isCsm = false;
      if (!eq(v, b)) isRef = false;
    }
    if (isCsm && !isRef) cut = c + 1;
    if (!isCsm && !isRef) bad += 1;
  }
  const xr = fig.x_range;
  return {cut: cut, w: w, bad: bad, f: (span.location - xr.start) / (xr.end - xr.start),
          x: src.data.x[0], dw: src.data.dw[0], loc: span.location};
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


def _galileo(data_dir, **kw):
    from conftest import need

    from viewer.data import ViewerData
    from viewer.serve import warm_up

    folder = data_dir / "galileo"
    cube, product = need(folder / "5165r.cub"), need(folder / "5165r.map.cub")
    data = ViewerData.load(cube, product, kernels=[str(need(folder / k))
                                                   for k in GALILEO_KERNELS], **kw)
    warm_up(data)  # as serve_viewer does: imports and JIT before the first session
    return data


@pytest.fixture()
def galileo(data_dir):
    # One data set per test: a module-wide one carried the previous tests' background
    # product builds (one builder thread) into the next test's first view.
    return _galileo(data_dir)


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        yield b
        b.close()


class _Server:
    """A served viewer of ``data`` in this process: its URL, its sessions' apps and
    the warnings Bokeh and the viewer logged."""

    def __init__(self, data, keep: bool = True, **serve) -> None:
        from viewer.serve import free_port, make_app

        self.apps: list = []  # ``keep``: the sessions' apps; else weak references to them
        self.records = _Records()
        for name in ("bokeh", "viewer", "tornado"):
            logging.getLogger(name).addHandler(self.records)

        def factory():
            app = make_app(data)
            self.apps.append(app if keep else weakref.ref(app))
            return app

        self.port = free_port()
        pn.serve({"/": factory}, port=self.port, show=False, threaded=True,
                 websocket_origin=[f"localhost:{self.port}"], **serve)
        self.url = f"http://localhost:{self.port}/"

    def close(self) -> None:
        for name in ("bokeh", "viewer", "tornado"):
            logging.getLogger(name).removeHandler(self.records)
        for app in self.apps:
            app = app() if isinstance(app, weakref.ref) else app
            if app is not None:
                app.close()


@pytest.fixture()
def served(galileo):
    server = _Server(galileo)
    yield server.url, server.apps, server.records
    server.close()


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


def _open(browser, url: str, width: int = 1600, height: int = 1000, **context):
    page = browser.new_page(viewport={"width": width, "height": height}, **context)
    errors: list[str] = []
    requests: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("request", lambda r: requests.append(r.url))
    page.goto(url)
    page.wait_for_selector("canvas", timeout=90_000)
    _wait(lambda: "view #" in (page.evaluate(_TEXT_JS, "csm2map-status") or ""), 90,
          "the status line")
    return page, errors, requests


def _status(page) -> str:
    return page.evaluate(_TEXT_JS, "csm2map-status") or ""


def _message(page) -> str:
    return page.evaluate(_TEXT_JS, "csm2map-error") or ""


def _shown(page, result) -> bool:
    """True when the page's shared image source holds exactly ``result``'s view."""
    vp = result.viewport
    src = page.evaluate(_SOURCE_JS)
    return bool(src) and src["shape"] == [vp.lines, vp.samples] and \
        src["x"] == pytest.approx(vp.bounds[0]) and \
        src["sum"] == pytest.approx(float(np.nansum(result.csm)), rel=1e-6)


def _settled(app) -> bool:
    mv = app.map_view
    return mv.result is not None and mv.result.request == app.jobs.seq.get("view") and \
        not app.jobs.pending


def _canvas_of(page, css: str):
    return page.locator(f".{css} canvas").first.bounding_box()


def _at_first_view(browser, served):
    """A new page of the served viewer, once its first view is on it: (page, errors, app)."""
    url, apps, _ = served
    page, errors, _ = _open(browser, url)
    app = apps[-1]
    _wait(lambda: _settled(app) and _shown(page, app.map_view.result), what="the first view")
    return page, errors, app


def _pointer_on_csm2map_pane(page) -> dict:
    """The pointer to the csm2map pane's centre; the pane's box."""
    box = _canvas_of(page, "csm2map-csm2map")
    page.mouse.move(box["x"] + box["width"] * 0.5, box["y"] + box["height"] * 0.5)
    return box


def _boxes(page) -> dict:
    return {b["name"]: b for b in page.evaluate(_BOXES_JS) if b["name"]}


def _stats_cell(page, label: str, column: int = 0) -> str:
    """The statistics table's cell of row ``label`` (0: whole product, 1: view)."""
    return page.evaluate("""([label, col]) => {
  const walk = (root) => {
    for (const el of root.querySelectorAll('*')) {
      if (el.classList && el.classList.contains('csm2map-stats')) {
        for (const tr of (el.shadowRoot || el).querySelectorAll('tr')) {
          const th = tr.querySelector('th');
          if (th && th.innerText.trim() === label) return tr.querySelectorAll('td')[col].innerText;
        }
      }
      if (el.shadowRoot) { const t = walk(el.shadowRoot); if (t !== null) return t; }
    }
    return null;
  };
  return walk(document);
}""", [label, column]) or ""


def _select(page, css: str, value: str) -> None:
    page.locator(f".{css} select").select_option(value)


# --------------------------------------------------------------------------- the page


def test_page_loads_toggles_a_setting_zooms_and_says_how_fast(served, browser):
    url, apps, records = served
    ARTIFACTS.mkdir(exist_ok=True)
    page, errors, requests = _open(browser, url)
    try:
        app = apps[0]
        mv = app.map_view
        _wait(lambda: _settled(app) and _shown(page, mv.result), what="the first view")
        page.screenshot(path=str(ARTIFACTS / "viewer_loaded.png"))
        first = mv.result
        _select(page, "csm2map-interp", "nearest")
        second = _wait(lambda: mv.result if mv.result.params.interp == "nearest"
                       and _settled(app) else None, what="the view with interp=nearest")
        assert not np.array_equal(second.csm, first.csm, equal_nan=True)
        _wait(lambda: _shown(page, second), what="the nearest view on the page")
        _wait(lambda: f"view #{second.request} " in _status(page), what="its status line")
        # a view the server pushed after a setting is not timed: no stale figure
        assert "on screen" not in _status(page), _status(page)
        nearest = app.data.projector.with_params(interp="nearest")
        engine = nearest.as_data(nearest.project())
        box = _canvas_of(page, "csm2map-csm2map")
        page.mouse.move(box["x"] + box["width"] * 0.5, box["y"] + box["height"] * 0.55)
        for _ in range(4):
            page.mouse.wheel(0, -400)
            time.sleep(0.3)
        _wait(lambda: _settled(app) and mv.result.viewport.stride == 1, 30, "a 1:1 view")
        third = mv.result
        rows, cols = third.viewport.block_index
        stored = mv.compare_as.apply(engine[rows, cols], nearest.project().special[rows, cols],
                                     app.data.reference.saturation)[0]
        assert np.array_equal(third.csm, stored, equal_nan=True)
        (x0, x1), (y0, y1) = mv.view[0], mv.view[1]
        left, bottom, right, top = third.bounds
        res = app.data.grid.resolution
        assert left <= min(x0, x1) + res and right >= max(x0, x1) - res
        assert bottom <= min(y0, y1) + res and top >= max(y0, y1) - res
        _wait(lambda: _shown(page, third), what="the zoomed view on the page")
        text = _wait(lambda: _status(page) if "on screen" in _status(page) else None,
                     what="the on-screen time in the status")
        assert "ms after your pan/zoom" in text and "1:1" in text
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


def _shown_tab(page, name: str) -> None:
    page.locator(".csm2map-tabs .bk-tab", has_text=name).first.click()
    time.sleep(0.4)


@pytest.mark.parametrize("size", [(1280, 800), (1600, 1000), (1920, 1080)])
def test_d4_layout_works_down_to_1280x800_with_nothing_cut(served, browser, size):
    """Every pane and colour bar on screen, no scrolling sideways, frames of one size
    with square pixels and room to see (at 1280 x 800 they were 140 x 178 px); the
    statistics' columns, the hotspot table's columns and the histogram's title inside
    their boxes and the window."""
    url, apps, _ = served
    w, h = size
    page, errors, _ = _open(browser, url, w, h)
    try:
        app = apps[0]
        _wait(lambda: _settled(app) and app.stats.whole is not None, what="the first view")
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
        assert min(widths) >= 180 and min(heights) >= 180, (widths, heights)
        for b in frames:  # square pixels
            assert abs(b["mx"] - b["my"]) <= 0.01 * b["mx"], b
        assert page.evaluate("document.scrollingElement.scrollWidth") <= w
        side = page.locator(".csm2map-sidebar").first.bounding_box()
        for el in page.locator(".csm2map-sidebar input, .csm2map-sidebar select").all():
            b = el.bounding_box()
            if b is not None and b["width"] > 0:
                assert b["x"] + b["width"] <= side["x"] + side["width"] + 0.5, b
        right_edge = _statistics_fit(page, w)
        _shown_tab(page, "Hotspots")
        heads = _wait(lambda: [c for c in page.evaluate(
            _INSIDE_JS, ["csm2map-lower", ".slick-header-column"])["items"]
            if c["text"].strip()], 20, "the hotspot table's header")
        assert len(heads) == 9 and all(c["box"][2] <= right_edge for c in heads), heads
        _shown_tab(page, "Histogram")
        hist = _wait(lambda: _boxes(page).get("csm2map-histogram"), 10, "the histogram")
        title_w = page.evaluate("""() => { for (const v of Object.values(Bokeh.index)) {
            const walk = (v) => { if (v.model.name === 'csm2map-histogram') return v;
              for (const c of v.child_views || []) { const r = walk(c); if (r) return r; } };
            const f = walk(v); if (f) { const t = f.title_view || [...f.renderer_views.values()]
              .find(r => r.model.type === 'Title'); return t ? t.bbox.right : null; } } }""")
        assert title_w is not None and title_w <= hist["canvas"][2] - hist["canvas"][0] + 0.5
        page.screenshot(path=str(ARTIFACTS / f"viewer_layout_{w}x{h}.png"))
        assert not errors, errors
    finally:
        page.close()


def _statistics_fit(page, w: int) -> float:
    """Assert every cell of the statistics (the view's column too) lies inside the lower
    panel and the window; returns that right edge."""
    stats = page.evaluate(_INSIDE_JS, ["csm2map-stats", "td, th"])
    lower = page.locator(".csm2map-lower").first.bounding_box()
    right_edge = min(w, lower["x"] + lower["width"]) + 0.5
    cells = [c for c in stats["items"] if c["text"].strip()]
    assert cells and all(c["box"][2] <= right_edge for c in cells), \
        [c for c in cells if c["box"][2] > right_edge][:3]
    assert any("view" in c["text"] for c in cells)
    return right_edge


@pytest.mark.parametrize("size", [(1280, 800), (1920, 1080)])
def test_d4_the_demo_s_statistics_fit(browser, size):
    """The demo's statistics (its view column was cut even at 1920 x 1080)."""
    from viewer.demo import demo_data

    server = _Server(demo_data())
    page, errors, _ = _open(browser, server.url, *size)
    try:
        app = server.apps[-1]
        _wait(lambda: _settled(app) and app.stats.whole is not None, what="the statistics")
        time.sleep(0.5)
        _statistics_fit(page, size[0])
        assert page.evaluate("document.scrollingElement.scrollWidth") <= size[0]
        assert not errors, errors
    finally:
        page.close()
        server.close()


def test_the_dark_theme_and_back(served, browser):
    """``?theme=dark`` (the header's button) darkens the page and every pane; the button
    goes back to the light page."""
    url, apps, _ = served
    page, errors, _ = _open(browser, url + "?theme=dark")
    try:
        app = apps[-1]
        _wait(lambda: _settled(app), what="the first view")
        for name in ("csm2map-csm2map", "csm2map-reference", "csm2map-raw"):
            fill = page.evaluate(_MODEL_JS, [name, ["background_fill_color",
                                                    "border_fill_color"]])
            assert fill == {"background_fill_color": "#1e1e1e",
                            "border_fill_color": "#1e1e1e"}, (name, fill)
        page.locator(".csm2map-theme button").click()
        _wait(lambda: "theme=light" in page.evaluate("location.search"), 30, "the light page")
        _wait(lambda: "view #" in _status(page), 90, "the light page's first view")
        fill = page.evaluate(_MODEL_JS, ["csm2map-csm2map", ["background_fill_color"]])
        assert fill["background_fill_color"] != "#1e1e1e", fill
        assert not errors, errors
    finally:
        page.close()


_MAPPING_JS = """() => {
  const lin = Bokeh.require('models/mappers/linear_color_mapper').LinearColorMapper;
  const bokehs = Bokeh.require('models/mappers/continuous_color_mapper')
    .ContinuousColorMapper.prototype._v_compute;
  const values = [NaN, -Infinity, -10, -0.5, -0.49, 0, 0.5, 1.49, 2.5, 3.49, 3.5, 3.51, 100,
                  Infinity];
  let seed = 7;
  for (let i = 0; i < 2000; i++) {
    seed = (seed * 16807) % 2147483647;
    values.push(seed / 2147483647 * 6 - 1.5);
  }
  const data = new Float32Array(values);
  const cases = [[-0.5, 3.5, null, null], [-0.5, 3.5, 11, 22], [1, 1, null, 33], [0, 2, 44, null]];
  const out = {patched: lin.prototype._v_compute !== bokehs, differ: []};
  for (const [low, high, low_color, high_color] of cases) {
    const m = new lin({palette: ['#000000', '#404040', '#808080', '#c0c0c0'], low, high});
    const palette = new Uint32Array([1, 2, 3, 4]);
    const colors = {nan_color: 99, low_color: low_color ?? undefined,
                    high_color: high_color ?? undefined};
    const ours = new Uint32Array(data.length), theirs = new Uint32Array(data.length);
    m._v_compute(data, ours, palette, colors);
    bokehs.call(m, data, theirs, palette, colors);
    const n = ours.reduce((k, v, i) => k + (v !== theirs[i]), 0);
    if (n) out.differ.push([low, high, n]);
  }
  // the bytes an image is drawn from: ours (the palette in byte order) and BokehJS's own
  const rgba = Object.getOwnPropertyDescriptor(
    Bokeh.require('models/mappers/color_mapper').ColorMapper.prototype, 'rgba_mapper').get;
  out.bytes_patched = Object.getOwnPropertyDescriptor(lin.prototype, 'rgba_mapper') !== undefined;
  out.bytes_differ = [];
  const palettes = [['#000000', '#ff8000', '#12345678', 'red'], ['#00000000', '#c8c8c8', 'blue']];
  for (const palette of palettes) {
    for (const xs of [data, new Uint8Array([0, 1, 2, 3, 8, 9, 200])]) {
      const m = new lin({palette, low: -0.5, high: 3.5, low_color: '#010203',
                         high_color: '#a0b0c0d0', nan_color: '#00000000'});
      const a = m.rgba_mapper.v_compute(xs), b = rgba.call(m).v_compute(xs);
      const n = a.reduce((k, v, i) => k + (v !== b[i]), 0) + Math.abs(a.length - b.length);
      if (n) out.bytes_differ.push([palette.length, xs.length, n]);
    }
  }
  return out;
}"""


def test_the_faster_colour_mapping_maps_as_bokeh_does(served, browser):
    """The page's own loop for the linear colour mappers (figures.BOKEH_SPEED_JS) gives
    BokehJS's colours for every value: NaN, below, at and above the range, its top edge,
    a range of zero width, with and without low/high colours; and the bytes an image is
    drawn from are BokehJS's own."""
    url, apps, _ = served
    page, errors, _ = _open(browser, url)
    try:
        _wait(lambda: _settled(apps[-1]), what="the first view")
        out = page.evaluate(_MAPPING_JS)
        assert out == {"patched": True, "differ": [], "bytes_patched": True,
                       "bytes_differ": []}, out
        assert not errors, errors
    finally:
        page.close()


_GLYPH_SHEETS_JS = """() => {
  const G = Bokeh.require('models/renderers/glyph_renderer');
  const views = [];
  for (const m of Bokeh.documents[0].all_models) {
    if (m instanceof G.GlyphRenderer) views.push(...Bokeh.index.find(m));
  }
  // each shown image's canvas holds the bytes its colour mapper makes of its data
  const I = Bokeh.require('models/glyphs/image');
  const canvases = [];
  for (const v of views) {
    const g = v.glyph;
    if (!(g instanceof I.ImageView) || !v.model.visible || !g.image_data) continue;
    for (let i = 0; i < g.image_data.length; i++) {
      const c = g.image_data[i], w = g.image_width[i], h = g.image_height[i];
      const got = c.getContext('2d', {willReadFrequently: true}).getImageData(0, 0, w, h).data;
      const want = g.model.color_mapper.rgba_mapper.v_compute(g.image.get(i));
      let same = got.length === want.length;  // transparent pixels read back as 0, 0, 0, 0
      for (let k = 0; same && k < want.length; k += 4) {
        same = want[k + 3] === 0 ? got[k + 3] === 0
          : got[k] === want[k] && got[k + 1] === want[k + 1] && got[k + 2] === want[k + 2]
            && got[k + 3] === want[k + 3];
      }
      canvases.push(same);
    }
  }
  return {n: views.length, painted: views.filter((v) => v.model.visible).length,
          sheets: [...new Set(views.map((v) => v.position.el.textContent))], canvases};
}"""


def test_a_zoom_places_no_glyph_element_and_the_panes_still_draw(served, browser):
    """Glyph renderers' DOM elements are hidden once (figures.BOKEH_SPEED_JS) and a zoom
    writes none of their style sheets again; the images are still drawn on the canvas."""
    from PIL import Image

    page, errors, app = _at_first_view(browser, served)
    try:
        mv = app.map_view
        first = mv.result
        box = _pointer_on_csm2map_pane(page)
        page.mouse.wheel(0, -400)
        _wait(lambda: _settled(app) and mv.result is not first and _shown(page, mv.result),
              30, "the zoomed view on the page")
        out = page.evaluate(_GLYPH_SHEETS_JS)
        assert out["n"] >= 5 and out["painted"] >= 5, out
        assert out["sheets"] == [":host { display: none; }"], out
        assert len(out["canvases"]) >= 5 and all(out["canvases"]), out["canvases"]
        shot = np.asarray(Image.open(io.BytesIO(page.screenshot(clip={
            "x": box["x"] + box["width"] * 0.3, "y": box["y"] + box["height"] * 0.3,
            "width": box["width"] * 0.4, "height": box["height"] * 0.4}))).convert("L"))
        assert len(np.unique(shot)) > 8, np.unique(shot)  # the image, not a blank frame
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
    same values, to the last digit (block means of 16 stored DNs end in .0625: the
    rounding tie the tooltip and the table once broke apart), with lat/lon; on map
    panes at block and 1:1 zoom and on the raw pane at a sub-pixel position; a
    negative tolerance typed in is refused, not ignored."""
    url, apps, _ = served
    page, errors, _ = _open(browser, url)
    try:
        app = apps[0]
        mv = app.map_view
        _wait(lambda: _settled(app), what="the first view")
        r = mv.result
        assert r.viewport.stride == 4
        ties = np.argwhere(np.isfinite(r.csm) & (np.abs((r.csm * 1000) % 1 - 0.5) < 1e-6))
        assert len(ties), "no block mean at a rounding tie"
        fb = _boxes(page)["csm2map-csm2map"]["frame"]
        xr = page.evaluate(_MODEL_JS, ["csm2map-csm2map", ["x_range", "y_range"]])
        cases = [("difference", 0.47, 0.52), ("mask", 0.61, 0.4)]
        i, j = ties[len(ties) // 2]
        left, bottom, right, top = r.bounds
        bx = left + (j + 0.5) * (right - left) / r.csm.shape[1]
        by = top - (i + 0.5) * (top - bottom) / r.csm.shape[0]
        del xr
        ranges = page.evaluate("""() => { for (const d of Bokeh.documents) for (const m of
            d.all_models) if (m.name === 'csm2map-csm2map') return [m.x_range.start,
            m.x_range.end, m.y_range.start, m.y_range.end]; }""")
        cases.append(("csm2map", (bx - ranges[0]) / (ranges[1] - ranges[0]),
                      (ranges[3] - by) / (ranges[3] - ranges[2])))
        for name, fx, fy in cases:
            f = _boxes(page)[f"csm2map-{'ab' if name == 'A/B' else name}"]["frame"]
            px, py = f[0] + fx * f[2], f[1] + fy * f[3]
            page.mouse.move(px - 3, py - 3)
            page.mouse.move(px, py)
            tip = _wait(lambda: page.evaluate(_TOOLTIP_JS), what=f"a tooltip on {name}")[-1]
            want = tip["csm2map"]
            _wait(lambda: (t := page.evaluate(_TRACK_JS)) and t.get("shown: csm2map")
                  == want, 10, f"the table to show the hovered block ({name})")  # noqa: B023
            track = page.evaluate(_TRACK_JS)
            assert track["shown: block"] == f"{tip['ISIS sample']}, {tip['ISIS line']}", \
                (tip, track)
            assert track["shown: ISIS"] == tip["ISIS"]
            assert track["shown: d"] == tip["d"] and track["shown: class"] == tip["class"]
            lat, lon = (float(v) for v in tip["lat, lon (°)"].split(","))
            tlat, tlon = (float(v) for v in track["Lat / Lon (°)"].split("/"))
            assert abs(lat - tlat) < 2e-4 and abs(lon - tlon) < 2e-4, (tip, track)
        assert want.endswith("3") or want.endswith("8"), want  # .0625 -> .063, .5625 -> .563
        del fb
        # The hotspot list's first row (the worst pixel): a click goes there, at 1:1,
        # and there the tooltip names the product pixel itself.
        _shown_tab(page, "Hotspots")
        page.locator(".slick-cell").nth(1).click()
        _wait(lambda: _settled(app) and mv.result.viewport.stride == 1, what="a 1:1 view")
        fb = _boxes(page)["csm2map-reference"]["frame"]
        page.mouse.move(fb[0] + fb[2] / 2 - 3, fb[1] + fb[3] / 2 - 3)
        page.mouse.move(fb[0] + fb[2] / 2, fb[1] + fb[3] / 2)
        tip = _wait(lambda: page.evaluate(_TOOLTIP_JS), what="a 1:1 tooltip")[-1]
        _wait(lambda: (t := page.evaluate(_TRACK_JS)) and t.get("ISIS sample, line")
              == f"{tip['ISIS sample']}, {tip['ISIS line']}", 10, "the table's pixel")
        track = page.evaluate(_TRACK_JS)
        assert tip["ISIS sample"] == "874" and tip["ISIS line"] == "855", tip
        assert tip["ISIS"] == "255" and track["ISIS DN"].startswith("255 (Hrs")
        assert tip["csm2map"] == "71" == track["shown: csm2map"]  # stored as 8-bit: integers
        assert tip["d"] == track["d = csm2map − ISIS"] == "-184.000"
        assert tip["class"] == track["class"] == "DN differs, saturated"
        # The raw pane, zoomed to 1 raw pixel per 20+ screen pixels, at CSM sample 334.088.
        page.evaluate("""() => { for (const d of Bokeh.documents) for (const m of d.all_models)
            if (m.name === 'csm2map-raw') { m.x_range.setv({start: 330, end: 340});
                                           m.y_range.setv({start: 210, end: 200}); } }""")
        _wait(lambda: app.raw.shown is not None and app.raw.shown[0].stride == 1,
              what="the raw pane at 1:1")
        fb = _boxes(page)["csm2map-raw"]["frame"]
        sx = fb[0] + (334.088 - 330) / 10 * fb[2]
        sy = fb[1] + (205.6 - 200) / 10 * fb[3]

        def raw_tip():  # hovered again until the page draws the 1:1 image the server sent
            page.mouse.move(sx - 2, sy)
            page.mouse.move(sx, sy)
            tips = page.evaluate(_TOOLTIP_JS)
            return tips and "raw DN" in tips[-1] and tips[-1]

        tip = _wait(raw_tip, 30, "the raw tooltip at 1:1")
        track = _wait(lambda: (t := page.evaluate(_TRACK_JS)) and
                      t.get("Raw sample, line", "").startswith("335, 206") and t, 10,
                      "the table at the raw point")
        assert tip["ISIS sample"] == "335" and tip["ISIS line"] == "206", tip
        assert tip["raw DN"] == track["Raw DN"] == track["shown: raw DN"]
        assert tip["raw DN"].isdigit()  # an 8-bit cube's DN, as stored
        field = page.locator(".csm2map-tolerance input")
        field.fill("-1")
        field.press("Enter")
        _wait(lambda: "must be a number" in _message(page), what="the tolerance error")
        _wait(lambda: field.input_value() in ("1", "1.0"), what="the input reset to 1")
        assert app.comparison.tolerance == 1.0
        assert not errors, errors
    finally:
        page.close()


def test_blink_alternates_on_the_page_and_stops(served, browser):
    """One control: A/B mode blink flips the pane between csm2map and the reference on
    the server's timer, the page's title and label say which is shown; swipe stops it.
    No frame the page draws shows neither side (the changes of one flip reach the page
    together: sent one by one, a frame could fall between "A hidden" and "B shown")."""
    url, apps, _ = served
    page, errors, _ = _open(browser, url)
    try:
        app = apps[0]
        _wait(lambda: _settled(app), what="the first view")
        page.evaluate(_FRAMES_JS)
        page.locator(".csm2map-ab button", has_text="blink").click()
        _wait(lambda: app.ab.mode == "blink" and app.ab.blinking, what="blink on the server")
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
        sides = page.evaluate(_SIDES_JS)
        assert all(side["own"] for side in sides.values()), sides
        assert all(side["current"] for side in sides.values() if side["visible"]), sides
        _wait(lambda: len(page.evaluate("() => window.__csm2map_ab_frames")) >= 9, 30,
              "eight flips drawn")
        page.locator(".csm2map-ab button", has_text="swipe").click()
        _wait(lambda: not app.ab.blinking, what="the blink timer to stop")
        time.sleep(2 * app.ab.blink_ms / 1000)
        still = page.evaluate(_PLOT_JS, "csm2map-ab")
        time.sleep(3 * app.ab.blink_ms / 1000)
        assert page.evaluate(_PLOT_JS, "csm2map-ab") == still and "swipe" in still["title"]
        # In swipe mode a view change leaves the hidden sides' sources alone.
        page.evaluate("""() => { for (const doc of Bokeh.documents) for (const m of doc.all_models)
          if (m.name === 'csm2map-csm2map') { const r = m.x_range, w = r.end - r.start;
            r.setv({start: r.start + 0.1 * w, end: r.end + 0.1 * w}); } }""")
        _wait(lambda: not any(side["visible"] or side["current"]
                              for side in page.evaluate(_SIDES_JS).values()),
              what="a new view, not copied to the hidden sides")
        frames = page.evaluate("() => window.__csm2map_ab_frames")
        assert frames[0] == "swipe" and frames[-1] == "swipe" and "A" in frames \
            and "B" in frames, frames
        assert set(frames) <= {"A", "B", "swipe"}, frames  # one side in every frame
        assert not errors, f"page errors: {errors}"
    finally:
        page.close()


def test_keys_walk_the_hotspots_and_the_distance_tool_measures_clicks(served, browser):
    """Keys pressed on the page: n / p walk the hotspot list (the view goes to each at
    1:1), 3 maximises the difference pane and 0 brings all back, m starts the distance
    tool, whose clicks on a pane give the length on the body, and Esc clears it; the
    page lists the keys."""
    url, apps, _ = served
    page, errors, _ = _open(browser, url)
    try:
        app = apps[0]
        mv = app.map_view
        _wait(lambda: _settled(app) and app.hotspots.shown, what="the hotspots")
        shown = app.hotspots.shown

        def at(h) -> bool:
            rows, cols = mv.result.viewport.block_index
            return rows.start <= h.row < rows.stop and cols.start <= h.col < cols.stop

        for key, index in (("n", 0), ("n", 1), ("p", 0)):
            page.keyboard.press(key)
            _wait(lambda: app.hotspots.current == index and _settled(app)  # noqa: B023
                  and mv.result.viewport.stride == 1 and at(shown[index]),  # noqa: B023
                  60, f"the view at hotspot {index} after {key}")
            _wait(lambda: _shown(page, mv.result), 30, "that view on the page")
        page.keyboard.press("3")
        _wait(lambda: mv.focus == "difference", 10, "the difference pane maximised")
        page.keyboard.press("0")
        _wait(lambda: mv.focus == "none", 10, "all panes again")
        page.keyboard.press("m")
        _wait(lambda: app.measure.active, 10, "the distance tool on")
        _wait(lambda: _settled(app), 30, "the panes back")
        time.sleep(0.5)
        f = _boxes(page)["csm2map-csm2map"]["frame"]
        for fx in (0.3, 0.7):
            page.mouse.click(f[0] + fx * f[2], f[1] + 0.5 * f[3])
            time.sleep(0.3)
        _wait(lambda: len(app.measure.xs) == 2, 10, "two measured points")
        _shown_tab(page, "Measure")
        text = _wait(lambda: "km on EUROPA" in (t := page.evaluate(
            _ALL_TEXT_JS, "csm2map-measure-text") or "") and t, 10, "the length on the page")
        assert "2 points" in text and "km on the map" in text
        page.keyboard.press("Escape")
        _wait(lambda: not app.measure.xs, 10, "the points cleared")
        keys = page.evaluate(_ALL_TEXT_JS, "csm2map-shortcuts") or ""
        assert "next hotspot" in keys and "measure on / off" in keys, keys
        assert not errors, errors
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
        mv = app.map_view
        _wait(lambda: _settled(app) and mv.result.viewport.stride == 1
              and app.settings.interp == "nearest", what="the linked view")
        assert (app.settings.interp, app.settings.step, app.comparison.tolerance) == (
            "nearest", 4, 2.0)
        (x0, x1), (y0, y1) = mv.view[0], mv.view[1]
        assert abs((x0 + x1) / 2 - cx) <= grid.resolution
        assert abs((y0 + y1) / 2 - cy) <= grid.resolution
        box = _canvas_of(page, "csm2map-csm2map")
        page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
        page.mouse.wheel(0, 600)  # zoom out
        _wait(lambda: _settled(app) and mv.result.viewport.stride > 1, what="zoomed out")
        search = _wait(lambda: (s := page.evaluate("location.search")) and "zoom=1&" not in s
                       and f"zoom={mv.view_scale}" in s and s, what="the URL to follow")
        key = mv.result.viewport.key()
    finally:
        page.close()
    page, errors, _ = _open(browser, url + search)
    try:
        again = apps[-1].map_view
        _wait(lambda: _settled(apps[-1]) and again.result.viewport.stride ==
              mv.result.viewport.stride, what="the same view from the link")
        k2 = again.result.viewport.key()
        s = k2[2]
        assert abs(k2[0] - key[0]) <= s and abs(k2[1] - key[1]) <= s, (key, k2)
        assert not errors, errors
    finally:
        page.close()


# --------------------------------------------------------------------------- D1 security


def _listening(port: int) -> set[str]:
    import psutil

    return {c.laddr.ip for c in psutil.net_connections(kind="tcp")
            if c.status == psutil.CONN_LISTEN and c.laddr.port == port}


def _get(url: str) -> int:
    try:
        with urllib.request.urlopen(url, timeout=60) as r:
            return r.status
    except urllib.error.HTTPError as exc:
        return exc.code


def test_the_url_follows_the_view_once_it_stays(served, browser):
    """Zooms in quick succession each reach the page, but the URL (a history entry per
    change) follows only the view that stays, once it has stayed LINK_DELAY_S."""
    from viewer.mapview import LINK_DELAY_S

    page, errors, app = _at_first_view(browser, served)
    try:
        mv = app.map_view
        time.sleep(3 * LINK_DELAY_S)
        _wait(lambda: f"zoom={mv.view_scale}" in page.evaluate("location.search"), 10,
              "the URL of the first view")
        entries = page.evaluate("history.length")
        asked, dropped = app.jobs.seq["view"], app.jobs.dropped
        _pointer_on_csm2map_pane(page)
        for _ in range(3):
            page.mouse.wheel(0, -240)
            time.sleep(0.2)
        _wait(lambda: _settled(app) and _shown(page, mv.result), 30, "the last view")
        assert app.jobs.seq["view"] - asked - (app.jobs.dropped - dropped) >= 2  # applied
        _wait(lambda: f"zoom={mv.view_scale}" in page.evaluate("location.search"), 10,
              "the URL of the last view")
        time.sleep(3 * LINK_DELAY_S)
        assert page.evaluate("history.length") == entries + 1
        assert not errors, errors
    finally:
        page.close()


def test_d1_the_server_listens_on_this_machine_only(data_dir, browser):
    """Before: 0.0.0.0 and [::] (the whole app reachable from the network). Now
    127.0.0.1 unless an address is given."""
    from viewer.serve import free_port, serve_viewer

    port = free_port()
    serve_viewer(None, port=port, open_browser=False, threaded=True, warm=False)
    _wait(lambda: _listening(port), 30, "the server to listen")
    assert _listening(port) == {"127.0.0.1"}
    page, errors, _ = _open(browser, f"http://127.0.0.1:{port}/")
    assert not errors, errors
    page.close()


def test_d1_another_address_is_opened_deliberately_and_ipv6_serves_the_page(data_dir,
                                                                           browser,
                                                                           monkeypatch):
    """``--address ::`` (IPv6, and IPv4 where the system maps it): the page at
    http://[::1]:PORT/ loads and works (before: HTTP 500 from Panel's Host parsing)."""
    from viewer.serve import free_port, serve_viewer

    monkeypatch.delenv("BOKEH_ALLOW_WS_ORIGIN", raising=False)  # restored afterwards
    port = free_port()
    serve_viewer(None, port=port, open_browser=False, threaded=True, warm=False, address="::")
    _wait(lambda: _listening(port), 30, "the server to listen")
    assert "::" in _listening(port)
    status = _wait(lambda: _get(f"http://[::1]:{port}/"), 120, "an answer on [::1]")
    assert status == 200
    page, errors, _ = _open(browser, f"http://[::1]:{port}/")
    try:
        _wait(lambda: "view #" in _status(page), 60, "the demo's first view over IPv6")
        assert not errors, errors
    finally:
        page.close()


@pytest.fixture()
def dem_folder(tmp_path, data_dir):
    """A DEM folder as ``--dem-dir`` names it: a DEM of Europa, a link in it leading out
    of it (to /etc/passwd), and a cube beside the folder (reachable as ../)."""
    sys.path.insert(0, str(Path(__file__).parent))
    from test_shape import _dem

    folder = tmp_path / "dems"
    folder.mkdir()
    _dem(folder / "europa.cub", "Europa", 1561000.0)
    (folder / "link.cub").symlink_to("/etc/passwd")
    _dem(tmp_path / "outside.cub", "Europa", 1561000.0)
    return folder


def test_d1_no_path_from_a_link_or_the_page_is_opened(data_dir, dem_folder, browser):
    """``?shape=/etc/passwd``, ``../outside.cub``, a link out of the DEM folder: left
    out of the settings, said on the page, and never opened (an audit hook sees every
    open of the process); the page offers only the DEMs allowed at start."""
    import dataclasses

    from viewer.paths import AllowedFiles

    data = dataclasses.replace(_galileo(data_dir), dems=AllowedFiles.for_dems(
        folder=dem_folder), store=None)
    server = _Server(data)
    try:
        for value in ("/etc/passwd", "../outside.cub", "link.cub", "../../etc/hostname"):
            _OPENED.clear()
            _OPENS_WATCHED.append(True)
            try:
                page, errors, _ = _open(browser, f"{server.url}?shape={value}")
                app = server.apps[-1]
                msg = _wait(lambda: "Ignored in the link" in _message(page)  # noqa: B023
                            and _message(page), 30, "the refusal on the page")  # noqa: B023
            finally:
                _OPENS_WATCHED.clear()
            assert f"shape={value}" in msg and "not a DEM this viewer was started with" in msg
            assert app.settings.shape_model == "auto"
            assert not [p for p in _OPENED if "passwd" in p or "outside" in p
                        or "hostname" in p or p.endswith("link.cub")], _OPENED
            options = page.locator(".csm2map-shape select option").all_inner_texts()
            assert options == ["auto", "ellipsoid", "europa.cub"], options
            assert page.evaluate("location.search") == "?shape=auto"  # what is in force
            page.close()
    finally:
        server.close()


# --------------------------------------------------------------------------- D2 settings


def _frames(page) -> dict:
    return {n: [round(v) for v in b["frame"]] for n, b in _boxes(page).items()
            if n.startswith("csm2map-") and n != "csm2map-histogram"}


@pytest.mark.parametrize("dem", ["mars", "far", "not a dem"])
def test_d2_a_wrong_dem_keeps_the_product_and_says_why(data_dir, tmp_path, browser, dem):
    """A Mars DEM under Europa, a DEM that misses the image, a file that is no DEM:
    refused with the CLI's own one-line reason, kept on the page (not gone after a
    moment), the product and the panes as they were (no reflow, the grey stretch of
    the other panes unchanged), the URL back at the setting in force, no errors logged;
    a good DEM is then taken."""
    import dataclasses

    from viewer.paths import AllowedFiles

    sys.path.insert(0, str(Path(__file__).parent))
    from test_shape import _dem

    bad = {"mars": data_dir / "dem" / "mola_compressed_prep.cub",
           "far": _dem(tmp_path / "far.cub", "Europa", 1561000.0, lat=(50.0, 70.0),
                       lon=(10.0, 40.0)),
           "not a dem": tmp_path / "text.cub"}[dem]
    if dem == "not a dem":
        bad.write_text("not a cube")
    good = _dem(tmp_path / "near.cub", "Europa", 1561000.0)
    why = {"mars": "DEM of MARS but the image is of EUROPA", "far": "meets no surface",
           "not a dem": "cannot be read"}[dem]
    data = dataclasses.replace(_galileo(data_dir), dems=AllowedFiles.for_dems([bad, good]),
                               store=None)
    server = _Server(data)
    page, errors, _ = _open(browser, server.url)
    try:
        app = server.apps[-1]
        mv = app.map_view
        _wait(lambda: _settled(app) and app.stats.whole is not None, what="the first view")
        time.sleep(0.5)
        before = page.evaluate(_SOURCE_JS)
        frames = _frames(page)
        grey = page.evaluate(_MODEL_JS, ["csm2map-reference", ["renderers"]])
        del grey
        product = mv.product
        low = app.stretch.mapper.low
        _select(page, "csm2map-shape", bad.name)
        msg = _wait(lambda: "refused" in _message(page) and _message(page), 60,
                    "the refusal on the page")
        assert why in msg, msg
        time.sleep(3)  # still there
        assert why in _message(page)
        assert app.settings.shape_model == "auto" and mv.product is product
        assert page.locator(".csm2map-shape select").input_value() == "auto"
        assert "shape=" not in page.evaluate("location.search") or \
            "shape=auto" in page.evaluate("location.search")
        assert page.evaluate(_SOURCE_JS) == before  # the product's view, as it was
        assert _frames(page) == frames  # no reflow: the view stays
        assert app.stretch.mapper.low == low
        logged = [r.getMessage() for r in server.records.records if r.levelno >= logging.ERROR]
        assert not logged and not errors, (logged, errors)
        _select(page, "csm2map-shape", good.name)
        _wait(lambda: mv.projector.shape.name == f"DEM {good.name}" and _settled(app)
              and mv.product is not None, 120, "the good DEM's product")
        _wait(lambda: why not in _message(page), 10, "the message to go")
    finally:
        page.close()
        server.close()


def test_d2_a_clip_with_no_footprint_leaves_the_other_settings_working(data_dir, browser,
                                                                      monkeypatch):
    """``--clip-to-footprint`` where no footprint can be read or computed (the walk made
    to fail): the page says the clip is off, only the clip's box is greyed, and another
    setting still makes a new product (before: every setting greyed until a restart)."""
    from csm2map_core.errors import FootprintError
    from csm2map_core.job.pipeline import Projector

    def no_outline(self):
        raise FootprintError("no pixel of the image sees the target")

    monkeypatch.setattr(Projector, "_footprint", no_outline)
    server = _Server(_galileo(data_dir, clip_to_footprint=True))
    page, errors, _ = _open(browser, server.url)
    try:
        app = server.apps[-1]
        _wait(lambda: _settled(app), what="the first view")
        alerts = page.evaluate(_ALL_TEXT_JS, "csm2map-alert") or ""
        assert "Clip to footprint is off" in alerts, alerts
        assert page.locator(".csm2map-clip input").is_disabled()
        for css in ("csm2map-interp", "csm2map-step", "csm2map-shape"):
            assert page.locator(f".{css} select").is_enabled(), css
        assert page.locator(".csm2map-dense input").is_enabled()
        _select(page, "csm2map-interp", "nearest")
        _wait(lambda: app.map_view.projector.params.interp == "nearest" and _settled(app),
              60, "the nearest-neighbour product")
        assert not app.map_view.projector.params.clip_to_footprint
        assert "refused" not in _message(page)
        assert not errors, errors
    finally:
        page.close()
        server.close()


# --------------------------------------------------------------------------- D3 panes


def test_d3_maximise_fills_the_grid_and_a_link_keeps_focus_and_view(served, browser,
                                                                    galileo):
    """Maximise: the pane takes the grid's whole area with square pixels (before: a
    1440 x 179 strip stretched 3:1) and the server computes the view for that frame; a
    link with focus= opens maximised at its view (before: the view was ignored)."""
    url, apps, _ = served
    page, errors, _ = _open(browser, url, 1600, 1000)
    try:
        app = apps[0]
        _wait(lambda: _settled(app), what="the first view")
        grid_box = page.locator(".csm2map-csm2map").first.bounding_box()
        _select(page, "csm2map-focus", "difference")
        _wait(lambda: (b := _boxes(page).get("csm2map-difference")) and
              b["frame"][2] > 700 and b["frame"][3] > 500, 30, "the maximised pane")
        time.sleep(1.0)
        b = _boxes(page)["csm2map-difference"]
        assert abs(b["mx"] - b["my"]) <= 0.01 * b["mx"], b
        _wait(lambda: _settled(app) and app.map_view.view[2] == round(b["frame"][2]), 30,
              "the view of the big frame")
        assert abs(app.map_view.view[3] - b["frame"][3]) <= 1
        assert page.locator(".csm2map-csm2map canvas").count() == 0
        assert "focus=difference" in page.evaluate("location.search")
        del grid_box
    finally:
        page.close()
    g = galileo.grid
    cx, cy = g.ulx + 600.5 * g.resolution, g.uly - 450.5 * g.resolution
    page, errors, _ = _open(browser, f"{url}?focus=mask&x={cx}&y={cy}&zoom=0.5", 1600, 1000)
    try:
        app = apps[-1]
        _wait(lambda: _settled(app) and app.map_view.result.viewport.stride == 1, 60,
              "the linked view")
        b = _wait(lambda: _boxes(page).get("csm2map-mask"), 10, "the mask pane")
        assert b["mx"] == pytest.approx(0.5 * g.resolution, rel=0.01)
        (x0, x1), (y0, y1) = app.map_view.view[:2]
        assert abs((x0 + x1) / 2 - cx) <= g.resolution and abs((y0 + y1) / 2 - cy) <= g.resolution
        assert not errors, errors
    finally:
        page.close()


def test_d3_the_swipe_is_dragged_in_the_pane_and_kept_in_the_link(served, browser):
    """The divider is dragged in the A/B pane (csm2map left of it, the reference right,
    no column of neither), the server follows, and the URL keeps the position (before:
    not in the link), which a new page opens at."""
    url, apps, _ = served
    page, errors, _ = _open(browser, url)
    try:
        app = apps[0]
        _wait(lambda: _settled(app), what="the first view")
        sw = _wait(lambda: page.evaluate(_SWIPE_JS), 10, "the swipe")
        assert sw["bad"] == 0 and abs(sw["f"] - 0.5) < 0.01
        f = _boxes(page)["csm2map-ab"]["frame"]
        x, y = f[0] + f[2] * sw["f"], f[1] + f[3] * 0.5
        page.mouse.move(x, y)
        page.mouse.down()
        page.mouse.move(x + 0.25 * f[2], y, steps=20)
        page.mouse.up()
        # Bokeh's drag of the line starts after its first move: the line ends a step
        # (1/80 of the pane here) short of the pointer.
        sw = _wait(lambda: (s := page.evaluate(_SWIPE_JS)) and s["f"] > 0.72 and s, 10,
                   "the line dragged on the page")
        assert sw["bad"] == 0 and abs(sw["f"] - 0.75) < 0.02
        _wait(lambda: abs(app.ab.position - sw["f"]) < 0.002, 10, "the position on the server")
        cut_x = sw["x"] + sw["cut"] / sw["w"] * sw["dw"]
        assert abs(cut_x - sw["loc"]) <= sw["dw"] / sw["w"]  # csm2map left of the line
        search = _wait(lambda: "swipe=0.7" in (s := page.evaluate("location.search")) and s,
                       10, "the position in the URL")
    finally:
        page.close()
    page, errors, _ = _open(browser, url + search)
    try:
        _wait(lambda: _settled(apps[-1]), what="the linked view")
        sw = _wait(lambda: page.evaluate(_SWIPE_JS), 10, "the swipe")
        assert abs(sw["f"] - apps[-1].ab.position) < 0.01 and apps[-1].ab.position > 0.7
        assert not errors, errors
    finally:
        page.close()


def test_d3_statistics_stop_computing_when_nothing_can_be_projected(data_dir, browser):
    """A cube csm2map cannot project (no SPICE) against the ISIS product: the page says
    why in the statistics' columns instead of "computing…" for ever."""
    from conftest import need

    from viewer.data import ViewerData

    cube = need(data_dir / "formats" / "FC21B0037339_15142232818F1C_3bands_truncated.cub")
    data = ViewerData.load(cube, data_dir / "galileo" / "5165r.map.cub")
    server = _Server(data)
    page, errors, _ = _open(browser, server.url)
    try:
        time.sleep(2)
        text = page.evaluate(_ALL_TEXT_JS, "csm2map-stats") or ""
        assert "computing" not in text and "no csm2map" in text, text
    finally:
        page.close()
        server.close()


# --------------------------------------------------------------------------- D5 D6


def test_d5_d6_like_for_like_by_default_and_the_warp_setting(served, browser):
    """The 8-bit ISIS cube is compared with csm2map's values stored as it stores them
    (77.444 % within 1 DN, said on the page; float32: 66.548 %), and ISIS's own warp
    from the page gives 99.91 % identical pixels."""
    url, apps, _ = served
    page, errors, _ = _open(browser, url)
    try:
        _wait(lambda: _stats_cell(page, "|d| ≤ 1 DN") not in ("", "–"), 60, "the statistics")
        assert _stats_cell(page, "|d| ≤ 1 DN") == "77.444 %"
        assert "stored as UnsignedByte" in (page.evaluate(_ALL_TEXT_JS, "csm2map-stats") or "")
        page.locator(".csm2map-compare-as button", has_text="float32").click()
        _wait(lambda: _stats_cell(page, "|d| ≤ 1 DN") == "66.548 %", 60, "float32's figure")
        page.locator(".csm2map-compare-as button", has_text="as UnsignedByte").click()
        page.locator(".csm2map-warp button", has_text="isis").click()
        _select(page, "csm2map-warp-tile", "128")
        _wait(lambda: _stats_cell(page, "identical (d = 0)").startswith("99.9"), 180,
              "ISIS's warp's statistics")
        assert _stats_cell(page, "|d| ≤ 1 DN") == "100.000 %"
        assert "warp=isis" in page.evaluate("location.search")
        assert "tile=128" in page.evaluate("location.search")
        assert not errors, errors
    finally:
        page.close()


# --------------------------------------------------------------------------- D7 exports


def test_d7_exports_are_the_view_as_shown(served, browser):
    """The PNG is the panes as on screen (before: 344 x 73 px of untitled thumbnails):
    each frame at its screen size, titles above; 2x doubles it. The GeoTIFFs of the
    view are tiled, the classes uint8."""
    import rasterio
    from PIL import Image

    url, apps, _ = served
    page, errors, _ = _open(browser, url, 1600, 1000, accept_downloads=True)
    try:
        app = apps[0]
        _wait(lambda: _settled(app), what="the first view")
        frame = _boxes(page)["csm2map-csm2map"]["frame"]
        with page.expect_download() as dl:
            page.locator(".csm2map-png button").click()
        png = Image.open(dl.value.path())
        assert png.width >= 3 * frame[2] and png.height >= 2 * frame[3], (png.size, frame)
        a = np.asarray(png.convert("L"))
        assert (a[20:38] < 128).any()  # the first row of titles
        page.locator(".bk-btn", has_text="2x").first.click()
        _wait(lambda: app.downloads.scale == "2x", 10, "2x")
        with page.expect_download() as dl:
            page.locator(".csm2map-png button").click()
        assert Image.open(dl.value.path()).width == 2 * png.width
        for css, count, dtype in (("csm2map-geotiff", 1, "float32"),
                                  ("csm2map-classes", 2, "uint8")):
            with page.expect_download() as dl:
                page.locator(f".{css} button").click()
            with rasterio.open(dl.value.path()) as ds:
                assert ds.count == count and set(ds.dtypes) == {dtype}
                assert ds.profile["tiled"] and ds.profile["blockxsize"] == 256
                vp = app.map_view.result.viewport
                rows, cols = vp.block_index
                assert (ds.height, ds.width) == (rows.stop - rows.start, cols.stop - cols.start)
        assert not errors, errors
    finally:
        page.close()


# --------------------------------------------------------------------------- D8 memory


def _rss() -> int:
    import psutil

    gc.collect()
    return psutil.Process(os.getpid()).memory_info().rss


def test_d8_memory_is_given_back_when_pages_close(galileo, browser):
    """Pages of other settings opened and closed one after the other: once their
    sessions end, the process holds at most one more product than at the start (before:
    RSS 266 MB at start, 730-867 MB after every tab was closed)."""
    from viewer.serve import SESSION_LIFETIME_MS

    server = _Server(galileo, keep=False, check_unused_sessions_milliseconds=500,
                     unused_session_lifetime_milliseconds=SESSION_LIFETIME_MS)
    store = galileo.store
    try:
        settings = ("interp=nearest", "interp=bilinear", "step=8", "step=4", "step=32",
                    "interp=nearest&step=8")
        page, _, _ = _open(browser, server.url)  # imports and first-session costs
        _wait(lambda: _settled(server.apps[-1]()), what="the first view")
        page.close()
        _wait(lambda: all(j.leases == 0 for j in store.jobs), 60, "the first session to end")
        start = _rss()
        for query in settings:
            page, errors, _ = _open(browser, f"{server.url}?{query}")
            ref = server.apps[-1]

            def ready(ref=ref) -> bool:
                app = ref()
                return app is not None and _settled(app) and \
                    app.map_view.product is not None and app.stats.whole is not None

            _wait(ready, 120, f"the product of {query}")
            page.close()
        _wait(lambda: all(j.leases == 0 for j in store.jobs) and
              not [a for a in server.apps if a() is not None], 60, "every session to end")
        assert len(store.jobs) <= 1
        grown = _rss() - start
        assert grown <= store.product_bytes, (grown / 1e6, store.product_bytes / 1e6)
    finally:
        server.close()


# --------------------------------------------------------------------------- D9 smaller


def test_d9_the_page_says_it_compiles_on_a_first_run(data_dir, browser, monkeypatch):
    """While the inputs load (a first run compiles csm2map's kernels, a minute or so)
    the page is already there and says so (before: 60 s of nothing), then becomes the
    viewer by itself."""
    import threading

    import viewer.compiling as compiling
    import viewer.serve as serve
    from viewer.serve import free_port, serve_viewer

    gate = threading.Event()
    real = serve.load_data

    def slow_load(*args, **kwargs):
        gate.wait(60)
        return real(*args, **kwargs)

    monkeypatch.setattr(serve, "load_data", slow_load)
    monkeypatch.setattr(compiling, "active", lambda: not gate.is_set())
    port = free_port()
    serve_viewer(None, port=port, open_browser=False, threaded=True, warm=False)
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    try:
        page.goto(f"http://127.0.0.1:{port}/")

        def text(css: str) -> str:
            try:
                return page.evaluate(_ALL_TEXT_JS, css) or ""
            except sync_api.Error:  # the page reloads itself meanwhile
                return ""

        _wait(lambda: compiling.NOTICE in text("csm2map-loading"), 60,
              "the compile notice on the page")
        gate.set()
        _wait(lambda: "view #" in text("csm2map-status"), 120, "the viewer after loading")
    finally:
        page.close()


def test_d9_labels_toggle_checkboxes_hotspots_print_as_stored_and_the_cursor_frames_the_pixel(
        served, browser):
    """A click on a checkbox's label toggles it; the hotspot table prints DNs as the
    panes do (no 16-digit floats, "Null" for a missing side, the saturated pixels that
    matter first); at 1:1 the cursor frames the hotspot's pixel instead of covering it."""
    from PIL import Image

    url, apps, _ = served
    page, errors, _ = _open(browser, url)
    try:
        app = apps[0]
        _wait(lambda: _settled(app) and app.hotspots.shown, what="the hotspots")
        page.locator(".csm2map-dense").get_by_text("Dense").click()
        _wait(lambda: app.settings.dense, 10, "dense from a click on its label")
        page.locator(".csm2map-dense").get_by_text("Dense").click()
        _wait(lambda: not app.settings.dense and _settled(app), 30, "dense off again")
        _shown_tab(page, "Hotspots")

        def first_row() -> list[str]:
            return page.locator(".slick-row").first.locator(".slick-cell").all_inner_texts()

        cells = _wait(first_row, 20, "the hotspot rows")
        assert cells[:7] == ["worst |d|", "874", "855", "71", "255 (Hrs)", "-184.000",
                             "DN differs"], cells
        assert all(len(c) < 12 for c in cells), cells
        page.locator(".csm2map-lower select").first.select_option("ISIS only")
        row = _wait(lambda: (r := first_row()) and r[0] == "ISIS only" and r, 20,
                    "the ISIS-only rows")
        assert row[3] == "Null" and row[5] == "–", row
        page.locator(".csm2map-lower select").first.select_option("saturated")
        _wait(lambda: app.hotspots.kind == "saturated", 10, "the filter")
        first = app.hotspots.shown[0]
        assert abs(first.difference) > 1.0  # the one that matters first, not a 0-DN one
        _wait(lambda: f"{first.difference:+.3f}" in first_row(), 10, "its row")
        page.locator(".csm2map-lower select").first.select_option("all")
        _wait(lambda: first_row()[:3] == cells[:3], 20, "all the hotspots again")
        page.locator(".slick-cell").nth(1).click()
        _wait(lambda: _settled(app) and app.map_view.result.viewport.stride == 1, 60, "1:1")
        time.sleep(1.0)
        fb = _boxes(page)["csm2map-csm2map"]["frame"]
        shot = np.asarray(Image.open(io.BytesIO(
            page.screenshot(clip={"x": fb[0] + fb[2] / 2 - 2, "y": fb[1] + fb[3] / 2 - 2,
                                  "width": 4, "height": 4}))).convert("RGB"))
        centre = shot[1:3, 1:3].reshape(-1, 3)
        assert all(abs(int(c[0]) - int(c[1])) < 8 and abs(int(c[1]) - int(c[2])) < 8
                   for c in centre), centre  # grey image, not the red marker
        assert not errors, errors
    finally:
        page.close()
