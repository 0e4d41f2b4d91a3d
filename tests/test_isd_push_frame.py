"""Push-frame ISD drivers (LRO WAC, THEMIS VIS) against ISIS's camera classes.

The kernel cases are judged in tests/test_isd_instruments.py (ale's expected ISD after the
documented ISIS corrections); here the numbers ISIS's LroWideAngleCamera and
ThemisVisCamera take from the label and the kernels, and the table-route WAC-VIS cube of
ISIS's lrowacphomap test (no reference ISD exists for it).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import data_root, need

from csm2map_core.camera import sensor_from_isd
from csm2map_core.isd import isd_from_cube
from csm2map_core.isd.ephemeris import decode_clock_et


def _case(name: str) -> tuple[str, list[str]]:
    folder = need(data_root() / "instruments" / name)
    label = next(folder.glob("*_isis3.lbl"))
    kernels = [str(folder / k) for k in (folder / "kernels.txt").read_text().split()]
    return str(label), kernels


def _mid_framelet_round_trip(model) -> float:
    """Largest image -> ground -> image distance (px) from the middle lines of framelets."""
    h, n = int(model._geo[0]), int(model._geo[1])
    lines = (np.arange(n) + 0.5) * h
    ll, ss = np.meshgrid(lines, np.linspace(0, model.image_size[1], 7), indexing="ij")
    ground = model.image_to_ground(ll.ravel(), ss.ravel())
    hit = np.all(np.isfinite(ground), axis=1)
    assert hit.sum() > ll.size // 2
    back = model.ground_to_image(ground[hit])
    return float(np.max(np.hypot(back[:, 0] - ll.ravel()[hit], back[:, 1] - ss.ravel()[hit])))


def test_lro_wac_vis_table_cube():
    cube = need(data_root() / "instruments" / "cubes" / "M1181493219CE.vis.odd.reduced.cub")
    isd = isd_from_cube(cube)
    nk = isd["naif_keywords"]
    # SetBand(1): BandBin Center 415 nm is VIS filter BANDID 3 -> NAIF code -85621 - (7 + 3)
    assert isd["focal_length_model"]["focal_length"] == nk["INS-85631_FOCAL_LENGTH"]
    # SetDetectorOrigin(BORESIGHT + 1) in ISIS pixels: CSM BORESIGHT + 0.5
    assert isd["detector_center"] == {"line": nk["INS-85631_BORESIGHT_LINE"] + 0.5,
                                      "sample": nk["INS-85631_BORESIGHT_SAMPLE"] + 0.5}
    assert isd["starting_detector_line"] == nk["INS-85621_FILTER_OFFSET"][0] == 703
    assert isd["starting_detector_sample"] == nk["INS-85621_COLOR_SAMPLE_OFFSET"]
    assert (isd["framelet_height"], isd["detector_line_summing"]) == (14, 1.0)
    assert not isd["framelets_flipped"] and not isd["framelet_order_reversed"]
    # framelet 0 at the clock start + exposure / 2 (ISIS p_etStart), usgscsm's
    # starting_ephemeris_time + exposure / 2
    key, value = next((k, v) for k, v in nk.items()
                      if k.startswith("CLOCK_ET_") and "448546751:65313" in k)
    clock = decode_clock_et(value, str(cube), key)  # ISIS stores it as hex-packed bytes
    assert isd["starting_ephemeris_time"] == pytest.approx(clock, abs=1e-6)
    model = sensor_from_isd(isd)
    # 357 lines: 25 framelets of 14 and the first 7 lines of a 26th, which ISIS's detector
    # map projects too; Framelets = Odd: parent framelets 1, 3, ... (0-based 0, 2, ...)
    assert model.kind == "pushframe" and model._geo[:2].tolist() == [14, 26]
    assert model.image_size == (357, 22) and isd["framelet_parity"] == 0
    assert _mid_framelet_round_trip(model) <= 1e-6


def test_themis_vis_band_timing_and_detector():
    import spiceypy

    label, kernels = _case("V46475015EDR")
    isd = isd_from_cube(label, kernels=kernels)
    # the clock count as written, 1023406812.230 (tick 230 of 256; pvl reads a float .23)
    for k in kernels:
        spiceypy.furnsh(k)
    try:
        clock = spiceypy.scs2e(-53, "1023406812.230")
    finally:
        spiceypy.kclear()
    exposure, delay = 0.0048, 0.9
    # ThemisVisCamera: etStart = clock + offset - exposure / 2; band 3 (FilterNumber)
    # offset (3 - 1) delay - exposure / 2; usgscsm adds exposure / 2 back
    first = clock - exposure / 2 + 2 * delay - exposure / 2
    assert isd["starting_ephemeris_time"] + exposure / 2 == pytest.approx(first, abs=1e-7)
    assert isd["starting_detector_line"] == 404  # visBandFirstRow[3 - 1], 0-based
    assert isd["framelets_flipped"] and isd["focal_length_model"]["focal_length"] == 202.059
    assert isd["detector_center"] == {"line": 512.0, "sample": 512.0}
    # 400 label lines / (19 framelets / summing 1): ISIS's framelet height formula
    assert isd["framelet_height"] == 21
    assert _mid_framelet_round_trip(sensor_from_isd(isd)) <= 1e-6
