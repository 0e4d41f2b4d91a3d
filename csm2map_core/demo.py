"""The embedded demo: a synthetic, spiceinit'd frame-camera cube made by csm2map itself.

A 512 x 640 8-bit image of Mars taken by an imaginary camera ("CSM2MAP DEMO" /
"DEMOCAM") 900 km above Jezero-like terrain, looking 20 degrees off nadir, so that the
map product curves and has a footprint edge. The cube carries everything a real
spiceinit'd cube does: the four SPICE tables, a NaifKeywords object with the
instrument constants, a footprintinit-style polygon, and pixels that include Null and
saturated (Hrs) values. Its ground scene is painted on the body (craters and
streaks in lat/lon), so every projection of it looks like the same landscape.

``make_demo_cube(path)`` writes it deterministically; ``demo_cube()`` returns the
copy in ``assets/`` (or builds one in a cache folder when the package was installed
without the repository).
"""

from __future__ import annotations

import logging
import os
import tempfile
from collections.abc import Callable
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from shapely.geometry import MultiPolygon, Polygon

from .cube.writer import TableSpec, write_cube
from .isd.quaternions import matrix_to_quaternion

if TYPE_CHECKING:
    from .camera.base import SensorModel

__all__ = ["make_demo_cube", "demo_cube", "write_demo_dem", "DEMO_NAME"]

log = logging.getLogger(__name__)

DEMO_NAME = "demo_frame.cub"
_ASSETS = Path(__file__).resolve().parents[1] / "assets"

LINES, SAMPLES = 512, 640
IKID = -99001
FOCAL_MM = 350.0
PITCH_MM = 0.014
ET = 851_000_000.0  # 2026-12-21 (TDB seconds past J2000)
RADII_KM = (3396.19, 3396.19, 3376.20)
NADIR = (18.4, 77.5)  # ocentric lat, east lon of the sub-spacecraft point
ALTITUDE_KM = 900.0
OFF_NADIR_DEG = 20.0


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _geometry() -> tuple[np.ndarray, np.ndarray]:
    """Spacecraft position (km, body-fixed = J2000 here) and the J2000 -> camera matrix."""
    lat, lon = np.radians(NADIR)
    up = np.array([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)])
    position = up * (RADII_KM[0] + ALTITUDE_KM)
    east = _unit(np.cross([0.0, 0.0, 1.0], up))
    north = np.cross(up, east)
    tilt = np.radians(OFF_NADIR_DEG)
    boresight = _unit(-np.cos(tilt) * up + np.sin(tilt) * east)
    x_axis = _unit(np.cross(north, boresight))
    y_axis = np.cross(boresight, x_axis)
    return position, np.vstack([x_axis, y_axis, boresight])


