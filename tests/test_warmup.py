"""``isistools warmup`` compiles and caches every kernel; a first run says it compiles.

Each subprocess gets its own empty ``NUMBA_CACHE_DIR``, as a fresh install would.
"""

from __future__ import annotations

import ast
import os
import pty
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from csm2map_core.cli.progress import COMPILING
from csm2map_core.jit import jit_disabled
from csm2map_core.warmup import KERNEL_MODULES

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "csm2map_core"
DEMO = REPO / "assets" / "demo_frame.cub"
needs_jit = pytest.mark.skipif(jit_disabled(), reason="nothing compiles without numba's JIT")


def _decorated_modules() -> set[str]:
    """Modules whose functions carry a recorded numba decorator (ngjit, ngjit_kernel)."""
    found = set()
    for path in PACKAGE.rglob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef) and any(
                    getattr(d, "id", None) in ("ngjit", "ngjit_kernel")
                    for d in node.decorator_list):
                parts = path.relative_to(REPO).with_suffix("").parts
                found.add(".".join(parts))
    return found


def test_kernel_modules_are_every_module_with_kernels():
    assert set(KERNEL_MODULES) == _decorated_modules()


#: Child-process code that lists, in ``compiled``, the functions numba compiles.
_COUNT_COMPILES = textwrap.dedent("""
    from numba.core import event
    compiled = []
    class Count(event.Listener):
        def on_start(self, ev):
            compiled.append(ev.data["dispatcher"].py_func.__qualname__)
        def on_end(self, ev):
            pass
    event.register("numba:compile", Count())
""")


def _env(cache: Path) -> dict[str, str]:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(REPO))
    env.pop("NUMBA_DISABLE_JIT", None)
    return env


def _run(args: list[str], cache: Path, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], env=_env(cache), cwd=REPO, text=True,
                          capture_output=True, timeout=900, **kw)


@needs_jit
def test_warmup_caches_every_kernel_and_jobs_then_compile_nothing(tmp_path):
    cache = tmp_path / "numba"
    first = _run(["-m", "csm2map_core", "warmup"], cache)
    assert first.returncode == 0, first.stderr[-2000:]
    assert COMPILING not in first.stderr  # not a terminal: nothing said
    check = _COUNT_COMPILES + textwrap.dedent(f"""
        import json, os
        from csm2map_core.jit import cache_index, kernel_name
        from csm2map_core.warmup import all_kernels, cold_kernels
        found = all_kernels()
        index = {{kernel_name(k): cache_index(k) for k in found}}
        from csm2map_core.cli import main
        assert main(["demo", "--output-dir", {str(tmp_path / "demo")!r}, "-q"]) == 0
        assert main(["csm2map", {str(DEMO)!r}, {str(tmp_path / "isis.tif")!r}, "-q",
                     "--warp", "isis", "-i", "nearest"]) == 0
        # the coarse grid and the points kernel with each method: one specialisation each
        for method in ("nearest", "bilinear"):
            assert main(["csm2map", {str(DEMO)!r}, {str(tmp_path / "m.tif")!r}, "-q",
                         "-i", method, "--shape-model", "ellipsoid"]) == 0
        # one of ISIS's distortion models (the warm-up ran another one)
        from csm2map_core.camera import sensor_from_isd
        from csm2map_core.isd import isd_from_cube
        isd = isd_from_cube({str(DEMO)!r})
        isd["optical_distortion"] = {{"themisir": {{"k": 0.9982, "alpha1": 0.0,
                                                   "alpha2": 0.0}}}}
        sensor = sensor_from_isd(isd)
        sensor.ground_to_image(sensor.image_to_ground([10.0, 20.0], [30.0, 40.0]))
        print(json.dumps({{"index": index, "cold": cold_kernels(), "compiled": compiled}}))
    """)
    second = _run(["-c", check], cache)
    assert second.returncode == 0, second.stderr[-2000:]
    import json

    out = json.loads(second.stdout.strip().splitlines()[-1])
    assert len(out["index"]) >= 30
    on_disk = {p.name for p in cache.rglob("*.nbi")}
    for name, path in out["index"].items():
        assert path and Path(path).is_relative_to(cache) and Path(path).name in on_disk, name
    assert out["cold"] == []
    assert out["compiled"] == []  # the demo, an ISIS-warp job, ISIS distortion: all loaded
    summary = first.stderr.strip().splitlines()[-1]
    assert summary.startswith(f"{len(out['index'])} of {len(out['index'])} kernels compiled")


