"""Mapping groups: reading map files and cube labels, normalising, printing like ISIS."""

from __future__ import annotations

import re

import pytest
from conftest import need

from csm2map_core.errors import MapFileError
from csm2map_core.projection.mapfile import (
    default_map_file,
    format_mapping,
    format_number,
    load_mapping,
    load_mapping_text,
    update_mapping,
)


def _label_mapping_lines(path) -> dict[str, str]:
    """The Mapping keyword values of a label exactly as ISIS printed them (no units)."""
    text = path.read_bytes()[:200000].decode("latin-1")
    start = text.index("Group = Mapping")
    block = text[start:text.index("End_Group", start)]
    out = {}
    for line in block.splitlines()[1:]:
        m = re.match(r"\s*(\w+)\s*=\s*(\S+)", line)
        if m:
            out[m.group(1)] = m.group(2)
    return out


def test_default_template_has_isis_keywords(data_dir):
    ours = load_mapping(default_map_file())
    assert ours == load_mapping(need(data_dir / "maps/sinusoidal.map"))
    assert ours == {"ProjectionName": "Sinusoidal"}
    assert default_map_file().read_bytes() != (data_dir / "maps/sinusoidal.map").read_bytes()
    equi = load_mapping(default_map_file().with_name("equirectangular.map"))
    assert equi == load_mapping(need(data_dir / "maps/equirectangular.map"))


def test_cube_label_mapping(data_dir):
    m = load_mapping(need(data_dir / "galileo/5165r.map.cub"))
    assert m["ProjectionName"] == "Sinusoidal"
    assert m["TargetName"] == "EUROPA"
    assert m["EquatorialRadius"] == 1564130.0 and m["PolarRadius"] == 1560930.0
    assert m["LongitudeDomain"] == 360 and isinstance(m["LongitudeDomain"], int)
    assert m["PixelResolution"] == 230.75374211003
    assert m["UpperLeftCornerX"] == -144682.59630299


@pytest.mark.parametrize("name", ["maps/EN0108828436M.map", "maps/sinu.map",
                                  "maps/bench_ctx_equi.map",
                                  "isis_tests/defaultImage/extendProj.map",
                                  "maps/polarstereographic.map", "maps/orthographic.map",
                                  "maps/simplecylindrical.map",
                                  "isis_tests/defaultImage/projDefaultCube.pvl",
                                  "formats/isis3_unit_test.cub", "formats/dawnEqui1.cub"])
def test_real_map_files_parse(data_dir, name):
    m = load_mapping(need(data_dir / name))
    assert m["ProjectionName"] in {"Sinusoidal", "Equirectangular", "PolarStereographic",
                                   "Orthographic", "SimpleCylindrical"}
    for key in ("EquatorialRadius", "PolarRadius", "CenterLongitude", "PixelResolution"):
        if key in m:
            assert isinstance(m[key], float)


def test_bare_keywords_units_and_case():
    m = load_mapping_text("projectionname = sinusoidal\nCenterLongitude = 10\n"
                          "EquatorialRadius = 3396.19 <km>\nPolarRadius = 3376200 <meters>\n"
                          "latitudetype = PLANETOGRAPHIC\nLongitudeDirection = positivewest\n"
                          "LongitudeDomain = 180\nEnd\n")
    assert m == {"ProjectionName": "Sinusoidal", "CenterLongitude": 10.0,
                 "EquatorialRadius": pytest.approx(3396190.0, rel=1e-15),
                 "PolarRadius": 3376200.0, "LatitudeType": "Planetographic",
                 "LongitudeDirection": "PositiveWest", "LongitudeDomain": 180}


def test_update_mapping_normalises_and_deletes():
    m = update_mapping({"ProjectionName": "Sinusoidal", "CenterLongitude": 5.0},
                       centerlongitude=7, equatorialradius=None, TargetName="Mars")
    assert m == {"ProjectionName": "Sinusoidal", "CenterLongitude": 7.0, "TargetName": "Mars"}


@pytest.mark.parametrize("text, key", [
    ("Group = Mapping\n LatitudeType = Sideways\nEnd_Group\n", "LatitudeType"),
    ("Group = Mapping\n LongitudeDomain = 270\nEnd_Group\n", "LongitudeDomain"),
    ("Group = Mapping\n CenterLongitude = east\nEnd_Group\n", "CenterLongitude"),
    ("Group = Mapping\n EquatorialRadius = 3 <furlongs>\nEnd_Group\n", "EquatorialRadius"),
    ("Group = Other\n A = 1\nEnd_Group\n", "Mapping"),
    ("Group = Mapping\n = = =\n", "not a PVL"),
])
def test_invalid_map_text(text, key):
    with pytest.raises(MapFileError, match=key) as info:
        load_mapping_text(text, "bad.map")
    assert "bad.map" in str(info.value) and "\n" not in str(info.value)


def test_invalid_files(tmp_path, data_dir):
    with pytest.raises(MapFileError, match="not found"):
        load_mapping(tmp_path / "missing.map")
    binary = tmp_path / "junk.map"
    binary.write_bytes(b"\x00\x01\x02garbage")
    with pytest.raises(MapFileError, match="junk.map"):
        load_mapping(binary)
    # A level-1 cube has no Mapping group.
    with pytest.raises(MapFileError, match="no Mapping group"):
        load_mapping(need(data_dir / "galileo/5165r.cub"))


@pytest.mark.parametrize("name", ["galileo/5165r.map.cub", "formats/dawnEqui1.cub",
                                  "formats/E0201461.tiny.cub", "formats/isis3_unit_test.cub"])
def test_format_mapping_reprints_isis_labels(data_dir, name):
    path = need(data_dir / name)
    printed = _label_mapping_lines(path)
    text = format_mapping(load_mapping(path))
    ours = {}
    for line in text.splitlines()[1:-1]:
        key, value = (s.strip() for s in line.split("=", 1))
        ours[key] = value.split(" <")[0]
    assert ours == printed
    assert list(ours) == list(printed)  # ISIS's keyword order


def test_format_numbers_like_isis(data_dir):
    path = need(data_dir / "galileo/5165r.map.cub")
    text = format_mapping(load_mapping(path))
    assert "EquatorialRadius   = 1564130.0 <meters>" in text
    assert "PixelResolution    = 230.75374211003 <meters/pixel>" in text
    assert text.startswith("Group = Mapping\n") and text.endswith("End_Group\n")
    assert load_mapping_text(text) == load_mapping(path)


@pytest.mark.parametrize("value, text", [
    (1564130.0, "1564130.0"), (360, "360"), (-144682.59630299, "-144682.59630299"),
    (118.3045535019, "118.3045535019"), (0.0, "0.0"), (2.0 / 3.0, "0.66666666666667"),
    (123456789012345.6, "1.2345678901235e+14"), ("Planetocentric", "Planetocentric"),
])
def test_format_number(value, text):
    assert format_number(value) == text
