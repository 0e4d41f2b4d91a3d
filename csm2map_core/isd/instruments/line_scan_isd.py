"""The ISD keys every pushbroom line scanner shares (usgscsm line-scan model)."""

from __future__ import annotations

from typing import Any

from .base import LINE_SCANNER, BuildContext, line_scan_timing

__all__ = ["line_scan_isd"]


def line_scan_isd(
    ctx: BuildContext,
    *,
    sensor_name: str,
    start_et: float,
    line_rate: float,
    summing: float,
    first_sample: float,
    focal_length: float,
    distortion: dict[str, Any],
    focal2pixel_lines: list[float] | None = None,
    focal2pixel_samples: list[float] | None = None,
    detector_center: tuple[float, float] | None = None,
    first_line: float = 0.0,
    line_summing: float | None = None,
) -> dict[str, Any]:
    """Camera keys of a line-scan ISD from ISIS's LineScanCameraDetectorMap inputs.

    ``start_et``: ephemeris time of the parent's first line (s); ``line_rate``: seconds
    per parent line; ``summing``: ISIS detector sample summing; ``first_sample``:
    ISIS starting detector sample minus 1 (SampleFirstPixel), i.e. the CSM detector
    sample of the parent's first pixel edge. The boresight keys of NaifKeywords give
    the detector centre: sample - 0.5 (ISIS -> CSM), line as is (as ale does), unless
    ``detector_center`` (CSM line, sample) is given; ``first_line``: the starting detector
    line; ``line_summing``: the line summing when it is not ``summing``.
    """
    ik = ctx.ikid
    pool = ctx.pool
    a = ctx.alpha
    out: dict[str, Any] = {
        "name_model": LINE_SCANNER,
        "name_sensor": sensor_name,
    }
    out.update(line_scan_timing(start_et, line_rate, ctx.lines, a))
    out.update({
        "detector_sample_summing": summing * a.sample_scale,
        "detector_line_summing": summing if line_summing is None else line_summing,
        "focal_length_model": {"focal_length": focal_length},
        "detector_center": {
            "line": float(detector_center[0]),
            "sample": float(detector_center[1]),
        } if detector_center is not None else {
            "line": pool.require_float(f"INS{ik}_BORESIGHT_LINE"),
            "sample": pool.require_float(f"INS{ik}_BORESIGHT_SAMPLE") - 0.5,
        },
        "focal2pixel_lines": focal2pixel_lines
        if focal2pixel_lines is not None
        else pool.require_list(f"INS{ik}_ITRANSL", 3),
        "focal2pixel_samples": focal2pixel_samples
        if focal2pixel_samples is not None
        else pool.require_list(f"INS{ik}_ITRANSS", 3),
        "optical_distortion": distortion,
        "starting_detector_line": first_line,
        "starting_detector_sample": first_sample + (a.sample_start - 0.5) * summing,
    })
    return out
