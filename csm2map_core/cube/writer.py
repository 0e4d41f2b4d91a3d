"""Write ISIS3 cubes: Tile format, Lsb, label groups, tables and blobs.

The layout is ISIS's: the label (padded to a 64 KiB multiple, ``Object = Label``
records its size), then the pixel tiles band by band (partial tiles padded with Null),
then each table's records, then the blobs (Polygon, History, ...). The file is written
under a temporary name in the target folder and renamed, so a reader never sees half
a cube. Reading it back with :func:`csm2map_core.cube.open_cube` gives the same groups,
tables and pixels.
"""

from __future__ import annotations

import contextlib
import logging
import os
import secrets
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from ..errors import OutputError
from . import special as sp
from .label import format_label, is_object
from .label_values import LabelGroup, LabelModule, LabelObject

__all__ = ["TableSpec", "write_cube", "table_field_type", "committed_file"]

log = logging.getLogger(__name__)

_LABEL_BLOCK = 65536
_BLOB_NAMES = {"Polygon": "Footprint", "History": "IsisCube", "OriginalLabel": "IsisCube"}


@dataclass
class TableSpec:
    """A table to write: ``fields`` name -> array (records,) or (records, size).

    Field types follow the array dtype: float64 -> Double, float32 -> Real, integers
    -> Integer (int32; values must fit), str/bytes -> Text (Size = longest UTF-8
    value). ``keywords`` are written before the fields (e.g. TimeDependentFrames,
    ConstantRotation, CacheType, SpkTableStartTime, Description).
    """

    name: str
    fields: Mapping[str, Any]
    keywords: Mapping[str, Any] = field(default_factory=dict)


def table_field_type(values: np.ndarray) -> str:
    """The ISIS field Type for an array's dtype (see :class:`TableSpec`)."""
    kind = values.dtype.kind
    if kind == "f" and values.dtype.itemsize == 8:
        return "Double"
    if kind == "f" and values.dtype.itemsize == 4:
        return "Real"
    if kind in "iu":
        return "Integer"
    if kind in "USO":
        return "Text"
    raise OutputError(f"no ISIS field type for dtype {values.dtype}")


def _table_bytes(spec: TableSpec) -> tuple[bytes, int, list[tuple[str, str, int]]]:
    """Packed little-endian records, record count and [(name, type, size)]."""
    columns = []
    records: int | None = None
    for name, raw in spec.fields.items():
        arr = np.asarray(raw)
        ftype = table_field_type(arr)
        if arr.ndim not in (1, 2) or (ftype == "Text" and arr.ndim != 1):
            raise OutputError(f"table {spec.name!r} field {name!r}: shape {arr.shape} is not "
                              "(records,) or (records, size)")
        n = arr.shape[0]
        if records is not None and n != records:
            raise OutputError(f"table {spec.name!r} field {name!r} has {n} records, the "
                              f"others {records}")
        records = n
        if ftype == "Text":
            enc = [v if isinstance(v, bytes) else str(v).encode("utf-8") for v in arr.tolist()]
            size = max([len(e) for e in enc] + [1])
            col = np.array(enc, dtype=f"S{size}")
            fmt: Any = f"S{size}"
        else:
            size = 1 if arr.ndim == 1 else arr.shape[1]
            if size < 1:
                raise OutputError(f"table {spec.name!r} field {name!r} has Size 0")
            code = {"Double": "<f8", "Real": "<f4", "Integer": "<i4"}[ftype]
            if ftype == "Integer" and arr.size and (
                    arr.min() < np.iinfo(np.int32).min or arr.max() > np.iinfo(np.int32).max):
                raise OutputError(f"table {spec.name!r} field {name!r}: values exceed int32")
            col = arr.astype(code)
            fmt = code if size == 1 else (code, (size,))
        columns.append((name, ftype, size, fmt, col))
    if records is None:
        raise OutputError(f"table {spec.name!r} has no fields")
    dtype = np.dtype({"names": [c[0] for c in columns], "formats": [c[3] for c in columns]})
    rec = np.zeros(records, dtype=dtype)
    for name, _t, _s, _f, col in columns:
        rec[name] = col
    return rec.tobytes(), records, [(c[0], c[1], c[2]) for c in columns]


def _blob_bytes(kind: str, value: Any) -> bytes:
    if isinstance(value, bytes):
        return value
    if hasattr(value, "wkt"):  # a shapely geometry
        return value.wkt.encode("ascii")
    if isinstance(value, str):
        return value.encode("utf-8")
    raise OutputError(f"blob {kind!r}: give str, bytes or a shapely geometry, not "
                      f"{type(value).__name__}")


