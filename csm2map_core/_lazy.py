"""Lazy exports for the package's doors (PEP 562).

Each stage's ``__init__`` names what it exports and from which of its modules; a name
is imported on first use, so that importing one module of a stage (or ``isistools
--version``) does not import the whole stage, numba and GDAL with it.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["lazy_exports"]


def lazy_exports(package: str, exports: Mapping[str, tuple[str, ...]]
                 ) -> tuple[Callable[[str], Any], Callable[[], list[str]], list[str]]:
    """``__getattr__``, ``__dir__`` and ``__all__`` of ``package``.

    ``exports`` maps each module of the package to the names it exports.
    """
    home = {name: module for module, names in exports.items() for name in names}

    def __getattr__(name: str) -> Any:
        module = home.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{module}"), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted({*home, *vars(sys.modules[package])})

    return __getattr__, __dir__, list(home)
