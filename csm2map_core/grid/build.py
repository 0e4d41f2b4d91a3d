"""Output grids, built by ISIS cam2map's rules.

:func:`build_grid` makes the grid cam2map would make for a camera:
the camera walk for the ground range and resolution (Camera::GroundRangeResolution),
the Mapping group merged as cam2map merges it (map file, camera defaults, user
overrides, LONSEAM), then the x/y range (DEFAULTRANGE=MINIMIZE walks the image boundary
through the projection; CAMERA and MAP use the projection's XYRange of the lat/lon box),
snapped and sized as ProjectionFactory::CreateForCube does.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import GridError, MapFileError, ProjectionError
from ..projection.mapfile import find_map_file, load_mapping, update_mapping
from ..projection.registry import (
    MapProjection,
    check_isis_keywords,
    projection_defaults,
    projection_from_mapping,
)
from ..shape.ground import (
    ground_to_map,
    image_points_to_ground,
    inside_image,
    map_to_image,
    no_surface_error,
    pixel_resolution,
    surface_points,
    visible,
)
from ..shape.models import DemShape, ShapeModel, xyz_to_latlon
from .map_grid import MapGrid, grid_from_mapping

if TYPE_CHECKING:
    from ..camera.base import SensorModel

__all__ = [
    "GridRequest",
    "GroundRange",
    "camera_ground_range",
    "build_grid",
    "isis_round",
    "image_boundary",
]

log = logging.getLogger(__name__)

# ISIS writes every keyword with 14 significant digits and reads it back: cam2map's
# numbers pass through that text several times, so we round at the same places.
_SIG_DIGITS = 14
_SNAP_TOLERANCE = 1e-6


def isis_round(value: float) -> float:
    """``value`` as it comes back from an ISIS label (14 significant digits)."""
    return float(f"{value:.{_SIG_DIGITS}g}")


@dataclass(frozen=True)
class GridRequest:
    """What cam2map's output grid depends on: the map, range and resolution asked for.

    The job's parameters (:class:`csm2map_core.job.Cam2MapParameters`, which check
    every value) make one with ``grid_request()``; ``map_file`` None means ISIS's
    sinusoidal template when ``isis_style``, else the generated ``projection`` map
    (equirectangular by default) centred on the image. ``user_range`` holds MINLAT,
    MAXLAT, MINLON, MAXLON as given (None where not). ``name`` names the image in
    messages.
    """

    name: str = "the image"
    map_file: Path | None = None
    matchmap: bool = False
    isis_style: bool = False
    projection: str | None = None
    pixres: str = "camera"
    resolution: float | None = None
    defaultrange: str = "minimize"
    lonseam: str = "auto"
    user_range: tuple[float | None, float | None, float | None, float | None] = (
        None, None, None, None)


# --------------------------------------------------------------------------- camera walk


@dataclass(frozen=True)
class GroundRange:
    """Camera::GroundRangeResolution's results (ocentric latitude, east longitude)."""

    minlat: float
    maxlat: float
    minlon: float
    maxlon: float
    minlon180: float
    maxlon180: float
    minres: float
    maxres: float

    def in_conventions(self, mapping: dict[str, Any]) -> tuple[float, float, float, float]:
        """Camera::GroundRange(pvl): the range in a Mapping group's conventions."""
        a = float(mapping.get("EquatorialRadius", np.nan))
        b = float(mapping.get("PolarRadius", np.nan))
        minlat, maxlat = self.minlat, self.maxlat
        if str(mapping.get("LatitudeType", "")).lower() == "planetographic":
            def to_ographic(lat: float) -> float:
                if abs(lat) >= 90.0:
                    return lat
                return math.degrees(math.atan(math.tan(math.radians(lat)) * (a / b) ** 2))
            minlat, maxlat = to_ographic(minlat), to_ographic(maxlat)
        domain360 = int(mapping.get("LongitudeDomain", 360)) != 180
        minlon, maxlon = (self.minlon, self.maxlon) if domain360 else (self.minlon180,
                                                                       self.maxlon180)
        if str(mapping.get("LongitudeDirection", "")).lower() == "positivewest":
            minlon, maxlon = -maxlon, -minlon
        low, high = (0.0, 360.0) if domain360 else (-180.0, 180.0)
        while minlon < low:
            minlon, maxlon = minlon + 360.0, maxlon + 360.0
        while minlon > high:
            minlon, maxlon = minlon - 360.0, maxlon - 360.0
        return minlat, maxlat, minlon, maxlon

    def crosses_seam(self, mapping: dict[str, Any]) -> bool:
        """Camera::IntersectsLongitudeDomain: the range spans more than 359 degrees."""
        _, _, minlon, maxlon = self.in_conventions(mapping)
        return maxlon - minlon > 359.0


