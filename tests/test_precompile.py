"""A cold job compiles its resampler in a child process (job/precompile.py) and loads it.

The subprocess test gets its own empty ``NUMBA_CACHE_DIR``, as a fresh install would.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from test_warmup import _COUNT_COMPILES, _env

from csm2map_core import jit
from csm2map_core.job import precompile
from csm2map_core.job.params import Cam2MapParameters

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "assets" / "demo_frame.cub"
needs_jit = pytest.mark.skipif(jit.jit_disabled(), reason="nothing compiles without numba's JIT")


class _FakeChild:
    def __init__(self, argv, **kw):
        self.argv, self.env, self.waited, self.pid = argv, kw["env"], 0, 1
        _FakeChild.made.append(self)

    def poll(self):
        return None if self.waited == 0 else 0

    def wait(self, timeout=None):
        self.waited += 1
        return 0


@pytest.fixture
def fake_children(monkeypatch):
    _FakeChild.made = []
    monkeypatch.setattr(precompile.subprocess, "Popen", _FakeChild)
    monkeypatch.setattr(precompile, "jit_disabled", lambda: False)
    monkeypatch.setattr(precompile, "_running", None)
    yield _FakeChild.made
    jit._elsewhere.clear()


def _params(**kw) -> Cam2MapParameters:
    return Cam2MapParameters.from_options(DEMO, to="out.tif", **kw)


def test_a_warm_cache_starts_no_child(fake_children, monkeypatch):
    monkeypatch.setattr(precompile, "uncompiled_kernels", lambda kernels: [])
    precompile.start(_params())
    assert fake_children == []
    assert jit._elsewhere == []


def test_a_cold_cache_starts_one_child_and_the_resampler_waits_for_it(fake_children,
                                                                       monkeypatch):
    asked = []
    monkeypatch.setattr(precompile, "uncompiled_kernels",
                        lambda kernels: asked.extend(jit.kernel_name(k) for k in kernels)
                        or ["some"])
    precompile.start(_params(interp="bilinear", warp="isis"))
    assert asked == ["csm2map_core.cube.pixels._decode_tiles",
                     "csm2map_core.resample._points_kernel"]  # ISIS's warp: no coarse grid
    (child,) = fake_children
    assert child.argv[-5:] == [str(DEMO.resolve()), "bilinear", "0", "1", "0"]
    assert child.env["PYTHONPATH"].split(os.pathsep)[0] == str(REPO)
    assert child.waited == 0
    precompile.start(_params())  # while it runs, no second child
    assert len(fake_children) == 1
    jit.await_compiled_elsewhere()
    jit.await_compiled_elsewhere()  # once only
    assert child.waited == 1 and jit._elsewhere == []


def test_the_child_runs_the_kernels_it_is_asked_for(tmp_path):
    # in this process (their machine code is then cached here too): no error, any method
    for method in ("cubicconvolution", "nearestneighbor"):
        precompile.main([str(DEMO), method, "1", "1", "1"])


@needs_jit
def test_a_cold_job_loads_the_resampler_the_child_compiled(tmp_path):
    cache = tmp_path / "numba"
    code = _COUNT_COMPILES + textwrap.dedent(f"""
        import json
        from csm2map_core.cli import main
        assert main(["csm2map", {str(DEMO)!r}, {str(tmp_path / "out.tif")!r}, "-q",
                     "-r", "60"]) == 0
        print(json.dumps(compiled))
    """)
    run = subprocess.run([sys.executable, "-c", code], env=_env(cache), cwd=REPO, text=True,
                         capture_output=True, timeout=900)
    assert run.returncode == 0, run.stderr[-2000:]
    compiled = json.loads(run.stdout.strip().splitlines()[-1])
    assert "_rays_kernel" in compiled  # the cold camera compiled here ...
    assert not {"_coarse_kernel", "_sample_point"} & set(compiled)  # ... the resampler not
    assert list(cache.rglob("resample._coarse_kernel-*.nbi"))
