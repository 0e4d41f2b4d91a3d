"""Whether csm2map can build a cube's ISD, and by which route (``cube-info``'s answer).

:func:`instrument_support` names the route :func:`~csm2map_core.isd.builder.isd_route`
would take (``tables``, ``kernels (label)``, ``kernels (--kernel)``, or ``none`` and
why), the instrument driver (or why the instrument is unsupported), and, on the table
route, whether the ISD actually builds (it is cheap there: the tables are read, no
kernel is furnished). On the kernel routes the build is not tried (``isistools isd``
does it).
"""

from __future__ import annotations

import os
from typing import Any

from ..cube.reader import Cube
from ..errors import Csm2MapError, NotSpiceinitError, UnsupportedInstrumentError
from .builder import isd_from_cube, isd_route
from .instruments import GENERIC_FRAME, Builder, lookup
from .instruments.base import FRAME, LINE_SCANNER, PUSH_FRAME

__all__ = ["instrument_support", "MODEL_KINDS"]

#: usgscsm's model names as ``cube-info`` says them.
MODEL_KINDS = {LINE_SCANNER: "line scanner", FRAME: "frame", PUSH_FRAME: "push frame"}


def _driver(spacecraft: Any, instrument_id: Any) -> str | None:
    found = lookup(spacecraft, instrument_id)
    if isinstance(found, Builder):
        return found.description
    return None if found is None else f"unsupported: {found}"


def instrument_support(cube: Cube, path: str | os.PathLike[str] | None = None
                       ) -> dict[str, str]:
    """``{"isd_route", "instrument_support", "isd"}`` for a cube (module docstring).

    ``path`` is the file to build from (default ``cube.path``).
    """
    instrument = cube.group("Instrument") or {}
    spacecraft, instrument_id = instrument.get("SpacecraftName"), instrument.get("InstrumentId")
    try:
        route = isd_route(cube)
    except NotSpiceinitError as exc:
        route = f"none: {exc}"
    if not instrument:
        return {"isd_route": route, "instrument_support": "unsupported: no Instrument group "
                "(a map-projected or derived cube)", "isd": "not built"}
    driver = _driver(spacecraft, instrument_id)
    if driver is not None and driver.startswith("unsupported"):
        return {"isd_route": route, "instrument_support": driver, "isd": "not built"}
    if route != "tables":
        return {"isd_route": route,
                "instrument_support": driver or "no driver by name (the generic frame "
                "builder is tried when the ISD is built)",
                "isd": "not tried (kernel route: run isistools isd)"}
    try:
        isd = isd_from_cube(path or cube.path)
    except UnsupportedInstrumentError as exc:
        why = str(exc) if driver is not None else (
            f"no driver for SpacecraftName = {spacecraft!r}, InstrumentId = {instrument_id!r}, "
            "and the generic frame builder does not fit it; pass an ISD made elsewhere "
            "(ale) with --isd")
        return {"isd_route": route, "instrument_support": f"unsupported: {why}",
                "isd": "not built"}
    except Csm2MapError as exc:
        return {"isd_route": route, "instrument_support": driver or GENERIC_FRAME.description,
                "isd": f"fails: {exc}"}
    model = MODEL_KINDS[isd["name_model"]]
    return {"isd_route": route,
            "instrument_support": driver or f"generic {GENERIC_FRAME.description}",
            "isd": f"builds ({model})"}
