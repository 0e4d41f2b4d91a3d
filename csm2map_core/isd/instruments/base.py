"""What every instrument module gets, and the pieces of an ISD they share.

Pixel conventions: ISIS pixel centres are at integers (first pixel 1), usgscsm's at
half-integers (first pixel 0.5), so ISIS = CSM + 0.5 (docs/conventions.md, "Pixel
origins"). An AlphaCube maps a cropped or reduced cube (beta) to its parent (alpha) per
axis: ``alpha = start + scale * (beta - 0.5)``, ISIS coordinates, ``scale = (end -
start) / beta_size``; in CSM terms ``alpha_csm = start - 0.5 + scale * beta_csm``.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from ...cube.label import require_float
from ...cube.reader import Cube
from ...errors import IsdError, LabelError
from ..ephemeris import EphemerisSource, decode_clock_et
from ..naif_kernels import KernelPool
from ..spice_tables import PositionStates, RotationStates

__all__ = [
    "BuildContext",
    "AlphaMap",
    "decode_clock_et",
    "clock_et",
    "line_scan_timing",
    "frame_time",
    "label_float",
    "label_text",
    "bandbin_value",
    "frame_detector",
    "utc_time",
    "cached_time_range",
    "LINE_SCANNER",
    "FRAME",
    "PUSH_FRAME",
]

LINE_SCANNER = "USGS_ASTRO_LINE_SCANNER_SENSOR_MODEL"
FRAME = "USGS_ASTRO_FRAME_SENSOR_MODEL"
PUSH_FRAME = "USGS_ASTRO_PUSH_FRAME_SENSOR_MODEL"


@dataclass(frozen=True)
class AlphaMap:
    """Child (beta) -> parent (alpha) mapping of one cube, ISIS pixel coordinates."""

    line_start: float = 0.5
    line_scale: float = 1.0
    sample_start: float = 0.5
    sample_scale: float = 1.0

    @classmethod
    def from_values(cls, values: dict[str, float | int] | None) -> AlphaMap:
        """From :meth:`Cube.alpha_cube` numbers (None: the cube is its own parent)."""
        if not values:
            return cls()
        return cls(
            line_start=float(values["AlphaStartingLine"]),
            line_scale=(float(values["AlphaEndingLine"]) - float(values["AlphaStartingLine"]))
            / int(values["BetaLines"]),
            sample_start=float(values["AlphaStartingSample"]),
            sample_scale=(
                float(values["AlphaEndingSample"]) - float(values["AlphaStartingSample"])
            )
            / int(values["BetaSamples"]),
        )


@dataclass
class BuildContext:
    """Everything an instrument module needs to write its part of the ISD.

    ``source`` is the ephemeris source of the route (tables or NAIF kernels, see
    :mod:`csm2map_core.isd.ephemeris`): drivers convert label times with it and read
    constants from ``pool``, so one driver serves both routes. ``pointing`` and
    ``position`` are the cube's tables on the table route and None on the kernel route
    (the builder samples the kernels after the driver has given its times). ``band`` is
    the cube band the ISD describes (1-based, ISIS's virtual band of ``Camera::SetBand``);
    None: the driver's default (band 1, see :func:`bandbin_value`).
    """

    path: str
    cube: Cube
    instrument: dict[str, Any]
    kernels_group: dict[str, Any]
    pool: KernelPool
    ikid: int
    lines: int
    samples: int
    alpha: AlphaMap
    source: EphemerisSource
    pointing: RotationStates | None = None
    position: PositionStates | None = None
    band: int | None = None


def label_float(ctx: BuildContext, key: str, default: float | None = None) -> float:
    """Instrument-group keyword as a float (units dropped); LabelError if absent."""
    return require_float(ctx.instrument, key, ctx.path, "Instrument", default=default)


def label_text(ctx: BuildContext, key: str, default: str | None = None) -> str:
    """Instrument-group keyword as text, runs of white space collapsed; LabelError if absent."""
    value = ctx.instrument.get(key)
    if value is None:
        if default is not None:
            return default
        raise LabelError(f"{ctx.path}: Instrument keyword {key} is missing; the label is "
                         "incomplete")
    return " ".join(str(value).split())


def bandbin_value(ctx: BuildContext, key: str) -> Any:
    """BandBin ``key``'s value for the context's band (band 1 when it is None): the label
    holds one value per cube band (ISIS's cubeatt keeps the selected bands' values).
    LabelError when the keyword is missing or has too few values."""
    value = (ctx.cube.group("BandBin") or {}).get(key)
    if value is None:
        raise LabelError(f"{ctx.path}: BandBin keyword {key} is missing; the label is "
                         "incomplete")
    values = value if isinstance(value, list | tuple) else [value]
    band = ctx.band or 1
    if band > len(values):
        raise LabelError(f"{ctx.path}: BandBin {key} has {len(values)} values, none for band "
                         f"{band}")
    return values[band - 1]


def clock_et(ctx: BuildContext, count_key: str, sclk: int | None = None) -> float:
    """Ephemeris time of the clock count in Instrument keyword ``count_key``.

    Through ``ctx.source``: the SCLK kernel on the kernel route (clock ``sclk``, default
    the spacecraft's), NaifKeywords ``CLOCK_ET_<sc>_<count>_COMPUTED`` on the table
    route (ISIS stores the conversion there).
    """
    count = label_text(ctx, count_key)
    if isinstance(ctx.instrument.get(count_key), float):
        count = _literal(ctx, count_key, count)
    return ctx.source.clock_to_et(count, sclk)


def _literal(ctx: BuildContext, key: str, fallback: str) -> str:
    """The value of Instrument keyword ``key`` as the label writes it: a clock count that
    pvl read as a number loses trailing zeros of its fraction (THEMIS VIS
    ``1023406812.230`` is tick 230 of 256, not 23)."""
    match = re.search(rf"^\s*{re.escape(key)}\s*=\s*\"?([0-9.:/]+)", ctx.cube.label_text,
                      re.MULTILINE)
    return match.group(1) if match else fallback


def frame_time(ctx: BuildContext, recipe: Callable[[], float]) -> float:
    """A frame camera's exposure (centre) time: the time spiceinit cached on the table
    route, ``recipe()`` (the driver's formula from label and kernels) on the kernel route."""
    return ctx.source.exposure_time(recipe)


def line_scan_timing(start_et: float, line_rate: float, lines: int,
                     alpha: AlphaMap) -> dict[str, Any]:
    """Timing keys of a line-scan ISD.

    ``start_et`` is the time of the parent image's first line (its top edge, ISIS
    line 0.5) and ``line_rate`` the parent's seconds per line. The AlphaCube shifts
    the start to the cube's first line and scales the rate for reduced cubes. The
    centre is the mean of start and stop time, as ale computes it (so the numbers
    match ale's ISDs to the last bit).
    """
    start = start_et + (alpha.line_start - 0.5) * line_rate
    rate = line_rate * alpha.line_scale
    stop = start + lines * rate
    center = (start + stop) / 2.0
    return {
        "interpolation_method": "lagrange",
        "line_scan_rate": [[0.5, start - center, rate]],
        "starting_ephemeris_time": start,
        "center_ephemeris_time": center,
    }


def focal_plane_keys(focal_length: float, detector_center: Sequence[float],
                     focal2pixel: tuple[Sequence[float], Sequence[float]],
                     distortion: dict[str, Any]) -> dict[str, Any]:
    """The ISD keys of the focal plane that frame and push-frame models share
    (focal length mm, ``detector_center`` CSM (line, sample), ``focal2pixel`` (lines,
    samples) coefficients)."""
    return {
        "focal_length_model": {"focal_length": focal_length},
        "detector_center": {"line": float(detector_center[0]),
                            "sample": float(detector_center[1])},
        "focal2pixel_lines": [float(v) for v in focal2pixel[0]],
        "focal2pixel_samples": [float(v) for v in focal2pixel[1]],
        "optical_distortion": distortion,
    }


def frame_detector(ctx: BuildContext, summing: float, first_sample: float = 0.0,
                   first_line: float = 0.0) -> dict[str, Any]:
    """Summing and starting detector pixel with the AlphaCube folded in.

    usgscsm's detector pixel is ``csm * summing + starting``; ISIS's is
    ``(parent_isis - 0.5) * summing + first`` in CSM terms, parent from the AlphaCube.
    """
    a = ctx.alpha
    return {
        "detector_sample_summing": summing * a.sample_scale,
        "detector_line_summing": summing * a.line_scale,
        "starting_detector_sample": first_sample + (a.sample_start - 0.5) * summing,
        "starting_detector_line": first_line + (a.line_start - 0.5) * summing,
    }


def utc_time(ctx: BuildContext, key: str) -> float:
    """Ephemeris time of the UTC in Instrument keyword ``key`` (through ``ctx.source``:
    the leap-seconds kernel of the route)."""
    return ctx.source.utc_to_et(label_text(ctx, key))


def cached_time_range(ctx: BuildContext) -> tuple[float, float]:
    """(start, end) ephemeris times spiceinit cached the SPICE for (InstrumentPointing
    CkTableStartTime / CkTableEndTime; table route): ISIS's own camera times."""
    keywords = ctx.cube.table("InstrumentPointing").keywords
    try:
        return float(keywords["CkTableStartTime"]), float(keywords["CkTableEndTime"])
    except (KeyError, TypeError, ValueError):
        raise IsdError(f"{ctx.path}: InstrumentPointing has no CkTableStartTime/EndTime; "
                       "re-run spiceinit attach=true") from None

