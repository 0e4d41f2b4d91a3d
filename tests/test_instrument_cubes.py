"""The real spiceinit'd cubes of ``instruments/cubes`` (the table route), end to end.

For every cube: the ISD builds from its attached tables and NaifKeywords, its model
closes image -> ground -> image, ``cube-info`` names the route and the driver, and
``csm2map`` writes a product whose grid is the camera's (resolution, extent) and holds
data. Where ale has an expected ISD for the image, our model is held to it on the
15 x 15 grid (<= 0.05 px) after the documented ISIS corrections (ale's table-route
ISDs carry placeholders: see ``ALE_CASES``); where ISIS's own camera tests give
ground points (OSIRIS-REx TAGCAMS, which ale lacks), to those; where a cube keeps
ISIS's footprint polygon, to that. Every cube of the folder is listed, and ``cube-info``
agrees with ``csm2map`` on each: every one is supported and projects (the push-frame
cubes, LRO WAC and MRO MARCI, have more tests in test_isd_push_frame.py and
test_marci.py; every band's geometry in test_bands.py).
"""

from __future__ import annotations

import copy
import functools
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import data_root, need

from csm2map_core.camera import sensor_from_isd
from csm2map_core.cli import main
from csm2map_core.cube import NULL, open_cube
from csm2map_core.errors import PixelDataMissingError
from csm2map_core.isd import band_isds, instrument_support, isd_from_cube
from csm2map_core.isd.instruments.base import AlphaMap

sys.path.insert(0, str(Path(__file__).resolve().parent))
from instrument_cases import grid_difference, self_consistency


def cubes_dir() -> Path:
    return data_root() / "instruments" / "cubes"


@dataclass(frozen=True)
class Cube:
    """What one cube of ``instruments/cubes`` should give."""

    file: str
    model: str  # "frame" | "line" | "push frame"
    #: image -> ground -> image closure (px): ISIS's fitted inverse pairs (CaSSIS DIST vs
    #: CORR, MOC WA's two field-angle polynomials) close only to their fit
    closure: float = 1e-6
    #: grid points that reach the body (off-limb images see less)
    on_body: int = 225
    #: text kernels the cube's NaifKeywords lack (paths below instruments/)
    kernels: tuple[str, ...] = ()


CUBES = [
    Cube("EN1072174528M.cub", "frame"),
    Cube("EN1072174528M_spiceinit.lbl", "frame"),
    # ISIS's offBodyImage test cube: part of the crop looks past the limb
    Cube("EW0131773041G.cal.crop.cub", "frame", on_body=120),
    Cube("20190425T211232S312_map_iofL2pan-crop.cub", "frame"),
    Cube("20200303T213031S138_ncm_L0-reduced.cub", "frame"),
    Cube("20201020T214241S004_nft_L0-reduced.cub", "frame"),
    *(Cube(f"CAS-MCO-2016-11-22T16.16.{t}-B1{c}.cub", "frame", closure=0.02)
      for t, c in (("10.833-BLU-03000", "_crop"), ("10.833-NIR-02000", "_crop"),
                   ("10.833-PAN-00000", "_crop"), ("10.833-RED-01000", "_crop"),
                   ("16.833-BLU-03006", ""), ("16.833-NIR-02006", "_crop"),
                   ("16.833-PAN-00006", "_crop"))),
    Cube("stitched-spice-2016-11-26T22-50-27.381_crop.cub", "frame", closure=0.02),
    Cube("ch2_tmc_ncf_20231030T1757326391_d_img_d18.cub", "line"),
    # spiceinit wrote no BORESIGHT_SAMPLE / ALONGTRACK_OFFSET (ISIS's MocWideAngleCamera
    # has them as constants); the IAK of ale's test data holds them
    # MocWideAngleDistortionMap's fitted inverse (p_icoefs) against its forward map
    Cube("mocImage.cub", "line", closure=0.03, kernels=("ab102401/kernels/mocAddendum004.ti",)),
    Cube("thmIR.cub", "line"),
    Cube("I52634011RDR_crop.cub", "line"),
    *(Cube(f, "frame") for f in ("f004a47.cub", "f004b65.cub", "f704b28.cub", "f735a00.cub",
                                 "F704b51.lev1_slo_crop.cub", "F857a32.lev1_slo_crop.cub")),
    Cube("N1702360370_1_isis3.lbl", "frame"),
    # LRO WAC's push-frame driver has more tests in test_isd_push_frame.py
    Cube("M1181493219CE.vis.odd.reduced.cub", "push frame"),
    Cube("K14_059003_3475_MA_00N112W_cropped.cub", "push frame"),
    Cube("P12_005901_3391_MA_00N096W_cropped.cub", "push frame"),
]
BUILT = CUBES
#: usgscsm's name_model and cube-info's word for each kind of model
MODELS = {"frame": ("USGS_ASTRO_FRAME_SENSOR_MODEL", "frame"),
          "line": ("USGS_ASTRO_LINE_SCANNER_SENSOR_MODEL", "line scanner"),
          "push frame": ("USGS_ASTRO_PUSH_FRAME_SENSOR_MODEL", "push frame")}


