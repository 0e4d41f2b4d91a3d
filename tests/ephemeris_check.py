"""Our ephemeris at the reference's own sample times (issue 22).

Where a correction of :mod:`isis_corrections` takes ephemeris blocks of ale's expected
ISD from ours (ale samples too coarsely, or at another exposure time), the grid metric
no longer judges those states. This check does: our ISD is built again with every block
sampled at the times ale's block holds (the builder's sampling replaced by ale's times),
and our states are compared with ale's there, one by one: positions in metres, rotations
(J2000 -> the block's frame, constant rotation included) in microradians and, for the
instrument pointing, in pixels of the camera's IFOV.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from unittest import mock

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from instrument_cases import case_tables, load_case

#: The ephemeris blocks of an ISD: positions (km) and rotations.
POSITIONS = ("instrument_position", "sun_position")
ROTATIONS = ("instrument_pointing", "body_rotation")
STATE_BLOCKS = POSITIONS + ROTATIONS


@dataclass
class EphemerisDifference:
    """Largest differences, ours - ale's, at ale's sample times, per block (the blocks
    checked only): metres for positions, microradians for rotations."""

    per_block: dict[str, float]
    pointing_px: float  # the instrument pointing's largest angle in IFOV pixels
    samples: dict[str, int]

    def text(self) -> str:
        """One line for the acceptance table: each block's figure (and sample count)."""
        parts = []
        for block, value in self.per_block.items():
            short = block.replace("instrument_", "").replace("_position", "").replace(
                "_rotation", "")
            if block in POSITIONS:
                figure = f"{value:.2g} m"
            elif block == "instrument_pointing":
                figure = f"{value:.2g} urad, {self.pointing_px:.2g} px"
            else:
                figure = f"{value:.2g} urad"
            parts.append(f"{short} {figure} ({self.samples[block]})")
        return "; ".join(parts)


def _rotations(isd: dict[str, Any], block: str) -> tuple[np.ndarray, np.ndarray]:
    from csm2map_core.camera.isd_access import IsdReader
    from csm2map_core.camera.linescan import orientation_table

    return orientation_table(IsdReader(isd), block)


def _angles(qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
    """Rotation angles (rad) between unit quaternions, row by row: |qa - qb| = 2 sin(a / 4)
    (exact near 0, where arccos of the dot product is not)."""
    sign = np.where(np.sum(qa * qb, axis=1) < 0.0, -1.0, 1.0)
    chord = np.linalg.norm(qa - sign[:, None] * qb, axis=1)
    return 4.0 * np.arcsin(np.minimum(chord / 2.0, 1.0))


def ours_at(name: str, expected: dict[str, Any], blocks: tuple[str, ...]) -> dict[str, Any]:
    """Our ISD of case ``name`` with its states sampled at ``expected``'s times: the
    positions and pointing at the union of those blocks' times, the body rotation and the
    Sun at the union of theirs."""
    from csm2map_core.isd import builder, isd_from_cube

    def union(keys: tuple[str, ...]) -> np.ndarray:
        times = [np.asarray(expected[k]["ephemeris_times"], float) for k in keys]
        return np.unique(np.concatenate(times))

    instrument = union(tuple(k for k in ("instrument_position", "instrument_pointing")))
    body = union(("body_rotation", "sun_position"))
    case = load_case(name)
    with case_tables(case), mock.patch.object(builder, "sample_times",
                                              lambda camera, lines: (instrument, body)):
        return isd_from_cube(case.label, kernels=case.kernels)


def _pick(times: np.ndarray, wanted: np.ndarray) -> np.ndarray:
    index = np.searchsorted(times, wanted)
    assert np.array_equal(times[index], wanted), "our ISD was not sampled at ale's times"
    return index


def ephemeris_difference(name: str, expected: dict[str, Any],
                         blocks: tuple[str, ...]) -> EphemerisDifference:
    """Ours against ``expected`` (ale's ISD of case ``name``) at ale's own sample times,
    for the ephemeris blocks among ``blocks``."""
    from csm2map_core.camera import sensor_from_isd

    blocks = tuple(b for b in STATE_BLOCKS if b in blocks)
    ours = ours_at(name, expected, blocks)
    per_block: dict[str, float] = {}
    samples: dict[str, int] = {}
    pointing_px = math.nan
    for block in blocks:
        wanted = np.asarray(expected[block]["ephemeris_times"], float)
        samples[block] = wanted.size
        if block in POSITIONS:
            theirs = np.asarray(expected[block]["positions"], float)
            times = np.asarray(ours[block]["ephemeris_times"], float)
            mine = np.asarray(ours[block]["positions"], float)[_pick(times, wanted)]
            per_block[block] = float(np.max(np.linalg.norm(mine - theirs, axis=1))) * 1000.0
            continue
        t_theirs, q_theirs = _rotations(expected, block)
        t_ours, q_ours = _rotations(ours, block)
        angle = float(np.max(_angles(q_ours[_pick(t_ours, t_theirs)], q_theirs)))
        per_block[block] = angle * 1e6
        if block == "instrument_pointing":
            focal = sensor_from_isd(ours).focal
            pointing_px = angle / (min(focal.pixel_pitch) / abs(focal.focal_length))
    return EphemerisDifference(per_block, pointing_px, samples)
