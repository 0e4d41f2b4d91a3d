"""csm2map-compare: coverage counts, DN statistics, the grid check and the mask file."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import rasterio

from csm2map_core.compare.comparison import compare_arrays, compare_products, load_isis_product
from csm2map_core.compare.products import load_product, match_grids
from csm2map_core.cube.special import HRS, NULL, VALID, saturation_values
from csm2map_core.errors import CubeError, GridError, OutputError
from csm2map_core.grid.map_grid import MapGrid
from csm2map_core.writers import write_geotiff

N = np.nan
RES = 230.75374211003
MAPPING = {
    "ProjectionName": "Sinusoidal", "CenterLongitude": 171.62265810245,
    "TargetName": "EUROPA", "EquatorialRadius": 1564130.0, "PolarRadius": 1560930.0,
    "LatitudeType": "Planetocentric", "LongitudeDirection": "PositiveEast",
    "LongitudeDomain": 360, "UpperLeftCornerX": -144682.59630299,
    "UpperLeftCornerY": -342669.30703339, "PixelResolution": RES, "Scale": 118.3045535019,
}


def _isis(rows: list[list[float | str]]) -> tuple[np.ndarray, np.ndarray]:
    """(values, special) from rows of DNs, 'N' (Null) and 'H' (Hrs)."""
    special = np.array([[{"N": NULL, "H": HRS}.get(v, VALID) if isinstance(v, str) else VALID
                         for v in r] for r in rows], np.uint8)
    values = np.array([[N if isinstance(v, str) else v for v in r] for r in rows], np.float32)
    return values, special


# ISIS and csm2map rasters whose differences are known: see the comments on each pixel.
ISIS = _isis([[10, 10, 10, 10],
              [10, 20, 20, "N"],
              ["H", 20, 20, "N"],
              ["N", "N", 30, 30]])
CSM = np.array([[10, 10.5, 11, 15],   # d = 0, 0.5, 1, 5
                [10, 20, N, 7],       # d = 0, 0, ISIS only, csm2map only
                [255, 22, 19, N],     # Hrs = 255 -> d = 0; 2; -1; neither
                [N, 5, 30, 36]],      # neither, csm2map only, 0, 6
               np.float32)
DIFFS = [0, 0.5, 1, 5, 0, 0, 0, 2, -1, 0, 6]


def test_counts_and_statistics_are_exact():
    c = compare_arrays(*ISIS, CSM, tolerance=1.0, saturation=(0.0, 255.0))
    s = c.stats
    assert (s["both_valid"], s["isis_only"], s["csm_only"], s["neither"]) == (11, 1, 2, 2)
    assert s["compared"] == 11 and s["isis_saturated"] == 1 and s["mask_differs"] == 3
    assert s["mean"] == pytest.approx(13.5 / 11, abs=1e-15)
    assert s["rms"] == pytest.approx(math.sqrt(67.25 / 11), abs=1e-15)
    assert s["std"] == pytest.approx(np.std(DIFFS), abs=1e-15)
    assert (s["max_abs"], s["median_abs"]) == (6.0, 0.5)
    assert s["identical"] == 5 / 11
    assert s["frac_within"] == {"0": 5 / 11, "0.5": 6 / 11, "1": 8 / 11, "5": 10 / 11}
    assert s["frac_within_tolerance"] == 8 / 11
    assert c.mask.dtype == np.uint8
    assert c.mask.tolist() == [[1, 1, 1, 2],
                               [1, 1, 4, 3],
                               [1, 2, 1, 0],
                               [0, 3, 1, 2]]
    assert s["mask_counts"] == {"no data": 2, "agree": 8, "DN differs": 3,
                                "csm2map only": 2, "ISIS only": 1}
    json.loads(c.to_json())  # plain values only


def test_classify_pixels_flags_and_differences_are_exact():
    from csm2map_core.compare.comparison import (
        FLAG_BOTH,
        FLAG_CSM_ONLY,
        FLAG_ISIS_ONLY,
        FLAG_ISIS_SATURATED,
        classify_pixels,
        mask_classes,
    )

    px = classify_pixels(*ISIS, CSM, saturation=(0.0, 255.0))
    b, c, i, h = FLAG_BOTH, FLAG_CSM_ONLY, FLAG_ISIS_ONLY, FLAG_ISIS_SATURATED
    assert px.flags.tolist() == [[b, b, b, b],
                                 [b, b, i, c],
                                 [b | h, b, b, 0],
                                 [0, c, b, b]]
    d = px.difference
    assert d[np.isfinite(d)].tolist() == DIFFS  # row-major, as in the statistics
    assert d[2, 0] == 0.0 and np.isnan(d[1, 2]) and np.isnan(d[1, 3])
    for tol in (0.0, 1.0, 5.0):
        assert np.array_equal(px.mask(tol), compare_arrays(*ISIS, CSM, tolerance=tol,
                                                           saturation=(0.0, 255.0)).mask)
    # Flags OR-ed over a block: the most severe class the block holds.
    flags = np.array([b | c, b | i | c, b, b, 0], np.uint8)
    worst = np.array([0.2, 0.0, -3.0, np.nan, np.nan])
    assert mask_classes(flags, worst, 1.0).tolist() == [3, 4, 2, 1, 0]


def test_tolerance_moves_pixels_between_agree_and_differs():
    c = compare_arrays(*ISIS, CSM, tolerance=5.0, saturation=(0.0, 255.0))
    assert c.stats["frac_within_tolerance"] == 10 / 11
    assert c.stats["mask_counts"]["DN differs"] == 1


def test_saturated_pixels_are_data_not_holes():
    # Without a saturation DN (a Real cube) the Hrs pixel is still coverage, not a DN.
    c = compare_arrays(*ISIS, CSM, saturation=None)
    s = c.stats
    assert s["both_valid"] == 11 and s["compared"] == 10 and s["saturated_without_dn"] == 1
    assert c.mask[2, 0] == 1
    assert saturation_values("UnsignedByte") == (0.0, 255.0)
    assert saturation_values("SignedWord", base=10.0, multiplier=-2.0) == (-65524.0, 65546.0)
    assert saturation_values("Real") is None


def test_without_special_nan_is_no_data():
    values, _ = ISIS
    c = compare_arrays(values, None, values)
    assert c.stats["both_valid"] == 11 and c.stats["identical"] == 1.0


def test_local_sigma_fractions_are_exact():
    # Checkerboard 0/10: the centre window has sigma sqrt(2000/81) = 4.969, the edge
    # windows (6 pixels) sigma 5 exactly, the corners (4 pixels) are too few to count.
    isis = np.array([[0, 10, 0], [10, 0, 10], [0, 10, 0]], np.float32)
    d = np.array([[0, 0.4, 0], [5, 2, 6], [0, 0, 0]], np.float32)
    s = compare_arrays(isis, np.zeros(isis.shape, np.uint8), isis + d).stats["local_sigma"]
    assert (s["window"], s["pixels"]) == ("3x3", 5)
    assert s["frac_within"] == {"0.1": 2 / 5, "0.5": 3 / 5, "1": 4 / 5}
    assert s["median_sigma"] == 5.0


def test_local_sigma_matches_a_direct_computation():
    from csm2map_core.compare.comparison import _local_sigma

    rng = np.random.default_rng(4)
    dn = rng.integers(0, 256, (30, 40)).astype(np.float64)
    valid = rng.random(dn.shape) > 0.3
    sigma, count = _local_sigma(dn, valid)
    for r in range(30):
        for c in range(40):
            win = dn[max(r - 1, 0):r + 2, max(c - 1, 0):c + 2]
            ok = valid[max(r - 1, 0):r + 2, max(c - 1, 0):c + 2]
            assert count[r, c] == ok.sum()
            if ok.any():
                assert sigma[r, c] == pytest.approx(np.std(win[ok]), abs=1e-9)


def test_strips_give_the_answer_of_one_pass(monkeypatch):
    import csm2map_core.compare.comparison as cmp

    rng = np.random.default_rng(7)
    isis = rng.integers(1, 255, (41, 37)).astype(np.float32)
    special = np.where(rng.random(isis.shape) < 0.2, NULL, VALID).astype(np.uint8)
    special[rng.random(isis.shape) < 0.05] = HRS
    isis[special != VALID] = N
    csm = np.where(rng.random(isis.shape) < 0.15, N, isis + rng.normal(0, 2, isis.shape))
    whole = cmp.compare_arrays(isis, special, csm, saturation=(0.0, 255.0))
    monkeypatch.setattr(cmp, "_STRIP_PIXELS", 80)  # two lines per strip
    strips = cmp.compare_arrays(isis, special, csm, saturation=(0.0, 255.0))
    assert np.array_equal(whole.mask, strips.mask)
    for key, value in whole.stats.items():
        if isinstance(value, float):
            assert strips.stats[key] == pytest.approx(value, rel=1e-12), key
        else:
            assert strips.stats[key] == value, key


def test_empty_overlap_gives_none_not_nan():
    c = compare_arrays(np.full((2, 2), N, np.float32), None, np.ones((2, 2), np.float32))
    assert c.stats["csm_only"] == 4 and c.stats["mean"] is None
    assert "n/a" in c.summary()
    json.loads(c.to_json())


def test_shapes_must_agree():
    with pytest.raises(GridError, match=r"\(2, 2\) vs csm2map \(2, 3\)"):
        compare_arrays(np.zeros((2, 2)), None, np.zeros((2, 3)))


def _grid(dx: float = 0.0, dy: float = 0.0, samples: int = 1278, lines: int = 886,
          res: float = RES, **mapping) -> MapGrid:
    ulx = MAPPING["UpperLeftCornerX"] + dx * RES
    uly = MAPPING["UpperLeftCornerY"] - dy * RES
    m = {**MAPPING, "UpperLeftCornerX": ulx, "UpperLeftCornerY": uly,
         "PixelResolution": res, **mapping}
    return MapGrid(None, ulx, uly, res, samples, lines, label=m)


def test_keywords_on_one_side_are_notes_unless_the_crs_differs():
    a = _grid()
    b = _grid(CenterLatitude=0.0)
    m = match_grids(a, b)
    assert m.identical and "CenterLatitude only in csm2map (0.0)" in m.report
    with pytest.raises(GridError, match="CRS .* CenterLatitude only in csm2map"):
        match_grids(_grid_crs(a, "+proj=sinu +R=1564130 +lon_0=171.6"),
                    _grid_crs(b, "+proj=sinu +R=1564130 +lon_0=10"))


def _grid_crs(g: MapGrid, crs: str) -> MapGrid:
    from dataclasses import replace

    return replace(g, file_crs=crs)


def test_tolerance_must_be_a_non_negative_number():
    from csm2map_core.errors import OptionError

    with pytest.raises(OptionError, match="tolerance = -1"):
        compare_arrays(np.zeros((2, 2)), None, np.zeros((2, 2)), tolerance=-1)


def test_identical_grids():
    m = match_grids(_grid(), _grid())
    assert m.identical and m.report.startswith("identical: Sinusoidal EUROPA, 1278x886 px")
    m = match_grids(_grid(), _grid(MinimumLatitude=-20.0, dx=1e-12))
    assert m.identical and "MinimumLatitude" in m.report


def test_whole_pixel_offset_is_compared_on_the_overlap():
    m = match_grids(_grid(), _grid(dx=1, samples=1278, dy=-2, lines=890))
    assert not m.identical
    assert m.report.startswith("differ: ULX differs by 230.754 m = 1.000 px; "
                               "ULY differs by 461.507 m = 2.000 px; "
                               "size 1278x886 vs 1278x890")
    assert "1277x886 px overlap" in m.report
    assert m.isis_window == (slice(0, 886), slice(1, 1278))
    assert m.csm_window == (slice(2, 888), slice(0, 1277))
    assert m.grid.ulx == pytest.approx(MAPPING["UpperLeftCornerX"] + RES, abs=1e-9)
    assert (m.grid.samples, m.grid.lines) == (1277, 886)


@pytest.mark.parametrize("other, message", [
    (_grid(dx=0.5), "ULX differs by 115.377 m = 0.500 px, not a whole number"),
    (_grid(res=RES * 2), "PixelResolution 230.75374211003 vs 461.50748422006"),
    (_grid(CenterLongitude=170.0), "CenterLongitude 171.62265810245 vs 170"),
    (_grid(LatitudeType="Planetographic"), "LatitudeType Planetocentric vs Planetographic"),
    (_grid(dx=2000), "grids do not overlap"),
])
def test_grids_that_cannot_be_compared(other, message):
    with pytest.raises(GridError, match=message):
        match_grids(_grid(), other)


def _write_tif(path, values, grid: MapGrid, sidecar: bool = True,
               crs="+proj=sinu +R=1564130 +lon_0=171.6"):
    """A product as csm2map writes it (float32, NaN nodata, Mapping sidecar)."""
    write_geotiff(path, np.asarray(values, np.float32), transform=grid.transform, crs=crs,
                  mapping=grid.mapping if sidecar else None)


def test_products_and_mask_round_trip(tmp_path):
    grid = _grid(samples=4, lines=4)
    a, b = tmp_path / "isis.tif", tmp_path / "csm.tif"
    isis_dn = np.where(ISIS[1] == HRS, 255.0, ISIS[0])
    _write_tif(a, isis_dn, grid)
    _write_tif(b, CSM, grid)
    c = compare_products(a, b)
    assert c.stats["grid_identical"] and c.stats["both_valid"] == 11
    assert c.stats["mean"] == pytest.approx(13.5 / 11, abs=1e-12)
    out = tmp_path / "mask.tif"
    c.write_mask(out)
    with rasterio.open(out) as ds:
        assert (ds.dtypes[0], ds.nodata, ds.count) == ("uint8", 0.0, 1)
        assert ds.transform.almost_equals(grid.transform, precision=1e-9)
        assert np.array_equal(ds.read(1), c.mask)
        assert ds.colormap(1)[2] == (215, 48, 31, 255)
    assert "UpperLeftCornerX" in out.with_suffix(".pvl").read_text()
    assert not list(tmp_path.glob(".*"))  # no temporaries left
    with pytest.raises(OutputError, match="does not exist"):
        c.write_mask(tmp_path / "missing" / "mask.tif")
    text = c.summary()
    assert "both valid 11 | ISIS only 1 | csm2map only 2 | neither 2" in text


def test_geotiff_without_sidecar_is_compared_by_crs(tmp_path):
    grid = _grid(samples=4, lines=4)
    a, b = tmp_path / "a.tif", tmp_path / "b.tif"
    _write_tif(a, CSM, grid, sidecar=False)
    _write_tif(b, CSM, grid, sidecar=False)
    c = compare_products(a, b)
    assert c.stats["grid_identical"] and c.stats["identical"] == 1.0
    _write_tif(b, CSM, grid, sidecar=False, crs="+proj=sinu +R=1564130 +lon_0=100")
    with pytest.raises(GridError, match="differ in projection: CRS .* no PVL sidecar"):
        compare_products(a, b)


@pytest.fixture(scope="module")
def galileo_map(data_dir):
    from conftest import need

    return need(data_dir / "galileo" / "5165r.map.cub")


def _as_csm2map_geotiff(cube_path, out, crop_first_column=False, sidecar=True):
    """The cube as csm2map would write it: float32, NaN at Null, Hrs as 255, sidecar."""
    product = load_product(cube_path)
    dn = np.where(product.special == HRS, 255.0, product.values)
    grid = product.grid
    if crop_first_column:
        grid = grid.subgrid(0, 1, dn.shape[0], dn.shape[1] - 1)
        dn = dn[:, 1:]
    _write_tif(out, dn, grid, sidecar=sidecar, crs=grid.crs)
    return product.special


def test_galileo_product_against_itself(galileo_map, tmp_path):
    # The count straight from the stored bytes (GDAL, no masking): DN 0 is Null.
    with rasterio.open(galileo_map) as ds:
        stored = ds.read(1, masked=False)
    assert int(np.count_nonzero(stored)) == 902_279
    assert int(np.count_nonzero(stored == 255)) == 289
    tif = tmp_path / "5165r.csm.tif"
    _as_csm2map_geotiff(galileo_map, tif)
    c = compare_products(galileo_map, tif)
    s = c.stats
    assert c.grid_report.startswith("identical: Sinusoidal EUROPA, 1278x886 px")
    assert (s["both_valid"], s["isis_only"], s["csm_only"]) == (902_279, 0, 0)
    assert s["neither"] == 1278 * 886 - 902_279
    assert (s["max_abs"], s["identical"], s["isis_saturated"]) == (0.0, 1.0, 289)
    assert s["local_sigma"]["frac_within"]["0.1"] == 1.0
    assert set(np.unique(c.mask)) == {0, 1}
    mask = tmp_path / "mask.tif"
    c.write_mask(mask)
    with rasterio.open(mask) as ds, rasterio.open(galileo_map) as isis:
        assert ds.transform.almost_equals(isis.transform, precision=1e-6)
        assert ds.crs.to_dict()["proj"] == "sinu"
        assert int(np.count_nonzero(ds.read(1) == 1)) == 902_279
    # And the cube against itself: the same numbers through the cube reader twice.
    s2 = compare_products(galileo_map, galileo_map).stats
    assert (s2["both_valid"], s2["max_abs"]) == (902_279, 0.0)


def test_galileo_classify_pixels_is_compare_arrays(data_dir, galileo_map):
    """On a real csm2map product: the per-pixel classes are csm2map-compare's mask, and
    the worst pixel (ISIS Hrs, counted as 255, against csm2map's 71) has d = -184."""
    from conftest import need

    from csm2map_core.compare.comparison import FLAG_ISIS_SATURATED, classify_pixels
    from csm2map_core.job.pipeline import Projector

    folder = data_dir / "galileo"
    projector = Projector.from_cube(
        need(folder / "5165r.cub"), map_file=galileo_map, matchmap=True,
        kernels=[need(folder / k) for k in ("ssiAddendum005.ti", "pck00008_europa.tpc")])
    csm = projector.as_data(projector.project())
    isis = load_product(galileo_map)
    c = compare_arrays(isis.values, isis.special, csm, saturation=isis.saturation)
    px = classify_pixels(isis.values, isis.special, csm, saturation=isis.saturation)
    assert np.array_equal(px.mask(1.0), c.mask)
    assert int(np.count_nonzero(px.flags & FLAG_ISIS_SATURATED)) == c.stats["isis_saturated"] == 289
    assert np.nanmax(np.abs(px.difference)) == c.stats["max_abs"] == 184.0
    assert (px.difference[854, 873], isis.special[854, 873], csm[854, 873]) == (-184.0, HRS, 71.0)


def test_galileo_offset_by_one_column(galileo_map, tmp_path):
    tif = tmp_path / "5165r.crop.tif"
    special = _as_csm2map_geotiff(galileo_map, tif, crop_first_column=True)
    c = compare_products(galileo_map, tif)
    lost = int(np.count_nonzero(special[:, 0] != NULL))
    assert c.grid_report.startswith("differ: ULX differs by 230.754 m = 1.000 px; "
                                    "size 1278x886 vs 1277x886")
    assert c.stats["both_valid"] == 902_279 - lost
    assert c.stats["isis_valid_outside_overlap"] == lost
    assert c.stats["max_abs"] == 0.0 and c.mask.shape == (886, 1277)
    assert f"ISIS valid pixels outside the overlap: {lost:,}" in c.summary()


def test_galileo_without_sidecar_compares_the_crs(galileo_map, tmp_path):
    tif = tmp_path / "bare.tif"
    _as_csm2map_geotiff(galileo_map, tif, sidecar=False)
    c = compare_products(galileo_map, tif)
    assert c.stats["grid_identical"] and c.stats["both_valid"] == 902_279
    product = load_isis_product(galileo_map)
    grid = product.grid
    assert (grid.samples, grid.lines, grid.resolution) == (1278, 886, RES)
    assert grid.require_projection().name == "Sinusoidal"
    assert int(product.valid.sum()) == 902_279


def test_products_that_cannot_be_read(data_dir, tmp_path):
    from conftest import need

    with pytest.raises(GridError, match="not map-projected"):
        compare_products(need(data_dir / "galileo" / "5165r.cub"), tmp_path / "x.tif")
    with pytest.raises(CubeError, match="file not found"):
        compare_products(tmp_path / "missing.cub", tmp_path / "x.tif")


def test_quantize_stores_csm2map_dns_as_the_isis_cube_does(galileo_map, tmp_path):
    product = load_product(galileo_map)
    ok = product.special == VALID
    # Off by +0.3 DN everywhere: not identical as floats, identical once rounded to 8 bits.
    dn = np.where(product.special == HRS, 255.0, product.values) + np.where(ok, 0.3, 0.0)
    tif = tmp_path / "plus03.tif"
    _write_tif(tif, dn, product.grid, crs=product.grid.crs)
    raw = compare_products(galileo_map, tif).stats
    assert (raw["identical"], raw["frac_within"]["0.5"]) == (289 / 902_279, 1.0)
    # float32 holds DN + 0.3 to within 2**-17 (8e-6) below 256
    assert raw["mean"] == pytest.approx(0.3 * (902_279 - 289) / 902_279, abs=8e-6)
    q = compare_products(galileo_map, tif, quantize=True).stats
    assert (q["both_valid"], q["identical"], q["csm_saturated"]) == (902_279, 1.0, 289)
    assert q["quantized"] == "as UnsignedByte"