def _as_cube(data: Any, special: Any) -> tuple[np.ndarray, np.ndarray | None]:
    arr = np.asarray(data)
    if arr.ndim == 2:
        arr = arr[np.newaxis]
    if arr.ndim != 3 or 0 in arr.shape:
        raise OutputError(f"data shape {np.shape(data)} is not (lines, samples) or "
                          "(bands, lines, samples) with no empty axis")
    if arr.dtype.kind not in "fiub":
        raise OutputError(f"data dtype {arr.dtype} is not numeric")
    cls = None
    if special is not None:
        cls = np.asarray(special, dtype=np.uint8)
        if cls.ndim == 2:
            cls = cls[np.newaxis]
        if cls.shape != arr.shape:
            raise OutputError(f"special shape {np.shape(special)} differs from data shape "
                              f"{np.shape(data)}")
        if cls.max(initial=0) > sp.HRS:
            raise OutputError(f"special holds class {int(cls.max())}; classes are 0..{sp.HRS}")
    return arr, cls


def _layout_label(core: dict[str, Any], groups: Mapping[str, Any], objects: Mapping[str, Any],
                  tables: list[tuple[TableSpec, bytes, int, list]], blobs: list[tuple[str, str,
                  bytes]], data_bytes: int) -> tuple[str, int, list[int], list[int]]:
    """The label text and the 1-based start bytes of core, tables and blobs."""
    label_bytes = _LABEL_BLOCK
    for _ in range(8):  # numbers grow the label; repeat until the size is stable
        pos = label_bytes + 1
        core_start = pos
        pos += data_bytes
        table_starts = []
        for _spec, payload, _n, _f in tables:
            table_starts.append(pos)
            pos += len(payload)
        blob_starts = []
        for _k, _name, payload in blobs:
            blob_starts.append(pos)
            pos += len(payload)
        text = format_label(_build_label(core, core_start, groups, objects, tables,
                                         table_starts, blobs, blob_starts, label_bytes))
        need = len(text.encode("utf-8")) + 1
        if need <= label_bytes:
            return text, label_bytes, [core_start, *table_starts], blob_starts
        label_bytes = -(-need // _LABEL_BLOCK) * _LABEL_BLOCK
    raise OutputError("label size did not settle")  # pragma: no cover


def _build_label(core: dict[str, Any], core_start: int, groups: Mapping[str, Any],
                 objects: Mapping[str, Any], tables: list, table_starts: list[int],
                 blobs: list, blob_starts: list[int], label_bytes: int) -> LabelModule:
    core_obj = LabelObject([
        ("StartByte", core_start),
        ("Format", "Tile"),
        ("TileSamples", core["tile_samples"]),
        ("TileLines", core["tile_lines"]),
        ("Dimensions", LabelGroup([("Samples", core["samples"]), ("Lines", core["lines"]),
                                 ("Bands", core["bands"])])),
        ("Pixels", LabelGroup([("Type", core["type"]), ("ByteOrder", "Lsb"),
                             ("Base", float(core["base"])),
                             ("Multiplier", float(core["multiplier"]))])),
    ])
    isis_items: list[tuple[str, Any]] = [("Core", core_obj)]
    for name, g in groups.items():
        isis_items.append((name, g if is_object(g) else LabelGroup(list(g.items()))))
    items: list[tuple[str, Any]] = [("IsisCube", LabelObject(isis_items)),
                                    ("Label", LabelObject([("Bytes", label_bytes)]))]
    for (spec, payload, records, specs), start in zip(tables, table_starts, strict=True):
        t = [("Name", spec.name), ("StartByte", start), ("Bytes", len(payload)),
             ("Records", records), ("ByteOrder", "Lsb")]
        t += list(spec.keywords.items())
        t += [("Field", LabelGroup([("Name", n), ("Type", ty), ("Size", s)]))
              for n, ty, s in specs]
        items.append(("Table", LabelObject(t)))
    for name, obj in objects.items():
        items.append((name, obj if is_object(obj) else LabelObject(list(obj.items()))))
    for (kind, bname, payload), start in zip(blobs, blob_starts, strict=True):
        items.append((kind, LabelObject([("Name", bname), ("StartByte", start),
                                       ("Bytes", len(payload))])))
    return LabelModule(items)


@contextlib.contextmanager
def committed_file(out: Path) -> Iterator[BinaryIO]:
    """A new file under a temporary name beside ``out``, renamed to ``out`` when the block
    ends, removed when it raises: a reader never sees half a cube."""
    # A random sibling name (not mkstemp: its 0600 mode would stick to the cube).
    tmp = out.parent / f".{out.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        f = open(tmp, "xb")  # noqa: SIM115 - closed by the with below
    except OSError as exc:
        raise OutputError(f"{out}: cannot create a file in {out.parent} "
                          f"({exc.strerror or exc})") from exc
    try:
        with f:
            yield f
        os.replace(tmp, out)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError) and not isinstance(exc, OutputError):
            raise OutputError(f"{out}: cannot write the cube ({exc.strerror or exc}); check "
                              "free space and permissions") from exc
        raise


