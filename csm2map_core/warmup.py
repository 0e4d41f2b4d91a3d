"""Compile every numba kernel once (``isistools warmup``), and tell a cold cache.

Numba compiles a kernel the first time it runs and keeps the machine code in its
on-disk cache; a fresh environment (a CI runner, a container, each dask worker) pays
a few seconds of compiling on its first job. :func:`warm_up` pays them ahead: it runs
the engine on the embedded demo frame and on a line scanner made from it (every warp,
the coarse grid and the dense one), both again with one of ISIS's distortion models and
with each of usgscsm's other ones (the camera kernels compile once per distortion model,
see csm2map_core.camera.distortion), the frame over a DEM (the coarse grid's height
terms), the resampler with each of the other methods (it compiles once per method,
see csm2map_core.resample.method_tag), and decodes a cube of every pixel type, so that
every kernel's usual specialisations land in the cache. :func:`cold_kernels` tells,
from the cache's index files alone, whether a run will compile.
"""

from __future__ import annotations

import importlib
import json
import logging
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .jit import KERNEL_MODULES, cache_index, jit_disabled, kernels, uncompiled_kernels

__all__ = ["KERNEL_MODULES", "WarmupReport", "warm_up", "cold_kernels", "all_kernels"]

log = logging.getLogger(__name__)

#: Seconds per line of the warm-up line scanner: it moves about a ground pixel a line.
_LINE_RATE = 0.005
_SPEED_KM_S = 7.2


@dataclass(frozen=True)
class WarmupReport:
    """What :func:`warm_up` did: kernels known, those still without a cache entry, the
    wall time (seconds) and the cache folder (None: the JIT is disabled)."""

    kernels: int
    missing: tuple[str, ...]
    seconds: float
    cache: str | None

    def summary(self) -> str:
        if self.cache is None:
            return "nothing to compile: NUMBA_DISABLE_JIT is set"
        text = (f"{self.kernels - len(self.missing)} of {self.kernels} kernels compiled and "
                f"cached in {self.seconds:.1f} s ({self.cache})")
        if self.missing:
            text += "; not cached: " + ", ".join(self.missing)
        return text


def all_kernels() -> list[Any]:
    """Every kernel of the package (their modules imported)."""
    for name in KERNEL_MODULES:
        importlib.import_module(name)
    return kernels()


def cold_kernels() -> list[str]:
    """Names of the kernels numba has not cached yet (a first run will compile them)."""
    return uncompiled_kernels(all_kernels())


def warm_up() -> WarmupReport:
    """Run every kernel once on small inputs, so that numba compiles and caches them."""
    from .demo import demo_cube
    from .isd.builder import isd_from_cube

    t0 = time.perf_counter()
    found = all_kernels()
    if jit_disabled():  # nothing compiles, and the kernels would run as slow Python
        return WarmupReport(len(found), (), 0.0, None)
    cube = demo_cube()
    with tempfile.TemporaryDirectory(prefix="csm2map-warmup-") as tmp:
        folder = Path(tmp)
        _decode_every_pixel_type(folder)
        line_scan = _line_scan_isd_file(cube, folder / "line_scan.json")
        isis_frame = _with_isis_distortion(isd_from_cube(cube), folder / "frame_isis.json")
        isis_line_scan = _with_isis_distortion(json.loads(line_scan.read_text()),
                                               folder / "line_scan_isis.json")
        for isd in (None, line_scan, isis_frame, isis_line_scan):
            _project(cube, isd)
        _project(cube, None, shape_model=str(_dem_cube(folder)), warps=({},))
        for isd in (line_scan, isis_line_scan):
            _other_line_scanners(isd)
        _with_other_distortions(isd_from_cube(cube), json.loads(line_scan.read_text()))
        _other_methods()
        _distortion_arrays()
    missing = tuple(uncompiled_kernels(found))
    cache = _cache_folder(found)
    log.info("warm-up: %d kernels, %d not cached", len(found), len(missing))
    return WarmupReport(len(found), missing, time.perf_counter() - t0, cache)


def _cache_folder(found: list[Any]) -> str:
    paths = [str(Path(p).parent) for p in map(cache_index, found) if p]
    return os.path.commonpath(paths) if paths else "numba keeps no cache"


