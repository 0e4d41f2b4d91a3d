"""Where an ISD's ephemerides come from: one interface, two routes.

An instrument driver never reads a SPICE table or calls CSPICE itself: it converts
label times with ``ctx.source`` and the builder asks the same source for the states
at the times the driver's camera keys imply. Two sources implement
:class:`EphemerisSource`:

- :class:`TableSource` (route ``"tables"``): the cube's InstrumentPosition,
  InstrumentPointing, BodyRotation and SunPosition tables, returned as spiceinit stored
  them (the requested times are ignored: ISIS cached what its camera needs), clock
  counts through NaifKeywords ``CLOCK_ET_*_COMPUTED``;
- :class:`~csm2map_core.isd.naif.naif_source.NaifSource` (route ``"kernels"``): the
  furnished NAIF kernels through spiceypy, sampled at the requested times.

Sampling on the kernel route (:func:`sample_times`): a frame camera at its
``center_ephemeris_time`` only (ale's ``Framer``); a line scanner at ``lines + 1``
equally spaced times from the start of the first line to the end of the last (ale's
``LineScanner``), at most :data:`MAX_SAMPLES` (CK attitude is interpolated between
records, so more samples add size, not accuracy); body rotation and Sun at the first
and last of those times. A driver can ask for its own times (the camera key
``_ephemeris_times``).
"""

from __future__ import annotations

import os
import re
import struct
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ..cube.reader import Cube
from ..errors import KernelError, LabelError, TableError
from .naif_kernels import KernelPool, kernel_kind, resolve_kernel_path
from .spice_tables import PositionStates, RotationStates, read_position_table, read_rotation_table

__all__ = ["EphemerisSource", "TableSource", "sample_times", "line_scan_end", "decode_clock_et",
           "clock_key", "MAX_SAMPLES", "SAMPLING_KEYS"]

#: Most ephemeris samples a line scanner gets on the kernel route.
MAX_SAMPLES = 4001

#: Camera keys a driver may add to steer the sampling; the builder removes them.
SAMPLING_KEYS = ("_ephemeris_times", "_abcorr", "_sensor_frame", "_spacecraft")


class EphemerisSource(Protocol):
    """What a driver and the builder may ask of an ephemeris source (module doc)."""

    @property
    def route(self) -> str:
        """``tables`` or ``kernels``."""

    @property
    def pool(self) -> KernelPool:
        """The text-kernel constants of the route."""

    def clock_to_et(self, count: str, sclk: int | None = None) -> float:
        """Ephemeris time (s past J2000 TDB) of a spacecraft clock string."""

    def utc_to_et(self, text: str) -> float:
        """Ephemeris time of a UTC string."""

    def exposure_time(self, recipe: Callable[[], float]) -> float:
        """A frame camera's exposure time: the cached time (tables) or ``recipe()``."""

    def instrument_position(self, times: np.ndarray, *, abcorr: str | None = None,
                            spacecraft: int | None = None) -> PositionStates:
        """Spacecraft relative to the target, J2000, km and km/s."""

    def instrument_pointing(self, times: np.ndarray, *, sensor_frame: int | None = None
                            ) -> RotationStates:
        """J2000 -> sensor frame."""

    def body_rotation(self, times: np.ndarray) -> RotationStates:
        """J2000 -> target body-fixed frame."""

    def sun_position(self, times: np.ndarray) -> PositionStates:
        """Sun relative to the target, J2000."""


def decode_clock_et(text: str, source: str = "", key: str = "") -> float:
    """A NaifKeywords ``CLOCK_ET_..._COMPUTED`` value: 16 hex digits of a little-endian
    double, the ephemeris time (s past J2000 TDB) of the clock count."""
    value = str(text).strip().strip('"')
    if not re.fullmatch(r"[0-9a-fA-F]{16}", value):
        raise LabelError(f"{source}: NaifKeywords {key} = {value!r} is not 16 hex digits; "
                         "re-run spiceinit")
    return struct.unpack("<d", bytes.fromhex(value))[0]


def _as_number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def clock_key(values: Mapping[str, Any], count: str, sclk: int | None = None) -> str | None:
    """The NaifKeywords ``CLOCK_ET_<sc>_<count>_COMPUTED`` key of a clock count, or None.

    The count is matched as text first, then as a number: pvl reads a count such as
    ``698713127.000`` (THEMIS) as 698713127.0, which no longer spells the key.
    """
    text = " ".join(str(count).split())
    suffix = f"_{text}_COMPUTED"
    keys = [k for k in values if k.startswith("CLOCK_ET_") and k.endswith(suffix)]
    if not keys and _as_number(text) is not None:
        number = _as_number(text)
        for k in values:
            m = re.fullmatch(r"CLOCK_ET_-?\d+_(.+)_COMPUTED", k)
            if m is not None and _as_number(m.group(1)) == number:
                keys.append(k)
    preferred = [k for k in keys if sclk is not None and k.startswith(f"CLOCK_ET_{sclk}_")]
    return next(iter(preferred or keys), None)