def _path(cube: Cube) -> Path:
    return need(cubes_dir() / cube.file)


def _kernels(cube: Cube) -> list[Path]:
    return [need(data_root() / "instruments" / k) for k in cube.kernels]


@functools.cache
def _built(cube: Cube) -> dict[str, Any]:
    return isd_from_cube(_path(cube), kernels=_kernels(cube) or None)


def _isd(cube: Cube) -> dict[str, Any]:
    """Our ISD of the cube (a copy: the build is shared by the tests of a cube)."""
    return copy.deepcopy(_built(cube))


@pytest.mark.parametrize("cube", BUILT, ids=lambda c: c.file)
def test_isd_builds_and_its_model_closes(cube):
    isd = _isd(cube)
    assert isd["name_model"] == MODELS[cube.model][0]
    model = sensor_from_isd(isd)
    line, sample = np.meshgrid(np.linspace(0, isd["image_lines"], 15),
                               np.linspace(0, isd["image_samples"], 15), indexing="ij")
    hit = np.isfinite(model.image_to_ground(line.ravel(), sample.ravel(), 0.0)[:, 0])
    assert hit.sum() == cube.on_body
    assert self_consistency(isd) <= cube.closure


@pytest.mark.parametrize("cube", CUBES, ids=lambda c: c.file)
def test_cube_info_names_route_and_support(cube):
    support = instrument_support(open_cube(_path(cube)))
    assert support["isd_route"] == "tables"
    assert not support["instrument_support"].startswith("unsupported")
    if cube.kernels:  # without the kernel the cube lacks, cube-info says which and how
        assert support["isd"].startswith("fails: ") and "--kernel" in support["isd"]
    else:
        assert support["isd"] == f"builds ({MODELS[cube.model][1]})"


def test_every_cube_of_the_folder_is_listed():
    folder = need(cubes_dir())
    files = {p.name for p in folder.iterdir() if p.suffix in (".cub", ".lbl")}
    assert files == {c.file for c in CUBES}


# ------------------------------------------------------------------ against ale's ISDs


# ale's ISDs against ISIS: each correction takes its values from the expected ISD itself
# (its naif_keywords hold the IK / IAK values ale read) or from ISIS's camera class, never
# from our drivers, so that it cannot hide a bug of ours.


def _nk(expected: dict[str, Any], key: str) -> Any:
    return expected["naif_keywords"][key]


