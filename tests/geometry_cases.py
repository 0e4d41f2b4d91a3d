"""Seam, pole and crop fixtures made from real ISDs and cubes (tests' helper).

A real ISD is moved by rotating the body frame: every body-fixed quantity (the sensor
positions, the sensor -> body rotation) turns by one rotation ``R``, so the image keeps
its shape, its pixel scale and its camera, and lands where a case needs it (on the 180
meridian, on the 0/360 meridian, on a pole). The rotation is folded into
``body_rotation.constant_rotation`` (the camera models read the body rotation as
``constant_rotation * R(q(t))``).

Pixels are ramps: band 1 holds the CSM line of each pixel centre, band 2 its sample
(plus OFFSET). Bilinear interpolation reproduces a linear function exactly, so a
projected pixel's two DNs *are* the input coordinates it was sampled at: a streak, a
shift or a lost column shows as DNs that differ from the exact coordinates.

Crops, reductions and enlargements are written with our cube writer and the AlphaCube
group ISIS's ``crop``, ``reduce`` and ``enlarge`` write (SubArea, AlphaCube::Rehash; see
docs/seams_poles_crops.md), chains included.
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from csm2map_core.camera import sensor_from_isd
from csm2map_core.cube.reader import open_cube
from csm2map_core.cube.writer import TableSpec, write_cube
from csm2map_core.shape.ground import image_points_to_ground
from csm2map_core.shape.models import EllipsoidShape, latlon_to_xyz

#: Band 1 holds OFFSET + line, band 2 OFFSET + sample (CSM coordinates of the pixel
#: centre): bilinear sampling of the cube gives back the coordinates it sampled at.
OFFSET = 1.0


# ----------------------------------------------------------------- moving an ISD


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation matrix that turns direction ``a`` into direction ``b``."""
    a = np.asarray(a, float) / np.linalg.norm(a)
    b = np.asarray(b, float) / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(a @ b)
    s = float(np.linalg.norm(v))
    if s < 1e-15:
        if c > 0:
            return np.eye(3)
        axis = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return 2.0 * np.outer(axis, axis) - np.eye(3)
    k = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + k + k @ k * ((1.0 - c) / (s * s))


def rotate_z(degrees: float) -> np.ndarray:
    """Rotation about the body's spin axis: longitudes grow by ``degrees``."""
    t = math.radians(degrees)
    return np.array([[math.cos(t), -math.sin(t), 0.0], [math.sin(t), math.cos(t), 0.0],
                     [0.0, 0.0, 1.0]])


def rotated_isd(isd: dict[str, Any], rotation: np.ndarray) -> dict[str, Any]:
    """A copy of ``isd`` whose body frame is turned by ``rotation`` (body-fixed)."""
    out = copy.deepcopy(isd)
    body = out["body_rotation"]
    constant = np.asarray(body.get("constant_rotation", np.eye(3).ravel()), float)
    body["constant_rotation"] = (rotation @ constant.reshape(3, 3)).ravel().tolist()
    return out


def centre_ground(isd: dict[str, Any], line: float | None = None,
                  sample: float | None = None) -> np.ndarray:
    """Body-fixed point (m) seen at CSM (line, sample), the image centre by default."""
    sensor = sensor_from_isd(isd)
    lines, samples = sensor.image_size
    line = lines / 2 if line is None else line
    sample = samples / 2 if sample is None else sample
    shape = EllipsoidShape(sensor.triaxial_radii)
    return image_points_to_ground(sensor, shape, [line], [sample])[0]


def moved_isd(isd: dict[str, Any], lat: float, lon: float, *, line: float | None = None,
              sample: float | None = None) -> dict[str, Any]:
    """``isd`` rotated so that image point (line, sample) (default the centre) sees
    planetocentric ``lat``, east ``lon`` (degrees)."""
    target = latlon_to_xyz(np.array(lat), np.array(lon), np.array(1.0))
    return rotated_isd(isd, rotation_between(centre_ground(isd, line, sample), target))


def longitude_shifted_isd(isd: dict[str, Any], lon: float, *, line: float | None = None,
                          sample: float | None = None) -> dict[str, Any]:
    """``isd`` turned about the spin axis so that (line, sample) sees east ``lon``
    (latitudes unchanged)."""
    g = centre_ground(isd, line, sample)
    return rotated_isd(isd, rotate_z(lon - math.degrees(math.atan2(g[1], g[0]))))


def narrowed_line_scan_isd(isd: dict[str, Any], first: int, samples: int) -> dict[str, Any]:
    """A line scanner's ISD cut to ``samples`` detector columns from column ``first``
    (what a sample crop's AlphaCube does to the ISD): a small image with the same
    trajectory, timing and camera."""
    out = copy.deepcopy(isd)
    out["image_samples"] = int(samples)
    out["starting_detector_sample"] = (float(isd["starting_detector_sample"])
                                       + first * float(isd["detector_sample_summing"]))
    return out


