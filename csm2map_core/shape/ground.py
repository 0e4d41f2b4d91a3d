"""Where the camera, the shape and the map meet: ground points for image points and back.

These are the per-point operations that the grid (camera walk) and the transform
(coarse grid) share. Image coordinates are CSM (line, sample); ground points are
body-fixed metres; latitudes here are planetocentric, longitudes positive east.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..errors import ShapeModelError
from ..projection.registry import MapProjection
from ..timing import stage
from .models import DemShape, ShapeModel, latlon_to_xyz, xyz_to_latlon

if TYPE_CHECKING:
    from ..camera.base import SensorModel

__all__ = [
    "image_points_to_ground",
    "surface_points",
    "pixel_resolution",
    "inside_image",
    "visible",
    "map_to_image",
    "ground_to_map",
    "occluded",
    "OCCLUSION_DEGREES",
    "require_surface",
    "no_surface_error",
]

#: Image points per side of the lattice :func:`require_surface` looks through.
SURFACE_PROBES = 17


def image_points_to_ground(sensor: SensorModel, shape: ShapeModel, line, sample) -> np.ndarray:
    """Surface points (N, 3) seen at CSM (line, sample): the shape met by the look rays."""
    line = np.atleast_1d(np.asarray(line, dtype=np.float64))
    sample = np.atleast_1d(np.asarray(sample, dtype=np.float64))
    return shape.intersect(*sensor.rays(line, sample))


def no_surface_error(shape: DemShape) -> ShapeModelError:
    """The one-line error for a DEM with no radius anywhere under the image."""
    return ShapeModelError(
        f"the camera meets no surface of the {shape.name}: the DEM has no radius under the "
        "image (Null or outside it, e.g. near a pole); use a DEM that covers the image or "
        "--shape-model ellipsoid")


def require_surface(sensor: SensorModel, shape: ShapeModel) -> None:
    """Refuse a DEM that has no radius under any point of a lattice over the image
    (edges included): ISIS's DemShape then meets no surface anywhere, and cam2map fails;
    a DEM covering part of the image is fine (its other pixels are Null, as in ISIS)."""
    if not isinstance(shape, DemShape):
        return
    lines, samples = sensor.image_size
    ll, ss = np.meshgrid(np.linspace(0.0, lines, SURFACE_PROBES),
                         np.linspace(0.0, samples, SURFACE_PROBES), indexing="ij")
    if not np.isfinite(image_points_to_ground(sensor, shape, ll.ravel(), ss.ravel())).any():
        raise no_surface_error(shape)


def surface_points(shape: ShapeModel, lat_c: np.ndarray, lon_e: np.ndarray) -> np.ndarray:
    """Body-fixed points (N, 3) on the shape at (ocentric lat, east lon) in degrees."""
    return latlon_to_xyz(lat_c, lon_e, shape.radius(lat_c, lon_e))


def pixel_resolution(sensor: SensorModel, line, sample, points: np.ndarray,
                     summing_scale: tuple[float, float] = (1.0, 1.0)) -> np.ndarray:
    """ISIS's PixelResolution (m) at image points whose ground points are ``points``.

    ISIS: DetectorResolution = slant distance / (focal length / pixel pitch); the line
    and sample resolutions scale it by the detector summing; PixelResolution is their
    mean. ISIS's summing is the instrument's, not the cube's: the ISD's summing of a
    reduced or enlarged cube holds the AlphaCube's scale too, and ``summing_scale``
    (line, sample) divides it out (docs/seams_poles_crops.md).
    """
    position = sensor.sensor_position(line, sample)
    distance = np.linalg.norm(position - points, axis=1)
    focal = sensor.focal
    pitch_line, pitch_sample = focal.pixel_pitch
    per_metre = (pitch_line * focal.line_summing / summing_scale[0]
                 + pitch_sample * focal.sample_summing / summing_scale[1]) / 2
    return distance * per_metre / abs(focal.focal_length)


def inside_image(sensor: SensorModel, image: np.ndarray) -> np.ndarray:
    """ISIS's test: the point lies in [0.5, N + 0.5] (ISIS), i.e. [0, N] in CSM."""
    lines, samples = sensor.image_size
    li, sa = image[..., 0], image[..., 1]
    return (li >= 0) & (sa >= 0) & (li <= lines) & (sa <= samples)