def _mdis_nac_isis(expected: dict[str, Any], alpha: float) -> dict[str, Any]:
    """ale's table-route MDIS NAC ISD (IsisSpice: INS_FOCAL_LENGTH, the boresight as the
    centre, summing 1, no distortion, the AlphaCube ignored) -> ISIS MdisCamera: the
    stored TempDependentFocalLength (computeFocalLength), detector origin BORESIGHT as
    an ISIS pixel (CameraFocalPlaneMap::SetDetectorOrigin: CSM = that - 0.5), summing 2
    for FpuBinningMode 1 times the AlphaCube's scale (CameraDetectorMap, AlphaCube),
    TaylorCameraDistortionMap::SetDistortion with OD_T_X/Y (usgscsm ``transverse``)."""
    return {
        "focal_length_model": {"focal_length": _nk(expected, "TempDependentFocalLength")},
        "detector_center": {"line": _nk(expected, "INS-236820_BORESIGHT_LINE") - 0.5,
                            "sample": _nk(expected, "INS-236820_BORESIGHT_SAMPLE") - 0.5},
        "detector_sample_summing": 2.0 * alpha,
        "detector_line_summing": 2.0 * alpha,
        "optical_distortion": {"transverse": {"x": _nk(expected, "INS-236820_OD_T_X"),
                                              "y": _nk(expected, "INS-236820_OD_T_Y")}},
    }


def _moc_wa_isis(expected: dict[str, Any]) -> dict[str, Any]:
    """ale's MOC WA ISD (kernel route, the whole 640 x 768 image; mocImage.cub is its
    top-left 20 x 20 crop) -> ISIS MocWideAngleCamera: red detector origin
    BORESIGHT_SAMPLE 1674.65 (CSM - 0.5) and along-track offset 6.7785 (the IAK's, as
    ISIS's constructor sets them; LineScanCameraDetectorMap puts the detector line at
    the offset), CrosstrackSumming 4 and DowntrackSumming 4, starting detector
    FirstLineSample 673 (CSM 672, CameraDetectorMap::Compute), 0.4 s per line
    (MocLabels::Compute: LineExposureDuration x DowntrackSumming; ale's rate is 0.1 over
    a 307.2 s image), and MocWideAngleDistortionMap's field-angle polynomial (red) with
    its fitted inverse instead of ale's radial [0, -0.007, 0.007]."""
    start = expected["starting_ephemeris_time"]
    return {
        "detector_center": {"line": 0.0,
                            "sample": _nk(expected, "INS-94032_BORESIGHT_SAMPLE") - 0.5},
        "starting_detector_line": _nk(expected, "INS-94032_ALONGTRACK_OFFSET"),
        "detector_sample_summing": 4.0,
        "detector_line_summing": 4.0,
        "starting_detector_sample": 672.0,
        "line_scan_rate": [[0.5, start - expected["center_ephemeris_time"], 0.4]],
        "optical_distortion": {"mocwa": {
            "coefficients": [0.9993258, 0.4655529, -0.1548756, 1.827967, -3.057435, 2.226331],
            "y_scale": 1.0,
            "inverse_coefficients": [0.9995458, -0.4237090, 0.2810857, -0.1697522,
                                     0.068131536, -0.012665644]}},
    }


def _cassini_isis(expected: dict[str, Any]) -> dict[str, Any]:
    """ale's table-route Cassini ISS ISD -> ISIS IssNACamera: detector origin BORESIGHT
    as an ISIS pixel (CameraFocalPlaneMap::SetDetectorOrigin: CSM = that - 0.5),
    RadialDistortionMap with INS-82360_K1 (u = d (1 + K1 r^2): usgscsm radial
    [0, -K1, 0]); ale has no distortion."""
    return {
        "detector_center": {"line": _nk(expected, "INS-82360_BORESIGHT_LINE") - 0.5,
                            "sample": _nk(expected, "INS-82360_BORESIGHT_SAMPLE") - 0.5},
        "optical_distortion": {"radial": {"coefficients": [
            0.0, -_nk(expected, "INS-82360_K1"), 0.0]}},
    }


@dataclass(frozen=True)
class AleCase:
    cube: str
    expected: str
    isis: Any  # expected ISD -> the ISIS values of the keys ale gets wrong
    crop: tuple[int, int] | None = None  # our image is this top-left part of ale's
    raw_px: float = 0.05  # ale's ISD as it is is worse than this


