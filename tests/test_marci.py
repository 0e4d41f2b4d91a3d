"""MRO MARCI (push frame) against ISIS's MarciCamera and MarciDistortionMap.

The two cubes of ISIS's marcical test (10 x 10 x 5 summed by 2, 50 x 2 x 5 unsummed, both
cropped from their parents, DataFlipped, even cubes): each band's ISD against the numbers
MarciCamera takes from the label and its own tables (typed here from MarciCamera.cpp,
not from our driver): the filter's first detector line, its framelet offset, the
detector origin, ISIS's framelet times (PushFrameCameraDetectorMap::SetFramelet) at every
image line, and which framelets hold data, checked against the cubes' own pixels; ground
points come back in those framelets. The distortion against MarciDistortionMap's
formulas, the inverse against ISIS's own Newton iteration written out here. A crop that
starts inside a framelet (MARCI, and LRO WAC's table cube) against its parent. The
cubes' build, closure, cube-info and csm2map end to end are in
tests/test_instrument_cubes.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import data_root, need
from instrument_cases import self_consistency

from csm2map_core.camera import sensor_from_isd
from csm2map_core.camera.distortion import distortion_from_isd
from csm2map_core.camera.isd_access import IsdReader
from csm2map_core.cube import NULL, open_cube
from csm2map_core.isd import band_isds, instrument_support
from csm2map_core.isd.ephemeris import decode_clock_et

CUBES = ["K14_059003_3475_MA_00N112W_cropped.cub", "P12_005901_3391_MA_00N096W_cropped.cub"]
# MarciCamera.cpp: filterToDetectorOffset, filterToFrameletOffset (x ColorOffset, negated
# when DataFlipped), filterToFilterNumbers
FIRST_LINE = {"BLUE": 709, "GREEN": 734, "ORANGE": 760, "RED": 786, "NIR": 811}
OFFSET = {"NIR": 0, "RED": 1, "ORANGE": 2, "GREEN": 3, "BLUE": 4}
FILTER = {"BLUE": 0, "GREEN": 1, "ORANGE": 2, "RED": 3, "NIR": 4}
K = [0.997322, 2.84786e-06, -6.67752e-12, 1.43076e-16]  # INS-74410_DISTORTION_COEFFS
PITCH = 0.009  # INS-74410_PIXEL_SIZE


def _cube(name: str):
    return need(data_root() / "instruments" / "cubes" / name)


@pytest.mark.parametrize("name", CUBES)
def test_marci_bands_follow_marci_camera(name):
    path = _cube(name)
    cube = open_cube(path)
    inst, alpha = cube.group("Instrument"), cube.alpha_cube()
    filters = cube.group("BandBin")["FilterName"]
    isds = band_isds(path)
    assert len({id(i) for i in isds}) == 5
    summing = int(inst["SummingMode"])
    height = 16 // summing  # framelet lines in the cube
    nk = isds[0]["naif_keywords"]
    key = next(k for k in nk if k.startswith("CLOCK_ET_-74_"))
    # MarciCamera: p_etStart = et(SpacecraftClockCount) - (ExposureDuration / 1000) / 2
    start = decode_clock_et(nk[key], name, key) - inst["ExposureDuration"] / 1000.0 / 2.0
    framelets = alpha["AlphaLines"] // height  # ParentLines / (16 / sumMode)
    assert inst["DataFlipped"] == 1 and inst["Framelets"] == "Even"
    _, lines, _ = cube.shape
    for band, (isd, name_) in enumerate(zip(isds, filters, strict=True), start=1):
        assert isd["starting_detector_line"] == FIRST_LINE[name_]
        # SetDetectorOrigin(512.5, 760 + 8.5) for -74410; CSM = ISIS - 0.5
        assert isd["detector_center"] == {"line": 768.0, "sample": 512.0}
        assert isd["focal_length_model"]["focal_length"] == nk["INS-74410_FOCAL_LENGTH"]
        assert isd["focal2pixel_samples"] == nk["INS-74400_ITRANSS"]
        assert isd["focal2pixel_lines"] == nk["INS-74400_ITRANSL"]
        assert isd["detector_sample_summing"] == isd["detector_line_summing"] == summing
        # the crop's first sample: parent sample AlphaStartingSample + 0.5, summed
        assert isd["starting_detector_sample"] == (alpha["AlphaStartingSample"] - 0.5) * summing
        assert not isd["framelets_flipped"] and isd["framelet_order_reversed"]
        assert isd["optical_distortion"]["marci"]["filter"] == FILTER[name_]
        model = sensor_from_isd(isd)
        offset = -OFFSET[name_] * inst["ColorOffset"]  # DataFlipped
        for line in np.arange(lines) + 0.5:  # CSM line centres
            parent = alpha["AlphaStartingLine"] + line  # ISIS parent line of the centre
            f = int((parent - 0.5) / height) + 1  # SetParent's 1-based framelet
            # SetFramelet, order reversed: etStart + (nframelets - (f - offset)) * rate
            isis = start + (framelets - (f - offset)) * inst["InterframeDelay"]
            assert model.line_time(line) == pytest.approx(isis, abs=1e-6), (band, line)
            # PushFrameCameraGroundMap (even, reversed): ISIS's framelets with data are the
            # odd ones; the cube's pixels say the same
            has_data = (cube.read(band)[1][int(line)] != NULL).any()
            assert has_data == (f % 2 == 1), (band, line)
            k = (line + isd["framelet_line_offset"]) // height  # the ISD's framelet
            assert has_data == (k % 2 == isd["framelet_parity"]), (band, line)
        assert self_consistency(isd) <= 1e-6
    assert instrument_support(cube)["band_geometry"].startswith("5 bands, each its own")


def _isis_remove(x, y):
    """MarciDistortionMap::SetFocalPlane, written out."""
    px, py = x / PITCH, y / PITCH
    r2 = px * px + py * py
    if r2 <= 1e-3:
        return x, y
    g = K[0] + r2 * K[1] + r2 * r2 * K[2] + r2 ** 3 * K[3]
    return px * g * PITCH, py * g * PITCH


def _isis_apply(ux, uy, filt):
    """MarciDistortionMap::SetUndistortedFocalPlane with GuessDx, written out."""
    upx, upy = ux / PITCH, uy / PITCH
    if abs(upx) < 1:
        guess = upx
    else:
        guess = {0: 1.4101 * math.log(abs(upx)), 1: 1.1039 * math.log(abs(upx)),
                 2: 0.8963 * math.log(abs(upx)) + 2.1644, 3: 1.1039 * math.log(abs(upx)),
                 4: 1.4101 * math.log(abs(upx))}[filt]
    ru = math.hypot(upx, upy)
    if ru <= 1e-6:
        return ux, uy
    rd, delta, it = math.hypot(guess, upy), 1.0, 0
    while abs(delta) > 1e-9:
        assert abs(delta) <= 1e30 and it <= 50
        f = K[0] + rd ** 2 * K[1] + rd ** 4 * K[2] + rd ** 6 * K[3] - ru / rd
        df = 2 * K[1] * rd + 4 * K[2] * rd ** 3 + 6 * K[3] * rd ** 5 + ru / rd ** 2
        delta = f / df
        rd -= delta
        it += 1
    return upx * rd / ru * PITCH, upy * rd / ru * PITCH


@pytest.mark.parametrize("filt", range(5))
def test_marci_distortion_is_marci_distortion_map(filt):
    isd = {"optical_distortion": {"marci": {"coefficients": K, "pixel_pitch": PITCH,
                                            "filter": filt}}}
    model = distortion_from_isd(IsdReader(isd))
    # the detector, 1024 x 1024 pixels about the origin, and the central identity disc
    x, y = np.meshgrid(np.linspace(-512, 512, 33) * PITCH, np.linspace(-512, 512, 33) * PITCH)
    x = np.r_[x.ravel(), 0.01 * PITCH, 0.02 * PITCH, 0.0]
    y = np.r_[y.ravel(), 0.0, 0.02 * PITCH, 0.0]
    ux, uy = model.remove(x, y, 3.92)
    expected = np.array([_isis_remove(a, b) for a, b in zip(x, y, strict=True)])
    assert np.max(np.abs(np.c_[ux, uy] - expected)) / PITCH <= 1e-9
    assert np.max(np.hypot(ux, uy)) / PITCH > 1900.0  # the fisheye: 512 px -> ~2000 px
    dx, dy = model.apply(ux, uy, 3.92)
    isis = np.array([_isis_apply(a, b, filt) for a, b in zip(ux, uy, strict=True)])
    assert np.max(np.abs(np.c_[dx, dy] - isis)) / PITCH <= 1e-9
    far = np.hypot(ux, uy) > 0.1 * PITCH  # outside the two identity discs, which differ
    assert np.max(np.hypot(dx - x, dy - y)[far]) / PITCH <= 1e-9


def _crop(src, first: int, lines: int, dst):
    """ISIS's ``crop line=first+1 nlines=lines``: those lines, the AlphaCube composed."""
    from pvl.collections import PVLGroup

    from csm2map_core.cube.label_values import LabelGroup
    from csm2map_core.cube.writer import TableSpec, write_cube

    cube = open_cube(src)
    bands, parent_lines, samples = cube.shape
    groups = {name: PVLGroup(g.items()) for name, g in cube.label["IsisCube"].items()
              if isinstance(g, LabelGroup)}
    alpha = cube.alpha_cube() or {"AlphaSamples": samples, "AlphaLines": parent_lines,
                                  "AlphaStartingSample": 0.5, "AlphaStartingLine": 0.5,
                                  "AlphaEndingSample": samples + 0.5}
    start = alpha["AlphaStartingLine"] + first
    groups["AlphaCube"] = PVLGroup({**alpha, "AlphaStartingLine": start,
                                    "AlphaEndingLine": start + lines, "BetaSamples": samples,
                                    "BetaLines": lines})
    read = [cube.read(b, lines=(first, first + lines)) for b in range(1, bands + 1)]
    return write_cube(dst, np.stack([v for v, _ in read]), special=np.stack([c for _, c in read]),
                      pixel_type=cube.pixel_type, groups=groups,
                      objects={"NaifKeywords": cube.naif_keywords()},
                      tables=[TableSpec(t.name, t.fields, t.keywords)
                              for t in map(cube.table, cube.table_names())])


