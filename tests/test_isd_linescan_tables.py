"""Line-scan drivers on the table route (spiceinit'd cubes of the instrument test set).

The kernel cases are judged in test_isd_instruments.py; here the same drivers build ISDs
from real cubes' SPICE tables: the timing keys follow ISIS's camera classes in closed
form and the models round-trip.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from conftest import need

sys.path.insert(0, str(Path(__file__).resolve().parent))
from instrument_cases import instruments_root, self_consistency

CUBES = instruments_root() / "cubes"


def test_moc_wide_angle_crop_from_tables():
    from csm2map_core.isd import isd_from_cube

    cube = need(CUBES / "mocImage.cub")
    # The cube's NaifKeywords predate the IAK's BORESIGHT_SAMPLE / ALONGTRACK_OFFSET.
    iak = need(instruments_root() / "ab102401" / "kernels" / "mocAddendum004.ti")
    isd = isd_from_cube(cube, kernels=[iak])
    ale = json.loads((CUBES / "mocImage.expected_isd.json").read_text())
    # MocLabels: 100 ms x DowntrackSumming 4 per line; the same clock start as ale's
    assert isd["line_scan_rate"] == [[0.5, -20 * 0.4 / 2.0, pytest.approx(0.4, abs=1e-15)]]
    assert isd["starting_ephemeris_time"] == pytest.approx(ale["starting_ephemeris_time"],
                                                           abs=1e-6)
    # MocWideAngleCamera: summing 4 x 4, first detector sample 673 (CSM 672), origin
    # 1674.65 (CSM 1674.15), detector line offset 6.7785
    assert (isd["detector_sample_summing"], isd["detector_line_summing"]) == (4.0, 4.0)
    assert isd["starting_detector_sample"] == 672.0
    assert isd["detector_center"] == {"line": 0.0, "sample": pytest.approx(1674.15)}
    assert isd["starting_detector_line"] == pytest.approx(6.7785)
    assert "mocwa" in isd["optical_distortion"]
    # ground -> image is MocWideAngleDistortionMap's fitted inverse (p_icoefs), as in
    # cam2map: it closes on the forward map to 0.027 px here, 0.037 px over the whole frame
    assert 0.02 < self_consistency(isd) < 0.03
    full = dict(isd, image_lines=768, image_samples=640)  # the whole frame, same model
    assert 0.03 < self_consistency(full) < 0.04


def test_themis_ir_crop_from_tables():
    from csm2map_core.isd import isd_from_cube

    isd = isd_from_cube(need(CUBES / "I52634011RDR_crop.cub"))
    rate = isd["line_scan_rate"][0][2]
    assert rate == pytest.approx(33.2871e-3 * 1, abs=1e-15)  # Duxbury's rate x summing
    assert isd["focal_length_model"]["focal_length"] == 203.9213
    assert "themisir" in isd["optical_distortion"]
    assert self_consistency(isd) < 1e-6


def test_kaguya_tc_start_is_isis_clock_time():
    # KaguyaTcCamera: getClockTime(SpacecraftClockStartCount, -1, true), a tick count;
    # spiceinit cached that conversion in the label's NaifKeywords
    from acceptance import our_isd

    from csm2map_core.cube import open_cube
    from csm2map_core.isd.ephemeris import decode_clock_et

    name = "TC1S2B0_01_06691S820E0465"
    folder = need(instruments_root() / name)
    keywords = open_cube(folder / f"{name}_isis3.lbl").naif_keywords()
    cached = decode_clock_et(keywords["CLOCK_ET_-131_922997380.174174_COMPUTED"])
    isd, error, _ = our_isd(name)
    assert isd is not None, error
    assert isd["starting_ephemeris_time"] == pytest.approx(cached, abs=1e-6)
