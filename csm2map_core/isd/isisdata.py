"""Resolve ISIS ``$mission/...`` paths (as labels write them) under ``$ISISDATA``."""

from __future__ import annotations

import os
import re
from pathlib import Path

__all__ = ["resolve_isis_path", "isisdata_root"]

_VARIABLE = re.compile(r"^\$(\{)?([A-Za-z0-9_]+)(?(1)\})(.*)$")


def isisdata_root() -> Path | None:
    """``$ISISDATA`` (or the older ``$ISIS3DATA``) when set."""
    root = os.environ.get("ISISDATA") or os.environ.get("ISIS3DATA")
    return Path(root) if root else None


def resolve_isis_path(text: str) -> Path | None:
    """The file a label's ``$base/dems/x.cub`` names, or None where it cannot be found.

    ``$base`` and every mission variable live under ``$ISISDATA/<name>``; an
    environment variable of the same name (``$base=/data/base``) takes precedence.
    Plain paths are returned as they are when they exist.
    """
    match = _VARIABLE.match(text.strip())
    if not match:
        path = Path(text).expanduser()
        return path if path.exists() else None
    name, rest = match.group(2), match.group(3).lstrip("/")
    candidates = []
    if os.environ.get(name):
        candidates.append(Path(os.environ[name]) / rest)
    root = isisdata_root()
    if root is not None:
        candidates.append(root / name / rest)
    return next((c for c in candidates if c.exists()), None)
