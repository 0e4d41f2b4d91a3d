"""What the viewer shows, computed without any GUI: the inputs and one viewport's products.

:class:`ViewerData` holds the loaded inputs, shared by every browser session (the
Projector is immutable and thread-safe): the projector on the comparison grid, the
reference product (the ISIS cam2map cube, or in the demo the dense exact projection),
the raw cube band, footprints and the messages about what could not be loaded.
:func:`compute_viewport` projects one window with the engine and compares it with the
reference through csm2map_core.compare; nothing here projects, resamples or compares on
its own.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from csm2map_core.compare.comparison import compare_arrays
from csm2map_core.errors import Csm2MapError

from .geometry import geometry_rings, split_at_nan
from .viewport import Viewport

if TYPE_CHECKING:
    from csm2map_core.grid.build import MapGrid
    from csm2map_core.job.params import Cam2MapParameters
    from csm2map_core.job.pipeline import Projector

__all__ = ["Reference", "ViewportResult", "ViewerData", "compute_viewport", "grids_match"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Reference:
    """The product csm2map is compared with, on ``grid`` (lines x samples).

    ``values`` float32 DN with NaN at special pixels; ``special`` the classes of
    csm2map_core.cube.special (None: NaN means no data); ``saturation`` the DNs that Lrs/Lis
    and His/Hrs stand for (see csm2map_core.compare); ``name`` how the panes call it.
    """

    values: np.ndarray
    grid: MapGrid
    name: str
    description: str
    special: np.ndarray | None = None
    saturation: tuple[float, float] | None = None

    def subset(self, vp: Viewport) -> tuple[np.ndarray, np.ndarray | None]:
        """(values, special) of this product at the viewport's pixels."""
        special = None if self.special is None else vp.subset(self.special)
        return vp.subset(self.values), special


