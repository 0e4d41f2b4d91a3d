"""What the viewer shows, loaded without any GUI: the inputs, shared by every session.

:class:`ViewerData` holds the projector on the comparison grid, the reference product
(the ISIS cam2map cube, or in the demo the dense exact projection), the raw cube band,
the footprint, the DEMs a page may choose, the messages about what could not be loaded,
and the store of whole csm2map products (``viewer.store``), shared by sessions. Nothing
here projects, resamples or compares on its own: the engine does (``Projector``,
``iter_blocks``, ``classify_pixels``, ``compare_arrays``).
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from csm2map_core.cube import special as sp
from csm2map_core.errors import Csm2MapError, OptionError

from .geometry import geometry_rings, split_at_nan
from .paths import AllowedFiles
from .product import SATURATED, CompareAs, build_product
from .reference import RawImage, Reference, dn_format
from .store import ProductJob, ProductStore

if TYPE_CHECKING:
    from csm2map_core.grid.map_grid import MapGrid
    from csm2map_core.job.params import Cam2MapParameters
    from csm2map_core.job.pipeline import Projector

__all__ = ["ViewerData", "same_grid", "PRODUCT_BYTES_PER_PX"]

log = logging.getLogger(__name__)

#: Bytes a whole product holds per grid pixel: csm2map's values and classes (5), with a
#: reference the difference and flags (5 more), and their pyramids (a third on top);
#: the CTX product (87.6 Mpx, with a reference) measured 1139 MB.
PRODUCT_BYTES_PER_PX = {False: 7, True: 14}


def same_grid(a: MapGrid, b: MapGrid) -> bool:
    """True when ``csm2map-compare`` would call the two grids identical."""
    return grid_report(a, b)[0]


def grid_report(reference: MapGrid, csm: MapGrid) -> tuple[bool, str]:
    """(identical, csm2map-compare's grid line) of csm2map's own grid against the
    reference's."""
    from csm2map_core.compare.products import match_grids
    from csm2map_core.errors import GridError

    try:
        match = match_grids(reference, csm)
    except GridError as exc:
        return False, str(exc)
    return match.identical, match.report


@dataclass
class ViewerData:
    """Everything loaded once per input, shared by all sessions.

    ``projector`` is None when the cube cannot be projected (then ``messages`` says why);
    ``grid`` is the comparison grid: the reference product's when there is one.
    ``messages`` are warnings shown on the page; ``notes`` quiet facts (which grid).
    ``footprint`` is the footprint polygon in map x/y and ``image_footprint`` its rings
    in the raw image; ``footprint_source`` says whether it was read from the cube's
    Polygon blob ("read") or computed from the camera as footprintinit would
    ("computed"). ``dems`` are the DEMs a page may offer; ``grid_check`` is
    csm2map-compare's grid line for csm2map's own grid against the reference's.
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
    dems: AllowedFiles = field(default_factory=AllowedFiles)
    grid_check: str = ""
    store: ProductStore | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.store is None:
            g = self.grid
            pixels = 0 if g is None else g.samples * g.lines
            self.store = ProductStore(pixels * PRODUCT_BYTES_PER_PX[self.reference is not None],
                                      pixels)

    @property
    def has_footprint(self) -> bool:
        """True when there is a footprint polygon (read or computed) to draw and clip to."""
        return self.footprint is not None and not self.footprint.is_empty

    @property
    def holds_products(self) -> bool:
        """True when a whole product fits in the store's budget."""
        return self.grid is not None and self.store.fits_one

    def compare_default(self) -> CompareAs:
        """Integer reference cubes are compared as stored (like for like), others as
        float32."""
        ref = self.reference
        return CompareAs.stored_like(ref) if ref is not None and ref.integer else CompareAs()

    def lease_product(self, projector: Projector, compare_as: CompareAs) -> ProductJob | None:
        """The whole product of ``projector``'s settings compared as ``compare_as``,
        leased from the store (give it back with ``store.release``); None when products
        are too large to hold."""
        if self.grid is None or not self.holds_products:
            return None
        key = (projector.params, compare_as)
        ref = self.reference
        return self.store.lease(key, lambda progress: build_product(
            projector, ref, compare_as, key, progress))

    @classmethod
    def load(cls, cube: str | Path | Cam2MapParameters | None,
             isis: str | Path | None = None, *, reference: str = "isis",
             dems: AllowedFiles | None = None, **projector_kwargs: Any) -> ViewerData:
        """Load a cube (and an ISIS product) for the viewer; never raises for bad input.

        ``cube`` is a path (then ``projector_kwargs`` go to ``Projector.from_cube``:
        map_file, pixres, isd, kernels, settings, ...) or the Cam2MapParameters of a
        csm2map call. Without a map, an ISIS product's grid is used (as cam2map's
        ``matchmap=yes``; ``notes`` says so). ``reference="dense-exact"`` compares with
        csm2map's own dense exact projection (the demo). ``dems``: the DEMs the page may
        offer. Problems end up in ``messages`` (one line each).
        """
        from csm2map_core.job.params import Cam2MapParameters

        messages: list[str] = []
        notes: list[str] = []
        params = cube if isinstance(cube, Cam2MapParameters) else None
        if params is None and cube is not None:
            try:
                params = Cam2MapParameters.from_options(cube, **projector_kwargs)
            except Csm2MapError as exc:
                messages.append(f"csm2map cannot project {Path(cube).name}: {exc}")
        cube_path = params.input if params else (Path(cube) if cube is not None else None)
        ref = _load_isis(Path(isis), messages) if isis is not None else None
        if ref is not None and params is not None and params.map_file is None:
            # No map given: the ISIS product's grid, as cam2map's matchmap=yes.
            params = dataclasses.replace(params, map_file=Path(isis), matchmap=True)
            notes.append(f"Grid: the ISIS product's ({Path(isis).name}; no map= given, "
                         "so as matchmap=yes).")
        projector = _projector(params, messages) if params is not None else None
        raw = _read_raw(projector, cube_path, messages)
        if ref is None and isis is None and reference == "dense-exact" and projector:
            ref = _dense_exact(projector, messages)

        grid = projector.grid if projector is not None else None
        check = ""
        if ref is not None:
            if grid is not None:
                identical, check = grid_report(ref.grid, grid)
                if not identical:
                    messages.append(
                        f"The {ref.name} product is on another grid than csm2map's ({check}): "
                        f"comparing csm2map on the {ref.name} product's grid.")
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
                   messages, title, notes=notes, dems=dems or AllowedFiles(),
                   grid_check=check, footprint_source=footprint_source)