def _decode_every_pixel_type(folder: Path) -> None:
    """Read a small cube of each pixel type (the fused decoder compiles once per stored
    type)."""
    from .cube.reader import open_cube
    from .cube.writer import write_cube

    values = np.arange(48 * 40, dtype=np.float32).reshape(48, 40) % 200 + 1
    for pixel_type in ("UnsignedByte", "SignedWord", "UnsignedWord", "Real"):
        path = write_cube(folder / f"{pixel_type}.cub", values, pixel_type=pixel_type,
                          tile=(16, 16))
        open_cube(path).read(1, lines=(5, 30), samples=(20, 38))


_WARPS: tuple[dict[str, Any], ...] = ({}, {"dense": True}, {"warp": "isis"},
                                      {"warp": "isis", "warp_tile": 16})


def _project(cube: Path, isd: Path | None, shape_model: str = "auto",
             warps: tuple[dict[str, Any], ...] = _WARPS) -> None:
    """A corner of the product with every warp (coarse grid, dense, ISIS's drivers), and
    the sensor's other uses (exposure times)."""
    from .job.params import Cam2MapParameters
    from .job.pipeline import Projector

    projector = Projector.from_params(Cam2MapParameters(input=cube, output=None, isd=isd,
                                                        isis_style=True,
                                                        shape_model=shape_model))
    grid = projector.grid
    corner = grid.subgrid(grid.lines // 3, grid.samples // 3, min(64, grid.lines),
                          min(64, grid.samples))
    for settings in warps:
        projector.with_params(**settings).project_piece(corner)
    projector.sensor.line_time(np.array([0.5, grid.lines / 2.0]))


def _dem_cube(folder: Path) -> Path:
    """A radius DEM under the demo's footprint with a gentle hill (the coarse grid's
    height terms compile the resampler's DEM specialisation)."""
    from .demo import write_demo_dem

    return write_demo_dem(folder / "dem.cub", lambda lat, lon: 300.0 * np.exp(
        -((lat - 18.3) ** 2 + (lon - 83.4) ** 2) / 0.2))


def _with_isis_distortion(isd: dict[str, Any], path: Path) -> Path:
    """``isd`` with ISIS's Chandrayaan-1 M3 model, all coefficients 0 (the identity):
    any of ISIS's models compiles the camera kernels' ISIS specialisation, which runs
    every one of them."""
    from .isd.builder import save_isd

    isd = dict(isd, optical_distortion={"chandrayaan1m3": {
        "principal_point": [0.0, 0.0], "coefficients": [0.0, 0.0, 0.0],
        "decentering": [0.0, 0.0]}})
    return save_isd(isd, path)


#: An identity (or near) model of each of usgscsm's other distortions, as an ISD holds it.
_USGSCSM_DISTORTIONS: dict[str, dict[str, Any]] = {
    "transverse": {"x": [0.0, 1.0] + [0.0] * 8, "y": [0.0, 0.0, 1.0] + [0.0] * 7},
    "kaguyalism": {"boresight_x": 0.0, "x": [0.0] * 4, "boresight_y": 0.0, "y": [0.0] * 4},
    "dawnfc": {"coefficients": [0.0]},
    "lrolrocnac": {"coefficients": [0.0]},
    "cahvor": {"coefficients": [0.0] * 5},
    "radtan": {"coefficients": [0.0] * 5},
}


def _with_other_distortions(*isds: dict[str, Any]) -> None:
    """The cameras of ``isds`` with each of usgscsm's distortion models but radial and
    ISIS's (the projections above): the camera kernels compile once per model
    (csm2map_core.camera.distortion.kernel_tag)."""
    from .camera import sensor_from_isd

    for isd in isds:
        for name, block in _USGSCSM_DISTORTIONS.items():
            sensor = sensor_from_isd(dict(isd, optical_distortion={name: block}))
            sensor.ground_to_image(sensor.image_to_ground([10.0, 20.0], [30.0, 40.0]))


def _other_methods() -> None:
    """The resampler's kernels for every method but the jobs' above (cubic): they
    compile once per method (csm2map_core.resample.method_tag)."""
    from .job.precompile import run_resampler

    for method in ("nearest", "bilinear"):
        for dem in (False, True):
            run_resampler(method, coarse=True, points=True, dem=dem)


