"""Reading ISIS cubes: pixels against GDAL's ISIS3 driver, windows, labels, layouts."""

from __future__ import annotations

import tracemalloc
import warnings
from pathlib import Path

import numpy as np
import pytest
import rasterio
from conftest import data_root, need

from csm2map_core.cube import special as sp
from csm2map_core.cube.label import read_label
from csm2map_core.cube.reader import open_cube
from csm2map_core.errors import CubeError

# The raw pixel file of isis3_detached.lbl is not a cube of its own.
_NOT_CUBES = {"isis3_detached.cub"}


def _cube_files() -> list:
    root = data_root()
    files = []
    for sub in ("formats", "ctx", "galileo", "dem"):
        files += sorted(p for p in (root / sub).glob("*.cub") if p.name not in _NOT_CUBES)
        files += sorted((root / sub).glob("*.lbl"))
    if not files:
        return [pytest.param(None, marks=pytest.mark.skip(
            reason=f"no test cubes under {root} (set CSM2MAP_TEST_DATA)"))]
    return [pytest.param(p, id=f"{p.parent.name}/{p.name}") for p in files]


CUBES = _cube_files()


def _gdal_band(path: Path, band: int) -> tuple[np.ndarray, np.ndarray]:
    """GDAL's masked read of one band: (values with scale/offset applied, mask)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # NotGeoreferencedWarning on level-1 cubes
        with rasterio.open(path) as ds:
            m = ds.read(band, masked=True)
            scale, offset = ds.scales[band - 1], ds.offsets[band - 1]
    mask = np.ma.getmaskarray(m)
    return (m.data.astype(np.float64) * scale + offset).astype(np.float32), mask


@pytest.mark.parametrize("path", CUBES)
def test_pixels_equal_gdal(path: Path) -> None:
    cube = open_cube(path)
    bands, lines, samples = cube.shape
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with rasterio.open(path) as ds:
            assert (ds.count, ds.height, ds.width) == cube.shape
    for band in range(1, bands + 1):
        values, special = cube.read(band)
        ref, mask = _gdal_band(path, band)
        assert values.dtype == np.float32 and special.dtype == np.uint8
        assert values.shape == special.shape == (lines, samples)
        np.testing.assert_array_equal(special != sp.VALID, mask)
        np.testing.assert_array_equal(values[~mask], ref[~mask])
        assert np.isnan(values[mask]).all()


def _windows(lines: int, samples: int) -> list:
    """Windows crossing tile edges, tuples and slices, down to one pixel."""
    return [
        ((0, lines), (0, samples)),
        ((lines // 3, lines - lines // 4), (samples // 5, samples - 1 if samples > 1 else 1)),
        ((lines - 1, lines), (samples - 1, samples)),
        (slice(1 if lines > 1 else 0, None, 2), slice(None, None, 3)),
        (slice(-7, None), slice(2, -2) if samples > 4 else slice(None)),
        ((min(127, lines - 1), min(131, lines)), (0, samples)),
    ]


@pytest.mark.parametrize("path", CUBES)
def test_windows_equal_slices_of_full_read(path: Path) -> None:
    cube = open_cube(path)
    bands, lines, samples = cube.shape
    for band in range(1, bands + 1):
        full_v, full_s = cube.read(band)
        for lw, sw in _windows(lines, samples):
            v, s = cube.read(band, lines=lw, samples=sw)
            ls = lw if isinstance(lw, slice) else slice(*lw)
            ss = sw if isinstance(sw, slice) else slice(*sw)
            np.testing.assert_array_equal(s, full_s[ls, ss])
            np.testing.assert_array_equal(v, full_v[ls, ss])  # NaN == NaN here


def test_window_errors(data_dir: Path) -> None:
    cube = open_cube(need(data_dir / "galileo" / "5165r.cub"))
    with pytest.raises(CubeError, match="band 2 outside 1..1"):
        cube.read(2)
    with pytest.raises(CubeError, match=r"line window \(0, 801\)"):
        cube.read(1, lines=(0, 801))
    v, s = cube.read(1, lines=(5, 5))
    assert v.shape == (0, 800)


def test_label_facts_ctx(data_dir: Path) -> None:
    cube = open_cube(need(data_dir / "ctx" / "B10_013341_1010_XN_79S172W.cub"))
    assert cube.shape == (1, 1, 1)
    assert (cube.pixel_type, cube.format, cube.byte_order) == ("Real", "Tile", "Lsb")
    assert cube.data_offset == 65536 and cube.tile_shape == (1, 1)
    inst = cube.group("Instrument")
    assert inst["InstrumentId"] == "CTX"
    assert inst["StartTime"] == "2009-06-01T00:38:16.057"  # text, as ISIS keeps it
    assert inst["SpacecraftClockCount"] == "0928283918:060"
    assert inst["LineExposureDuration"] == 1.877  # unit dropped in plain values
    assert cube.label["IsisCube"]["Instrument"]["LineExposureDuration"].units == "MSEC"
    assert cube.group("instrument") == inst  # ISIS keywords ignore case
    assert cube.group("Kernels")["NaifFrameCode"] == -74021
    assert cube.mapping() is None and cube.alpha_cube() is None
    naif = cube.naif_keywords()
    assert naif["BODY499_RADII"] == [3396.19, 3396.19, 3376.2]
    assert naif["INS-74021_FOCAL_LENGTH"] == 352.9271664
    assert naif["CLOCK_ET_-74_0928283918:060_COMPUTED"] == "74d83dfa36b5b141"
    assert cube.table_names() == ["InstrumentPointing", "InstrumentPosition",
                                  "BodyRotation", "SunPosition"]
    assert cube.has_table("SunPosition") and not cube.has_table("Nope")
    assert cube.footprint() is None
    assert cube.history().startswith("Object = ")


def test_alpha_cube_and_mapping(data_dir: Path) -> None:
    cube = open_cube(need(data_dir / "ctx" / "ctxTestImage.cub"))
    assert cube.alpha_cube() == {
        "AlphaSamples": 4080, "AlphaLines": 4096, "AlphaStartingSample": 0.5,
        "AlphaStartingLine": 0.5, "AlphaEndingSample": 20.5, "AlphaEndingLine": 20.5,
        "BetaSamples": 20, "BetaLines": 20}
    assert cube.naif_keywords() is not None
    dem = open_cube(need(data_dir / "dem" / "mola_compressed_prep.cub"))
    m = dem.mapping()
    assert m["ProjectionName"] == "SimpleCylindrical"
    assert m["PixelResolution"] == 1065092.28 and m["UpperLeftCornerX"] == -11716015.08
    assert (dem.base, dem.multiplier) == (3396000.0, 1.0)
    v, s = dem.read()
    stats = dem.table("ShapeModelStatistics")  # km, written by ISIS from the pixels
    assert np.nanmin(v) == np.float32(stats["MinimumRadius"][0] * 1000)
    assert np.nanmax(v) == np.float32(stats["MaximumRadius"][0] * 1000)
    old = open_cube(need(data_dir / "galileo" / "5165r.cub"))
    assert old.naif_keywords() is None  # ISIS 3.1 cube


def test_detached_label(data_dir: Path) -> None:
    lbl = need(data_dir / "formats" / "isis3_detached.lbl")
    cube = open_cube(lbl)
    assert cube.path == lbl and cube.data_path == lbl.parent / "isis3_detached.cub"
    assert cube.format == "BandSequential" and cube.tile_shape is None
    assert cube.shape == (1, 30, 317) and cube.pixel_type == "UnsignedByte"
    raw = cube.read_raw()
    direct = np.fromfile(cube.data_path, dtype=np.uint8, count=30 * 317).reshape(30, 317)
    np.testing.assert_array_equal(raw, direct)
    # the label's hash comments are accepted; 16#FF7FFFFB# is a PVL based integer
    assert cube.label["Label"]["AMadeUpValue"] == 0xFF7FFFFB


def test_label_reads_only_label_bytes(tmp_path: Path) -> None:
    text = _label_text("Real", "Lsb", "Tile", 1, 1, 1, start=1025, tile=(1, 1))
    path = tmp_path / "x.cub"
    path.write_bytes(text.encode().ljust(1024, b"\0") + b"\xff" * 4 + b"Z" * 100000)
    module, got = read_label(path)
    assert got.rstrip().endswith("End") and len(got) == len(text.rstrip()) + 1
    assert module["IsisCube"]["Core"]["StartByte"] == 1025


# -- hand-made cubes: every pixel type, both byte orders, both storage formats ------

_SPECIAL_CODES = {  # class -> stored value, written out from ISIS SpecialPixel.h
    "UnsignedByte": {sp.NULL: 0, sp.HRS: 255},
    "SignedWord": {sp.NULL: -32768, sp.LRS: -32767, sp.LIS: -32766, sp.HIS: -32765,
                   sp.HRS: -32764},
    "UnsignedWord": {sp.NULL: 0, sp.LRS: 1, sp.LIS: 2, sp.HIS: 65534, sp.HRS: 65535},
    "Real": {sp.NULL: 0xFF7FFFFB, sp.LRS: 0xFF7FFFFC, sp.LIS: 0xFF7FFFFD,
             sp.HIS: 0xFF7FFFFE, sp.HRS: 0xFF7FFFFF},
}
_DTYPES = {"UnsignedByte": "u1", "SignedWord": "i2", "UnsignedWord": "u2", "Real": "f4"}


def _label_text(ptype: str, order: str, fmt: str, bands: int, lines: int, samples: int,
                start: int, tile: tuple[int, int] = (4, 5), base: float = 0.0,
                mult: float = 1.0) -> str:
    tiles = f"    TileSamples = {tile[1]}\n    TileLines = {tile[0]}\n" if fmt == "Tile" else ""
    return (
        "Object = IsisCube\n  Object = Core\n"
        f"    StartByte = {start}\n    Format = {fmt}\n{tiles}"
        f"    Group = Dimensions\n      Samples = {samples}\n      Lines = {lines}\n"
        f"      Bands = {bands}\n    End_Group\n"
        f"    Group = Pixels\n      Type = {ptype}\n      ByteOrder = {order}\n"
        f"      Base = {base!r}\n      Multiplier = {mult!r}\n    End_Group\n"
        "  End_Object\nEnd_Object\nEnd\n"
    )


def _handmade(tmp_path: Path, ptype: str, order: str, fmt: str, base: float = 0.0,
              mult: float = 1.0) -> tuple[Path, np.ndarray]:
    """A 3-band 11 x 13 cube (tiles 4 x 5, partial at the edges) with every special
    code planted; written without our writer. Returns (path, stored values)."""
    bands, lines, samples, tl, ts = 3, 11, 13, 4, 5
    rng = np.random.default_rng(7)
    if ptype == "Real":
        raw = rng.normal(0, 1000, (bands, lines, samples)).astype("f4")
        bits = raw.view(np.uint32)
        for i, b in enumerate(_SPECIAL_CODES[ptype].values()):
            bits[1, 2, i] = b
    else:
        info = np.iinfo(_DTYPES[ptype])
        raw = rng.integers(info.min, info.max, (bands, lines, samples),
                           endpoint=True).astype(_DTYPES[ptype])
        for i, code in enumerate(_SPECIAL_CODES[ptype].values()):
            raw[1, 2, i] = code
    bo = "<" if order == "Lsb" else ">"
    if fmt == "Tile":
        rows, cols = -(-lines // tl), -(-samples // ts)
        pad = np.zeros((bands, rows * tl, cols * ts), dtype=raw.dtype)
        pad[:, :lines, :samples] = raw
        body = pad.reshape(bands, rows, tl, cols, ts).transpose(0, 1, 3, 2, 4)
    else:
        body = raw
    payload = np.ascontiguousarray(body).astype(bo + _DTYPES[ptype]).tobytes()
    label = _label_text(ptype, order, fmt, bands, lines, samples, 2049, (tl, ts), base,
                        mult).encode()
    path = tmp_path / f"{ptype}_{order}_{fmt}.cub"
    path.write_bytes(label.ljust(2048, b"\0") + payload)
    return path, raw


@pytest.mark.parametrize("fmt", ["Tile", "BandSequential"])
@pytest.mark.parametrize("order", ["Lsb", "Msb"])
@pytest.mark.parametrize("ptype", ["UnsignedByte", "SignedWord", "UnsignedWord", "Real"])
def test_handmade_layouts(tmp_path: Path, ptype: str, order: str, fmt: str) -> None:
    base, mult = (0.0, 1.0) if ptype == "Real" else (-12.5, 0.25)
    path, raw = _handmade(tmp_path, ptype, order, fmt, base, mult)
    cube = open_cube(path)
    assert cube.shape == raw.shape and cube.byte_order == order
    for band in (1, 2, 3):
        np.testing.assert_array_equal(cube.read_raw(band), raw[band - 1])
        values, special = cube.read(band)
        ref, mask = _gdal_band(path, band)
        np.testing.assert_array_equal(special != sp.VALID, mask)
        np.testing.assert_array_equal(values[~mask], ref[~mask])
    _, special = cube.read(2, lines=(2, 3), samples=(0, 5))
    expected = list(_SPECIAL_CODES[ptype])
    assert special[0, : len(expected)].tolist() == expected
    v, s = cube.read(3, lines=(10, 11), samples=(12, 13))  # last pixel: a partial tile
    stored = float(raw[2, 10, 12])
    if s[0, 0] == sp.VALID:
        assert v[0, 0] == np.float32(stored if ptype == "Real" else stored * mult + base)


@pytest.mark.parametrize("fmt", ["Tile", "BandSequential"])
@pytest.mark.parametrize("ptype", ["UnsignedByte", "SignedWord", "UnsignedWord", "Real"])
def test_fused_read_equals_numpy_rules(tmp_path: Path, ptype: str, fmt: str) -> None:
    """Cube.read's one-pass kernel gives what special.decode gives on read_raw, bit for
    bit, on windows that start and end inside tiles; NaN and infinities included."""
    base, mult = (0.0, 1.0) if ptype == "Real" else (-12.5, 0.25)
    path, raw = _handmade(tmp_path, ptype, "Lsb", fmt, base, mult)
    if ptype == "Real":
        raw_bits = np.memmap(path, np.uint32, "r+", offset=2048)
        raw_bits[5:8] = [0x7FC00000, 0x7F800000, 0xFF800000]  # NaN, +inf, -inf
        raw_bits.flush()
    cube = open_cube(path)
    for band in (1, 2, 3):
        for lines, samples in [((0, 11), (0, 13)), ((1, 10), (3, 12)), ((2, 3), (0, 5)),
                               ((5, 9), (6, 7))]:
            values, special = cube.read(band, lines=lines, samples=samples)
            ref_v, ref_s = sp.decode(cube.read_raw(band, lines, samples), ptype, base, mult)
            np.testing.assert_array_equal(special, ref_s)
            np.testing.assert_array_equal(values.view(np.uint32), ref_v.view(np.uint32))
    assert (cube.read(2)[1] != sp.VALID).sum() >= len(_SPECIAL_CODES[ptype])


def test_classification_rules() -> None:
    """ISIS reads unnamed values in the special range as Lrs (or Hrs above)."""
    i2 = np.array([-32768, -32767, -32766, -32765, -32764, -32760, -32753, -32752, 0],
                  dtype=np.int16)
    assert sp.classify(i2, "SignedWord").tolist() == [1, 2, 3, 4, 5, 2, 2, 0, 0]
    u2 = np.array([0, 1, 2, 3, 65522, 65523, 65534, 65535], dtype=np.uint16)
    assert sp.classify(u2, "UnsignedWord").tolist() == [1, 2, 3, 0, 0, 5, 4, 5]
    u1 = np.array([0, 1, 254, 255], dtype=np.uint8)
    assert sp.classify(u1, "UnsignedByte").tolist() == [1, 0, 0, 5]
    f4 = np.array([0xFF7FFFFA, 0xFF7FFFFB, 0xFF7FFFFF, 0xFF800000, 0x7FC00000, 0x7F800000,
                   0x3F800000], dtype=np.uint32).view(np.float32)
    # valid minimum, Null, Hrs, -inf (Lrs), NaN (Lrs as ISIS), +inf (Hrs), 1.0
    assert sp.classify(f4, "Real").tolist() == [0, 1, 5, 2, 2, 5, 0]
    values, special = sp.decode(np.array([10, 0, 255], dtype=np.uint8), "UnsignedByte",
                                base=1.5, multiplier=2.0)
    assert values[0] == 21.5 and np.isnan(values[1:]).all()


def test_window_reads_only_its_tiles(tmp_path: Path) -> None:
    """A 4 GiB sparse cube: a window costs memory for its tiles, not the file."""
    lines = samples = 32768
    text = _label_text("Real", "Lsb", "Tile", 1, lines, samples, start=65537,
                       tile=(128, 128))
    path = tmp_path / "big.cub"
    with open(path, "wb") as f:
        f.write(text.encode().ljust(65536, b"\0"))
        f.seek(65536 + 4 * lines * samples - 1)
        f.write(b"\0")
    cube = open_cube(path)
    tracemalloc.start()
    v, s = cube.read(1, lines=(20000, 20010), samples=(30000, 30300))
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert v.shape == (10, 300) and (v == 0).all() and (s == 0).all()
    assert peak < 8 * 2**20, peak  # 3 tiles of 64 KiB plus copies; the file is 4 GiB