def _projector(params: Cam2MapParameters, messages: list[str]) -> Projector | None:
    """The projector of ``params`` with the input decoded once; a clip to a footprint
    the cube lacks is dropped (and said), so that the other settings still work."""
    from csm2map_core.job.pipeline import Projector

    name = params.input.name
    try:
        try:
            projector = Projector.from_params(params)
        except OptionError as exc:
            if not params.clip_to_footprint:
                raise
            projector = Projector.from_params(dataclasses.replace(params,
                                                                  clip_to_footprint=False))
            messages.append(f"Clip to footprint is off: {exc}")
        # Many windows of one cube: decode each band once, not per view.
        return projector.with_input_cache()
    except Csm2MapError as exc:
        messages.append(f"csm2map cannot project {name}: {exc}")
    except Exception as exc:  # unexpected: still show what we can
        log.exception("Projector.from_params(%s) failed", params.input)
        messages.append(f"csm2map failed on {name}: {type(exc).__name__}: {exc}")
    return None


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

    try:
        p = load_isis_product(path)
    except Exception as exc:  # noqa: BLE001 - the page opens whatever fails, and says it
        messages.append(f"Cannot read the ISIS product {path.name}: {exc}")
        return None
    return Reference(np.asarray(p.values, dtype=np.float32), p.grid, "ISIS",
                     f"ISIS cam2map product {path.name}", special=p.special,
                     saturation=p.saturation,
                     dn_format=dn_format(p.pixel_type, p.base, p.multiplier),
                     pixel_type=p.pixel_type, base=p.base, multiplier=p.multiplier)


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
    if fp is None or fp.is_empty:
        messages.append("Footprint overlay off: the footprint polygon is empty.")
        return None, None, None
    if source == "computed":
        notes.append("Footprint: computed by csm2map as ISIS footprintinit would, not read "
                     "(the cube has no Polygon blob; isistools footprintinit writes one).")
    return fp, image_footprint(projector, fp), source


def image_footprint(projector: Projector, fp: Any) -> list[np.ndarray]:
    """The map footprint's rings taken into the raw image with ``map_to_image``:
    polylines of CSM (sample, line), broken where a ring point sees no image."""
    pieces: list[np.ndarray] = []
    for ring in geometry_rings(fp):
        line, sample = projector.map_to_image(ring[:, 0], ring[:, 1])
        pieces.extend(split_at_nan(np.asarray(sample, float), np.asarray(line, float)))
    return pieces