def _scene(lat: np.ndarray, lon: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Albedo painted on the ground: smooth plains, streaks and bright-rimmed craters."""
    value = 110 + 25 * np.sin(np.radians(lon) * 900) * np.cos(np.radians(lat) * 700)
    value += 15 * np.sin(np.radians(lat + 0.3 * lon) * 2500)
    lat0, lon0 = np.nanmean(lat), np.nanmean(lon)
    span = max(np.nanmax(lat) - np.nanmin(lat), np.nanmax(lon) - np.nanmin(lon))
    # Ridges at many scales and orientations: texture that interpolation must follow.
    for k in range(12):
        angle = rng.uniform(0, np.pi)
        wavelength = span / rng.uniform(4, 120)
        phase = (lat - lat0) * np.cos(angle) + (lon - lon0) * np.sin(angle)
        value += rng.uniform(3, 9) * np.sin(2 * np.pi * phase / wavelength + k)
    craters = rng.uniform([lat0 - span, lon0 - span, span / 150],
                          [lat0 + span, lon0 + span, span / 12], size=(150, 3))
    for clat, clon, radius in craters:
        d = np.hypot(lat - clat, (lon - clon) * np.cos(np.radians(clat))) / radius
        value -= 55 * np.exp(-(d / 0.8) ** 6)
        value += 70 * np.exp(-((d - 1.0) / 0.12) ** 2)
    return value


def make_demo_cube(path: str | PathLike[str]) -> Path:
    """Write the demo cube to ``path`` (deterministic: the same bytes every time)."""
    from .camera import sensor_from_isd
    from .isd.builder import isd_from_cube

    position, rotation = _geometry()
    quaternion = np.asarray(matrix_to_quaternion(rotation), dtype=np.float64)
    et = np.array([ET])
    sun = np.array([[2.1e8, 0.6e8, 0.3e8]])
    ik = f"INS{IKID}"
    naif = {
        "BODY499_RADII": list(RADII_KM), "BODY_FRAME_CODE": 10014, "BODY_CODE": 499,
        f"{ik}_FOCAL_LENGTH": FOCAL_MM, f"{ik}_PIXEL_PITCH": PITCH_MM,
        f"{ik}_ITRANSS": [0.0, 1.0 / PITCH_MM, 0.0],
        f"{ik}_ITRANSL": [0.0, 0.0, 1.0 / PITCH_MM],
        f"{ik}_TRANSX": [0.0, PITCH_MM, 0.0], f"{ik}_TRANSY": [0.0, 0.0, PITCH_MM],
        f"{ik}_BORESIGHT_SAMPLE": SAMPLES / 2 + 0.5, f"{ik}_BORESIGHT_LINE": LINES / 2 + 0.5,
        f"{ik}_OD_K": [0.0, 0.0, 0.0],
    }
    groups = {
        "Instrument": {"SpacecraftName": "CSM2MAP DEMO", "InstrumentId": "DEMOCAM",
                       "TargetName": "Mars", "StartTime": "2026-12-21T00:01:00.000",
                       "ExposureDuration": 0.005},
        "Kernels": {"NaifFrameCode": IKID, "ShapeModel": "Null",
                    "InstrumentPositionQuality": "Synthetic",
                    "InstrumentPointingQuality": "Synthetic"},
    }
    rotation_keys = {"CkTableStartTime": ET, "CkTableEndTime": ET, "CkTableOriginalSize": 1,
                     "Description": "Made by csm2map.demo"}
    tables = [
        TableSpec("InstrumentPointing",
                  {"J2000Q0": quaternion[:1], "J2000Q1": quaternion[1:2],
                   "J2000Q2": quaternion[2:3], "J2000Q3": quaternion[3:], "ET": et},
                  {"TimeDependentFrames": [IKID, 1], **rotation_keys}),
        TableSpec("InstrumentPosition",
                  {"J2000X": position[:1], "J2000Y": position[1:2], "J2000Z": position[2:],
                   "ET": et},
                  {"CacheType": "Linear", "SpkTableStartTime": ET, "SpkTableEndTime": ET,
                   "SpkTableOriginalSize": 1, "Description": "Made by csm2map.demo"}),
        TableSpec("BodyRotation",
                  {"J2000Q0": np.ones(1), "J2000Q1": np.zeros(1), "J2000Q2": np.zeros(1),
                   "J2000Q3": np.zeros(1), "ET": et},
                  {"TimeDependentFrames": [10014, 1], **rotation_keys}),
        TableSpec("SunPosition",
                  {"J2000X": sun[:, 0], "J2000Y": sun[:, 1], "J2000Z": sun[:, 2], "ET": et},
                  {"CacheType": "Linear", "Description": "Made by csm2map.demo"}),
    ]
    blank = np.zeros((LINES, SAMPLES), np.float32)
    target = Path(path)
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
        # Geometry first (the pixels are painted through our own sensor model).
        probe = write_cube(Path(tmp) / "probe.cub", blank, pixel_type="UnsignedByte",
                           groups=groups, objects={"NaifKeywords": naif}, tables=tables)
        sensor = sensor_from_isd(isd_from_cube(probe))
    line, sample = np.meshgrid(np.arange(LINES) + 0.5, np.arange(SAMPLES) + 0.5, indexing="ij")
    ground = sensor.image_to_ground(line.ravel(), sample.ravel(), 0.0, ellipsoid="triaxial")
    lat = np.degrees(np.arctan2(ground[:, 2], np.hypot(ground[:, 0], ground[:, 1])))
    lon = np.mod(np.degrees(np.arctan2(ground[:, 1], ground[:, 0])), 360.0)
    rng = np.random.default_rng(20261213)
    dn = _scene(lat, lon, rng).reshape(LINES, SAMPLES)
    dn += rng.normal(0.0, 3.0, dn.shape)
    dn = np.clip(np.round(dn), 1, 254).astype(np.float32)
    dn[200:206, 300:330] = 255.0  # a saturated streak (Hrs), data on both sides
    dn[0:3, :] = np.nan  # three dropped lines at the top (Null)
    special = np.where(np.isnan(dn), 1, np.where(dn == 255.0, 5, 0)).astype(np.uint8)
    footprint = _footprint(sensor)
    write_cube(target, dn, pixel_type="UnsignedByte", special=special, groups=groups,
               objects={"NaifKeywords": naif}, tables=tables, blobs={"Polygon": footprint})
    log.info("demo cube written to %s", target)
    return target


def _footprint(sensor: SensorModel) -> MultiPolygon:
    """The image outline on the ground, lon/lat 0-360 east (footprintinit's form)."""
    n = 32
    edge = np.linspace(0.0, 1.0, n, endpoint=False)
    lines = np.concatenate([np.zeros(n), edge * LINES, np.full(n, float(LINES)),
                            (1 - edge) * LINES])
    samples = np.concatenate([edge * SAMPLES, np.full(n, float(SAMPLES)),
                              (1 - edge) * SAMPLES, np.zeros(n)])
    g = sensor.image_to_ground(lines, samples, 0.0, ellipsoid="triaxial")
    lat = np.degrees(np.arctan2(g[:, 2], np.hypot(g[:, 0], g[:, 1])))
    lon = np.mod(np.degrees(np.arctan2(g[:, 1], g[:, 0])), 360.0)
    return MultiPolygon([Polygon(np.column_stack([lon, lat]))])


def write_demo_dem(path: str | PathLike[str], relief: Callable[[np.ndarray, np.ndarray],
                   np.ndarray], *, lat_range: tuple[float, float] = (16.5, 20.0),
                   lon_range: tuple[float, float] = (81.5, 85.5), res_deg: float = 0.01
                   ) -> Path:
    """A Mars radius DEM (SimpleCylindrical, planetocentric, 0-360 east, metres) under the
    demo's footprint: the sphere of the demo's equatorial radius plus ``relief(lat, lon)``
    (metres, given the pixel centres' latitude column and longitude row)."""
    radius = RADII_KM[0] * 1000.0
    (lat0, lat1), (lon0, lon1) = lat_range, lon_range
    lat = np.arange(lat1, lat0, -res_deg) - res_deg / 2
    lon = np.arange(lon0, lon1, res_deg) + res_deg / 2
    heights = np.broadcast_to(relief(lat[:, None], lon[None, :]), (lat.size, lon.size))
    per_deg = np.radians(1.0) * radius
    mapping = {"ProjectionName": "SimpleCylindrical", "CenterLongitude": 0.0,
               "TargetName": "Mars", "EquatorialRadius": radius, "PolarRadius": radius,
               "LatitudeType": "Planetocentric", "LongitudeDirection": "PositiveEast",
               "LongitudeDomain": 360, "MinimumLatitude": lat0, "MaximumLatitude": lat1,
               "MinimumLongitude": lon0, "MaximumLongitude": lon1,
               "UpperLeftCornerX": lon0 * per_deg, "UpperLeftCornerY": lat1 * per_deg,
               "PixelResolution": res_deg * per_deg}
    return write_cube(path, (radius + heights).astype(np.float32), groups={"Mapping": mapping})


def demo_cube() -> Path:
    """The demo cube of ``assets/``, or one built once in a cache folder."""
    shipped = _ASSETS / DEMO_NAME
    if shipped.exists():
        return shipped
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "csm2map"
    cache.mkdir(parents=True, exist_ok=True)
    built = cache / DEMO_NAME
    return built if built.exists() else make_demo_cube(built)
