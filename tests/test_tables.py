"""ISIS tables and blobs: values checked against bytes decoded by hand with struct."""

from __future__ import annotations

import re
import struct
from pathlib import Path

import numpy as np
import pytest
import shapely
from conftest import need
from shapely.geometry import MultiPolygon

from csm2map_core.cube.reader import open_cube
from csm2map_core.errors import TableError


def _raw(path: Path, start_byte: int, nbytes: int) -> bytes:
    with open(path, "rb") as f:
        f.seek(start_byte - 1)  # StartByte is 1-based
        return f.read(nbytes)


def _label_number(path: Path, table: str, key: str) -> int:
    """A keyword of a table object, read from the label text with a regex."""
    text = path.read_bytes()[:65536].decode("latin-1")
    m = re.search(r"Object = Table\s+Name\s+=\s+\"?" + re.escape(table) + r"\"?\s(.*?)End_Object",
                  text, re.S)
    assert m, table
    return int(re.search(key + r"\s+=\s+(\d+)", m.group(1)).group(1))


def test_ctx_instrument_position_by_hand(data_dir: Path) -> None:
    path = need(data_dir / "ctx" / "B10_013341_1010_XN_79S172W.cub")
    t = open_cube(path).table("InstrumentPosition")
    assert t.name == "InstrumentPosition" and t.records == 2 and len(t) == 2
    assert list(t.fields) == ["J2000X", "J2000Y", "J2000Z", "J2000XV", "J2000YV",
                              "J2000ZV", "ET"]
    start = _label_number(path, "InstrumentPosition", "StartByte")
    assert start == 66132
    rows = [struct.unpack("<7d", _raw(path, start + 56 * i, 56)) for i in range(2)]
    for i, row in enumerate(rows):
        for j, name in enumerate(t.fields):
            assert t[name][i] == row[j]
    # the label prints SpkTableStartTime with 14 significant digits
    assert abs(t["ET"][0] - t.keywords["SpkTableStartTime"]) < 1e-5
    assert t.keywords["CacheType"] == "Linear"
    assert t.keywords["SpkTableOriginalSize"] == 2.0
    assert t.keywords["Description"] == "Created by spiceinit"
    assert t["J2000X"].dtype == np.float64 and t["J2000X"].dtype.isnative


def test_ctx_pointing_keywords(data_dir: Path) -> None:
    t = open_cube(need(data_dir / "ctx" / "B10_013341_1010_XN_79S172W.cub")).table(
        "InstrumentPointing")
    assert t.keywords["TimeDependentFrames"] == [-74000, -74900, 1]
    assert t.keywords["ConstantFrames"] == [-74021, -74020, -74699, -74690, -74000]
    rot = np.array(t.keywords["ConstantRotation"]).reshape(3, 3)
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)  # a rotation matrix
    q = np.stack([t[f"J2000Q{i}"] for i in range(4)], axis=1)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    assert "Name" not in t.keywords and "StartByte" not in t.keywords
    assert t.label["Records"] == 2


def test_ctx_dark_pixels_integer_size16(data_dir: Path) -> None:
    path = need(data_dir / "ctx" / "ctxTestImage.cub")
    t = open_cube(path).table("Ctx Prefix Dark Pixels")
    assert t.records == 4096 and t["DarkPixels"].shape == (4096, 16)
    assert t["DarkPixels"].dtype == np.int32
    for rec in (0, 1, 4095):
        row = struct.unpack("<16i", _raw(path, 69962 + 64 * rec, 64))
        assert t["DarkPixels"][rec].tolist() == list(row)


def test_galileo_single_record_tables(data_dir: Path) -> None:
    path = need(data_dir / "galileo" / "5165r.cub")
    cube = open_cube(path)
    t = cube.table("InstrumentPointing")
    assert t.records == 1 and t.keywords["TimeDependentFrames"] == [-77001, 2, 1]
    row = struct.unpack("<8d", _raw(path, 876833, 64))
    assert [t[n][0] for n in t.fields] == list(row)
    sun = cube.table("SunPosition")
    assert sun.records == 1 and list(sun.fields)[-1] == "ET"


