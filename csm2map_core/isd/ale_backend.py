"""ISDs made by ale itself, for instruments our drivers do not cover (optional).

ale is not on PyPI (conda-forge has it), so it is never required: ``--isd-backend ale``
imports it on use and says how to get it when it is missing.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from typing import Any

from ..errors import BackendUnavailableError, IsdError
from .builder import parse_isd_json

__all__ = ["isd_from_ale"]


def isd_from_ale(path: str | os.PathLike[str],
                 kernels: Iterable[str | os.PathLike[str]] | None = None) -> dict[str, Any]:
    """The ISD ale's ``loads`` makes of a cube or label (``kernels``: ale's props)."""
    try:
        import ale
    except ImportError as exc:
        raise BackendUnavailableError(
            "--isd-backend ale needs ale, which is not on PyPI: install it with "
            "'conda install -c conda-forge ale', or use the native ISD builder") from exc
    props = {"kernels": [os.fspath(k) for k in kernels]} if kernels else {}
    try:
        text = ale.loads(os.fspath(path), props=props, formatter="ale")
    except Exception as exc:  # ale raises many kinds; each means "no ISD for this cube"
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise IsdError(f"{path}: ale could not build an ISD ({first[:200]})") from exc
    return parse_isd_json(text, os.fspath(path))
