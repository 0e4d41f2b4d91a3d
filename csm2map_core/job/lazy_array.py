"""The product as a lazy, georeferenced xarray object: ``csm2map_core.project(cube, ...)``.

The grid is built at once (cam2map's rules, as ``isistools csm2map`` builds it); the
pixels are a dask array whose chunks are output blocks, each one
:meth:`Projector.project` window, computed only when asked (``.compute()``,
``.rio.to_raster``, ``.to_zarr``, a plot). With the default chunks (the job's 2048-pixel
blocks) the values are bit for bit those the CLI writes, on any dask scheduler.

The graph carries a :class:`ProjectorSpec` (the parameters and the grid: a few KB that
pickle), not the projector: a worker process rebuilds the projector from it once and
keeps it for the next chunks (:func:`projector_for`), as stackstac ships its small
``RasterSpec`` rather than open datasets. In the process that built the array the
projector is already there, so the threaded scheduler rebuilds nothing.
"""

from __future__ import annotations

import operator
import os
import threading
from collections import OrderedDict
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._version import __version__
from ..cube import special as sp
from ..grid.map_grid import MapGrid
from ..grid.parallel import BLOCK
from .params import Cam2MapParameters
from .pipeline import Projector, project_block
from .provenance import provenance

if TYPE_CHECKING:
    import xarray

__all__ = ["project", "project_dataset", "ProjectorSpec", "projector_for"]

#: Projectors kept per process (each holds an open cube and a camera): enough for a
#: notebook that goes back and forth between a few cubes.
_KEEP = 8
_PROJECTORS: OrderedDict[str, Projector] = OrderedDict()
_LOCK = threading.Lock()


@dataclass(frozen=True)
class ProjectorSpec:
    """What a worker needs to rebuild a projector: the parameters (absolute paths), the
    output grid, and a token naming both (and the input file's size and time)."""

    params: Cam2MapParameters
    grid: MapGrid
    token: str


def projector_for(spec: ProjectorSpec, built: Projector | None = None) -> Projector:
    """The single-threaded block projector of ``spec``, built once per process (from
    ``built`` when the caller has the projector already)."""
    with _LOCK:
        projector = _PROJECTORS.get(spec.token)
        if projector is None:
            built = built or Projector.from_params(spec.params, grid=spec.grid)
            projector = built.with_params(jobs=1)
            _PROJECTORS[spec.token] = projector
        _PROJECTORS.move_to_end(spec.token)
        while len(_PROJECTORS) > _KEEP:
            _PROJECTORS.popitem(last=False)
        return projector


def _project_chunk(spec: ProjectorSpec, band: int, block: tuple[int, int, int, int]
                   ) -> tuple[np.ndarray, np.ndarray]:
    projector = projector_for(spec)
    projected = project_block(projector, band, block)
    return projector.as_data(projected)[None], projected.special[None]


def _spec(params: Cam2MapParameters, projector: Projector) -> ProjectorSpec:
    from dask.base import tokenize

    params = replace(params.resolved(), output=None, jobs=None, validate=False)
    grid = projector.grid
    stat = os.stat(params.input)
    token = tokenize(params, grid.ulx, grid.uly, grid.resolution, grid.samples, grid.lines,
                     sorted((k, str(v)) for k, v in grid.mapping.items()),
                     stat.st_size, stat.st_mtime_ns)
    spec = ProjectorSpec(params, grid, token)
    projector_for(spec, built=projector)
    return spec


def _splits(size: int, chunk: int) -> list[tuple[int, int]]:
    return [(start, min(chunk, size - start)) for start in range(0, size, chunk)]


def _chunk_shape(chunks: int | tuple[int, int] | None) -> tuple[int, int]:
    from ..errors import OptionError

    if chunks is None:
        return BLOCK, BLOCK
    lines, samples = (chunks, chunks) if isinstance(chunks, int) else tuple(chunks)
    if lines < 1 or samples < 1:
        raise OptionError(f"chunks={chunks!r}: chunks are at least 1 x 1 pixel")
    return int(lines), int(samples)


def _dask_arrays(spec: ProjectorSpec, bands: int, chunks: tuple[int, int]) -> dict[str, Any]:
    """``values`` and ``special`` arrays sharing one task per block."""
    import dask.array as da
    from dask.highlevelgraph import HighLevelGraph

    grid = spec.grid
    rows, cols = _splits(grid.lines, chunks[0]), _splits(grid.samples, chunks[1])
    blocks = f"csm2map-blocks-{spec.token}"
    tasks: dict[Any, Any] = {(blocks, b, i, j): (_project_chunk, spec, b + 1, (r0, c0, h, w))
             for b in range(bands) for i, (r0, h) in enumerate(rows)
             for j, (c0, w) in enumerate(cols)}
    shape = ((1,) * bands, tuple(h for _, h in rows), tuple(w for _, w in cols))
    arrays = {}
    for index, (name, dtype) in enumerate((("values", np.float32), ("special", np.uint8))):
        key = f"csm2map-{name}-{spec.token}"
        layer: dict[Any, Any] = {(key, *k[1:]): (operator.getitem, k, index) for k in tasks}
        graph = HighLevelGraph({blocks: tasks, key: layer}, {blocks: set(), key: {blocks}})
        arrays[name] = da.Array(graph, key, chunks=shape, dtype=dtype,
                                meta=np.empty((0, 0, 0), dtype))
    return arrays