# ----------------------------------------------------------------- cubes


def ramp_image(lines: int, samples: int) -> np.ndarray:
    """(2, lines, samples) float32: OFFSET + the line, OFFSET + the sample of each pixel
    centre (CSM)."""
    line = np.arange(lines, dtype=np.float64)[:, None] + 0.5
    sample = np.arange(samples, dtype=np.float64)[None, :] + 0.5
    return np.stack([np.broadcast_to(OFFSET + line, (lines, samples)),
                     np.broadcast_to(OFFSET + sample, (lines, samples))]).astype(np.float32)


def ramp_cube(path: Path, isd: dict[str, Any], target: str) -> tuple[Path, Path]:
    """A Real cube of the ISD's size holding the ramp, and the ISD beside it (JSON)."""
    image = ramp_image(int(isd["image_lines"]), int(isd["image_samples"]))
    cube = write_cube(path, image, groups={"Instrument": {"TargetName": target}})
    isd_path = path.with_suffix(".json")
    isd_path.write_text(json.dumps(isd))
    return cube, isd_path


def load_isd_json(path: Path) -> dict[str, Any]:
    return json.loads(Path(path).read_text())


# ----------------------------------------------------------------- AlphaCube


def _alpha_axis(group: dict[str, Any] | None, size: int, axis: str) -> tuple[float, float]:
    """(start, slope) of one axis of an AlphaCube: alpha = start + slope (beta - 0.5)."""
    if not group:
        return 0.5, 1.0
    start = float(group[f"AlphaStarting{axis}"])
    end = float(group[f"AlphaEnding{axis}"])
    return start, (end - start) / int(group[f"Beta{axis}s"])


def sub_area_alpha(parent_alpha: dict[str, Any] | None, parent_shape: tuple[int, int],
                   child_shape: tuple[int, int], start: tuple[float, float],
                   end: tuple[float, float]) -> dict[str, Any]:
    """The AlphaCube ISIS writes for a child whose pixel-edge box in the parent's ISIS
    coordinates is ``start``..``end`` ((line, sample) each): SubArea's AlphaCube
    (parent samples/lines, box) rehashed onto the parent's own AlphaCube."""
    lines, samples = parent_shape
    out: dict[str, Any] = {}
    for k, axis in enumerate(("Line", "Sample")):
        a0, slope = _alpha_axis(parent_alpha, parent_shape[k], axis)
        out[f"AlphaStarting{axis}"] = a0 + slope * (start[k] - 0.5)
        out[f"AlphaEnding{axis}"] = a0 + slope * (end[k] - 0.5)
    out["AlphaSamples"] = int(parent_alpha["AlphaSamples"]) if parent_alpha else samples
    out["AlphaLines"] = int(parent_alpha["AlphaLines"]) if parent_alpha else lines
    out["BetaSamples"], out["BetaLines"] = child_shape[1], child_shape[0]
    order = ("AlphaSamples", "AlphaLines", "AlphaStartingSample", "AlphaStartingLine",
             "AlphaEndingSample", "AlphaEndingLine", "BetaSamples", "BetaLines")
    return {k: out[k] for k in order}


def _copy_parts(parent) -> dict[str, Any]:
    """Groups (AlphaCube left out), NaifKeywords and tables of a cube, for a child."""
    groups = {name: parent.group(name) for name in ("Instrument", "BandBin", "Kernels")
              if parent.group(name) is not None}
    tables = [TableSpec(n, parent.table(n).fields, parent.table(n).keywords)
              for n in parent.table_names()]
    objects = {"NaifKeywords": parent.naif_keywords()} if parent.naif_keywords() else {}
    return {"groups": groups, "tables": tables, "objects": objects}


def crop_cube(parent_path: Path, out: Path, *, line: int, sample: int, nlines: int,
              nsamples: int) -> Path:
    """ISIS ``crop`` (1-based start, counts, increments 1) with its SPICE and AlphaCube."""
    parent = open_cube(parent_path)
    _, lines, samples = parent.shape
    values, special = [], []
    for band in range(1, parent.shape[0] + 1):
        v, s = parent.read(band, lines=(line - 1, line - 1 + nlines),
                           samples=(sample - 1, sample - 1 + nsamples))
        values.append(v)
        special.append(s)
    parts = _copy_parts(parent)
    parts["groups"]["AlphaCube"] = sub_area_alpha(
        parent.alpha_cube(), (lines, samples), (nlines, nsamples),
        (line - 0.5, sample - 0.5), (line + nlines - 0.5, sample + nsamples - 0.5))
    return write_cube(out, np.stack(values), special=np.stack(special),
                      pixel_type="Real", **parts)


