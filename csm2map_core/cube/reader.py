"""Open ISIS cubes: label, pixels (windowed, memory-mapped), tables and blobs.

``open_cube(path)`` reads only the label; pixels are read on demand through a numpy
memmap over the pixel area, so a window touches only the tiles (or lines) it needs.

Pixel conventions: ``read`` takes 0-based, half-open line and sample ranges (numpy
order); the pixel at array index ``[i, j]`` is the ISIS pixel (sample j + 1, line i + 1)
whose centre is at CSM image coordinate (i + 0.5, j + 0.5). Bands are 1-based as in ISIS.
"""

from __future__ import annotations

import logging
import math
import re
from collections.abc import Mapping
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import (
    CubeError,
    LabelError,
    PixelDataMissingError,
    TableError,
    TruncatedCubeError,
)
from . import special as sp
from .label import (
    data_location,
    find_key,
    get_object,
    plain,
    read_label,
    require_float,
    require_int,
    require_str,
)
from .label_values import LabelModule
from .tables import (
    Table,
    alpha_cube_values,
    decode_text,
    find_object,
    list_objects,
    parse_footprint,
    read_blob,
    read_table,
    read_table_file,
)

__all__ = ["Cube", "open_cube", "Window"]

log = logging.getLogger(__name__)

Window = slice | tuple[int, int] | None


