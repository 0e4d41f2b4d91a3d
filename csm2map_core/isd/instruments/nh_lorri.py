"""New Horizons LORRI: ISIS NewHorizonsLorriCamera semantics.

Exposure time: the clock count SpacecraftClockStartCount, the centre of the exposure.
Focal length INS<ik>_FOCAL_LENGTH (ISIS insists on FOCAL_LENGTH_UNITS = mm), pitch
INS<ik>_PIXEL_SIZE (um); the 1x1 and 4x4 modes are separate instrument codes, so the
summing is 1; focal-plane origin INS<ik>_CCD_CENTER + 1 (0-based in the IK), CSM
CCD_CENTER + 0.5. Distortion, NewHorizonsLorriDistortionMap: u = d (1 - e2 r^2 - e5 y
- e6 x) with (e2, e5, e6) = INS<ik>_OOC_EM, our ``nhlorri`` block (docs/distortion.md).
ISIS builds that map with zDirection -1 (LORRI looks along -Z of NH_LORRI_1X1 / 4X4), so
the ISD's focal length is -INS<ik>_FOCAL_LENGTH (docs/conventions.md, "Look direction").
"""

from __future__ import annotations

from typing import Any

from ...errors import KernelError
from .base import BuildContext, frame_time, label_text
from .frame_isd import frame_isd

__all__ = ["build", "KEYS", "DESCRIPTION"]

DESCRIPTION = "New Horizons LORRI (NEW HORIZONS / LORRI)"
KEYS = [("NEW HORIZONS", "LORRI")]


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of a LORRI ISD."""
    ik, pool = ctx.ikid, ctx.pool
    units = str(pool.get(f"INS{ik}_FOCAL_LENGTH_UNITS", "mm")).strip()
    if units != "mm":
        raise KernelError(f"{ctx.path}: INS{ik}_FOCAL_LENGTH_UNITS = {units!r}; ISIS needs a "
                          "LORRI IK with the focal length in mm (version 200 or later)")
    centre = pool.require_list(f"INS{ik}_CCD_CENTER", 2)
    coefficients = pool.require_list(f"INS{ik}_OOC_EM", 3)

    def recipe() -> float:
        return ctx.source.clock_to_et(label_text(ctx, "SpacecraftClockStartCount"))

    return frame_isd(ctx, sensor_name="LORRI",
                     focal_length=pool.require_float(f"INS{ik}_FOCAL_LENGTH"), summing=1.0,
                     distortion={"nhlorri": {"coefficients": coefficients}},
                     center_time=frame_time(ctx, recipe),
                     detector_center=(centre[1] + 0.5, centre[0] + 0.5),
                     z_direction=-1.0)  # NewHorizonsLorriCamera: the map's zDirection -1
