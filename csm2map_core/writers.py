"""GeoTIFF and Cloud-Optimized GeoTIFF output, tile by tile, committed atomically.

Rasters are float32 (by default), tiled, deflate-compressed, with NaN as nodata and a
pixel-is-area geotransform ``(ULX, res, 0, ULY, 0, -res)`` in map metres (docs/conventions.md,
"Map grids").
Deflate runs at level 1 with the floating-point predictor by default: on a CTX-sized
float32 product level 6 cost 45 % more CPU for 0.5 % less size, while the predictor saves
13 % at no cost. GeoTIFF keys hold the CRS as WKT1 (an IAU code is not stored there but
PROJ identifies it again); the full WKT2, with its IAU identifier, is kept in the
``CRS_WKT2`` metadata item, and the CRS's remarks in ``CRS_NOTE`` (for an ISIS projection
PROJ has no equal of, a local CRS whose remark says so).
The Mapping group goes to a PVL sidecar beside the raster (``out.tif`` -> ``out.pvl``),
printed by :func:`csm2map_core.projection.mapfile.format_mapping` and closed with ``End`` so that it
is also a valid ISIS map file.

Everything is first written under a hidden temporary name in the target folder and
renamed on success, so a failure (or Ctrl-C) never leaves a partial product. A COG is
written as a tiled GeoTIFF first and then copied through GDAL's COG driver (which can
only create from a finished dataset), adding overviews.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Mapping, Sequence
from os import PathLike
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from ._version import __version__
from .errors import OutputError
from .timing import stage

__all__ = ["GeoTiffBlockWriter", "write_geotiff", "sidecar_path", "check_output_path",
           "provenance_group",
           "temporaries"]

log = logging.getLogger(__name__)

_COMPRESSIONS = {"deflate", "lzw", "zstd", "none"}


def sidecar_path(path: str | PathLike[str]) -> Path:
    """The PVL sidecar of a raster: the same name with the suffix ``.pvl``."""
    return Path(path).with_suffix(".pvl")


def check_output_path(path: str | PathLike[str]) -> Path:
    """Raise :class:`OutputError` unless ``path`` can be created: its folder exists, it is
    not a folder itself, and its sidecar would not be the raster itself."""
    path = Path(path)
    if not path.parent.is_dir():
        raise OutputError(f"{path}: folder {path.parent} does not exist; create it first")
    if path.is_dir():
        raise OutputError(f"{path}: is a folder; give a file name such as {path / 'out.tif'}")
    if path.suffix.lower() == ".pvl":
        raise OutputError(f"{path}: a raster cannot end in .pvl (the sidecar's name); use .tif")
    if not os.access(path.parent, os.W_OK):
        raise OutputError(f"{path}: folder {path.parent} is not writable")
    return path


def _temporary(path: Path, tag: str) -> Path:
    return path.with_name(f".{path.name}.{tag}{os.getpid()}.tmp")


def temporaries(path: str | PathLike[str]) -> list[Path]:
    """The temporaries that writes of ``path`` left behind when their process was killed
    (ours, the cube writer's and the job's scratch arrays all start ``.NAME.`` and end in
    ``.tmp``; GDAL may add ``.aux.xml``)."""
    import glob

    path = Path(path)
    return sorted(path.parent.glob(f".{glob.escape(path.name)}.*.tmp*"))


def _affine(transform: Any) -> Any:
    from affine import Affine

    if isinstance(transform, Affine):
        return transform
    t = tuple(float(v) for v in transform)
    if len(t) != 6:
        raise OutputError(f"transform {transform!r}: need an Affine or 6 GDAL coefficients")
    return Affine.from_gdal(*t)


def _rasterio_crs(crs: Any) -> Any:
    from rasterio.crs import CRS

    if crs is None or isinstance(crs, CRS):
        return crs
    if hasattr(crs, "to_wkt"):            # pyproj.CRS
        return CRS.from_wkt(crs.to_wkt())
    return CRS.from_user_input(crs)


class GeoTiffBlockWriter:
    """Write a GeoTIFF (or COG) window by window; commit on a clean exit.

    Use as a context manager::

        with GeoTiffBlockWriter("out.tif", width=w, height=h, transform=t, crs=c,
                                mapping=m) as out:
            for row0, col0, block in blocks:
                out.write(row0, col0, block)

    On leaving the block normally the file is finished (converted to a COG when
    ``cog=True``), the ``.pvl`` sidecar written, and both are renamed into place. When
    the block raises, the temporaries are removed and the exception propagates.
    Failures of the writing itself raise :class:`OutputError`.

    Parameters
    ----------
    path
        Output file; its folder must exist.
    width, height, count
        Size in pixels (samples, lines) and number of bands.
    transform
        ``affine.Affine`` or GDAL's 6 coefficients ``(ULX, res, 0, ULY, 0, -res)``, map
        metres, pixel-is-area (the outer corner of the first pixel).
    crs
        ``pyproj.CRS``, ``rasterio.crs.CRS`` or anything rasterio accepts.
    mapping
        The ISIS Mapping group for the sidecar (None: no sidecar).
    notes
        One-line notes for the sidecar, written as PVL comments above the group (e.g.
        which default map a job used and why).
    metadata
        Provenance items (job.provenance): GeoTIFF metadata, and the sidecar's
        ``Csm2mapProvenance`` group.
    tile
        GeoTIFF tile size in pixels (a multiple of 16).
    compress
        ``deflate`` (default), ``lzw``, ``zstd`` or ``none``.
    level
        Compression level (None: 1 for deflate and zstd, the fastest).
    predictor
        TIFF predictor: 3 (floating point, default for float data), 2 (integers), 1 (none,
        the default with ZSTD).
    cog
        Write a Cloud-Optimized GeoTIFF with overviews.
    nodata
        Nodata value (NaN by default).
    dtype
        numpy dtype name of the pixels (float32 by default).
    threads
        Compression threads for GDAL (None: all cores).
    """

    def __init__(
        self,
        path: str | PathLike[str],
        *,
        width: int,
        height: int,
        count: int = 1,
        transform: Any,
        crs: Any,
        mapping: Mapping[str, Any] | None = None,
        metadata: Mapping[str, str] | None = None,
        tile: int = 512,
        compress: str = "deflate",
        cog: bool = False,
        nodata: float = math.nan,
        dtype: str = "float32",
        threads: int | None = None,
        level: int | None = None,
        predictor: int | None = None,
        notes: Sequence[str] = (),
    ) -> None:
        self.path = Path(path)
        self.width, self.height, self.count = int(width), int(height), int(count)
        if self.width < 1 or self.height < 1 or self.count < 1:
            raise OutputError(f"{self.path}: empty raster {width}x{height}x{count}; "
                              "the output grid has no pixels")
        if tile < 16 or tile % 16:
            raise OutputError(f"{self.path}: tile={tile} must be a multiple of 16")
        compress = str(compress).lower()
        if compress not in _COMPRESSIONS:
            raise OutputError(f"{self.path}: compress={compress!r} is not one of "
                              f"{sorted(_COMPRESSIONS)}")
        self.transform = _affine(transform)
        self.crs = crs
        self.mapping = mapping
        self.metadata = dict(metadata or {})
        self.notes = tuple(notes)
        self.tile = int(tile)
        self.compress = compress
        self.cog = bool(cog)
        self.nodata = nodata
        self.dtype = np.dtype(dtype)
        self.threads = "ALL_CPUS" if threads is None else str(int(threads))
        self.level = 1 if level is None else int(level)
        if predictor is None:
            # ZSTD is the fast choice: its predictor would triple the write time for 14 %
            # smaller files (measured on the CTX job), so it goes without one.
            predictor = 1 if compress == "zstd" else (3 if self.dtype.kind == "f" else 2)
        self.predictor = int(predictor)
        self._ds: Any = None
        self._tmp = _temporary(self.path, "part")
        self._tmp_cog = _temporary(self.path, "cog")
        self._tmp_side = _temporary(sidecar_path(self.path), "part")

    # -- life cycle --------------------------------------------------------------------

    def __enter__(self) -> GeoTiffBlockWriter:
        self.open()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.abort()

    def _compression(self, compress: str, level: int) -> dict[str, Any]:
        if compress == "none":
            return {}
        options: dict[str, Any] = {"compress": compress, "predictor": self.predictor}
        if compress == "deflate":
            options["zlevel"] = level
        elif compress == "zstd":
            options["zstd_level"] = level
        return options

    def _profile(self) -> dict[str, Any]:
        profile: dict[str, Any] = {
            "driver": "GTiff", "width": self.width, "height": self.height,
            "count": self.count, "dtype": self.dtype.name, "nodata": self.nodata,
            "transform": self.transform, "crs": _rasterio_crs(self.crs),
            "tiled": True, "blockxsize": self.tile, "blockysize": self.tile,
            "bigtiff": "IF_SAFER", "num_threads": self.threads, "interleave": "band",
        }
        if self.cog:
            # the COG copy compresses again: keep the intermediate cheap but lossless
            profile.update(self._compression("zstd", 1))
        else:
            profile.update(self._compression(self.compress, self.level))
        return profile

    def open(self) -> None:
        """Create the temporary file (done by ``with``)."""
        with stage("write"):
            self._open()

    def _open(self) -> None:
        import rasterio

        check_output_path(self.path)
        try:
            self._ds = rasterio.open(self._tmp, "w", **self._profile())
            tags = {"AREA_OR_POINT": "Area", "TIFFTAG_SOFTWARE": f"csm2map {__version__}"}
            if hasattr(self.crs, "to_wkt"):
                tags["CRS_WKT2"] = self.crs.to_wkt()
            if getattr(self.crs, "remarks", None):
                # GeoTIFF keys drop a CRS's remarks: e.g. why a projection PROJ lacks
                # has a local CRS only (docs/projections.md)
                tags["CRS_NOTE"] = self.crs.remarks
            self._ds.update_tags(**tags, **self.metadata)
        except (OSError, rasterio.errors.RasterioError) as exc:
            self.abort()
            raise OutputError(f"{self.path}: cannot create the GeoTIFF ({_short(exc)})") from None
        log.debug("writing %s via %s", self.path, self._tmp)

    def write(self, row0: int, col0: int, values: np.ndarray, band: int | None = None) -> None:
        """Write ``values`` with its first pixel at (row0, col0) of the raster.

        ``values`` is (rows, cols) for one band (``band``, 1-based, default 1) or
        (count, rows, cols) for all bands. It is cast to the raster's dtype.
        """
        import rasterio
        from rasterio.windows import Window

        if self._ds is None:
            raise OutputError(f"{self.path}: write() outside the writer's with-block")
        values = np.asarray(values)
        if values.ndim == 2:
            # as (1, rows, cols): given one band and a 2-D array, rasterio stacks a copy
            values = values[None]
            bands = [1 if band is None else int(band)]
        elif values.ndim == 3 and band is None and values.shape[0] == self.count:
            bands = list(range(1, self.count + 1))
        else:
            raise OutputError(f"{self.path}: tile of shape {values.shape} does not fit "
                              f"{self.count} band(s)")
        rows, cols = values.shape[1:]
        if (row0 < 0 or col0 < 0 or row0 + rows > self.height or col0 + cols > self.width):
            raise OutputError(f"{self.path}: tile {rows}x{cols} at ({row0}, {col0}) exceeds "
                              f"the {self.height}x{self.width} raster")
        try:
            with stage("write"):
                self._ds.write(values.astype(self.dtype, copy=False), bands,
                               window=Window(col0, row0, cols, rows))
        except (OSError, rasterio.errors.RasterioError) as exc:
            raise OutputError(f"{self.path}: writing failed ({_short(exc)})") from None

    def commit(self) -> Path:
        """Finish the file, write the sidecar and rename both into place."""
        with stage("write"):
            return self._commit()

    def _commit(self) -> Path:
        import rasterio

        try:
            self._ds.close()
            self._ds = None
            final = self._tmp
            if self.cog:
                self._make_cog()
                final = self._tmp_cog
            side = sidecar_path(self.path)
            if self.mapping is not None:
                self._tmp_side.write_text(_sidecar_text(self.mapping, self.notes,
                                                        self.metadata))
            os.replace(final, self.path)
            if self.mapping is not None:
                os.replace(self._tmp_side, side)
            else:
                side.unlink(missing_ok=True)   # a sidecar of an older product would lie
        except (OSError, rasterio.errors.RasterioError) as exc:
            self.abort()
            raise OutputError(f"{self.path}: cannot finish the file ({_short(exc)})") from None
        finally:
            for tmp in (self._tmp, self._tmp_cog, self._tmp_side):
                tmp.unlink(missing_ok=True)
        log.info("wrote %s (%dx%d, %d band(s)%s)", self.path, self.width, self.height,
                 self.count, ", COG" if self.cog else "")
        return self.path

    def abort(self) -> None:
        """Close and delete the temporaries (done by ``with`` on an exception)."""
        if self._ds is not None:
            try:
                self._ds.close()
            except Exception:
                log.debug("closing %s failed", self._tmp, exc_info=True)
            self._ds = None
        for tmp in (self._tmp, self._tmp_cog, self._tmp_side):
            tmp.unlink(missing_ok=True)
            Path(f"{tmp}.aux.xml").unlink(missing_ok=True)

    def _make_cog(self) -> None:
        from rasterio.shutil import copy

        options = {"blocksize": self.tile, "overviews": "AUTO", "bigtiff": "IF_SAFER",
                   "num_threads": self.threads,
                   # averages of data, not of NaN: GDAL skips nodata in overviews
                   "overview_resampling": "AVERAGE" if self.dtype.kind == "f" else "NEAREST"}
        comp = self._compression(self.compress, self.level)
        options["compress"] = comp.pop("compress", "NONE").upper()
        if "zlevel" in comp or "zstd_level" in comp:
            options["level"] = self.level
        if "predictor" in comp:
            options["predictor"] = "YES" if self.predictor > 1 else "NO"
        copy(self._tmp, self._tmp_cog, driver="COG", **options)


def _sidecar_text(mapping: Mapping[str, Any], notes: Sequence[str] = (),
                  metadata: Mapping[str, str] | None = None) -> str:
    from .projection.mapfile import format_mapping

    comments = "".join(f"/* {' '.join(note.replace('*/', '* /').split())} */\n"
                       for note in notes)
    text = comments + format_mapping(mapping)
    if metadata:
        text += provenance_group(metadata)
    return text + "End\n"


def provenance_group(metadata: Mapping[str, str]) -> str:
    """PVL text of the sidecar's provenance group (every value quoted text)."""
    width = max(len(k) for k in metadata)
    lines = ["Group = Csm2mapProvenance"]
    for key, value in metadata.items():
        text = str(value).replace('"', "'")
        lines.append(f"  {key.ljust(width)} = \"{text}\"")
    return "\n".join([*lines, "End_Group"]) + "\n"


