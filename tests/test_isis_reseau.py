"""ISIS's ReseauDistortionMap (camera/isis_reseau.py) against its source written out in
numpy, and the reseau cameras' drivers with and without the master reseau file.

The master files live in ISIS's data area ($ISISDATA/viking1/reseaus/...), which the test
data does not hold: the tests write one, master positions made from the label's reseaus
by a smooth warp, into a temporary $ISISDATA.
"""

from __future__ import annotations

import copy
import logging
import sys
from pathlib import Path

import numpy as np
import pytest

from csm2map_core.camera.distortion import distortion_from_isd
from csm2map_core.camera.isd_access import IsdReader
from csm2map_core.errors import IsdError

sys.path.insert(0, str(Path(__file__).resolve().parent))
from conftest import need
from instrument_cases import grid_difference, instruments_root, load_case

PITCH = 1.0 / 85.0  # Viking (VikingCamera::SetPixelPitch)
ORIGIN = (602.0, 528.0)  # VikingCamera: SetDetectorOrigin
SIZE = (1204.0, 1056.0)  # undistorted samples, lines


def _warp(s, ln):
    """Master positions of refined ones: a rotation, a scale and a wave (pixels)."""
    s, ln = np.asarray(s, float) - ORIGIN[0], np.asarray(ln, float) - ORIGIN[1]
    return (ORIGIN[0] + 1.003 * s - 0.002 * ln + 1.5 * np.sin(ln / 170.0),
            ORIGIN[1] + 0.002 * s + 0.998 * ln + 1.2 * np.cos(s / 210.0) + 0.7)


def _reseaus():
    """Refined reseaus: the 103 of Viking's Reseaus group layout, as a 9 x 11 lattice
    with rows shifted, plus a few off the lattice."""
    rows, cols = np.meshgrid(np.linspace(10, 1046, 9), np.linspace(18, 1187, 11), indexing="ij")
    cols = cols + 30.0 * (np.arange(9)[:, None] % 2)
    s = np.concatenate([cols.ravel(), [300.0, 700.0, 900.0, 150.0]])
    ln = np.concatenate([rows.ravel(), [333.0, 555.0, 777.0, 950.0]])
    return s, ln


def _block(refined_s, refined_l, master_s, master_l):
    return {"reseau": {"pixel_pitch": PITCH, "detector_origin_sample": ORIGIN[0],
                       "detector_origin_line": ORIGIN[1], "undistorted_samples": SIZE[0],
                       "undistorted_lines": SIZE[1], "master_samples": list(master_s),
                       "master_lines": list(master_l), "refined_samples": list(refined_s),
                       "refined_lines": list(refined_l)}}


def _isis_fit(px, py, from_s, from_l, to_s, to_l, check_s, check_l):
    """ReseauDistortionMap's fit as its source writes it (LeastSquares with weights,
    Statistics' sample standard deviation); None where it returns false."""
    dist = (px - from_s) ** 2 + (py - from_l) ** 2
    near = []
    for _ in range(5):
        i = int(np.argmin(dist))  # the first of equal minima, as ISIS's loop
        near.append(i)
        dist = dist.copy()
        dist[i] = np.finfo(float).max
    d2 = (px - from_s[near]) ** 2 + (py - from_l[near]) ** 2
    if np.std(check_l[near], ddof=1) < 10 or np.std(check_s[near], ddof=1) < 10:
        return None
    if d2[0] == 0.0:
        return to_s[near[0]], to_l[near[0]], False
    w = np.sqrt(d2[0] / d2)
    design = np.column_stack([np.ones(5), from_s[near], from_l[near]]) * w[:, None]
    cs = np.linalg.lstsq(design, to_s[near] * w, rcond=None)[0]
    cl = np.linalg.lstsq(design, to_l[near] * w, rcond=None)[0]
    return cs @ [1.0, px, py], cl @ [1.0, px, py], True


def _isis_remove(x, y, rs, rl, ms, ml):
    fit = _isis_fit(x / PITCH + ORIGIN[0], y / PITCH + ORIGIN[1], rs, rl, ms, ml, rs, rl)
    if fit is None:
        return np.nan, np.nan
    us, ul, fitted = fit
    if fitted and not (0.5 <= us <= SIZE[0] + 0.5 and 0.5 <= ul <= SIZE[1] + 0.5):
        return np.nan, np.nan
    return (us - SIZE[0] / 2) * PITCH, (ul - SIZE[1] / 2) * PITCH


def _isis_apply(x, y, rs, rl, ms, ml):
    fit = _isis_fit(x / PITCH + SIZE[0] / 2, y / PITCH + SIZE[1] / 2, ms, ml, rs, rl, rs, rl)
    if fit is None:
        return np.nan, np.nan
    ds, dl, fitted = fit
    if fitted and not (0.5 <= ds <= SIZE[0] + 0.5 and 0.5 <= dl <= SIZE[1] + 0.5):
        return np.nan, np.nan
    return (ds - ORIGIN[0]) * PITCH, (dl - ORIGIN[1]) * PITCH


