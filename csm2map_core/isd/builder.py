"""Image support data (ISD): build usgscsm's ISD from a spiceinit'd cube, or load one.

:func:`isd_from_cube` needs neither ale nor a SPICE library: everything comes from the
cube's SPICE tables and NaifKeywords (or, for older cubes, the text kernels its
Kernels group names). The result is usgscsm's ISD schema (REFERENCE §6): times in
ephemeris seconds past J2000 (TDB), positions in km (J2000, relative to the target),
quaternions [w, x, y, z] J2000 -> frame, CSM pixel conventions (first pixel centre at
0.5), plus ``naif_keywords`` with ``BODY<code>_RADII`` (km) so that the map side can
use the full triaxial ellipsoid.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from ..cube.label import require_int
from ..cube.reader import open_cube
from ..errors import (
    IsdError,
    KernelError,
    LabelError,
    NotSpiceinitError,
    OutputError,
    TableError,
    UnsupportedInstrumentError,
)
from .instruments import BuildContext, find_builder
from .instruments.base import FRAME, LINE_SCANNER, PUSH_FRAME, AlphaMap
from .naif_kernels import KernelPool, build_kernel_pool
from .spice_tables import position_isd, read_position_table, read_rotation_table, rotation_isd

__all__ = [
    "SPICE_TABLES",
    "REQUIRED_KEYS",
    "isd_from_cube",
    "load_isd",
    "parse_isd_json",
    "save_isd",
    "validate_isd",
    "body_code",
]

log = logging.getLogger(__name__)

SPICE_TABLES = ("InstrumentPointing", "InstrumentPosition", "BodyRotation", "SunPosition")

#: Keys (dotted for nested ones) every ISD must hold, by sensor model.
REQUIRED_KEYS: dict[str, tuple[str, ...]] = {
    "common": (
        "name_model", "image_lines", "image_samples", "center_ephemeris_time",
        "radii.semimajor", "radii.semiminor", "focal_length_model.focal_length",
        "detector_center.line", "detector_center.sample", "focal2pixel_lines",
        "focal2pixel_samples", "optical_distortion", "starting_detector_line",
        "starting_detector_sample", "detector_sample_summing", "detector_line_summing",
        "instrument_position.positions", "instrument_position.ephemeris_times",
        "instrument_pointing.quaternions", "instrument_pointing.ephemeris_times",
        "body_rotation.quaternions", "body_rotation.ephemeris_times",
    ),
    LINE_SCANNER: ("line_scan_rate", "starting_ephemeris_time"),
    FRAME: (),
    PUSH_FRAME: ("starting_ephemeris_time", "exposure_duration", "interframe_delay",
                 "framelet_height", "framelets_flipped", "framelet_order_reversed"),
}

#: NAIF body codes of the targets ISIS cubes name (NAIF's built-in ids).
_BODY_CODES = {
    "MERCURY": 199, "VENUS": 299, "EARTH": 399, "MOON": 301, "MARS": 499, "PHOBOS": 401,
    "DEIMOS": 402, "JUPITER": 599, "IO": 501, "EUROPA": 502, "GANYMEDE": 503,
    "CALLISTO": 504, "SATURN": 699, "MIMAS": 601, "ENCELADUS": 602, "TETHYS": 603,
    "DIONE": 604, "RHEA": 605, "TITAN": 606, "HYPERION": 607, "IAPETUS": 608,
    "PHOEBE": 609, "URANUS": 799, "NEPTUNE": 899, "TRITON": 801, "PLUTO": 999,
    "CHARON": 901, "CERES": 2000001, "VESTA": 2000004, "EROS": 2000433,
    "GASPRA": 9511010, "IDA": 2431010,
}


def body_code(pool: KernelPool, target: str | None, source: str = "") -> int:
    """NAIF code of the target: BODY_CODE, else the one BODY<code>_RADII present,
    else NAIF's id for the TargetName."""
    if "BODY_CODE" in pool:
        return int(pool.require_float("BODY_CODE"))
    codes = {
        key[4:-6] for key in pool.values if key.startswith("BODY") and key.endswith("_RADII")
    }
    codes = {c for c in codes if c.lstrip("-").isdigit()}
    if len(codes) == 1:
        return int(codes.pop())
    name = " ".join(str(target or "").upper().split())
    if name in _BODY_CODES:
        return _BODY_CODES[name]
    raise KernelError(
        f"{source}: cannot tell the NAIF code of target {target!r}; pass a PCK that defines "
        "only its BODY<code>_RADII with --kernel FILE"
    )


