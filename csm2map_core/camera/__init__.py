"""Stage 3, the camera: an ISD -> a sensor model (native numpy + numba, or usgscsm).

In: a usgscsm ISD (a dict, a JSON file path or a JSON string). Out: an immutable
:class:`SensorModel` with vectorised ground <-> image, rays and sun positions.

``sensor_from_isd(isd)`` builds a :class:`SensorModel` from an ISD dict, a JSON file
path or a JSON string. The native models reproduce usgscsm's line-scan and frame models
(``name_model`` USGS_ASTRO_LINE_SCANNER_SENSOR_MODEL / USGS_ASTRO_FRAME_SENSOR_MODEL /
USGS_ASTRO_PUSH_FRAME_SENSOR_MODEL);
``backend="usgscsm"`` wraps the csmapi + usgscsm Python bindings with the same API.
Image coordinates are CSM (first pixel centre at 0.5, 0.5), ground body-fixed metres.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..errors import SensorModelError
from .base import SensorModel
from .frame import FrameModel
from .isd_access import IsdReader, isd_and_name
from .linescan import LineScanModel
from .pushframe import PushFrameModel

__all__ = ["sensor_from_isd", "SensorModel", "LineScanModel", "FrameModel", "PushFrameModel",
           "MODEL_NAMES"]

MODEL_NAMES: dict[str, type[LineScanModel | FrameModel]] = {
    "USGS_ASTRO_LINE_SCANNER_SENSOR_MODEL": LineScanModel,
    "USGS_ASTRO_FRAME_SENSOR_MODEL": FrameModel,
    "USGS_ASTRO_PUSH_FRAME_SENSOR_MODEL": PushFrameModel,
}


def sensor_from_isd(isd: Mapping[str, Any] | str | Path, backend: str = "native") -> SensorModel:
    """Build the sensor model of an ISD (dict, path to a JSON file, or JSON text).

    ``backend``: ``"native"`` (default) or ``"usgscsm"`` (needs csmapi + usgscsm; raises
    BackendUnavailableError when they are not importable). Raises IsdError naming the
    key for malformed ISDs, SensorModelError for an unsupported ``name_model``.
    """
    data, name = isd_and_name(isd)
    if backend == "usgscsm":
        from .usgscsm_backend import UsgsCsmModel

        return UsgsCsmModel(data, name)
    if backend != "native":
        raise SensorModelError(f"backend={backend!r} is unknown; use 'native' or 'usgscsm'")
    reader = IsdReader(data, name)
    model_name = reader.get("name_model")
    cls = MODEL_NAMES.get(str(model_name))
    if cls is None:
        raise SensorModelError(
            f"{name}: name_model {model_name!r} is not supported natively; use one of "
            f"{sorted(MODEL_NAMES)} or backend='usgscsm'")
    return cls(reader)