ALE_CASES = [
    AleCase("EN1072174528M.cub", "EN1072174528M.expected_isd.json",
            lambda e: _mdis_nac_isis(e, 512.0)),
    AleCase("EN1072174528M_spiceinit.lbl", "EN1072174528M_spiceinit.expected_isd.json",
            lambda e: {**_mdis_nac_isis(e, 1.0), "image_lines": 512, "image_samples": 512}),
    AleCase("mocImage.cub", "mocImage.expected_isd.json", _moc_wa_isis, crop=(20, 20)),
    AleCase("N1702360370_1_isis3.lbl", "N1702360370_1_isis3.expected_isd.json", _cassini_isis),
]


def _same(a: Any, b: Any) -> bool:
    """Equal structure, numbers equal to 1e-12 (relative)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, int | float) and isinstance(b, int | float):
        return math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-12)
    return a == b


def _as_crop(isd: dict[str, Any], crop: tuple[int, int] | None) -> dict[str, Any]:
    if crop is not None:
        isd = {**isd, "image_lines": crop[0], "image_samples": crop[1]}
    return isd


@pytest.mark.parametrize("case", ALE_CASES, ids=lambda c: c.cube)
def test_model_matches_ales_isd_with_isis_corrections(case):
    ours = _isd(next(c for c in CUBES if c.file == case.cube))
    expected = json.loads(need(cubes_dir() / case.expected).read_text())
    isis = case.isis(expected)
    for key, value in isis.items():  # our ISD holds ISIS's values
        if key == "line_scan_rate":  # relative to the centre: compare start and rate
            assert ours[key][0][2] == pytest.approx(value[0][2], rel=1e-12)
            assert ours["starting_ephemeris_time"] == expected["starting_ephemeris_time"]
        elif key not in ("image_lines", "image_samples"):
            assert _same(ours[key], value), key
    raw = grid_difference(_as_crop(expected, case.crop), ours)
    fixed = grid_difference(_as_crop({**expected, **isis}, case.crop), ours)
    assert not raw.worst() <= case.raw_px  # ale's placeholders matter
    assert fixed.on_body == 225 and fixed.worst() <= 0.05


def test_mdis_nac_tables_agree_with_ales_kernel_isd():
    """Route agreement for one image: our table ISD of the 512 x 512 cube against ale's
    kernel-route ISD (times identical; positions 1.7 cm apart, MANIFEST)."""
    ours = isd_from_cube(need(cubes_dir() / "EN1072174528M_spiceinit.lbl"))
    kernel_isd = json.loads(need(data_root() / "instruments" / "EN1072174528M" /
                                 "expected_isd.json").read_text())
    assert grid_difference(kernel_isd, ours).worst() <= 0.05


# ------------------------------------------------------------- ISIS's own camera tests


#: isis/tests/OsirisRexTagcamsCameraTests.cpp (UnitTestOsirisRexTagCamsNAVCam / NFTCam):
#: ISIS (sample, line) -> universal latitude / longitude (deg), tolerance 1e-4 deg there.
TAGCAMS = {
    "20200303T213031S138_ncm_L0-reduced.cub": [
        ((129.5, 97.0), 49.7487786981275, 43.7549667753273),
        ((1.0, 1.0), 18.614472228664749, 30.4388285538537),
        ((259.0, 1.0), 36.692323846663946, 81.774178147101267),
        ((1.0, 194.0), 44.70914449416866, 1.6058653718226457),
        ((259.0, 194.0), 71.210706457717208, 82.189907756214126)],
    "20201020T214241S004_nft_L0-reduced.cub": [
        ((129.5, 97.0), 53.7314045659365, 45.4736806050086),
        ((1.0, 1.0), 53.74996008837919, 44.87991851142592),
        ((259.0, 1.0), 53.45070519515528, 45.595734037697831),
        ((1.0, 194.0), 54.251546951663194, 45.249110941406045),
        ((259.0, 194.0), 53.714109526681277, 46.006871961761462)],
}


@pytest.mark.parametrize("file", sorted(TAGCAMS))
def test_tagcams_matches_isis_camera_tests(file):
    model = sensor_from_isd(isd_from_cube(need(cubes_dir() / file)))
    for (sample, line), lat, lon in TAGCAMS[file]:
        # ISIS intersects Bennu's triaxial ellipsoid (ShapeModel none); ISIS = CSM + 0.5
        ground = model.image_to_ground(line - 0.5, sample - 0.5, 0.0, ellipsoid="triaxial")
        x, y, z = ground[0]
        assert math.degrees(math.atan2(z, math.hypot(x, y))) == pytest.approx(lat, abs=1e-6)
        assert math.degrees(math.atan2(y, x)) % 360.0 == pytest.approx(lon, abs=1e-6)
        back = model.ground_to_image(ground)[0] + 0.5
        assert back == pytest.approx([line, sample], abs=1e-6)


# ------------------------------------------------------------- ISIS footprint polygons


#: crop -> how far (px) its first pixel centre may lie from ISIS's outline. THEMIS: 1.
#: Viking: ISIS's VikingCamera applies the reseau distortion measured on each image
#: (ReseauDistortionMap with the label's Reseaus group, a warp no usgscsm ISD holds; ale
#: drops it too), so the corner moves by several pixels (measured 6.7 and 5.4 px).
FOOTPRINTS = {"I52634011RDR_crop.cub": 1.0, "F704b51.lev1_slo_crop.cub": 8.0,
              "F857a32.lev1_slo_crop.cub": 8.0}


@pytest.mark.parametrize("cube", [c for c in CUBES if c.file in FOOTPRINTS],
                         ids=lambda c: c.file)
def test_model_meets_isis_footprint(cube):
    """These 5 x 5 crops start at their parent's first pixel and keep the parent's
    footprintinit polygon: the first pixel centre lies on its outline (within
    :data:`FOOTPRINTS` pixels), the crop's centre inside it."""
    import shapely.geometry

    footprint = open_cube(_path(cube)).footprint()
    isd = _isd(cube)
    model = sensor_from_isd(isd)
    radius = float(np.mean(isd["naif_keywords"][f"BODY{isd['naif_keywords']['BODY_CODE']}"
                                                "_RADII"])) * 1000.0
    res = float(np.mean(model.ground_resolution(0.5, 0.5, ellipsoid="triaxial")))
    ground = model.image_to_ground([0.5, isd["image_lines"] / 2],
                                   [0.5, isd["image_samples"] / 2], 0.0, ellipsoid="triaxial")
    lat = np.degrees(np.arctan2(ground[:, 2], np.hypot(ground[:, 0], ground[:, 1])))
    lon = np.degrees(np.arctan2(ground[:, 1], ground[:, 0])) % 360.0
    corner = shapely.geometry.Point(lon[0], lat[0])
    # degrees on the outline -> metres: longitudes shrink with cos(latitude)
    dlon, dlat = (np.array(footprint.boundary.interpolate(footprint.boundary.project(corner))
                           .coords[0]) - (lon[0], lat[0]))
    distance = math.radians(math.hypot(dlon * math.cos(math.radians(lat[0])), dlat)) * radius
    assert distance <= FOOTPRINTS[cube.file] * res
    assert footprint.contains(shapely.geometry.Point(lon[1], lat[1]))


