"""Every band with its own geometry, as ISIS's ``Camera::SetBand`` gives it (docs/bands.md).

THEMIS IR (the 10-band thmIR.cub of ISIS's tests): each band's ISD holds the numbers of
ISIS's ThemisIrCamera::SetBand (typed here from ThemisIrCamera.cpp and
ThemisIrDistortionMap.cpp, not from our driver), and band k of a csm2map product equals,
bit for bit, the product of a cube holding band k alone, made as ISIS's ``cubeatt
from=thmIR.cub+k`` makes it (Cube::applyVirtualBandsToLabel: BandBin keywords with one
value per band keep the band's value), projected on the same grid (``matchmap``). LRO WAC
(5 filters, its own NAIF code each) and synthetic cubes: bands that share a geometry share
one ISD; ``cube-info`` says which; ``isistools isd --band K``.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import data_root, need
from pvl.collections import PVLGroup

from csm2map_core.camera import sensor_from_isd
from csm2map_core.cli import main
from csm2map_core.cube import open_cube
from csm2map_core.cube.label_values import LabelGroup
from csm2map_core.cube.writer import TableSpec, write_cube
from csm2map_core.errors import OptionError
from csm2map_core.grid.build import camera_ground_range
from csm2map_core.isd import band_geometry, band_isds, instrument_support, isd_from_cube
from csm2map_core.isd.ephemeris import decode_clock_et
from csm2map_core.shape.models import shape_from_option

# ThemisIrCamera::SetBand and ThemisIrDistortionMap::SetBand (isis/src/odyssey/objs/
# ThemisIrCamera), by instrument band 1 ... 10
TDI_LINE = [8.5, 24.5, 50.5, 76.5, 102.5, 128.5, 154.5, 180.5, 205.5, 231.5]
ALONGTRACK = [-0.076, -0.098, -0.089, -0.022, 0.0, -0.020, -0.005, -0.069, 0.025, 0.0]
SAMPLE_BORESIGHT = [0.021, 0.027, 0.005, 0.005, 0.0, -0.007, -0.012, -0.039, -0.045, 0.0]
X_SCALE = [0.996005, 0.995358, 0.994260, 0.993290, 0.992389, 0.991474, 0.990505, 0.989611,
           0.988653, 0.9877]


def _cubes() -> Path:
    return data_root() / "instruments" / "cubes"


def band_only(src: Path, band: int, dst: Path, **instrument: object) -> Path:
    """The cube ISIS's ``cubeatt from=SRC+band to=DST`` writes: that band's pixels, BandBin
    keywords with one value per band cut to the band's, every other group, NaifKeywords and
    SPICE table as they are (``instrument`` replaces Instrument keywords)."""
    return _rewrite(src, dst, [band], instrument)


def _rewrite(src: Path, dst: Path, bands: list[int], instrument: dict,
             bandbin: dict | None = None) -> Path:
    cube = open_cube(src)
    count = cube.shape[0]
    groups = {}
    for name, group in cube.label["IsisCube"].items():
        if not isinstance(group, LabelGroup):
            continue
        g = PVLGroup(group.items())
        if name == "BandBin":
            for key, value in list(g.items()):
                values = value if isinstance(value, list) else [value]
                if len(values) == count:
                    g[key] = [values[b - 1] for b in bands]
            g.update(bandbin or {})
        if name == "Instrument":
            g.update(instrument)
        groups[name] = g
    tables = [TableSpec(t.name, t.fields, t.keywords)
              for t in map(cube.table, cube.table_names())]
    read = [cube.read(b) for b in bands]
    return write_cube(dst, np.stack([v for v, _ in read]), special=np.stack([c for _, c in read]),
                      pixel_type=cube.pixel_type, base=cube.base, multiplier=cube.multiplier,
                      groups=groups, objects={"NaifKeywords": cube.naif_keywords()},
                      tables=tables)


def _clock_et(isd: dict, count: str) -> float:
    key = next(k for k in isd["naif_keywords"] if k.startswith("CLOCK_ET_") and count in k)
    return decode_clock_et(isd["naif_keywords"][key], "thmIR", key)


# -------------------------------------------------------------------------- THEMIS IR


def test_themis_ir_bands_have_isis_setband_geometry():
    cube = need(_cubes() / "thmIR.cub")
    isds = band_isds(cube)
    assert len(isds) == 10 and len({id(i) for i in isds}) == 10
    clock = _clock_et(isds[0], "698713127")  # SpacecraftClockCount, offset 0, TDI enabled
    rate = 33.2871 / 1000.0  # Duxbury's line rate, SpatialSumming 1
    for band, isd in enumerate(isds, start=1):
        b = band - 1  # FilterNumber = band here
        assert isd == isd_from_cube(cube, band=band)
        assert isd["focal_length_model"]["focal_length"] == 203.9213  # SetFocalLength
        # SetStartTime(etStart + (detectorLine - 0.5) * lineRate / LineScaleFactor)
        assert isd["starting_ephemeris_time"] == pytest.approx(
            clock + (TDI_LINE[b] - 0.5) * rate, abs=1e-9)
        assert isd["line_scan_rate"][0][2] == pytest.approx(rate, rel=1e-15)
        # SetDetectorOrigin(160.5 - empirical, 0): CSM sample origin = that - 0.5
        assert isd["detector_center"] == {"line": 0.0, "sample": pytest.approx(
            160.5 - SAMPLE_BORESIGHT[b] - 0.5, abs=1e-12)}
        # SetDetectorOffset(0, 120.5 - detectorLine + empirical): the detector line
        assert isd["starting_detector_line"] == pytest.approx(
            120.5 - TDI_LINE[b] + ALONGTRACK[b], abs=1e-12)
        d = isd["optical_distortion"]["themisir"]
        assert (d["k"], d["alpha1"], d["alpha2"]) == (X_SCALE[b], 0.00447623, 0.00107556)


def test_themis_ir_band_k_of_the_product_is_the_band_k_cube(tmp_path):
    """Bit for bit, on the same grid (cam2map ``matchmap=yes`` on the 10-band product)."""
    import rasterio

    cube = need(_cubes() / "thmIR.cub")
    common = ["--shape-model", "ellipsoid", "--jobs", "1", "-q"]
    assert main(["csm2map", str(cube), str(tmp_path / "all.tif"), *common]) == 0
    assert main(["csm2map", str(cube), str(tmp_path / "all.cub"), "--format", "isis",
                 *common]) == 0
    with rasterio.open(tmp_path / "all.tif") as product:
        every = product.read()
    differ = 0
    for band in (1, 2, 5, 9, 10):
        single = band_only(cube, band, tmp_path / f"band{band}.cub")
        assert open_cube(single).group("BandBin")["FilterNumber"] == [band]
        assert isd_from_cube(single) == isd_from_cube(cube, band=band)
        out = tmp_path / f"band{band}.tif"
        assert main(["csm2map", str(single), str(out), "--map", str(tmp_path / "all.cub"),
                     "--matchmap", "yes", *common]) == 0
        with rasterio.open(out) as product:
            alone = product.read(1)
        assert alone.shape == every[band - 1].shape
        assert np.array_equal(alone, every[band - 1], equal_nan=True)
        assert np.isfinite(alone).sum() > 20
        differ += not np.array_equal(every[band - 1], every[0], equal_nan=True)
    assert differ == 4  # and the bands' products are not all band 1's


def test_reference_band_aligns_every_band(tmp_path):
    """A ReferenceBand (bands aligned to it): every band is that instrument band, one ISD."""
    cube = need(_cubes() / "thmIR.cub")
    aligned = _rewrite(cube, tmp_path / "aligned.cub", [1, 2, 3], {"ReferenceBand": 4})
    isds = band_isds(aligned)
    assert len(isds) == 3 and isds[0] is isds[1] is isds[2]
    reference = isd_from_cube(cube, band=4)
    assert {k: v for k, v in isds[0].items() if k != "naif_keywords"} == \
        {k: v for k, v in reference.items() if k != "naif_keywords"}
    assert band_geometry(isds) == "all 3 bands share one geometry"


def test_the_same_filter_twice_shares_one_geometry(tmp_path):
    cube = need(_cubes() / "thmIR.cub")
    mixed = _rewrite(cube, tmp_path / "mixed.cub", [3, 7, 3, 7], {})
    isds = band_isds(mixed)
    assert isds[0] is isds[2] and isds[1] is isds[3] and isds[0] is not isds[1]
    assert band_geometry(isds) == "4 bands, 2 geometries: bands 1, 3 | 2, 4"
    support = instrument_support(open_cube(mixed))
    assert support["band_geometry"] == band_geometry(isds)
    # the grid walks both geometries: its range holds each band's
    shape = shape_from_option("ellipsoid", None, sensor_from_isd(isds[0]).triaxial_radii)
    one, two = sensor_from_isd(isds[0]), sensor_from_isd(isds[1])
    both = camera_ground_range(one, shape, other_bands=[two])
    alone = [camera_ground_range(s, shape) for s in (one, two)]
    assert both.minlat == min(a.minlat for a in alone)
    assert both.maxlat == max(a.maxlat for a in alone)
    assert both.minres == min(a.minres for a in alone)
    assert alone[0].minlat != alone[1].minlat


def test_band_independent_camera_shares_one_isd(tmp_path):
    """A line scanner ISIS models the same for every band (Chandrayaan-2 TMC-2), 3 bands."""
    cube = need(_cubes() / "ch2_tmc_ncf_20231030T1757326391_d_img_d18.cub")
    three = _rewrite(cube, tmp_path / "three.cub", [1, 1, 1], {},
                     bandbin={"Center": [675, 675, 675], "Width": [175, 175, 175]})
    isds = band_isds(three)
    assert isds[0] is isds[1] is isds[2]
    assert isds[0] == isd_from_cube(cube)
    support = instrument_support(open_cube(three))
    assert support["band_geometry"] == "all 3 bands share one geometry"
    assert instrument_support(open_cube(cube))["band_geometry"] == "1 band"


# ----------------------------------------------------------------------------- LRO WAC


def test_lro_wac_bands_are_their_filters():
    """LroWideAngleCamera::SetBand: each filter's NAIF code ik - (7 + FILTER_BANDID) gives
    its focal length and boresight, FILTER_OFFSET its first detector line."""
    cube = need(_cubes() / "M1181493219CE.vis.odd.reduced.cub")
    isds = band_isds(cube)
    nk = isds[0]["naif_keywords"]
    centers = [415, 566, 604, 643, 689]  # BandBin Center
    assert open_cube(cube).group("BandBin")["Center"] == centers
    assert len({id(i) for i in isds}) == 5
    for isd, center in zip(isds, centers, strict=True):
        i = [int(v) for v in nk["INS-85621_FILTER_BANDCENTER"]].index(center)
        code = -85621 - (7 + int(nk["INS-85621_FILTER_BANDID"][i]))
        assert isd["focal_length_model"]["focal_length"] == nk[f"INS{code}_FOCAL_LENGTH"]
        assert isd["detector_center"] == {"line": nk[f"INS{code}_BORESIGHT_LINE"] + 0.5,
                                          "sample": nk[f"INS{code}_BORESIGHT_SAMPLE"] + 0.5}
        assert isd["starting_detector_line"] == nk["INS-85621_FILTER_OFFSET"][i]
        assert isd["optical_distortion"]["lrowac"]["coefficients"] == nk[f"INS{code}_OD_K"]
    # ColorOffset 0: the same framelet times for every filter
    assert len({i["starting_ephemeris_time"] for i in isds}) == 1
    assert band_geometry(isds) == "5 bands, each its own geometry (ISIS's camera sets it per band)"


# --------------------------------------------------------------------- the isd command


def test_isd_command_writes_band_k(tmp_path, capsys):
    cube = need(_cubes() / "thmIR.cub")
    out = tmp_path / "band4.json"
    assert main(["isd", str(cube), "--band", "4", "-o", str(out)]) == 0
    assert json.loads(out.read_text()) == json.loads(json.dumps(isd_from_cube(cube, band=4)))
    assert main(["isd", str(cube), "--band", "11", "-o", str(tmp_path / "x.json")]) != 0
    err = capsys.readouterr().err
    assert "band 11" in err and "10 bands" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.json").exists()
    with pytest.raises(OptionError, match="band 0"):
        isd_from_cube(cube, band=0)


def test_one_isd_for_every_band_without_a_driver_band(tmp_path):
    """``--isd`` gives one geometry for every band (the user's ISD): the projector says so."""
    from csm2map_core.job.pipeline import Projector

    cube = need(_cubes() / "thmIR.cub")
    isd = tmp_path / "band1.json"
    isd.write_text(json.dumps(copy.deepcopy(isd_from_cube(cube))))
    given = Projector.from_cube(cube, isd=isd, shape_model="ellipsoid")
    assert given.band_sensors == () and given.sensor_for(7) is given.sensor
    own = Projector.from_cube(cube, shape_model="ellipsoid")
    assert len(own.band_sensors) == 10 and own.sensor_for(1) is own.sensor
    assert own.sensor_for(7).focal.distortion.coeffs[0] == X_SCALE[6]


def test_mvic_framing_band_k_is_its_frame():
    """NewHorizonsMvicFrameCamera::SetBand: band k is the frame taken at BandBin UtcTime[k];
    ISIS declares the camera band independent, so one ISD serves every band (the middle
    band's, csm2map's choice)."""
    from datetime import datetime

    folder = need(data_root() / "instruments" / "mpf_0295610274_0x539_sci")
    label = folder / "mpf_0295610274_0x539_sci_isis.lbl"
    kernels = [folder / k for k in (folder / "kernels.txt").read_text().split()]
    times = [datetime.fromisoformat(str(t)) for t in
             open_cube(label).group("BandBin")["UtcTime"]]
    first = isd_from_cube(label, kernels=kernels, band=1)
    for band in (2, 9):
        isd = isd_from_cube(label, kernels=kernels, band=band)
        assert isd["center_ephemeris_time"] - first["center_ephemeris_time"] == pytest.approx(
            (times[band - 1] - times[0]).total_seconds(), abs=1e-6)
    isds = band_isds(label, kernels=kernels)
    assert len(isds) == 9 and all(i is isds[0] for i in isds)
    assert isds[0]["center_ephemeris_time"] == \
        isd_from_cube(label, kernels=kernels, band=5)["center_ephemeris_time"]


def test_themis_vis_bands_are_their_time_bands(tmp_path):
    """ThemisVisCamera::SetBand on a synthetic 3-band cube of the V46475015EDR label: band
    k starts (FilterNumber - 1) InterframeDelay after the clock count (less the exposure)
    and begins on the filter's row of visBandFirstRow; the band of the label's own filter
    is the label's ISD."""
    folder = need(data_root() / "instruments" / "V46475015EDR")
    label = next(folder.glob("*_isis3.lbl"))
    kernels = [folder / k for k in (folder / "kernels.txt").read_text().split()]
    source = open_cube(label)
    groups = {name: PVLGroup(g.items()) for name, g in source.label["IsisCube"].items()
              if isinstance(g, LabelGroup)}
    # the clock count as the label writes it (a float would lose the tick's trailing 0)
    groups["Instrument"]["SpacecraftClockCount"] = "1023406812.230"
    filters = [5, 3, 1]
    groups["BandBin"] = PVLGroup({"OriginalBand": [1, 2, 3], "Center": [0.86, 0.654, 0.425],
                                  "Width": [0.05, 0.053, 0.05], "FilterNumber": filters,
                                  "BandNumber": filters})
    _, lines, samples = source.shape
    cube = write_cube(tmp_path / "vis3.cub", np.zeros((3, lines, samples), np.float32),
                      pixel_type="UnsignedByte", groups=groups)
    isds = band_isds(cube, kernels=kernels)
    own = isd_from_cube(label, kernels=kernels)
    assert {k: v for k, v in isds[1].items() if k != "naif_keywords"} == \
        {k: v for k, v in own.items() if k != "naif_keywords"}
    first_row = [4, 203, 404, 612, 814]  # ThemisVisCamera: visBandFirstRow, by time band
    for isd, f in zip(isds, filters, strict=True):
        assert isd["starting_detector_line"] == first_row[f - 1]
        assert isd["starting_ephemeris_time"] - own["starting_ephemeris_time"] == \
            pytest.approx((f - 3) * 0.9, abs=1e-7)  # ET ~ 4e8 s: doubles hold 6e-8 s
    assert band_geometry(isds).startswith("3 bands, each its own")
