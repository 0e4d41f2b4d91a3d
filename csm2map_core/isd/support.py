"""Whether csm2map can build a cube's ISD, and by which route (``cube-info``'s answer).

:func:`instrument_support` names the route :func:`~csm2map_core.isd.builder.isd_route`
would take (``tables``, ``kernels (label)``, ``kernels (--kernel)``, or ``none`` and
why), the instrument driver (or why the instrument is unsupported), and, on the table
route, whether the ISD actually builds (it is cheap there: the tables are read, no
kernel is furnished) and which bands share a geometry (:func:`band_geometry`). On the
kernel routes the build is not tried (``isistools isd`` does it).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

from ..cube.reader import Cube
from ..errors import Csm2MapError, NotSpiceinitError, UnsupportedInstrumentError
from .builder import band_isds, isd_route
from .instruments import GENERIC_FRAME, Builder, lookup
from .instruments.base import FRAME, LINE_SCANNER, PUSH_FRAME

__all__ = ["instrument_support", "band_geometry", "MODEL_KINDS"]

#: usgscsm's model names as ``cube-info`` says them.
MODEL_KINDS = {LINE_SCANNER: "line scanner", FRAME: "frame", PUSH_FRAME: "push frame"}


def _driver(spacecraft: Any, instrument_id: Any) -> str | None:
    found = lookup(spacecraft, instrument_id)
    if isinstance(found, Builder):
        return found.description
    return None if found is None else f"unsupported: {found}"


def band_geometry(isds: Sequence[dict[str, Any]]) -> str:
    """Which bands share a geometry, from :func:`~csm2map_core.isd.builder.band_isds`'s
    list (bands sharing one share the dict), e.g. ``"10 bands, each its own geometry"``,
    ``"all 5 bands share one geometry"``, ``"4 bands, 2 geometries: bands 1, 3 | 2, 4"``."""
    groups: dict[int, list[int]] = {}
    for band, isd in enumerate(isds, start=1):
        groups.setdefault(id(isd), []).append(band)
    n = len(isds)
    if n == 1:
        return "1 band"
    if len(groups) == 1:
        return f"all {n} bands share one geometry"
    if len(groups) == n:
        return f"{n} bands, each its own geometry (ISIS's camera sets it per band)"
    parts = " | ".join(", ".join(str(b) for b in bands) for bands in groups.values())
    return f"{n} bands, {len(groups)} geometries: bands {parts}"


def instrument_support(cube: Cube, path: str | os.PathLike[str] | None = None
                       ) -> dict[str, str]:
    """``{"isd_route", "instrument_support", "isd", "band_geometry"}`` for a cube (module
    docstring). ``path`` is the file to build from (default ``cube.path``)."""
    instrument = cube.group("Instrument") or {}
    spacecraft, instrument_id = instrument.get("SpacecraftName"), instrument.get("InstrumentId")
    bands = cube.shape[0]
    try:
        route = isd_route(cube)
    except NotSpiceinitError as exc:
        route = f"none: {exc}"
    unknown = "1 band" if bands == 1 else f"{bands} bands, geometry not known (no ISD)"
    if not instrument:
        return {"isd_route": route, "instrument_support": "unsupported: no Instrument group "
                "(a map-projected or derived cube)", "isd": "not built",
                "band_geometry": unknown}
    driver = _driver(spacecraft, instrument_id)
    if driver is not None and driver.startswith("unsupported"):
        return {"isd_route": route, "instrument_support": driver, "isd": "not built",
                "band_geometry": unknown}
    if route != "tables":
        found = lookup(spacecraft, instrument_id)
        geometry = unknown
        if isinstance(found, Builder) and bands > 1:
            geometry = (f"{bands} bands: ISIS's camera sets the geometry per band (one ISD "
                        "each)" if found.band_dependent
                        else f"all {bands} bands share one geometry")
        return {"isd_route": route,
                "instrument_support": driver or "no driver by name (the generic frame "
                "builder is tried when the ISD is built)",
                "isd": "not tried (kernel route: run isistools isd)", "band_geometry": geometry}
    try:
        isds = band_isds(path or cube.path)
    except UnsupportedInstrumentError as exc:
        why = str(exc) if driver is not None else (
            f"no driver for SpacecraftName = {spacecraft!r}, InstrumentId = {instrument_id!r}, "
            "and the generic frame builder does not fit it; pass an ISD made elsewhere "
            "(ale) with --isd")
        return {"isd_route": route, "instrument_support": f"unsupported: {why}",
                "isd": "not built", "band_geometry": unknown}
    except Csm2MapError as exc:
        return {"isd_route": route, "instrument_support": driver or GENERIC_FRAME.description,
                "isd": f"fails: {exc}", "band_geometry": unknown}
    model = MODEL_KINDS[isds[0]["name_model"]]
    return {"isd_route": route,
            "instrument_support": driver or f"generic {GENERIC_FRAME.description}",
            "isd": f"builds ({model})", "band_geometry": band_geometry(isds)}
