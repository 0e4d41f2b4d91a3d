"""ISIS blobs: ``Object = Table`` records, the Polygon footprint, History, AlphaCube.

A table is ``Records`` fixed-size records packed back to back at ``StartByte``
(1-based); each ``Group = Field`` adds ``Size`` values of ``Type`` Integer (int32),
Double (float64), Real (float32) or Text (``Size`` bytes). ``ByteOrder`` applies to
the numbers. Other blobs (Polygon, History, OriginalLabel) are plain byte runs named by
``StartByte``/``Bytes``. Only the bytes of the requested blob are read.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import LabelError, TableError, TruncatedCubeError
from .label import (
    data_location,
    find_key,
    plain,
    read_label,
    require_float,
    require_int,
    require_str,
)

__all__ = [
    "FIELD_TYPES",
    "Table",
    "record_dtype",
    "list_objects",
    "find_object",
    "read_blob",
    "read_table",
    "read_table_file",
    "parse_footprint",
    "footprint_wkt",
    "decode_text",
    "alpha_cube_values",
]

log = logging.getLogger(__name__)

#: ISIS field type -> (numpy type code without byte order, bytes per value).
FIELD_TYPES: dict[str, tuple[str, int]] = {
    "Integer": ("i4", 4),
    "Double": ("f8", 8),
    "Real": ("f4", 4),
    "Text": ("S", 1),
}
_TABLE_KEYS = {"name", "startbyte", "bytes", "records", "byteorder", "field"}


@dataclass
class Table:
    """One ISIS table, read whole.

    ``fields`` maps field name -> numpy array in native byte order: shape
    ``(records,)`` for Size 1 (and for every Text field: an array of str), else
    ``(records, size)``. ``keywords`` holds the table object's other keywords as plain
    Python values (e.g. TimeDependentFrames, ConstantRotation, CacheType, Description).
    """

    name: str
    label: Mapping[str, Any]
    records: int
    fields: dict[str, np.ndarray]
    keywords: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.fields[name]
        except KeyError:
            raise TableError(f"table {self.name!r} has no field {name!r}; fields: "
                             f"{', '.join(self.fields)}") from None

    def __contains__(self, name: object) -> bool:
        return name in self.fields

    def __len__(self) -> int:
        return self.records


def list_objects(label: Mapping[str, Any], kind: str) -> list[Mapping[str, Any]]:
    """All top-level objects ``Object = kind`` of a label, in label order."""
    low = kind.lower()
    return [v for k, v in label.items()
            if isinstance(k, str) and k.lower() == low and isinstance(v, Mapping)]


def _object_name(obj: Mapping[str, Any]) -> str | None:
    k = find_key(obj, "Name")
    return obj[k] if k is not None and isinstance(obj[k], str) else None


def find_object(label: Mapping[str, Any], kind: str, name: str | None = None
                ) -> Mapping[str, Any] | None:
    """The top-level ``Object = kind`` with ``Name = name`` (any name if None), or None.

    The name is matched exactly first, then ignoring case.
    """
    objs = list_objects(label, kind)
    if name is None:
        return objs[0] if objs else None
    for o in objs:
        if _object_name(o) == name:
            return o
    for o in objs:
        n = _object_name(o)
        if n is not None and n.lower() == name.lower():
            return o
    return None


def read_blob(obj: Mapping[str, Any], kind: str, label_path: Path) -> bytes:
    """The ``Bytes`` bytes of a blob object, from its file (attached or ``^kind``)."""
    where = f"{kind} {_object_name(obj) or ''}".strip()
    try:
        path, offset = data_location(obj, kind, label_path, where)
        nbytes = require_int(obj, "Bytes", label_path, where, minimum=0)
    except LabelError as exc:
        raise TableError(str(exc)) from None
    try:
        size = path.stat().st_size
        if offset + nbytes > size:
            raise TruncatedCubeError(
                f"{path}: {where} needs bytes {offset + 1}..{offset + nbytes} but the file "
                f"has {size}; the cube is truncated, copy it again"
            )
        with open(path, "rb") as f:
            f.seek(offset)
            data = f.read(nbytes)
    except FileNotFoundError:
        raise TableError(f"{path}: data file of {where} (named in {label_path}) not found; "
                         "keep detached files beside their label") from None
    except OSError as exc:
        if isinstance(exc, TruncatedCubeError):
            raise
        raise TableError(f"{path}: cannot read {where} ({exc.strerror or exc})") from exc
    if len(data) != nbytes:
        raise TruncatedCubeError(f"{path}: {where} is cut short ({len(data)} of {nbytes} "
                                 "bytes); the cube is truncated")
    return data


def record_dtype(field_groups: list[Mapping[str, Any]], byte_order: str, source: Any,
                 table: str) -> tuple[np.dtype, list[tuple[str, str, int]]]:
    """Structured dtype of one record and ``[(name, type, size)]`` of its fields."""
    prefix = "<" if byte_order == "Lsb" else ">"
    names: list[str] = []
    formats: list[Any] = []
    specs: list[tuple[str, str, int]] = []
    where = f"table {table!r} field"
    for g in field_groups:
        try:
            name = require_str(g, "Name", source, where)
            ftype = require_str(g, "Type", source, where, choices=tuple(FIELD_TYPES))
            size = require_int(g, "Size", source, f"{where} {name!r}", minimum=1)
        except LabelError as exc:
            raise TableError(str(exc)) from None
        if name in names:
            raise TableError(f"{source}: table {table!r} has field {name!r} twice")
        code, _ = FIELD_TYPES[ftype]
        if ftype == "Text":
            fmt: Any = f"S{size}"
        elif size == 1:
            fmt = prefix + code
        else:
            fmt = (prefix + code, (size,))
        names.append(name)
        formats.append(fmt)
        specs.append((name, ftype, size))
    try:
        dtype = np.dtype({"names": names, "formats": formats})
    except (ValueError, TypeError, OverflowError, MemoryError) as exc:
        raise TableError(f"{source}: table {table!r} fields give no valid record layout "
                         f"({exc}); the table label is damaged") from None
    return dtype, specs


def decode_text(data: bytes) -> str:
    """Blob text: UTF-8 if it is, else Latin-1 (never fails); trailing NULs dropped."""
    data = data.rstrip(b"\x00")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def _text_array(column: np.ndarray) -> np.ndarray:
    return np.array([decode_text(bytes(v)) for v in column.tolist()], dtype=str)


def read_table(obj: Mapping[str, Any], label_path: Path) -> Table:
    """Read one ``Object = Table`` (its label mapping) from ``label_path``'s cube."""
    name = _object_name(obj) or "?"
    where = f"table {name!r}"
    try:
        records = require_int(obj, "Records", label_path, where, minimum=0)
        nbytes = require_int(obj, "Bytes", label_path, where, minimum=0)
        order = require_str(obj, "ByteOrder", label_path, where, choices=("Lsb", "Msb"),
                            default="Lsb")
    except LabelError as exc:
        raise TableError(str(exc)) from None
    groups = [v for k, v in obj.items()
              if isinstance(k, str) and k.lower() == "field" and isinstance(v, Mapping)]
    if not groups:
        raise TableError(f"{label_path}: {where} has no Field groups; the label is damaged")
    dtype, specs = record_dtype(groups, order, label_path, name)
    if records * dtype.itemsize != nbytes:
        raise TableError(
            f"{label_path}: {where} says Bytes = {nbytes} but Records x record size = "
            f"{records} x {dtype.itemsize} = {records * dtype.itemsize}; the table label "
            "is inconsistent"
        )
    data = read_blob(obj, "Table", label_path)
    rec = np.frombuffer(data, dtype=dtype, count=records)
    fields: dict[str, np.ndarray] = {}
    for fname, ftype, _size in specs:
        col = rec[fname]
        if ftype == "Text":
            fields[fname] = _text_array(col)
        else:
            fields[fname] = col.astype(col.dtype.newbyteorder("="), copy=True)
    keywords = {k: plain(v) for k, v in obj.items()
                if isinstance(k, str) and k.lower() not in _TABLE_KEYS}
    return Table(name=name, label=obj, records=records, fields=fields, keywords=keywords)


