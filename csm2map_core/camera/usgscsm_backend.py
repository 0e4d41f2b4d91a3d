"""The SensorModel API over the real usgscsm plugin (csmapi + usgscsm Python bindings).

Optional: ``conda install -c conda-forge usgscsm csmapi`` (no arm64 bindings, no PyPI
wheels). Calls go point by point through SWIG (about 3 us a point), so this backend is
for cross-checking the native models, not for production. Import errors surface as
:class:`~csm2map_core.errors.BackendUnavailableError` when the model is built.
"""

from __future__ import annotations

import json
import logging
import threading
from typing import Any

import numpy as np

from ..errors import BackendUnavailableError, SensorModelError
from .base import SensorModel
from .isd_access import IsdReader

__all__ = ["UsgsCsmModel", "import_csm"]

log = logging.getLogger(__name__)


def import_csm() -> Any:
    """Import csmapi and load the usgscsm plugin; BackendUnavailableError when absent."""
    try:
        import csmapi
        import usgscsm  # noqa: F401  (registers plugins)
    except ImportError as exc:
        raise BackendUnavailableError(
            f"backend='usgscsm' needs csmapi and usgscsm ({exc.name} is not importable); "
            "install them from conda-forge or use backend='native'") from exc
    return csmapi


class UsgsCsmModel(SensorModel):
    """usgscsm's own model behind our API (same units and pixel convention)."""

    #: the SWIG model, the csmapi module, and the lock that serialises calls
    _model: Any
    _csm: Any
    _lock: threading.Lock

    def __init__(self, data: dict[str, Any], name: str = "<isd>") -> None:
        csmapi = import_csm()
        reader = IsdReader(data, name)
        super().__init__(reader)
        isd = csmapi.Isd()
        isd.setFilename(json.dumps(data))  # usgscsm reads JSON ISDs given as the "filename"
        model_name = str(reader.get("name_model"))
        model = None
        for plugin in csmapi.Plugin.getList():
            if plugin.canModelBeConstructedFromISD(isd, model_name):
                model = plugin.constructModelFromISD(isd, model_name)
                break
        if model is None:
            raise SensorModelError(f"{name}: usgscsm cannot build {model_name} from this ISD")
        self._set("_model", model)
        self._set("_csm", csmapi)
        self._set("kind", "linescan" if "LINE_SCANNER" in model_name else "frame")
        # SWIG objects are not known to be re-entrant: one call at a time
        self._set("_lock", threading.Lock())

    def _rays(self, line: np.ndarray, sample: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pos = np.empty((line.size, 3))
        look = np.empty((line.size, 3))
        with self._lock:
            for i in range(line.size):
                locus = self._model.imageToRemoteImagingLocus(
                    self._csm.ImageCoord(float(line[i]), float(sample[i])))
                pos[i] = (locus.point.x, locus.point.y, locus.point.z)
                look[i] = (locus.direction.x, locus.direction.y, locus.direction.z)
        return pos, look

    def image_to_ground(self, line: Any, sample: Any, height: Any = 0.0,
                        ellipsoid: str = "biaxial", miss: str = "closest") -> np.ndarray:
        """usgscsm imageToGround (biaxial; misses give usgscsm's closest point)."""
        if ellipsoid != "biaxial":
            return super().image_to_ground(line, sample, height, ellipsoid, miss)
        shape, (ln, sm, h) = self._pixels(line, sample, height)
        out = np.empty((ln.size, 3))
        with self._lock:
            for i in range(ln.size):
                g = self._model.imageToGround(self._csm.ImageCoord(float(ln[i]), float(sm[i])),
                                              float(h[i]), 1e-8)
                out[i] = (g.x, g.y, g.z)
        return out.reshape((*shape, 3)) if shape else out.reshape(1, 3)

    def ground_to_image(self, xyz: Any, tolerance: float = 1e-6) -> np.ndarray:
        """usgscsm groundToImage with ``desired_precision = tolerance``."""
        g = self._ground(xyz)
        tol = self._check_tolerance(tolerance)
        out = np.empty((g.shape[0], 2))
        with self._lock:
            for i in range(g.shape[0]):
                ip = self._model.groundToImage(self._csm.EcefCoord(*map(float, g[i])), tol)
                out[i] = (ip.line, ip.samp)
        return out

    def line_time(self, line: Any) -> np.ndarray:
        """Ephemeris time of CSM ``line`` (usgscsm getImageTime + centre time)."""
        arr = np.asarray(line, dtype=np.float64)
        flat = arr.reshape(-1)
        out = np.empty(flat.size)
        with self._lock:
            for i in range(flat.size):
                out[i] = self._model.getImageTime(self._csm.ImageCoord(float(flat[i]), 0.0))
        return out.reshape(arr.shape) + self.center_time
