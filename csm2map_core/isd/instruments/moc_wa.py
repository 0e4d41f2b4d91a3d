"""Mars Global Surveyor MOC wide angle (red and blue): ISIS MocWideAngleCamera semantics.

ISIS (MocWideAngleCamera.cpp, MocLabels.cpp): start time = the clock count, line rate
= LineExposureDuration x DowntrackSumming (ms), sample summing CrosstrackSumming,
starting detector FirstLineSample (ISIS pixel: CSM = that - 1), focal length from the
IK. The detector origin and along-track offset are (1674.65, 6.7785) for red and
(1688.58, -0.8486) for blue (taken from the pool's BORESIGHT_SAMPLE and
ALONGTRACK_OFFSET when the IAK supplies them, else ISIS's own values), so
detector_center = (-offset, origin - 0.5). Summing modes 13 and 27 map samples to
detectors through a table (MocWideAngleDetectorMap) and are refused here.

Distortion (MocWideAngleDistortionMap, coefficients hard-coded in ISIS): an odd
polynomial of the field angle, theta' = theta P(theta^2), with a separate inverse
polynomial, and a y scale for blue; the ISD names it ``mocwa``. ale writes a radial
[0, -0.007, 0.007] instead, which is not ISIS's model. The CK time bias of -1.15 s
is already in the tables (spiceinit applied it when it sampled the CK).
"""

from __future__ import annotations

from typing import Any

from ...errors import UnsupportedInstrumentError
from .base import BuildContext, clock_et, label_float, require_coverage
from .line_scan_isd import line_scan_isd

__all__ = ["build", "KEYS", "DESCRIPTION", "DISTORTION"]

DESCRIPTION = "MGS MOC wide angle (MARS GLOBAL SURVEYOR / MOC-WA)"
KEYS = [("MARS GLOBAL SURVEYOR", "MOC-WA")]

#: ISIS MocWideAngleCamera detector origin sample and along-track offset per filter.
_FOCAL_PLANE = {"RED": (1674.65, 6.7785), "BLUE": (1688.58, -0.8486)}

#: ISIS MocWideAngleDistortionMap: (forward coefficients, inverse coefficients, y scale).
DISTORTION = {
    "RED": ([0.9993258, 0.4655529, -0.1548756, 1.827967, -3.057435, 2.226331],
            [0.9995458, -0.4237090, 0.2810857, -0.1697522, 0.068131536, -0.012665644], 1.0),
    "BLUE": ([1.000246, 0.4612695, 0.2352545, 0.3535922, -0.2853861, 0.5574971],
             [0.9994557, -0.4515307, 0.3152195, -0.1993053, 0.081707217, -0.014814299],
             1.000452),
}


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a MOC WA ISD."""
    ik, pool = ctx.ikid, ctx.pool
    flt = str((ctx.cube.group("BandBin") or {}).get("FilterName", "")).strip().upper()
    if flt not in _FOCAL_PLANE:
        raise UnsupportedInstrumentError(f"{ctx.path}: MOC WA FilterName {flt!r} is neither "
                                         "RED nor BLUE")
    crosstrack = label_float(ctx, "CrosstrackSumming")
    if crosstrack in (13.0, 27.0):
        raise UnsupportedInstrumentError(
            f"{ctx.path}: MOC WA CrosstrackSumming {crosstrack:g} maps samples to detectors "
            "through a table, which a usgscsm ISD cannot hold; pass an ISD with --isd")
    origin, offset = _FOCAL_PLANE[flt]
    origin = float(pool.values.get(f"INS{ik}_BORESIGHT_SAMPLE", origin))
    offset = float(pool.values.get(f"INS{ik}_ALONGTRACK_OFFSET", offset))
    rate = label_float(ctx, "LineExposureDuration") * label_float(ctx, "DowntrackSumming")
    rate /= 1000.0
    start = clock_et(ctx, "SpacecraftClockCount")
    first = start + (ctx.alpha.line_start - 0.5) * rate
    require_coverage(ctx, first, first + ctx.lines * ctx.alpha.line_scale * rate)
    forward, inverse, scale = DISTORTION[flt]
    return line_scan_isd(
        ctx,
        sensor_name=f"MGS_MOC_WA_{flt}",
        start_et=start,
        line_rate=rate,
        summing=crosstrack,
        first_sample=label_float(ctx, "FirstLineSample") - 1.0,
        focal_length=pool.require_float(f"INS{ik}_FOCAL_LENGTH"),
        distortion={"mocwa": {"forward": forward, "inverse": inverse, "y_scale": scale}},
        detector_center=(-offset, origin - 0.5),
    )