def reduce_cube(parent_path: Path, out: Path, factor: int) -> Path:
    """ISIS ``reduce`` by an integer ``factor`` (ALGORITHM=AVERAGE, whole blocks): each
    output pixel is the mean of a ``factor`` x ``factor`` block; AlphaCube as SubArea."""
    parent = open_cube(parent_path)
    bands, lines, samples = parent.shape
    if lines % factor or samples % factor:
        raise ValueError("the test's reduce takes whole blocks only")
    ol, os_ = lines // factor, samples // factor
    values = []
    for band in range(1, bands + 1):
        v, _ = parent.read(band)
        values.append(v.reshape(ol, factor, os_, factor).mean(axis=(1, 3)))
    parts = _copy_parts(parent)
    parts["groups"]["AlphaCube"] = sub_area_alpha(
        parent.alpha_cube(), (lines, samples), (ol, os_), (0.5, 0.5),
        (lines + 0.5, samples + 0.5))
    return write_cube(out, np.stack(values).astype(np.float32), pixel_type="Real", **parts)


def enlarge_cube(parent_path: Path, out: Path, factor: int) -> Path:
    """ISIS ``enlarge`` by an integer ``factor``: bilinear samples of the parent at
    ``(beta - 0.5) / factor + 0.5`` (ISIS coordinates, Enlarge::Xform); AlphaCube as
    SubArea."""
    parent = open_cube(parent_path)
    bands, lines, samples = parent.shape
    ol, os_ = lines * factor, samples * factor
    # CSM coordinates of the child's pixel centres in the parent
    li = (np.arange(ol) + 0.5) / factor
    si = (np.arange(os_) + 0.5) / factor
    values = []
    for band in range(1, bands + 1):
        v, _ = parent.read(band)
        values.append(_bilinear(v.astype(np.float64), li, si))
    parts = _copy_parts(parent)
    parts["groups"]["AlphaCube"] = sub_area_alpha(
        parent.alpha_cube(), (lines, samples), (ol, os_), (0.5, 0.5),
        (lines + 0.5, samples + 0.5))
    return write_cube(out, np.stack(values).astype(np.float32), pixel_type="Real", **parts)


def _bilinear(v: np.ndarray, li: np.ndarray, si: np.ndarray) -> np.ndarray:
    """``v`` at CSM (li, si) on a grid, bilinear, edges clamped (a linear ramp stays
    exact inside; the test reads only the inside)."""
    lines, samples = v.shape
    fl = np.clip(li - 0.5, 0, lines - 1)
    fs = np.clip(si - 0.5, 0, samples - 1)
    l0 = np.minimum(np.floor(fl).astype(int), lines - 2)
    s0 = np.minimum(np.floor(fs).astype(int), samples - 2)
    tl = (fl - l0)[:, None]
    ts = (fs - s0)[None, :]
    a = v[l0][:, s0]
    b = v[l0][:, s0 + 1]
    c = v[l0 + 1][:, s0]
    d = v[l0 + 1][:, s0 + 1]
    return a * (1 - tl) * (1 - ts) + b * (1 - tl) * ts + c * tl * (1 - ts) + d * tl * ts


# ----------------------------------------------------------------- the check


def against_dense(projector, window=None) -> dict[str, float]:
    """A ramp cube's product (default settings, bilinear) against the exact projection.

    The reference is the camera evaluated at every output pixel (what ``--dense``
    does): its coordinates give the exact valid mask (inside the image) and, through
    the ramp, the exact DNs. Returns the number of pixels whose mask differs from the
    exact one and from the dense product's (pixels within 1e-6 px of the image edge
    are not counted), the largest line and sample error of the product's pixels whose
    bilinear window lies inside the image, and how many pixels are valid.
    """
    from csm2map_core.cube import special as sp

    window = window or projector.grid
    dense = projector.with_params(dense=True)
    bands = [projector.project(window, band=b) for b in (1, 2)]
    exact = [dense.project(window, band=b) for b in (1, 2)]
    x, y = window.pixel_centres()
    xx, yy = np.meshgrid(x, y)
    line, sample = projector.map_to_image(xx, yy)
    line, sample = line.reshape(window.shape), sample.reshape(window.shape)
    lines, samples = projector.sensor.image_size
    with np.errstate(invalid="ignore"):
        edge = np.fmin(np.fmin(line, lines - line), np.fmin(sample, samples - sample))
        inside = edge >= 0
        sure = ~(np.abs(edge) < 1e-6)
        interior = edge >= 0.5 + 0.02
    valid = bands[0].special != sp.NULL
    dense_valid = exact[0].special != sp.NULL
    got_line = bands[0].values.astype(np.float64) - OFFSET
    got_sample = bands[1].values.astype(np.float64) - OFFSET
    use = interior & valid
    return {
        "valid": int(valid.sum()),
        "mask_vs_exact": int((sure & (valid != inside)).sum()),
        "mask_vs_dense": int((sure & (valid != dense_valid)).sum()),
        "line_error": float(np.abs(got_line - line)[use].max()) if use.any() else 0.0,
        "sample_error": float(np.abs(got_sample - sample)[use].max()) if use.any() else 0.0,
        "dense_error": float(max(np.abs(exact[0].values - OFFSET - line)[interior].max(),
                                 np.abs(exact[1].values - OFFSET - sample)[interior].max()))
        if interior.any() else 0.0,
    }


