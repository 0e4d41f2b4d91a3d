"""Image support data (ISD): build usgscsm's ISD from a spiceinit'd cube, or load one.

:func:`isd_from_cube` takes the ephemerides from the cube's SPICE tables and
NaifKeywords (no SPICE library needed), or from NAIF kernels through spiceypy (given
with ``kernels``, or named by the Kernels group and found under ``$ISISDATA``); see
:func:`isd_route` and :mod:`csm2map_core.isd.ephemeris`. The result is usgscsm's ISD
schema (docs/conventions.md, "ISD schema and units"): times in ephemeris seconds past
J2000 (TDB), positions in km (J2000, relative to the target), quaternions [w, x, y, z]
J2000 -> frame, CSM pixel conventions (first pixel centre at 0.5), plus
``naif_keywords`` with ``BODY<code>_RADII`` (km) so that the map side can use the full
triaxial ellipsoid.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Callable, Iterable, Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ..cube.label import require_int
from ..cube.reader import Cube, open_cube
from ..errors import (
    BackendUnavailableError,
    CubeError,
    IsdError,
    KernelError,
    LabelError,
    NotSpiceinitError,
    OptionError,
    OutputError,
    UnsupportedInstrumentError,
)
from .ephemeris import SAMPLING_KEYS, EphemerisSource, TableSource, sample_times
from .instruments import BuildContext, find_builder
from .instruments.base import FRAME, LINE_SCANNER, PUSH_FRAME, AlphaMap
from .naif_kernels import KernelPool, build_kernel_pool
from .spice_tables import position_isd, rotation_isd

__all__ = [
    "SPICE_TABLES",
    "REQUIRED_KEYS",
    "isd_from_cube",
    "band_isds",
    "isd_route",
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


def body_code(pool: KernelPool, target: str | None, name: str = "") -> int:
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
    known = " ".join(str(target or "").upper().split())
    if known in _BODY_CODES:
        return _BODY_CODES[known]
    raise KernelError(
        f"{name}: cannot tell the NAIF code of target {target!r}; pass a PCK that defines "
        "only its BODY<code>_RADII with --kernel FILE"
    )


def _int_keyword(group: Mapping[str, Any], keys: Iterable[str], name: str) -> int:
    for key in keys:
        if key in group:
            return require_int(group, key, name, "Kernels")
    raise LabelError(
        f"{name}: Kernels keyword NaifFrameCode is missing; run spiceinit attach=true again"
    )


def _label_names_kernels(kernels_group: Mapping[str, Any]) -> bool:
    from .naif.furnish import LABEL_KERNEL_KEYWORDS

    for keyword in LABEL_KERNEL_KEYWORDS:
        value = kernels_group.get(keyword)
        for spec in value if isinstance(value, list | tuple) else [value]:
            if str(spec or "").strip().lower() not in ("", "null", "table", "nadir"):
                return True
    return False


def _tables_readable(cube: Cube) -> bool:
    """A label-only file declares its tables but may not hold them."""
    if cube.pixel_state == "present":
        return True
    try:
        cube.table("InstrumentPointing")
    except CubeError:
        return False
    return True


def _explicit_route(kernels: list[Path]) -> bool:
    """True when ``--kernel`` names a binary kernel or a meta-kernel (the kernel route)."""
    if not kernels:
        return False
    from .naif.furnish import kernel_format

    return any(kernel_format(k) != "text" for k in kernels)


def isd_route(cube: Cube, kernels: Iterable[str | os.PathLike[str]] | None = None) -> str:
    """Which route :func:`isd_from_cube` takes: ``"kernels (--kernel)"``, ``"tables"``,
    ``"kernels (label)"``; NotSpiceinitError when there is none (message names the ways)."""
    explicit = [Path(os.fspath(k)) for k in kernels or []]
    if _explicit_route(explicit):
        return "kernels (--kernel)"
    if all(cube.has_table(name) for name in SPICE_TABLES) and _tables_readable(cube):
        return "tables"
    if _label_names_kernels(cube.group("Kernels") or {}):
        return "kernels (label)"
    missing = [name for name in SPICE_TABLES if not cube.has_table(name)]
    what = (f"no {', '.join(missing)} table{'s' if len(missing) > 1 else ''}" if missing
            else "its SPICE tables are not in this label-only file")
    raise NotSpiceinitError(
        f"{cube.path}: {what} and its Kernels group names no kernels; run spiceinit "
        "from=CUBE (attach=true stores the tables), pass the NAIF kernels with --kernel "
        "FILE ... (SPK, CK, ... or a meta-kernel), or pass an ISD made elsewhere with --isd"
    )


def isd_from_cube(
    path: str | os.PathLike[str],
    kernels: Iterable[str | os.PathLike[str]] | None = None,
    tables: Mapping[str, str | os.PathLike[str]] | None = None,
    backend: str = "native",
    band: int | None = None,
) -> dict[str, Any]:
    """Build the usgscsm ISD of an ISIS cube or label-only file.

    ``band`` (1-based) is the cube band whose geometry the ISD describes, as ISIS's
    ``Camera::SetBand(band)`` sets it (THEMIS IR and VIS, LRO WAC, MARCI change timing,
    focal plane or distortion with the band; other cameras are the same for every
    band); None: the driver's default (band 1; New Horizons MVIC framing: the middle
    band). ``backend="ale"`` asks ale itself (optional: it is not on PyPI) instead of
    our drivers, for instruments they do not cover.

    The route (:func:`isd_route`): ``kernels`` naming a binary kernel or a meta-kernel
    -> the NAIF kernels, exactly those, in order; else the cube's SPICE tables (then
    ``kernels`` are text kernels that replace the label's for the same quantities);
    else the kernels its Kernels group names, found under ``$ISISDATA`` (plus the
    ``kernels`` given, furnished last). Raises NotSpiceinitError (no route),
    UnsupportedInstrumentError, KernelError (a kernel or constant cannot be found, or
    CSPICE fails), LabelError / TableError (inconsistent label or table), OptionError
    (no such band). ``tables`` maps SPICE table names to ISIS table files that replace
    the label's (a label-only file finds ``<stem>_<Name>.tbl`` beside it by itself).
    """
    if backend == "ale":
        if band is not None:
            raise OptionError(f"{path}: --band needs the native ISD builder (ale builds one "
                              "ISD per image)")
        return _isd_from_ale(path, kernels)
    if backend != "native":
        raise OptionError(f"ISD backend {backend!r}: use native or ale")
    return _build(path, kernels, tables, [band])[0]


def band_isds(
    path: str | os.PathLike[str],
    kernels: Iterable[str | os.PathLike[str]] | None = None,
    tables: Mapping[str, str | os.PathLike[str]] | None = None,
) -> list[dict[str, Any]]:
    """One ISD per band of the cube, band 1 first (what cam2map projects each band with).

    Bands that share their geometry share one dict (the same object): every band of a
    camera ISIS declares band independent (its ISD is :func:`isd_from_cube`'s default),
    and bands of a band-dependent camera whose camera keys are equal (the same filter
    twice, a ReferenceBand). Arguments and errors as :func:`isd_from_cube`.
    """
    return _build(path, kernels, tables, None)


def _build(path: str | os.PathLike[str], kernels: Iterable[str | os.PathLike[str]] | None,
           tables: Mapping[str, str | os.PathLike[str]] | None,
           bands: list[int | None] | None) -> list[dict[str, Any]]:
    """The ISDs of ``bands`` (None: every cube band, :func:`band_isds`), one route."""
    cube = open_cube(path, table_files=tables)
    name = str(path)
    count = cube.shape[0]
    for band in bands or ():
        if band is not None and (isinstance(band, bool) or not isinstance(band, int | np.integer)
                                 or not 1 <= band <= count):
            raise OptionError(f"{name}: band {band!r}: the cube has {count} band"
                              f"{'s' if count > 1 else ''} (1 to {count})")
    explicit = [Path(os.fspath(k)) for k in kernels or []]
    route = isd_route(cube, explicit)
    instrument = cube.group("Instrument")
    if instrument is None:
        raise UnsupportedInstrumentError(
            f"{name}: no Instrument group (a map-projected or derived cube?); build the ISD "
            "from the level-1 cube, or pass one with --isd"
        )
    if route == "tables":
        return _table_isd(cube, instrument, explicit, name, bands)
    from .naif.furnish import label_kernels

    if route == "kernels (--kernel)":
        paths = explicit
    else:
        paths = label_kernels(cube.group("Kernels") or {}, name) + explicit
    return _kernel_isd(cube, instrument, paths, name, bands)


def _context(cube: Cube, instrument: dict[str, Any], pool: KernelPool, ikid: int,
             path: str, source: EphemerisSource, **more: Any) -> BuildContext:
    bands, lines, samples = cube.shape
    return BuildContext(
        path=path, cube=cube, instrument=instrument,
        kernels_group=cube.group("Kernels") or {}, pool=pool, ikid=ikid, lines=lines,
        samples=samples, alpha=AlphaMap.from_values(cube.alpha_cube()), source=source, **more,
    )


def _isd_from_ale(path: str | os.PathLike[str],
                  kernels: Iterable[str | os.PathLike[str]] | None) -> dict[str, Any]:
    """The ISD ale's ``loads`` makes of a cube or label, for instruments our drivers do
    not cover. ale is not on PyPI (conda-forge has it), so it is imported on use."""
    try:
        import ale
    except ImportError as exc:
        raise BackendUnavailableError(
            "--isd-backend ale needs ale, which is not on PyPI: install it with "
            "'conda install -c conda-forge ale', or use the native ISD builder") from exc
    props = {"kernels": [os.fspath(k) for k in kernels]} if kernels else {}
    try:
        text = ale.loads(os.fspath(path), props=props, formatter="ale")
    except Exception as exc:  # ale raises many kinds; each means "no ISD for this cube"
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise IsdError(f"{path}: ale could not build an ISD ({first[:200]})") from exc
    return parse_isd_json(text, os.fspath(path))


def _table_isd(cube: Cube, instrument: dict[str, Any], kernels: list[Path],
               name: str, bands: list[int | None] | None) -> list[dict[str, Any]]:
    kernels_group = cube.group("Kernels") or {}
    pool = build_kernel_pool(cube.naif_keywords(), kernels_group, kernels, cube=name)
    ikid = _int_keyword(kernels_group, ("NaifFrameCode", "NaifIkCode"), name)
    tables = TableSource(cube, pool, ikid, name, kernels)
    ctx = _context(cube, instrument, pool, ikid, name, pointing=tables.pointing,
                   position=tables.position, source=tables)
    return _assemble(ctx, lambda: body_code(pool, instrument.get("TargetName"), name), bands)


def _kernel_isd(cube: Cube, instrument: dict[str, Any], paths: list[Path],
                name: str, bands: list[int | None] | None) -> list[dict[str, Any]]:
    from .naif.furnish import furnished
    from .naif.live_pool import LivePool
    from .naif.naif_source import NaifSource, naif_ids

    ikid = _int_keyword(cube.group("Kernels") or {}, ("NaifFrameCode", "NaifIkCode"), name)
    with furnished(paths, name):
        pool = LivePool.collect([f"*{ikid}*"], cube.naif_keywords(), cube=name)
        target = instrument.get("TargetName")
        ids = naif_ids(ikid, str(target or ""), lambda: body_code(pool, target, name), name)
        pool.add_patterns([f"*{ids.target}*"])
        kernels = NaifSource(ids, pool, name)
        ctx = _context(cube, instrument, pool, ikid, name, source=kernels)
        return _assemble(ctx, lambda: ids.target, bands)


def _assemble(ctx: BuildContext, target_code: Callable[[], int],
              bands: list[int | None] | None) -> list[dict[str, Any]]:
    """The ISDs of ``bands`` (None: every cube band) from the driver's camera keys, one
    per distinct camera (equal camera keys share one ISD)."""
    instrument = ctx.instrument
    builder = find_builder(instrument.get("SpacecraftName"), instrument.get("InstrumentId"),
                           ctx, ctx.path)
    if bands is None:
        count = ctx.cube.shape[0]
        bands = list(range(1, count + 1)) if builder.band_dependent else [None] * count
    cameras: list[dict[str, Any]] = []
    isds: list[dict[str, Any]] = []
    done: dict[int | None, int] = {}
    out = []
    for band in bands:
        if band not in done:
            camera = builder.build(replace(ctx, band=band))
            same = next((i for i, c in enumerate(cameras) if _equal(c, camera)), None)
            if same is None:
                cameras.append(camera)
                isds.append(_finish(ctx, dict(camera), target_code))
                same = len(isds) - 1
            done[band] = same
        out.append(isds[done[band]])
    if ctx.cube.shape[0] > 1 and len(bands) > 1:
        log.info("%s: %d bands, %d geometr%s", ctx.path, len(bands), len(isds),
                 "y" if len(isds) == 1 else "ies")
    return out


def _equal(a: Any, b: Any) -> bool:
    """Equal camera keys (numbers exactly, arrays element by element)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.array_equal(np.asarray(a), np.asarray(b)))
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b, strict=True))
    return bool(a == b)


