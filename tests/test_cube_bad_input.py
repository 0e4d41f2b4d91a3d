"""Broken cubes raise our own exceptions with one-line messages naming the file."""

from __future__ import annotations

import re
import tempfile
from pathlib import Path

import numpy as np
import pytest
from conftest import data_root, need
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from csm2map_core.cube.reader import open_cube
from csm2map_core.cube.writer import TableSpec, write_cube
from csm2map_core.errors import (
    Csm2MapError,
    CubeError,
    LabelError,
    PixelDataMissingError,
    TableError,
    TruncatedCubeError,
)

CTX = "ctx/B10_013341_1010_XN_79S172W.cub"


def _one_line_naming(exc: BaseException, path: Path) -> None:
    msg = str(exc)
    assert "\n" not in msg and path.name in msg, msg


def _small_cube(tmp_path: Path, **kw) -> Path:
    return write_cube(tmp_path / "ok.cub", np.arange(12.0).reshape(3, 4), tile=(2, 2), **kw)


def test_not_pvl(tmp_path: Path) -> None:
    p = tmp_path / "noise.cub"
    p.write_bytes(bytes(range(256)) * 10)
    with pytest.raises(LabelError) as e:
        open_cube(p)
    _one_line_naming(e.value, p)
    p.write_text("Object = IsisCube\n  Samples = (1, 2\nEnd_Object\nEnd\n")
    with pytest.raises(LabelError, match="not valid PVL") as e:
        open_cube(p)
    _one_line_naming(e.value, p)
    p.write_text("Object = IsisCube\n  Samples = = 3\nEnd_Object\nEnd\n")
    with pytest.raises(LabelError, match="line 2 .* stray '='") as e:
        open_cube(p)
    _one_line_naming(e.value, p)
    p.write_text("just some text\nwith no end")
    with pytest.raises(LabelError, match="no top-level End") as e:
        open_cube(p)
    p.write_bytes(b"")
    with pytest.raises(LabelError):
        open_cube(p)


def test_label_without_core_or_with_bad_values(tmp_path: Path) -> None:
    p = tmp_path / "x.cub"
    p.write_text("Object = IsisCube\n  Group = Instrument\n    A = 1\n  End_Group\n"
                 "End_Object\nEnd\n")
    with pytest.raises(LabelError, match="no 'Object = Core'") as e:
        open_cube(p)
    _one_line_naming(e.value, p)
    good = _small_cube(tmp_path).read_bytes()
    for old, new, match in [(b"Type       = Real", b"Type       = Cplx", "Type = 'Cplx'"),
                            (b"Samples = 4", b"Samples = x", "Samples = 'x'"),
                            (b"Samples = 4", b"Samples = 0", "Samples = 0 is below 1"),
                            (b"TileSamples = 2", b"TileSamples = 2.5", "not an integer")]:
        assert old in good
        p.write_bytes(good.replace(old, new, 1))
        with pytest.raises(LabelError, match=re.escape(match)) as e:
            open_cube(p)
        _one_line_naming(e.value, p)


def test_truncated_cube(tmp_path: Path) -> None:
    good = _small_cube(tmp_path).read_bytes()
    p = tmp_path / "cut.cub"
    p.write_bytes(good[: 65536 + 20])  # 4 tiles of 16 bytes need 64
    with pytest.raises(TruncatedCubeError, match="has 65556 bytes but the label needs "
                       "65600") as e:
        open_cube(p)
    _one_line_naming(e.value, p)
    p.write_bytes(good[:3000])  # cut inside the label padding: a label-only file
    cube = open_cube(p)
    assert cube.pixel_state == "absent"
    with pytest.raises(PixelDataMissingError, match="label only, no pixel data") as e:
        cube.read()
    _one_line_naming(e.value, p)


def test_table_past_end_of_file(tmp_path: Path) -> None:
    src = _small_cube(tmp_path, tables=[TableSpec("T", {"a": np.arange(10.0)})])
    p = tmp_path / "cut.cub"
    p.write_bytes(src.read_bytes()[:-8])
    cube = open_cube(p)  # pixels are complete
    with pytest.raises(TruncatedCubeError, match="table T|Table T") as e:
        cube.table("T")
    _one_line_naming(e.value, p)


def test_table_bytes_disagree_with_records(tmp_path: Path) -> None:
    src = _small_cube(tmp_path, tables=[TableSpec("Pos", {"a": np.arange(4.0),
                                                          "b": np.arange(4.0)})])
    data = src.read_bytes()
    assert b"Bytes     = 64" in data
    p = tmp_path / "bad.cub"
    p.write_bytes(data.replace(b"Bytes     = 64", b"Bytes     = 65", 1))
    with pytest.raises(TableError) as e:
        open_cube(p).table("Pos")
    assert "Bytes = 65" in str(e.value) and "4 x 16 = 64" in str(e.value)
    _one_line_naming(e.value, p)
    p.write_bytes(data.replace(b"Type = Double", b"Type = Quad", 1))
    with pytest.raises(TableError, match="Type = 'Quad'"):
        open_cube(p).table("Pos")