@dataclass
class ViewportResult:
    """One computed viewport: csm2map on the window and, with a reference, the DN
    difference (csm2map - reference), the 4-class mask and the compare statistics."""

    viewport: Viewport
    csm: np.ndarray
    reference: np.ndarray | None = None
    difference: np.ndarray | None = None
    mask: np.ndarray | None = None
    stats: dict[str, Any] | None = None
    elapsed_ms: float = 0.0
    request: int = 0
    settings: Any = None

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(left, bottom, right, top) map metres of the window."""
        return self.viewport.bounds


def compute_viewport(projector: Projector, vp: Viewport, reference: Reference | None,
                     tolerance: float = 1.0, request: int = 0) -> ViewportResult:
    """Project ``vp.window`` with ``projector`` and compare it with ``reference``."""
    t0 = time.perf_counter()
    projected = projector.project(vp.window)
    csm = projector.as_data(projected)  # saturated pixels are data, as in the GeoTIFF
    result = ViewportResult(vp, csm, request=request, settings=projector.settings)
    if reference is not None:
        ref_values, ref_special = reference.subset(vp)
        cmp = compare_arrays(ref_values, ref_special, csm, tolerance=tolerance,
                             saturation=reference.saturation)
        result.reference = np.asarray(ref_values, dtype=np.float32)
        with np.errstate(invalid="ignore"):
            result.difference = (csm - result.reference).astype(np.float32)
        result.mask = cmp.mask
        result.stats = cmp.stats
    result.elapsed_ms = (time.perf_counter() - t0) * 1e3
    return result


def grids_match(a: MapGrid, b: MapGrid, tol: float = 1e-6) -> bool:
    """Same projection parameters, pixel size, corner and size (to ``tol`` pixel)."""
    if (a.samples, a.lines) != (b.samples, b.lines):
        return False
    res = a.resolution
    if abs(a.resolution - b.resolution) > tol * res:
        return False
    if abs(a.ulx - b.ulx) > tol * res or abs(a.uly - b.uly) > tol * res:
        return False
    try:
        return a.crs.equals(b.crs)
    except Exception:  # a CRS that pyproj cannot compare: trust the numbers
        return True


def describe_grid(g: MapGrid) -> str:
    """One line: size, resolution and corner of a grid."""
    return (f"{g.samples} x {g.lines} px at {g.resolution:.6g} m, upper-left corner "
            f"({g.ulx:.6g}, {g.uly:.6g})")


@dataclass
class ViewerData:
    """Everything loaded once per input, shared by all sessions (read-only after load).

    ``projector`` is None when the cube cannot be projected (then ``messages`` says why);
    ``grid`` is the comparison grid: the reference product's when there is one.
    """

    cube_path: Path | None
    projector: Projector | None
    grid: MapGrid | None
    reference: Reference | None
    raw: np.ndarray | None
    footprint: Any = None
    image_footprint: Any = None
    messages: list[str] = field(default_factory=list)
    title: str = "csm2map viewer"
    demo: bool = False
    #: First viewports already computed, shared by sessions: (settings, viewport) -> result.
    first_views: dict[Any, ViewportResult] = field(default_factory=dict, repr=False)
    #: Whole products already computed, shared by sessions: (settings, tolerance) -> result.
    whole_products: dict[Any, ViewportResult] = field(default_factory=dict, repr=False)

    @property
    def has_footprint(self) -> bool:
        """True when the cube carries a footprint polygon to draw."""
        return self.footprint is not None and not self.footprint.is_empty

    @classmethod
    def load(cls, cube: str | Path | Cam2MapParameters | None,
             isis: str | Path | None = None, *, reference: str = "isis",
             **projector_kwargs: Any) -> ViewerData:
        """Load a cube (and an ISIS product) for the viewer; never raises for bad input.

        ``cube`` is a path (then ``projector_kwargs`` go to ``Projector.from_cube``:
        map_file, pixres, isd, kernels, settings, ...) or the Cam2MapParameters of a
        csm2map call. ``reference="dense-exact"`` compares with csm2map's own dense exact
        projection (the demo). Problems end up in ``messages`` (one line each).
        """
        from csm2map_core.job.params import Cam2MapParameters
        from csm2map_core.job.pipeline import Projector

        messages: list[str] = []
        projector = None
        params = cube if isinstance(cube, Cam2MapParameters) else None
        cube_path = params.input if params else (Path(cube) if cube is not None else None)
        if cube_path is not None:
            try:
                projector = (Projector.from_params(params) if params is not None
                             else Projector.from_cube(cube_path, **projector_kwargs))
                # Many windows of one cube: decode each band once, not per viewport.
                projector = projector.with_input_cache()
            except Csm2MapError as exc:
                messages.append(f"csm2map cannot project {cube_path.name}: {exc}")
            except Exception as exc:  # unexpected: still show what we can
                log.exception("Projector.from_cube(%s) failed", cube_path)
                messages.append(f"csm2map failed on {cube_path.name}: "
                                f"{type(exc).__name__}: {exc}")
        raw = _read_raw(projector, cube_path, messages)

        ref = None
        if isis is not None:
            ref = _load_isis(Path(isis), messages)
        elif reference == "dense-exact" and projector is not None:
            ref = _dense_exact(projector, messages)

        grid = projector.grid if projector is not None else None
        if ref is not None:
            if grid is not None and not grids_match(grid, ref.grid):
                messages.append(
                    f"The {ref.name} product is on another grid ({describe_grid(ref.grid)}) "
                    f"than csm2map's ({describe_grid(grid)}): comparing csm2map on the "
                    f"{ref.name} product's grid.")
            if projector is not None:
                projector = projector.with_grid(ref.grid)
            grid = ref.grid
        elif isis is None and projector is not None and reference == "isis":
            messages.append("No ISIS product given (--isis ISIS.cub): the ISIS, difference, "
                            "mask and A/B panes are left out; the rest works.")

        footprint = image_footprint = None
        if projector is not None:
            footprint, image_footprint = _footprints(projector, messages)
        title = f"csm2map viewer: {cube_path.name}" if cube_path else "csm2map viewer"
        return cls(cube_path, projector, grid, ref, raw, footprint, image_footprint,
                   messages, title)


def _read_raw(projector: Projector | None, cube_path: Path | None,
              messages: list[str]) -> np.ndarray | None:
    """The first band of the cube, float32 DN with NaN at special pixels."""
    if cube_path is None:
        return None
    try:
        if projector is not None:
            cube = projector.cube
        else:
            from csm2map_core.cube.reader import open_cube

            cube = open_cube(cube_path)
        values = cube.read()
        values = values[0] if isinstance(values, tuple) else values
        values = np.asarray(values, dtype=np.float32)
        return values[0] if values.ndim == 3 else values
    except Exception as exc:
        messages.append(f"Cannot read the pixels of {cube_path.name} for the raw pane: {exc}")
        return None


def _load_isis(path: Path, messages: list[str]) -> Reference | None:
    from csm2map_core.compare.comparison import load_isis_product

    try:
        p, grid = load_isis_product(path)
    except Exception as exc:
        messages.append(f"Cannot read the ISIS product {path.name}: {exc}")
        return None
    return Reference(np.asarray(p.values, dtype=np.float32), grid, "ISIS",
                     f"ISIS cam2map product {path.name}", special=p.special,
                     saturation=p.saturation)


def _dense_exact(projector: Projector, messages: list[str]) -> Reference | None:
    try:
        dense = projector.with_settings(dense=True, warp="exact").project()
    except Exception as exc:
        messages.append(f"Cannot compute the dense exact reference: {exc}")
        return None
    messages.append("Demo: no ISIS product exists for this cube, so the reference is "
                    "csm2map's own dense, exact projection (every pixel through the sensor "
                    "model, no coarse grid); differences show the coarse-grid error.")
    return Reference(projector.as_data(dense), dense.grid,
                     "Dense exact (reference)", "csm2map dense exact projection",
                     special=None)


def _footprints(projector: Projector, messages: list[str]) -> tuple[Any, Any]:
    """The footprint polygon in map x/y and, through the sensor model, in the raw image
    (shapely geometry in CSM (sample, line)); (None, None) when the cube has none."""
    try:
        fp = projector.footprint_map()
    except Exception as exc:
        messages.append(f"Footprint overlay off: the footprint cannot be read ({exc}).")
        return None, None
    if fp is None or fp.is_empty:
        messages.append("Footprint overlay off: the cube has no footprint polygon "
                        "(run ISIS footprintinit on it to add one).")
        return None, None
    return fp, _image_footprint(projector, fp)


def _image_footprint(projector: Projector, fp: Any) -> list[np.ndarray]:
    """The map footprint's rings taken into the raw image with ``map_to_image``:
    polylines of CSM (sample, line), broken where a ring point sees no image."""
    pieces: list[np.ndarray] = []
    for ring in geometry_rings(fp):
        line, sample = projector.map_to_image(ring[:, 0], ring[:, 1])
        pieces.extend(split_at_nan(np.asarray(sample, float), np.asarray(line, float)))
    return pieces
