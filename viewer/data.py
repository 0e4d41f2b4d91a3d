"""What the viewer shows, loaded without any GUI: the inputs, shared by every session.

:class:`ViewerData` holds the projector on the comparison grid, the reference product
(the ISIS cam2map cube, or in the demo the dense exact projection), the raw cube band,
footprints, the messages about what could not be loaded, and the whole csm2map products
already built (``viewer.product``), one per settings. Nothing here projects, resamples
or compares on its own: the engine does (``Projector``, ``iter_blocks``,
``classify_pixels``, ``compare_arrays``).
"""

from __future__ import annotations

import dataclasses
import logging
import os
import threading
import time
from collections import OrderedDict
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from csm2map_core.cube import special as sp
from csm2map_core.errors import Csm2MapError

from .aggregate import mean_pyramid
from .geometry import geometry_rings, split_at_nan
from .product import SATURATED, STRETCH_SAMPLE, ProductCache, build_product
from .stretch import Stretch, compute_stretch

if TYPE_CHECKING:
    from csm2map_core.grid.map_grid import MapGrid
    from csm2map_core.job.params import Cam2MapParameters
    from csm2map_core.job.pipeline import Projector

__all__ = ["Reference", "RawImage", "ViewerData", "ProductJob", "same_grid",
           "PRODUCT_MEMORY", "SYNC_PIXELS"]

log = logging.getLogger(__name__)