# ------------------------------------------------------------------- csm2map end to end


def _resolution_bounds(model: Any, lines: int, samples: int,
                       summing_scale: tuple[float, float] = (1.0, 1.0)
                       ) -> tuple[float, float]:
    """(finest anywhere, finest on the edges) of (line res + sample res) / 2 (m): ISIS's
    Camera::GroundRangeResolution walks the pixel edges of the image's outline, plus the
    sub-spacecraft point when the image sees it, so its answer lies in between. ISIS's
    resolutions are the detector's times the instrument's summing: a reduced cube's
    pixel sizes are divided by ``summing_scale`` (the AlphaCube's (line, sample) scale;
    docs/seams_poles_crops.md)."""
    line = np.r_[np.zeros(samples + 1), np.full(samples + 1, lines),
                 np.arange(lines + 1), np.arange(lines + 1)].astype(float)
    sample = np.r_[np.arange(samples + 1), np.arange(samples + 1),
                   np.zeros(lines + 1), np.full(lines + 1, samples)].astype(float)
    inner_l, inner_s = np.meshgrid(np.linspace(0, lines, 41), np.linspace(0, samples, 41))
    line = np.r_[line, inner_l.ravel()]
    sample = np.r_[sample, inner_s.ravel()]
    line_res, sample_res = model.ground_resolution(line, sample, ellipsoid="triaxial")
    res = (line_res / summing_scale[0] + sample_res / summing_scale[1]) / 2.0
    edges = 2 * (samples + 1) + 2 * (lines + 1)
    return float(np.nanmin(res)), float(np.nanmin(res[:edges]))