def test_missing_table(tmp_path: Path) -> None:
    p = _small_cube(tmp_path, tables=[TableSpec("A", {"x": np.zeros(1)}),
                                      TableSpec("B", {"x": np.zeros(1)})])
    with pytest.raises(TableError, match=r"no table 'InstrumentPointing'; tables present: "
                       r"A, B") as e:
        open_cube(p).table("InstrumentPointing")
    _one_line_naming(e.value, p)
    bare = write_cube(tmp_path / "bare.cub", np.zeros((1, 1)))
    with pytest.raises(TableError, match="tables present: none"):
        open_cube(bare).table("SunPosition")


def test_detached_label_missing_data(tmp_path: Path) -> None:
    lbl = tmp_path / "d.lbl"
    lbl.write_text("Object = IsisCube\n  Object = Core\n    StartByte = 1\n"
                   "    ^Core = d.raw\n    Format = BandSequential\n"
                   "    Group = Dimensions\n      Samples = 3\n      Lines = 2\n"
                   "      Bands = 1\n    End_Group\n    Group = Pixels\n"
                   "      Type = UnsignedByte\n      ByteOrder = Lsb\n      Base = 0.0\n"
                   "      Multiplier = 1.0\n    End_Group\n  End_Object\nEnd_Object\nEnd\n")
    cube = open_cube(lbl)  # the label alone is fine for cube-info and isd
    assert cube.pixel_state == "absent"
    with pytest.raises(PixelDataMissingError, match="d.raw: pixel file named by \\^Core in "
                       ".*d.lbl not found") as e:
        cube.read()
    assert "\n" not in str(e.value)
    (tmp_path / "d.raw").write_bytes(bytes([0, 1, 2, 3, 254, 255]))
    cube = open_cube(lbl)
    assert cube.read()[1].tolist() == [[1, 0, 0], [0, 0, 5]]
    (tmp_path / "d.raw").write_bytes(bytes(5))
    with pytest.raises(TruncatedCubeError):
        open_cube(lbl)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(CubeError, match="nope.cub: no such cube file"):
        open_cube(tmp_path / "nope.cub")


# -- random corruption of a real cube ----------------------------------------------

_CTX_BYTES: bytes | None = None


def _ctx_bytes() -> bytes:
    global _CTX_BYTES
    if _CTX_BYTES is None:
        _CTX_BYTES = need(data_root() / CTX).read_bytes()
    return _CTX_BYTES


def _exercise(path: Path) -> None:
    """Everything a caller may do with a cube; only Csm2MapError may escape."""
    try:
        cube = open_cube(path)
    except Csm2MapError:
        return
    for step in (lambda: [cube.read(b) for b in range(1, cube.shape[0] + 1)],
                 lambda: [cube.table(n) for n in cube.table_names()],
                 cube.naif_keywords, cube.footprint, cube.history, cube.alpha_cube,
                 lambda: [cube.group(g) for g in ("Instrument", "Kernels", "Mapping")]):
        try:
            step()
        except Csm2MapError:
            pass


_LABEL_END = 7979  # bytes of the CTX label text; tables follow at 66004..66483
_TABLES = (66003, 66483)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(region=st.sampled_from(["label", "tables", "truncate"]),
       edits=st.lists(st.tuples(st.floats(0, 1, exclude_max=True), st.integers(0, 255)),
                      min_size=1, max_size=6),
       cut=st.floats(0, 1))
def test_random_corruption_raises_only_our_errors(region: str, edits: list, cut: float
                                                  ) -> None:
    data = bytearray(_ctx_bytes())
    if region == "truncate":
        data = data[: int(cut * len(data))]
    else:
        lo, hi = (0, _LABEL_END) if region == "label" else _TABLES
        for frac, value in edits:
            data[lo + int(frac * (hi - lo))] = value
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "c.cub"
        p.write_bytes(bytes(data))
        _exercise(p)


@settings(max_examples=15, deadline=None)
@given(key=st.sampled_from(["Samples", "Lines", "Bands", "StartByte", "Records", "Bytes",
                            "Size", "TileSamples", "Type", "ByteOrder", "Format",
                            "Multiplier"]),
       value=st.sampled_from(["0", "-1", "1e400", "99999999999999999999", "Null", "\"\"",
                              "(1, 2)", "3.5", "Msb", "Real", "Text", "16#FF#", "Tile",
                              "BandSequential", "7 <bytes>"]))
def test_bad_keyword_values_raise_only_our_errors(key: str, value: str) -> None:
    text = _ctx_bytes()
    pattern = re.compile(rb"(?m)^(\s*" + key.encode() + rb"\s*=\s*)(\S+)$")
    label = pattern.sub(lambda m: m.group(1) + value.encode(), text[:_LABEL_END], count=1)
    # the label area is NUL-padded to 65536 bytes: offsets of what follows stay put
    data = label.ljust(_LABEL_END) + text[len(label.ljust(_LABEL_END)):]
    assert len(data) == len(text)
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "c.cub"
        p.write_bytes(data)
        _exercise(p)
