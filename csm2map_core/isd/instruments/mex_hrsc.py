"""Mars Express HRSC line scanner (nadir, stereo, photometric and colour heads): ISIS
HrscCamera semantics (isis/src/mex/objs/HrscCamera).

Line times: the cube's LineScanTimes table (EphemerisTime, ExposureTime, LineStart),
one row per change of line rate (VariableLineScanCameraDetectorMap): line LineStart
starts at EphemerisTime and lines last ExposureTime until the next row; the ISD's
``line_scan_rate`` rows are the same, relative to the centre time (the mean of the first
row's time and the end of the last line, as ale computes it). Sample summing Summing;
focal-plane origin (INS<ik>_BORESIGHT_SAMPLE, _LINE) of the head's code (NaifIkCode,
ISIS pixels: CSM sample - 0.5); focal length and iTrans of that code; no distortion
(CameraDistortionMap without coefficients); sensor frame MEX_HRSC_HEAD (-41210, ISIS
``instrumentRotation()->SetFrame(-41210)``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...errors import TableError, UnsupportedInstrumentError
from .base import BuildContext, label_float
from .line_scan_isd import line_scan_isd

__all__ = ["build", "KEYS", "DESCRIPTION", "SENSOR_FRAME", "line_scan_rows"]

DESCRIPTION = "MEX HRSC line scanner (MARS EXPRESS / HRSC)"
KEYS = [("MARS EXPRESS", "HRSC")]

#: HrscCamera: instrumentRotation()->SetFrame(-41210) (MEX_HRSC_HEAD).
SENSOR_FRAME = -41210


def line_scan_rows(ctx: BuildContext) -> tuple[list[list[float]], float, float]:
    """(line_scan_rate rows relative to the centre, start time, centre time) of the cube's
    LineScanTimes table, in the cube's lines (AlphaCube line offset applied)."""
    table = ctx.cube.table("LineScanTimes")
    times = np.asarray(table["EphemerisTime"], dtype=float)
    rates = np.asarray(table["ExposureTime"], dtype=float)
    starts = np.asarray(table["LineStart"], dtype=float)
    if times.size == 0:
        raise TableError(f"{ctx.path}: table LineScanTimes is empty; HRSC needs its line times")
    a = ctx.alpha
    if a.line_scale != 1.0:
        raise UnsupportedInstrumentError(f"{ctx.path}: an HRSC cube reduced along track "
                                         "(AlphaCube line scale != 1) is not supported")
    first = a.line_start - 0.5  # parent lines above the cube's first line
    rows_line = starts - 0.5 - first  # CSM line of each row's first line centre
    # The time of the cube's first line: the row holding parent line first + 1.
    k = int(np.searchsorted(starts, first + 1.0, side="right") - 1)
    start = times[max(k, 0)] + (first + 1.0 - starts[max(k, 0)]) * rates[max(k, 0)]
    stop = times[-1] + (first + ctx.lines - starts[-1] + 1.0) * rates[-1]
    center = (start + stop) / 2.0
    rows = [[float(line), float(t - center), float(r)]
            for line, t, r in zip(rows_line, times, rates, strict=True)]
    return rows, float(start), float(center)


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of an HRSC line-scan ISD."""
    ik, pool = ctx.ikid, ctx.pool
    rows, start, center = line_scan_rows(ctx)
    summing = label_float(ctx, "Summing", default=1.0)
    camera = line_scan_isd(
        ctx,
        sensor_name="HRSC",
        start_et=start,
        line_rate=rows[0][2],
        summing=summing,
        first_sample=0.0,
        focal_length=pool.require_float(f"INS{ik}_FOCAL_LENGTH"),
        distortion={"radial": {"coefficients": [0.0, 0.0, 0.0]}},
    )
    camera.update(line_scan_rate=rows, starting_ephemeris_time=start,
                  center_ephemeris_time=center)
    camera["_sensor_frame"] = SENSOR_FRAME
    return camera