def _physical_memory() -> int:
    """The machine's memory in bytes (8 GiB where the system does not say)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, OSError, ValueError):  # AttributeError: no sysconf (Windows)
        return 8 << 30


#: Bytes a whole product holds per grid pixel: csm2map's values and classes (5), with a
#: reference the difference and flags (5 more), and their pyramids (a third on top);
#: the CTX product (87.6 Mpx, with a reference) measured 1139 MB.
PRODUCT_BYTES_PER_PX = {False: 7, True: 14}
#: Memory the whole products of one input may hold together: 4 GiB, or a quarter of
#: the machine's memory where that is less. A product that does not fit is shown live
#: only (zoomed-out views then are previews, and say so).
PRODUCT_MEMORY = min(4 << 30, _physical_memory() // 4)
#: Products up to this many pixels are built before the first view is shown (a second
#: or less); larger ones in the background while the first views are computed live.
SYNC_PIXELS = 4_000_000
#: Whole products kept per input at most (the current settings and the previous one,
#: so that toggling back is instant), as far as PRODUCT_MEMORY holds them.
PRODUCTS_KEPT = 2
_INTEGER_TYPES = ("UnsignedByte", "SignedWord", "UnsignedWord")


def dn_format(pixel_type: str | None, base: float = 0.0, multiplier: float = 1.0) -> str:
    """Format of stored DNs: integers for unscaled integer cubes, else 3 decimals."""
    integer = (pixel_type in _INTEGER_TYPES and multiplier == 1.0
               and float(base).is_integer())
    return ".0f" if integer else ".3f"


@dataclass(frozen=True)
class Reference:
    """The product csm2map is compared with, on ``grid`` (lines x samples).

    ``values`` float32 DN with NaN at special pixels; ``special`` the classes of
    csm2map_core.cube.special (None: NaN means no data); ``saturation`` the DNs that
    Lrs/Lis and His/Hrs stand for (see csm2map_core.compare); ``name`` how the panes call
    it; ``dn_format`` how its DNs print (integers for an integer cube).
    """

    values: np.ndarray
    grid: MapGrid
    name: str
    description: str
    special: np.ndarray | None = None
    saturation: tuple[float, float] | None = None
    dn_format: str = ".3f"

    @cached_property
    def dn(self) -> np.ndarray:
        """The values with saturated pixels at their saturation DN (as compared)."""
        if self.special is None or self.saturation is None:
            return self.values
        out = self.values.copy()
        out[(self.special == sp.LRS) | (self.special == sp.LIS)] = self.saturation[0]
        out[(self.special == sp.HIS) | (self.special == sp.HRS)] = self.saturation[1]
        return out

    @cached_property
    def levels(self) -> list[np.ndarray]:
        """Mean pyramid of ``dn`` (level 0: the pixels)."""
        return mean_pyramid(self.dn)

    def valid_sample(self, limit: int = 4_000_000) -> np.ndarray:
        """Values of non-special pixels (every n-th of a large product)."""
        step = max(1, -(-self.values.size // limit))
        v = self.values.reshape(-1)[::step]
        return v[np.isfinite(v)]

    def class_name(self, row: int, col: int) -> str:
        """ISIS's name of the pixel's class ("Valid", "Null", "Hrs", ...)."""
        if self.special is None:
            return "Valid" if np.isfinite(self.values[row, col]) else "Null"
        return sp.CLASS_NAMES[int(self.special[row, col])]


@dataclass
class RawImage:
    """The cube's first band: ``values`` float32 DN (NaN at Null, saturated pixels at
    the pixel type's extremes), ``special`` the classes, and how its DNs print;
    ``levels`` its mean pyramid for the raw pane."""

    values: np.ndarray
    special: np.ndarray | None
    dn_format: str = ".3f"
    _stretches: dict[str, Stretch] = field(default_factory=dict, repr=False)

    @cached_property
    def levels(self) -> list[np.ndarray]:
        return mean_pyramid(self.values)

    def stretch(self, mode: str) -> Stretch:
        """The raw pane's stretch of the valid pixels (every n-th of a large cube), once
        per mode for all sessions."""
        if mode not in self._stretches:
            ok = self.values if self.special is None else self.values[self.special == sp.VALID]
            step = max(1, ok.size // STRETCH_SAMPLE)
            self._stretches[mode] = compute_stretch(ok.reshape(-1)[::step], mode)
        return self._stretches[mode]

    def class_name(self, line: int, sample: int) -> str:
        if self.special is None:
            return "Valid"
        return sp.CLASS_NAMES[int(self.special[line, sample])]


@dataclass
class ProductJob:
    """A whole product being built (or built): ``future`` gives the ProductCache."""

    future: Future
    started: float = field(default_factory=time.perf_counter)
    progress: float = 0.0

    def ready(self) -> ProductCache | None:
        """The product when it is built (None while building or when it failed)."""
        if not self.future.done() or self.future.exception() is not None:
            return None
        return self.future.result()

    def eta_s(self) -> float | None:
        """Seconds left, from the progress so far."""
        if self.progress <= 0.02:
            return None
        spent = time.perf_counter() - self.started
        return spent * (1.0 - self.progress) / self.progress


def same_grid(a: MapGrid, b: MapGrid) -> bool:
    """True when ``csm2map-compare`` would call the two grids identical."""
    from csm2map_core.compare.products import match_grids
    from csm2map_core.errors import GridError

    try:
        return match_grids(a, b).identical
    except GridError:
        return False


@dataclass
class ViewerData:
    """Everything loaded once per input, shared by all sessions.

    ``projector`` is None when the cube cannot be projected (then ``messages`` says why);
    ``grid`` is the comparison grid: the reference product's when there is one.
    ``messages`` are warnings shown on the page; ``notes`` quiet facts (which grid).
    """

    cube_path: Path | None
    projector: Projector | None
    grid: MapGrid | None
    reference: Reference | None
    raw: RawImage | None
    footprint: Any = None
    image_footprint: Any = None
    messages: list[str] = field(default_factory=list)
    title: str = "csm2map viewer"
    demo: bool = False
    notes: list[str] = field(default_factory=list)
    #: "read" (the cube's Polygon blob), "computed" (as footprintinit would) or None
    footprint_source: str | None = None
    #: Whole products by settings, the latest last (see :meth:`product_job`).
    products: OrderedDict = field(default_factory=OrderedDict, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)
    _builder: ThreadPoolExecutor | None = field(default=None, repr=False)

    @property
    def has_footprint(self) -> bool:
        """True when there is a footprint polygon (read or computed) to draw."""
        return self.footprint is not None and not self.footprint.is_empty

    @property
    def product_bytes(self) -> int:
        """Memory one whole product of this grid holds (estimate, bytes)."""
        g = self.grid
        if g is None:
            return 0
        return g.samples * g.lines * PRODUCT_BYTES_PER_PX[self.reference is not None]

    @property
    def holds_products(self) -> bool:
        """True when a whole product fits in ``PRODUCT_MEMORY``."""
        return self.grid is not None and self.product_bytes <= PRODUCT_MEMORY

    @property
    def products_kept(self) -> int:
        """How many whole products are kept: ``PRODUCTS_KEPT`` as far as
        ``PRODUCT_MEMORY`` holds them, at least the current one."""
        return max(1, min(PRODUCTS_KEPT, PRODUCT_MEMORY // max(self.product_bytes, 1)))

    def product_job(self, projector: Projector) -> ProductJob | None:
        """The whole product of ``projector``'s settings: built now for a small product,
        in the background otherwise; None when products are too large to hold."""
        if self.grid is None or not self.holds_products:
            return None
        key = projector.params
        with self._lock:
            job = self.products.get(key)
            if job is not None:
                self.products.move_to_end(key)
                return job
            sync = self.grid.samples * self.grid.lines <= SYNC_PIXELS
            job = ProductJob(Future())

            def build() -> None:
                def progress(f: float) -> None:
                    job.progress = f

                try:
                    job.future.set_result(build_product(projector, self.reference, progress))
                except BaseException as exc:  # noqa: BLE001 - the sessions say it failed
                    log.warning("whole product failed: %s", exc)
                    job.future.set_exception(exc)

            self.products[key] = job
            while len(self.products) > self.products_kept:
                self.products.popitem(last=False)
            if not sync:
                if self._builder is None:
                    self._builder = ThreadPoolExecutor(1, thread_name_prefix="csm2map-product")
                self._builder.submit(build)
        if sync:
            build()
        return job

    @classmethod
    def load(cls, cube: str | Path | Cam2MapParameters | None,
             isis: str | Path | None = None, *, reference: str = "isis",
             **projector_kwargs: Any) -> ViewerData:
        """Load a cube (and an ISIS product) for the viewer; never raises for bad input.

        ``cube`` is a path (then ``projector_kwargs`` go to ``Projector.from_cube``:
        map_file, pixres, isd, kernels, settings, ...) or the Cam2MapParameters of a
        csm2map call. Without a map, an ISIS product's grid is used (as cam2map's
        ``matchmap=yes``; ``notes`` says so). ``reference="dense-exact"`` compares with
        csm2map's own dense exact projection (the demo). Problems end up in
        ``messages`` (one line each).
        """
        from csm2map_core.job.params import Cam2MapParameters
        from csm2map_core.job.pipeline import Projector

        messages: list[str] = []
        notes: list[str] = []
        params = cube if isinstance(cube, Cam2MapParameters) else None
        cube_path = params.input if params else (Path(cube) if cube is not None else None)
        ref = _load_isis(Path(isis), messages) if isis is not None else None
        if ref is not None and cube_path is not None:
            # No map given: the ISIS product's grid, as cam2map's matchmap=yes.
            if params is not None and params.map_file is None:
                params = dataclasses.replace(params, map_file=Path(isis), matchmap=True)
                notes.append(f"Grid: the ISIS product's ({Path(isis).name}; no map= given, "
                             "so as matchmap=yes).")
            elif params is None and projector_kwargs.get("map_file") is None:
                projector_kwargs = {**projector_kwargs, "map_file": Path(isis),
                                    "matchmap": True}
                notes.append(f"Grid: the ISIS product's ({Path(isis).name}; no map= given, "
                             "so as matchmap=yes).")
        projector = None
        if cube_path is not None:
            try:
                projector = (Projector.from_params(params) if params is not None
                             else Projector.from_cube(cube_path, **projector_kwargs))
                # Many windows of one cube: decode each band once, not per view.
                projector = projector.with_input_cache()
            except Csm2MapError as exc:
                messages.append(f"csm2map cannot project {cube_path.name}: {exc}")
            except Exception as exc:  # unexpected: still show what we can
                log.exception("Projector.from_cube(%s) failed", cube_path)
                messages.append(f"csm2map failed on {cube_path.name}: "
                                f"{type(exc).__name__}: {exc}")
        raw = _read_raw(projector, cube_path, messages)
        if ref is None and isis is None and reference == "dense-exact" and projector:
            ref = _dense_exact(projector, messages)

        grid = projector.grid if projector is not None else None
        if ref is not None:
            if grid is not None and not same_grid(ref.grid, grid):
                messages.append(
                    f"The {ref.name} product is on another grid ({ref.grid.describe()}) "
                    f"than csm2map's ({grid.describe()}): comparing csm2map on the "
                    f"{ref.name} product's grid.")
            if projector is not None:
                projector = projector.with_grid(ref.grid)
            grid = ref.grid
        elif isis is None and projector is not None and reference == "isis":
            messages.append("No ISIS product given (--isis ISIS.cub): the ISIS, difference, "
                            "mask and A/B panes are left out; the rest works.")

        footprint = image_footprint = footprint_source = None
        if projector is not None:
            footprint, image_footprint, footprint_source = _footprints(projector, messages,
                                                                       notes)
        title = f"csm2map viewer: {cube_path.name}" if cube_path else "csm2map viewer"
        return cls(cube_path, projector, grid, ref, raw, footprint, image_footprint,
                   messages, title, notes=notes, footprint_source=footprint_source)


def _read_raw(projector: Projector | None, cube_path: Path | None,
              messages: list[str]) -> RawImage | None:
    """The first band of the cube, float32 DN with NaN at special pixels."""
    if cube_path is None:
        return None
    try:
        if projector is not None:
            cube = projector.cube
        else:
            from csm2map_core.cube.reader import open_cube

            cube = open_cube(cube_path)
        values, special = cube.read(1)
        if projector is not None and projector.input_cache is not None:
            projector.input_cache.setdefault(1, (values, special))  # decoded once
        ends = sp.saturation_values(cube.pixel_type, cube.base, cube.multiplier)
        if ends is not None and np.isin(special, SATURATED).any():
            # The raw pane shows DNs as stored: a saturated pixel is its extreme.
            values = values.copy()
            values[(special == sp.LRS) | (special == sp.LIS)] = ends[0]
            values[(special == sp.HIS) | (special == sp.HRS)] = ends[1]
        return RawImage(values, special, dn_format(cube.pixel_type, cube.base, cube.multiplier))
    except Exception as exc:  # noqa: BLE001 - the page opens whatever fails, and says it
        messages.append(f"Cannot read the pixels of {cube_path.name} for the raw pane: {exc}")
        return None


def _load_isis(path: Path, messages: list[str]) -> Reference | None:
    from csm2map_core.compare.comparison import load_isis_product
    from csm2map_core.cube.reader import open_cube

    try:
        p = load_isis_product(path)
        cube = open_cube(path)
    except Exception as exc:  # noqa: BLE001 - the page opens whatever fails, and says it
        messages.append(f"Cannot read the ISIS product {path.name}: {exc}")
        return None
    return Reference(np.asarray(p.values, dtype=np.float32), p.grid, "ISIS",
                     f"ISIS cam2map product {path.name}", special=p.special,
                     saturation=p.saturation,
                     dn_format=dn_format(cube.pixel_type, cube.base, cube.multiplier))


def _dense_exact(projector: Projector, messages: list[str]) -> Reference | None:
    try:
        dense = projector.with_params(dense=True, warp="exact").project()
    except Exception as exc:  # noqa: BLE001 - the page opens whatever fails, and says it
        messages.append(f"Cannot compute the dense exact reference: {exc}")
        return None
    messages.append("Demo: no ISIS product exists for this cube, so the reference is "
                    "csm2map's own dense, exact projection (every pixel through the sensor "
                    "model, no coarse grid); differences show the coarse-grid error.")
    return Reference(projector.as_data(dense), dense.grid,
                     "Dense exact (reference)", "csm2map dense exact projection",
                     special=None)


def _footprints(projector: Projector, messages: list[str], notes: list[str]
                ) -> tuple[Any, Any, str | None]:
    """The footprint polygon in map x/y and, through the sensor model, in the raw image
    (shapely geometry in CSM (sample, line)), and where it comes from ("read" from the
    cube's Polygon blob or "computed" as footprintinit would); (None, None, None) when
    there is none."""
    try:
        fp = projector.footprint_map()
        source = projector.footprint_source
    except Exception as exc:  # noqa: BLE001 - the page opens whatever fails, and says it
        messages.append(f"Footprint overlay off: the footprint cannot be read or "
                        f"computed ({exc}).")
        return None, None, None
    if fp.is_empty:
        messages.append("Footprint overlay off: the footprint polygon is empty.")
        return None, None, None
    if source == "computed":
        notes.append("Footprint: computed by csm2map as ISIS footprintinit would, not read "
                     "(the cube has no Polygon blob; isistools footprintinit writes one).")
    return fp, _image_footprint(projector, fp), source


def _image_footprint(projector: Projector, fp: Any) -> list[np.ndarray]:
    """The map footprint's rings taken into the raw image with ``map_to_image``:
    polylines of CSM (sample, line), broken where a ring point sees no image."""
    pieces: list[np.ndarray] = []
    for ring in geometry_rings(fp):
        line, sample = projector.map_to_image(ring[:, 0], ring[:, 1])
        pieces.extend(split_at_nan(np.asarray(sample, float), np.asarray(line, float)))
    return pieces
