"""MGS Mars Orbiter Camera, narrow and wide angle: ISIS's MocNarrowAngleCamera,
MocWideAngleCamera and MocLabels (isis/src/mgs/objs).

Both: start = the clock count SpacecraftClockCount; line rate LineExposureDuration (ms)
x DowntrackSumming (MocLabels::Compute, p_trueLineRate); summing CrosstrackSumming
across and DowntrackSumming along track; first detector sample FirstLineSample (ISIS
1-based, CSM - 1); focal-plane origin sample INS<ik>_BORESIGHT_SAMPLE (ISIS pixels) and
detector line INS<ik>_ALONGTRACK_OFFSET (ISIS's SetDetectorOffset; the IAK holds the
values the camera classes write out: NA 1024.5 and 0, WA red 1674.65 and 6.7785, blue
1688.58 and -0.8486); pointing 1.15 s early (ISIS SetTimeBias(-1.15); the IAK's
INS<ik>_CK_TIME_BIAS, which the kernel route applies).

Distortion: NA none (a CameraDistortionMap without coefficients); WA
MocWideAngleDistortionMap, an odd polynomial in the field angle with a y scale and
ISIS's own fitted inverse polynomial, written as our ``mocwa`` block (the coefficients
are constants of the ISIS class, per filter; docs/distortion.md).
The wide angle's variable crosstrack summing modes 13 and 27 (MocLabels' mode tables)
are not supported.
"""

from __future__ import annotations

from typing import Any

from ...errors import UnsupportedInstrumentError
from .base import BuildContext, clock_et, label_float, label_text
from .line_scan_isd import line_scan_isd

__all__ = ["build", "KEYS", "DESCRIPTION", "WA_DISTORTION"]

DESCRIPTION = "MGS MOC narrow and wide angle (MARS GLOBAL SURVEYOR / MOC-NA, MOC-WA)"
KEYS = [("MARS GLOBAL SURVEYOR", "MOC-NA"), ("MARS GLOBAL SURVEYOR", "MOC-WA")]

#: MocWideAngleDistortionMap: (p_coefs, p_scale, p_icoefs) per filter (no kernel holds
#: them).
WA_DISTORTION = {
    "RED": ((0.9993258, 0.4655529, -0.1548756, 1.827967, -3.057435, 2.226331), 1.0,
            (0.9995458, -0.4237090, 0.2810857, -0.1697522, 0.068131536, -0.012665644)),
    "BLUE": ((1.000246, 0.4612695, 0.2352545, 0.3535922, -0.2853861, 0.5574971), 1.000452,
             (0.9994557, -0.4515307, 0.3152195, -0.1993053, 0.081707217, -0.014814299)),
}


def _filter(ctx: BuildContext) -> str:
    band = ctx.cube.group("BandBin") or {}
    name = " ".join(str(band.get("FilterName", "")).split()).upper()
    if name not in WA_DISTORTION:
        raise UnsupportedInstrumentError(f"{ctx.path}: MOC-WA BandBin FilterName = {name!r}; "
                                         "ISIS's MOC wide angle camera knows RED and BLUE")
    return name


def _wide_angle_distortion(name: str) -> dict[str, Any]:
    coefficients, scale, inverse = WA_DISTORTION[name]
    return {"mocwa": {"coefficients": list(coefficients), "y_scale": scale,
                      "inverse_coefficients": list(inverse)}}


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a MOC NA or WA ISD."""
    ik, pool = ctx.ikid, ctx.pool
    wide = label_text(ctx, "InstrumentId").upper() == "MOC-WA"
    across = label_float(ctx, "CrosstrackSumming")
    along = label_float(ctx, "DowntrackSumming")
    if wide and across in (13.0, 27.0):
        raise UnsupportedInstrumentError(
            f"{ctx.path}: MOC-WA CrosstrackSumming = {across:g} sums a varying number of "
            "detectors per sample (MocLabels' mode tables); not supported")
    filter_name = _filter(ctx) if wide else ""
    return line_scan_isd(
        ctx,
        sensor_name=f"MGS_MOC_WA_{filter_name}" if wide else "MGS_MOC_NA",
        start_et=clock_et(ctx, "SpacecraftClockCount"),
        line_rate=label_float(ctx, "LineExposureDuration") / 1000.0 * along,
        summing=across,
        line_summing=along,
        first_sample=label_float(ctx, "FirstLineSample") - 1.0,
        focal_length=pool.require_float(f"INS{ik}_FOCAL_LENGTH"),
        distortion=(_wide_angle_distortion(filter_name) if wide
                    else {"radial": {"coefficients": [0.0, 0.0, 0.0]}}),
        detector_center=(0.0, pool.require_float(f"INS{ik}_BORESIGHT_SAMPLE") - 0.5),
        first_line=pool.require_float(f"INS{ik}_ALONGTRACK_OFFSET"),
    )