def _wrap(source: str, func: Any, *args: Any, **kwargs: Any) -> Any:
    try:
        return func(*args, **kwargs)
    except TableError as exc:
        raise TableError(f"{source}: {exc}") from exc


class TableSource:
    """The SPICE tables of a spiceinit'd cube (see module docstring)."""

    route = "tables"

    def __init__(self, cube: Cube, pool: KernelPool, ikid: int, source: str,
                 kernels: Iterable[str | os.PathLike[str]] | None = None) -> None:
        self.cube = cube
        self.pool = pool
        self.source = source
        self._kernels = [Path(os.fspath(k)) for k in kernels or []]
        self.pointing = _wrap(source, read_rotation_table, cube.table("InstrumentPointing"),
                              "InstrumentPointing", default_frame=ikid)
        self.position = _wrap(source, read_position_table, cube.table("InstrumentPosition"),
                              "InstrumentPosition")

    def clock_to_et(self, count: str, sclk: int | None = None) -> float:
        """NaifKeywords ``CLOCK_ET_<sc>_<count>_COMPUTED`` (ISIS stores the conversions)."""
        text = " ".join(str(count).split())
        key = clock_key(self.pool.values, text, sclk)
        if key is None:
            raise KernelError(
                f"{self.source}: no NaifKeywords CLOCK_ET_*_{text}_COMPUTED for clock count "
                f"{text}; re-run spiceinit with ISIS >= 3.6 (it stores the clock conversion), "
                "or build from kernels with --kernel FILE"
            )
        return decode_clock_et(self.pool.values[key], self.source, key)

    def utc_to_et(self, text: str) -> float:
        """UTC -> ET with the leap-seconds kernel given by --kernel or named by the label."""
        lsk = next((p for p in self._kernels if kernel_kind(p) == "lsk"), None)
        if lsk is None:
            names = (self.cube.group("Kernels") or {}).get("LeapSecond")
            for spec in names if isinstance(names, list) else [names]:
                lsk = resolve_kernel_path(str(spec)) if spec else None
                if lsk is not None:
                    break
        if lsk is None:
            raise KernelError(f"{self.source}: converting the label time {text!r} needs a "
                              "leap-seconds kernel; pass one with --kernel naif0012.tls or set "
                              "$ISISDATA")
        # spiceypy costs 0.2 s to import: only when a table-route driver needs it.
        import spiceypy

        from .naif.furnish import furnished, spice_call

        with furnished([lsk], self.source):
            return float(spice_call(f"{self.source}: time {text!r}", spiceypy.str2et, text))

    def exposure_time(self, recipe: Callable[[], float]) -> float:
        """The time spiceinit cached (ISIS's own exposure time; the recipe is not needed)."""
        times = self.pointing.times
        return float(times[0]) if times.size == 1 else float((times[0] + times[-1]) / 2.0)

    def instrument_position(self, times: np.ndarray, **_: Any) -> PositionStates:
        """The InstrumentPosition table."""
        return self.position

    def instrument_pointing(self, times: np.ndarray, **_: Any) -> RotationStates:
        """The InstrumentPointing table."""
        return self.pointing

    def body_rotation(self, times: np.ndarray) -> RotationStates:
        """The BodyRotation table (frame BODY_FRAME_CODE when the table names none)."""
        code = self.pool.values.get("BODY_FRAME_CODE")
        frame = int(float(code)) if code is not None else None
        return _wrap(self.source, read_rotation_table, self.cube.table("BodyRotation"),
                     "BodyRotation", default_frame=frame)

    def sun_position(self, times: np.ndarray) -> PositionStates:
        """The SunPosition table."""
        return _wrap(self.source, read_position_table, self.cube.table("SunPosition"),
                     "SunPosition")


def line_scan_end(camera: Mapping[str, Any], lines: int) -> float:
    """Ephemeris time of the bottom edge of the last line of a line-scan ISD."""
    rows = camera["line_scan_rate"]
    line, offset, rate = (float(v) for v in rows[-1])
    return float(camera["center_ephemeris_time"]) + offset + (lines + 0.5 - line) * rate


def sample_times(camera: Mapping[str, Any], lines: int) -> tuple[np.ndarray, np.ndarray]:
    """(ephemeris times for positions and pointing, times for body rotation and Sun)."""
    own = camera.get("_ephemeris_times")
    if own is not None:
        times = np.asarray(own, dtype=float)
    elif "line_scan_rate" in camera:
        start = float(camera["starting_ephemeris_time"])
        count = min(lines + 1, MAX_SAMPLES)
        times = np.linspace(start, line_scan_end(camera, lines), max(count, 2))
    else:
        times = np.array([float(camera["center_ephemeris_time"])])
    body = times if times.size == 1 else times[[0, -1]]
    return times, body
