"""The kernel pool of furnished kernels as a :class:`KernelPool` the drivers read.

Drivers read constants with ``pool.require_float("INS-74021_FOCAL_LENGTH")`` on both
routes. On the kernel route the value comes from CSPICE's pool (``gdpool`` /
``gcpool``) when the furnished kernels define it, else from the label's NaifKeywords
(ale's precedence); numbers are floats, a single value a scalar, as NaifKeywords.
Every value read, and every variable matching the ISD patterns (ale's
``naif_keywords``: ``INS<ik>_*``, ``BODY<target>_*``, ``FRAME_<ik>_*``, ...) ends up in
``values``, which becomes the ISD's ``naif_keywords``. Use it only while the kernels are
furnished (inside :func:`~csm2map_core.isd.naif.furnish.furnished`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import spiceypy

from ..naif_kernels import KernelPool

__all__ = ["LivePool", "pool_value", "pool_names"]

_MAX_VALUES = 4096


def pool_value(name: str) -> Any:
    """A pool variable as NaifKeywords holds it (scalar or list), or None if undefined."""
    with spiceypy.no_found_check():
        n, kind, found = spiceypy.dtpool(name)
        if not found or n == 0:
            return None
        if kind == "C":
            values, _ = spiceypy.gcpool(name, 0, min(n, _MAX_VALUES))
            out: list[Any] = [str(v) for v in values]
        else:
            values, _ = spiceypy.gdpool(name, 0, min(n, _MAX_VALUES))
            out = [float(v) for v in values]
    return out[0] if len(out) == 1 else out


def pool_names(pattern: str) -> list[str]:
    """Names of the pool variables matching a CSPICE ``gnpool`` template (``*`` and ``%``)."""
    names: list[str] = []
    with spiceypy.no_found_check():
        start = 0
        while True:
            batch, found = spiceypy.gnpool(pattern, start, 100)
            if not found or not batch:
                return names
            names.extend(batch)
            if len(batch) < 100:
                return names
            start += len(batch)


@dataclass
class LivePool(KernelPool):
    """A :class:`KernelPool` backed by the furnished kernels (see module docstring)."""

    @classmethod
    def collect(cls, patterns: Iterable[str], naif_keywords: Mapping[str, Any] | None,
                cube: str = "") -> LivePool:
        """The label's NaifKeywords, then every pool variable matching ``patterns``."""
        pool = cls(cube=cube)
        for key, value in (naif_keywords or {}).items():
            pool.values[str(key)] = value
            pool.sources[str(key)] = "NaifKeywords"
        pool.add_patterns(patterns)
        return pool

    def add_patterns(self, patterns: Iterable[str]) -> None:
        """Read every pool variable matching the ``gnpool`` templates into ``values``."""
        for pattern in patterns:
            for name in pool_names(pattern):
                self._fetch(name)

    def _fetch(self, key: str) -> Any:
        value = pool_value(key)
        if value is not None:
            self.values[key] = value
            self.sources[key] = "kernel pool"
        return value

    def __contains__(self, key: str) -> bool:
        return self._fetch(key) is not None or key in self.values

    def get(self, key: str, default: Any = None) -> Any:
        """Value of ``key`` (kernel pool first, then NaifKeywords) or ``default``."""
        value = self._fetch(key)
        return value if value is not None else self.values.get(key, default)

    def require(self, key: str) -> Any:
        """Value of ``key``; KernelError naming the kernel to supply if absent."""
        value = self._fetch(key)
        return value if value is not None else super().require(key)
