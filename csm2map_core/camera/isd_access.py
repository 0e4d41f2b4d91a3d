"""Checked access to the keys of an ISD (the ale/usgscsm Image Support Data JSON).

Every lookup names the dotted key path in its error, so that a broken ISD says exactly
what is missing: ``IsdError: ctx.json: key 'focal_length_model.focal_length' missing; ...``.
Units follow the ISD: positions in km unless a ``unit`` key says ``m``, radii in the unit
of ``radii.unit`` (km by default), times in ephemeris seconds.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import IsdError

__all__ = [
    "IsdReader",
    "isd_and_name",
    "unit_to_metres",
]

_UNITS = {"m": 1.0, "meters": 1.0, "metres": 1.0, "km": 1000.0, "kilometers": 1000.0}


def unit_to_metres(unit: str | None, default: float = 1000.0) -> float:
    """Factor turning a value in ``unit`` into metres (``None`` -> ``default``)."""
    if unit is None:
        return default
    factor = _UNITS.get(str(unit).strip().lower())
    if factor is None:
        raise IsdError(f"unit {unit!r} is not a length unit; use 'km' or 'm'")
    return factor


def isd_and_name(isd: Mapping[str, Any] | str | Path) -> tuple[dict[str, Any], str]:
    """Return ``(isd_dict, name)`` from a dict, a JSON file path or a JSON string.

    Files are read (and their keys validated) by :func:`csm2map_core.isd.load_isd`;
    ``name`` is the file name (or ``"<isd>"``) used in error messages.
    """
    if isinstance(isd, Mapping):
        return dict(isd), "<isd>"
    from ..isd.builder import load_isd, parse_isd_json

    if isinstance(isd, Path) or (isinstance(isd, str) and not isd.lstrip().startswith("{")):
        return load_isd(isd), Path(isd).name
    return parse_isd_json(isd), "<isd>"


class IsdReader:
    """Typed, checked look-ups in one ISD; errors name the file and the dotted key."""

    def __init__(self, data: Mapping[str, Any], name: str = "<isd>") -> None:
        self.data = data
        self.name = name

    def error(self, key: str, what: str, fix: str = "regenerate the ISD (ale) or fix the key"
              ) -> IsdError:
        """An :class:`IsdError` about ``key`` in one line."""
        return IsdError(f"{self.name}: key {key!r} {what}; {fix}")

    def has(self, key: str) -> bool:
        """True when the dotted ``key`` exists (and is not null)."""
        try:
            return self._walk(key) is not None
        except IsdError:
            return False

    def _walk(self, key: str) -> Any:
        node: Any = self.data
        for part in key.split("."):
            if not isinstance(node, Mapping) or part not in node:
                raise self.error(key, "missing")
            node = node[part]
        return node

    def get(self, key: str, default: Any = ...) -> Any:
        """The raw value at ``key``; ``default`` when given and the key is absent/null."""
        try:
            value = self._walk(key)
        except IsdError:
            if default is not ...:
                return default
            raise
        if value is None:
            if default is not ...:
                return default
            raise self.error(key, "is null")
        return value

    def float(self, key: str, default: Any = ...) -> float:
        """A finite float at ``key``."""
        value = self.get(key, default)
        try:
            out = float(value)
        except (TypeError, ValueError):
            raise self.error(key, f"is {value!r}, not a number") from None
        if not np.isfinite(out):
            raise self.error(key, f"is {value!r}, not a finite number")
        return out

    def array(self, key: str, shape: tuple[int | None, ...] | None = None,
              default: Any = ...) -> np.ndarray:
        """A finite float64 array at ``key``; ``shape`` entries of ``None`` are free."""
        value = self.get(key, default)
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise self.error(key, "is not a numeric array") from None
        if shape is not None:
            ok = arr.ndim == len(shape) and all(
                want is None or want == got for want, got in zip(shape, arr.shape, strict=False))
            if not ok:
                want = "x".join("N" if s is None else str(s) for s in shape)
                raise self.error(key, f"has shape {arr.shape}, expected {want}")
        if not np.all(np.isfinite(arr)):
            raise self.error(key, "holds non-finite values")
        return arr

    def times(self, key: str) -> np.ndarray:
        """Ephemeris times at ``key``: a non-empty, strictly increasing 1-D array."""
        t = self.array(key, (None,))
        if t.size == 0:
            raise self.error(key, "is empty")
        if t.size > 1 and not np.all(np.diff(t) > 0):
            raise self.error(key, "is not strictly increasing (ephemeris times out of order)",
                             "sort the records by time or regenerate the ISD")
        return t