@pytest.mark.parametrize("name, first, lines", [
    ("K14_059003_3475_MA_00N112W_cropped.cub", 3, 6),  # reversed framelets, summing 2
    ("M1181493219CE.vis.odd.reduced.cub", 20, 100),  # LRO WAC, time ascending
    ("M1181493219CE.vis.odd.reduced.cub", 343, 14),  # ... the partial last framelet
])
def test_a_crop_is_its_parent_shifted(name, first, lines, tmp_path):
    """A crop starting inside a framelet (framelet_line_offset) sees what its parent sees
    at the same parent lines, band by band, both ways."""
    parent = _cube(name)
    crop = _crop(parent, first, lines, tmp_path / "crop.cub")
    for whole, part in zip(band_isds(parent), band_isds(crop), strict=True):
        a, b = sensor_from_isd(whole), sensor_from_isd(part)
        assert b.image_size == (lines, a.image_size[1])
        ll, ss = np.meshgrid(np.linspace(0.0, lines, 13), np.linspace(0, a.image_size[1], 5),
                             indexing="ij")
        ll, ss = ll.ravel(), ss.ravel()
        np.testing.assert_allclose(b.line_time(ll), a.line_time(ll + first), rtol=0, atol=1e-6)
        ground = a.image_to_ground(ll + first, ss, 0.0)
        np.testing.assert_allclose(b.image_to_ground(ll, ss, 0.0), ground, rtol=0, atol=1e-4)
        middle = np.abs(np.fmod(ll + first, a._geo[0]) - a._geo[0] / 2) < a._geo[0] / 4
        back_a, back_b = a.ground_to_image(ground[middle]), b.ground_to_image(ground[middle])
        np.testing.assert_allclose(back_b + [first, 0.0], back_a, rtol=0, atol=1e-6)


