"""Labels as ISIS writes them, and label-only files (issue: every cube in instruments/)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import data_root, need

from csm2map_core.cli import main
from csm2map_core.cube.label import parse_label, plain
from csm2map_core.cube.reader import open_cube
from csm2map_core.cube.writer import write_cube
from csm2map_core.errors import LabelError, PixelDataMissingError

INSTRUMENTS = data_root() / "instruments"


def _isis_labels() -> list[Path]:
    """Every ISIS label of the instrument set (PDS3 labels are not ISIS cubes)."""
    if not INSTRUMENTS.is_dir():
        return []
    found = sorted(INSTRUMENTS.glob("cubes/*.cub")) + sorted(INSTRUMENTS.glob("cubes/*.lbl"))
    found += [p for p in sorted(INSTRUMENTS.glob("*/*.lbl")) if "_pds3" not in p.name]
    return found


def test_unquoted_values_isis_writes():
    # ISIS writes NaifKeywords values like LT+S unquoted; ODL reserves '+'.
    label = parse_label("Object = NaifKeywords\n  INS-236820_LIGHTTIME_CORRECTION = LT+S\n"
                        "  SatelliteMovingDirection = +1\n  Other = -1\nEnd_Object\nEnd\n")
    naif = plain(label["NaifKeywords"])
    assert naif == {"INS-236820_LIGHTTIME_CORRECTION": "LT+S",
                    "SatelliteMovingDirection": 1, "Other": -1}


def test_c_comment_lines_are_comments():
    text = ("Group = Instrument\n  /* one line */\n  A = 1\n  /* two\n     lines */\n"
            "  B = \"$mission/kernels/*.bc\"\nEnd_Group\nEnd\n")
    group = plain(parse_label(text)["Instrument"])
    assert group == {"A": 1, "B": "$mission/kernels/*.bc"}  # quoted '/*' untouched
    # Line numbers in messages still count the comment lines.
    with pytest.raises(LabelError, match="line 4"):
        parse_label("/* a\n b */\nA = 1\nB = = 2\nEnd\n")


@pytest.mark.parametrize("path", _isis_labels(), ids=lambda p: p.name)
def test_every_isis_label_of_the_instrument_set_opens(path: Path, capsys):
    assert main(["cube-info", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["pixels"] in ("present", "absent")
    cube = open_cube(path)
    if info["pixels"] == "absent":
        with pytest.raises(PixelDataMissingError, match="cube-info and isd"):
            cube.read()
    else:
        values, special = cube.read(lines=(0, 1))
        assert values.shape == (1, cube.shape[2])


def test_label_only_file_is_a_label(tmp_path: Path):
    # A cube cut right after its label (what ale's test data holds) opens; only pixel
    # reads say the pixels are missing, and a job fails before any ISD work.
    full = write_cube(tmp_path / "full.cub", np.arange(12, dtype=np.float32).reshape(3, 4))
    cube = open_cube(full)
    only = tmp_path / "only.cub"
    only.write_bytes(full.read_bytes()[: cube.data_offset])
    cut = open_cube(only)
    assert (cut.pixel_state, cube.pixel_state) == ("absent", "present")
    assert cut.shape == cube.shape and cut.label == cube.label
    with pytest.raises(PixelDataMissingError, match="label only, no pixel data"):
        cut.read_raw()
    out = tmp_path / "out.tif"
    assert main(["csm2map", str(only), str(out), "--quiet"]) == 1
    assert not out.exists()


def test_cassini_detached_label_without_pixels(capsys):
    lbl = need(INSTRUMENTS / "cubes" / "N1702360370_1_isis3.lbl")
    assert main(["cube-info", str(lbl), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["pixels"] == "absent" and info["dimensions"].startswith("1024 samples")