def _int_keyword(group: Mapping[str, Any], keys: Iterable[str], source: str) -> int:
    for key in keys:
        if key in group:
            return require_int(group, key, source, "Kernels")
    raise LabelError(
        f"{source}: Kernels keyword NaifFrameCode is missing; run spiceinit attach=true again"
    )


def _wrap_table_errors(source: str, name: str, func: Any, *args: Any, **kwargs: Any) -> Any:
    try:
        return func(*args, **kwargs)
    except TableError as exc:
        raise TableError(f"{source}: {exc}") from exc


def isd_from_cube(
    path: str | os.PathLike[str],
    kernels: Iterable[str | os.PathLike[str]] | None = None,
) -> dict[str, Any]:
    """Build the usgscsm ISD of a spiceinit'd ISIS cube.

    ``kernels``: text kernels (IK/IAK/PCK) that replace the ones the cube's Kernels
    group names for the same quantities; needed for cubes without NaifKeywords when
    ``$ISISDATA`` does not hold them. Raises NotSpiceinitError (no SPICE tables),
    UnsupportedInstrumentError, KernelError (a constant cannot be found), LabelError /
    TableError (inconsistent label or table).
    """
    cube = open_cube(path)
    source = str(path)
    missing = [name for name in SPICE_TABLES if not cube.has_table(name)]
    if missing:
        raise NotSpiceinitError(
            f"{source}: no {', '.join(missing)} table{'s' if len(missing) > 1 else ''}; the cube "
            "was never spiceinit'd with attach=true: run spiceinit from=CUBE attach=true, or "
            "pass an ISD made elsewhere with --isd"
        )
    instrument = cube.group("Instrument")
    if instrument is None:
        raise UnsupportedInstrumentError(
            f"{source}: no Instrument group (a map-projected or derived cube?); build the ISD "
            "from the level-1 cube, or pass one with --isd"
        )
    kernels_group = cube.group("Kernels") or {}
    pool = build_kernel_pool(cube.naif_keywords(), kernels_group, kernels, cube=source)
    ikid = _int_keyword(kernels_group, ("NaifFrameCode", "NaifIkCode"), source)
    bands, lines, samples = cube.shape

    pointing = _wrap_table_errors(source, "InstrumentPointing", read_rotation_table,
                                  cube.table("InstrumentPointing"), "InstrumentPointing",
                                  default_frame=ikid)
    position = _wrap_table_errors(source, "InstrumentPosition", read_position_table,
                                  cube.table("InstrumentPosition"), "InstrumentPosition")

    ctx = BuildContext(
        path=source, cube=cube, instrument=instrument, kernels_group=kernels_group, pool=pool,
        ikid=ikid, lines=lines, samples=samples, alpha=AlphaMap.from_values(cube.alpha_cube()),
        pointing=pointing, position=position,
    )
    spacecraft = instrument.get("SpacecraftName")
    builder = find_builder(spacecraft, instrument.get("InstrumentId"), ctx, source)
    camera = builder.build(ctx)

    frame_code = int(pool.require_float("BODY_FRAME_CODE")) if "BODY_FRAME_CODE" in pool else None
    body = _wrap_table_errors(source, "BodyRotation", read_rotation_table,
                              cube.table("BodyRotation"), "BodyRotation",
                              default_frame=frame_code)
    sun = _wrap_table_errors(source, "SunPosition", read_position_table,
                             cube.table("SunPosition"), "SunPosition")

    code = body_code(pool, instrument.get("TargetName"), source)
    radii = pool.require_list(f"BODY{code}_RADII", 3)
    naif_keywords = dict(pool.values)
    naif_keywords.setdefault("BODY_CODE", code)
    naif_keywords.setdefault("BODY_FRAME_CODE", body.time_dependent_frames[0])
    naif_keywords.setdefault(f"BODY{code}_RADII", radii)

    isd: dict[str, Any] = {
        "isis_camera_version": require_int(kernels_group, "CameraVersion", source, "Kernels",
                                           default=1),
        "image_lines": lines,
        "image_samples": samples,
        "name_platform": " ".join(str(spacecraft).split()),
        "name_sensor": camera.pop("name_sensor"),
        "reference_height": {"maxheight": 1000, "minheight": -1000, "unit": "m"},
        "name_model": camera.pop("name_model"),
    }
    for key in ("interpolation_method", "line_scan_rate", "starting_ephemeris_time"):
        if key in camera:
            isd[key] = camera.pop(key)
    isd["center_ephemeris_time"] = camera.pop("center_ephemeris_time")
    isd["radii"] = {"semimajor": radii[0], "semiminor": radii[2], "unit": "km"}
    isd["body_rotation"] = rotation_isd(body)
    isd["instrument_pointing"] = rotation_isd(pointing, always_constant=True)
    isd["naif_keywords"] = naif_keywords
    isd.update(camera)
    isd["instrument_position"] = position_isd(position)
    isd["sun_position"] = position_isd(sun)
    if bands > 1:
        log.info("%s: %d bands; the ISD describes the geometry common to all", source, bands)
    validate_isd(isd, source)
    return isd


