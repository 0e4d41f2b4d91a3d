"""The ISD keys every push-frame camera shares (usgscsm's push-frame model, camera/pushframe.py).

ISIS's PushFrameCameraDetectorMap exposes framelet f at ``start + f * frame_rate`` (its
exposure duration left at 0, the framelet's time is that start); usgscsm exposes it at
``starting_ephemeris_time + exposure_duration / 2 + f * interframe_delay``. The driver
gives ISIS's framelet-0 time; ``starting_ephemeris_time`` is that less half the exposure
so that both models see each framelet at the same time.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .base import PUSH_FRAME, BuildContext, focal_plane_keys

__all__ = ["push_frame_isd"]


def push_frame_isd(ctx: BuildContext, *, sensor_name: str, first_framelet_et: float,
                   exposure: float, interframe_delay: float, framelet_height: int,
                   summing: float, focal_length: float, detector_center: tuple[float, float],
                   focal2pixel: tuple[list[float], list[float]], distortion: dict[str, Any],
                   flipped: bool, first_line: float = 0.0,
                   first_sample: float = 0.0) -> dict[str, Any]:
    """Camera keys of a push-frame ISD (times s, focal length mm, ``framelet_height``
    in detector lines, ``detector_center`` CSM (line, sample))."""
    framelets = ctx.lines // max(int(framelet_height // summing), 1)
    start = first_framelet_et - exposure / 2.0
    stop = start + framelets * interframe_delay + exposure
    return {
        "name_model": PUSH_FRAME,
        "name_sensor": sensor_name,
        "starting_ephemeris_time": start,
        "ending_ephemeris_time": stop,
        "center_ephemeris_time": (start + stop) / 2.0,
        "exposure_duration": exposure,
        "interframe_delay": interframe_delay,
        "framelet_order_reversed": False,
        "framelets_flipped": bool(flipped),
        "framelet_height": int(framelet_height),
        "num_lines_overlap": 0,
        "detector_sample_summing": summing,
        "detector_line_summing": summing,
        **focal_plane_keys(focal_length, detector_center, focal2pixel, distortion),
        "starting_detector_line": first_line,
        "starting_detector_sample": first_sample,
        "_ephemeris_times": np.linspace(start, stop, ctx.lines + 1),
    }
