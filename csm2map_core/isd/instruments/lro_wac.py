"""LRO LROC WAC (UV and VIS push frame): ISIS LroWideAngleCamera semantics
(isis/src/lro/objs/LroWideAngleCamera/LroWideAngleCamera.cpp).

One ISD describes one cube band (``ctx.band``, default 1; ISIS ``SetBand``): the filter
whose INS<ik>_FILTER_BANDCENTER is that band's BandBin Center gives the band's first
detector line (FILTER_OFFSET) and its own NAIF code ``ik - (base + FILTER_BANDID)`` (base
14 for UV, 7 for VIS), whose FOCAL_LENGTH, BORESIGHT_SAMPLE/LINE, ITRANS and OD_K
describe it; its framelet offset is its rank among the IK's filters by FILTER_OFFSET
times ColorOffset (negated when DataFlipped; 0 in BW mode). Framelets of 16 detector
lines summed by 4 (UV) or 14 unsummed (VIS), in reversed order when DataFlipped, never
geometrically flipped, the cube's even or odd ones (Framelets); ISIS's detector-map
start at the clock count SpacecraftClockStartCount + ExposureDuration / 2; first
detector sample INS<ik>_<InstrumentModeId>[Mode]_SAMPLE_OFFSET (ISIS starting sample
offset + 1); focal-plane origin ISIS pixel (BORESIGHT + 1), CSM BORESIGHT + 0.5.
Distortion: ISIS's LroWideAngleCameraDistortionMap with the filter's OD_K (``lrowac``,
camera/isis_distortion.py; usgscsm has no such model, ale's ``radial`` is another one).
"""

from __future__ import annotations

from typing import Any

from ...errors import LabelError
from .base import BuildContext, bandbin_value, clock_et, label_float, label_text
from .push_frame_isd import parent_lines, push_frame_isd

__all__ = ["build", "KEYS", "DESCRIPTION", "BAND_DEPENDENT", "band_constants"]

DESCRIPTION = "LRO LROC WAC push frame (LUNAR RECONNAISSANCE ORBITER / WAC-UV, WAC-VIS)"
KEYS = [("LUNAR RECONNAISSANCE ORBITER", "WAC-UV"), ("LUNAR RECONNAISSANCE ORBITER", "WAC-VIS")]
#: LroWideAngleCamera's geometry is the band's filter's (SetBand).
BAND_DEPENDENT = True

#: LroWideAngleCamera: filter NAIF code = ik - (base + FILTER_BANDID).
_FILTER_CODE_BASE = {"UV": 14, "VIS": 7}


def band_constants(ctx: BuildContext, uv: bool) -> tuple[int, float, int]:
    """(NAIF code of the band's filter, its first detector line (0-based), its rank among
    the IK's filters ordered by first detector line)."""
    center = bandbin_value(ctx, "Center")
    ik, pool = ctx.ikid, ctx.pool
    wavelengths = [int(float(v)) for v in pool.require_list(f"INS{ik}_FILTER_BANDCENTER")]
    if int(float(center)) not in wavelengths:
        raise LabelError(f"{ctx.path}: BandBin Center {center} is none of the WAC filters "
                         f"{wavelengths} (INS{ik}_FILTER_BANDCENTER)")
    i = wavelengths.index(int(float(center)))
    band_id = int(pool.require_list(f"INS{ik}_FILTER_BANDID")[i])
    code = ik - (_FILTER_CODE_BASE["UV" if uv else "VIS"] + band_id)
    offsets = [int(float(v)) for v in pool.require_list(f"INS{ik}_FILTER_OFFSET")]
    rank = sorted(set(offsets)).index(offsets[i])  # ISIS sorts the filters by offset
    return code, float(offsets[i]), rank


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of an LRO WAC ISD (one band, see the module doc)."""
    uv = label_text(ctx, "InstrumentId").upper().endswith("UV")
    code, first_line, rank = band_constants(ctx, uv)
    pool = ctx.pool
    mode = label_text(ctx, "InstrumentModeId").upper()
    flipped = label_text(ctx, "DataFlipped", default="No").upper() == "YES"
    offset = rank * int(label_float(ctx, "ColorOffset", default=0.0)) * (-1 if flipped else 1)
    if mode == "BW":
        mode += label_text(ctx, "Mode")
        offset = 0
    sample_offset = pool.require_float(f"INS{ctx.ikid}_{mode}_SAMPLE_OFFSET")
    exposure = label_float(ctx, "ExposureDuration") / 1000.0
    height, summing = (16, 4.0) if uv else (14, 1.0)
    framelets = label_text(ctx, "Framelets", default="").upper()
    return push_frame_isd(
        ctx, sensor_name=label_text(ctx, "InstrumentId"),
        et_start=clock_et(ctx, "SpacecraftClockStartCount") + exposure / 2.0,
        exposure=exposure, interframe_delay=label_float(ctx, "InterframeDelay") / 1000.0,
        framelet_height=height, summing=summing,
        focal_length=pool.require_float(f"INS{code}_FOCAL_LENGTH"),
        detector_center=(pool.require_float(f"INS{code}_BORESIGHT_LINE") + 0.5,
                         pool.require_float(f"INS{code}_BORESIGHT_SAMPLE") + 0.5),
        focal2pixel=(pool.require_list(f"INS{code}_ITRANSL", 3),
                     pool.require_list(f"INS{code}_ITRANSS", 3)),
        distortion={"lrowac": {"coefficients": pool.require_list(f"INS{code}_OD_K")}},
        flipped=False, reversed_order=flipped, framelet_offset=offset,
        parent_framelets=parent_lines(ctx) // int(height // summing),
        even_framelets=framelets == "EVEN" if framelets in ("EVEN", "ODD") else None,
        first_line=first_line, first_sample=sample_offset)
