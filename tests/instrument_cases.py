"""The instrument test set (``$CSM2MAP_TEST_DATA/instruments``) and the acceptance metric.

Each kernel case folder holds an ISIS label, ``kernels.txt`` (furnish order, paths
relative to the folder), ``case.json`` (how ale's test calls ale) and, unless held back,
ale's ``expected_isd.json``. The metric (issue 10): a 15 x 15 grid of image points, edges
included, through the model of the expected ISD to the ground at height 0, back through
the model of ours; the largest distance in pixels (push frame: grid lines in the middle
of their framelets, see :func:`grid_points`; points the expected model cannot bring back
itself are left out and counted).
"""

from __future__ import annotations

import copy
import json
import math
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any
from unittest import mock

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from conftest import data_root

GRID = 15
#: Fewer expected-model grid points than this on the body: compare look directions too.
FEW_POINTS = 20


def instruments_root() -> Path:
    return data_root() / "instruments"


@dataclass(frozen=True)
class Case:
    """One kernel case folder."""

    name: str
    folder: Path
    meta: dict[str, Any] = field(hash=False, compare=False)

    @property
    def label(self) -> Path:
        """The ISIS label of the image (ale's PDS3-only cases have one beside the PDS3 one)."""
        label = self.folder / self.meta["label"]
        if self.meta.get("label_kind") == "pds3":
            isis = sorted(self.folder.glob(f"{self.name}*_isis*.lbl"))
            if isis:
                return isis[0]
        return label

    @property
    def kernels(self) -> list[Path]:
        text = (self.folder / self.meta.get("kernels_txt", "kernels.txt")).read_text()
        return [self.folder / line.strip() for line in text.splitlines() if line.strip()]

    @property
    def held_back(self) -> bool:
        return not self.meta.get("expected")

    def expected(self) -> dict[str, Any]:
        """ale's expected ISD with the test's ``expected_overrides`` applied."""
        isd = json.loads((self.folder / self.meta["expected"]).read_text())
        isd.update(copy.deepcopy(self.meta.get("expected_overrides") or {}))
        return isd


def case_names() -> list[str]:
    """Every kernel case folder (sorted); empty when the data is absent."""
    root = instruments_root()
    if not root.is_dir():
        return []
    return sorted(p.parent.name for p in root.glob("*/case.json"))


@cache
def load_case(name: str) -> Case:
    folder = instruments_root() / name
    return Case(name, folder, json.loads((folder / "case.json").read_text()))