def _on_a_terminal(args: list[str], cache: Path) -> tuple[str, str]:
    """Run with stderr on a pseudo-terminal; (stdout, what the terminal showed)."""
    leader, follower = pty.openpty()
    try:
        proc = subprocess.Popen([sys.executable, *args], env=_env(cache), cwd=REPO,
                                stdout=subprocess.PIPE, stderr=follower, text=True)
        os.close(follower)
        shown = b""
        while True:
            try:
                chunk = os.read(leader, 65536)
            except OSError:  # the child closed the terminal
                break
            if not chunk:
                break
            shown += chunk
        stdout, _ = proc.communicate(timeout=900)
        assert proc.returncode == 0, shown.decode(errors="replace")[-2000:]
    finally:
        os.close(leader)
    return stdout, shown.decode(errors="replace")


@needs_jit
def test_first_run_says_once_on_a_terminal_that_it_compiles(tmp_path):
    cache = tmp_path / "numba"
    job = ["-m", "csm2map_core", "csm2map", str(DEMO), str(tmp_path / "out.tif"), "-r", "60"]
    stdout, shown = _on_a_terminal(job, cache)
    assert shown.count(COMPILING) == 1
    assert COMPILING not in stdout
    stdout, shown = _on_a_terminal(job, cache)  # warm: nothing compiles, nothing said
    assert COMPILING not in shown and "valid pixels" in shown
    cold = _run(job, tmp_path / "other")  # not a terminal: nothing said, though it compiles
    assert cold.returncode == 0 and COMPILING not in cold.stderr + cold.stdout


def test_numba_is_loaded_without_scipy_and_scipy_still_works(tmp_path):
    # jit.py skips numba's BLAS probe (0.2 s of a CTX job); the process must keep a
    # working scipy.linalg, and numba code that does linear algebra must still compile
    code = textwrap.dedent("""
        import sys
        import numpy as np
        import csm2map_core.jit
        assert "scipy.linalg" not in sys.modules, "numba's BLAS probe imported scipy"
        assert "scipy.linalg.cython_blas" not in sys.modules
        import numba
        import scipy.linalg

        @numba.njit
        def inverse(a):
            return np.linalg.inv(a)

        a = np.array([[2.0, 1.0], [1.0, 3.0]])
        assert np.allclose(inverse(a), scipy.linalg.inv(a))
        print("ok")
    """)
    proc = _run(["-c", code], tmp_path / "cache")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "ok"


@needs_jit
def test_an_edit_in_a_module_a_kernel_depends_on_recompiles_it(tmp_path):
    # numba stamps a cache with the kernel's own file; the pixel decoder compiles in
    # cube/special.py's class codes, so editing that file must recompile it
    import shutil

    package = tmp_path / "src" / "csm2map_core"
    shutil.copytree(PACKAGE, package, ignore=shutil.ignore_patterns("__pycache__"))
    code = _COUNT_COMPILES + textwrap.dedent("""
        import numpy as np
        from csm2map_core.cube.pixels import decode_window
        tiles = np.arange(16, dtype=np.uint8).reshape(1, 1, 4, 4)
        decode_window(tiles, (0, 3), (1, 4), "UnsignedByte")
        print("_decode_tiles" in compiled)
    """)

    def compiles() -> bool:
        env = dict(_env(tmp_path / "numba"), PYTHONPATH=str(package.parent))
        proc = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path,
                              text=True, capture_output=True, timeout=600)
        assert proc.returncode == 0, proc.stderr[-2000:]
        return proc.stdout.strip() == "True"

    assert compiles()
    assert not compiles()  # cached
    special = package / "cube" / "special.py"
    special.write_text(special.read_text() + "\n# an edit\n")
    assert compiles()
    assert not compiles()