def test_even_cube_points_come_back_in_framelets_with_data():
    """ISIS's PushFrameCameraGroundMap looks only at the cube's framelets: a ground point
    seen by a framelet with data and by a Null one comes back in the one with data."""
    isd = band_isds(_cube(CUBES[0]))[0]
    h, offset = 16 // int(isd["detector_line_summing"]), isd["framelet_line_offset"]
    assert (h, offset, isd["framelet_parity"]) == (8, 3, 0)
    model = sensor_from_isd(isd)
    every = sensor_from_isd({k: v for k, v in isd.items() if k != "framelet_parity"})
    # 3.5 lines into framelet 1, a Null one, near its middle: framelet 0 (data) sees the
    # same ground 7.3 lines in (the framelets overlap by more than half)
    line = np.full(5, h - offset + 3.5)
    sample = np.linspace(0.5, 9.5, 5)
    ground = model.image_to_ground(line, sample, 0.0)
    back = model.ground_to_image(ground)
    assert np.all(back[:, 0] < h - offset)  # framelet 0's lines: data
    assert np.all(back[:, 0] > h - offset - 1.0)
    np.testing.assert_allclose(model.image_to_ground(back[:, 0], back[:, 1], 0.0), ground,
                               rtol=0, atol=1e-4)
    # with every framelet holding data, the nearer middle wins: framelet 1 itself
    np.testing.assert_allclose(every.ground_to_image(ground), np.c_[line, sample], atol=1e-6)


