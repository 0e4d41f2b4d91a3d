"""The ``reseau`` distortion block of the reseau cameras (Viking VIS, Mariner 10, Voyager).

ISIS's ReseauDistortionMap (isis/src/base/objs/ReseauDistortionMap) maps the image's
refined reseau marks (the label's Reseaus group) onto the camera's master reseau
positions, read from ``$<mission>/reseaus/<camera>MasterReseaus.pvl`` under
``$ISISDATA`` (Dimensions: UndistortedSamples/Lines; MasterReseaus: Line, Sample). The
model itself is :mod:`csm2map_core.camera.isis_reseau` (docs/distortion.md). Without the
master file ISIS's camera cannot be built (Viking, Mariner 10) or has no distortion
(Voyager); csm2map then builds the ISD without the reseau warp and warns once that the
product will differ from cam2map's by it.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from ...cube.label import get_object, parse_label, plain
from ...errors import LabelError
from ..isisdata import resolve_isis_path
from .base import BuildContext

__all__ = ["reseau_distortion", "NO_DISTORTION"]

log = logging.getLogger(__name__)

NO_DISTORTION: dict[str, Any] = {"radial": {"coefficients": [0.0, 0.0, 0.0]}}


def _numbers(group: dict[str, Any], key: str, where: str) -> list[float]:
    value: Any = group.get(key)
    values: list[Any] = value if isinstance(value, list) else [value]
    try:
        return [float(v) for v in values]
    except (TypeError, ValueError):
        raise LabelError(f"{where}: {key} = {value!r} is not a list of numbers") from None


def _master(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise LabelError(f"{path}: cannot read the master reseau file ({exc.strerror or exc})"
                         ) from exc
    module = parse_label(text, path)
    dims, master = get_object(module, "Dimensions"), get_object(module, "MasterReseaus")
    if dims is None or master is None:
        raise LabelError(f"{path}: no Dimensions or MasterReseaus group; it is not an ISIS "
                         "master reseau file")
    dims, master = plain(dims), plain(master)
    try:
        sizes = {k: float(dims[k]) for k in ("UndistortedSamples", "UndistortedLines")}
    except (KeyError, TypeError, ValueError):
        raise LabelError(f"{path}: Dimensions needs UndistortedSamples and UndistortedLines"
                         ) from None
    return {**sizes, "samples": _numbers(master, "Sample", str(path)),
            "lines": _numbers(master, "Line", str(path))}


def reseau_distortion(ctx: BuildContext, master: str, pixel_pitch: float,
                      origin: tuple[float, float]) -> dict[str, Any]:
    """The ``reseau`` block for ISIS master file ``master`` (``$viking1/reseaus/...``),
    the camera's pixel pitch (mm) and focal-plane origin (ISIS sample, line); no
    distortion, with a warning, when the master file is not found."""
    path = resolve_isis_path(master)
    if path is None:
        log.warning("%s: master reseau file %s not found under $ISISDATA: the ISD has no "
                    "reseau distortion, so the product will differ from cam2map's by the "
                    "reseau warp (several pixels)", ctx.path, master)
        return NO_DISTORTION
    reseaus = ctx.cube.group("Reseaus")
    if reseaus is None:
        raise LabelError(f"{ctx.path}: no Reseaus group, which ISIS's reseau distortion map "
                         "needs; ingest the image again with ISIS")
    refined_s = _numbers(reseaus, "Sample", f"{ctx.path}: Reseaus")
    refined_l = _numbers(reseaus, "Line", f"{ctx.path}: Reseaus")
    mast = _master(path)
    if not len(refined_s) == len(refined_l) == len(mast["samples"]) == len(mast["lines"]):
        raise LabelError(f"{ctx.path}: {len(refined_s)} reseau samples and {len(refined_l)} "
                         f"lines in the label, {len(mast['samples'])} / {len(mast['lines'])} "
                         f"in {path}; they must match (ISIS's ReseauDistortionMap)")
    return {"reseau": {
        "pixel_pitch": pixel_pitch,
        "detector_origin_sample": origin[0], "detector_origin_line": origin[1],
        "undistorted_samples": mast["UndistortedSamples"],
        "undistorted_lines": mast["UndistortedLines"],
        "master_samples": mast["samples"], "master_lines": mast["lines"],
        "refined_samples": refined_s, "refined_lines": refined_l}}