def _short(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:300]


def write_geotiff(
    path: str | PathLike[str],
    values: np.ndarray,
    *,
    transform: Any,
    crs: Any,
    mapping: Mapping[str, Any] | None = None,
    tile: int = 512,
    compress: str = "deflate",
    cog: bool = False,
    nodata: float = math.nan,
    threads: int | None = None,
    level: int | None = None,
) -> Path:
    """Write a whole array as a GeoTIFF (see :class:`GeoTiffBlockWriter`).

    ``values`` is (lines, samples) or (bands, lines, samples); its dtype is kept
    (float32 output from the engine). Writes in strips of ``tile`` rows. Returns the
    path. Raises :class:`OutputError` when the file cannot be written (nothing is left
    behind).
    """
    values = np.asarray(values)
    if values.ndim not in (2, 3):
        raise OutputError(f"{path}: values of shape {values.shape}; expected 2-D or 3-D")
    stack = values[None] if values.ndim == 2 else values
    count, height, width = stack.shape
    with GeoTiffBlockWriter(path, width=width, height=height, count=count, transform=transform,
                           crs=crs, mapping=mapping, tile=tile, compress=compress, cog=cog,
                           nodata=nodata, dtype=values.dtype.name, threads=threads,
                           level=level) as out:
        for row0 in range(0, height, tile):
            out.write(row0, 0, stack[:, row0:row0 + tile])
    return Path(path)