def _attribute(value: Any) -> Any:
    """A Mapping keyword as a netCDF/Zarr/GDAL-safe attribute."""
    if isinstance(value, (bool, int, float, np.integer, np.floating)):
        return value
    return str(value)


def project_dataset(cube: str | os.PathLike[str], *, chunks: int | tuple[int, int] | None = None,
                    **params: Any) -> xarray.Dataset:
    """The csm2map product of ``cube`` as a lazy :class:`xarray.Dataset`: ``values``
    (float32, NaN where there is no data; saturated input pixels at the input type's
    extremes, as in the GeoTIFF) and ``special`` (uint8 pixel classes: 0 valid, 1 Null,
    2 Lrs, 3 Lis, 4 His, 5 Hrs), both ``(band, y, x)``.

    ``params`` are csm2map's parameters by cam2map's names or the CLI's (``map=``,
    ``pixres=``, ``resolution=``, ``defaultrange=``, ``interp=``, ``shape_model=``,
    ``clip_to_footprint=``, ``isd=``, ``state=``, ``kernels=``, ...; see
    :meth:`Cam2MapParameters.from_options`). ``chunks``: output block size, an int or
    (lines, samples); the default (the CLI's 2048-pixel blocks) gives the CLI's pixels bit
    for bit, other sizes agree to the coarse grid's precision (0.01 px).
    The grid is built now; no pixel is projected until the data are computed.
    """
    import rioxarray  # noqa: F401 - registers the .rio accessor
    import xarray as xr

    options = Cam2MapParameters.from_options(cube, **params)
    projector = Projector.from_params(options)
    spec = _spec(options, projector)
    grid = projector.grid
    bands = projector.cube.shape[0]
    arrays = _dask_arrays(spec, bands, _chunk_shape(chunks))
    x, y = grid.pixel_centres()
    mapping = {key: _attribute(value) for key, value in grid.mapping.items()}
    note = options.map_default()
    if note:  # which default map, and why (Cam2MapParameters.map_default)
        mapping = {"map_default": note, **mapping}
    dims = ("band", "y", "x")
    classes = sorted(sp.CLASS_NAMES)
    special_attrs = {"long_name": "ISIS special pixel class",
                     "flag_values": np.array(classes, np.uint8),
                     "flag_meanings": " ".join(sp.CLASS_NAMES[c].lower() for c in classes)}
    dataset = xr.Dataset(
        {"values": (dims, arrays["values"], {"long_name": Path(cube).stem, **mapping}),
         "special": (dims, arrays["special"], special_attrs)},
        coords={"band": np.arange(1, bands + 1), "y": y, "x": x},
        attrs={"source": str(options.input), "history": f"csm2map {__version__}", **mapping,
               **provenance(options, projector)},
    )
    dataset = dataset.rio.write_crs(grid.crs.to_wkt()).rio.write_transform(grid.transform)
    dataset["values"] = dataset["values"].rio.write_nodata(np.nan, encoded=False)
    return dataset


def project(cube: str | os.PathLike[str], *, chunks: int | tuple[int, int] | None = None,
            **params: Any) -> xarray.DataArray:
    """The csm2map product of ``cube`` as a lazy, georeferenced :class:`xarray.DataArray`
    ``(band, y, x)``: pixel-centre ``x``/``y`` in map metres, ``.rio.crs``,
    ``.rio.transform()``, NaN nodata, the Mapping group as attributes. The parameters
    are those of :func:`project_dataset`, whose ``special`` variable holds the pixel
    classes. For example::

        da = project("5165r.cub", map="sinusoidal.map", kernels=["ssiAddendum005.ti"])
        da.rio.to_raster("5165r.tif", tiled=True, compress="zstd")

    Without ``map=`` the default is the GNU-style call's: an equirectangular projection
    of the cube's target centred on the image (``projection=`` names another ISIS
    projection); ``map="sinusoidal.map"`` (or ``isis_style=True``) gives cam2map's own
    default, ISIS's sinusoidal template. The attribute ``map_default`` says which.
    """
    return project_dataset(cube, chunks=chunks, **params)["values"]
