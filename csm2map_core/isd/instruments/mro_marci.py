"""MRO MARCI (push frame): ISIS MarciCamera semantics
(isis/src/mro/objs/MarciCamera/MarciCamera.cpp, MarciDistortionMap.cpp).

One ISD describes one cube band (``ctx.band``, default 1; ISIS ``SetBand``), a filter
named by that band's BandBin FilterName: its first detector line (BLUE 709, GREEN 734,
ORANGE 760, RED 786, NIR 811, LONG_UV 266, SHORT_UV 293; 0-based), its framelet offset
(NIR 0, RED 1, ORANGE 2, GREEN 3, BLUE 4, LONG_UV 5, SHORT_UV 6, times ColorOffset,
negated when DataFlipped) and its filter number (BLUE 0 ... SHORT_UV 6: the distortion
map's first guess). Framelets of 16 detector lines summed by SummingMode (both axes),
never geometrically flipped, in reversed order when DataFlipped (ISIS counts
ParentLines / (16 / SummingMode) of them), the cube's even or odd ones (Framelets).
ISIS's detector-map start: the clock count SpacecraftClockCount less half of
ExposureDuration / 1000 (ISIS divides the label's value by 1000, whatever its unit);
framelet rate InterframeDelay (s). Focal length INS<ik>_FOCAL_LENGTH, pixel pitch
INS<ik>_PIXEL_SIZE; focal plane of INS-74400 (ITRANSS / ITRANSL), detector origin ISIS
pixel (512.5, 768.5) for the VIS camera (-74410: the middle of the orange framelet),
(512.5, 288.5) for the UV camera (-74420); CSM = that - 0.5. Distortion
MarciDistortionMap (``marci``: INS<ik>_DISTORTION_COEFFS in pixels).
"""

from __future__ import annotations

from typing import Any

from ...errors import LabelError, UnsupportedInstrumentError
from .base import BuildContext, bandbin_value, clock_et, label_float, label_text
from .push_frame_isd import parent_lines, push_frame_isd

__all__ = ["build", "KEYS", "DESCRIPTION", "BAND_DEPENDENT", "FILTERS", "ORIGINS",
           "FRAMELET_HEIGHT", "FOCAL_PLANE_CODE"]

DESCRIPTION = "MRO MARCI push frame (MARS RECONNAISSANCE ORBITER / Marci)"
KEYS = [("MARS RECONNAISSANCE ORBITER", "Marci")]
#: MarciCamera's first detector line, framelet offset and distortion guess are the band's.
BAND_DEPENDENT = True

#: MarciCamera: filter -> (first detector line, framelet offset factor, filter number).
FILTERS = {"BLUE": (709, 4, 0), "GREEN": (734, 3, 1), "ORANGE": (760, 2, 2),
           "RED": (786, 1, 3), "NIR": (811, 0, 4), "LONG_UV": (266, 5, 5),
           "SHORT_UV": (293, 6, 6)}
#: MarciCamera: NaifIkCode -> detector origin (ISIS sample, line).
ORIGINS = {-74410: (512.5, 760.0 + 8.5), -74420: (512.5, 288.5)}
FRAMELET_HEIGHT = 16  # detector lines
#: The focal-plane map's NAIF code (CameraFocalPlaneMap(this, -74400)).
FOCAL_PLANE_CODE = -74400


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a MARCI ISD (one band, see the module doc)."""
    ik, pool = ctx.ikid, ctx.pool
    if ik not in ORIGINS:
        raise UnsupportedInstrumentError(f"{ctx.path}: MARCI NaifIkCode {ik}; ISIS's "
                                         "MarciCamera knows -74410 (VIS) and -74420 (UV)")
    name = " ".join(str(bandbin_value(ctx, "FilterName")).split()).upper()
    if name not in FILTERS:
        raise LabelError(f"{ctx.path}: BandBin FilterName {name} is none of MARCI's filters "
                         f"({', '.join(FILTERS)})")
    first_line, rank, number = FILTERS[name]
    summing = label_float(ctx, "SummingMode")
    flipped = int(label_float(ctx, "DataFlipped")) != 0
    offset = rank * int(label_float(ctx, "ColorOffset")) * (-1 if flipped else 1)
    exposure = label_float(ctx, "ExposureDuration") / 1000.0
    origin_sample, origin_line = ORIGINS[ik]
    framelets = label_text(ctx, "Framelets", default="").upper()
    return push_frame_isd(
        ctx, sensor_name="MARCI",
        et_start=clock_et(ctx, "SpacecraftClockCount") - exposure / 2.0,
        exposure=exposure, interframe_delay=label_float(ctx, "InterframeDelay"),
        framelet_height=FRAMELET_HEIGHT, summing=summing,
        focal_length=pool.require_float(f"INS{ik}_FOCAL_LENGTH"),
        detector_center=(origin_line - 0.5, origin_sample - 0.5),
        focal2pixel=(pool.require_list(f"INS{FOCAL_PLANE_CODE}_ITRANSL", 3),
                     pool.require_list(f"INS{FOCAL_PLANE_CODE}_ITRANSS", 3)),
        distortion={"marci": {
            "coefficients": pool.require_list(f"INS{ik}_DISTORTION_COEFFS", 4),
            "pixel_pitch": pool.require_float(f"INS{ik}_PIXEL_SIZE"),
            "filter": number}},
        flipped=False, reversed_order=flipped, framelet_offset=offset,
        parent_framelets=parent_lines(ctx) // (FRAMELET_HEIGHT // int(summing)),
        even_framelets=framelets == "EVEN" if framelets in ("EVEN", "ODD") else None,
        first_line=float(first_line))