def read_table_file(path: str | Path, name: str | None = None) -> Table:
    """Read a table from an ISIS standalone table file (``tabledump``-free ``.tbl``).

    Such a file is a PVL label holding ``Object = Table`` (its StartByte 1-based inside
    the same file) followed by the records, as ISIS writes a table on its own (ale's
    test data ship the tables of a detached label this way). ``name`` picks the table
    when the file holds several (any name if None).
    """
    p = Path(path)
    if not p.is_file():
        raise TableError(f"{p}: no such table file; check the path")
    try:
        label, _ = read_label(p)
    except LabelError as exc:
        raise TableError(f"{p}: not an ISIS table file ({exc})") from None
    obj = find_object(label, "Table", name)
    if obj is None:
        present = ", ".join(str(o.get("Name", "?")) for o in list_objects(label, "Table"))
        raise TableError(f"{p}: no table {name!r} in this file (tables: {present or 'none'}); "
                         "give the file that holds it")
    return read_table(obj, p)


def parse_footprint(data: bytes, source: Any) -> Any:
    """Polygon blob bytes (WKT) -> shapely MultiPolygon, longitudes 0-360 east."""
    import shapely.wkt
    from shapely.errors import ShapelyError
    from shapely.geometry import MultiPolygon, Polygon

    text = decode_text(data).strip()
    try:
        geom = shapely.wkt.loads(text)
    except (ShapelyError, ValueError, TypeError) as exc:
        raise TableError(f"{source}: Polygon blob is not WKT ({str(exc)[:120]}); rerun "
                         "footprintinit") from None
    if isinstance(geom, Polygon):
        geom = MultiPolygon([geom])
    if not isinstance(geom, MultiPolygon):
        raise TableError(f"{source}: Polygon blob holds a {geom.geom_type}, not a "
                         "MULTIPOLYGON; rerun footprintinit")
    if not geom.is_empty:
        minx, _, maxx, _ = geom.bounds
        if minx < 0 or maxx > 360:
            log.warning("%s: footprint longitudes %.6g..%.6g outside 0..360", source,
                        minx, maxx)
    return geom


