"""Tests of csm2map_core.writers: round trips through rasterio, atomic commits, sidecars."""

from __future__ import annotations

import math

import numpy as np
import pvl
import pytest
import rasterio
from affine import Affine
from pyproj import CRS

from csm2map_core import writers
from csm2map_core.errors import OutputError
from csm2map_core.projection.mapfile import load_mapping
from csm2map_core.writers import GeoTiffBlockWriter, sidecar_path, write_geotiff

MAPPING = {
    "ProjectionName": "Sinusoidal", "CenterLongitude": 231.5, "TargetName": "Ganymede",
    "EquatorialRadius": 2632345.0, "PolarRadius": 2632345.0,
    "LatitudeType": "Planetocentric", "LongitudeDirection": "PositiveEast",
    "LongitudeDomain": 360, "MinimumLatitude": -12.345678901234,
    "MaximumLatitude": 3.25, "MinimumLongitude": 220.0, "MaximumLongitude": 243.0,
    "UpperLeftCornerX": -461435.0, "UpperLeftCornerY": 149512.5,
    "PixelResolution": 230.75374211003, "Scale": 199.10358299106,
}
# a triaxial-looking body: the CRS must keep both radii
CRS_MARS = CRS.from_proj4("+proj=eqc +lat_ts=0 +lon_0=180 +a=3396190 +b=3376200 +units=m "
                          "+no_defs +type=crs")
RES = 230.75374211003
TRANSFORM = (-461435.0, RES, 0.0, 149512.5, 0.0, -RES)


def _data(shape=(300, 410), seed=0):
    rng = np.random.default_rng(seed)
    v = rng.normal(100, 30, shape).astype(np.float32)
    v[rng.random(shape) < 0.2] = np.nan
    v[:20] = np.nan
    return v


def test_round_trip(tmp_path):
    out = tmp_path / "5165r.tif"
    values = _data()
    assert write_geotiff(out, values, transform=TRANSFORM, crs=CRS_MARS, mapping=MAPPING,
                         tile=128) == out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["5165r.pvl", "5165r.tif"]
    with rasterio.open(out) as ds:
        assert (ds.width, ds.height, ds.count) == (410, 300, 1)
        assert ds.dtypes == ("float32",)
        assert math.isnan(ds.nodata)
        assert ds.block_shapes == [(128, 128)]
        assert ds.profile["tiled"] and ds.compression.value == "DEFLATE"
        assert ds.tags()["AREA_OR_POINT"] == "Area"
        assert ds.transform.to_gdal() == TRANSFORM
        got = ds.read(1)
        crs = CRS.from_wkt(ds.crs.to_wkt())
    np.testing.assert_array_equal(got, values)           # NaN in the same places
    assert crs.ellipsoid.semi_major_metre == 3396190.0
    assert crs.ellipsoid.semi_minor_metre == pytest.approx(3376200.0, abs=1e-6)
    assert crs.equals(CRS_MARS, ignore_axis_order=True)


def test_pixel_is_area_corner(tmp_path):
    """Pixel (0, 0) covers [ULX, ULX + res] x [ULY - res, ULY]: its centre is half a pixel in."""
    out = tmp_path / "a.tif"
    write_geotiff(out, np.zeros((4, 5), np.float32), transform=Affine.from_gdal(*TRANSFORM),
                  crs=CRS_MARS, tile=16)
    with rasterio.open(out) as ds:
        x, y = ds.xy(0, 0)                 # rasterio: pixel centre
    assert x == pytest.approx(-461435.0 + RES / 2) and y == pytest.approx(149512.5 - RES / 2)


def test_sidecar_parses_back(tmp_path):
    out = tmp_path / "m.tif"
    write_geotiff(out, _data((40, 50)), transform=TRANSFORM, crs=CRS_MARS, mapping=MAPPING,
                  tile=16)
    side = sidecar_path(out)
    assert side.name == "m.pvl"
    module = pvl.load(str(side))
    assert module["Mapping"]["ProjectionName"] == "Sinusoidal"
    back = load_mapping(side)
    for key, value in MAPPING.items():
        if isinstance(value, float):
            assert back[key] == pytest.approx(value, rel=1e-13), key
        else:
            assert back[key] == value, key


def test_tile_writer_windows_and_bands(tmp_path):
    out = tmp_path / "tiles.tif"
    full = np.stack([_data((100, 90), 1), _data((100, 90), 2)])
    with GeoTiffBlockWriter(out, width=90, height=100, count=2, transform=TRANSFORM,
                           crs=CRS_MARS, tile=32, compress="zstd") as w:
        for r0 in range(0, 100, 37):                   # windows not aligned to tiles
            for c0 in (0, 45):
                w.write(r0, c0, full[0, r0:r0 + 37, c0:c0 + 45], band=1)
        w.write(0, 0, full[1], band=2)
        w.write(90, 0, full[:, 90:])                    # all bands at once
    with rasterio.open(out) as ds:
        np.testing.assert_array_equal(ds.read(), full)
        assert ds.compression.value == "ZSTD"
    assert not sidecar_path(out).exists()              # no mapping -> no sidecar


def test_stale_sidecar_is_removed(tmp_path):
    out = tmp_path / "x.tif"
    write_geotiff(out, _data((8, 8)), transform=TRANSFORM, crs=CRS_MARS, mapping=MAPPING,
                  tile=16)
    assert sidecar_path(out).exists()
    write_geotiff(out, _data((8, 8)), transform=TRANSFORM, crs=CRS_MARS, tile=16)
    assert [p.name for p in tmp_path.iterdir()] == ["x.tif"]


