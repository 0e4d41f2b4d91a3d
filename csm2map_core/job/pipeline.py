"""csm2map end to end: cube -> ISD -> sensor model -> grid -> transform -> resample -> write.

:class:`Projector` binds a cube, its sensor model, a shape model and an output grid,
and projects any window of map space (the whole product, a block, a viewer's
viewport). :func:`run_csm2map` is the ``isistools csm2map`` job: it builds the
projector from cam2map's parameters and writes the product block by block, so that a
gigapixel output needs only a few blocks' worth of memory.
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..camera.source import CameraSource, camera_for_cube
from ..cube import special as sp
from ..cube.reader import Cube, open_cube
from ..cube.special import saturation_values
from ..errors import Csm2MapError, FootprintError, OptionError, OutputError
from ..grid.build import build_grid
from ..grid.footprint import footprint_mask, footprint_to_map
from ..grid.image_footprint import image_footprint
from ..grid.map_grid import MapGrid
from ..grid.parallel import blocks, default_workers, prefetched, strips, thread_map
from ..resample import interpolate, resample_coarse, source_window
from ..shape.ground import require_surface
from ..shape.models import ShapeModel, shape_from_option
from ..timing import JobClock, ThreadReport, stage
from ..warp.coarse_grid import coordinate_field, expand_field
from .params import Cam2MapParameters
from .provenance import PROVENANCE_GROUP, provenance

if TYPE_CHECKING:
    from shapely.geometry.base import BaseGeometry

    from ..camera.base import SensorModel
    from ..warp.isis_rubbersheet import IsisWarper

__all__ = ["Projector", "Projected", "JobReport", "run_csm2map", "dry_run", "project_block",
           "open_camera"]

log = logging.getLogger(__name__)

ProgressCallback = Callable[[str, float, float], None]

@dataclass
class Projected:
    """A projected window: float32 values (NaN where not valid) and pixel classes."""

    values: np.ndarray
    special: np.ndarray
    grid: MapGrid
    stats: dict[str, Any] = field(default_factory=dict)

    @property
    def valid(self) -> np.ndarray:
        """Pixels that hold data (not Null); saturated pixels count as data."""
        return self.special != sp.NULL


@dataclass(frozen=True)
class Projector:
    """A cube, its camera, a shape and an output grid: projects any map window.

    ``params`` are the job's parameters; :meth:`with_params` changes how windows are
    projected (interpolation, coarse grid, warp, shape, clip: the viewer's live
    settings) while cube, camera and grid stay. ``sensor`` is band 1's camera;
    ``band_sensors`` holds one per cube band when the camera's geometry changes with the
    band (ISIS's ``Camera::SetBand``; bands that share a geometry share the object), empty
    when every band is ``sensor``'s. Each band is projected with its own, on the one grid
    (docs/bands.md).
    """

    cube: Cube
    sensor: SensorModel
    shape: ShapeModel
    grid: MapGrid
    params: Cam2MapParameters
    target: str
    input_cache: dict[int, tuple[np.ndarray, np.ndarray]] | None = field(
        default=None, compare=False, repr=False)
    #: footprints by shape (the cube's own, read once, under None), shared by the
    #: projectors made from this one
    footprints: dict[Any, tuple[BaseGeometry, str] | None] = field(
        default_factory=dict, compare=False, repr=False)
    band_sensors: tuple[SensorModel, ...] = field(default=(), repr=False)
    #: where the camera came from (a product's provenance records it)
    camera: CameraSource | None = field(default=None, compare=False, repr=False)

    # -- construction ------------------------------------------------------------

    @classmethod
    def from_params(cls, params: Cam2MapParameters, *, grid: MapGrid | None = None
                    ) -> Projector:
        """Everything cam2map sets up before it resamples."""
        cube, camera, shape = open_camera(params)
        sensor = camera.sensor
        target = _target_name(cube, camera.isd or {})
        if grid is None:
            # a given ISD or a state is the camera as it stands (no summing of ours)
            scale = (_summing_scale(cube, sensor) if camera.kind in ("tables", "kernels")
                     else (1.0, 1.0))
            others = {id(m): m for m in camera.band_sensors if m is not sensor}
            grid = build_grid(params.grid_request(), sensor, shape, target, summing_scale=scale,
                              other_bands=list(others.values()))
        projector = cls(cube, sensor, shape, grid, params, target,
                        band_sensors=camera.band_sensors, camera=camera)
        projector._check_footprint()
        return projector

    @classmethod
    def from_cube(cls, cube_path: str | Path, **params: Any) -> Projector:
        """Convenience: ``Projector.from_cube("x.cub", map_file=..., pixres=...)``, with
        the names :meth:`Cam2MapParameters.from_options` takes."""
        return cls.from_params(Cam2MapParameters.from_options(cube_path, **params))

    def with_params(self, **changes: Any) -> Projector:
        """A projector with other parameters (checked again); cube, camera and grid are
        shared."""
        params = replace(self.params, **changes)
        shape = self.shape
        if params.shape_model != self.params.shape_model:
            shape = shape_from_option(params.shape_model, self.cube.group("Kernels"),
                                      self.sensor.triaxial_radii, self.target)
            require_surface(self.sensor, shape)
        projector = replace(self, params=params, shape=shape)
        projector._check_footprint()
        return projector

    def _check_footprint(self) -> None:
        if not self.params.clip_to_footprint:
            return
        try:
            _ = self.footprint_lonlat
        except FootprintError as exc:
            raise OptionError(
                f"{self.cube.path}: --clip-to-footprint needs a footprint: the cube has no "
                f"Polygon blob and none can be computed ({exc})") from None

    def _footprint(self) -> tuple[BaseGeometry, str]:
        """(polygon, "read" | "computed"): the cube's Polygon blob, else the outline
        footprintinit would write for this camera and shape (docs/footprint.md)."""
        cache = self.footprints
        if None not in cache:
            read = self.cube.footprint()
            cache[None] = None if read is None else (read, "read")
        found = cache[None] or cache.get(self.shape)
        if found is None:
            try:
                # ISIS's defaults; a walk that fails is retried finer (INCREASEPRECISION)
                # rather than leaving the job without a footprint.
                fp = image_footprint(self.sensor, self.shape, increase_precision=True)
            except FootprintError:
                raise
            except Csm2MapError as exc:
                raise FootprintError(str(exc)) from exc
            log.info("%s: no Polygon blob; footprint computed as footprintinit does "
                     "(SINC %d, LINC %d)", self.cube.path, fp.sinc, fp.linc)
            found = cache[self.shape] = (fp.polygon, "computed")
        return found

    @property
    def footprint_lonlat(self) -> BaseGeometry:
        """The footprint, a MULTIPOLYGON in 0-360 east longitude and planetocentric
        latitude: read from the cube's Polygon blob, or computed when it has none
        (:attr:`footprint_source` says which). Raises FootprintError when the cube has
        none and none can be computed, TableError when its blob cannot be read."""
        return self._footprint()[0]

    @property
    def footprint_source(self) -> str:
        """``"read"`` (the cube's Polygon blob) or ``"computed"`` (by csm2map, as
        footprintinit would); computes the footprint when it is not known yet."""
        return self._footprint()[1]

    @cached_property
    def trim_range(self) -> tuple[float, float, float, float] | None:
        """TRIM's latitude/longitude box (the grid's Mapping range), or None."""
        if not self.params.trim or self.params.defaultrange == "minimize":
            return None
        m = self.grid.mapping
        return (float(m["MinimumLatitude"]), float(m["MaximumLatitude"]),
                float(m["MinimumLongitude"]), float(m["MaximumLongitude"]))

    def with_input_cache(self) -> Projector:
        """A projector that decodes each input band once and keeps it in memory.

        For callers that project many windows of one cube (the viewer); projectors made
        from it with :meth:`with_params` or :meth:`with_grid` share the cache.
        """
        return replace(self, input_cache={})

    def _read(self, band: int, l0: int, l1: int, s0: int, s1: int
              ) -> tuple[np.ndarray, np.ndarray]:
        if self.input_cache is None:
            return self.cube.read(band, lines=(l0, l1), samples=(s0, s1))
        values, special = self._cached_band(band)
        return values[l0:l1, s0:s1], special[l0:l1, s0:s1]

    def _cached_band(self, band: int) -> tuple[np.ndarray, np.ndarray]:
        cache = self.input_cache
        if cache is None:
            return self.cube.read(band)
        if band not in cache:
            cache[band] = self.cube.read(band)
        return cache[band]

    def with_grid(self, grid: MapGrid) -> Projector:
        """The same projector on another output grid (e.g. an ISIS product's)."""
        return replace(self, grid=grid)

    # -- projection ----------------------------------------------------------------

    def sensor_for(self, band: int) -> SensorModel:
        """The camera of cube band ``band`` (1-based)."""
        return self.band_sensors[band - 1] if self.band_sensors else self.sensor

    @cached_property
    def _isis_warpers(self) -> dict[int, IsisWarper]:
        return {}

    @property
    def isis_warper(self) -> IsisWarper:
        """ISIS's ProcessRubberSheet emulation on this projector's grid (``--warp isis``),
        with band 1's camera."""
        return self.isis_warper_for(1)

    def isis_warper_for(self, band: int) -> IsisWarper:
        """:attr:`isis_warper` with band ``band``'s camera (one per distinct camera).

        A camera from a CSM state is ISIS's CSMCamera, whose type cam2map does not pick a
        driver for: the reverse driver from Camera's default tiling hint, 128-pixel tiles
        (docs/csm_state.md), whatever the sensor.
        """
        from ..warp.isis_rubbersheet import ISIS31_TILE, IsisWarper

        sensor = self.sensor_for(band)
        warper = self._isis_warpers.get(id(sensor))
        if warper is None:
            tile = self.params.warp_tile
            if tile is None and self.camera is not None and self.camera.state is not None:
                tile = ISIS31_TILE
            warper = IsisWarper(sensor, self.shape, self.grid, tile=tile,
                                trim=self.trim_range, occlusion=self.params.occlusion)
            self._isis_warpers[id(sensor)] = warper
        return warper

    def project(self, window: MapGrid | None = None, band: int = 1) -> Projected:
        """The csm2map product on ``window`` (default: the whole grid).

        The window is cut into strips (:func:`csm2map_core.grid.parallel.strips`) projected
        side by side on ``params.jobs`` threads (None: all cores); the strips, and so
        the pixels, are the same whatever the number of threads. A window on the pixels
        of this projector's grid is projected on the whole product's coarse-grid nodes,
        so that it holds the product's pixels there (see :meth:`_on_nodes`).
        """
        window = window or self.grid
        on_nodes = self._on_nodes(window)
        if on_nodes is not None:
            grown, dr, dc = on_nodes
            p = self._project_strips(grown, band)
            index = (slice(dr, dr + window.lines), slice(dc, dc + window.samples))
            return Projected(p.values[index], p.special[index], window, p.stats)
        return self._project_strips(window, band)

    def _on_nodes(self, window: MapGrid) -> tuple[MapGrid, int, int] | None:
        """``window`` grown to the coarse grid's node lattice of the product grid, and
        the offset (rows, columns) of ``window`` in it; None for a window off
        the product's pixels (other resolution, fractional offset) or without a coarse
        grid (dense, ISIS's warp).

        The coarse grid interpolates between nodes every ``step`` pixels from a window's
        corner: a window that starts between the product's nodes would interpolate from
        other nodes, and differ from the product by up to the grid's error (1e-3 DN
        measured on Galileo). On the same nodes the pixels are the product's (to float32
        rounding), but where the window's cells refine otherwise than the product's
        blocks (refinement weighs the window's curvature), within the grid's tolerance.
        """
        s, g = self.params, self.grid
        step = int(s.step)
        if s.warp == "isis" or s.dense or step <= 1 or window.resolution != g.resolution \
                or window.projection is not g.projection:
            return None
        rows = (g.uly - window.uly) / g.resolution
        cols = (window.ulx - g.ulx) / g.resolution
        r, c = round(rows), round(cols)
        if abs(rows - r) > 1e-6 or abs(cols - c) > 1e-6:
            return None
        r0, c0 = r - r % step, c - c % step
        # and to the node after it (or the grid's edge): a cell's refinement looks at the
        # whole cell
        r1 = max(min(-(-(r + window.lines) // step) * step, g.lines), r + window.lines)
        c1 = max(min(-(-(c + window.samples) // step) * step, g.samples), c + window.samples)
        return g.subgrid(r0, c0, r1 - r0, c1 - c0), r - r0, c - c0

    def _project_strips(self, window: MapGrid, band: int) -> Projected:
        parts = strips(window)
        if len(parts) == 1:
            return self.project_piece(window, band)
        self._share(band)
        done = thread_map(lambda part: self.project_piece(part, band, within=window), parts,
                         self.params.jobs)
        stats = {key: sum(p.stats[key] for p in done) for key in done[0].stats}
        return Projected(np.concatenate([p.values for p in done]),
                         np.concatenate([p.special for p in done]), window, stats)

    def _share(self, band: int) -> None:
        """Build, before threads use them, what they share: ISIS's warper (one forward
        plan for all) and an input cache's decoded band."""
        if self.params.warp == "isis":
            self.isis_warper_for(band)
        if self.input_cache is not None:
            self._cached_band(band)

    def project_piece(self, window: MapGrid, band: int = 1, *,
                     within: MapGrid | None = None) -> Projected:
        """The csm2map product on ``window`` as one piece, on the calling thread.

        What a job's blocks and :meth:`project`'s strips run; ``within`` is the window a
        strip belongs to (``--warp isis`` warps a window that is not a part of the
        product grid as a product of its own, and its strips with it).
        """
        s = self.params
        sensor = self.sensor_for(band)
        t0 = time.perf_counter()
        full: tuple[np.ndarray, np.ndarray] | None
        with stage("warp"):
            if s.warp == "isis":
                warp = self.isis_warper_for(band).window(window, within=within)
                coords, points, refined = warp.coordinates(), warp.evaluated, 0
                full = (warp.line, warp.sample)
            else:
                field_ = coordinate_field(sensor, self.shape, window, step=s.step,
                                          dense=s.dense, trim=self.trim_range,
                                          occlusion=s.occlusion)
                coords, points = field_.coordinates(), field_.evaluated
                refined = field_.refined_cells
                h, w = window.shape
                full = ((field_.node_line[:h, :w], field_.node_sample[:h, :w]) if s.dense
                        else None)
        t1 = time.perf_counter()
        l0, l1, s0, s1 = source_window(sensor.image_size, coords)
        if l1 <= l0 or s1 <= s0:
            values = np.full(window.shape, np.nan, np.float32)
            classes = np.full(window.shape, sp.NULL, np.uint8)
        else:
            with stage("decode"):
                image, special = self._read(band, l0, l1, s0, s1)
            where = {"image_offset": (l0, s0), "image_shape": sensor.image_size}
            with stage("resample"):
                if full is not None:
                    values, classes = interpolate(image, special, full[0], full[1], s.interp,
                                                  **where)
                else:
                    layers = field_.layers.kernel_arguments() if field_.layers else ()
                    values, classes = resample_coarse(
                        image, special, field_.node_line, field_.node_sample, field_.step,
                        window.shape, s.interp, field_.cell_dense, field_.dense_line,
                        field_.dense_sample, layers=layers, **where)
        t2 = time.perf_counter()
        if s.clip_to_footprint:
            outside = ~footprint_mask(self.footprint_map(), window)
            values[outside] = np.nan
            classes[outside] = sp.NULL
        stats = {"transform_s": t1 - t0, "resample_s": t2 - t1, "camera_points": points,
                 "refined_cells": refined}
        return Projected(values, classes, window, stats)

    def as_data(self, projected: Projected) -> np.ndarray:
        """The values a product holds: Null -> NaN, saturated pixels (Lrs/Lis, His/Hrs) ->
        the input type's extremes, since they are data (the GeoTIFF's values). For Real
        input, or a piece without saturated pixels, that is ``projected.values`` itself,
        not a copy (one pass over the classes instead of six and a copy: 0.1 ms against
        5 ms a 2048 x 2048 block on the writing thread, measured)."""
        ends = saturation_values(self.cube.pixel_type, self.cube.base, self.cube.multiplier)
        classes = projected.special
        # the saturated classes are the codes from Lrs up
        if ends is None or not classes.size or classes.max() < sp.LRS:
            return projected.values
        values = projected.values.copy()
        values[(classes == sp.LRS) | (classes == sp.LIS)] = ends[0]
        values[(classes == sp.HRS) | (classes == sp.HIS)] = ends[1]
        return values

    def footprint_map(self) -> BaseGeometry:
        """The footprint (:attr:`footprint_lonlat`) in this grid's map x/y (metres)."""
        return footprint_to_map(self.footprint_lonlat, self.grid.require_projection())

    def map_to_image(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """CSM (line, sample) seen at map (x, y); NaN where there is none."""
        from ..shape.ground import map_to_image

        return map_to_image(self.sensor, self.shape, self.grid.require_projection(), x, y)

    def image_to_map(self, line, sample) -> tuple[np.ndarray, np.ndarray]:
        """Map (x, y) of CSM image points (NaN off the body)."""
        from ..shape.ground import ground_to_map, image_points_to_ground

        return ground_to_map(self.grid.require_projection(),
                             image_points_to_ground(self.sensor, self.shape, line, sample))

    def validate(self, samples: int = 4, size: int = 256) -> dict[str, float]:
        """Coarse-grid coordinates against the exact model on ``samples`` windows."""
        worst, total, count = 0.0, 0.0, 0
        rows = np.linspace(0, max(0, self.grid.lines - size), samples).astype(int)
        cols = np.linspace(0, max(0, self.grid.samples - size), samples).astype(int)
        for r, c in zip(rows, cols, strict=True):
            window = self.grid.subgrid(int(r), int(c), min(size, self.grid.lines),
                                       min(size, self.grid.samples))
            coarse = coordinate_field(self.sensor, self.shape, window, step=self.params.step)
            exact = coordinate_field(self.sensor, self.shape, window, dense=True)
            cl, cs = expand_field(coarse)
            el, es = expand_field(exact)
            err = np.hypot(cl - el, cs - es)
            err = err[np.isfinite(err)]
            if err.size:
                worst = max(worst, float(err.max()))
                total += float(err.sum())
                count += err.size
        return {"max_px": worst, "mean_px": total / count if count else float("nan"),
                "pixels": count}


def open_camera(params: Cam2MapParameters) -> tuple[Cube, CameraSource, ShapeModel]:
    """The cube, its camera and the shape model, as cam2map sets them up from ``params``
    (input, state, isd, kernels, isd_backend, shape_model)."""
    cube = open_cube(params.input)
    cube.require_pixels()  # before any ISD work: a label-only file cannot be projected
    # a CSMState blob wins over SPICE, as in ISIS; --state / --isd over both
    camera = camera_for_cube(cube, isd=params.isd, state=params.state,
                             kernels=list(params.kernels) or None, backend=params.isd_backend)
    # a DEM of another body, or with no radius under the image, is refused here
    # (docs/shape_models.md)
    shape = shape_from_option(params.shape_model, cube.group("Kernels"),
                              camera.sensor.triaxial_radii,
                              _target_name(cube, camera.isd or {}))
    require_surface(camera.sensor, shape)
    return cube, camera, shape


def _summing_scale(cube: Cube, sensor: SensorModel) -> tuple[float, float]:
    """What our ISD's (line, sample) summing holds beyond the instrument's: the AlphaCube's
    scale of a reduced or enlarged cube, along both axes of a frame camera and across a
    line scanner's or a push frame's lines (a line scanner's lines are times, their
    summing the instrument's; a push frame's cannot be reduced: instruments/push_frame_isd.py
    refuses it)."""
    from ..isd.instruments.base import AlphaMap

    alpha = AlphaMap.from_values(cube.alpha_cube())
    return (1.0 if sensor.kind in ("linescan", "pushframe") else alpha.line_scale,
            alpha.sample_scale)


def _target_name(cube: Cube, isd: dict) -> str:
    instrument = cube.group("Instrument") or {}
    name = instrument.get("TargetName") or isd.get("target_name") or isd.get("name_target")
    if not name:
        mapping = cube.mapping() or {}
        name = mapping.get("TargetName", "UNKNOWN")
    return str(name).strip().upper()


# ------------------------------------------------------------------------- the job


@dataclass
class JobReport:
    """What a csm2map run did: wall time per stage (seconds) and where the CPU went
    (``threads``: each thread's CPU seconds per stage of :data:`csm2map_core.timing.STAGES`,
    its span and idle time)."""

    output: Path
    grid: MapGrid
    stages: dict[str, float]
    valid_pixels: int
    validation: dict[str, float] | None = None
    threads: list[ThreadReport] = field(default_factory=list)

    def cpu(self) -> dict[str, float]:
        """CPU seconds per stage, summed over the job's threads."""
        out: dict[str, float] = {}
        for thread in self.threads:
            for key, seconds in thread.cpu.items():
                out[key] = out.get(key, 0.0) + seconds
        return out

    def as_dict(self) -> dict[str, Any]:
        """The report as JSON-ready values (``isistools csm2map --report``)."""
        g = self.grid
        return {"output": str(self.output),
                "grid": {"samples": g.samples, "lines": g.lines, "resolution": g.resolution,
                         "projection": g.require_projection().name},
                "valid_pixels": self.valid_pixels,
                "wall_s": {k: round(v, 4) for k, v in self.stages.items()},
                "cpu_s": {k: round(v, 4) for k, v in self.cpu().items()},
                "threads": [t.as_dict() for t in self.threads],
                "validation": self.validation}

    def summary(self) -> str:
        g = self.grid
        text = (f"{self.output}: {g.samples} x {g.lines} {g.require_projection().name} at "
                f"{g.resolution:.6g} m/px, {self.valid_pixels} valid pixels; "
                + ", ".join(f"{k} {v:.2f} s" for k, v in self.stages.items()))
        if self.validation:
            v = self.validation
            text += (f"\ncoarse grid vs exact: max {v['max_px']:.2e} px, mean "
                     f"{v['mean_px']:.2e} px over {v['pixels']} pixels")
        return text


def dry_run(params: Cam2MapParameters) -> str:
    """The Mapping group and size of the output, without projecting anything."""
    from ..projection.mapfile import format_mapping

    projector = Projector.from_params(params)
    g = projector.grid
    return f"{g.samples} samples x {g.lines} lines\n" + format_mapping(g.mapping)


def project_block(projector: Projector, band: int, block: tuple[int, int, int, int]
                  ) -> Projected:
    """One output block ``(row0, col0, lines, samples)`` of the grid, as the job projects
    it: on this thread only (the kernels are serial), so that blocks side by side (the
    job's threads, dask's tasks) share the cores."""
    row0, col0, lines, samples = block
    return projector.project_piece(projector.grid.subgrid(row0, col0, lines, samples), band=band)


def run_csm2map(params: Cam2MapParameters, progress: ProgressCallback | None = None
                ) -> JobReport:
    """The ``isistools csm2map`` job: build, project block by block, write, rename."""
    from ..writers import GeoTiffBlockWriter
    from .precompile import start as start_precompile

    params.check_output()
    # a cold cache: the resampler compiles in a child process, on the core setup leaves idle
    start_precompile(params)
    output = params.output_path
    stages: dict[str, float] = {}
    clock = JobClock()
    t = time.perf_counter()
    with stage("setup"):
        projector = Projector.from_params(params)
    stages["setup"] = time.perf_counter() - t
    grid = projector.grid
    cube = projector.cube
    bands = cube.shape[0]
    fmt = params.output_format
    t = time.perf_counter()
    jobs = [(band, block) for band in range(1, bands + 1) for block in blocks(grid)]
    valid = 0

    # Blocks side by side, each on one thread (the kernels are serial): on two cores
    # this beat one block at a time on parallel kernels (CTX job, project+write: 1.8-1.9 s
    # against 2.2-2.6 s), since no pool then waits on a core busy compressing the output.
    workers = params.jobs or default_workers()
    for band in range(1, bands + 1):
        projector._share(band)
    made_by = provenance(params, projector)

    def work(job: tuple[int, tuple[int, int, int, int]]) -> Projected:
        return project_block(projector, *job)

    with contextlib.ExitStack() as stack:
        # Blocks start computing now, while the output (its CRS, GDAL) is being opened.
        results = stack.enter_context(prefetched(work, jobs, workers))
        writer = None
        if fmt == "isis":
            # The cube writer encodes row by row from these: on disk, they bound memory.
            shape = (bands, grid.lines, grid.samples)
            out_v = stack.enter_context(
                _scratch_array(output, "values", shape, np.float32))
            out_c = stack.enter_context(
                _scratch_array(output, "classes", shape, np.uint8))
        else:
            note = params.map_default()
            writer = stack.enter_context(GeoTiffBlockWriter(
                output, width=grid.samples, height=grid.lines, count=bands,
                transform=grid.transform, crs=grid.crs, mapping=grid.mapping,
                metadata=made_by, cog=(fmt == "cog"), compress=params.compress,
                threads=_compression_threads(workers), notes=[note] if note else ()))
        for done, ((band, (r, c, h, w)), p) in enumerate(results, start=1):
            if writer is None:
                out_v[band - 1, r:r + h, c:c + w] = p.values
                out_c[band - 1, r:r + h, c:c + w] = p.special
            else:
                writer.write(r, c, projector.as_data(p), band=band)
            if band == 1:
                valid += int(np.count_nonzero(p.special != sp.NULL))
            if progress:
                progress("projecting", done, len(jobs))
        if writer is None:
            from ..cube.writer import write_cube

            write_cube(output, out_v, special=out_c, pixel_type=cube.pixel_type,
                       base=cube.base, multiplier=cube.multiplier,
                       groups={"Mapping": grid.mapping, "AlphaCube": _alpha_cube(cube),
                               PROVENANCE_GROUP: made_by})
    stages["project+write"] = time.perf_counter() - t
    validation = projector.validate() if params.validate else None
    return JobReport(output, grid, stages, valid, validation, clock.report())


def _compression_threads(workers: int) -> int:
    """GDAL's compression threads for a job on ``workers`` threads: one per four.

    Writing and compressing are a quarter of the CTX job's work, so the writing thread
    alone keeps up with about four workers; on two cores GDAL's thread pool cost
    0.4-0.5 s more CPU (of 4.2 s) than compressing on the writing thread (measured).
    """
    return max(1, workers // 4)


@contextlib.contextmanager
def _scratch_array(beside: Path, tag: str, shape: tuple[int, ...], dtype):
    """A disk-backed array next to the output, removed afterwards (whatever happens)."""
    import os
    import secrets

    path = beside.parent / f".{beside.name}.{tag}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
    try:
        array = np.lib.format.open_memmap(path, mode="w+", dtype=dtype, shape=shape)
    except OSError as exc:
        raise OutputError(f"{beside}: no room for the scratch data beside it "
                          f"({exc.strerror or exc})") from exc
    try:
        yield array
    finally:
        del array
        path.unlink(missing_ok=True)


def _alpha_cube(cube: Cube) -> dict[str, Any]:
    """cam2map's AlphaCube group: the input's own (ISIS carries the input's groups over
    and adds its own only when there is none), else the whole input image."""
    own = cube.alpha_cube()
    if own:
        return dict(own)
    _, lines, samples = cube.shape
    return {"AlphaSamples": samples, "AlphaLines": lines, "AlphaStartingSample": 0.5,
            "AlphaStartingLine": 0.5, "AlphaEndingSample": samples + 0.5,
            "AlphaEndingLine": lines + 0.5, "BetaSamples": samples, "BetaLines": lines}

