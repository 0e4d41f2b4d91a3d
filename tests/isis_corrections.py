"""Where ale's expected ISD is wrong for CSM and ISIS says otherwise: the corrections.

cam2map equivalence is the goal, so our drivers follow ISIS's camera classes; where
ale's expected ISD departs from them, the acceptance test applies the correction
below to the expected ISD before comparing (and reports the raw difference too); where
no ISD can give ale's model ISIS's map, ours is compared with the map removed
(``on_ours``) and the map is held to ISIS's formula elsewhere.
Every correction names its evidence: the ISIS file and function that define the
quantity. Values come from the expected ISD itself (its ``naif_keywords`` hold the
IK / IAK values ale read), never from our drivers, so a correction cannot hide a bug of
ours; where ISIS's quantity lies outside what an ISD key can carry (an exposure time
ISIS computes differently) the correction takes the ephemeris blocks from our ISD and
says so, and only the rest of the camera is compared.

Common classes (docs/conventions.md, "Instrument corrections"; ale PR #739 / #740 make
the same fix):

- ``HALF_PIXEL``: ISIS's CameraFocalPlaneMap origin (``SetDetectorOrigin``) is an ISIS
  pixel coordinate, first pixel centre at 1; usgscsm's ``detector_center`` is CSM,
  first pixel centre at 0.5: ale copies BORESIGHT_SAMPLE/LINE without the -0.5.
- ``RADIAL_OD_K``: ISIS's CameraDistortionMap (``SetDistortion``) reads INS<ik>_OD_K;
  ale's driver for the instrument drops it (``radial [0, 0, 0]`` or none).
- ``minus_z``: ISIS's distortion map of the camera has zDirection -1, so ISIS's ray for
  the undistorted focal-plane point (x, y) is R (x, y, -f); usgscsm's is R (x, y, f) with
  the ISD's focal length f, so ISIS's camera is the ISD with focal length -f. ale writes
  +f: its ray points away from the body, and the line through it meets the body along
  R (-x, -y, -f), the image turned 180 degrees about the boresight (docs/conventions.md,
  "Look direction"; tests/test_look_direction.py checks our rays against ISIS's chain).
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["Correction", "CORRECTIONS", "corrected"]

Isd = dict[str, Any]


@dataclass(frozen=True)
class Correction:
    """One documented change to ale's expected ISD; ``replaces``: the ephemeris blocks it
    takes from our ISD (tests/ephemeris_check.py then checks ours against ale's there)."""

    what: str
    evidence: str  # ISIS file: function
    apply: Callable[[Isd, Isd], None]  # (expected, ours) -> edits expected in place
    replaces: tuple[str, ...] = ()
    on_ours: bool = False  # edits (a copy of) our ISD instead: apply(ours, expected)


def _keyword(isd: Isd, name: str) -> Any:
    value = isd["naif_keywords"][name]
    return value[0] if isinstance(value, list) and len(value) == 1 else value


def half_pixel(expected: Isd, ours: Isd) -> None:
    expected["detector_center"]["line"] -= 0.5
    expected["detector_center"]["sample"] -= 0.5


HALF_PIXEL = Correction(
    "detector centre: ISIS boresight (1-based pixel centre) - 0.5 for CSM",
    "isis/src/base/objs/CameraFocalPlaneMap/CameraFocalPlaneMap.cpp: SetDetectorOrigin "
    "(ISIS pixel coordinates); docs/conventions.md, Pixel origins",
    half_pixel,
)


def radial_od_k(ikid: int) -> Correction:
    def apply(expected: Isd, ours: Isd) -> None:
        k = list(_keyword(expected, f"INS{ikid}_OD_K"))
        expected["optical_distortion"] = {"radial": {"coefficients": (k + [0.0] * 3)[:3]}}
    return Correction(f"radial distortion INS{ikid}_OD_K, which ale drops",
                      "isis/src/base/objs/CameraDistortionMap/CameraDistortionMap.cpp: "
                      "SetDistortion (reads INS<ik>_OD_K)", apply)


_STATES = ("instrument_position", "instrument_pointing", "body_rotation", "sun_position")


def _from_ours(keys: tuple[str, ...]) -> Callable[[Isd, Isd], None]:
    def apply(expected: Isd, ours: Isd) -> None:
        for key in keys:
            expected[key] = copy.deepcopy(ours[key])
    return apply


def ephemeris_from_ours(why: str, evidence: str) -> Correction:
    """ISIS's exposure time differs from ale's: compare the camera, not the ephemeris."""
    keys = ("center_ephemeris_time", *_STATES)
    return Correction(f"exposure time: {why} (ephemeris compared as ours)", evidence,
                      _from_ours(keys), _STATES)


def states_from_ours(why: str, evidence: str,
                     keys: tuple[str, ...] = _STATES) -> Correction:
    """ale samples the states too coarsely for this image: its timing kept, our states."""
    return Correction(f"ephemeris sampling: {why} (states compared as ours)", evidence,
                      _from_ours(keys), keys)


def timing_from_ours(why: str, evidence: str) -> Correction:
    """ISIS times the lines differently: our line times and states, ale's camera."""
    keys = ("starting_ephemeris_time", "center_ephemeris_time", "line_scan_rate", *_STATES)
    return Correction(f"line times: {why} (timing and states compared as ours)", evidence,
                      _from_ours(keys), _STATES)


def radial(coefficients: list[float], what: str, evidence: str) -> Correction:
    return Correction(what, evidence, lambda e, o: e.update(
        optical_distortion={"radial": {"coefficients": list(coefficients)}}))


def _isis_block(name: str, **keywords: str) -> Callable[[Isd, Isd], None]:
    """Set ``optical_distortion`` to our ``name`` block, each field the expected ISD's
    own naif_keywords value of the IK keyword given for it."""
    def apply(expected: Isd, ours: Isd) -> None:
        expected["optical_distortion"] = {name: {
            field: list(_keyword(expected, key)) for field, key in keywords.items()}}
    return apply


FOCAL_MM = Correction(
    "focal length: the IK holds metres, ISIS multiplies by 1000 (ale uses it as mm)",
    "isis/src/hayabusa/objs/HayabusaAmicaCamera/HayabusaAmicaCamera.cpp and "
    "HayabusaNirsCamera.cpp: SetFocalLength(FocalLength() * 1000.0)",
    lambda e, o: e["focal_length_model"].update(
        focal_length=e["focal_length_model"]["focal_length"] * 1000.0))

ZDIRECTION = ("isis/src/base/objs/CameraDistortionMap/CameraDistortionMap.cpp: "
              "UndistortedFocalPlaneZ (zDirection x FocalLength); "
              "isis/src/base/objs/CameraGroundMap/CameraGroundMap.cpp: SetFocalPlane "
              "(look (ux, uy, UndistortedFocalPlaneZ)), GetXY, LookCtoFocalPlaneXY; ")


def minus_z(camera: str) -> Correction:
    """The camera looks along -Z in ISIS (``camera``: the file and function that build
    its distortion map with zDirection -1): focal length -|f| (module docstring)."""
    return Correction(
        "look direction: ISIS's ray is R (x, y, -f) (zDirection -1), usgscsm's R (x, y, f): "
        "focal length -f; ale writes +f, whose ray points away from the body (the image "
        "turned 180 degrees about the boresight)", ZDIRECTION + camera,
        lambda e, o: e["focal_length_model"].update(
            focal_length=-abs(e["focal_length_model"]["focal_length"])))


CLEMENTINE = "isis/src/clementine/objs/"
UVVIS_DISTORTION = Correction(
    "distortion: ClementineUvvisDistortionMap, radial INS_OD_K about INS_PP plus "
    "decentering INS_DECENTER (our clementineuvvis block); ale has none",
    CLEMENTINE + "UvvisCamera/UvvisCamera.cpp: UvvisCamera::UvvisCamera; "
    "ClementineUvvisDistortionMap.cpp: SetFocalPlane, SetUndistortedFocalPlane",
    _isis_block("clementineuvvis", principal_point="INS-40021_PP",
                coefficients="INS-40021_OD_K", decentering="INS-40021_DECENTER"))
NIR_RADIAL = radial([0.0, 0.0006364, 0.0], "radial distortion [0, -K1, 0] with ISIS's K1 = "
                    "-0.0006364; ale has none",
                    CLEMENTINE + "NirCamera/NirCamera.cpp: NirCamera::NirCamera "
                    "(new RadialDistortionMap(this, -0.0006364))")

def _juno_radtan(e: Isd) -> list[float]:
    f, p = e["focal_length_model"]["focal_length"], _keyword(e, "INS-61500_PIXEL_PITCH")
    k1, k2 = _keyword(e, "INS-61500_DISTORTION_K1"), _keyword(e, "INS-61500_DISTORTION_K2")
    return [k1 * f**2 / p**2, k2 * f**4 / p**4, 0.0, 0.0, 0.0]


VIKING_ORIGIN = Correction(
    "detector origin: ISIS pixel (602, 528), CSM (601.5, 527.5); ale writes 0, 0",
    "isis/src/viking/objs/VikingCamera/VikingCamera.cpp: VikingCamera "
    "(focalMap->SetDetectorOrigin(602.0, 528.0))",
    lambda e, o: e.update(detector_center={"line": 527.5, "sample": 601.5}))


DETECTOR_LINE_0 = Correction(
    "detector line 0: ISIS images a line scanner on the focal plane's detector line offset "
    "(0 unless the camera sets one; the starting detector line is not used); ale writes 1",
    "isis/src/base/objs/LineScanCameraDetectorMap/LineScanCameraDetectorMap.cpp: SetParent "
    "(p_detectorLine = FocalPlaneMap()->DetectorLineOffset()); "
    "isis/src/kaguya/objs/KaguyaTcCamera/KaguyaTcCamera.cpp: KaguyaTcCamera (no offset)",
    lambda e, o: e.update(starting_detector_line=0.0))


def sample_half_pixel(what: str, evidence: str) -> Correction:
    """ISIS's origin sample is an ISIS pixel coordinate; the line is used as it is."""
    return Correction(f"detector centre sample - 0.5: {what}", evidence,
                      lambda e, o: e["detector_center"].update(
                          sample=e["detector_center"]["sample"] - 0.5))


def _m3(expected: Isd, ours: Isd) -> None:
    expected["optical_distortion"] = {"chandrayaan1m3": {
        "principal_point": list(_keyword(expected, "INS-86520_PP")),
        "coefficients": list(_keyword(expected, "INS-86520_OD_K")),
        "decentering": list(_keyword(expected, "INS-86520_DECENTER"))}}


M3_CAMERA = "isis/src/chandrayaan1/objs/Chandrayaan1M3Camera/"
KAGUYA_MI = "isis/src/kaguya/objs/KaguyaMiCamera/"
HIRISE = "isis/src/mro/objs/HiriseCamera/HiriseCamera.cpp: HiriseCamera "


def _hirise(expected: Isd, ours: Isd) -> None:
    # The label of PSP_001446_1790_BG12_0: Tdi = 64, Summing = 4, ChannelNumber = 0,
    # CpmmNumber = 4 (CCD 12, focal-plane code -74612); the ISD does not carry them.
    tdi, summing = 64, 4
    expected.update(
        focal2pixel_lines=list(_keyword(expected, "INS-74612_ITRANSL")),
        focal2pixel_samples=list(_keyword(expected, "INS-74612_ITRANSS")),
        detector_center={"line": 0.0, "sample": 1024.0},
        starting_detector_line=-64.0 + tdi / 2.0,
        starting_detector_sample=1024.0,
        detector_sample_summing=summing,
        detector_line_summing=summing)


def _kaguya_mi(expected: Isd, ours: Isd) -> None:
    ik = _mi_code(expected)
    center = _keyword(expected, f"INS{ik}_CENTER")
    boresight = _keyword(expected, f"INS{ik}_BORESIGHT")
    expected["detector_center"] = {"line": center[1] - 1.0, "sample": center[0] - 0.5}
    expected["starting_detector_line"] = 0.0
    expected["starting_detector_sample"] = 0.0
    expected["optical_distortion"] = {"kaguyami": {
        "x": list(_keyword(expected, f"INS{ik}_DISTORTION_COEF_X")),
        "y": list(_keyword(expected, f"INS{ik}_DISTORTION_COEF_Y")),
        "boresight_x": boresight[0], "boresight_y": boresight[1]}}


def _mvic_tdi(expected: Isd, ours: Isd) -> None:
    expected["detector_center"] = {"line": -16.5, "sample": 2500.0}
    block = expected["optical_distortion"]["legendre"]
    for name in ("COL", "ROW"):
        block[f"residual_{name.lower()}_coefficients"] = list(
            _keyword(expected, f"INS-98908_RESIDUAL_{name}_DIST_COEF"))


def _mi_code(isd: Isd) -> int:
    """The one MI band code -13133x / -13134x whose CENTER the ISD's naif_keywords hold."""
    codes = sorted({k[3:-7] for k in isd["naif_keywords"]
                    if k.startswith("INS-1313") and k.endswith("_CENTER")})
    base = [c for c in codes if c in ("-131331", "-131341")]
    return int((base or codes)[0])


#: case -> corrections (applied in order).
CORRECTIONS: dict[str, list[Correction]] = {
    "m0402852": [  # held back: written from ISIS, not from the answer
        Correction("focal plane: origin sample 1024.5 (CSM 1024), detector line 0, summing "
                   "CrosstrackSumming / DowntrackSumming (label: 8, 8), first detector sample "
                   "FirstLineSample (label: 1; CSM 0), no distortion",
                   "isis/src/mgs/objs/MocNarrowAngleCamera/MocNarrowAngleCamera.cpp: "
                   "MocNarrowAngleCamera (SetDetectorOrigin(1024.5, 0.0), "
                   "SetDetectorOffset(0.0, 0.0), SetDetectorSample/LineSumming, "
                   "SetStartingDetectorSample(ss), CameraDistortionMap without coefficients)",
                   lambda e, o: e.update(
                       detector_center={"line": 0.0, "sample": 1024.0},
                       starting_detector_line=0.0, starting_detector_sample=0.0,
                       detector_sample_summing=8, detector_line_summing=8,
                       optical_distortion={"radial": {"coefficients": [0.0, 0.0, 0.0]}})),
        Correction("line rate: LineExposureDuration x DowntrackSumming (label: 8); ale's "
                   "rate is LineExposureDuration (its start and centre times are ISIS's)",
                   "isis/src/mgs/objs/MocNarrowAngleCamera/MocNarrowAngleCamera.cpp: "
                   "MocNarrowAngleCamera (lineRate *= dsum)",
                   lambda e, o: e.update(line_scan_rate=[
                       [row[0], row[1], row[2] * 8.0] for row in e["line_scan_rate"]])),
        states_from_ours(
            "ale gives the pointing at the CK's own records (type 3, 4 s apart) and "
            "usgscsm interpolates them with Lagrange polynomials; the records bracketing the "
            "image's time window taken without the -1.15 s bias (the first 0.75 s after the "
            "first line, extrapolated before it) give exactly the held-back 0.37 px "
            "(tests/test_mgs_moc_na.py); ISIS evaluates the CK at every cached line time "
            "minus 1.15 s, between the records around it, as our samples do",
            "isis/src/mgs/objs/MocNarrowAngleCamera/MocNarrowAngleCamera.cpp: "
            "MocNarrowAngleCamera (instrumentRotation()->SetTimeBias(-1.15)); "
            "isis/src/base/objs/SpiceRotation/SpiceRotation.cpp: LoadCache, "
            "setEphemerisTimeMemcache (the CK at each cached time + bias, linear between); "
            "CSPICE ckgp (type 3: linear between records)", keys=("instrument_pointing",)),
    ],
    "I74199019RDR": [Correction(  # held back: written from ISIS, not from the answer
        "band 1 (TDI) focal plane with Kirk's empirical offsets: origin sample 160.5 - 0.021 "
        "(CSM 159.979), detector line 120.5 - 8.5 - 0.076 = 111.924; focal length 203.9213; "
        "ThemisIrDistortionMap band 1 (k 0.996005, alpha 0.00447623, 0.00107556)",
        "isis/src/odyssey/objs/ThemisIrCamera/ThemisIrCamera.cpp: ThemisIrCamera, SetBand "
        "(empiricalOffset, empiricalBoresightOffset, bandDetector_TDI); "
        "ThemisIrDistortionMap.cpp: ThemisIrDistortionMap, SetBand",
        lambda e, o: e.update(
            detector_center={"line": 0.0, "sample": 160.5 - 0.021 - 0.5},
            starting_detector_line=120.5 - 8.5 - 0.076,
            focal_length_model={"focal_length": 203.9213},
            optical_distortion={"themisir": {"band": 1, "k": 0.996005,
                                             "alpha1": 0.00447623, "alpha2": 0.00107556}}))],
    "mc3_0034948318_0x536_sci_1": [Correction(
        "focal plane origin ISIS (2500.5, -16.5), CSM (line -16.5, sample 2500); the "
        "detector's residual column / row distortion INS-98908_RESIDUAL_COL/ROW_DIST_COEF; "
        "ale writes 0, 0 and no residuals",
        "isis/src/newhorizons/objs/NewHorizonsMvicTdiCamera/NewHorizonsMvicTdiCamera.cpp: "
        "NewHorizonsMvicTdiCamera (SetDetectorOrigin(2500.5, -16.5); residual coefficients "
        "into NewHorizonsMvicTdiCameraDistortionMap)", _mvic_tdi)],
    "PSP_001446_1790_BG12_0": [Correction(
        "focal plane of the CCD (INS<-74600 - ccd>_ITRANS*, ale takes the instrument's "
        "-74699), origin sample 1024.5 (CSM 1024), detector line -64 + Tdi / 2, summing "
        "Summing, channel 0 from detector sample 1025 (CSM 1024); ale writes 0, 0, 1, 0",
        HIRISE + "(CameraFocalPlaneMap(this, -74600 - ccd), SetDetectorOrigin(1024.5, 0.0), "
        "SetDetectorOffset(0.0, ccdLine_c), SetDetectorSampleSumming / LineSumming(binMode), "
        "SetStartingDetectorSample(1025.0))", _hirise),
        states_from_ours(
            "ale gives the pointing at the 18 records of the type 3 CK (0.05 s apart) and "
            "usgscsm interpolates them with Lagrange polynomials, which do not follow the "
            "CK's linear interpolation between records (0.38 px look at HiRISE's 1 urad); "
            "ISIS caches the CK at the line times and interpolates linearly, as our 4001 "
            "samples do",
            "isis/src/base/objs/SpiceRotation/SpiceRotation.cpp: setEphemerisTimeMemcache "
            "(linear interpolation of the cached rotations); CSPICE ckgp (type 3: linear "
            "between records)", keys=("instrument_pointing",))],
    "MNA_2B2_01_04192S136E3573": [  # held back: written from ISIS, not from the answer
        Correction("focal plane: origin (INS_CENTER[0], INS_CENTER[1] - 1), ISIS pixels; "
                   "first detector sample 1, detector line 0; distortion polynomials in the "
                   "detector y (our kaguyami block), not in r (kaguyalism)",
                   KAGUYA_MI + "KaguyaMiCamera.cpp: KaguyaMiCamera (SetDetectorOrigin, "
                   "SetStartingDetectorSample(1.0)); KaguyaMiCameraDistortionMap.cpp: "
                   "SetFocalPlane", _kaguya_mi),
        timing_from_ours("ISIS starts at the UTC StartTime and steps by "
                         "CorrectedSamplingInterval",
                         KAGUYA_MI + "KaguyaMiCamera.cpp: KaguyaMiCamera "
                         "(iTime(StartTime), CorrectedSamplingInterval / 1000)"),
    ],
    "M3T20090630T083407_V03_RDN": [
        sample_half_pixel("ISIS origin INS-86520_BORESIGHT_SAMPLE (ISIS pixels)",
                          M3_CAMERA + "Chandrayaan1M3Camera.cpp: Chandrayaan1M3Camera "
                          "(focalMap->SetDetectorOrigin(sampleBoreSight, lineBoreSight))"),
        Correction("distortion: radial about INS_PP with INS_OD_K plus decentering "
                   "INS_DECENTER (our chandrayaan1m3 block); ale has none",
                   M3_CAMERA + "Chandrayaan1M3DistortionMap.cpp: SetFocalPlane", _m3),
    ],
    "TC1S2B0_01_06691S820E0465": [DETECTOR_LINE_0],
    "ch2_ohr_nrp_20251109T1108358871_d_img_d18": [states_from_ours(
        "ale samples StartTime..StopTime of the whole observation (15.58 s, 96125 lines; the "
        "label of this 100-line crop keeps them) at lines + 1 = 101 times, 961 lines apart, "
        "and the CK is interpolated over that; ours samples the crop's own 16 ms",
        "ale/drivers/chandrayaan_drivers.py: Chandrayaan2OHRCIsisLabelNaifSpiceDriver."
        "ephemeris_time (linspace(ephemeris_start_time, ephemeris_stop_time, lines + 1))")],
    "LUA3107H.161": [HALF_PIXEL, UVVIS_DISTORTION],
    "LHA0775Q.001": [HALF_PIXEL],
    "LNB4653M.093": [HALF_PIXEL, NIR_RADIAL],
    "LLA5391Q.209": [HALF_PIXEL],
    "m0126888978f7_2p": [
        HALF_PIXEL,
        Correction("radial distortion [0, -K1, 0] (ISIS: u = d (1 + K1 r^2)); ale has none",
                   "isis/src/near/objs/MsiCamera/MsiCamera.cpp: MsiCamera::MsiCamera "
                   "(new RadialDistortionMap(this, k1, 1))",
                   lambda e, o: e.update(optical_distortion={"radial": {"coefficients": [
                       0.0, -_keyword(e, "INS-93001_K1"), 0.0]}})),
    ],
    "hyb2_onc_20151203_084458_w2f_l2a": [HALF_PIXEL, Correction(
        "ours compared without its hyb2onc model: ISIS's Hyb2OncDistortionMap scales image "
        "-> ground by OD_K and leaves ground -> image the identity, which no ISD can give "
        "ale's model (tests/test_isis_distortions.py holds the model to ISIS's formula)",
        "isis/src/hayabusa2/objs/Hyb2OncCamera/Hyb2OncDistortionMap.cpp: SetFocalPlane, "
        "SetUndistortedFocalPlane (its loop never runs)",
        lambda o, e: o.update(optical_distortion={"radial": {"coefficients": [0.0] * 3}}),
        on_ours=True)],
    "st_2458542208_v": [HALF_PIXEL, FOCAL_MM],
    "AS15-M-1450": [minus_z("isis/src/apollo/objs/ApolloMetricCamera/"
                            "ApolloMetricDistortionMap.cpp: ApolloMetricDistortionMap "
                            "(CameraDistortionMap(parent, -1.0))"), Correction(
        "detector origin: the frame's middle, ISIS (ParentSamples / 2, ParentLines / 2), "
        "CSM - 0.5; ale writes 0, 0",
        "isis/src/apollo/objs/ApolloMetricCamera/ApolloMetricCamera.cpp: ApolloMetricCamera "
        "(SetDetectorOrigin(ParentSamples() / 2.0, ParentLines() / 2.0))",
        lambda e, o: e.update(detector_center={"line": e["image_lines"] / 2.0 - 0.5,
                                               "sample": e["image_samples"] / 2.0 - 0.5})),
        Correction("distortion: ApolloMetricDistortionMap, radial INS_OD_K about INS_PP plus "
                   "decentering INS_DECENTER (j1, j2, t0; our apollometric block); ale has none",
                   "isis/src/apollo/objs/ApolloMetricCamera/ApolloMetricCamera.cpp: "
                   "ApolloMetricCamera (new ApolloMetricDistortionMap(PP, OD_K, DECENTER)); "
                   "ApolloMetricDistortionMap.cpp: SetFocalPlane, SetUndistortedFocalPlane",
                   _isis_block("apollometric", principal_point="INS-915240_PP",
                               coefficients="INS-915240_OD_K",
                               decentering="INS-915240_DECENTER"))],
    "H0010_0023_SR2": [Correction(
        "detector origin: ISIS takes INS<ik>_CCD_CENTER as 0-based and adds 1 (ISIS 513.5, "
        "CSM 513); ale writes CCD_CENTER - 0.5",
        "isis/src/mex/objs/MexHrscSrcCamera/MexHrscSrcCamera.cpp: MexHrscSrcCamera "
        "(SetDetectorOrigin(CCD_CENTER[0] + 1.0, CCD_CENTER[1] + 1.0))",
        lambda e, o: e.update(detector_center={
            "line": _keyword(e, "INS-41220_CCD_CENTER")[1] + 0.5,
            "sample": _keyword(e, "INS-41220_CCD_CENTER")[0] + 0.5}))],
    "lor_0034974380_0x630_sci_1": [
        minus_z("isis/src/newhorizons/objs/NewHorizonsLorriCamera/NewHorizonsLorriCamera.cpp: "
                "NewHorizonsLorriCamera (new NewHorizonsLorriDistortionMap(..., -1))"),
        Correction("detector origin INS<ik>_CCD_CENTER + 1 (0-based in the IK), CSM + 0.5; "
                   "ale writes the BORESIGHT vector's x, y (0, 0)",
                   "isis/src/newhorizons/objs/NewHorizonsLorriCamera/NewHorizonsLorriCamera.cpp: "
                   "NewHorizonsLorriCamera (SetDetectorOrigin(CCD_CENTER + 1.0))",
                   lambda e, o: e.update(detector_center={
                       "line": _keyword(e, "INS-98301_CCD_CENTER")[1] + 0.5,
                       "sample": _keyword(e, "INS-98301_CCD_CENTER")[0] + 0.5})),
        Correction("distortion: NewHorizonsLorriDistortionMap, u = d (1 - e2 r^2 - e5 y - "
                   "e6 x) with INS<ik>_OOC_EM (our nhlorri block); ale has none",
                   "isis/src/newhorizons/objs/NewHorizonsLorriCamera/"
                   "NewHorizonsLorriDistortionMap.cpp: SetFocalPlane, SetUndistortedFocalPlane",
                   _isis_block("nhlorri", coefficients="INS-98301_OOC_EM")),
    ],
    "JNCR_2016240_01M06152_V01": [
        HALF_PIXEL,
        Correction("framelet start: ISIS detector line INS<filter>_FILTER_OFFSET (-61504: "
                   "284.52), CSM - 1; ale starts at 0",
                   "isis/src/juno/objs/JunoCamera/JunoCamera.cpp: JunoCamera "
                   "(detMap->SetStartingDetectorLine(FILTER_OFFSET))",
                   lambda e, o: e.update(starting_detector_line=_keyword(
                       e, "INS-61504_FILTER_OFFSET") - 1.0)),
        Correction("distortion: distorted = u (1 + K1/p^2 r^2 + K2/p^4 r^4), usgscsm radtan "
                   "[K1 f^2/p^2, K2 f^4/p^4, 0, 0, 0]; ale has none",
                   "isis/src/juno/objs/JunoCamera/JunoDistortionMap.cpp: SetDistortion, "
                   "SetUndistortedFocalPlane", lambda e, o: e.update(optical_distortion={
                       "radtan": {"coefficients": _juno_radtan(e)}})),
    ],
    "27265": [HALF_PIXEL],  # held back; Mariner10Camera: SetDetectorOrigin(BORESIGHT_*)
    **{case: [VIKING_ORIGIN] for case in ("f004a47", "f004b65", "f704b28", "f735a00")},
    "N1702360370_1": [ephemeris_from_ours(
        "ISIS takes UTC StartTime + ExposureDuration / 2 (the ISIS tables of this image, "
        "cubes/N1702360370_1_*.tbl, hold that time: ET 376938208.2564); ale's PDS3 driver "
        "is 15.6 ms earlier",
        "isis/src/cassini/objs/IssNACamera/IssNACamera.cpp: IssNACamera "
        "(str2et(StartTime) + ExposureDuration / 2)")],
    "mpf_0295610274_0x539_sci": [Correction(
        "detector origin: ISIS pixel (2500.5, 64.5), CSM (2500, 64); ale writes -1, 0",
        "isis/src/newhorizons/objs/NewHorizonsMvicFrameCamera/NewHorizonsMvicFrameCamera.cpp: "
        "NewHorizonsMvicFrameCamera (focalMap->SetDetectorOrigin(2500.5, 64.5))",
        lambda e, o: e.update(detector_center={"line": 64.0, "sample": 2500.0}))],
    "wac0000a1c4.uv.even": [
        Correction("detector origin: ISIS pixel (BORESIGHT + 1), CSM BORESIGHT + 0.5; ale "
                   "writes BORESIGHT - 0.5",
                   "isis/src/lro/objs/LroWideAngleCamera/LroWideAngleCamera.cpp: SetBand "
                   "(fplane->SetDetectorOrigin(boreSightSample + 1.0, boreSightLine + 1.0))",
                   lambda e, o: e.update(detector_center={
                       "line": _keyword(e, "INS-85641_BORESIGHT_LINE") + 0.5,
                       "sample": _keyword(e, "INS-85641_BORESIGHT_SAMPLE") + 0.5})),
        Correction("first detector sample INS<ik>_COLOR_SAMPLE_OFFSET (264; ISIS starting "
                   "sample 265); ale starts at 0",
                   "isis/src/lro/objs/LroWideAngleCamera/LroWideAngleCamera.cpp: "
                   "LroWideAngleCamera (dmap->SetStartingDetectorSample(sampOffset + 1))",
                   lambda e, o: e.update(starting_detector_sample=_keyword(
                       e, "INS-85626_COLOR_SAMPLE_OFFSET"))),
        Correction("framelet times: ISIS exposes framelet f at clock start + exposure / 2 + "
                   "f delay (the detector map's exposure duration stays 0); usgscsm adds "
                   "exposure / 2 to starting_ephemeris_time, which ale sets to that time",
                   "isis/src/lro/objs/LroWideAngleCamera/LroWideAngleCamera.cpp: "
                   "LroWideAngleCamera (p_etStart = et + exposure / 2); "
                   "isis/src/base/objs/PushFrameCameraDetectorMap/"
                   "PushFrameCameraDetectorMap.cpp: SetFramelet",
                   lambda e, o: e.update(starting_ephemeris_time=e["starting_ephemeris_time"]
                                         - e["exposure_duration"] / 2.0)),
        Correction("distortion: u = d (1 + k1 r^2 + k2 r^4 + k3 r^6) with the filter's OD_K "
                   "(``lrowac``); ale writes -OD_K as usgscsm radial, i.e. at r^0, r^2, r^4",
                   "isis/src/lro/objs/LroWideAngleCamera/LroWideAngleCameraDistortionMap.cpp: "
                   "SetFocalPlane",
                   lambda e, o: e.update(optical_distortion={"lrowac": {
                       "coefficients": _keyword(e, "INS-85641_OD_K")}})),
    ],
    "3133_med_res": [  # LoMediumCamera: SetDetectorOrigin(BoresightSample, ...)
        HALF_PIXEL,
        minus_z("isis/src/lo/objs/LoMediumCamera/LoMediumDistortionMap.cpp: "
                "LoMediumDistortionMap (CameraDistortionMap(parent, -1))"),
        Correction("distortion: LoMediumDistortionMap, radial in detector pixels about "
                   "INS<ik>_POINT_OF_SYMMETRY with INS<ik>_OD_K (our lomedium block); ale has "
                   "none",
                   "isis/src/lo/objs/LoMediumCamera/LoMediumCamera.cpp: LoMediumCamera "
                   "(distortionMap->SetDistortion(naifIkCode())); LoMediumDistortionMap.cpp: "
                   "SetDistortion, SetFocalPlane, SetUndistortedFocalPlane",
                   _isis_block("lomedium", point_of_symmetry="INS-533002_POINT_OF_SYMMETRY",
                               coefficients="INS-533002_OD_K"))],
    "3133_high_res_1": [  # LoHighCamera: SetDetectorOrigin(0.0, 0.0)
        HALF_PIXEL,
        minus_z("isis/src/lo/objs/LoHighCamera/LoHighDistortionMap.cpp: LoHighDistortionMap "
                "(CameraDistortionMap(parent, -1))")],
    "FC21A0038582_15170161546F6F": [
        Correction("distortion dawnfc [INS<ik>_RAD_DIST_COEFF]; ale's ISIS-label driver has none",
                   "isis/src/dawn/objs/DawnFcCamera/DawnFcCamera.cpp: DawnFcCamera "
                   "(new DawnFcDistortionMap(this, k)); DawnFcDistortionMap.cpp",
                   lambda e, o: e.update(optical_distortion={"dawnfc": {"coefficients": [
                       _keyword(e, "INS-203126_RAD_DIST_COEFF")]}})),
    ],
    "2392975548_lvl3_0": [
        FOCAL_MM,
        Correction("detector origin: ISIS detector pixel 0 of a detector that starts at 0 "
                   "(CSM centre 0.5 with starting pixel 0)",
                   "isis/src/hayabusa/objs/HayabusaNirsCamera/HayabusaNirsCamera.cpp: "
                   "HayabusaNirsCamera (SetDetectorOrigin(BORESIGHT), "
                   "SetStartingDetectorSample(0) / Line(0))",
                   lambda e, o: e.update(detector_center={"line": 0.5, "sample": 0.5})),
    ],
    "E6I0032": [
        HALF_PIXEL,
        Correction("radial distortion [0, -K1, 0] (ISIS: u = d (1 + K1 r^2); ale writes [K1])",
                   "isis/src/base/objs/RadialDistortionMap/RadialDistortionMap.cpp: "
                   "SetUndistortedFocalPlane; docs/conventions.md, Instrument corrections",
                   lambda e, o: e.update(optical_distortion={"radial": {"coefficients": [
                       0.0, -_keyword(e, "INS-77001_K1"), 0.0]}})),
    ],
}


def corrected(case: str, expected: Isd, ours: Isd) -> tuple[Isd, Isd, list[Correction]]:
    """Copies of ``expected`` and ``ours`` with the case's corrections applied, and the
    corrections."""
    fixes = CORRECTIONS.get(case, [])
    out, mine = copy.deepcopy(expected), copy.deepcopy(ours)
    for fix in fixes:
        if fix.on_ours:
            fix.apply(mine, expected)
        else:
            fix.apply(out, mine)
    return out, mine, fixes