def _footprint_area(model: Any, wkt: str, lines: int, samples: int) -> float | None:
    """Map-plane area (m^2) of the image outline, or None when part of it is off-body."""
    import shapely.geometry
    from pyproj import CRS, Transformer

    crs = CRS.from_wkt(wkt)

    t = np.linspace(0.0, 1.0, 33)
    line = np.concatenate([0 * t, t * lines, 0 * t + lines, (1 - t) * lines])
    sample = np.concatenate([t * samples, 0 * t + samples, (1 - t) * samples, 0 * t])
    ground = model.image_to_ground(line, sample, 0.0, ellipsoid="triaxial")
    if np.isnan(ground).any():
        return None
    to_map = Transformer.from_crs(CRS.from_dict({"proj": "geocent", **_sphere(crs)}), crs,
                                  always_xy=True)
    x, y, _ = to_map.transform(ground[:, 0], ground[:, 1], ground[:, 2])
    return shapely.geometry.Polygon(np.c_[x, y]).area


def _sphere(crs: Any) -> dict[str, float]:
    ellipsoid = crs.ellipsoid
    return {"a": ellipsoid.semi_major_metre, "b": ellipsoid.semi_minor_metre}


@pytest.mark.parametrize("cube", BUILT, ids=lambda c: c.file)
def test_csm2map_end_to_end(cube, tmp_path, capsys):
    import rasterio

    isd = _isd(cube)
    # cube-info calls it supported (test_cube_info_names_route_and_support): so it projects
    assert not instrument_support(open_cube(_path(cube)))["instrument_support"].startswith(
        "unsupported")
    out = tmp_path / "out.tif"
    call = ["csm2map", str(_path(cube)), str(out), "--shape-model", "ellipsoid", "--jobs", "1",
            "-q", *(f"--kernel={k}" for k in _kernels(cube))]
    if open_cube(_path(cube)).pixel_state == "absent":  # the Cassini label without pixels
        assert main(call) == 1 and "label only, no pixel data" in capsys.readouterr().err
        assert not out.exists()
        return
    assert main(call) == 0
    model = sensor_from_isd(isd)
    lines, samples = isd["image_lines"], isd["image_samples"]
    alpha = AlphaMap.from_values(open_cube(_path(cube)).alpha_cube())
    scale = {"frame": (alpha.line_scale, alpha.sample_scale),
             "linescan": (1.0, alpha.sample_scale),
             "pushframe": (1.0, alpha.sample_scale)}[model.kind]
    # every band's geometry counts (ISIS's walk goes through the bands of a band-dependent
    # camera): the finest of them
    bands = {id(b): b for b in band_isds(_path(cube), kernels=_kernels(cube) or None)}
    bounds = [_resolution_bounds(sensor_from_isd(b), lines, samples, scale)
              for b in bands.values()]
    finest, edge_finest = min(b[0] for b in bounds), min(b[1] for b in bounds)
    with rasterio.open(out) as product:
        res = product.transform.a
        valid = product.read(1, masked=True).count()
        area = _footprint_area(model, product.crs.to_wkt(), isd["image_lines"],
                               isd["image_samples"])
        shape = (product.height, product.width)
    # PIXRES=CAMERA: the finest resolution ISIS's camera walk finds
    assert 0.99 * finest <= res <= 1.01 * edge_finest
    if lines * samples == 1:
        # ale's 1 x 1 reductions of whole images: the one pixel is Null; the grid is at
        # the instrument's resolution over the whole image, as ISIS's
        assert valid == 0
        assert max(shape) >= 0.5 * min(alpha.line_scale, alpha.sample_scale)
        return
    null = open_cube(_path(cube)).read()[1] == NULL
    if null.all():
        assert valid == 0  # the stitched CaSSIS crop lies outside the framelets: all Null
        return
    assert valid > 0
    if area is not None and valid > 400:  # the product covers the image's ground outline
        if null.mean() < 0.05:
            assert valid * res * res == pytest.approx(area, rel=0.1)
        else:  # Null framelets (LRO WAC's odd/even cubes) leave gaps inside the outline
            assert valid * res * res < 1.1 * (1 - null.mean()) * area