class Cube:
    """An open ISIS cube (use :func:`open_cube`).

    Attributes: ``path`` (the label file), ``data_path`` (the pixel file; the same for
    attached labels), ``label`` (the whole parsed label, cube.label_values),
    ``shape`` = (bands, lines, samples), ``pixel_type``, ``byte_order`` ('Lsb'|'Msb'),
    ``base``, ``multiplier``,
    ``format`` ('Tile'|'BandSequential'), ``tile_shape`` = (tile lines, tile samples)
    for Tile cubes (None for BandSequential), ``data_offset`` (0-based byte offset of
    the pixels in ``data_path``).
    """

    def __init__(self, path: Path, label: LabelModule, label_text: str,
                 table_files: Mapping[str, str | PathLike[str]] | None = None) -> None:
        self.path = path
        self.label = label
        self._label_text = label_text
        self._table_files = {str(k).lower(): Path(v) for k, v in (table_files or {}).items()}
        self._pixels_checked = False
        isis = get_object(label, "IsisCube")
        if isis is None:
            raise LabelError(f"{path}: no 'Object = IsisCube' in the label; not an ISIS3 cube")
        core = get_object(isis, "Core")
        if core is None:
            raise LabelError(f"{path}: no 'Object = Core' in IsisCube; not an ISIS3 cube")
        self._isis = isis
        dims = get_object(core, "Dimensions")
        pixels = get_object(core, "Pixels")
        if dims is None or pixels is None:
            raise LabelError(f"{path}: Core lacks the Dimensions or Pixels group")
        samples = require_int(dims, "Samples", path, "Dimensions", minimum=1)
        lines = require_int(dims, "Lines", path, "Dimensions", minimum=1)
        bands = require_int(dims, "Bands", path, "Dimensions", minimum=1)
        self.shape: tuple[int, int, int] = (bands, lines, samples)
        self.pixel_type: str = require_str(pixels, "Type", path, "Pixels",
                                           choices=tuple(sp.PIXEL_TYPES))
        self.byte_order: str = require_str(pixels, "ByteOrder", path, "Pixels",
                                           choices=("Lsb", "Msb"))
        self.base: float = require_float(pixels, "Base", path, "Pixels", default=0.0)
        self.multiplier: float = require_float(pixels, "Multiplier", path, "Pixels",
                                               default=1.0)
        self.format: str = require_str(core, "Format", path, "Core",
                                       choices=("Tile", "BandSequential"))
        self.tile_shape: tuple[int, int] | None = None
        if self.format == "Tile":
            self.tile_shape = (require_int(core, "TileLines", path, "Core", minimum=1),
                               require_int(core, "TileSamples", path, "Core", minimum=1))
        self.data_path, self.data_offset = data_location(core, "Core", path, "Core")
        self._info = sp.pixel_type_info(self.pixel_type)
        self._check_size()

    # -- layout -------------------------------------------------------------------

    def _grid(self) -> tuple[int, ...]:
        """Shape of the stored pixel area (tiles padded) as the memmap sees it."""
        bands, lines, samples = self.shape
        if self.tile_shape is None:
            return (bands, lines, samples)
        tl, ts = self.tile_shape
        return (bands, -(-lines // tl), -(-samples // ts), tl, ts)

    @property
    def label_text(self) -> str:
        """The label as written (parsing turns ``1023406812.230`` into a float; clock counts
        need the digits as written)."""
        return self._label_text

    @property
    def data_bytes(self) -> int:
        """Bytes of the pixel area, padded tiles included."""
        return math.prod(self._grid()) * self._info.size  # Python ints: no overflow

    @property
    def pixel_state(self) -> str:
        """``"present"``, or ``"absent"`` for a label without its pixels: a label-only
        file or a detached label whose data file is not there.

        A file holding part of the pixels is refused when the cube is opened
        (:class:`TruncatedCubeError`), so no other state reaches a caller.
        """
        return "present" if self._pixel_bytes() == self.data_bytes else "absent"

    def _pixel_bytes(self) -> int | None:
        """Bytes of pixels the data file holds (at most what the label needs); None if
        the file is missing, 0 if it ends before the pixels or holds only label text
        there (ale's test labels repeat the label past StartByte)."""
        try:
            size = self.data_path.stat().st_size
        except FileNotFoundError:
            return None
        except OSError as exc:
            raise CubeError(f"{self.data_path}: cannot read ({exc.strerror or exc})") from exc
        present = min(max(0, size - self.data_offset), self.data_bytes)
        if 0 < present < self.data_bytes:
            with open(self.data_path, "rb") as f:
                f.seek(self.data_offset)
                tail = f.read(min(present, 1 << 20))
            if tail.isascii() and b"\x00" not in tail:
                return 0
        return present

    def _check_size(self) -> None:
        # Labels without pixels are fine (cube-info and isd need only the label and
        # tables); part of the pixels means a damaged copy.
        present = self._pixel_bytes()
        if present and present < self.data_bytes:
            raise TruncatedCubeError(
                f"{self.data_path}: file has {self.data_offset + present} bytes but the label "
                f"needs {self.data_offset + self.data_bytes} ({self.format} {self.pixel_type} "
                f"{self.shape[2]} x {self.shape[1]} x {self.shape[0]} from byte "
                f"{self.data_offset + 1}); the cube is truncated"
            )

    def require_pixels(self) -> None:
        """Raise :class:`PixelDataMissingError` unless the pixels are there."""
        present = self._pixel_bytes()
        if present is None:
            raise PixelDataMissingError(
                f"{self.data_path}: pixel file named by ^Core in {self.path} not found; keep "
                "the data file beside its detached label (cube-info and isd need only the "
                "label)")
        if present < self.data_bytes:
            raise PixelDataMissingError(
                f"{self.path}: label only, no pixel data (the pixels would start at byte "
                f"{self.data_offset + 1}); cube-info and isd work on it, reading pixels "
                "needs the whole cube")

    def _memmap(self) -> np.memmap:
        """A map of the pixel area, for one read.

        Made for each read and dropped with it, so that the pages a read touched leave
        this process's memory when it is done: a map kept for the cube's life held
        every page the job ever read (225 MB of the CTX benchmark job's peak RSS, which
        then went over 600 MB; measured). Mapping again costs microseconds.
        """
        if not self._pixels_checked:
            self.require_pixels()
            self._pixels_checked = True
        try:
            return np.memmap(self.data_path, dtype=self._info.numpy_dtype(self.byte_order),
                             mode="r", offset=self.data_offset, shape=self._grid())
        except (OSError, ValueError) as exc:
            raise CubeError(f"{self.data_path}: cannot map the pixels ({exc})") from exc

    def close(self) -> None:
        """Release the cube (nothing stays mapped between reads; kept for ``with``)."""

    def __enter__(self) -> Cube:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        bands, lines, samples = self.shape
        return (f"<Cube {self.path.name}: {samples} samples x {lines} lines x {bands} bands "
                f"{self.pixel_type} {self.format}>")

    # -- pixels -------------------------------------------------------------------

    @staticmethod
    def _range(win: Window, n: int, axis: str) -> tuple[int, int, int]:
        if win is None:
            return 0, n, 1
        if isinstance(win, slice):
            start, stop, step = win.indices(n)
            if step < 1:
                raise CubeError(f"{axis} window {win!r}: only positive steps are supported")
            return start, max(start, stop), step
        try:
            start, stop = (int(v) for v in win)
        except (TypeError, ValueError):
            raise CubeError(f"{axis} window {win!r} is neither a slice nor (start, stop)"
                            ) from None
        if not 0 <= start <= stop <= n:
            raise CubeError(f"{axis} window ({start}, {stop}) is outside 0..{n}")
        return start, stop, 1

    def _band_index(self, band: int) -> int:
        bands = self.shape[0]
        if isinstance(band, bool) or not isinstance(band, (int, np.integer)) or not (
                1 <= band <= bands):
            raise CubeError(f"{self.path}: band {band!r} outside 1..{bands}")
        return int(band) - 1

    def read_raw(self, band: int = 1, lines: Window = None,
                 samples: Window = None) -> np.ndarray:
        """Stored pixel values of a window, native byte order, shape (lines, samples)."""
        _, nl, ns = self.shape
        b = self._band_index(band)
        l0, l1, lstep = self._range(lines, nl, "line")
        s0, s1, sstep = self._range(samples, ns, "sample")
        mm = self._memmap()
        if self.tile_shape is None:
            block = mm[b, l0:l1, s0:s1]
        elif l1 == l0 or s1 == s0:
            block = np.empty((l1 - l0, s1 - s0), dtype=mm.dtype)
        else:
            tl, ts = self.tile_shape
            r0, r1 = l0 // tl, -(-l1 // tl)
            c0, c1 = s0 // ts, -(-s1 // ts)
            tiles = mm[b, r0:r1, c0:c1]  # only the intersecting tiles are touched
            full = tiles.transpose(0, 2, 1, 3).reshape((r1 - r0) * tl, (c1 - c0) * ts)
            block = full[l0 - r0 * tl:l1 - r0 * tl, s0 - c0 * ts:s1 - c0 * ts]
        out = np.array(block[::lstep, ::sstep], dtype=mm.dtype.newbyteorder("="))
        return out

    def read(self, band: int = 1, lines: Window = None,
             samples: Window = None) -> tuple[np.ndarray, np.ndarray]:
        """Pixels of a window: ``(values, special)``, each shape (lines, samples).

        ``lines``/``samples`` are slices or ``(start, stop)`` 0-based half-open ranges
        (None = all). ``values`` is float32 with Base/Multiplier applied (integer
        types; ISIS ignores them for Real) and NaN at special pixels; ``special`` is
        the uint8 class array (0 valid, then special.NULL, LRS, LIS, HIS, HRS).
        """
        from .pixels import decode_window, fused_decode_available

        l0, l1, lstep = self._range(lines, self.shape[1], "line")
        s0, s1, sstep = self._range(samples, self.shape[2], "sample")
        b = self._band_index(band)
        mm = self._memmap()
        if (lstep != 1 or sstep != 1 or l1 == l0 or s1 == s0
                or not fused_decode_available(mm.dtype)):
            raw = self.read_raw(band, lines, samples)
            return sp.decode(raw, self.pixel_type, self.base, self.multiplier)
        # The whole band (only the pages of the window are read): a contiguous array of
        # the same type for every window, so the decoder compiles once per pixel type.
        tiles = mm[b][None, None] if self.tile_shape is None else mm[b]
        return decode_window(tiles, (l0, l1), (s0, s1), self.pixel_type, self.base,
                             self.multiplier)

    # -- label groups and objects ------------------------------------------------

    def group(self, name: str) -> dict[str, Any] | None:
        """A group of ``IsisCube`` (e.g. 'Instrument', 'Kernels', 'Mapping') as plain
        Python values (units dropped; see ``label`` for them), or None if absent."""
        g = get_object(self._isis, name)
        return None if g is None else plain(g)

    def mapping(self) -> dict[str, Any] | None:
        """The Mapping group (projected cubes), or None."""
        return self.group("Mapping")

    def alpha_cube(self) -> dict[str, float | int] | None:
        """The AlphaCube group as numbers, or None (see tables.alpha_cube_values)."""
        g = get_object(self._isis, "AlphaCube")
        return None if g is None else alpha_cube_values(g, self.path)

    def naif_keywords(self) -> dict[str, Any] | None:
        """The NaifKeywords object as plain Python values, or None (older cubes).

        ``*_COMPUTED`` values (e.g. CLOCK_ET_..., 16 hex digits of a double) are kept
        as the exact label text, since a parser may read all-digit hex as a number.
        """
        obj = get_object(self.label, "NaifKeywords")
        if obj is None:
            return None
        out = plain(obj)
        for key in out:
            if key.upper().endswith("_COMPUTED"):
                m = re.search(r"(?m)^[ \t]*" + re.escape(key) + r"[ \t]*=[ \t]*\"?([^\s\"]+)",
                              self._label_text)
                if m is not None:
                    out[key] = m.group(1)
        return out

    def table_names(self) -> list[str]:
        """Names of the tables in the label, in order."""
        names = []
        for obj in list_objects(self.label, "Table"):
            k = find_key(obj, "Name")
            names.append(str(obj[k]) if k is not None else "?")
        return names

    def has_table(self, name: str) -> bool:
        """True if the label has ``Object = Table`` with ``Name = name``."""
        return find_object(self.label, "Table", name) is not None

    def table(self, name: str) -> Table:
        """Read the table ``name`` (see :class:`csm2map_core.cube.tables.Table`).

        A table file given for ``name`` (``open_cube(..., table_files=)``) wins. A
        label-only file names tables it does not hold: they are read from the
        standalone table files beside it, ``<stem>_<Name>.tbl`` (the stem also without
        a ``_isis3``/``_isis``/``_spiceinit`` suffix), as ISIS and ale store them.
        """
        given = self._table_files.get(name.lower())
        if given is not None:
            return read_table_file(given, name)
        obj = find_object(self.label, "Table", name)
        if obj is None:
            present = ", ".join(self.table_names()) or "none"
            raise TableError(f"{self.path}: no table {name!r}; tables present: {present}")
        if self.pixel_state == "absent" and not self._holds(obj, "Table"):
            sidecar = self._sidecar(name)
            if sidecar is None:
                raise TableError(
                    f"{self.path}: table {name} is not in this label-only file and no "
                    f"{self.path.stem}_{name}.tbl lies beside it; give it with --table "
                    f"{name}=FILE")
            return read_table_file(sidecar, name)
        return read_table(obj, self.path)

    def _holds(self, obj: Mapping[str, Any], kind: str) -> bool:
        """True when the file the blob names has all of the blob's bytes."""
        try:
            path, offset = data_location(obj, kind, self.path, kind)
            nbytes = require_int(obj, "Bytes", self.path, kind, minimum=0)
            return path.stat().st_size >= offset + nbytes
        except (LabelError, OSError):
            return False

    def _sidecar(self, name: str) -> Path | None:
        stems = [self.path.stem]
        short = re.sub(r"_(isis3|isis|spiceinit)$", "", self.path.stem, flags=re.IGNORECASE)
        if short != self.path.stem:
            stems.append(short)
        for stem in stems:
            candidate = self.path.with_name(f"{stem}_{name}.tbl")
            if candidate.is_file():
                return candidate
        return None

    def footprint(self) -> Any:
        """The footprintinit Polygon as a shapely MultiPolygon (lon 0-360 E), or None.

        The one named Footprint, as ISIS reads it, else (older cubes name it by their
        serial number) the first Polygon object."""
        obj = find_object(self.label, "Polygon", "Footprint") or find_object(self.label,
                                                                             "Polygon")
        if obj is None:
            return None
        return parse_footprint(read_blob(obj, "Polygon", self.path), self.path)

    def csm_state(self) -> tuple[bytes, dict[str, Any]] | None:
        """The CSMState blob ISIS's csminit attaches (``Object = String``, ``Name =
        CSMState``): (the state's bytes, the blob's label keywords), or None."""
        obj = find_object(self.label, "String", "CSMState")
        if obj is None:
            return None
        return read_blob(obj, "String", self.path), plain(obj)

    def history(self) -> str | None:
        """The History blob (PVL text of the ISIS commands run), or None."""
        obj = find_object(self.label, "History")
        if obj is None:
            return None
        return decode_text(read_blob(obj, "History", self.path))


def open_cube(path: str | PathLike[str],
              table_files: Mapping[str, str | PathLike[str]] | None = None) -> Cube:
    """Open an ISIS3 cube (attached label) or detached label; reads the label only.

    Raises LabelError (not PVL, no Core), TruncatedCubeError (part of the pixels
    missing) or CubeError (no such file). A label without its pixels (label-only file,
    detached label without its data file) opens: its label and tables can be read, and
    reading pixels raises PixelDataMissingError. ``table_files`` maps table names to
    ISIS table files that replace the label's tables (see :meth:`Cube.table`).
    """
    p = Path(path)
    if not p.is_file():
        raise CubeError(f"{p}: no such cube file; check the path")
    label, text = read_label(p)
    return Cube(p, label, text, table_files)