def _lookup(isd: Mapping[str, Any], dotted: str) -> Any:
    node: Any = isd
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            raise KeyError(dotted)
        node = node[part]
    return node


def validate_isd(isd: Mapping[str, Any], source: str = "<isd>") -> None:
    """Check that an ISD holds what a usgscsm sensor model needs; IsdError if not."""
    model = isd.get("name_model")
    if model not in (LINE_SCANNER, FRAME, PUSH_FRAME):
        raise IsdError(
            f"{source}: name_model = {model!r}; expected {LINE_SCANNER}, {FRAME} or "
            f"{PUSH_FRAME}"
        )
    for key in REQUIRED_KEYS["common"] + REQUIRED_KEYS[model]:
        try:
            value = _lookup(isd, key)
        except KeyError:
            raise IsdError(f"{source}: key {key} is missing; it is not a complete usgscsm "
                           "ISD (build it with isd_from_cube or ale)") from None
        if value is None:
            raise IsdError(f"{source}: key {key} is null")
    for key in ("image_lines", "image_samples"):
        value = isd[key]
        if isinstance(value, bool) or not isinstance(value, int | float) or value < 1:
            raise IsdError(f"{source}: {key} = {value!r} is not a positive pixel count")
    for block, values in (("instrument_position", "positions"),
                          ("instrument_pointing", "quaternions"),
                          ("body_rotation", "quaternions")):
        n_values = len(isd[block][values])
        n_times = len(isd[block]["ephemeris_times"])
        if n_values != n_times or n_times == 0:
            raise IsdError(f"{source}: {block} has {n_values} {values} for {n_times} "
                           "ephemeris_times; they must match and not be empty")


def load_isd(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read an ISD JSON written elsewhere (ale, usgscsm tests) and validate its keys."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise IsdError(f"{p}: cannot read ISD ({exc.strerror or exc}); check the path") from exc
    isd = parse_isd_json(text, str(p))
    validate_isd(isd, str(p))
    return isd


def parse_isd_json(text: str, source: str = "<isd>") -> dict[str, Any]:
    """The ISD object of a JSON text (our IsdError when it is not JSON or not an object)."""
    try:
        isd = json.loads(text)
    except json.JSONDecodeError as exc:
        raise IsdError(f"{source}: not JSON ({exc.msg} at line {exc.lineno}); expected an "
                       "ale/usgscsm ISD") from exc
    if not isinstance(isd, dict):
        raise IsdError(f"{source}: the JSON is a {type(isd).__name__}, not an ISD object")
    return isd


def save_isd(isd: Mapping[str, Any], path: str | os.PathLike[str]) -> Path:
    """Write an ISD as JSON (2-space indent, full float precision); returns the path."""
    p = Path(path)
    try:
        p.write_text(json.dumps(isd, indent=2) + "\n", encoding="utf-8")
    except (OSError, TypeError, ValueError) as exc:
        raise OutputError(f"{p}: cannot write ISD ({exc}); check the folder is writable") from exc
    return p