def visible(sensor: SensorModel, shape: ShapeModel, image: np.ndarray, ground: np.ndarray
            ) -> np.ndarray:
    """ISIS's back check: the ground point faces the sensor (emission below 90 degrees).

    Judged on the ellipsoid normal, as ISIS's Sensor::SetGround does for ellipsoids.
    """
    position = sensor.sensor_position(image[:, 0], image[:, 1])
    a, b, c = shape.radii
    normal = ground / np.array([a * a, b * b, c * c])
    return np.einsum("ij,ij->i", normal, position - ground) > 0


def ground_to_map(projection: MapProjection, ground: np.ndarray):
    """Map (x, y) of body-fixed points (NaN where the projection has no value)."""
    lat_c, lon_e, _ = xyz_to_latlon(ground)
    lat, lon = projection.from_ocentric_east(lat_c, lon_e)
    return projection.to_map(lat, lon)


#: cam2map's OCCLUSION test: the ray back through the image point must meet the surface
#: within this many degrees of the ground point.
OCCLUSION_DEGREES = 1e-5


def occluded(sensor: SensorModel, shape: ShapeModel, image: np.ndarray, lat_c: np.ndarray,
             lon_e: np.ndarray) -> np.ndarray:
    """True where the surface hides the ground point (lat_c, lon_e) seen at ``image``.

    As cam2map with OCCLUSION=yes: image -> ground again through the shape, rejected
    when latitude or longitude differ by more than :data:`OCCLUSION_DEGREES`.
    """
    hit = image_points_to_ground(sensor, shape, image[:, 0], image[:, 1])
    lat2, lon2, _ = xyz_to_latlon(hit)
    dlon = np.abs((lon2 - lon_e + 180.0) % 360.0 - 180.0)
    with np.errstate(invalid="ignore"):
        return ~((np.abs(lat2 - lat_c) <= OCCLUSION_DEGREES) & (dlon <= OCCLUSION_DEGREES))


def map_to_image(sensor: SensorModel, shape: ShapeModel, projection: MapProjection, x, y,
                 *,
                 trim: tuple[float, float, float, float] | None = None,
                 occlusion: bool = False,
                 tolerance: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """CSM (line, sample) seen at map (x, y): cam2map's reverse transform, vectorised.

    map -> (lat, lon) -> shape radius -> body-fixed point -> ground_to_image. NaN where
    the map has no ground point, the shape no radius, the camera no solution, the point
    faces away from the camera, is hidden by the surface (``occlusion``), or (``trim`` =
    min/max lat/lon in the map's own conventions) lies outside the trim range. Points
    outside the image keep their (extrapolated) coordinates: the resampler tests [0, N]
    per pixel.
    """
    x = np.asarray(x, dtype=np.float64).ravel()
    y = np.asarray(y, dtype=np.float64).ravel()
    lat, lon = projection.to_latlon(x, y)
    ok = np.isfinite(lat) & np.isfinite(lon)
    if trim is not None:
        minlat, maxlat, minlon, maxlon = trim
        ok &= (lat >= minlat) & (lat <= maxlat) & (lon >= minlon) & (lon <= maxlon)
    line = np.full(x.shape, np.nan)
    sample = np.full(x.shape, np.nan)
    if not ok.any():
        return line, sample
    lat_c, lon_e = projection.to_ocentric_east(lat[ok], lon[ok])
    with stage("shape"):
        ground = surface_points(shape, lat_c, lon_e)
    good = np.isfinite(ground[:, 0])
    image = np.full((len(ground), 2), np.nan)
    if good.any():
        with stage("camera"):
            image[good] = sensor.ground_to_image(ground[good], tolerance=tolerance)
            solved = good & np.isfinite(image[:, 0])
            if solved.any():
                seen = visible(sensor, shape, image[solved], ground[solved])
                if occlusion:
                    seen[seen] = ~occluded(sensor, shape, image[solved][seen],
                                           lat_c[solved][seen], lon_e[solved][seen])
                idx = np.flatnonzero(solved)[~seen]
                image[idx] = np.nan
    line[ok] = image[:, 0]
    sample[ok] = image[:, 1]
    return line, sample