def test_formats_tables(data_dir: Path) -> None:
    path = need(data_dir / "formats" / "e0902065.cal.sub.cub")
    cube = open_cube(path)
    t = cube.table("InstrumentPointing")  # jigsaw-free, no angular velocities
    assert t.records == 481 and list(t.fields) == ["J2000Q0", "J2000Q1", "J2000Q2",
                                                   "J2000Q3", "ET"]
    last = struct.unpack("<5d", _raw(path, 1114113 + 40 * 480, 40))
    assert [t[n][480] for n in t.fields] == list(last)
    assert np.all(np.diff(t["ET"]) > 0)
    dawn = need(data_dir / "formats" / "dawnEqui1.cub")
    hk = open_cube(dawn).table("VIRHouseKeeping")
    assert hk.records == 50
    raw = _raw(dawn, 187217, 36)
    clock, shutter, msin, mcos = struct.unpack("<12s8sdd", raw)
    assert hk["ScetTimeClock"][0] == clock.decode() == "395742542.84"
    assert hk["ShutterStatus"][0] == shutter.decode() == "closed  "  # ISIS keeps spaces
    assert (hk["MirrorSin"][0], hk["MirrorCos"][0]) == (msin, mcos)
    assert hk["ScetTimeClock"].dtype.kind == "U"
    assert hk.keywords["SourceFile"] == "./VIR_IR_1A_1_395742542_1_HK.LBL"


def test_every_table_of_every_spice_cube_reads(data_dir: Path) -> None:
    for rel in ("ctx/B10_013341_1010_XN_79S172W.cub", "ctx/ctxTestImage.cub",
                "galileo/5165r.cub", "galileo/5165r.map.cub", "formats/E1701676.reduce.cub",
                "formats/E0201461.tiny.cub", "formats/M143947267L.cal.echo.crop.cub",
                "formats/dawnEqui1.cub", "formats/e0902065.cal.sub.cub"):
        cube = open_cube(need(data_dir / rel))
        for name in cube.table_names():
            t = cube.table(name)
            obj = next(o for k, o in cube.label.items() if k == "Table" and o["Name"] == name)
            assert t.records == obj["Records"]
            assert list(t.fields) == [g["Name"] for k, g in obj.items() if k == "Field"]
            for arr in t.fields.values():
                assert arr.shape[0] == t.records


def test_msb_table_equals_lsb(tmp_path: Path, data_dir: Path) -> None:
    """Swap InstrumentPosition to big-endian by hand: ByteOrder = Msb must be honoured."""
    src = need(data_dir / "ctx" / "B10_013341_1010_XN_79S172W.cub")
    data = bytearray(src.read_bytes())
    head = data[:65536].decode("latin-1")
    i = head.index("Name                 = InstrumentPosition")
    j = head.index("ByteOrder            = Lsb", i)
    data[j:j + 26] = b"ByteOrder            = Msb"
    values = np.frombuffer(bytes(data[66131:66131 + 112]), dtype="<f8")
    data[66131:66131 + 112] = values.astype(">f8").tobytes()
    out = tmp_path / "msb.cub"
    out.write_bytes(bytes(data))
    a = open_cube(out).table("InstrumentPosition")
    b = open_cube(src).table("InstrumentPosition")
    for name in b.fields:
        np.testing.assert_array_equal(a[name], b[name])
        assert a[name].dtype.isnative


def test_footprint_multipolygon_0_360(data_dir: Path) -> None:
    path = need(data_dir / "formats" / "e0902065.cal.sub.cub")
    fp = open_cube(path).footprint()
    assert isinstance(fp, MultiPolygon) and fp.is_valid and not fp.is_empty
    minx, miny, maxx, maxy = fp.bounds
    assert 0 <= minx and maxx <= 360
    # the image straddles the 0/360 meridian: footprintinit split it in two
    assert len(fp.geoms) == 2 and minx == 0 and maxx == 360
    assert 0.4 < miny < maxy < 2.6
    wkt = _raw(path, 1209764, 1178).decode()
    assert wkt.startswith("MULTIPOLYGON") and fp.equals(shapely.from_wkt(wkt))


def test_history_text(data_dir: Path) -> None:
    path = need(data_dir / "galileo" / "5165r.map.cub")
    h = open_cube(path).history()
    assert "Object = cam2map" in h
    assert "PIXRES" in h and "CUBICCONVOLUTION" in h
    assert len(h.encode()) <= 1856


def test_missing_table_and_field(data_dir: Path) -> None:
    cube = open_cube(need(data_dir / "ctx" / "B10_013341_1010_XN_79S172W.cub"))
    with pytest.raises(TableError) as e:
        cube.table("CameraStatistics")
    msg = str(e.value)
    assert "'CameraStatistics'" in msg and "InstrumentPointing, InstrumentPosition" in msg
    assert "B10_013341_1010_XN_79S172W.cub" in msg and "\n" not in msg
    with pytest.raises(TableError, match="no field 'AV9'"):
        cube.table("InstrumentPointing")["AV9"]
    assert cube.table("instrumentpointing").name == "InstrumentPointing"  # ISIS ignores case