def test_reseau_is_isis_map_both_ways():
    rs, rl = _reseaus()
    ms, ml = _warp(rs, rl)
    d = distortion_from_isd(IsdReader({"optical_distortion": _block(rs, rl, ms, ml)}))
    assert not d.exact_inverse
    s, ln = np.meshgrid(np.linspace(1, 1204, 37), np.linspace(1, 1056, 33))
    x, y = ((s - ORIGIN[0]) * PITCH).ravel(), ((ln - ORIGIN[1]) * PITCH).ravel()
    x = np.concatenate([x, [(rs[20] - ORIGIN[0]) * PITCH]])  # exactly on a reseau
    y = np.concatenate([y, [(rl[20] - ORIGIN[1]) * PITCH]])
    ux, uy = d.remove(x, y, 474.398)
    want = np.array([_isis_remove(a, b, rs, rl, ms, ml) for a, b in zip(x, y, strict=True)])
    np.testing.assert_array_equal(np.isnan(ux), np.isnan(want[:, 0]))
    assert np.nanmax(np.hypot(ux - want[:, 0], uy - want[:, 1])) / PITCH < 1e-6
    assert np.isfinite(ux).sum() > 0.9 * ux.size
    bx, by = d.apply(ux, uy, 474.398)
    back = np.array([_isis_apply(a, b, rs, rl, ms, ml) if np.isfinite(a) else (np.nan, np.nan)
                     for a, b in zip(ux, uy, strict=True)])
    ok = np.isfinite(back[:, 0])
    np.testing.assert_array_equal(np.isfinite(bx), ok)
    assert np.max(np.hypot(bx[ok] - back[ok, 0], by[ok] - back[ok, 1])) / PITCH < 1e-6
    # two local fits, not inverses of each other: they close to a small part of the warp
    shift = np.nanmax(np.hypot(ux - x, uy - y)) / PITCH
    gap = np.nanmax(np.hypot(bx - x, by - y)) / PITCH
    assert shift > 2.0 and gap < 0.1 * shift, (shift, gap)


def test_reseau_round_trip_of_an_affine_warp_is_exact():
    rs, rl = _reseaus()
    ms, ml = ORIGIN[0] + 1.01 * (rs - ORIGIN[0]) + 3.0, ORIGIN[1] + 0.99 * (rl - ORIGIN[1]) - 2.0
    d = distortion_from_isd(IsdReader({"optical_distortion": _block(rs, rl, ms, ml)}))
    x, y = np.meshgrid(np.linspace(-6.5, 6.5, 29), np.linspace(-5.9, 5.9, 27))
    ux, uy = d.remove(x.ravel(), y.ravel(), 474.398)
    bx, by = d.apply(ux, uy, 474.398)
    ok = np.isfinite(bx)
    assert ok.sum() > 0.9 * ok.size
    assert np.max(np.hypot(bx - x.ravel(), by - y.ravel())[ok]) / PITCH <= 1e-9


def test_reseau_block_needs_matching_lists():
    rs, rl = _reseaus()
    block = _block(rs, rl[:-1], *_warp(rs, rl))
    with pytest.raises(IsdError, match="reseau"):
        distortion_from_isd(IsdReader({"optical_distortion": block}))


def _master_file(root: Path, relative: str, label_reseaus: dict) -> Path:
    s = np.asarray(label_reseaus["Sample"], float)
    ln = np.asarray(label_reseaus["Line"], float)
    ms, ml = _warp(s, ln)
    path = root / relative
    path.parent.mkdir(parents=True)
    path.write_text(
        "Group = Dimensions\n  DistortedLines = 1056\n  DistortedSamples = 1204\n"
        "  UndistortedLines = 1056\n  UndistortedSamples = 1204\nEnd_Group\n"
        "Group = MasterReseaus\n"
        f"  Line = ({', '.join(f'{v:.6f}' for v in ml)})\n"
        f"  Sample = ({', '.join(f'{v:.6f}' for v in ms)})\nEnd_Group\nEnd\n")
    return path


def test_viking_isd_takes_the_reseau_map_when_the_master_file_is_found(tmp_path, monkeypatch,
                                                                         caplog):
    need(instruments_root() / "f004a47" / "case.json")
    from csm2map_core.cube.reader import open_cube
    from csm2map_core.isd import isd_from_cube

    case = load_case("f004a47")
    monkeypatch.setenv("ISISDATA", str(tmp_path / "none"))
    with caplog.at_level(logging.WARNING):
        plain = isd_from_cube(case.label, kernels=case.kernels)
    assert plain["optical_distortion"] == {"radial": {"coefficients": [0.0, 0.0, 0.0]}}
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1 and "vik1aMasterReseaus.pvl" in warnings[0]
    assert "differ from cam2map" in warnings[0] and "\n" not in warnings[0]

    reseaus = open_cube(case.label).group("Reseaus")
    _master_file(tmp_path / "data", "viking1/reseaus/vik1aMasterReseaus.pvl", reseaus)
    monkeypatch.setenv("ISISDATA", str(tmp_path / "data"))
    isd = isd_from_cube(case.label, kernels=case.kernels)
    block = isd["optical_distortion"]["reseau"]
    assert block["refined_samples"] == [float(v) for v in reseaus["Sample"]]
    assert (block["pixel_pitch"], block["detector_origin_sample"],
            block["detector_origin_line"]) == (PITCH, *ORIGIN)
    # with the model removed the ISD is the one ale's expected ISD is held to
    removed = copy.deepcopy(isd)
    removed["optical_distortion"] = plain["optical_distortion"]
    assert removed == plain
    # and with it, the image moves by the master file's warp: pixels, as in cam2map
    warped = grid_difference(plain, isd)
    assert warped.on_body > 100 and 1.0 < warped.max_px < 10.0
