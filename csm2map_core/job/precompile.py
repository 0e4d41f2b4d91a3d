"""A cold job's resampler compiled on the second core, while the job sets up.

On an empty numba cache a job compiles its camera kernels (on the main thread, while the
grid is built) and then its resampler and pixel decoder (on the block threads), one
after the other: numba compiles under one process-wide lock, so a second thread cannot
help. A second *process* can: :func:`start` launches a child that compiles the
resampler's and the decoder's specialisations this job will run, on tiny inputs of the
same types, and leaves them in numba's on-disk cache, while this process imports, reads
the ISD and compiles the cameras. Before the resampler first runs, this process waits
for the child (:func:`csm2map_core.jit.await_compiled_elsewhere`) and then loads the
child's machine code from the cache. With a warm cache (the usual case) nothing starts.

Measured on the cold Galileo 5165r job (2 cores): the resampler's 3.3 s of compiling
leave the job's critical path.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from ..jit import compiled_elsewhere, jit_disabled, uncompiled_kernels
from .params import Cam2MapParameters

__all__ = ["start", "main", "run_resampler"]

log = logging.getLogger(__name__)

#: How long the job waits for the child before compiling for itself (seconds).
_PATIENCE_S = 120.0
#: The child this process started last
_running: subprocess.Popen | None = None


def _needs(params: Cam2MapParameters) -> tuple[bool, bool]:
    """(coarse grid, points): which of the resampler's kernels the job runs."""
    coarse = params.warp != "isis" and not params.dense
    # a DEM samples its radii with the points kernel too
    points = not coarse or params.shape_model.lower() not in ("auto", "ellipsoid")
    return coarse, points


def start(params: Cam2MapParameters) -> None:
    """Start compiling the job's resampler in a child process, if the cache lacks it."""
    if jit_disabled():
        return
    from .. import resample
    from ..cube import pixels

    global _running
    if _running is not None and _running.poll() is None:
        return  # one child at a time (a batch's jobs start side by side)
    coarse, points = _needs(params)
    wanted = [pixels._decode_tiles, *([resample._coarse_kernel] if coarse else []),
              *([resample._points_kernel] if points else [])]
    if not uncompiled_kernels(wanted):
        return
    root = str(Path(__file__).resolve().parents[2])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [root, *filter(None, [os.environ.get("PYTHONPATH")])]))
    dem = params.shape_model.lower() not in ("auto", "ellipsoid")
    argv = [sys.executable, "-c", "import sys; from csm2map_core.job.precompile import main; "
            "main(sys.argv[1:])", str(params.input), params.interp, str(int(coarse)),
            str(int(points)), str(int(dem))]
    try:
        child = subprocess.Popen(argv, env=env, stdin=subprocess.DEVNULL,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except OSError as exc:  # no child: the job compiles for itself, as without this
        log.debug("no background compile: %s", exc)
        return
    _running = child
    log.debug("compiling the resampler in process %d", child.pid)

    def wait() -> None:
        try:
            child.wait(_PATIENCE_S)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()

    compiled_elsewhere(wait)


def main(argv: list[str]) -> None:
    """The child: ``CUBE METHOD COARSE POINTS DEM``: the cube's decoder, then
    :func:`run_resampler`."""
    from ..cube.reader import open_cube

    cube_path, method, coarse, points, dem = argv
    cube = open_cube(cube_path)
    _, lines, samples = cube.shape
    cube.read(1, lines=(0, min(lines, 4)), samples=(0, min(samples, 4)))
    run_resampler(method, coarse=bool(int(coarse)), points=bool(int(points)),
                  dem=bool(int(dem)))


def run_resampler(method: str, *, coarse: bool, points: bool, dem: bool) -> None:
    """Run the resampler's kernels for ``method`` once on tiny inputs of the types a job
    passes (resample_coarse's and interpolate's own conversions make them so), so that
    numba compiles and caches those specialisations: the coarse-grid kernel (over a DEM's
    height terms too when ``dem``) and the points kernel. Each compiles once per method
    (csm2map_core.resample.method_tag)."""
    from ..resample import interpolate, resample_coarse

    image = np.ones((8, 8), np.float32)
    special = np.zeros((8, 8), np.uint8)
    nodes = np.full((2, 2), 3.0)
    if coarse:
        layers: tuple = ()
        if dem:
            layers = (np.zeros((6, 2, 2)), image, special, 0.0)
        resample_coarse(image, special, nodes, nodes, 4, (4, 4), method,
                        np.full((1, 1), -1, np.int64), np.empty(0), np.empty(0),
                        image_offset=(0, 0), image_shape=(8, 8), layers=layers)
    if points:
        interpolate(image, special, np.full(3, 3.0), np.full(3, 3.0), method,
                    image_offset=(0, 0), image_shape=(8, 8))