def grid_points(isd: dict[str, Any], n: int = GRID) -> tuple[np.ndarray, np.ndarray]:
    """CSM (line, sample) of an n x n grid over the whole image, edges included.

    Push frame: each grid line moves to the middle line of its framelet (framelets start
    ``framelet_line_offset`` lines above the image; one whose middle lies outside the image
    gives the image line nearest it), in an even or odd cube (``framelet_parity``) of a
    framelet with data, the one before where there is one. Framelets overlap on the
    ground, so a point near a framelet's edge is also seen by the neighbour framelet and
    can come back there, correctly (usgscsm's ground_to_image picks the framelet whose
    middle is nearer); from a framelet's middle it can only come back to itself, and the
    distance measures the models, not the overlap.
    """
    lines, samples = isd["image_lines"], isd["image_samples"]
    grid_lines = np.linspace(0.0, lines, n)
    if isd.get("name_model") == "USGS_ASTRO_PUSH_FRAME_SENSOR_MODEL":
        h = (int(isd["framelet_height"]) - int(isd.get("num_lines_overlap", 0))) // int(
            isd["detector_line_summing"])
        offset = int(isd.get("framelet_line_offset", 0))
        framelets = -(-(offset + lines) // h) if "framelet_line_offset" in isd else lines // h
        k = np.minimum((grid_lines + offset) // h, framelets - 1)
        if "framelet_parity" in isd:  # an even or odd cube: its framelets with data
            empty = k % 2 != isd["framelet_parity"]
            k = np.where(empty & (k >= 1), k - 1, np.where(empty, np.minimum(k + 1, framelets - 1),
                                                           k))
        grid_lines = np.clip((k + 0.5) * h - offset, 0.0, lines)
    ll, ss = np.meshgrid(grid_lines, np.linspace(0.0, samples, n), indexing="ij")
    return ll.ravel(), ss.ravel()


@dataclass
class Difference:
    """Outcome of the grid metric."""

    on_body: int
    max_px: float  # NaN when no grid point reaches the body
    failed_back: int  # points of the expected model that ours cannot map back
    look_px: float  # largest look-direction difference in pixels (IFOV units)
    unreachable: int = 0  # on-body points the expected model cannot map back itself

    def worst(self) -> float:
        """The figure to hold against the tolerance."""
        if self.failed_back:
            return math.inf
        if self.on_body >= FEW_POINTS:
            return self.max_px
        return max(self.look_px, 0.0 if math.isnan(self.max_px) else self.max_px)


def _ifov(model: Any) -> float:
    pitch_line, pitch_sample = model.focal.pixel_pitch
    return min(pitch_line, pitch_sample) / abs(model.focal.focal_length)


def grid_difference(expected: dict[str, Any], ours: dict[str, Any]) -> Difference:
    """The acceptance metric between two ISDs of one image (module docstring)."""
    from csm2map_core.camera import sensor_from_isd

    model_e, model_o = sensor_from_isd(expected), sensor_from_isd(ours)
    line, sample = grid_points(expected)
    ground = model_e.image_to_ground(line, sample, 0.0)
    hit = ~np.isnan(ground).any(axis=1)
    max_px = math.nan
    failed = 0
    unreachable = 0
    if hit.any():
        # where the expected model's own ground -> image fails (ISIS's LO medium map ends
        # at |x| = 41.85 mm, inside the image), neither model images the point: left out
        reach = np.isfinite(model_e.ground_to_image(ground[hit])).all(axis=1)
        unreachable = int((~reach).sum())
        back = model_o.ground_to_image(ground[hit][reach])
        dist = np.hypot(back[:, 0] - line[hit][reach], back[:, 1] - sample[hit][reach])
        failed = int(np.isnan(dist).sum())
        max_px = float(np.nanmax(dist)) if failed < dist.size else math.nan
    look_e = model_e.look_vector(line, sample)
    look_o = model_o.look_vector(line, sample)
    chord = np.linalg.norm(look_e - look_o, axis=1)  # unit vectors: exact for small angles
    look_px = float(np.max(2.0 * np.arcsin(np.minimum(chord / 2.0, 1.0))) / _ifov(model_o))
    return Difference(int(hit.sum()), max_px, failed, look_px, unreachable)


def self_consistency(isd: dict[str, Any]) -> float:
    """Largest round trip image -> ground (h = 0) -> image of one ISD's model, pixels
    (inf when no grid point reaches the body or one does not come back)."""
    from csm2map_core.camera import sensor_from_isd

    model = sensor_from_isd(isd)
    line, sample = grid_points(isd)
    ground = model.image_to_ground(line, sample, 0.0)
    hit = ~np.isnan(ground).any(axis=1)
    if not hit.any():
        return math.inf
    back = model.ground_to_image(ground[hit])
    dist = np.hypot(back[:, 0] - line[hit], back[:, 1] - sample[hit])
    return math.inf if np.isnan(dist).any() else float(dist.max())


#: ale's tests patch its table reader for label-only files; the patch holds the table.
_PATCHED_TABLES = {"ale.drivers.mex_drivers.parse_table": "LineScanTimes"}


@contextmanager
def case_tables(case: Any) -> Iterator[None]:
    """Serve the tables a case's ale test patches in (case.json ``ale_props.patched``:
    data, e.g. HRSC's LineScanTimes, which its label-only file points past its end)."""
    from csm2map_core.cube.reader import Cube
    from csm2map_core.cube.tables import Table

    patched = (case.meta.get("ale_props") or {}).get("patched") or {}
    tables = {}
    for target, table_name in _PATCHED_TABLES.items():
        if target in patched:
            columns = patched[target]["return_value"]
            fields = {k: np.asarray(v) for k, v in columns.items()}
            tables[table_name] = Table(table_name, {}, len(next(iter(fields.values()))),
                                       fields)
    if not tables:
        yield
        return
    original = Cube.table

    def table(self: Any, table_name: str) -> Any:
        return tables[table_name] if table_name in tables else original(self, table_name)

    with mock.patch.object(Cube, "table", table):
        yield
