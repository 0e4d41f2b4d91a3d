"""Serve the viewer: what ``isistools csm2map-view`` calls."""

from __future__ import annotations

import logging
import socket
import time
from pathlib import Path
from typing import Any

import panel as pn

from .data import ViewerData

__all__ = ["serve_viewer", "load_data", "make_app", "free_port", "warm_up"]

log = logging.getLogger(__name__)


def free_port() -> int:
    """A TCP port that is free on this machine now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("", 0))
        return int(s.getsockname()[1])


def load_data(cube: Any = None, isis: str | Path | None = None,
              **csm2map_params: Any) -> ViewerData:
    """The viewer's inputs: a cube path or Cam2MapParameters (and an ISIS product), or
    the demo when ``cube`` is None. Bad input becomes messages, never an exception."""
    if cube is None:
        from .demo import demo_data

        return demo_data()
    return ViewerData.load(cube, isis, **csm2map_params)


#: The view state a link carries: app parameter -> URL query key.
#: (Computed stretch limits and scales are left out, since in a link they would become
#: manual ones; typed ones travel in ``limits``.)
URL_KEYS = {"view_x": "x", "view_y": "y", "view_scale": "zoom", "interp": "interp",
            "step": "step", "dense": "dense", "clip_to_footprint": "clip",
            "shape_model": "shape", "tolerance": "tol", "image_reduction": "reduce",
            "stretch_mode": "stretch", "stretch_scope": "stretch_from",
            "diff_scale": "dscale", "raw_stretch_mode": "raw_stretch", "limits": "limits",
            "ab_mode": "ab", "focus": "focus"}


def make_app(data: ViewerData):
    """One session's viewer; its worker threads stop when the session ends, and in a
    served session the URL holds the view (centre, zoom, settings), so that a link
    reproduces it."""
    from .app import Csm2MapViewer

    app = Csm2MapViewer(data)
    doc = pn.state.curdoc
    if doc is not None and doc.session_context is not None:
        pn.state.on_session_destroyed(lambda _ctx: app.close())
        if pn.state.location is not None:
            def bad_link(values: dict[str, Any]) -> None:
                # One bad value must not drop the others: apply them one by one.
                bad = []
                for name, value in values.items():
                    try:
                        app.param.update(**{name: value})
                    except ValueError:  # param's own check of the value
                        bad.append(f"{URL_KEYS.get(name, name)}={value}")
                app.error = f"Ignored in the link: {', '.join(bad)} (not a valid value)."

            pn.state.location.sync(app, URL_KEYS, on_error=bad_link)
    return app


def warm_up(data: ViewerData) -> float:
    """Build one viewer and its Bokeh models once, so that the first browser session
    does not pay for imports and JIT compilation; returns the seconds it took."""
    t0 = time.perf_counter()
    app = make_app(data)
    app.__panel__().get_root()
    app.close()
    return time.perf_counter() - t0


def serve_viewer(cube: Any = None, isis: str | Path | None = None, port: int = 0,
                 open_browser: bool = True, *, threaded: bool = False, warm: bool = True,
                 address: str | None = None, **csm2map_params: Any):
    """Serve the viewer of ``cube`` (a path or the Cam2MapParameters of a csm2map call;
    None: the demo) against the ISIS product ``isis`` on ``port`` (0: a free one).

    Blocks until stopped unless ``threaded`` (then returns the server thread; stop it
    with ``pn.state.kill_all_servers()``). ``csm2map_params`` go to
    ``Projector.from_cube`` when ``cube`` is a path.
    """
    data = load_data(cube, isis, **csm2map_params)
    for message in data.messages:
        log.warning("%s", message)
    if warm:
        log.info("viewer warmed up in %.1f s", warm_up(data))
    port = port or free_port()
    origins = [f"localhost:{port}", f"127.0.0.1:{port}", f"{socket.gethostname()}:{port}"]
    if address:
        origins.append(f"{address}:{port}")
    log.info("csm2map viewer at http://localhost:%d/", port)
    return pn.serve({"/": lambda: make_app(data)}, port=port, address=address,
                    show=open_browser, title=data.title, websocket_origin=origins,
                    threaded=threaded, start=True)
