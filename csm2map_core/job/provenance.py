"""What a product records of how it was made: the camera (tables, kernels, ISD or CSM
state, its model, a hash, the adjusted parameters), the shape (ellipsoid or DEM and its
hash), the kernels, csm2map's version and parameters.

The keys are GDAL metadata items of the GeoTIFF and keywords of the sidecar's
``Csm2mapProvenance`` group; ASP's mapproject keys (``INPUT_IMAGE_FILE``,
``CAMERA_MODEL_TYPE``, ``CAMERA_FILE``, ``DEM_FILE``, ``BUNDLE_ADJUST_PREFIX``) are set
as ASP writes them, so that ASP's tools that read them (mapproject's re-use of a
product's camera, stereo on map-projected images) find the camera. docs/csm_state.md
lists them.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import fields
from pathlib import Path
from typing import Any

from .._version import __version__

__all__ = ["provenance", "file_sha256", "PROVENANCE_GROUP"]

#: The sidecar's (and an ISIS-format product's) group of these keys.
PROVENANCE_GROUP = "Csm2mapProvenance"


def file_sha256(path: str | os.PathLike[str]) -> str:
    """SHA-256 of a file, read in 16 MiB pieces."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 24), b""):
            h.update(chunk)
    return h.hexdigest()


def provenance(params: Any, projector: Any) -> dict[str, str]:
    """The provenance of the product ``params`` asks for, made by ``projector``."""
    cam = projector.camera
    out: dict[str, str] = {"CSM2MAP_VERSION": __version__,
                           "INPUT_IMAGE_FILE": os.path.abspath(params.input),
                           "CAMERA_MODEL_TYPE": "csm", "BUNDLE_ADJUST_PREFIX": "NONE"}
    if cam is not None:
        # ASP's session types: a cube seen through its SPICE is an "isis" camera, a state
        # (in the cube or a file) or an ISD file a "csm" one
        if cam.kind in ("tables", "kernels"):
            out["CAMERA_MODEL_TYPE"] = "isis"
        out["CAMERA_SOURCE"] = cam.kind
        out["CAMERA_MODEL_NAME"] = cam.model_name
        out["CAMERA_FILE"] = os.path.abspath(cam.path)
        out["CAMERA_STATE_SHA256" if cam.state is not None else "CAMERA_ISD_SHA256"] = \
            cam.digest
        adjusted = cam.adjusted_parameters()
        if adjusted:
            out["CAMERA_ADJUSTED_PARAMETERS"] = ", ".join(f"{k}={v!r}"
                                                          for k, v in adjusted.items())
        if cam.kernels:
            out["KERNELS"] = ", ".join(cam.kernels)
    shape = projector.shape
    dem = getattr(shape, "path", None)
    if dem is not None:
        out["SHAPE_MODEL"] = "dem"
        out["DEM_FILE"] = os.path.abspath(dem)
        out["DEM_SHA256"] = file_sha256(dem)
    else:
        a, b, c = projector.sensor.triaxial_radii
        out["SHAPE_MODEL"] = f"ellipsoid {a!r} {b!r} {c!r} m"
    # what made the pixels: not the product's own name, nor the threads (never change them)
    values = {f.name: getattr(params, f.name) for f in fields(params)
              if f.name not in ("output", "jobs")}
    out["CSM2MAP_PARAMETERS"] = json.dumps(
        {k: (_absolute(v) if isinstance(v, Path) else [_absolute(x) for x in v]
             if isinstance(v, tuple) else v) for k, v in values.items() if v is not None},
        sort_keys=True)
    return out


def _absolute(path: Path) -> str:
    """A file that exists here as an absolute path (a template name as it is)."""
    return os.path.abspath(path) if Path(path).exists() else str(path)