def _line_scan_isd_file(cube: Path, path: Path) -> Path:
    """A pushbroom made from the demo frame: its camera flies along the frame's lines at
    orbital speed, one line every :data:`_LINE_RATE` seconds, the detector line through
    the frame's centre."""
    from .isd.builder import isd_from_cube, save_isd
    from .isd.instruments.base import LINE_SCANNER
    from .isd.quaternions import quaternion_to_matrix

    isd = isd_from_cube(cube)
    lines = int(isd["image_lines"])
    centre = float(isd["center_ephemeris_time"])
    half = lines * _LINE_RATE / 2.0
    times = [centre - half, centre + half]
    along = quaternion_to_matrix(np.asarray(isd["instrument_pointing"]["quaternions"][0]))[1]
    velocity = _SPEED_KM_S * along
    position = np.asarray(isd["instrument_position"]["positions"][0])
    isd["instrument_position"].update(
        ephemeris_times=times, positions=[list(position - velocity * half),
                                          list(position + velocity * half)],
        velocities=[list(velocity)] * 2)
    for key in ("instrument_pointing", "body_rotation"):
        table = isd[key]
        table.update(ephemeris_times=times, quaternions=[table["quaternions"][0]] * 2)
    isd.update(name_model=LINE_SCANNER, interpolation_method="lagrange",
               line_scan_rate=[[0.5, -half, _LINE_RATE]], starting_ephemeris_time=times[0],
               starting_detector_line=isd["detector_center"]["line"])
    return save_isd(isd, path)


def _other_line_scanners(line_scan: Path) -> None:
    """The kernels only some line scanners run: the folded-distortion inverse (MOC WA's
    kind of detector) and the push-frame model, on the warm-up pushbroom's geometry."""
    from .camera import linescan as ls
    from .camera import sensor_from_isd
    from .isd.instruments.base import PUSH_FRAME

    isd = json.loads(line_scan.read_text())
    model = sensor_from_isd(isd)
    assert isinstance(model, ls.LineScanModel)  # the warm-up's own line-scan ISD
    lines, samples = model.image_size
    image = np.array([[lines / 2.0, samples / 2.0], [lines / 3.0, samples / 4.0]])
    ground = model.image_to_ground(image[:, 0], image[:, 1], 0.0)
    ls._g2i_folded_kernel(np.ascontiguousarray(ground), *model._kernel_state(), model._proj,
                          1e-6, np.empty((ground.shape[0], 2)))
    ls._undistorted_detector(1.0, *model._kernel_state()[8:12])
    height = 8
    rate = float(isd["line_scan_rate"][0][2])
    isd.update(name_model=PUSH_FRAME, framelet_height=height, num_lines_overlap=0,
               framelet_order_reversed=False, framelets_flipped=False,
               exposure_duration=rate, interframe_delay=rate * height,
               image_lines=(lines // height) * height)
    push = sensor_from_isd(isd)
    push.ground_to_image(push.image_to_ground(image[:, 0], image[:, 1], 0.0))
    # the same cameras from states with adjusted parameters: their kernels' other variant
    from .camera.state import CsmState, sensor_from_state, state_from_isd

    for camera_isd in (json.loads(line_scan.read_text()), isd):
        # a state holds usgscsm's distortions only, so no adjusted camera has ISIS's
        camera_isd["optical_distortion"] = {"radial": {"coefficients": [0.0, 0.0, 0.0]}}
        state = state_from_isd(camera_isd, "warm-up")
        data = {**state.data, "m_currentParameterValue": [1.0] * 16}
        adjusted = sensor_from_state(CsmState(state.model_name, data, "warm-up"))
        ground = adjusted.image_to_ground(image[:, 0], image[:, 1], 0.0)
        adjusted.ground_to_image(ground)
        if isinstance(adjusted, ls.LineScanModel) and not isinstance(adjusted, type(push)):
            ls._g2i_folded_kernel(np.ascontiguousarray(ground), *adjusted._kernel_state(),
                                  adjusted._proj, 1e-6, np.empty((ground.shape[0], 2)))


def _distortion_arrays() -> None:
    """The distortion models' array forms (Distortion.apply / remove), usgscsm's and
    ISIS's."""
    from .camera.distortion import M3, Distortion, no_distortion

    identity = no_distortion()
    for model in (identity, Distortion("chandrayaan1m3", M3, identity.coeffs)):
        x, y = model.apply(np.array([0.1, -0.2]), np.array([0.3, 0.05]), 100.0)
        model.remove(x, y, 100.0)
