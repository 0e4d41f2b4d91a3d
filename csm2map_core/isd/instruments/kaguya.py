"""Kaguya (SELENE) Terrain Camera TC1/TC2 and Multiband Imager: ISIS's Kaguya cameras.

TC (isis/src/kaguya/objs/KaguyaTcCamera): start = the clock count
SpacecraftClockStartCount (decimal seconds, ISIS ``getClockTime(count, -1, true)``: a
tick count, CSPICE ``sct2e``); line rate LineSamplingInterval (ms); starting detector
sample by SwathModeId (FULL 1, NOMINAL 297, HALF 1172; ISIS 1-based, CSM - 1);
focal-plane origin (BORESIGHT_SAMPLE, BORESIGHT_LINE) of the IK; iTrans of the IK;
distortion KaguyaTcCameraDistortionMap = usgscsm's ``kaguyalism`` (INS<ik>_DISTORTION_COEF_X
/ _Y about the boresight INS<ik>_BORESIGHT x, y). The detector line is the focal
plane's line offset, 0 (LineScanCameraDetectorMap::SetParent). The instrument frame is
the label's NaifCkCode (ISIS ``Spice::init``), e.g. LISM_TC1_HEAD.

MI (isis/src/kaguya/objs/KaguyaMiCamera): start = UTC StartTime; line rate
CorrectedSamplingInterval (ms); no summing, first detector sample 1; pixel pitch
INS<ik>_PIXEL_SIZE; focal-plane origin (INS<ik>_CENTER[0], INS<ik>_CENTER[1] - 1);
distortion KaguyaMiCameraDistortionMap, polynomials in the detector's y
(INS<ik>_DISTORTION_COEF_X / _Y, 3 terms VIS, 4 NIR, about INS<ik>_BORESIGHT x, y): our
``kaguyami`` block (usgscsm's ``kaguyalism`` takes the polynomials in r instead).
"""

from __future__ import annotations

from typing import Any

from ...errors import LabelError
from .base import BuildContext, label_float, label_text
from .line_scan_isd import line_scan_isd

__all__ = ["build", "KEYS", "DESCRIPTION", "TC_FIRST_SAMPLE", "kaguyalism", "clock_ticks_et"]

DESCRIPTION = "Kaguya TC1, TC2 and MI (KAGUYA / TC1, TC2, MI-VIS, MI-NIR)"
KEYS = [("KAGUYA", name) for name in ("TC1", "TC2", "MI-VIS", "MI-NIR")]

#: KaguyaTcCamera: ISIS starting detector sample per SwathModeId (no kernel holds it).
TC_FIRST_SAMPLE = {"FULL": 1.0, "NOMINAL": 297.0, "HALF": 1172.0}


def clock_ticks_et(ctx: BuildContext, key: str) -> float:
    """ET of a clock count written as decimal seconds (ISIS getClockTime(..., true))."""
    text = label_text(ctx, key).split()[0]  # the number, without its unit
    ticks = getattr(ctx.source, "ticks_to_et", None)
    if ticks is None:  # tables: ISIS cached the conversion in NaifKeywords
        return ctx.source.clock_to_et(text)
    return float(ticks(float(text)))


def kaguyalism(ctx: BuildContext, code: int) -> dict[str, Any]:
    """usgscsm's ``kaguyalism`` block of instrument ``code`` (ISIS Kaguya distortion maps)."""
    pool = ctx.pool
    boresight = pool.require_list(f"INS{code}_BORESIGHT", 3)
    return {"kaguyalism": {
        "x": pool.require_list(f"INS{code}_DISTORTION_COEF_X"),
        "y": pool.require_list(f"INS{code}_DISTORTION_COEF_Y"),
        "boresight_x": boresight[0], "boresight_y": boresight[1]}}


def _ck_frame(ctx: BuildContext) -> int | None:
    code = ctx.kernels_group.get("NaifCkCode")
    return None if code is None else int(code)


def _tc(ctx: BuildContext) -> dict[str, Any]:
    ik, pool = ctx.ikid, ctx.pool
    swath = label_text(ctx, "SwathModeId", default="FULL").upper()
    if swath not in TC_FIRST_SAMPLE:
        raise LabelError(f"{ctx.path}: SwathModeId = {swath!r}; Kaguya TC has "
                         f"{', '.join(TC_FIRST_SAMPLE)}")
    return line_scan_isd(
        ctx,
        sensor_name=label_text(ctx, "InstrumentName", default=label_text(ctx, "InstrumentId")),
        start_et=clock_ticks_et(ctx, "SpacecraftClockStartCount"),
        line_rate=label_float(ctx, "LineSamplingInterval") / 1000.0,
        summing=1.0,
        first_sample=TC_FIRST_SAMPLE[swath] - 1.0,
        focal_length=pool.require_float(f"INS{ik}_FOCAL_LENGTH"),
        distortion=kaguyalism(ctx, ik),
    )


def _mi(ctx: BuildContext) -> dict[str, Any]:
    ik, pool = ctx.ikid, ctx.pool
    center_sample, center_line = pool.require_list(f"INS{ik}_CENTER", 2)
    block = kaguyalism(ctx, ik)["kaguyalism"]
    return line_scan_isd(
        ctx,
        sensor_name=label_text(ctx, "InstrumentName", default=label_text(ctx, "InstrumentId")),
        start_et=ctx.source.utc_to_et(label_text(ctx, "StartTime")),
        line_rate=label_float(ctx, "CorrectedSamplingInterval") / 1000.0,
        summing=1.0,
        first_sample=0.0,
        focal_length=pool.require_float(f"INS{ik}_FOCAL_LENGTH"),
        distortion={"kaguyami": block},
        detector_center=(center_line - 1.0, center_sample - 0.5),
    )


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a Kaguya TC or MI ISD."""
    instrument = label_text(ctx, "InstrumentId").upper()
    camera = _tc(ctx) if instrument.startswith("TC") else _mi(ctx)
    frame = _ck_frame(ctx)
    if frame is not None:
        camera["_sensor_frame"] = frame
    return camera
