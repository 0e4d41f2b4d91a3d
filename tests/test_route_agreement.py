"""Where both routes exist for one image, they agree: the cube's SPICE tables against the
NAIF kernels of the same image (ale's test kernels), 15 x 15 grid, <= 0.05 px.

The kernel ISD is built from the very same cube (its label, its AlphaCube) with the
case's kernels given, so the only difference is where the ephemerides come from.
"""

from __future__ import annotations

import pytest
from conftest import data_root, need
from instrument_cases import grid_difference, instruments_root, load_case

from csm2map_core.cube import open_cube
from csm2map_core.isd import isd_from_cube, isd_route

TOLERANCE_PX = 0.05

#: (cube relative to the data folder, kernel case).
PAIRS = [
    ("ctx/B10_013341_1010_XN_79S172W.cub", "B10_013341_1010_XN_79S172W"),
    ("instruments/cubes/f004a47.cub", "f004a47"),
    ("instruments/cubes/f004b65.cub", "f004b65"),
    ("instruments/cubes/f704b28.cub", "f704b28"),
    ("instruments/cubes/f735a00.cub", "f735a00"),
    ("instruments/cubes/EN1072174528M.cub", "EN1072174528M"),
    ("instruments/cubes/EN1072174528M_spiceinit.lbl", "EN1072174528M"),
]


@pytest.mark.parametrize("cube, case", PAIRS)
def test_tables_and_kernels_agree(cube, case):
    path = need(data_root() / cube)
    need(instruments_root() / case)
    kernels = load_case(case).kernels
    assert isd_route(open_cube(path)) == "tables"
    assert isd_route(open_cube(path), kernels) == "kernels (--kernel)"
    tables = isd_from_cube(path)
    from_kernels = isd_from_cube(path, kernels=kernels)
    assert from_kernels["center_ephemeris_time"] == pytest.approx(
        tables["center_ephemeris_time"], abs=1e-6)
    assert _keys(from_kernels) == _keys(tables)  # the same ISD keys whichever route
    difference = grid_difference(tables, from_kernels)
    assert difference.on_body >= 20
    assert difference.worst() <= TOLERANCE_PX, difference


def test_csm2map_with_kernels_matches_the_table_route(tmp_path, capsys):
    """``isistools csm2map ... --kernel`` takes the kernel route: the same output grid as
    the table route of the same cube (the 512 x 512 MDIS cube with pixels and tables)."""
    from csm2map_core.cli import main

    cube = need(data_root() / "instruments/cubes/EN1072174528M_spiceinit.lbl")
    need(instruments_root() / "EN1072174528M")
    kernels = load_case("EN1072174528M").kernels
    args = ["csm2map", f"from={cube}", f"to={tmp_path / 'x.tif'}", "--shape-model",
            "ellipsoid", "--dry-run"]
    assert main(args) == 0
    tables = _grid_numbers(capsys.readouterr().out)
    assert main(args + [f"--kernel={k}" for k in kernels]) == 0
    from_kernels = _grid_numbers(capsys.readouterr().out)
    assert from_kernels[0] == tables[0]  # output size
    assert from_kernels[1] == pytest.approx(tables[1], rel=1e-7, abs=1e-6)


def _keys(isd: dict) -> set[str]:
    """Dotted keys of an ISD, naif_keywords' contents left out (they name what was read)."""
    out = set()
    for key, value in isd.items():
        out.add(key)
        if isinstance(value, dict) and key != "naif_keywords":
            out |= {f"{key}.{sub}" for sub in value}
    return out


def _grid_numbers(text: str) -> tuple[str, dict[str, float]]:
    lines = text.strip().splitlines()
    numbers = {}
    for line in lines[1:]:
        key, _, value = line.partition("=")
        try:
            numbers[key.strip()] = float(value.split("<")[0])
        except ValueError:
            continue
    return lines[0], numbers