def test_cog(tmp_path):
    out = tmp_path / "c.tif"
    values = _data((1100, 1300), 4)
    write_geotiff(out, values, transform=TRANSFORM, crs=CRS_MARS, mapping=MAPPING, tile=256,
                  cog=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.pvl", "c.tif"]
    with rasterio.open(out) as ds:
        assert ds.tags(ns="IMAGE_STRUCTURE").get("LAYOUT") == "COG"
        assert ds.overviews(1) and ds.block_shapes == [(256, 256)]
        np.testing.assert_array_equal(ds.read(1), values)
        ov = ds.read(1, out_shape=(1, 1100 // ds.overviews(1)[0] + 1,
                                   1300 // ds.overviews(1)[0] + 1))
        assert np.isfinite(ov).mean() > 0.5            # overviews average data, not NaN


def test_missing_folder_is_one_line_error(tmp_path):
    out = tmp_path / "nope" / "x.tif"
    with pytest.raises(OutputError) as info:
        write_geotiff(out, _data((8, 8)), transform=TRANSFORM, crs=CRS_MARS)
    assert "\n" not in str(info.value) and "does not exist" in str(info.value)
    assert not (tmp_path / "nope").exists()


@pytest.mark.parametrize("bad", ["folder", "pvl"])
def test_bad_output_names(tmp_path, bad):
    out = tmp_path if bad == "folder" else tmp_path / "x.pvl"
    with pytest.raises(OutputError):
        write_geotiff(out, _data((8, 8)), transform=TRANSFORM, crs=CRS_MARS)
    assert list(tmp_path.iterdir()) == []


def test_nothing_left_after_failures(tmp_path, monkeypatch):
    out = tmp_path / "x.tif"
    out.write_bytes(b"old product")
    # an error inside the with-block (e.g. the projection failed) removes the temporaries
    with pytest.raises(ZeroDivisionError):
        with GeoTiffBlockWriter(out, width=64, height=64, transform=TRANSFORM, crs=CRS_MARS,
                               mapping=MAPPING, tile=16) as w:
            w.write(0, 0, np.zeros((16, 64), np.float32))
            raise ZeroDivisionError
    assert [p.name for p in tmp_path.iterdir()] == ["x.tif"]
    assert out.read_bytes() == b"old product"          # the old file is untouched
    # a tile that does not fit is an OutputError, and also leaves nothing behind
    with pytest.raises(OutputError, match="exceeds"):
        with GeoTiffBlockWriter(out, width=64, height=64, transform=TRANSFORM,
                               crs=CRS_MARS, tile=16) as w:
            w.write(60, 0, np.zeros((16, 64), np.float32))
    assert [p.name for p in tmp_path.iterdir()] == ["x.tif"]
    # a failure while finishing (here: the rename) also cleans up
    def refuse(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(writers.os, "replace", refuse)
    with pytest.raises(OutputError, match="cannot finish.*No space") as info:
        with GeoTiffBlockWriter(out, width=64, height=64, transform=TRANSFORM, crs=CRS_MARS,
                               mapping=MAPPING, tile=16, cog=True) as w:
            w.write(0, 0, np.zeros((64, 64), np.float32))
    assert "\n" not in str(info.value)
    assert [p.name for p in tmp_path.iterdir()] == ["x.tif"]
    assert out.read_bytes() == b"old product"


def test_argument_checks(tmp_path):
    with pytest.raises(OutputError, match="compress"):
        GeoTiffBlockWriter(tmp_path / "a.tif", width=8, height=8, transform=TRANSFORM,
                          crs=CRS_MARS, compress="jpeg2000")
    with pytest.raises(OutputError, match="empty"):
        GeoTiffBlockWriter(tmp_path / "a.tif", width=0, height=8, transform=TRANSFORM,
                          crs=CRS_MARS)
    with pytest.raises(OutputError, match="transform"):
        write_geotiff(tmp_path / "a.tif", _data((8, 8)), transform=(1, 2, 3), crs=CRS_MARS)
    assert list(tmp_path.iterdir()) == []


def test_defaults_and_iau_crs(tmp_path):
    """Deflate level 1 + floating-point predictor; an IAU CRS stays identifiable."""
    from csm2map_core.projection.registry import projection_from_mapping

    mars = dict(MAPPING, TargetName="Mars", EquatorialRadius=3396190.0,
                PolarRadius=3376200.0, ProjectionName="Equirectangular", CenterLatitude=0.0)
    crs = projection_from_mapping(mars).crs
    out = tmp_path / "iau.tif"
    write_geotiff(out, _data((64, 64)), transform=TRANSFORM, crs=crs, tile=32)
    with rasterio.open(out) as ds:
        assert ds.tags(ns="IMAGE_STRUCTURE")["PREDICTOR"] == "3"
        assert ds.compression.value == "DEFLATE"
        back = CRS.from_wkt(ds.crs.to_wkt())
        wkt2 = ds.tags()["CRS_WKT2"]
    assert back.ellipsoid.semi_major_metre == crs.ellipsoid.semi_major_metre
    # GeoTIFF keys keep the datum but not the identifier: PROJ finds it again, loosely
    assert back.geodetic_crs.to_authority(min_confidence=20) == \
        crs.geodetic_crs.to_authority()
    assert CRS.from_wkt(wkt2) == crs
