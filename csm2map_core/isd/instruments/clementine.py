"""Clementine UVVIS, HIRES, NIR and LWIR: ISIS's Clementine camera classes.

All four (isis/src/clementine/objs/*Camera): exposure centre = UTC StartTime (the start
of the exposure, Clementine EDR SIS) + ExposureDuration (ms) / 2; focal-plane origin
INS<ik>_BORESIGHT_SAMPLE/LINE (ISIS pixels, so CSM = - 0.5); focal length and pitch
from the IK, except NIR, whose focal length ISIS takes per filter from a table of
pixel focal lengths (times the IK's pixel pitch). Distortion:

- UVVIS: ClementineUvvisDistortionMap, u = d + (d - PP) dr + decentering, dr = OD_K[0]
  + OD_K[1] r^2 + OD_K[2] r^4, with the decentering terms INS<ik>_DECENTER: our
  ``clementineuvvis`` block (Chandrayaan1M3DistortionMap's formula, docs/distortion.md);
- HIRES: none (CameraDistortionMap without coefficients);
- NIR: RadialDistortionMap(K1 = -0.0006364), u = d (1 + K1 r^2): ``radial`` [0, -K1, 0];
- LWIR: RadialDistortionMap(0): none.
"""

from __future__ import annotations

from typing import Any

from ...errors import LabelError
from .base import BuildContext, frame_time, label_float, label_text
from .frame_isd import frame_isd

__all__ = ["build", "KEYS", "DESCRIPTION", "NIR_FOCAL_PIXELS", "NIR_K1"]

DESCRIPTION = "Clementine UVVIS, HIRES, NIR, LWIR (CLEMENTINE 1)"
KEYS = [("CLEMENTINE 1", name) for name in ("UVVIS", "HIRES", "NIR", "LWIR")]

#: ISIS NirCamera: focal length in pixels per filter (no kernel holds it).
NIR_FOCAL_PIXELS = {"A": 2548.2642, "B": 2530.8958, "C": 2512.6589, "D": 2509.0536,
                    "E": 2490.7378, "F": 2487.8694}
#: ISIS NirCamera: RadialDistortionMap(this, -0.0006364) (no kernel holds it).
NIR_K1 = -0.0006364


def _filter(ctx: BuildContext) -> str:
    band = ctx.cube.group("BandBin") or {}
    name = str(band.get("FilterName", "")).strip().upper()
    if name not in NIR_FOCAL_PIXELS:
        raise LabelError(f"{ctx.path}: BandBin FilterName = {name!r}; Clementine NIR has "
                         f"filters {', '.join(NIR_FOCAL_PIXELS)}")
    return name


def _uvvis_distortion(ctx: BuildContext) -> dict[str, Any]:
    ik, pool = ctx.ikid, ctx.pool
    return {"clementineuvvis": {
        "principal_point": pool.require_list(f"INS{ik}_PP", 2),
        "coefficients": (pool.require_list(f"INS{ik}_OD_K") + [0.0, 0.0, 0.0])[:3],
        "decentering": pool.require_list(f"INS{ik}_DECENTER", 2)}}


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a Clementine ISD."""
    ik, pool = ctx.ikid, ctx.pool
    instrument = label_text(ctx, "InstrumentId").upper()
    focal_length = (NIR_FOCAL_PIXELS[_filter(ctx)] * pool.require_float(f"INS{ik}_PIXEL_PITCH")
                    if instrument == "NIR" else pool.require_float(f"INS{ik}_FOCAL_LENGTH"))
    if instrument == "UVVIS":
        distortion = _uvvis_distortion(ctx)
    elif instrument == "NIR":
        distortion = {"radial": {"coefficients": [0.0, -NIR_K1, 0.0]}}
    else:
        distortion = {"radial": {"coefficients": [0.0, 0.0, 0.0]}}

    def recipe() -> float:
        start = ctx.source.utc_to_et(label_text(ctx, "StartTime"))
        return start + label_float(ctx, "ExposureDuration") / 1000.0 / 2.0

    return frame_isd(ctx, sensor_name=instrument, focal_length=focal_length, summing=1.0,
                     distortion=distortion, center_time=frame_time(ctx, recipe))