def _first_hits(sensor: SensorModel, shape: ShapeModel, rows: np.ndarray, samples: int,
                from_left: bool, accept: Callable[[np.ndarray], np.ndarray] | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
    """For each line in ``rows``, the first pixel edge (from one side) that sees the body.

    Returns (edge index or -1, ground point). ``accept(ground) -> bool`` can narrow what
    counts (the MINIMIZE walk wants points that also project). Chunks grow from the
    edge inwards, since almost always the edge itself succeeds.
    """
    hit_sample = np.full(len(rows), -1, dtype=np.int64)
    points = np.full((len(rows), 3), np.nan)
    pending = np.arange(len(rows))
    edges = np.arange(samples + 1) if from_left else np.arange(samples, -1, -1)
    start, chunk = 0, 1
    while start < len(edges) and pending.size:
        cols = edges[start:start + chunk]
        ll = np.repeat(rows[pending].astype(np.float64), len(cols))
        ss = np.tile(cols.astype(np.float64), len(pending))
        ground = image_points_to_ground(sensor, shape, ll, ss)
        good = np.isfinite(ground[:, 0])
        if accept is not None:
            good &= accept(ground)
        ground = ground.reshape(len(pending), len(cols), 3)
        good = good.reshape(len(pending), len(cols))
        found = good.any(axis=1)
        first = np.argmax(good, axis=1)
        idx = pending[found]
        hit_sample[idx] = cols[first[found]]
        points[idx] = ground[found, first[found]]
        pending = pending[~found]
        start += chunk
        chunk = min(chunk * 8, 256)
    return hit_sample, points


def camera_ground_range(sensor: SensorModel, shape: ShapeModel,
                        summing_scale: tuple[float, float] = (1.0, 1.0),
                        other_bands: Sequence[SensorModel] = ()) -> GroundRange:
    """Walk the pixel edges as ISIS does; ground range and finest/coarsest resolution.

    Whole first and last lines, the first good edge from each side on every other line,
    then the sub-spacecraft point, the poles and the 0/360 and 180 seams.
    ``summing_scale``: what the ISD's summing holds beyond the instrument's (see
    :func:`~csm2map_core.shape.ground.pixel_resolution`). ``other_bands``: the sensors of
    a band-dependent camera's other band geometries; ISIS's GroundRangeResolution walks
    every band in turn, range and resolutions accumulating (the seam test of a band spans
    the latitudes found so far; docs/bands.md).
    """
    found: GroundRange | None = None
    for band_sensor in (sensor, *other_bands):
        found = _walk_band(band_sensor, shape, summing_scale, found)
    if found is not None:
        return found
    if isinstance(shape, DemShape):
        raise no_surface_error(shape)
    raise GridError("the camera misses the target everywhere (or its SPICE is off)")


def _walk_band(sensor: SensorModel, shape: ShapeModel, summing_scale: tuple[float, float],
               before: GroundRange | None) -> GroundRange | None:
    """One band of :func:`camera_ground_range`, from the range of the bands ``before``
    (None when this band sees nothing either)."""
    lines, samples = sensor.image_size
    edge = np.arange(samples + 1, dtype=np.float64)
    ll = [np.zeros(samples + 1), np.full(samples + 1, float(lines))]
    ss = [edge, edge]
    pts = [image_points_to_ground(sensor, shape, ll[0], edge),
           image_points_to_ground(sensor, shape, ll[1], edge)]
    middle = np.arange(1, lines, dtype=np.int64)
    if middle.size:
        left_s, left_p = _first_hits(sensor, shape, middle, samples, from_left=True)
        has = left_s >= 0
        right_s, right_p = _first_hits(sensor, shape, middle[has], samples, from_left=False)
        ll += [middle[has].astype(np.float64), middle[has].astype(np.float64)]
        ss += [left_s[has].astype(np.float64), right_s.astype(np.float64)]
        pts += [left_p[has], right_p]
    line = np.concatenate(ll)
    sample = np.concatenate(ss)
    points = np.concatenate(pts)
    good = np.isfinite(points[:, 0])
    if not good.any():
        return before
    line, sample, points = line[good], sample[good], points[good]
    lat, lon, _ = xyz_to_latlon(points)
    lon180 = np.where(lon > 180.0, lon - 360.0, lon)
    res = pixel_resolution(sensor, line, sample, points, summing_scale)
    res = res[res > 0]
    minres, maxres = float(res.min()), float(res.max())
    minlat, maxlat = float(lat.min()), float(lat.max())
    minlon, maxlon = float(lon.min()), float(lon.max())
    minlon180, maxlon180 = float(lon180.min()), float(lon180.max())
    if before is not None:
        b = before
        minres, maxres = min(minres, b.minres), max(maxres, b.maxres)
        minlat, maxlat = min(minlat, b.minlat), max(maxlat, b.maxlat)
        minlon, maxlon = min(minlon, b.minlon), max(maxlon, b.maxlon)
        minlon180, maxlon180 = min(minlon180, b.minlon180), max(maxlon180, b.maxlon180)

    # The sub-spacecraft point, at the time of the last walked pixel (ISIS's state then).
    spacecraft = sensor.sensor_position(np.array([float(lines)]), np.array([float(samples)]))
    sub_lat, sub_lon, _ = xyz_to_latlon(spacecraft)
    seen = _ground_in_image(sensor, shape, sub_lat, sub_lon)
    if seen is not None:
        r = pixel_resolution(sensor, seen[0][:, 0], seen[0][:, 1], seen[1], summing_scale)
        if r[0] > 0:
            minres, maxres = min(minres, float(r[0])), max(maxres, float(r[0]))
    for pole in (90.0, -90.0):
        if _ground_in_image(sensor, shape, np.array([pole]), np.array([0.0])) is not None:
            minlat, maxlat = (minlat, 90.0) if pole > 0 else (-90.0, maxlat)
            minlon, maxlon, minlon180, maxlon180 = 0.0, 360.0, -180.0, 180.0
    if maxlat > minlat:
        lats = np.arange(minlat, maxlat + 1e-12, (maxlat - minlat) / 10.0)
        for lat_i in lats:
            if _ground_in_image(sensor, shape, np.array([lat_i]), np.array([0.0])) is not None:
                minlon, maxlon = 0.0, 360.0
                break
            if _ground_in_image(sensor, shape, np.array([lat_i]), np.array([180.0])) is not None:
                minlon180, maxlon180 = -180.0, 180.0
                break
    return GroundRange(minlat, maxlat, minlon, maxlon, minlon180, maxlon180, minres, maxres)


def _ground_in_image(sensor: SensorModel, shape: ShapeModel, lat_c: np.ndarray,
                     lon_e: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """((line, sample) (1, 2), ground (1, 3)) when the surface point is seen inside the image."""
    ground = surface_points(shape, lat_c, lon_e)
    if not np.isfinite(ground).all():
        return None
    image = sensor.ground_to_image(ground)
    if not (np.isfinite(image).all() and inside_image(sensor, image).all()):
        return None
    if not visible(sensor, shape, image, ground).all():
        return None
    return image, ground


# --------------------------------------------------------------------------- the grid


def _snap(min_x: float, max_y: float, res: float) -> tuple[float, float]:
    """ProjectionFactory's floor/ceil of the corner to whole pixels (unless already there)."""
    rem = math.fmod(min_x, res)
    if abs(rem) > _SNAP_TOLERANCE and res - abs(rem) > _SNAP_TOLERANCE:
        min_x = math.floor(min_x / res) * res
    rem = math.fmod(max_y, res)
    if abs(rem) > _SNAP_TOLERANCE and res - abs(rem) > _SNAP_TOLERANCE:
        max_y = math.ceil(max_y / res) * res
    return min_x, max_y


def _minimize_xy(sensor: SensorModel, shape: ShapeModel, projection: MapProjection,
                 other_bands: Sequence[SensorModel] = ()) -> tuple[float, float, float, float]:
    """CreateForCube(camera): x/y range of the image boundary walked through the map, over
    every band geometry (ISIS walks each band of a band-dependent camera)."""
    xs, ys = [], []
    for band_sensor in (sensor, *other_bands):
        x, y = _boundary_xy(band_sensor, shape, projection)
        xs.append(x)
        ys.append(y)
    x, y = np.concatenate(xs), np.concatenate(ys)
    good = np.isfinite(x) & np.isfinite(y)
    if not good.any():
        raise _cannot_reach(projection, "no point of its outline projects into")
    return float(x[good].min()), float(x[good].max()), float(y[good].min()), float(y[good].max())


def _boundary_xy(sensor: SensorModel, shape: ShapeModel, projection: MapProjection
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Map x/y of one band's boundary walk (and of a pole it sees), NaN where none."""
    lines, samples = sensor.image_size
    edge = np.arange(samples + 1, dtype=np.float64)
    ll = [np.zeros(samples + 1), np.full(samples + 1, float(lines))]
    ss = [edge, edge]
    middle = np.arange(1, lines, dtype=np.int64)
    if middle.size:
        # A point counts only if it projects: search with the projection in the loop.
        def projects(ground: np.ndarray) -> np.ndarray:
            return np.isfinite(ground_to_map(projection, ground)[0])

        for from_left in (True, False):
            s, _ = _first_hits(sensor, shape, middle, samples, from_left, accept=projects)
            ok = s >= 0
            ll.append(middle[ok].astype(np.float64))
            ss.append(s[ok].astype(np.float64))
    line, sample = np.concatenate(ll), np.concatenate(ss)
    ground = image_points_to_ground(sensor, shape, line, sample)
    x, y = ground_to_map(projection, ground)
    for pole in (90.0, -90.0):
        seen = _ground_in_image(sensor, shape, np.array([pole]), np.array([0.0]))
        if seen is not None:
            px, py = ground_to_map(projection, seen[1])
            x, y = np.concatenate([x, px]), np.concatenate([y, py])
    return x, y


def _cannot_reach(projection: MapProjection, why: str) -> GridError:
    """The one-line error of an image the map cannot show (a map centred elsewhere)."""
    m = projection.mapping
    centre = ", ".join(f"{k} {m[k]}" for k in ("CenterLatitude", "CenterLongitude") if k in m)
    return GridError(f"the image cannot reach the map: {why} {projection.name}"
                     + (f" ({centre})" if centre else "")
                     + "; centre the map on the image (CenterLatitude/CenterLongitude)")


def build_grid(request: GridRequest, sensor: SensorModel, shape: ShapeModel, target_name: str,
               ground_range: GroundRange | None = None,
               summing_scale: tuple[float, float] = (1.0, 1.0),
               other_bands: Sequence[SensorModel] = ()) -> MapGrid:
    """The output grid cam2map makes for ``request``; ``summing_scale`` as
    :func:`camera_ground_range` takes it. ``other_bands``: the sensors of the cube's other
    band geometries (a band-dependent camera: THEMIS, LRO WAC, MARCI), whose ground range
    and resolution count too, as in ISIS's camera walks; one grid holds every band."""
    from ..projection.map_templates import projection_mapping
    from ..projection.mapfile import default_map_file

    if request.matchmap:
        return _match_map(request.map_file, target_name)
    a, _, c = shape.radii
    if request.map_file is not None:
        user = load_mapping(find_map_file(request.map_file))
    elif request.isis_style:
        user = load_mapping(default_map_file())
    else:
        user = projection_mapping(request.projection or "Equirectangular")
    source = str(request.map_file or f"--projection {request.projection or 'Equirectangular'}")
    if "ProjectionName" not in user:
        raise MapFileError(f"{source}: the Mapping group has no ProjectionName")
    if "TargetName" in user and str(user["TargetName"]).strip().upper() != target_name.upper():
        raise MapFileError(
            f"{source}: TargetName {user['TargetName']} does not match the cube's "
            f"target {target_name}; use a map file for {target_name}"
        )
    check_isis_keywords(user, source)
    range_keys = ("MinimumLatitude", "MaximumLatitude", "MinimumLongitude", "MaximumLongitude")
    # The camera's walk (a few thousand rays, 0.4 s through a DEM) only when its range or
    # resolution is used: DEFAULTRANGE=MAP with PIXRES=MAP uses neither, and a user range
    # that misses the image is refused below all the same.
    gr = ground_range
    if gr is None and (request.defaultrange != "map" or request.pixres == "camera"):
        gr = camera_ground_range(sensor, shape, summing_scale, other_bands)
    walked: dict[str, float] = {}
    if gr is not None:
        probe = {"EquatorialRadius": a, "PolarRadius": c, **user}
        walked = dict(zip(range_keys, map(isis_round, gr.in_conventions(probe)), strict=True))
        walked["PixelResolution"] = isis_round(gr.minres)
    camera: dict[str, Any] = {
        "TargetName": target_name,
        "EquatorialRadius": isis_round(a),
        "PolarRadius": isis_round(c),
        "LatitudeType": "Planetocentric",
        "LongitudeDirection": "PositiveEast",
        "LongitudeDomain": 360,
        **walked,
        "ProjectionName": "Sinusoidal",
    }
    if request.defaultrange == "map":
        for key in range_keys:
            camera.pop(key, None)
    else:
        for key in range_keys:
            user.pop(key, None)
    overrides = dict(zip(range_keys, request.user_range, strict=True))
    user.update({k: v for k, v in overrides.items() if v is not None})
    if request.pixres == "map":
        camera.pop("PixelResolution", None)
    elif request.pixres == "camera":
        user.pop("Scale", None)
        user.pop("PixelResolution", None)
    for key, value in camera.items():
        user.setdefault(key, value)
    if request.pixres == "mpp":
        user["PixelResolution"] = request.resolution
        user.pop("Scale", None)
    elif request.pixres == "ppd":
        user["Scale"] = request.resolution
        user.pop("PixelResolution", None)

    if (request.defaultrange in ("camera", "minimize") and gr is not None
            and gr.crosses_seam(user)):
        if request.lonseam == "error":
            raise GridError(
                f"{request.name}: the image crosses the longitude seam (LONSEAM=ERROR); "
                "use LONSEAM=AUTO or CONTINUE"
            )
        if request.lonseam == "auto":
            preferred = int(user.get("LongitudeDomain", 360))
            user["LongitudeDomain"] = 180 if preferred == 360 else 360
            if gr.crosses_seam(user):
                user["LongitudeDomain"] = preferred  # a global image: keep the user's choice
            new = gr.in_conventions(user)
            for key, value, given in zip(range_keys, new, overrides.values(), strict=True):
                if given is None:
                    user[key] = isis_round(value)

    if request.defaultrange == "map" and not all(k in user for k in range_keys):
        missing = [k for k in range_keys if k not in user]
        raise MapFileError(
            f"{request.map_file}: DEFAULTRANGE=MAP needs {', '.join(missing)} in the map file "
            "(or give MINLAT/MAXLAT/MINLON/MAXLON)"
        )
    user = update_mapping(user, **{k: isis_round(v) for k, v in projection_defaults(user).items()})
    projection = projection_from_mapping(user)
    radius = projection.true_scale_radius
    if "PixelResolution" in user:
        res = float(user["PixelResolution"])
    elif "Scale" in user:
        res = 2.0 * math.pi * radius / (360.0 * float(user["Scale"]))
    else:
        raise MapFileError(
            f"{request.map_file}: PIXRES=MAP needs PixelResolution or Scale in the map file"
        )
    res = isis_round(res)
    if not res > 0:
        raise GridError(f"pixel resolution {res} m is not positive")
    if request.defaultrange == "minimize":
        min_x, max_x, min_y, max_y = _minimize_xy(sensor, shape, projection, other_bands)
    else:
        try:
            min_x, max_x, min_y, max_y = projection.xy_range(
                float(user["MinimumLatitude"]), float(user["MaximumLatitude"]),
                float(user["MinimumLongitude"]), float(user["MaximumLongitude"]))
        except ProjectionError:
            if request.defaultrange == "map" or any(v is not None for v in overrides.values()):
                raise
            # the range is the camera's: it is the map that misses the image
            raise _cannot_reach(projection, "its ground range has no extent in") from None
    if not all(np.isfinite([min_x, max_x, min_y, max_y])) or max_x <= min_x or max_y <= min_y:
        raise GridError("the ground range gives an empty x/y range; check MINLAT..MAXLON")
    ulx, uly = _snap(min_x, max_y, res)
    samples = int((max_x - ulx) / res + 0.5)
    lines = int((uly - min_y) / res + 0.5)
    if samples < 1 or lines < 1:
        raise GridError(f"the output grid would be {samples} x {lines} pixels")
    log.info("grid %s: %d x %d at %.6f m/px", projection.name, samples, lines, res)
    grid = MapGrid(projection, isis_round(ulx), isis_round(uly), res, samples, lines)
    if request.defaultrange == "map" or any(v is not None for v in overrides.values()):
        # the image's own range always overlaps it, even when no output pixel centre
        # falls inside a 1 x 1 cube (ISIS then writes an all-Null product, as we do)
        _check_overlap(grid, sensor, shape)
    return grid


def image_boundary(image_size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """CSM (line, sample) of every pixel edge along the image's outline, in order around
    it (top, right, bottom, left; closed). A 1- or 3-line strip is all outline."""
    lines, samples = image_size
    s = np.arange(samples + 1, dtype=np.float64)
    ln = np.arange(lines + 1, dtype=np.float64)
    line = np.concatenate([np.zeros(samples + 1), ln[1:], np.full(samples, float(lines)),
                           ln[::-1][1:]])
    sample = np.concatenate([s, np.full(lines, float(samples)), s[::-1][1:],
                             np.zeros(lines)])
    return line, sample


def _check_overlap(grid: MapGrid, sensor: SensorModel, shape: ShapeModel) -> None:
    """A user range that misses the image entirely is an error, not an empty product.

    Decided from the camera, whatever the image's shape: the image outline (every edge
    pixel) projected into the map overlaps the grid's extent when an outline point falls
    inside it or the outline crosses it, and the grid lies inside the image when a grid
    point the camera sees falls inside the image.
    """
    # The 9 grid points first: the outline is every edge pixel (0.3 s through a DEM).
    if _grid_point_in_image(grid, sensor, shape):
        return
    line, sample = image_boundary(sensor.image_size)
    ground = image_points_to_ground(sensor, shape, line, sample)
    x, y = ground_to_map(grid.require_projection(), ground)
    if _outline_meets_box(x, y, grid.bounds):
        return
    raise GridError(
        "the requested ground range does not overlap the image; check "
        "MINLAT/MAXLAT/MINLON/MAXLON or the map file's range"
    )


def _outline_meets_box(x: np.ndarray, y: np.ndarray,
                       bounds: tuple[float, float, float, float]) -> bool:
    """True when a point of the outline lies in the box, or one of its segments between
    consecutive projected points crosses it (a strip across a large range)."""
    xmin, xmax, ymin, ymax = bounds
    good = np.isfinite(x) & np.isfinite(y)
    inside = good & (x >= xmin) & (x <= xmax) & (y >= ymin) & (y <= ymax)
    if inside.any():
        return True
    pair = good[:-1] & good[1:]
    if not pair.any():
        return False
    import shapely  # only here: 0.02-0.03 s of start-up when the outline's points decide

    xy = np.stack([x, y], axis=-1)
    segments = shapely.linestrings(np.stack([xy[:-1][pair], xy[1:][pair]], axis=1))
    return bool(shapely.intersects(segments, shapely.box(xmin, ymin, xmax, ymax)).any())


def _grid_point_in_image(grid: MapGrid, sensor: SensorModel, shape: ShapeModel,
                         points: int = 3) -> bool:
    """True when one of ``points`` x ``points`` grid pixels (corners and centre for 3) is
    seen inside the image: the grid within a larger image."""
    rows = np.unique(np.linspace(0, grid.lines - 1, points).round().astype(int))
    cols = np.unique(np.linspace(0, grid.samples - 1, points).round().astype(int))
    x, y = grid.pixel_centres(rows, cols)
    xx, yy = np.meshgrid(x, y)
    line, sample = map_to_image(sensor, shape, grid.require_projection(), xx, yy)
    with np.errstate(invalid="ignore"):
        return bool(inside_image(sensor, np.stack([line, sample], axis=-1)).any())


def _match_map(map_cube: Path | None, target_name: str) -> MapGrid:
    """MATCHMAP: the grid of a map-projected cube, exactly."""
    from ..cube.reader import open_cube

    if map_cube is None:
        raise MapFileError("MATCHMAP=yes needs MAP=<a map-projected cube>")
    cube = open_cube(map_cube)
    mapping = cube.mapping()
    if mapping is None:
        raise MapFileError(f"{map_cube}: MATCHMAP needs a map-projected cube (no Mapping group)")
    if str(mapping.get("TargetName", target_name)).upper() != target_name.upper():
        raise MapFileError(
            f"{map_cube}: TargetName {mapping.get('TargetName')} does not match the cube's "
            f"target {target_name}"
        )
    _, lines, samples = cube.shape
    return grid_from_mapping(mapping, samples, lines)
