"""A cube's History blob, with one more entry: what an ISIS application appends when it
writes a cube (docs/history.md).

The blob's data is PVL text, one ``Object = PROGRAM`` per run, without a final ``End``;
a new entry is the old bytes, a newline, and the new object, so that earlier entries stay
byte for byte. The blob keeps the name of the input's History object (``IsisCube`` when
there is none).
"""

from __future__ import annotations

import datetime
import getpass
import re
import socket
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .._version import __version__
from .label import find_key, format_label
from .label_values import LabelGroup, LabelObject
from .reader import Cube
from .rewrite import BlobSpec
from .tables import read_blob

__all__ = ["HISTORY_NAME", "history_entry", "history_update"]

HISTORY_NAME = "IsisCube"

_FINAL_END = re.compile(r"\nEnd\n?\Z")


def history_entry(program: str, description: str, parameters: Mapping[str, Any]) -> str:
    """The PVL text of one run: the keywords ISIS's applications write (the version is
    csm2map's, not ISIS's) and ``UserParameters``, the parameters given, by ISIS's
    names."""
    entry = LabelObject([
        ("IsisVersion", f"csm2map {__version__}"),
        ("ProgramVersion", __version__),
        ("ProgramPath", str(Path(sys.argv[0]).resolve().parent) if sys.argv[0] else ""),
        ("ExecutionDateTime", datetime.datetime.now().isoformat(timespec="seconds")),
        ("HostName", socket.gethostname()),
        ("UserName", _user()),
        ("Description", description),
        ("UserParameters", LabelGroup([(k.upper(), str(v)) for k, v in parameters.items()
                                       if v is not None])),
    ])
    text = format_label({program: entry}, width=1 << 20)
    return _FINAL_END.sub("\n", text)


def history_update(cube: Cube, program: str, description: str,
                   parameters: Mapping[str, Any]) -> tuple[list[tuple[str, str]], BlobSpec]:
    """The History object to drop from ``cube``'s label and the blob to attach in its
    place (for :func:`csm2map_core.cube.rewrite.rewrite_cube`'s ``remove`` and
    ``blobs``): the cube's history with this run's entry appended."""
    name, old = HISTORY_NAME, b""
    for key, obj in cube.label.items():
        if key == "History" and isinstance(obj, Mapping):
            found = find_key(obj, "Name")
            name = str(obj[found]) if found is not None else HISTORY_NAME
            old = read_blob(obj, "History", cube.path)
            break
    new = history_entry(program, description, parameters).encode("utf-8")
    data = old + b"\n" + new if old else new
    return [("History", name)], BlobSpec("History", name, data)


def _user() -> str:
    try:
        return getpass.getuser()
    except (KeyError, OSError):  # no passwd entry (a container's uid)
        return "unknown"