def footprint_wkt(polygon: Any) -> bytes:
    """A lon/lat (Multi)Polygon as the WKT footprintinit writes: MULTIPOLYGON, every
    coordinate with 16 decimals (GEOS's WKTWriter as ISIS calls it)."""
    import shapely
    from shapely.geometry import MultiPolygon, Polygon

    if isinstance(polygon, Polygon):
        polygon = MultiPolygon([polygon])
    if not isinstance(polygon, MultiPolygon):
        raise TableError(f"a footprint is a (Multi)Polygon, not a {polygon.geom_type}")
    return shapely.to_wkt(polygon, rounding_precision=16, trim=False).encode("ascii")


_ALPHA_KEYS = ("AlphaSamples", "AlphaLines", "AlphaStartingSample", "AlphaStartingLine",
               "AlphaEndingSample", "AlphaEndingLine", "BetaSamples", "BetaLines")


def alpha_cube_values(group: Mapping[str, Any], source: Any) -> dict[str, float | int]:
    """The AlphaCube group as numbers (sample/line counts int, corners float).

    It maps a cropped or scaled cube (beta) to its parent (alpha):
    ``alpha = (AlphaEnd - AlphaStart) / Beta * (beta - 0.5) + AlphaStart`` per axis,
    ISIS 1-based pixel-centre coordinates.
    """
    out: dict[str, float | int] = {}
    for k in _ALPHA_KEYS:
        if k in ("AlphaSamples", "AlphaLines", "BetaSamples", "BetaLines"):
            out[k] = require_int(group, k, source, "AlphaCube", minimum=1)
        else:
            out[k] = require_float(group, k, source, "AlphaCube")
    return out
