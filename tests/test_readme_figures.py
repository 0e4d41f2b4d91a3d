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


def _coverage(text: str, f: dict) -> None:
    _check(text, r"(\d+) ISIS-only", f["isis_only"])
    _check(text, r"\+ (\d+) csm2map-only", f["csm_only"])


def test_default_call_row(figures):
    text, f = _row("Galileo 5165r vs ISIS cam2map: the History's call"), figures["default"]
    _coverage(text, f)
    _check(text, r"mean ([+-]?[\d.]+) DN", f["mean_dn"])
    _check(text, r"rms ([\d.]+) DN", f["rms_dn"])
    _check(text, r"max \\\|d\\\| ([\d.]+) DN", f["max_abs_dn"])
    _check(text, r"([\d.]+) % within 0\.5 DN", f["within_0.5_pct"])
    _check(text, r"([\d.]+) % within 1 DN", f["within_1_pct"])
    _check(text, r"([\d.]+) % within 5 DN", f["within_5_pct"])
    _check(text, r"(\d+) ISIS-saturated", f["isis_saturated"])


def test_format_isis_row(figures):
    text, f = _row("the same call with `--format isis`"), figures["format_isis"]
    _coverage(text, f)
    _check(text, r"mean ([+-]?[\d.]+) DN", f["mean_dn"])
    _check(text, r"rms ([\d.]+) DN", f["rms_dn"])
    _check(text, r"([\d.]+) % identical", f["identical_pct"])
    _check(text, r"([\d.]+) % within 1 DN", f["within_1_pct"])
    _check(text, r"([\d.]+) % within 5 DN", f["within_5_pct"])


def test_warp_isis_row_and_sentence(figures):
    text, f = _row("the same call with `--warp isis --warp-tile 128`"), figures["warp_isis"]
    _coverage(text, f)
    _check(text, r"([\d.]+) % identical", f["identical_pct"])
    _check(text, r"([\d.]+) % within 1 DN", f["within_1_pct"])
    sentence = README[README.index("`--warp-tile 128` gives ISIS 3.1's"):][:400]
    _check(sentence, r"([\d.]+) % of pixels identical", f["identical_pct"])
    assert "all\nwithin 1 DN" in sentence or "all within 1 DN" in sentence
    assert f["within_1_pct"] == 100.0 and f["isis_only"] == f["csm_only"] == 0


def test_grid_row(figures):
    text, f = _row("Galileo grid of the same call"), figures["default"]
    assert f["grid"] in text
    limit, _ = _num(text, r"within ([\d.e-]+) relative")
    assert f["mapping_max_rel_diff"] <= limit
