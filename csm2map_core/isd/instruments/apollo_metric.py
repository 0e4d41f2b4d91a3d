"""Apollo 15, 16, 17 Metric (mapping) camera: ISIS ApolloMetricCamera semantics.

Exposure time: the label's StartTime is the shutter centre. Focal-plane origin: the
middle of the scanned frame, ISIS pixel (ParentSamples / 2, ParentLines / 2), CSM
- 0.5; focal length and iTrans from the IK. Distortion: ISIS's ApolloMetricDistortionMap
(radial to r^6 about the principal point INS<ik>_PP, plus decentering INS<ik>_DECENTER:
j1, j2 and the angle t0), our ``apollometric`` block (docs/distortion.md). Look
direction: that map is built with zDirection -1 (the camera looks along -Z of
A15_METRIC etc.), so the ISD's focal length is -INS<ik>_FOCAL_LENGTH
(docs/conventions.md, "Look direction").
"""

from __future__ import annotations

from typing import Any

from .base import BuildContext, frame_time, label_text
from .frame_isd import frame_isd

__all__ = ["build", "KEYS", "DESCRIPTION"]

DESCRIPTION = "Apollo 15 / 16 / 17 Metric camera"
KEYS = [(f"APOLLO {n}", "METRIC") for n in (15, 16, 17)]


def build(ctx: BuildContext) -> dict[str, Any]:
    """Camera part of an Apollo Metric ISD."""
    alpha = ctx.cube.alpha_cube() or {}
    parent_lines = float(alpha.get("AlphaLines", ctx.lines))
    parent_samples = float(alpha.get("AlphaSamples", ctx.samples))

    def recipe() -> float:
        return ctx.source.utc_to_et(label_text(ctx, "StartTime"))

    ik, pool = ctx.ikid, ctx.pool
    distortion = {"apollometric": {
        "principal_point": pool.require_list(f"INS{ik}_PP", 2),
        "coefficients": pool.require_list(f"INS{ik}_OD_K", 3),
        "decentering": pool.require_list(f"INS{ik}_DECENTER", 3)}}
    return frame_isd(ctx, sensor_name="METRIC",
                     focal_length=pool.require_float(f"INS{ik}_FOCAL_LENGTH"),
                     summing=1.0, distortion=distortion,
                     center_time=frame_time(ctx, recipe),
                     detector_center=(parent_lines / 2.0 - 0.5, parent_samples / 2.0 - 0.5),
                     z_direction=-1.0)  # ApolloMetricDistortionMap: CameraDistortionMap(-1)
