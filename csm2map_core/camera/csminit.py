"""ISIS's csminit: attach a CSM model state to a cube, so that ISIS (>= 8) and ASP see
the cube through that state instead of SPICE.

The label changes are csminit's (isis/src/base/apps/csminit/csminit.cpp), set out in
docs/csm_state.md: the state as ``Object = String`` / ``Name = CSMState`` with
``ModelName`` and ``PluginName``; a ``CsmInfo`` group; ``Kernels:ShapeModel`` (a DEM or
``Null``) and spiceinit's Kernels keywords removed; the SPICE tables, CameraStatistics,
the footprint and NaifKeywords removed, NaifKeywords written again from the ISD's
``naif_keywords`` when csminit was given an ISD (ours: also the ISD it builds from the
cube's own SPICE when given neither a state nor an ISD).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..cube.history import history_update
from ..cube.reader import open_cube
from ..cube.rewrite import BlobSpec, rewrite_cube
from ..errors import OptionError
from .source import _check_size
from .state import (
    PLUGIN_NAME,
    CsmState,
    read_state,
    reference_time,
    sensor_from_state,
    state_from_isd,
)

__all__ = ["csminit", "REMOVED_KERNEL_KEYWORDS", "REMOVED_BLOBS", "csm_info_group"]

log = logging.getLogger(__name__)

#: spiceinit's Kernels keywords that csminit deletes.
REMOVED_KERNEL_KEYWORDS = (
    "LeapSecond", "TargetAttitudeShape", "TargetPosition", "InstrumentPointing",
    "InstrumentPointingQuality", "Instrument", "SpacecraftClock",
    "InstrumentPositionQuality", "InstrumentPosition", "InstrumentAddendum", "EXTRA",
    "Source", "SpacecraftPointing", "SpacecraftPosition", "CameraVersion", "ElevationModel",
    "Frame", "StartPadding", "EndPadding", "RayTraceEngine", "OnError", "Tolerance")
#: The objects csminit deletes (kind, Name), before it writes its CSMState blob.
REMOVED_BLOBS = (("String", "CSMState"), ("Table", "InstrumentPointing"),
                 ("Table", "InstrumentPosition"), ("Table", "BodyRotation"),
                 ("Table", "SunPosition"), ("Table", "CameraStatistics"),
                 ("Polygon", "Footprint"), ("NaifKeywords", None))


CSMINIT_DESCRIPTION = "a CSM model state attached to the cube (csm2map's csminit)"


def csm_info_group(state: CsmState, reference: str) -> dict[str, Any]:
    """csminit's CsmInfo group of a state (``reference``: its ReferenceTime text)."""
    platform, sensor = (("m_platformName", "m_sensorName") if "FRAME_SENSOR" in
                        state.model_name else ("m_platformIdentifier", "m_sensorIdentifier"))
    return {
        "CSMPlatformID": str(state.data.get(platform, "")),
        "CSMInstrumentId": str(state.data.get(sensor, "")),
        "ReferenceTime": reference,
        "ModelParameterNames": list(state.parameter_names),
        "ModelParameterUnits": list(state.parameter_units),
        "ModelParameterTypes": list(state.parameter_types),
    }


def csminit(source: str | os.PathLike[str], out: str | os.PathLike[str] | None = None, *,
            state: str | os.PathLike[str] | None = None,
            isd: str | os.PathLike[str] | None = None,
            shape_model: str | None = None, in_place: bool = False,
            kernels: Sequence[str | os.PathLike[str]] | None = None) -> Path:
    """csminit ``source`` into ``out`` (or into itself with ``in_place``); returns the
    cube written. ``state`` or ``isd`` give the camera; with neither, the ISD built from
    the cube's own SPICE (``kernels`` as for ``isistools isd``). ``shape_model``: a DEM
    path or None / ``Null`` (the ellipsoid)."""
    from ..isd.builder import isd_from_cube, load_isd

    if state is not None and isd is not None:
        raise OptionError("give --state or --isd, not both (as csminit: STATE or ISD)")
    if (out is None) == (not in_place):
        raise OptionError("give TO.cub or --in-place, one of them")
    cube = open_cube(source)
    cube.require_pixels()
    isd_data: dict[str, Any] | None = None
    if state is not None:
        st = read_state(state)
    else:
        isd_data = load_isd(isd) if isd is not None else isd_from_cube(
            source, kernels=list(kernels) if kernels else None)
        st = state_from_isd(isd_data, Path(isd).name if isd is not None else str(source))
    _check_size(st, cube)
    sensor = sensor_from_state(st)  # as csminit's CameraFactory::Create: it must build

    instrument = dict(cube.label["IsisCube"].get("Instrument") or {})
    if "TargetName" not in instrument:
        instrument["TargetName"] = "Unknown"  # radii come from the CSM model
    if "InstrumentId" not in instrument:
        instrument["InstrumentId"] = csm_info_group(st, "")["CSMInstrumentId"]
    kernels_group = dict(cube.label["IsisCube"].get("Kernels") or {})
    kernels_group["ShapeModel"] = shape_model if shape_model and str(shape_model).lower() \
        != "null" else "Null"
    for key in REMOVED_KERNEL_KEYWORDS:
        kernels_group.pop(key, None)
    info = csm_info_group(st, reference_time(st, sensor))
    groups = {"Instrument": instrument, "CsmInfo": info, "Kernels": kernels_group}
    blob = BlobSpec("String", "CSMState", st.text().encode("utf-8"),
                    (("ModelName", st.model_name), ("PluginName", PLUGIN_NAME)))
    objects = []
    naif = (isd_data or {}).get("naif_keywords")
    if isinstance(naif, dict) and naif:
        objects.append(("NaifKeywords", {str(k): v for k, v in naif.items()}))
    dest = Path(source) if in_place else Path(out)  # type: ignore[arg-type]
    dropped, history = history_update(cube, "csminit", CSMINIT_DESCRIPTION, {
        "FROM": source, "TO": None if in_place else out, "STATE": state, "ISD": isd,
        "SHAPEMODEL": shape_model})
    rewrite_cube(cube, dest, groups=groups, remove=[*REMOVED_BLOBS, *dropped],
                 blobs=[blob, history], objects=objects)
    log.info("csminit %s -> %s: %s", source, dest, st.model_name)
    return dest

