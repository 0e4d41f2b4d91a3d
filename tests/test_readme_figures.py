"""The README's Galileo figures are what their stated settings give today.

The rows of the README's "Measured" table (and the ``--warp-tile 128`` sentence) are
read, the calls they name are run (``benchmarks/readme_figures.py``: the History's call
of 5165r.map.cub, one change per row, ``csm2map-compare`` at 1 DN) and every number must
match to the precision the README prints it.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README = (REPO / "README.md").read_text()

pytestmark = pytest.mark.slow


def _row(marker: str) -> str:
    rows = [line for line in README.splitlines() if line.startswith("|") and marker in line]
    assert len(rows) == 1, f"README: one Measured row with {marker!r}, found {len(rows)}"
    return re.split(r"(?<!\\)\|", rows[0])[-2]  # the result column (\| is text)


def _num(text: str, pattern: str) -> tuple[float, int]:
    """The number a pattern captures and its printed decimals."""
    m = re.search(pattern, text)
    assert m, f"README row lacks {pattern!r}: {text}"
    value = m.group(1)
    return float(value), len(value.split(".")[1]) if "." in value else 0


def _check(text: str, pattern: str, actual: float) -> None:
    printed, decimals = _num(text, pattern)
    assert round(actual, decimals) == pytest.approx(printed, abs=0.51 * 10 ** -decimals), \
        (pattern, printed, actual)


@pytest.fixture(scope="module")
def figures(data_dir, tmp_path_factory):
    from conftest import need

    need(data_dir / "galileo" / "5165r.map.cub")
    sys.path.insert(0, str(REPO / "benchmarks"))
    from readme_figures import galileo_figures

    return galileo_figures(data_dir, tmp_path_factory.mktemp("readme"))


#: Measured row -> (case of readme_figures, [(pattern, figure key)]).
ROWS = {
    "Galileo 5165r vs ISIS cam2map: the History's call": ("default", [
        (r"mean ([+-]?[\d.]+) DN", "mean_dn"), (r"rms ([\d.]+) DN", "rms_dn"),
        (r"max \\\|d\\\| ([\d.]+) DN", "max_abs_dn"),
        (r"([\d.]+) % within 0\.5 DN", "within_0.5_pct"),
        (r"([\d.]+) % within 1 DN", "within_1_pct"),
        (r"([\d.]+) % within 5 DN", "within_5_pct"),
        (r"(\d+) ISIS-saturated", "isis_saturated")]),
    "the same call with `--format isis`": ("format_isis", [
        (r"mean ([+-]?[\d.]+) DN", "mean_dn"), (r"rms ([\d.]+) DN", "rms_dn"),
        (r"([\d.]+) % identical", "identical_pct"),
        (r"([\d.]+) % within 1 DN", "within_1_pct"),
        (r"([\d.]+) % within 5 DN", "within_5_pct")]),
    "the same call with `--warp isis --warp-tile 128`": ("warp_isis", [
        (r"([\d.]+) % identical", "identical_pct"),
        (r"([\d.]+) % within 1 DN", "within_1_pct")]),
}


@pytest.mark.parametrize("marker", list(ROWS))
def test_measured_row(figures, marker):
    case, checks = ROWS[marker]
    text, f = _row(marker), figures[case]
    _check(text, r"(\d+) ISIS-only", f["isis_only"])
    _check(text, r"\+ (\d+) csm2map-only", f["csm_only"])
    for pattern, key in checks:
        _check(text, pattern, f[key])


def test_warp_tile_sentence(figures):
    f = figures["warp_isis"]
    sentence = README[README.index("`--warp-tile 128` gives ISIS 3.1's"):][:400]
    _check(sentence, r"([\d.]+) % of pixels identical", f["identical_pct"])
    assert "all\nwithin 1 DN" in sentence or "all within 1 DN" in sentence
    assert f["within_1_pct"] == 100.0 and f["isis_only"] == f["csm_only"] == 0


def test_grid_row(figures):
    text, f = _row("Galileo grid of the same call"), figures["default"]
    assert f["grid"] in text
    limit, _ = _num(text, r"within ([\d.e-]+) relative")
    assert f["mapping_max_rel_diff"] <= limit
