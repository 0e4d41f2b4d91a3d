"""Writing ISIS cubes: exact round trip, ISIS rounding/saturation, GDAL can read them."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import rasterio
import shapely
from conftest import need
from pvl.collections import Quantity

from csm2map_core.cube import special as sp
from csm2map_core.cube.reader import open_cube
from csm2map_core.cube.writer import TableSpec, write_cube
from csm2map_core.errors import OutputError


def _gdal(path: Path, band: int) -> tuple[np.ndarray, np.ndarray]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with rasterio.open(path) as ds:
            m = ds.read(band, masked=True)
            return m.data, np.ma.getmaskarray(m)


def test_round_trip_spice_cube(tmp_path: Path, data_dir: Path) -> None:
    """Copy the CTX cube's groups, NaifKeywords, tables and History: all read back equal."""
    src = open_cube(need(data_dir / "ctx" / "B10_013341_1010_XN_79S172W.cub"))
    groups = {g: src.group(g) for g in ("Instrument", "BandBin", "Kernels")}
    tables = [TableSpec(n, src.table(n).fields, src.table(n).keywords)
              for n in src.table_names()]
    rng = np.random.default_rng(3)
    data = rng.normal(50, 20, (2, 150, 140)).astype(np.float32)
    special = np.zeros(data.shape, np.uint8)
    special[1, 0, :6] = [0, sp.NULL, sp.LRS, sp.LIS, sp.HIS, sp.HRS]
    data[0, 7, 9] = np.nan
    wkt = "MULTIPOLYGON (((10 -5, 20 -5, 20 5, 10 -5)), ((350 0, 360 0, 360 1, 350 0)))"
    out = write_cube(tmp_path / "rt.cub", data, special=special, groups=groups,
                     objects={"NaifKeywords": src.naif_keywords()}, tables=tables,
                     blobs={"Polygon": wkt, "History": src.history()}, tile=(64, 48))
    assert out == tmp_path / "rt.cub"
    cube = open_cube(out)
    assert cube.shape == (2, 150, 140) and cube.tile_shape == (64, 48)
    for g, want in groups.items():
        assert cube.group(g) == want
    assert cube.naif_keywords() == src.naif_keywords()
    assert cube.table_names() == src.table_names()
    for name in src.table_names():
        a, b = cube.table(name), src.table(name)
        assert a.keywords == b.keywords and list(a.fields) == list(b.fields)
        for f in b.fields:
            assert a[f].dtype == b[f].dtype
            np.testing.assert_array_equal(a[f], b[f])
    assert cube.history() == src.history()
    assert cube.footprint().equals(shapely.from_wkt(wkt))
    v0, s0 = cube.read(1)
    assert s0[7, 9] == sp.NULL and s0.sum() == sp.NULL
    mask = s0 == 0
    np.testing.assert_array_equal(v0[mask], data[0][mask])  # float32 bit for bit
    _, s1 = cube.read(2, lines=(0, 1), samples=(0, 6))
    assert s1[0].tolist() == [0, sp.NULL, sp.LRS, sp.LIS, sp.HIS, sp.HRS]
    assert not list(tmp_path.glob(".*.tmp"))  # the temporary file was renamed


def test_units_and_quantities(tmp_path: Path) -> None:
    mapping = {"ProjectionName": "Sinusoidal", "CenterLongitude": 180.0,
               "EquatorialRadius": Quantity(1564130.0, "meters"),
               "PixelResolution": Quantity(230.75374211003, "meters/pixel"),
               "TargetName": "Europa", "MinimumLatitude": np.float64(-1.25),
               "Scale": np.float32(0.5), "Samples": np.int64(3)}
    out = write_cube(tmp_path / "m.cub", np.zeros((2, 3)), groups={"Mapping": mapping})
    cube = open_cube(out)
    m = cube.mapping()
    assert m["EquatorialRadius"] == 1564130.0 and m["PixelResolution"] == 230.75374211003
    assert cube.label["IsisCube"]["Mapping"]["PixelResolution"].units == "meters/pixel"
    assert m["MinimumLatitude"] == -1.25 and m["Scale"] == 0.5 and m["Samples"] == 3
    assert m["ProjectionName"] == "Sinusoidal"


@pytest.mark.parametrize("ptype,base,mult", [("UnsignedByte", 0.0, 1.0),
                                             ("SignedWord", 100.0, 0.5),
                                             ("UnsignedWord", -10.0, 0.01),
                                             ("Real", 0.0, 1.0)])
