"""The same viewer app under ``panel serve`` and in a Jupyter notebook (a real kernel)."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_panel_serve_runs_the_demo_app(tmp_path):
    port = _free_port()
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "panel", "serve", str(REPO / "viewer" / "panel_app.py"),
         "--port", str(port), "--address", "127.0.0.1",
         f"--allow-websocket-origin=127.0.0.1:{port}"],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        html, deadline = None, time.time() + 120
        while time.time() < deadline and html is None:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/panel_app",
                                            timeout=60) as r:
                    assert r.status == 200
                    html = r.read().decode()
            except OSError:
                if proc.poll() is not None:
                    pytest.fail(f"panel serve exited: {proc.stdout.read()[-2000:]}")
                time.sleep(1)
        assert html is not None, "panel serve never answered"
        # The session document was built: its title and the Bokeh runtime are in the page.
        assert "csm2map viewer" in html and "bokeh" in html.lower()
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_the_app_renders_in_a_notebook_kernel(tmp_path):
    import nbclient
    import nbformat
    nb = nbformat.v4.new_notebook()
    nb.cells = [
        nbformat.v4.new_code_cell(
            f"import sys; sys.path.insert(0, {str(REPO)!r})\n"
            "import panel as pn\npn.extension()\n"
            "from viewer.panel_app import build_app\napp = build_app()\napp"),
        nbformat.v4.new_code_cell(
            "print(type(app).__name__, app.map_view.result.viewport.samples)"),
    ]
    client = nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    outputs = nb.cells[0].outputs
    mimes = {k for o in outputs for k in o.get("data", {})}
    # Panel renders the app as a Bokeh/HoloViews notebook output, not as a text repr.
    assert any("bokeh" in m or "holoviews" in m for m in mimes), mimes
    text = "".join(o.get("text", "") for o in nb.cells[1].outputs)
    assert text.split()[0] == "Csm2MapViewer" and int(text.split()[1]) > 100
    assert not [o for c in nb.cells for o in c.outputs if o.get("output_type") == "error"]
    json.dumps(nb)  # the executed notebook is plain JSON
