"""Write a blob into an existing cube, as ISIS's Cube::write(Blob) does, but atomically.

ISIS rewrites the label area in place (the label must still fit in it: ``Object =
Label``'s ``Bytes``) and puts the blob's bytes where the blob of that kind and name was
when they fit there or when it was the last thing in the file, else after everything
else. Here the same bytes go into a copy of the cube beside it, which then replaces the
cube: a reader never sees half an update, and a failure leaves the cube as it was.
The rest of the label text is kept as written (only the blob's object changes).
"""

from __future__ import annotations

import logging
import os
import re
import shutil
from os import PathLike
from pathlib import Path
from typing import Any

from ..errors import CubeError, OutputError
from .label import find_key, get_object, require_int
from .reader import open_cube
from .tables import find_object, footprint_wkt
from .writer import atomic_replace

__all__ = ["write_blob", "write_footprint"]

log = logging.getLogger(__name__)

_OBJECT_RE = r"(?ims)^Object\s*=\s*{kind}[ \t]*$(.*?)^End_Object[ \t]*$"
_END_RE = re.compile(r"(?im)^End[ \t]*$")


def _find_blob(text: str, kind: str, name: str) -> re.Match[str] | None:
    """The top-level ``Object = kind`` with ``Name = name`` in the label text."""
    wanted = re.compile(rf'(?im)^\s*Name\s*=\s*"?{re.escape(name)}"?[ \t]*$')
    for match in re.finditer(_OBJECT_RE.format(kind=re.escape(kind)), text):
        if wanted.search(match.group(1)):
            return match
    return None


def _set_number(block: str, key: str, value: int) -> str:
    return re.sub(rf"(?im)^(\s*{key}\s*=\s*)\d+", lambda m: f"{m.group(1)}{value}", block,
                  count=1)


def _place(cube: Any, kind: str, name: str, nbytes: int, size: int) -> tuple[str, int]:
    """The new label text and the 1-based start byte of the blob's data."""
    text = cube.label_text
    # After the pixels (and any table), as ISIS seeks past them when the file is short.
    end = max(size, cube.data_offset + cube.data_bytes) + 1
    match = _find_blob(text, kind, name)
    if match is None:
        block = (f"Object = {kind}\n  Name      = {name}\n  StartByte = {end}\n"
                 f"  Bytes     = {nbytes}\nEnd_Object\n\n")
        last = list(_END_RE.finditer(text))
        if not last:
            raise CubeError(f"{cube.path}: no top-level End in the label")
        at = last[-1].start()
        gap = "" if text[:at].endswith("\n\n") else "\n"  # ISIS's blank line between objects
        return text[:at] + gap + block + text[at:], end
    obj = find_object(cube.label, kind, name)  # the numbers; the text keeps its layout
    if obj is None or find_key(obj, f"^{kind}") is not None:
        raise OutputError(f"{cube.path}: its {kind} {name} lives in a detached file; "
                          "attach it first (ISIS cubeatt) to update it")
    old_start = require_int(obj, "StartByte", cube.path, kind, minimum=1)
    old_bytes = require_int(obj, "Bytes", cube.path, kind, minimum=0)
    start = end
    if nbytes <= old_bytes or (old_start + old_bytes == size + 1 and size + 1 >= end):
        start = old_start  # it fits where it was, or that was the end of the file
    block = _set_number(_set_number(match.group(0), "StartByte", start), "Bytes", nbytes)
    return text[:match.start()] + block + text[match.end():], start


def write_blob(path: str | PathLike[str], kind: str, name: str, data: bytes) -> Path:
    """Write ``data`` as the cube's ``Object = kind`` named ``name`` (replacing one of that
    kind and name), through a copy that replaces the cube. Returns the cube's path.

    Raises OutputError (detached label, no room in the label area, not writable, disk
    full) or the reader's errors for a file that is not an attached ISIS cube; the cube is
    then untouched.
    """
    given = Path(path)
    cube = open_cube(given)
    target = given.resolve()  # through a symlink: update the file it names
    if cube.data_path.resolve() != target:
        raise OutputError(f"{given}: a detached label; write the {kind} into the cube file "
                          "(or attach it with ISIS cubeatt)")
    if not os.access(target, os.W_OK):
        raise OutputError(f"{given}: not writable; check its permissions")
    label_obj = get_object(cube.label, "Label")
    if label_obj is None:
        raise OutputError(f"{given}: no 'Object = Label' with the label area's Bytes; not "
                          "a cube ISIS wrote")
    label_bytes = require_int(label_obj, "Bytes", given, "Label", minimum=1)
    size = target.stat().st_size
    text, start = _place(cube, kind, name, len(data), size)
    head = text.encode("utf-8")
    if label_bytes > cube.data_offset:
        raise CubeError(f"{given}: Label Bytes = {label_bytes} overlaps the pixels (from "
                        f"byte {cube.data_offset + 1}); the label is damaged")
    if len(head) >= label_bytes:
        raise OutputError(f"{given}: the label area ({label_bytes} bytes) has no room for "
                          f"the {kind} object (as ISIS: 'Label space is full')")
    with atomic_replace(target, f"the {kind}") as tmp:
        shutil.copyfile(target, tmp)
        shutil.copymode(target, tmp)
        with open(tmp, "r+b") as f:
            f.write(head + b"\x00" * (label_bytes - len(head)))
            f.seek(start - 1)
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
    log.info("%s: %s %s written (%d bytes at byte %d)", given, kind, name, len(data), start)
    return given


def write_footprint(path: str | PathLike[str], polygon: Any) -> Path:
    """Write a lon/lat MULTIPOLYGON as the cube's footprint (``Object = Polygon``, ``Name
    = Footprint``, WKT as footprintinit writes it)."""
    return write_blob(path, "Polygon", "Footprint", footprint_wkt(polygon))