def write_cube(path: str | PathLike[str], data: Any, *, pixel_type: str = "Real",
               special: Any = None, base: float = 0.0, multiplier: float = 1.0,
               groups: Mapping[str, Mapping[str, Any]] | None = None,
               objects: Mapping[str, Mapping[str, Any]] | None = None,
               tables: Sequence[TableSpec] | None = None,
               blobs: Mapping[str, Any] | None = None,
               tile: tuple[int, int] = (128, 128)) -> Path:
    """Write an ISIS3 cube (Tile, Lsb) and return its path.

    ``data``: (lines, samples) or (bands, lines, samples) pixel values (NaN = Null
    unless ``special`` says otherwise). ``special``: optional uint8 class array of the
    same shape (special.NULL ... HRS), stored as the type's special codes.
    ``pixel_type``: 'Real', 'SignedWord', 'UnsignedWord' or 'UnsignedByte'; integer
    types store ``round((v - base) / multiplier)`` and saturate like ISIS (below the
    valid range -> Lrs, above -> Hrs; UnsignedByte: < 0.5 -> 0, > 254.5 -> 255).
    Real needs base 0 and multiplier 1 (ISIS reads Real unscaled).
    ``groups``: IsisCube groups by name (Instrument, Kernels, Mapping, AlphaCube, ...),
    values plain Python, numpy or a Quantity (label_values' or pvl's, for units). ``objects``: extra
    top-level objects (e.g. NaifKeywords). ``tables``: :class:`TableSpec` list.
    ``blobs``: object name -> str/bytes/shapely geometry (e.g. 'Polygon' -> WKT,
    'History' -> text); Name is Footprint for Polygon, IsisCube for History and
    OriginalLabel, else the object name. ``tile``: (tile lines, tile samples), capped
    at the image size.
    """
    out = Path(path)
    if pixel_type not in sp.PIXEL_TYPES:
        raise OutputError(f"{out}: pixel type {pixel_type!r} is not one of "
                          f"{', '.join(sp.PIXEL_TYPES)}")
    if pixel_type == "Real" and (base != 0.0 or multiplier != 1.0):
        raise OutputError(f"{out}: Real cubes take base 0 and multiplier 1 (ISIS does not "
                          "scale Real pixels)")
    if not (np.isfinite(base) and np.isfinite(multiplier)) or multiplier == 0:
        raise OutputError(f"{out}: base {base} / multiplier {multiplier} must be finite, "
                          "multiplier non-zero")
    arr, cls = _as_cube(data, special)
    bands, lines, samples = arr.shape
    try:
        tl, ts = (int(v) for v in tile)
    except (TypeError, ValueError):
        raise OutputError(f"{out}: tile {tile!r} is not (lines, samples)") from None
    if tl < 1 or ts < 1:
        raise OutputError(f"{out}: tile {tile!r} must be positive")
    tl, ts = min(tl, lines), min(ts, samples)
    rows, cols = -(-lines // tl), -(-samples // ts)
    info = sp.pixel_type_info(pixel_type)
    data_bytes = bands * rows * cols * tl * ts * info.size

    table_payloads = []
    for spec in tables or ():
        payload, records, specs = _table_bytes(spec)
        table_payloads.append((spec, payload, records, specs))
    blob_list = [(kind, _BLOB_NAMES.get(kind, kind), _blob_bytes(kind, value))
                 for kind, value in (blobs or {}).items()]
    core = {"tile_samples": ts, "tile_lines": tl, "samples": samples, "lines": lines,
            "bands": bands, "type": pixel_type, "base": base, "multiplier": multiplier}
    text, label_bytes, _starts, _blob_starts = _layout_label(
        core, groups or {}, objects or {}, table_payloads, blob_list, data_bytes)

    null = np.array(info.codes[sp.NULL]).astype(info.dtype)
    if pixel_type == "Real":
        null = np.array(info.codes[sp.NULL], dtype=np.uint32).view(np.float32)
    out_dtype = info.numpy_dtype("Lsb")
    with committed_file(out) as f:
        head = text.encode("utf-8")
        f.write(head + b"\x00" * (label_bytes - len(head)))
        for b in range(bands):
            for r in range(rows):  # one row of tiles at a time bounds the memory
                l0, l1 = r * tl, min((r + 1) * tl, lines)
                strip = np.full((tl, cols * ts), null, dtype=info.dtype)
                strip[: l1 - l0, :samples] = sp.encode(
                    arr[b, l0:l1], pixel_type, None if cls is None else cls[b, l0:l1],
                    base, multiplier)
                tiles = strip.reshape(tl, cols, ts).transpose(1, 0, 2)
                f.write(np.ascontiguousarray(tiles, dtype=out_dtype).tobytes())
        for _spec, payload, _n, _s in table_payloads:
            f.write(payload)
        for _k, _name, payload in blob_list:
            f.write(payload)
    log.info("wrote %s: %d x %d x %d %s, %d tables, %d blobs", out, samples, lines, bands,
             pixel_type, len(table_payloads), len(blob_list))
    return out