def test_a_whole_swath_finds_its_framelets():
    """The K14 crop's parent, a pole-to-pole swath of 1330 framelets (58 min, its tables
    cover it): every ground point comes back, although the first and last framelets (where
    usgscsm's framelet search starts) do not see it."""
    isd = band_isds(_cube(CUBES[0]))[0]
    first, framelets, total = 12, 2, 1330  # the crop: parent framelets 13 and 14 of 1330
    swath = {**isd, "image_lines": total * 8, "image_samples": 512,
             "starting_detector_sample": 0.0, "framelet_line_offset": 0,
             "framelet_parity": (first + isd["framelet_parity"]) % 2,
             "starting_ephemeris_time": isd["starting_ephemeris_time"]
             + (first + framelets - total) * isd["interframe_delay"]}
    crop, model = sensor_from_isd(isd), sensor_from_isd(swath)
    assert model._geo[1] == total
    # the crop's lines are the parent's lines 99 ... 109, samples 99 ... 109
    np.testing.assert_allclose(model.line_time(np.array([99.5, 104.5])),
                               crop.line_time(np.array([0.5, 5.5])), rtol=0, atol=1e-6)
    lines = np.arange(0, total, 19) * 8 + 4.0  # framelet middles, every 19th framelet
    lines = lines[(lines // 8) % 2 == swath["framelet_parity"]]
    ll, ss = np.meshgrid(lines, np.linspace(10.0, 502.0, 5), indexing="ij")
    ground = model.image_to_ground(ll.ravel(), ss.ravel(), 0.0)
    hit = np.isfinite(ground[:, 0])
    assert hit.sum() > 60
    ends = model.ground_to_image(ground[hit])
    np.testing.assert_allclose(ends, np.c_[ll.ravel(), ss.ravel()][hit], rtol=0, atol=1e-6)