def _finish(ctx: BuildContext, camera: dict[str, Any],
            target_code: Callable[[], int]) -> dict[str, Any]:
    """One ISD from a driver's camera keys and the states its source gives."""
    name, instrument, pool = ctx.path, ctx.instrument, ctx.pool
    ephemeris = ctx.source
    spacecraft = instrument.get("SpacecraftName")
    sampling = {key: camera.pop(key) for key in SAMPLING_KEYS if key in camera}
    times, body_times = sample_times({**camera, **sampling}, ctx.lines)
    position = ephemeris.instrument_position(times, abcorr=sampling.get("_abcorr"),
                                             spacecraft=sampling.get("_spacecraft"))
    pointing = ephemeris.instrument_pointing(times, sensor_frame=sampling.get("_sensor_frame"))
    body = ephemeris.body_rotation(body_times)
    sun = ephemeris.sun_position(body_times)

    code = target_code()
    radii = pool.require_list(f"BODY{code}_RADII", 3)
    naif_keywords = dict(pool.values)
    naif_keywords.setdefault("BODY_CODE", code)
    naif_keywords.setdefault("BODY_FRAME_CODE", (body.constant_frames or
                                                 body.time_dependent_frames)[0])
    naif_keywords.setdefault(f"BODY{code}_RADII", radii)

    isd: dict[str, Any] = {
        "isis_camera_version": require_int(ctx.kernels_group, "CameraVersion", name,
                                           "Kernels", default=1),
        "image_lines": ctx.lines,
        "image_samples": ctx.samples,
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
    validate_isd(isd, name)
    return isd


def _lookup(isd: Mapping[str, Any], dotted: str) -> Any:
    node: Any = isd
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            raise KeyError(dotted)
        node = node[part]
    return node


def validate_isd(isd: Mapping[str, Any], name: str = "<isd>") -> None:
    """Check that an ISD holds what a usgscsm sensor model needs; IsdError if not."""
    model = isd.get("name_model")
    if model not in (LINE_SCANNER, FRAME, PUSH_FRAME):
        raise IsdError(
            f"{name}: name_model = {model!r}; expected {LINE_SCANNER}, {FRAME} or "
            f"{PUSH_FRAME}"
        )
    for key in REQUIRED_KEYS["common"] + REQUIRED_KEYS[model]:
        try:
            value = _lookup(isd, key)
        except KeyError:
            raise IsdError(f"{name}: key {key} is missing; it is not a complete usgscsm "
                           "ISD (build it with isd_from_cube or ale)") from None
        if value is None:
            raise IsdError(f"{name}: key {key} is null")
    for key in ("image_lines", "image_samples"):
        value = isd[key]
        if isinstance(value, bool) or not isinstance(value, int | float) or value < 1:
            raise IsdError(f"{name}: {key} = {value!r} is not a positive pixel count")
    for block, values in (("instrument_position", "positions"),
                          ("instrument_pointing", "quaternions"),
                          ("body_rotation", "quaternions")):
        n_values = len(isd[block][values])
        n_times = len(isd[block]["ephemeris_times"])
        if n_values != n_times or n_times == 0:
            raise IsdError(f"{name}: {block} has {n_values} {values} for {n_times} "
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


def parse_isd_json(text: str, name: str = "<isd>") -> dict[str, Any]:
    """The ISD object of a JSON text (our IsdError when it is not JSON or not an object)."""
    try:
        isd = json.loads(text)
    except json.JSONDecodeError as exc:
        raise IsdError(f"{name}: not JSON ({exc.msg} at line {exc.lineno}); expected an "
                       "ale/usgscsm ISD") from exc
    if not isinstance(isd, dict):
        raise IsdError(f"{name}: the JSON is a {type(isd).__name__}, not an ISD object")
    return isd


def save_isd(isd: Mapping[str, Any], path: str | os.PathLike[str]) -> Path:
    """Write an ISD as JSON (2-space indent, full float precision); returns the path."""
    p = Path(path)
    try:
        p.write_text(json.dumps(isd, indent=2) + "\n", encoding="utf-8")
    except (OSError, TypeError, ValueError) as exc:
        raise OutputError(f"{p}: cannot write ISD ({exc}); check the folder is writable") from exc
    return p
