"""Serve the viewer: what ``isistools csm2map-view`` calls.

The server listens on 127.0.0.1 unless an ``address`` opens it (the command line warns
then), and accepts the page's websocket only from the origins named. It answers at once:
while the inputs load (the first run also compiles csm2map's kernels, a minute or so)
the page says so and reloads itself when the viewer is ready. A session's URL holds the
view and every setting, so that a link reproduces it; a value in a link that a setting
refuses is left out and the page says which.
"""

from __future__ import annotations

import logging
import os
import socket
import threading
import time
from pathlib import Path
from typing import Any

import panel as pn

from . import compiling
from .data import ViewerData
from .paths import AllowedFiles
from .store import give_back_memory

__all__ = ["serve_viewer", "load_data", "make_app", "free_port", "warm_up", "URL_KEYS",
           "SESSION_LIFETIME_MS"]

log = logging.getLogger(__name__)

#: A closed page's session (and what it holds) is freed this long after it closes.
SESSION_LIFETIME_MS = 4000
_CHECK_SESSIONS_MS = 1000

#: The view state a link carries, part by part: parameter -> URL query key. (Computed
#: stretch limits and scales are left out, since in a link they would become manual
#: ones; typed ones travel in "grey", "raw" and "dspan".)
URL_KEYS: dict[str, dict[str, str]] = {
    "settings": {"interp": "interp", "step": "step", "dense": "dense", "warp": "warp",
                 "warp_tile": "tile", "clip_to_footprint": "clip", "shape_model": "shape"},
    "comparison": {"tolerance": "tol", "compare_as": "compare"},
    "map_view": {"view_x": "x", "view_y": "y", "view_scale": "zoom", "focus": "focus",
                 "image_reduction": "reduce"},
    "stretch": {"mode": "stretch", "scope": "stretch_from", "typed": "grey"},
    "raw.stretch": {"mode": "raw_stretch", "typed": "raw"},
    "diff_scale": {"mode": "dscale", "typed": "dspan"},
    "ab": {"mode": "ab", "position": "swipe", "blink_ms": "blink"},
    "overlays": {"palette": "palette", "show_lattice": "lattice"},
}


