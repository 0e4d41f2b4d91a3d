"""Rewrite a cube with another label: groups replaced or removed, objects dropped or
added, blobs attached; the pixels and every kept table and blob copied byte for byte.

What ISIS does when an application edits a cube's label in place (csminit), as one new
attached file: the label (padded to a 64 KiB multiple), the pixels as they were stored
(format, byte order and tiles unchanged), then the kept objects' data and the new blobs,
each object's ``StartByte`` and ``Bytes`` set for its new place. The file is written under
a temporary name and renamed, so ``out`` may be the input itself (in place).
"""

from __future__ import annotations

import copy
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any

from pvl.collections import PVLGroup, PVLModule, PVLObject

from ..errors import OutputError
from .label import find_key, format_label
from .label_values import Aggregation
from .reader import Cube
from .tables import read_blob
from .writer import committed_file

__all__ = ["BlobSpec", "rewrite_cube"]

log = logging.getLogger(__name__)

_LABEL_BLOCK = 65536


@dataclass(frozen=True)
class BlobSpec:
    """A blob to attach: ``Object = kind`` with ``Name = name``, ``data`` as its bytes and
    ``keywords`` after StartByte and Bytes (ISIS's Blob label order)."""

    kind: str
    name: str
    data: bytes
    keywords: Sequence[tuple[str, Any]] = field(default_factory=tuple)


def _name(obj: Mapping[str, Any]) -> str | None:
    key = find_key(obj, "Name")
    return None if key is None else str(obj[key])


def rewrite_cube(cube: Cube, out: str | PathLike[str], *,
                 groups: Mapping[str, Mapping[str, Any] | None] | None = None,
                 remove: Sequence[tuple[str, str | None]] = (),
                 objects: Sequence[tuple[str, Mapping[str, Any]]] = (),
                 blobs: Sequence[BlobSpec] = ()) -> Path:
    """Write ``cube`` to ``out`` with its label changed.

    ``groups``: IsisCube groups by name -> the new group (added at the end when absent)
    or None (removed). ``remove``: top-level objects (kind, Name) to drop, Name None for
    every object of that kind (e.g. ``("NaifKeywords", None)``). ``blobs``: data objects
    to attach, after the kept ones; ``objects``: top-level objects without data to add
    after those (e.g. NaifKeywords), in ISIS's order of csminit.
    """
    cube.require_pixels()
    dest = Path(out)
    label = _copy_pvl(cube.label)
    isis = label["IsisCube"]
    for name, group in (groups or {}).items():
        present = [k for k in isis.keys() if k == name]
        if group is None:
            for k in present:
                del isis[k]
            continue
        value = group if isinstance(group, PVLGroup) else PVLGroup(list(group.items()))
        if present:
            isis[name] = value
        else:
            isis.append(name, value)
    drop = {(k.lower(), None if n is None else n.lower()) for k, n in remove}
    kept: list[tuple[str, Any, bytes | None]] = []
    for key, obj in label.items():
        if key in ("IsisCube", "Label"):
            continue
        named = _name(obj) if isinstance(obj, Mapping) else None
        if (key.lower(), None) in drop or (key.lower(), (named or "").lower()) in drop:
            continue
        data = None
        if isinstance(obj, Mapping) and find_key(obj, "StartByte") is not None:
            data = read_blob(obj, key, cube.path)
        kept.append((key, obj, data))
    for blob in blobs:
        obj = PVLObject([("Name", blob.name), ("StartByte", 0), ("Bytes", len(blob.data)),
                         *blob.keywords])
        kept.append((blob.kind, obj, blob.data))
    for key, obj in objects:
        kept.append((key, obj if isinstance(obj, PVLObject) else PVLObject(list(obj.items())),
                     None))

    text, size = _layout(isis, kept, cube.data_bytes)
    with committed_file(dest) as f:
        head = text.encode("utf-8")
        f.write(head + b"\x00" * (size - len(head)))
        with open(cube.data_path, "rb") as src:
            src.seek(cube.data_offset)
            _copy(src, f, cube.data_bytes)
        for _key, _obj, data in kept:
            if data is not None:
                f.write(data)
    log.info("rewrote %s -> %s (%d objects)", cube.path, dest, len(kept))
    return dest


def _copy_pvl(value: Any) -> Any:
    """A deep copy of label aggregations, ours or pvl's (copy.deepcopy loses repeated keys:
    Table, Field)."""
    if isinstance(value, (PVLModule, PVLObject, PVLGroup, Aggregation)):
        return type(value)([(k, _copy_pvl(v)) for k, v in value.items()])
    return copy.copy(value)


def _copy(src: Any, dst: Any, nbytes: int) -> None:
    left = nbytes
    while left:
        chunk = src.read(min(left, 1 << 24))
        if not chunk:
            raise OutputError(f"{src.name}: the pixels end {left} bytes early; the cube is "
                              "truncated")
        dst.write(chunk)
        left -= len(chunk)


def _layout(isis: Any, kept: list[tuple[str, Any, bytes | None]], data_bytes: int
            ) -> tuple[str, int]:
    """The label text with every StartByte in place, and the label's padded size."""
    size = _LABEL_BLOCK
    for _ in range(8):  # numbers grow the label; repeat until its size is stable
        pos = size + 1
        core = isis["Core"]
        core["StartByte"] = pos
        for k in [k for k in core.keys() if k.startswith("^")]:
            del core[k]  # the pixels are attached now
        pos += data_bytes
        items: list[tuple[str, Any]] = [("IsisCube", isis), ("Label", PVLObject([("Bytes",
                                                                                   size)]))]
        for key, obj, data in kept:
            if data is not None:
                obj["StartByte"] = pos
                obj["Bytes"] = len(data)
                for k in [k for k in obj.keys() if k.startswith("^")]:
                    del obj[k]
                pos += len(data)
            items.append((key, obj))
        # unwrapped: csminit's parameter names end in spaces that must survive
        text = format_label(PVLModule(items), width=1 << 20)
        need = len(text.encode("utf-8")) + 1
        if need <= size:
            return text, size
        size = -(-need // _LABEL_BLOCK) * _LABEL_BLOCK
    raise OutputError("label size did not settle")  # pragma: no cover