def test_gdal_reads_written_cubes(tmp_path: Path, ptype: str, base: float,
                                  mult: float) -> None:
    rng = np.random.default_rng(11)
    data = rng.uniform(1, 200, (3, 37, 29))
    special = np.zeros(data.shape, np.uint8)
    special[2, 3, 3] = sp.HRS
    data[1, 4, 4] = np.nan
    out = write_cube(tmp_path / f"{ptype}.cub", data, pixel_type=ptype, special=special,
                     base=base, multiplier=mult, tile=(16, 16))
    cube = open_cube(out)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with rasterio.open(out) as ds:
            assert (ds.count, ds.height, ds.width) == (3, 37, 29)
            assert ds.scales[0] == mult and ds.offsets[0] == base
    for band in (1, 2, 3):
        raw_gdal, mask = _gdal(out, band)
        np.testing.assert_array_equal(cube.read_raw(band), raw_gdal)
        v, s = cube.read(band)
        np.testing.assert_array_equal(s != 0, mask)
        # half a stored step, plus float32 rounding of values up to 200
        tol = (0.5 * mult if ptype != "Real" else 0.0) + 2e-5
        assert np.nanmax(np.abs(v - data[band - 1])) <= tol
    assert cube.read(2, (4, 5), (4, 5))[1][0, 0] == sp.NULL
    assert cube.read(3, (3, 4), (3, 4))[1][0, 0] == sp.HRS


def test_isis_rounding_and_saturation(tmp_path: Path) -> None:
    """Stored values of integer types as ISIS's CubeIoHandler writes them."""
    u1 = np.array([[-1, 0.49, 0.5, 1.49, 1.5, 254.49, 254.5, 300]])
    out = write_cube(tmp_path / "u1.cub", u1, pixel_type="UnsignedByte")
    assert open_cube(out).read_raw().tolist() == [[0, 0, 1, 1, 2, 254, 255, 255]]
    i2 = np.array([[-32752.5, -32752.49, 2.5, -2.5, 32767.49, 32767.5, np.inf]])
    out = write_cube(tmp_path / "i2.cub", i2, pixel_type="SignedWord")
    # round() goes half away from zero; past the valid range -> Lrs / Hrs
    assert open_cube(out).read_raw().tolist() == [[-32767, -32752, 3, -3, 32767, -32764,
                                                   -32764]]
    u2 = np.array([[2.49, 2.5, 65522.49, 65522.5, -np.inf]])
    out = write_cube(tmp_path / "u2.cub", u2, pixel_type="UnsignedWord")
    assert open_cube(out).read_raw().tolist() == [[1, 3, 65522, 65535, 1]]
    f4 = np.array([[1.5, np.nan, np.inf, -np.inf, -3.4028234e38]])
    out = write_cube(tmp_path / "f4.cub", f4)
    bits = open_cube(out).read_raw().view(np.uint32).tolist()
    assert bits == [[0x3FC00000, 0xFF7FFFFB, 0xFF7FFFFF, 0xFF7FFFFC, 0xFF7FFFFC]]


def test_table_field_types(tmp_path: Path) -> None:
    fields = {"d": np.array([1.5, -2.25]), "r": np.array([0.5, 1.0], np.float32),
              "i": np.array([[1, 2, 3], [4, 5, -6]]), "t": np.array(["abc", "de"]),
              "v": np.array([[0.1, 0.2], [0.3, 0.4]])}
    out = write_cube(tmp_path / "t.cub", np.zeros((1, 1)),
                     tables=[TableSpec("Mixed", fields, {"Description": "test", "N": 2})])
    t = open_cube(out).table("Mixed")
    types = {g["Name"]: (g["Type"], g["Size"]) for k, g in t.label.items() if k == "Field"}
    assert types == {"d": ("Double", 1), "r": ("Real", 1), "i": ("Integer", 3),
                     "t": ("Text", 3), "v": ("Double", 2)}
    assert t["i"].dtype == np.int32 and t["i"].tolist() == [[1, 2, 3], [4, 5, -6]]
    assert t["t"].tolist() == ["abc", "de"] and t["r"].dtype == np.float32
    assert t.keywords == {"Description": "test", "N": 2}
    assert t.label["Bytes"] == 2 * (8 + 4 + 12 + 3 + 16)


def test_overwrite_and_errors(tmp_path: Path) -> None:
    path = tmp_path / "o.cub"
    write_cube(path, np.ones((4, 4)))
    write_cube(path, np.full((2, 3), 7.0))
    assert open_cube(path).shape == (1, 2, 3)
    with pytest.raises(OutputError, match="pixel type 'Double'"):
        write_cube(path, np.ones((2, 2)), pixel_type="Double")
    with pytest.raises(OutputError, match="special shape"):
        write_cube(path, np.ones((2, 2)), special=np.zeros((3, 2), np.uint8))
    with pytest.raises(OutputError, match="Real cubes take base 0"):
        write_cube(path, np.ones((2, 2)), multiplier=2.0)
    with pytest.raises(OutputError, match="data shape"):
        write_cube(path, np.ones(5))
    with pytest.raises(OutputError, match="has 3 records, the others 2"):
        write_cube(path, np.ones((2, 2)), tables=[TableSpec("T", {"a": np.zeros(2),
                                                                 "b": np.zeros(3)})])
    assert open_cube(path).shape == (1, 2, 3)  # failed writes left the old cube alone
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.cub"]