def outline_latlon(isd: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """Planetocentric latitude and east longitude (0..360) of every pixel edge on the
    image's outline: where ISIS's camera walk finds the ground range of an image that
    sees the body everywhere."""
    from csm2map_core.shape.models import xyz_to_latlon

    sensor = sensor_from_isd(isd)
    lines, samples = sensor.image_size
    s = np.arange(samples + 1, dtype=np.float64)
    ln = np.arange(lines + 1, dtype=np.float64)
    line = np.concatenate([np.zeros_like(s), np.full_like(s, lines), ln, ln])
    sample = np.concatenate([s, s, np.zeros_like(ln), np.full_like(ln, samples)])
    ground = image_points_to_ground(sensor, EllipsoidShape(sensor.triaxial_radii), line,
                                    sample)
    lat, lon, _ = xyz_to_latlon(ground)
    return lat, lon


def in_domain(lon: np.ndarray, domain: int) -> np.ndarray:
    """East longitudes in 0..360 put in a LongitudeDomain (360 or 180)."""
    lon = np.asarray(lon, float)
    return np.where(lon > 180.0, lon - 360.0, lon) if domain == 180 else lon


def snapped(min_x: float, max_x: float, min_y: float, max_y: float, res: float
            ) -> tuple[float, float, int, int]:
    """ProjectionFactory::CreateForCube's corner and size: (ULX, ULY, samples, lines)."""
    ulx, uly = min_x, max_y
    if abs(math.fmod(min_x, res)) > 1e-6 and res - abs(math.fmod(min_x, res)) > 1e-6:
        ulx = math.floor(min_x / res) * res
    if abs(math.fmod(max_y, res)) > 1e-6 and res - abs(math.fmod(max_y, res)) > 1e-6:
        uly = math.ceil(max_y / res) * res
    return ulx, uly, int((max_x - ulx) / res + 0.5), int((uly - min_y) / res + 0.5)


def local_radius(lat_deg: float, a: float, b: float) -> float:
    """The ellipse's radius at a latitude (ISIS's LocalRadius, latitude as given)."""
    t = math.radians(lat_deg)
    return a * b / math.hypot(b * math.cos(t), a * math.sin(t))


def global_dem(path: Path, a: float, b: float, degrees: float = 2.0) -> Path:
    """A global SimpleCylindrical radius DEM (metres) whose rows run past both poles by
    one pixel (filled, as ISIS's demprep pads them, with the radius beyond the pole):
    radius = b + 800 (x + 0.5 y + 0.3 z) over the unit vector, smooth across the poles
    and the 0/360 seam."""
    res = a * math.radians(degrees)
    lat = 90.0 + degrees - degrees * (np.arange(int(180 / degrees) + 2) + 0.5)
    lon = degrees * (np.arange(int(360 / degrees)) + 0.5)
    la, lo = np.meshgrid(np.radians(lat), np.radians(lon), indexing="ij")
    x, y, z = np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)
    radius = (b + 800.0 * (x + 0.5 * y + 0.3 * z)).astype(np.float32)
    mapping = {"ProjectionName": "SimpleCylindrical", "CenterLongitude": 180.0,
               "TargetName": "Mars", "EquatorialRadius": a, "PolarRadius": b,
               "LatitudeType": "Planetocentric", "LongitudeDirection": "PositiveEast",
               "LongitudeDomain": 360, "MinimumLatitude": -90.0, "MaximumLatitude": 90.0,
               "MinimumLongitude": 0.0, "MaximumLongitude": 360.0,
               "UpperLeftCornerX": -math.pi * a, "UpperLeftCornerY": a * math.radians(
                   90.0 + degrees), "PixelResolution": res,
               "Scale": 1.0 / degrees}
    return write_cube(path, radius, groups={"Mapping": mapping})


def dem_radius(lat_c: np.ndarray, lon_e: np.ndarray, b: float) -> np.ndarray:
    """:func:`global_dem`'s radius function at (ocentric lat, east lon)."""
    la, lo = np.radians(lat_c), np.radians(lon_e)
    return b + 800.0 * (np.cos(la) * np.cos(lo) + 0.5 * np.cos(la) * np.sin(lo)
                        + 0.3 * np.sin(la))
