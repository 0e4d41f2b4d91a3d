"""usgscsm model states: read, write and check them, and turn them into sensor models.

A state is what usgscsm builds from an ISD and keeps (``getModelState``): the model name
on one line, then a JSON object whose ``m_*`` keys hold the resampled position and
attitude tables, the focal plane, the ellipsoid and the adjustable parameters
(``m_currentParameterValue``). ISIS's csminit stores it in a cube, ASP writes it to
``*.adjusted_state.json``, usgscsm 2.1 also writes it as msgpack. The formats, units and
conventions this module relies on are in docs/csm_state.md.

``parse_state`` / ``read_state`` read any of the three forms; ``format_state`` writes
usgscsm's text form; ``state_from_isd`` is usgscsm's ISD -> state (built through our own
models, so that a state with no adjustments gives the camera its ISD gives, to the bit);
``sensor_from_state`` builds the :class:`SensorModel` of a state.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import secrets
import time
from collections.abc import Mapping
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SensorModelError, StateError
from ..isd.quaternions import matrix_to_quaternion, quaternion_to_matrix
from .base import FocalPlane, SensorModel, frozen_array
from .distortion import distortion_from_usgscsm, usgscsm_distortion
from .frame import FrameModel
from .interpolation import lagrange_uniform
from .isd_access import IsdReader
from .linescan import (
    Adjustment,
    LineScanModel,
    _positions,
    _sun_at,
    sensor_to_body_table,
    trajectory_velocities,
)
from .pushframe import PushFrameModel

__all__ = ["CsmState", "parse_state", "read_state", "format_state", "write_state",
           "state_from_isd", "sensor_from_state", "calendar_time", "LINE_SCANNER", "FRAME",
           "PUSH_FRAME", "PLUGIN_NAME"]

log = logging.getLogger(__name__)

LINE_SCANNER = "USGS_ASTRO_LINE_SCANNER_SENSOR_MODEL"
FRAME = "USGS_ASTRO_FRAME_SENSOR_MODEL"
PUSH_FRAME = "USGS_ASTRO_PUSH_FRAME_SENSOR_MODEL"
#: usgscsm's plugin (what csminit records as PluginName).
PLUGIN_NAME = "UsgsAstroPluginCSM"
_OTHER_USGS = {"USGS_ASTRO_SAR_SENSOR_MODEL": "SAR",
               "USGS_ASTRO_PROJECTED_SENSOR_MODEL": "projected"}

#: usgscsm's parameter names (with its padding) of the line scanner and push frame.
SCANNER_PARAMETERS = (
    "IT Pos. Bias   ", "CT Pos. Bias   ", "Rad Pos. Bias  ", "IT Vel. Bias   ",
    "CT Vel. Bias   ", "Rad Vel. Bias  ", "Omega Bias     ", "Phi Bias       ",
    "Kappa Bias     ", "Omega Rate     ", "Phi Rate       ", "Kappa Rate     ",
    "Omega Accl     ", "Phi Accl       ", "Kappa Accl     ", "Focal Bias     ")
FRAME_PARAMETERS = ("X Sensor Position (m)", "Y Sensor Position (m)", "Z Sensor Position (m)",
                    "w", "v1", "v2", "v3")
#: csm::param::Type as usgscsm writes m_parameterType.
PARAMETER_TYPES = ("NONE", "FICTITIOUS", "REAL", "FIXED")

_NEEDED = {
    LINE_SCANNER: ("m_nLines", "m_nSamples", "m_intTimeLines", "m_intTimeStartTimes",
                   "m_intTimes", "m_centerEphemerisTime", "m_focalLength", "m_iTransS",
                   "m_iTransL", "m_detectorSampleOrigin", "m_detectorLineOrigin",
                   "m_majorAxis", "m_minorAxis", "m_t0Ephem", "m_dtEphem", "m_t0Quat",
                   "m_dtQuat", "m_positions", "m_velocities", "m_quaternions",
                   "m_currentParameterValue", "m_distortionType", "m_opticalDistCoeffs"),
    FRAME: ("m_nLines", "m_nSamples", "m_ephemerisTime", "m_focalLength", "m_iTransS",
            "m_iTransL", "m_ccdCenter", "m_majorAxis", "m_minorAxis",
            "m_currentParameterValue", "m_distortionType", "m_opticalDistCoeffs"),
}
_NEEDED[PUSH_FRAME] = (*_NEEDED[LINE_SCANNER][:2], *_NEEDED[LINE_SCANNER][5:],
                       "m_startingEphemerisTime", "m_exposureDuration", "m_interframeDelay",
                       "m_frameletHeight", "m_frameletsFlipped", "m_frameletsOrderReversed")


@dataclass(frozen=True)
class CsmState:
    """One usgscsm model state: ``model_name`` and the JSON object ``data``.

    ``source`` names where it came from (a file, a cube's blob) in messages.
    """

    model_name: str
    data: Mapping[str, Any]
    source: str = "<state>"

    def text(self) -> str:
        """usgscsm's text form (see :func:`format_state`)."""
        return format_state(self)

    @property
    def digest(self) -> str:
        """SHA-256 of the text form: the same camera state gives the same digest."""
        return hashlib.sha256(self.text().encode("utf-8")).hexdigest()

    @property
    def image_size(self) -> tuple[int, int]:
        """(lines, samples) of the image the state describes (m_nLines, m_nSamples)."""
        return int(self.data["m_nLines"]), int(self.data["m_nSamples"])

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """usgscsm's names of the adjustable parameters, padding included."""
        return FRAME_PARAMETERS if self.model_name == FRAME else SCANNER_PARAMETERS

    @property
    def parameter_units(self) -> tuple[str, ...]:
        """usgscsm's units of the adjustable parameters."""
        if self.model_name == FRAME:
            return ("m",) * 3 + ("radians",) * 4
        return ("m",) * len(SCANNER_PARAMETERS)

    @property
    def parameter_types(self) -> tuple[str, ...]:
        """m_parameterType as csm's type names (REAL where the state has none)."""
        n = len(self.parameter_names)
        raw = self.data.get("m_parameterType") or [2] * n
        out = []
        for value in raw:
            if isinstance(value, str):
                out.append(value.upper())
            else:
                out.append(PARAMETER_TYPES[int(value)] if 0 <= int(value) < 4 else "UNKNOWN")
        return tuple(out)

    @property
    def parameters(self) -> tuple[float, ...]:
        """m_currentParameterValue."""
        return tuple(float(v) for v in self.data["m_currentParameterValue"])

    def adjusted_parameters(self) -> dict[str, float]:
        """The line scanner's / push frame's non-zero parameters by name (stripped); a
        frame's parameters are its exterior orientation itself, never "adjusted"."""
        if self.model_name == FRAME:
            return {}
        return {name.strip(): v for name, v in zip(self.parameter_names, self.parameters,
                                                    strict=False) if v != 0.0}


# ------------------------------------------------------------------ reading, writing


def _error(source: str, what: str, fix: str) -> StateError:
    return StateError(f"{source}: {what}; {fix}")


def parse_state(raw: str | bytes, source: str = "<state>") -> CsmState:
    """A state from usgscsm's text form (model name, newline, JSON), ASP's
    ``*.adjusted_state.json`` (the same) or usgscsm 2.1's msgpack form (bytes whose first
    byte opens a msgpack map). Checks the model name and the keys our models read."""
    if isinstance(raw, bytes) and raw[:1] and (0x80 <= raw[0] <= 0x8F or raw[0] in (0xDE, 0xDF)):
        data = _from_msgpack(raw, source)
    else:
        text = raw.decode("utf-8", errors="replace") if isinstance(raw, bytes) else raw
        # usgscsm's stateAsJson: the text from the first '{' to the last '}'
        first, last = text.find("{"), text.rfind("}")
        if first < 0 or last < first:
            raise _error(source, "holds no JSON object", "give a usgscsm model state (the "
                         "model name on the first line, then its JSON)")
        try:
            data = json.loads(text[first:last + 1])
        except json.JSONDecodeError as exc:
            raise _error(source, f"is not valid JSON ({exc.msg} at character "
                         f"{first + exc.pos}); the state is cut short or damaged",
                         "write it again (isistools isd --state-out, usgscsm_cam_test)"
                         ) from None
    if not isinstance(data, dict):
        raise _error(source, "holds JSON that is not an object", "give a usgscsm model state")
    return _checked(data, source)


def _from_msgpack(raw: bytes, source: str) -> dict[str, Any]:
    import msgpack

    try:
        data = msgpack.unpackb(raw, raw=False, strict_map_key=False)
    except (ValueError, msgpack.ExtraData, msgpack.FormatError, msgpack.StackError) as exc:
        raise _error(source, f"is not a readable msgpack state ({exc})",
                     "write it again (usgscsm_cam_test --output-binary-model-state)") from None
    if not isinstance(data, dict):
        raise _error(source, "holds msgpack that is not a map", "give a usgscsm model state")
    return data


def _checked(data: dict[str, Any], source: str) -> CsmState:
    name = data.get("m_modelName")
    if name is None:
        if "name_model" in data:
            raise _error(source, "is an ISD, not a model state (it has name_model, no "
                         "m_modelName)", "give it with --isd")
        raise _error(source, "has no m_modelName key, so it is no usgscsm model state",
                     "give the state usgscsm, ISIS csminit or ASP wrote")
    name = str(name)
    if name in _OTHER_USGS:
        raise _error(source, f"is a {_OTHER_USGS[name]} model state ({name}), which csm2map "
                     "does not evaluate", f"use one of {LINE_SCANNER}, {FRAME}, {PUSH_FRAME}")
    if name not in _NEEDED:
        raise _error(source, f"model name {name!r} is unknown", "csm2map reads "
                     f"{LINE_SCANNER}, {FRAME} and {PUSH_FRAME} states")
    missing = [k for k in _NEEDED[name] if k not in data]
    if missing:
        raise _error(source, f"lacks {', '.join(missing)} of a {name} state",
                     "write the state again with usgscsm >= 1.5")
    n = len(FRAME_PARAMETERS if name == FRAME else SCANNER_PARAMETERS)
    params = data["m_currentParameterValue"]
    if not isinstance(params, list) or len(params) != n:
        raise _error(source, f"m_currentParameterValue must hold {n} numbers", "fix the state")
    return CsmState(name, data, source)


def read_state(path: str | PathLike[str]) -> CsmState:
    """The state in a file (text, ASP or msgpack form)."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise StateError(f"{p}: no such state file; check the path") from None
    except OSError as exc:
        raise StateError(f"{p}: cannot read the state ({exc.strerror or exc})") from exc
    return parse_state(raw, p.name)


def format_state(state: CsmState) -> str:
    """usgscsm's text form: the model name, a newline, the JSON with sorted keys and an
    indent of 2 (as usgscsm's getModelState writes it)."""
    try:
        body = json.dumps(state.data, indent=2, sort_keys=True, allow_nan=False)
    except ValueError:
        raise StateError(f"{state.source}: holds a NaN or infinite number; a state must be "
                         "finite") from None
    return f"{state.model_name}\n{body}"


def write_state(state: CsmState, path: str | PathLike[str]) -> Path:
    """Write the text form (a final newline, as usgscsm's tools do) under a temporary
    name beside ``path``, then rename."""
    out = Path(path)
    tmp = out.parent / f".{out.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
    try:
        tmp.write_text(format_state(state) + "\n", encoding="utf-8")
        os.replace(tmp, out)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise StateError(f"{out}: cannot write the state ({exc.strerror or exc})") from exc
    return out


# ------------------------------------------------------------------------ ISD -> state


def state_from_isd(isd: Mapping[str, Any], name: str = "<isd>") -> CsmState:
    """usgscsm's state of an ISD, as usgscsm builds it and then writes it (its
    constructStateFromIsd, then the values its updateState computes).

    The tables are our models' own (which reproduce usgscsm's resampling), so that the
    state's camera is the ISD's camera. ISIS's own distortion models have no form in a
    usgscsm state, nor has ISIS's framelet layout of a push-frame crop or even/odd cube
    (docs/push_frame.md): StateError.
    """
    from . import sensor_from_isd

    reader = IsdReader(isd, name)
    model = sensor_from_isd(isd)
    if isinstance(model, PushFrameModel):
        h, n, _, _, offset, parity = (float(v) for v in model._geo)
        if offset != 0.0 or parity >= 0.0 or n * h != model.image_size[0]:
            raise StateError(f"{name}: usgscsm's push-frame state holds whole framelets, all "
                             "with data; this cube's framelets (a crop starting inside one, "
                             "a partial one, or an even/odd cube) have no form in it: project "
                             "it from its SPICE or its ISD instead")
    try:
        dist_type, coeffs = usgscsm_distortion(model.focal.distortion)
    except ValueError as exc:
        raise StateError(f"{name}: {exc}; such a camera cannot be written as a state") from None
    f = model.focal
    lines, samples = model.image_size
    data: dict[str, Any] = {
        "m_modelName": str(reader.get("name_model")),
        "m_imageIdentifier": str(reader.get("image_identifier", "UNKNOWN")),
        "m_sensorName": str(reader.get("name_sensor", "UNKNOWN")),
        "m_focalLength": f.focal_length,
        "m_iTransS": [float(v) for v in f.itrans_s],
        "m_iTransL": [float(v) for v in f.itrans_l],
        "m_startingDetectorSample": f.starting_sample,
        "m_startingDetectorLine": f.starting_line,
        "m_detectorSampleSumming": f.sample_summing,
        "m_detectorLineSumming": f.line_summing,
        "m_distortionType": dist_type,
        "m_opticalDistCoeffs": coeffs,
        "m_majorAxis": model.radii[0],
        "m_minorAxis": model.radii[1],
        "m_minElevation": model.reference_height[0],
        "m_maxElevation": model.reference_height[1],
    }
    if isinstance(model, FrameModel):
        data["m_platformName"] = str(reader.get("name_platform", "UNKNOWN"))
        data.update(_frame_state(model, reader))
    elif isinstance(model, LineScanModel):  # and push frames
        data.update(_scanner_state(model, reader))
    else:  # pragma: no cover - sensor_from_isd builds our three models only
        raise StateError(f"{name}: {type(model).__name__} has no usgscsm state")
    data["m_nSamples"] = samples
    if not isinstance(model, PushFrameModel):
        data["m_nLines"] = lines
    return CsmState(data["m_modelName"], data, name)


def _frame_state(model: FrameModel, r: IsdReader) -> dict[str, Any]:
    union, q = sensor_to_body_table(r)
    pt, _, _ = _positions(r, "instrument_position")
    if pt.size == 1 and union.size == 1:
        w, x, y, z = (float(v) for v in q[0])  # the model's rotation comes from this one
    else:
        w, x, y, z = (float(v) for v in matrix_to_quaternion(np.asarray(model._R)))
    f = model.focal
    vel = trajectory_velocities(r)[0] if pt.size == 1 else np.zeros(3)
    nl, ns = model.image_size
    reference = model.image_to_ground(nl / 2.0, ns / 2.0, 0.0, miss="closest")[0]
    n = len(FRAME_PARAMETERS)
    return {
        "m_currentParameterValue": [*(float(v) for v in model._S), x, y, z, w],
        "m_ccdCenter": [f.center_line, f.center_sample],
        "m_ephemerisTime": model.center_time,
        "m_spacecraftVelocity": [float(v) for v in vel],
        "m_sunPosition": [float(v) for v in model.sun_position()[0]]
        if model._sun is not None else [0.0, 0.0, 0.0],
        "m_boresight": [0.0, 0.0, 0.0],
        "m_transX": _inverse_itrans(f)[0],
        "m_transY": _inverse_itrans(f)[1],
        "m_lineJitter": [], "m_sampleJitter": [], "m_lineTimes": [],
        "m_targetName": str(r.get("name_target", r.get("target_name", ""))),
        "m_ifov": 0.0, "m_instrumentID": "", "m_focalLengthEpsilon": 0.0,
        "m_originalHalfLines": 0.0, "m_originalHalfSamples": 0.0,
        "m_spacecraftName": "", "m_pixelPitch": 0.0,
        "m_collectionIdentifier": "",
        "m_referencePointXyz": [float(v) for v in reference],
        "m_currentParameterCovariance": [1.0 if i % (n + 1) == 0 else 0.0
                                         for i in range(n * n)],
    }


def _inverse_itrans(f: FocalPlane) -> tuple[list[float], list[float]]:
    """usgscsm's m_transX / m_transY: the inverse of the focal -> pixel map."""
    det = f.itrans_l[1] * f.itrans_s[2] - f.itrans_l[2] * f.itrans_s[1]
    tx1, tx2 = f.itrans_l[1] / det, -f.itrans_s[1] / det
    ty1, ty2 = -f.itrans_l[2] / det, f.itrans_s[2] / det
    tx0 = -(tx1 * f.itrans_l[0] + tx2 * f.itrans_s[0])
    ty0 = -(ty1 * f.itrans_l[0] + ty2 * f.itrans_s[0])
    return [float(tx0), float(tx1), float(tx2)], [float(ty0), float(ty1), float(ty2)]


def _scanner_state(model: LineScanModel, r: IsdReader) -> dict[str, Any]:
    pos, quat = np.asarray(model._pos), np.asarray(model._quat)
    vel = trajectory_velocities(r)
    nodes = model.center_time + model._t0e + model._dte * np.arange(pos.shape[0])
    sun = _sun_at(model._sun, nodes)
    sun_vel = (np.gradient(sun, nodes, axis=0) if nodes.size > 1 and nodes[-1] > nodes[0]
               else np.zeros_like(sun))
    if model._sun is None:
        sun, sun_vel = np.zeros((1, 3)), np.zeros((1, 3))
    data: dict[str, Any] = {
        "m_platformFlag": 1, "m_ikCode": 0, "m_zDirection": 1.0,
        "m_centerEphemerisTime": model.center_time,
        "m_startingEphemerisTime": r.float("starting_ephemeris_time", model.center_time),
        "m_detectorSampleOrigin": model.focal.center_sample,
        "m_detectorLineOrigin": model.focal.center_line,
        "m_t0Ephem": model._t0e, "m_dtEphem": model._dte,
        "m_t0Quat": model._t0q, "m_dtQuat": model._dtq,
        "m_positions": [float(v) for v in pos.ravel()],
        "m_velocities": [float(v) for v in vel.ravel()],
        "m_quaternions": [float(v) for v in quat.ravel()],
        "m_numPositions": int(pos.size), "m_numQuaternions": int(quat.size),
        "m_sunPosition": [float(v) for v in sun.ravel()],
        "m_sunVelocity": [float(v) for v in sun_vel.ravel()],
        "m_platformIdentifier": str(r.get("name_platform", "UNKNOWN")),
        "m_sensorIdentifier": str(r.get("name_sensor", "UNKNOWN")),
        "m_currentParameterValue": [0.0] * len(SCANNER_PARAMETERS),
        "m_parameterType": [2] * len(SCANNER_PARAMETERS),
    }
    if isinstance(model, PushFrameModel):
        height = int(r.float("framelet_height"))
        overlap = int(r.float("num_lines_overlap", 0.0))
        data.update({
            "m_nLines": int(r.float("image_lines")),
            "m_exposureDuration": r.float("exposure_duration"),
            "m_interframeDelay": r.float("interframe_delay"),
            "m_frameletHeight": height,
            "m_frameletsFlipped": bool(r.get("framelets_flipped")),
            "m_frameletsOrderReversed": bool(r.get("framelet_order_reversed")),
            "m_numLinesOverlap": overlap,
            "m_reducedframeletHeight": height - overlap,
            "m_nReducedLines": model.image_size[0],
        })
    else:
        lsr = np.asarray(model._lsr)
        data.update({"m_intTimeLines": [float(v) for v in lsr[:, 0]],
                     "m_intTimeStartTimes": [float(v) for v in lsr[:, 1]],
                     "m_intTimes": [float(v) for v in lsr[:, 2]]})
    data.update(_derived(model, data))
    return data


def _derived(model: LineScanModel, data: Mapping[str, Any]) -> dict[str, Any]:
    """What usgscsm's updateState adds once a scanner model exists: the reference point,
    gsd, flying height, half swath, half time and the parameter covariance."""
    nl, ns = model.image_size
    ref = model.image_to_ground(nl / 2.0, ns / 2.0, 0.0, miss="closest")[0]
    nxt = model.image_to_ground(nl / 2.0 + 1.0, ns / 2.0 + 1.0, 0.0, miss="closest")[0]
    gsd = math.sqrt(float(np.sum((nxt - ref) ** 2)) / 2.0)
    if isinstance(model, PushFrameModel):
        sensor = lagrange_uniform(np.asarray(model._pos), model._t0e, model._dte,
                                  np.zeros(1))[0]
        summed = int(data["m_reducedframeletHeight"]) // int(model.focal.line_summing)
        framelets = int(data["m_nReducedLines"]) // summed
        # usgscsm adds the absolute start time here (its halfTime is ~1e8 s for a push
        # frame); kept, since the parameters are scaled by it
        half_time = (data["m_startingEphemerisTime"] + (framelets - 1)
                     * data["m_interframeDelay"] + data["m_exposureDuration"]) / 2.0
    else:
        sensor = model.sensor_position(nl / 2.0, ns / 2.0)[0]
        lines, starts, rates = (data[k] for k in ("m_intTimeLines", "m_intTimeStartTimes",
                                                  "m_intTimes"))
        half_time = (starts[-1] - starts[0] + rates[-1] * (nl - lines[-1])) / 2.0
    flying = float(np.linalg.norm(sensor - ref))
    n = len(SCANNER_PARAMETERS)
    variance = gsd * gsd
    diagonal = [variance] * 3 + [variance / 2] * 3 + [variance] * 3 + [variance / 2] * 3 \
        + [variance / 4] * 3 + [variance]
    cov = [0.0] * (n * n)
    for i, v in enumerate(diagonal):
        cov[i * n + i] = v
    return {"m_referencePointXyz": [float(v) for v in ref], "m_gsd": gsd,
            "m_flyingHeight": flying, "m_halfSwath": gsd * ns / 2.0, "m_halfTime": half_time,
            "m_covariance": cov}


# ---------------------------------------------------------------------- state -> model


class _StateKeys(IsdReader):
    """Checked look-ups in a state (errors name the state key)."""

    def error(self, key: str, what: str,  # type: ignore[override]  # a StateError
              fix: str = "fix or rewrite the state") -> StateError:
        return StateError(f"{self.name}: state key {key!r} {what}; {fix}")


def sensor_from_state(state: CsmState) -> SensorModel:
    """The sensor model of a state: usgscsm's semantics, adjustments included."""
    r = _StateKeys(state.data, state.source)
    try:
        distortion = distortion_from_usgscsm(int(r.float("m_distortionType")),
                                             r.array("m_opticalDistCoeffs", (None,)))
    except ValueError as exc:
        raise r.error("m_distortionType", str(exc), "use a model csm2map evaluates") from None
    its, itl = r.array("m_iTransS", (3,)), r.array("m_iTransL", (3,))
    if itl[1] * its[2] - itl[2] * its[1] == 0.0:
        raise r.error("m_iTransL", "and m_iTransS are singular")
    if state.model_name == FRAME:
        center_line, center_sample = r.array("m_ccdCenter", (2,))
    else:
        center_line, center_sample = (r.float("m_detectorLineOrigin"),
                                      r.float("m_detectorSampleOrigin"))
    summing = (r.float("m_detectorSampleSumming", 1.0), r.float("m_detectorLineSumming", 1.0))
    if min(summing) <= 0:
        raise r.error("m_detectorSampleSumming", f"and m_detectorLineSumming are {summing}, "
                      "must be positive")
    focal = FocalPlane(
        focal_length=r.float("m_focalLength"), itrans_s=frozen_array(its),
        itrans_l=frozen_array(itl), center_sample=float(center_sample),
        center_line=float(center_line),
        starting_sample=r.float("m_startingDetectorSample", 0.0),
        starting_line=r.float("m_startingDetectorLine", 0.0),
        sample_summing=summing[0], line_summing=summing[1], distortion=distortion)
    if focal.focal_length == 0.0:
        raise r.error("m_focalLength", "is 0")
    a, b = r.float("m_majorAxis"), r.float("m_minorAxis")
    if a <= 0 or b <= 0:
        raise r.error("m_majorAxis", f"and m_minorAxis are ({a}, {b}), must be positive")
    lines, samples = int(r.float("m_nLines")), int(r.float("m_nSamples"))
    if lines <= 0 or samples <= 0:
        raise r.error("m_nLines", f"and m_nSamples give an empty image {lines}x{samples}")
    heights = (r.float("m_minElevation", -1000.0), r.float("m_maxElevation", 1000.0))
    center = r.float("m_ephemerisTime" if state.model_name == FRAME else "m_centerEphemerisTime")
    model: LineScanModel | FrameModel
    if state.model_name == FRAME:
        model = FrameModel.__new__(FrameModel)
    elif state.model_name == PUSH_FRAME:
        model = PushFrameModel.__new__(PushFrameModel)
    else:
        model = LineScanModel.__new__(LineScanModel)
    # The target is the state's ellipsoid, biaxial (as ISIS's CSMCamera sets its radii)
    model._init_common(state.source, (lines, samples), (a, b), (a, a, b), focal, heights,
                       center)
    try:
        if isinstance(model, FrameModel):
            _build_frame(model, r)
        else:
            _build_scanner(model, r, state)
    except SensorModelError as exc:
        raise StateError(f"{state.source}: {exc}") from None
    return model


def _build_frame(model: FrameModel, r: _StateKeys) -> None:
    if r.has("m_lineTimes") and len(r.get("m_lineTimes")):
        raise r.error("m_lineTimes", "holds a rolling-shutter jitter model, which csm2map "
                      "does not evaluate", "use a state without jitter")
    p = r.array("m_currentParameterValue", (7,))
    x, y, z, w = p[3:]
    if x * x + y * y + z * z + w * w == 0.0:
        raise r.error("m_currentParameterValue", "holds a zero quaternion")
    rotation = quaternion_to_matrix(np.array([w, x, y, z]))
    sun = r.array("m_sunPosition", (None,), [0.0, 0.0, 0.0])
    table = None
    if sun.size >= 3 and np.any(sun[:3] != 0.0):
        table = (frozen_array([model.center_time]), frozen_array(sun[:3].reshape(1, 3)), None)
    model._set_exposure(model.center_time, p[:3], rotation, table)


def _tables(r: _StateKeys, n_pos: int) -> dict[str, Any]:
    pos = r.array("m_positions", (None,))
    quat = r.array("m_quaternions", (None,))
    if pos.size == 0 or pos.size % 3 or quat.size == 0 or quat.size % 4:
        raise r.error("m_positions", f"({pos.size} values) and m_quaternions ({quat.size}) "
                      "must hold whole, non-empty 3- and 4-vectors")
    if n_pos != pos.size:
        raise r.error("m_velocities", f"holds {n_pos} values, m_positions {pos.size}")
    dte, dtq = r.float("m_dtEphem"), r.float("m_dtQuat")
    if (pos.size > 3 and dte <= 0) or (quat.size > 4 and dtq <= 0):
        raise r.error("m_dtEphem", f"({dte}) and m_dtQuat ({dtq}) must be positive")
    if r.float("m_platformFlag", 1.0) != 1.0:
        raise r.error("m_platformFlag", "is not 1 (its 4th-order interpolation is not "
                      "implemented)")
    quat = quat.reshape(-1, 4)
    return {"_pos": frozen_array(pos.reshape(-1, 3)), "_t0e": r.float("m_t0Ephem"),
            "_dte": dte if pos.size > 3 else 1.0, "_quat": frozen_array(quat),
            "_t0q": r.float("m_t0Quat"), "_dtq": dtq if quat.shape[0] > 1 else 1.0,
            "_qorder": 8 if quat.shape[0] > 1 else 4}


def _build_scanner(model: LineScanModel, r: _StateKeys, state: CsmState) -> None:
    vel = r.array("m_velocities", (None,))
    tables = _tables(r, vel.size)
    nodes = model.center_time + tables["_t0e"] + tables["_dte"] * np.arange(
        tables["_pos"].shape[0])
    sun_p = r.array("m_sunPosition", (None,), [])
    sun_v = r.array("m_sunVelocity", (None,), [])
    sun = None
    if sun_p.size >= 3 and np.any(sun_p != 0.0):
        k = sun_p.size // 3
        times = nodes[:k] if k > 1 and k <= nodes.size else nodes[:1]
        sun = (frozen_array(times), frozen_array(sun_p[:3 * times.size].reshape(-1, 3)),
               frozen_array(sun_v[:3].reshape(1, 3)) if sun_v.size >= 3 and k == 1 else None)
    values = tuple(float(v) for v in r.array("m_currentParameterValue", (16,)))
    adjustment = None
    if any(values):
        scales = [r.float(k) for k in ("m_halfTime", "m_flyingHeight", "m_halfSwath")]
        if min(scales) <= 0 and any(values[3:]):
            raise r.error("m_halfTime", f", m_flyingHeight and m_halfSwath are {scales}; the "
                          "adjustments are scaled by them", "write the state with usgscsm")
        adjustment = Adjustment(values, scales[0], scales[1], scales[2],
                                frozen_array(vel.reshape(-1, 3)))
    if isinstance(model, PushFrameModel):
        center = model.center_time
        model._framelets(
            int(r.float("m_frameletHeight")), int(r.float("m_numLinesOverlap", 0.0)),
            bool(r.get("m_frameletsOrderReversed")), bool(r.get("m_frameletsFlipped")),
            r.float("m_startingEphemerisTime") + 0.5 * r.float("m_exposureDuration") - center,
            r.float("m_interframeDelay"), r)
        model._set_state(tables, sun, adjustment)
        return
    lsr = np.column_stack([r.array(k, (None,)) for k in ("m_intTimeLines",
                                                          "m_intTimeStartTimes", "m_intTimes")])
    if lsr.shape[0] == 0:
        raise r.error("m_intTimeLines", "is empty")
    if lsr.shape[0] > 1 and not np.all(np.diff(lsr[:, 0]) > 0):
        raise r.error("m_intTimeLines", "is not increasing")
    model._set("_lsr", frozen_array(lsr))
    model._set_state(tables, sun, adjustment)
    model._finish()
    if adjustment is not None:
        log.info("%s: adjusted parameters %s", state.source, state.adjusted_parameters())


# ------------------------------------------------------------------------------ time

#: (year, month, day, TAI - UTC) from 1972 on, as usgscsm's ephemTimeToCalendarTime.
_LEAP_SECONDS = ((1972, 1, 1, 10), (1972, 7, 1, 11), (1973, 1, 1, 12), (1974, 1, 1, 13),
                 (1975, 1, 1, 14), (1976, 1, 1, 15), (1977, 1, 1, 16), (1978, 1, 1, 17),
                 (1979, 1, 1, 18), (1980, 1, 1, 19), (1981, 7, 1, 20), (1982, 7, 1, 21),
                 (1983, 7, 1, 22), (1985, 7, 1, 23), (1988, 1, 1, 24), (1990, 1, 1, 25),
                 (1991, 1, 1, 26), (1992, 7, 1, 27), (1993, 7, 1, 28), (1994, 7, 1, 29),
                 (1996, 1, 1, 30), (1997, 7, 1, 31), (1999, 1, 1, 32), (2006, 1, 1, 33),
                 (2009, 1, 1, 34), (2012, 7, 1, 35), (2015, 7, 1, 36), (2017, 1, 1, 37))


def calendar_time(et: float) -> str:
    """usgscsm's UTC text of an ephemeris time, ``YYYY-MM-DDTHH:MM:SS.mmmZ`` (its
    leap-second table, millisecond rounding)."""
    tai = et - 32.184
    approx = time.gmtime(int(tai + 946728000 - 32))
    leap = 10
    for y, m, d, n in _LEAP_SECONDS:
        if (approx.tm_year, approx.tm_mon, approx.tm_mday) >= (y, m, d):
            leap = n
    utc = tai + 946728000 - leap
    whole = int(utc)
    frac = utc - whole
    if frac < 0:
        whole, frac = whole - 1, frac + 1.0
    msec = int(frac * 1000.0 + 0.5)
    if msec >= 1000:
        whole, msec = whole + 1, msec - 1000
    return time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(whole)) + f".{msec:03d}Z"


def reference_time(state: CsmState, model: SensorModel) -> str:
    """usgscsm's getReferenceDateAndTime: the exposure (frame) or the time of the line
    that sees the reference point (scanners), truncated to whole seconds first."""
    if state.model_name == FRAME:
        return calendar_time(math.trunc(float(state.data["m_ephemerisTime"])))
    ref = np.asarray(state.data.get("m_referencePointXyz") or [0.0, 0.0, 0.0], dtype=float)
    line = float(model.ground_to_image(ref[None, :])[0, 0]) if np.any(ref) else math.nan
    t = model.line_time(line if math.isfinite(line) else model.image_size[0] / 2.0)
    return calendar_time(math.trunc(float(t)))

