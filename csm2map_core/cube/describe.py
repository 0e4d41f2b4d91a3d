"""A plain summary of an ISIS cube (what ``isistools cube-info`` prints)."""

from __future__ import annotations

from os import PathLike
from typing import Any

from ..errors import TruncatedCubeError
from .reader import Cube, open_cube

__all__ = ["describe_cube", "SPICE_TABLES"]

SPICE_TABLES = ("InstrumentPointing", "InstrumentPosition", "BodyRotation", "SunPosition")


def describe_cube(path: str | PathLike[str]) -> dict[str, Any]:
    """Summarise a cube as an ordered dict of plain values (JSON-serialisable)."""
    cube = open_cube(path)
    bands, lines, samples = cube.shape
    instrument = cube.group("Instrument") or {}
    kernels = cube.group("Kernels") or {}
    mapping = cube.mapping()
    info: dict[str, Any] = {
        "file": str(cube.path),
        "dimensions": f"{samples} samples x {lines} lines x {bands} bands",
        "pixel_type": cube.pixel_type,
        "storage": cube.format,
        "base_multiplier": f"{cube.base} / {cube.multiplier}",
        "spacecraft": instrument.get("SpacecraftName"),
        "instrument": instrument.get("InstrumentId"),
        "target": instrument.get("TargetName") or (mapping or {}).get("TargetName"),
        "spice_tables": [t for t in SPICE_TABLES if cube.has_table(t)] or "none",
        "naif_keywords": "present" if cube.naif_keywords() else "absent",
        "shape_model": kernels.get("ShapeModel"),
        "pixels": cube.pixel_state,
        "footprint": _footprint_state(cube),
        "projected": mapping is not None,
    }
    if mapping is not None:
        info["Mapping"] = {k: mapping[k] for k in mapping}
    return info


def _footprint_state(cube: Cube) -> str:
    try:
        return "present" if cube.footprint() is not None else "absent"
    except TruncatedCubeError:  # a label-only file names a Polygon it does not hold
        return "named in the label, not in this file"
