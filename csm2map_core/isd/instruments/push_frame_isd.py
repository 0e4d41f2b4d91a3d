"""The ISD keys every push-frame camera shares (usgscsm's push-frame model, camera/pushframe.py).

ISIS's PushFrameCameraDetectorMap exposes parent framelet F (1-based) at ``start + (F -
offset - 1) * rate``, or ``start + (N - F + offset) * rate`` when the framelet order is
reversed (N framelets in the parent image, ``offset`` the band's framelet offset of
``SetFrameletOffset``); its exposure duration is left at 0, so that is the framelet's
time. usgscsm exposes framelet f (0-based) at ``starting_ephemeris_time +
exposure_duration / 2 + f * interframe_delay`` (reversed: ``n - 1 - f``, n framelets in
the ISD's image). :func:`push_frame_isd` writes the start that gives each framelet ISIS's
time, and places a cropped cube (AlphaCube) in its parent's framelets with our keys
``framelet_line_offset`` (the cube's first line within its first framelet) and
``framelet_parity`` (which framelets hold data in an even or odd cube: ISIS's
PushFrameCameraGroundMap looks only at those); see docs/push_frame.md.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...errors import IsdError
from .base import PUSH_FRAME, BuildContext, focal_plane_keys

__all__ = ["push_frame_isd", "parent_lines"]


def parent_lines(ctx: BuildContext) -> int:
    """ISIS's ParentLines(): the AlphaCube's AlphaLines, else the cube's lines."""
    alpha = ctx.cube.alpha_cube()
    return int(alpha["AlphaLines"]) if alpha else ctx.lines


def push_frame_isd(ctx: BuildContext, *, sensor_name: str, et_start: float, exposure: float,
                   interframe_delay: float, framelet_height: int, summing: float,
                   focal_length: float, detector_center: tuple[float, float],
                   focal2pixel: tuple[list[float], list[float]], distortion: dict[str, Any],
                   flipped: bool, reversed_order: bool = False, framelet_offset: int = 0,
                   parent_framelets: int | None = None, even_framelets: bool | None = None,
                   first_line: float = 0.0, first_sample: float = 0.0) -> dict[str, Any]:
    """Camera keys of a push-frame ISD from ISIS's PushFrameCameraDetectorMap inputs.

    ``et_start``: its start time (s); ``interframe_delay``: its framelet rate (s);
    ``framelet_height``: detector lines per framelet; ``framelet_offset``, ``reversed_order``
    and ``parent_framelets`` (default: parent lines // framelet lines): its
    SetFrameletOffset and SetFrameletOrderReversed; ``even_framelets``: the cube's
    ``Framelets = Even`` (True) or Odd (False), None when every framelet holds data;
    ``exposure``: the ISD's exposure_duration (s); ``detector_center`` CSM (line, sample);
    ``first_line``: the band's first detector line (0-based, SetBandFirstDetectorLine);
    ``first_sample``: CSM detector sample of the parent's first pixel edge.
    """
    a = ctx.alpha
    h = int(framelet_height // summing)
    crop = a.line_start - 0.5  # parent lines above the cube's first line
    if a.line_scale != 1.0 or crop != int(crop):
        raise IsdError(f"{ctx.path}: a push-frame cube cropped at a fractional line or "
                       "reduced in lines (AlphaCube) has no whole framelets; project its "
                       "parent, or a crop at whole lines")
    first, offset = divmod(int(crop), h)  # the cube's first framelet in the parent, and
    framelets = -(-(offset + ctx.lines) // h)  # its first line in that framelet
    total = parent_framelets if parent_framelets is not None else parent_lines(ctx) // h
    if reversed_order:
        slot0 = et_start + (total - first - framelets + framelet_offset) * interframe_delay
    else:
        slot0 = et_start + (first - framelet_offset) * interframe_delay
    start = slot0 - exposure / 2.0
    stop = start + framelets * interframe_delay + exposure
    out: dict[str, Any] = {
        "name_model": PUSH_FRAME,
        "name_sensor": sensor_name,
        "starting_ephemeris_time": start,
        "ending_ephemeris_time": stop,
        "center_ephemeris_time": (start + stop) / 2.0,
        "exposure_duration": exposure,
        "interframe_delay": interframe_delay,
        "framelet_order_reversed": bool(reversed_order),
        "framelets_flipped": bool(flipped),
        "framelet_height": int(framelet_height),
        "framelet_line_offset": offset,
        "num_lines_overlap": 0,
        "detector_sample_summing": summing * a.sample_scale,
        "detector_line_summing": summing,
        **focal_plane_keys(focal_length, detector_center, focal2pixel, distortion),
        "starting_detector_line": first_line,
        "starting_detector_sample": first_sample + (a.sample_start - 0.5) * summing,
        "_ephemeris_times": np.linspace(start, stop, ctx.lines + 1),
    }
    if even_framelets is not None:
        # ISIS: parent framelet F holds data when (F even) == (even != reversed order)
        wanted_even = even_framelets != reversed_order
        out["framelet_parity"] = (first + 1) % 2 if wanted_even else first % 2
    return out
