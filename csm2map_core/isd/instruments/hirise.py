"""MRO HiRISE: ISIS HiriseCamera semantics (isis/src/mro/objs/HiriseCamera).

Line rate: unbinned = (74 + DeltaLineTimerCount / 16) microseconds, times Summing.
Start: the clock count SpacecraftClockStartCount in MRO's high-precision clock -74999,
minus unbinned (Tdi / 2 - 0.5) (the start is the first TDI line), plus unbinned
(Summing / 2 - 0.5) (the middle of the binned line). CCD = cpmm2ccd[CpmmNumber];
focal plane of that CCD (INS<-74600 - ccd>_ITRANSS / _ITRANSL), origin sample 1024.5
(ISIS pixels, CSM 1024), detector line offset -64 + Tdi / 2 (ISIS's centred line number,
the detector line LineScanCameraDetectorMap images on); summing Summing along both
axes; channel 0 starts at detector sample 1025 (ISIS), channel 1 at 1. Focal length and
radial distortion OD_K of the instrument (-74699); sensor frame MRO_HIRISE_OPTICAL_AXIS
(-74690), which ISIS sets with InstrumentRotation()->SetFrame(-74690).

ale's ISD carries placeholders for what ISIS takes from this class (detector centre 0, 0,
summing 1, starting sample 0), so ale's and ISIS's cameras differ; ours is ISIS's.
"""

from __future__ import annotations

from typing import Any

from ...errors import LabelError
from .base import BuildContext, label_float
from .line_scan_isd import line_scan_isd

__all__ = ["build", "KEYS", "DESCRIPTION", "CPMM_TO_CCD", "CLOCK", "SENSOR_FRAME",
           "DETECTOR_ORIGIN_SAMPLE"]

DESCRIPTION = "MRO HiRISE (MARS RECONNAISSANCE ORBITER / HIRISE)"
KEYS = [("MARS RECONNAISSANCE ORBITER", "HIRISE"), ("MARS_RECONNAISSANCE_ORBITER", "HIRISE")]

#: HiriseCamera: CPMM number -> CCD number (wiring; no kernel holds it).
CPMM_TO_CCD = (0, 1, 2, 3, 12, 4, 10, 11, 5, 13, 6, 7, 8, 9)
#: HiriseCamera: scs2e_c(-74999, ...), MRO's high-precision clock.
CLOCK = -74999
#: HiriseCamera: InstrumentRotation()->SetFrame(-74690).
SENSOR_FRAME = -74690
#: HiriseCamera: focalMap->SetDetectorOrigin(1024.5, 0.0) (ISIS pixels).
DETECTOR_ORIGIN_SAMPLE = 1024.5


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a HiRISE ISD (one channel of one CCD)."""
    ik, pool = ctx.ikid, ctx.pool
    tdi = label_float(ctx, "Tdi")
    summing = label_float(ctx, "Summing")
    cpmm = int(label_float(ctx, "CpmmNumber"))
    if not 0 <= cpmm < len(CPMM_TO_CCD):
        raise LabelError(f"{ctx.path}: CpmmNumber = {cpmm}; HiRISE has CPMMs 0 to 13")
    ccd_code = -74600 - CPMM_TO_CCD[cpmm]
    unbinned = (74.0 + label_float(ctx, "DeltaLineTimerCount") / 16.0) / 1.0e6
    start = ctx.source.clock_to_et(str(ctx.instrument["SpacecraftClockStartCount"]), CLOCK)
    start += unbinned * (summing / 2.0 - 0.5) - unbinned * (tdi / 2.0 - 0.5)
    channel = int(label_float(ctx, "ChannelNumber"))
    camera = line_scan_isd(
        ctx,
        sensor_name="HIRISE CAMERA",
        start_et=start,
        line_rate=unbinned * summing,
        summing=summing,
        first_sample=1024.0 if channel == 0 else 0.0,
        focal_length=pool.require_float(f"INS{ik}_FOCAL_LENGTH"),
        distortion={"radial": {"coefficients": pool.require_list(f"INS{ik}_OD_K")}},
        focal2pixel_lines=pool.require_list(f"INS{ccd_code}_ITRANSL", 3),
        focal2pixel_samples=pool.require_list(f"INS{ccd_code}_ITRANSS", 3),
        detector_center=(0.0, DETECTOR_ORIGIN_SAMPLE - 0.5),
        first_line=-64.0 + tdi / 2.0,
    )
    camera["_sensor_frame"] = SENSOR_FRAME
    return camera