# ------------------------------------------------------------ label-only with .tbl tables


CASSINI = "N1702360370_1_isis3.lbl"
SPICE = ("InstrumentPointing", "InstrumentPosition", "BodyRotation", "SunPosition")


def test_label_only_cassini_reads_its_tables_from_tbl_files(tmp_path, capsys):
    from csm2map_core.cube.tables import read_table_file
    from csm2map_core.isd.spice_tables import (
        position_isd,
        read_position_table,
        read_rotation_table,
        rotation_isd,
    )

    label = need(cubes_dir() / CASSINI)
    expected = json.loads(need(cubes_dir() / "N1702360370_1_isis3.expected_isd.json").read_text())
    cube = open_cube(label)
    assert cube.pixel_state == "absent"
    with pytest.raises(PixelDataMissingError, match="label only"):
        cube.read()
    # the beside-the-label .tbl files, as ale's test reads them
    pointing = rotation_isd(read_rotation_table(cube.table("InstrumentPointing"),
                                                "InstrumentPointing", default_frame=-82360),
                            always_constant=True)
    assert pointing["quaternions"] == expected["instrument_pointing"]["quaternions"]
    assert pointing["constant_frames"] == expected["instrument_pointing"]["constant_frames"]
    position = position_isd(read_position_table(cube.table("InstrumentPosition"),
                                                "InstrumentPosition"))
    assert np.allclose(position["positions"], expected["instrument_position"]["positions"],
                       rtol=0, atol=1e-9)
    assert rotation_isd(read_rotation_table(cube.table("BodyRotation"), "BodyRotation")
                        )["quaternions"] == expected["body_rotation"]["quaternions"]
    table = read_table_file(cubes_dir() / "N1702360370_1_SunPosition.tbl")
    assert table.name == "SunPosition" and table.records == 1
    # cube-info: no pixels, tables readable, route tables
    assert main(["cube-info", str(label), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["pixels"] == "absent" and info["isd_route"] == "tables"
    # a copy of the label alone: its tables must be named with --table NAME=FILE
    alone = tmp_path / "alone.lbl"
    alone.write_bytes(label.read_bytes())
    with pytest.raises(Exception, match="--table InstrumentPointing=FILE"):
        open_cube(alone).table("InstrumentPointing")
    files = {name: cubes_dir() / f"N1702360370_1_{name}.tbl" for name in SPICE}
    given = open_cube(alone, table_files=files)
    assert given.table("InstrumentPointing").records == 1
    args = [f"--table={name}={path}" for name, path in files.items()]
    isd = isd_from_cube(label)
    assert main(["isd", str(alone), "-o", str(tmp_path / "isd.json"), *args]) == 0
    assert json.loads((tmp_path / "isd.json").read_text())["instrument_pointing"] == \
        isd["instrument_pointing"]


def test_table_option_needs_name_and_file():
    from csm2map_core.cli.isd_cmd import table_files
    from csm2map_core.errors import OptionError

    assert table_files(["BodyRotation=a.tbl"]) == {"BodyRotation": "a.tbl"}
    with pytest.raises(OptionError, match="NAME=FILE"):
        table_files(["BodyRotation"])