def free_port() -> int:
    """A TCP port that is free on this machine's loopback now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def load_data(cube: Any = None, isis: str | Path | None = None, *,
              dems: AllowedFiles | None = None, **csm2map_params: Any) -> ViewerData:
    """The viewer's inputs: a cube path or Cam2MapParameters (and an ISIS product), or
    the demo when ``cube`` is None. Bad input becomes messages, never an exception."""
    if cube is None:
        from .demo import demo_data

        return demo_data()
    return ViewerData.load(cube, isis, dems=dems, **csm2map_params)


def _part(app: Any, path: str) -> Any:
    obj = app
    for name in path.split("."):
        obj = getattr(obj, name, None)
    return obj


def _fix_ipv6_host() -> None:
    """Panel reads the request's Host as NAME:PORT; an IPv6 literal ([::1]:5006) broke
    it (HTTP 500). The browser's own location replaces the server's copy at once, so a
    parseable stand-in is enough."""
    ctx = pn.state.curdoc.session_context if pn.state.curdoc is not None else None
    request = getattr(getattr(ctx, "request", None), "_request", None)
    host = getattr(request, "host", "") or ""
    if host.startswith("["):
        literal, _, port = host[1:].partition("]")
        name = "localhost" if literal == "::1" else literal.replace(":", "-")
        request.host = f"{name}{port}"


def _local_stylesheets(doc) -> None:
    """Panel learns where its stylesheets are served only when the page's HTML is
    written, after the session's objects are made; panes updated before (the first
    view's status, statistics) kept its CDN's address, which an offline browser cannot
    reach. Say it now (what Panel then sets)."""
    from panel.io.resources import LOCAL_DIST

    rel = pn.state.rel_path
    doc._template_variables.setdefault("dist_url", f"{rel}/{LOCAL_DIST}" if rel else LOCAL_DIST)


def make_app(data: ViewerData):
    """One session's viewer; its work stops and its product is given back when the
    session ends, and in a served session the URL holds the view and the settings."""
    from .app import Csm2MapViewer

    doc = pn.state.curdoc
    served = doc is not None and doc.session_context is not None
    dark = False
    if served:
        _fix_ipv6_host()
        _local_stylesheets(doc)
        theme = (pn.state.session_args.get("theme") or [b""])[0]
        dark = theme in (b"dark", "dark")
    app = Csm2MapViewer(data, dark=dark)
    if served:
        def ended(_ctx) -> None:
            from tornado.ioloop import IOLoop

            app.close()
            # once the session's own objects are gone too
            IOLoop.current().call_later(1.0, give_back_memory)

        pn.state.on_session_destroyed(ended)
        if pn.state.location is not None:
            for path, keys in URL_KEYS.items():
                part = _part(app, path)
                if part is not None:
                    pn.state.location.sync(part, keys, on_error=_bad_link(app, part, keys))
    return app


def _bad_link(app: Any, part: Any, keys: dict[str, str]):
    """What the page says of link values a part refuses: each value is tried alone, so
    that one bad value does not drop the others."""
    def bad(values: dict[str, Any]) -> None:
        refused = []
        for name, value in values.items():
            try:
                part.param.update(**{name: value})
            except ValueError:  # param's own check of the value (or a part's)
                why = "not a DEM this viewer was started with (--dem, --dem-dir)" \
                    if name == "shape_model" else "not a valid value"
                refused.append(f"{keys.get(name, name)}={value} ({why})")
        if refused:
            app.link_error = "Ignored in the link: " + "; ".join(refused) + "."
            # and the URL says what is in force instead
            pn.state.location.update_query(**{keys.get(name, name): str(getattr(part, name))
                                             for name in values})

    return bad


def warm_up(data: ViewerData) -> float:
    """Build one viewer (its first view, statistics and page objects) once, so that the
    first browser session does not pay for imports and JIT compilation; returns the
    seconds it took. (No page is made: outside a served session Panel points the page's
    stylesheets at its CDN, and a session could inherit them.) It runs on the loader's
    thread while the server answers: Panel's current document there falls back to
    Bokeh's global one, which is a session's while that session is being made (the
    loading page's: the viewer built on it failed when that session ended), so the
    viewer is built under a document of its own, of no session."""
    from bokeh.document import Document
    from panel.io.state import set_curdoc

    t0 = time.perf_counter()
    with set_curdoc(Document()):
        app = make_app(data)
        app.__panel__()
        app.close()
    return time.perf_counter() - t0


class _Loader:
    """The inputs, loaded (and warmed up) on a thread while the server already answers."""

    def __init__(self, load, warm: bool) -> None:
        self.data: ViewerData | None = None
        self.stage = "loading the inputs"
        self.failed: str | None = None
        self._warm = warm
        self.thread = threading.Thread(target=self._run, args=(load,), daemon=True,
                                       name="csm2map-load")

    def _run(self, load) -> None:
        try:
            data = load()
            for message in data.messages:
                log.warning("%s", message)
            if self._warm:
                self.stage = "preparing the first view"
                log.info("viewer warmed up in %.1f s", warm_up(data))
            self.data = data
        except Exception as exc:  # said on the loading page and the console
            log.exception("the viewer's inputs failed to load")
            self.failed = f"{type(exc).__name__}: {exc}"

    def page(self):
        """The viewer when ready, else a page that says what runs and reloads itself."""
        _fix_ipv6_host()
        if self.data is not None:
            return make_app(self.data)
        return _loading_page(self)


def _loading_page(loader: _Loader):
    from bokeh.models import ColumnDataSource, CustomJS, Div

    text = pn.pane.HTML("", css_classes=["csm2map-loading"], styles={"font-size": "14px"},
                        margin=20)
    ready = ColumnDataSource({"ready": [0]})
    ready.js_on_change("data", CustomJS(code="window.location.reload();"))
    anchor = Div(text="", tags=[ready])

    def tick() -> None:
        if loader.failed:
            text.object = f"<b>csm2map viewer</b>: the inputs failed to load: {loader.failed}"
            return
        if loader.data is not None:
            callback.stop()
            ready.data = {"ready": [1]}
            return
        notice = f" — {compiling.NOTICE} (isistools warmup does it ahead)" \
            if compiling.active() else ""
        text.object = f"<b>csm2map viewer</b>: {loader.stage}…{notice}"

    callback = pn.state.add_periodic_callback(tick, period=500)
    tick()
    return pn.Column(text, pn.pane.Bokeh(anchor), sizing_mode="stretch_width")


def serve_viewer(cube: Any = None, isis: str | Path | None = None, port: int = 0,
                 open_browser: bool = True, *, threaded: bool = False, warm: bool = True,
                 address: str | None = "127.0.0.1", origins: list[str] | tuple[str, ...] = (),
                 dems: AllowedFiles | None = None, **csm2map_params: Any):
    """Serve the viewer of ``cube`` (a path or the Cam2MapParameters of a csm2map call;
    None: the demo) against the ISIS product ``isis`` on ``port`` (0: a free one), on
    ``address`` (default: this machine only), accepting the page from ``origins`` as
    well as localhost; ``dems`` the DEMs the page may offer.

    Blocks until stopped unless ``threaded`` (then returns the server thread; stop it
    with ``pn.state.kill_all_servers()``). ``csm2map_params`` go to ``Projector.from_cube``
    when ``cube`` is a path.
    """
    compiling.install()
    port = port or free_port()
    address = address or "127.0.0.1"
    allowed = [f"localhost:{port}", f"127.0.0.1:{port}", *origins]
    if address not in ("127.0.0.1", "localhost"):
        literal = f"[{address}]" if ":" in address else address
        allowed += [f"{literal}:{port}", f"[::1]:{port}"]
        if address in ("0.0.0.0", "::"):
            allowed.append(f"{socket.gethostname()}:{port}")
    literal = [o for o in allowed if o.startswith("[")]
    if literal:
        # Bokeh's origin list takes no IPv6 literal ([::1]:5006); its BOKEH_ALLOW_WS_ORIGIN
        # setting, read at each connection, does.
        os.environ["BOKEH_ALLOW_WS_ORIGIN"] = ",".join(allowed)
        allowed = [o for o in allowed if o not in literal]
    loader = _Loader(lambda: load_data(cube, isis, dems=dems, **csm2map_params), warm)
    loader.thread.start()
    name = getattr(cube, "input", cube)
    title = f"csm2map viewer: {Path(name).name}" if name is not None else "csm2map viewer: demo"
    host = f"[{address}]" if ":" in address else address
    log.info("csm2map viewer at http://%s:%d/", "localhost" if address == "127.0.0.1" else host,
             port)
    return pn.serve({"/": loader.page}, port=port, address=address, show=open_browser,
                    title=title, websocket_origin=allowed, threaded=threaded, start=True,
                    check_unused_sessions_milliseconds=_CHECK_SESSIONS_MS,
                    unused_session_lifetime_milliseconds=SESSION_LIFETIME_MS)
