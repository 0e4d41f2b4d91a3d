"""Our frame cameras' rays against ISIS's camera chain (docs/conventions.md, "Look
direction").

ISIS's ray for the undistorted focal-plane point (ux, uy) is R (ux, uy, zDirection f)
(``Camera::SetImage`` hands ``CameraDistortionMap::UndistortedFocalPlaneZ`` to
``CameraGroundMap::SetFocalPlane``); usgscsm's is R (ux, uy, f) with the ISD's focal
length. ale's ISDs and usgscsm share one convention, so the acceptance against ale cannot
see the sign of the ray: these tests hold our rays to ISIS's chain written out here with
spiceypy, each case's kernels and the numbers ISIS's own spiceinit left in the label
(NaifKeywords: what the camera read; the InstrumentPointing table: its cached time and
frame), never to an ISD.

- :func:`test_minus_z_camera_is_isis_chain`: the four cameras of the test data that ISIS
  builds with zDirection -1, the whole chain from pixel to ground.
- :func:`test_frame_case_looks_as_isis`: every frame kernel case: the focal-plane point
  ISIS's ``GetXY`` gives each of our rays moves with the pixel as ISIS's TRANSX / TRANSY
  say, on ISIS's side of the lens.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from acceptance import our_isd
from conftest import need
from instrument_cases import case_names, instruments_root, load_case

#: ISIS's camera classes whose distortion map has zDirection -1, by test case (a grep of
#: isis/src for ``CameraDistortionMap(parent, -1`` and a -1 zDirection argument; the one
#: other, ApolloPanoramicCamera, has no driver here). Every other camera uses 1.
MINUS_Z = {
    "AS15-M-1450": "apollo/objs/ApolloMetricCamera/ApolloMetricDistortionMap.cpp",
    "3133_high_res_1": "lo/objs/LoHighCamera/LoHighDistortionMap.cpp",
    "3133_med_res": "lo/objs/LoMediumCamera/LoMediumDistortionMap.cpp",
    "lor_0034974380_0x630_sci_1": "newhorizons/objs/NewHorizonsLorriCamera/"
                                  "NewHorizonsLorriCamera.cpp",
}
#: Frames ISIS rotates into where the label keeps no InstrumentPointing table.
FRAME = {"JNCR_2016240_01M06152_V01": -61500}  # JunoCamera: SetFrame(CkFrameId())
#: Our rays and ground points against ISIS's, pixels: 3e-8 px and less, but Lunar
#: Orbiter medium's 6e-4 px (ISIS's image -> ground takes TRANSX -0.006944444, 1/144 to
#: nine digits; its ground -> image, and our focal2pixel, ITRANSS -144).
RAY_PX = 1e-3
#: ISIS's ground point of a pixel back through our ground_to_image, pixels (LO high's
#: ground -> image is ISIS's approximate inverse, 7e-3 px off the exact one).
BACK_PX = 0.01

FRAME_CASES = [name for name in case_names()
               if load_case(name).meta.get("isd_model") == "USGS_ASTRO_FRAME_SENSOR_MODEL"]


def _label(case: Any) -> tuple[Any, dict[str, Any]]:
    from csm2map_core.cube.label import plain, read_label

    label, _ = read_label(case.label)
    return label, plain(label.get("NaifKeywords", {}))


def _pointing_table(label: Any) -> dict[str, Any] | None:
    from csm2map_core.cube.label import plain

    for obj in label.getall("Table") if "Table" in label else []:
        if obj.get("Name") == "InstrumentPointing":
            return plain(obj)
    return None


def _isis_frame(name: str, label: Any) -> int:
    """The frame ISIS's instrument rotation ends in: the first of the table's constant
    frames, else its first time-dependent frame (ISIS's spiceinit writes that chain);
    without the table, the camera's own (:data:`FRAME`) or the instrument code's
    (``Spice::init``: the CK frame is the instrument code unless the camera says)."""
    table = _pointing_table(label)
    if table is None:
        return FRAME.get(name, _ikid(label))
    frames = table.get("ConstantFrames") or table["TimeDependentFrames"]
    return int(frames[0])


def _ikid(label: Any) -> int:
    """ISIS's instrument code (Spice::init: NaifFrameCode where the Kernels group has it)."""
    kernels = label["IsisCube"]["Kernels"]
    return int(kernels.get("NaifFrameCode", kernels.get("NaifIkCode")))


def _trans(naif: dict[str, Any], code: int) -> np.ndarray:
    """ISIS's detector -> focal plane (CameraFocalPlaneMap::SetDetector): rows x, y of
    [c, per centred sample, per centred line], as its camera read them (NaifKeywords;
    Lunar Orbiter high: LoCameraFiducialMap's fit, which ISIS puts in the pool), else
    from the furnished kernels."""
    import spiceypy

    rows = []
    for axis in ("X", "Y"):
        key = f"INS{code}_TRANS{axis}"
        rows.append(naif[key] if key in naif else spiceypy.gdpool(key, 0, 3))
    return np.array(rows, dtype=float)


def _to_frame(look_body: np.ndarray, body_frame: int, frame: int, et: float) -> np.ndarray:
    import spiceypy

    rotation = spiceypy.pxform(spiceypy.frmnam(body_frame), spiceypy.frmnam(frame), et)
    return look_body @ rotation.T


def _angle_px(a: np.ndarray, b: np.ndarray, ifov: float) -> np.ndarray:
    a = a / np.linalg.norm(a, axis=1)[:, None]
    b = b / np.linalg.norm(b, axis=1)[:, None]
    return 2.0 * np.arcsin(np.minimum(np.linalg.norm(a - b, axis=1) / 2.0, 1.0)) / ifov


# ---------------------------------------------------------------------------------------
# The four -Z cameras: ISIS's chain, pixel to ground

def _origin(name: str, label: Any, naif: dict[str, Any], lines: int, samples: int,
            ik: int) -> tuple[float, float]:
    """ISIS's CameraFocalPlaneMap::SetDetectorOrigin (sample, line), ISIS pixels."""
    if name == "AS15-M-1450":  # ApolloMetricCamera: (ParentSamples / 2, ParentLines / 2)
        return samples / 2.0, lines / 2.0
    if name == "3133_high_res_1":  # LoHighCamera: (0, 0), the fiducial map's origin
        return 0.0, 0.0
    if name == "3133_med_res":  # LoMediumCamera: the label's boresight
        inst = label["IsisCube"]["Instrument"]
        return float(inst["BoresightSample"]), float(inst["BoresightLine"])
    centre = naif[f"INS{ik}_CCD_CENTER"]  # NewHorizonsLorriCamera: 0-based CCD_CENTER + 1
    return centre[0] + 1.0, centre[1] + 1.0


def _distortion(name: str, naif: dict[str, Any], ik: int) -> Any:
    """The camera's ISIS map with the constants ISIS read: our model of it, which
    tests/test_isis_distortions.py holds to the ISIS source's formula."""
    from csm2map_core.camera.distortion import distortion_from_isd
    from csm2map_core.camera.isd_access import IsdReader

    k = f"INS{ik}_"
    isd: dict[str, Any] = {}
    if name == "AS15-M-1450":
        block = {"apollometric": {"principal_point": naif[k + "PP"],
                                  "coefficients": naif[k + "OD_K"],
                                  "decentering": naif[k + "DECENTER"]}}
    elif name == "3133_high_res_1":
        persp, pos = naif[k + "PERSPECTIVE_FACTORS"], naif[k + "POINT_OF_SYMMETRY"]
        block = {"lunarorbiter": {"perspective_x": persp[0], "perspective_y": persp[1],
                                  "center_point_x": pos[0], "center_point_y": pos[1],
                                  "coefficients": naif[k + "OD_K"][:2]}}
    elif name == "3133_med_res":
        block = {"lomedium": {"point_of_symmetry": naif[k + "POINT_OF_SYMMETRY"],
                              "coefficients": naif[k + "OD_K"]}}
        isd = {"focal2pixel_samples": naif[k + "ITRANSS"],
               "focal2pixel_lines": naif[k + "ITRANSL"]}
    else:
        block = {"nhlorri": {"coefficients": naif[k + "OOC_EM"]}}
    return distortion_from_isd(IsdReader({"optical_distortion": block, **isd}))


def _isis_chain(name: str, lines: np.ndarray, samples: np.ndarray, z_direction: float
                ) -> dict[str, Any]:
    """ISIS's camera for CSM pixels (line, sample): the undistorted focal-plane points
    ``focal`` (mm), their look ``look_c`` in the instrument frame, the rotation ``to_body``
    from there to the body frame, the body-fixed ``position`` (m), ``radii`` (m), the
    exposure time ``et`` and the time ISIS's spiceinit cached, as its label prints it
    (``cached``)."""
    import spiceypy

    from csm2map_core.isd.naif.furnish import furnished

    case = load_case(name)
    label, naif = _label(case)
    ik = _ikid(label)
    dims = label["IsisCube"]["Core"]["Dimensions"]
    s0, l0 = _origin(name, label, naif, int(dims["Lines"]), int(dims["Samples"]), ik)
    # CameraDetectorMap::SetParent (summing 1, first detector pixel 1): detector = ISIS
    # pixel = CSM + 0.5; CameraFocalPlaneMap::SetDetector: TRANSX / TRANSY of the centred
    trans = _trans(naif, ik)
    cs, cl = samples + 0.5 - s0, lines + 0.5 - l0
    x = trans[0, 0] + trans[0, 1] * cs + trans[0, 2] * cl
    y = trans[1, 0] + trans[1, 1] * cs + trans[1, 2] * cl
    f = float(naif[f"INS{ik}_FOCAL_LENGTH"])
    ux, uy = _distortion(name, naif, ik).remove(x, y, f)
    # CameraGroundMap::SetFocalPlane looks along (ux, uy, UndistortedFocalPlaneZ), which
    # is zDirection x FocalLength
    look_c = np.column_stack([ux, uy, np.full(ux.shape, z_direction * f)])
    inst = label["IsisCube"]["Instrument"]
    # Lunar Orbiter's cameras switch the light-time correction off; the others keep
    # ISIS's default (no LIGHTTIME_CORRECTION in their IKs)
    abcorr = "NONE" if name.startswith("3133") else "LT+S"
    target = str(inst["TargetName"])
    with furnished(case.kernels):
        # the camera's time: NewHorizonsLorriCamera the clock count (the exposure's
        # centre), ApolloMetricCamera, LoHighCamera, LoMediumCamera the UTC StartTime
        et = (spiceypy.scs2e(-98, str(inst["SpacecraftClockStartCount"]))
              if name.startswith("lor") else spiceypy.str2et(str(inst["StartTime"])))
        body = spiceypy.frmnam(int(naif["BODY_FRAME_CODE"]))
        to_body = spiceypy.pxform("J2000", body, et) @ spiceypy.pxform(
            spiceypy.frmnam(_isis_frame(name, label)), "J2000", et)
        state, _ = spiceypy.spkezr(str(int(ik / 1000)), et, "J2000", abcorr, target)
        position = spiceypy.pxform("J2000", body, et) @ np.asarray(state[:3]) * 1000.0
        radii = np.asarray(spiceypy.bodvrd(target, "RADII", 3)[1]) * 1000.0
    return {"focal": np.column_stack([ux, uy]), "look_c": look_c, "to_body": to_body,
            "position": position, "radii": radii, "et": et,
            "cached": float(_pointing_table(label)["CkTableStartTime"])}


def _triaxial(pos: np.ndarray, look: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Near intersection of rays with the ellipsoid (EllipsoidShape); NaN on a miss."""
    p, d = pos / radii, look / radii
    a, b, c = (d * d).sum(1), 2.0 * (p * d).sum(1), (p * p).sum(1) - 1.0
    disc = b * b - 4.0 * a * c
    t = (-b - np.sqrt(np.where(disc >= 0.0, disc, np.nan))) / (2.0 * a)
    return np.where((t > 0.0)[:, None], pos + t[:, None] * look, np.nan)


@pytest.mark.parametrize("name", list(MINUS_Z))
def test_minus_z_camera_is_isis_chain(name):
    from csm2map_core.camera import sensor_from_isd

    need(instruments_root() / name)
    ours, error, _ = our_isd(name)
    assert ours is not None, error
    model = sensor_from_isd(ours)
    ll, ss = np.meshgrid(np.linspace(0.05, 0.95, 7) * ours["image_lines"],
                         np.linspace(0.05, 0.95, 7) * ours["image_samples"], indexing="ij")
    line, sample = ll.ravel(), ss.ravel()
    isis = _isis_chain(name, line, sample, -1.0)
    look = isis["look_c"] @ isis["to_body"].T
    assert abs(isis["et"] - isis["cached"]) < 1e-4  # the label prints 4 or 5 decimals
    assert abs(ours["center_ephemeris_time"] - isis["et"]) < 1e-6
    ifov = min(model.focal.pixel_pitch) / abs(model.focal.focal_length)
    # our rays are ISIS's, from where ISIS puts the spacecraft
    assert np.max(_angle_px(model.look_vector(line, sample), look, ifov)) < RAY_PX
    assert np.max(np.linalg.norm(model.sensor_position(line, sample) - isis["position"],
                                 axis=1)) < 1.0
    # the ray of ale's ISD (and of ours before), R (-ux, -uy, -f): the image turned 180
    # degrees about the boresight, hundreds of pixels off and more away from the centre
    focal = isis["focal"]
    turned = np.column_stack([-focal, isis["look_c"][:, 2]]) @ isis["to_body"].T
    away = np.hypot(*focal.T) > 0.1 * np.max(np.hypot(*focal.T))
    assert np.min(_angle_px(turned, look, ifov)[away]) > 100.0
    # ISIS's ground points (the triaxial body of ISIS's EllipsoidShape) and ours
    position = np.broadcast_to(isis["position"], look.shape)
    isis_ground = _triaxial(position, look, isis["radii"])
    hit = np.isfinite(isis_ground).all(1)
    assert hit.sum() >= (1 if name.startswith("lor") else 40), hit.sum()
    ground = model.image_to_ground(line[hit], sample[hit], 0.0, ellipsoid="triaxial")
    res_line, res_sample = model.ground_resolution(line[hit], sample[hit], 0.0, "triaxial")
    metres = np.linalg.norm(ground - isis_ground[hit], axis=1)
    assert np.max(metres / np.minimum(res_line, res_sample)) < RAY_PX
    back = model.ground_to_image(isis_ground[hit])
    assert np.max(np.hypot(back[:, 0] - line[hit], back[:, 1] - sample[hit])) < BACK_PX


# ---------------------------------------------------------------------------------------
# Every frame case: the focal plane of our rays moves as ISIS's TRANSX / TRANSY

#: How far the focal-plane steps of our rays may stray from ISIS's TRANS (relative):
#: lens distortion and Hayabusa2 ONC's 1.4 % image -> ground scale; a ray turned 180
#: degrees is 2 off, a mirrored one 1.4.
ORIENTATION = 0.03


@pytest.mark.parametrize("name", FRAME_CASES or ["(no instrument data)"])
def test_frame_case_looks_as_isis(name):
    from csm2map_core.camera import sensor_from_isd
    from csm2map_core.isd.naif.furnish import furnished

    need(instruments_root())
    ours, error, _ = our_isd(name)
    assert ours is not None, error
    case = load_case(name)
    label, naif = _label(case)
    z_direction = -1.0 if name in MINUS_Z else 1.0
    f = ours["focal_length_model"]["focal_length"]
    model = sensor_from_isd(ours)
    lines_n, samples_n = ours["image_lines"], ours["image_samples"]
    ll, ss = np.meshgrid([0.25 * lines_n, 0.5 * lines_n, 0.75 * lines_n],
                         [0.25 * samples_n, 0.5 * samples_n, 0.75 * samples_n],
                         indexing="ij")
    look = model.look_vector(ll.ravel(), ss.ravel())
    with furnished(case.kernels):
        import spiceypy

        body_frame = int(naif.get("BODY_FRAME_CODE") or spiceypy.cidfrm(
            spiceypy.bods2c(case.meta["target"]))[0])
        lc = _to_frame(look, body_frame, _isis_frame(name, label),
                       ours["center_ephemeris_time"])
        trans = _trans(naif, _ikid(label))
    # ISIS's side of the lens: its look is (ux, uy, zDirection f)
    assert np.all(z_direction * lc[:, 2] > 0.0)
    # CameraGroundMap::GetXY: x = lookC_x f' / lookC_z with f' = zDirection f
    fz = z_direction * abs(f)
    x = (fz * lc[:, 0] / lc[:, 2]).reshape(3, 3)
    y = (fz * lc[:, 1] / lc[:, 2]).reshape(3, 3)
    d_sample = 0.5 * samples_n * ours["detector_sample_summing"]
    d_line = 0.5 * lines_n * ours["detector_line_summing"]
    steps = np.array([[(x[1, 2] - x[1, 0]) / d_sample, (x[2, 1] - x[0, 1]) / d_line],
                      [(y[1, 2] - y[1, 0]) / d_sample, (y[2, 1] - y[0, 1]) / d_line]])
    isis = trans[:, 1:]
    assert np.linalg.norm(steps - isis) / np.linalg.norm(isis) < ORIENTATION, (steps, isis)
    assert math.copysign(1.0, f) == z_direction  # the ISD's f: UndistortedFocalPlaneZ


def test_reversed_rays_are_reported(caplog):
    """ale's ISD of an ISIS -Z camera (+f) gets the warning; ours (-f) does not."""
    from csm2map_core.camera import sensor_from_isd

    name = "lor_0034974380_0x630_sci_1"
    need(instruments_root() / name)
    ours, error, _ = our_isd(name)
    assert ours is not None, error
    with caplog.at_level("WARNING", logger="csm2map_core.camera.frame"):
        sensor_from_isd(load_case(name).expected())
        assert [r.message for r in caplog.records if "180 degrees" in r.message]
        caplog.clear()
        sensor_from_isd(ours)
        assert not caplog.records
