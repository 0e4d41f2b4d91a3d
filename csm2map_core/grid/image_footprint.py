"""ISIS's footprintinit: the image outline walked through the camera, as a lon/lat polygon.

:func:`image_footprint` gives what ``footprintinit`` writes into a cube: the image
boundary found by a left-hand walk on a lattice of ``sinc`` x ``linc`` pixels (snapped
to the image edge, pulled onto the limb where the body ends inside the image), each
vertex then pushed out to the edge of its pixel (or the limb) by bisection, taken to
planetocentric latitude and 0-360 east longitude, closed over a pole the image holds,
and cut at the 0/360 meridian into a MULTIPOLYGON. docs/footprint.md describes each
step and where it follows or departs from ISIS's ImagePolygon.

Image points here are ISIS's (1-based sample, line; pixel centres at integers); the
sensor model takes CSM (line, sample) = ISIS - 0.5.
"""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

import numpy as np

from ..errors import FootprintError
from ..shape.ground import image_points_to_ground, surface_points, visible
from ..shape.models import EllipsoidShape, ShapeModel, xyz_to_latlon

if TYPE_CHECKING:
    from shapely.geometry import MultiPolygon

    from ..camera.base import SensorModel

__all__ = ["Footprint", "image_footprint", "split_at_seam", "SINC", "LINC", "LIMB_TESTS"]

log = logging.getLogger(__name__)

#: footprintinit's default sample and line increments.
SINC = LINC = 100
#: LIMBTEST: "ellipsoid" walks a limb image on the ellipsoid, "spiceinit" on the shape given.
LIMB_TESTS = ("ellipsoid", "spiceinit")
#: Bisection steps that push each vertex to the edge of its pixel or to the limb.
_SUBPIXEL_STEPS = 50
#: The eight lattice directions (sample, line), clockwise on the image from upper left.
_TURN = ((-1, -1), (0, -1), (1, -1), (1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0))
#: Deepest turn around one vertex before the walk gives up on it.
_MAX_TURNS = 6
#: A polygon of more points than this is searched for a loop the walk fell into.
_CYCLE_SEARCH = 250

Point = tuple[float, float]


@dataclass(frozen=True)
class Footprint:
    """A computed footprint: the polygon (lon 0-360 E, ocentric lat) and the increments
    that made it (lower than asked for when ``increase_precision`` had to retry)."""

    polygon: MultiPolygon
    sinc: int
    linc: int


class _WalkFailed(Exception):
    """The walk found no closed outline at the current increments."""


class _Image:
    """The camera over an image: which ISIS points see the body, and where (cached)."""

    def __init__(self, sensor: SensorModel, shape: ShapeModel, size: tuple[int, int]) -> None:
        self.sensor = sensor
        self.shape = shape
        self.lines, self.samples = size
        self._seen: dict[Point, bool] = {}

    def ground(self, sample: np.ndarray, line: np.ndarray) -> np.ndarray:
        """Surface points (N, 3) at ISIS (sample, line); NaN rows where the ray misses."""
        return image_points_to_ground(self.sensor, self.shape, np.asarray(line) - 0.5,
                                      np.asarray(sample) - 0.5)

    def sees(self, sample: np.ndarray, line: np.ndarray) -> np.ndarray:
        """ISIS's SetImage, vectorised: True where the look ray meets the shape."""
        return np.isfinite(self.ground(sample, line)[:, 0])

    def __call__(self, point: Point) -> bool:
        """SetImage at one point (each point is evaluated once)."""
        if point not in self._seen:
            self._seen[point] = bool(self.sees(np.array([point[0]]), np.array([point[1]]))[0])
        return self._seen[point]

    def inside(self, point: Point) -> bool:
        """ISIS's InsideImage: within the outer edges of the edge pixels."""
        s, ln = point
        return 0.5 <= s <= self.samples + 0.5 and 0.5 < ln <= self.lines + 0.5


class _Walk:
    """The left-hand walk around the valid part of the image (ImagePolygon::WalkPoly)."""

    def __init__(self, image: _Image, sinc: int, linc: int) -> None:
        self.image = image
        self.sinc = sinc
        self.linc = linc

    # -- one step -----------------------------------------------------------------

    def _snap(self, point: Point, ds: int, dl: int) -> Point:
        """A step that left the image comes back to its edge, unless it started there."""
        s, ln = point
        ns, nl = self.image.samples, self.image.lines
        if s < 1 and ds < 0:
            if s - ds == 1:
                return s, ln
            s = 1
        if s > ns and ds > 0:
            if s - ds == ns:
                return s, ln
            s = ns
        if ln < 1 and dl < 0:
            if ln - dl == 1:
                return s, ln
            ln = 1
        if ln > nl and dl > 0:
            if abs(ln - dl - nl) < 0.5:
                return s, ln
            ln = nl
        return s, ln

    def _usable(self, point: Point) -> bool:
        return self.image.inside(point) and self.image(point)

    def next_point(self, current: Point, last: Point, turns: int = 0) -> Point:
        """The next outline point after ``current``, coming from ``last``: turn
        clockwise from ``last``'s direction until a lattice step lands on a point that
        sees the body (the first turn only sets the direction); ``current`` when a full
        turn finds none."""
        if turns > _MAX_TURNS:
            return current
        dx, dy = last[0] - current[0], last[1] - current[1]
        if dx == 0 and dy == 0:
            # Starting: look from the first lattice neighbour that does not see the body.
            for dl in (-self.linc, 0, self.linc):
                for ds in (-self.sinc, 0, self.sinc):
                    probe = (current[0] + ds, current[1] + dl)
                    if not self._usable(probe):
                        return self.next_point(current, probe)
            raise _WalkFailed("the starting point is not on the edge of the image")
        k = _TURN.index((int(np.sign(dx)), int(np.sign(dy))))
        us, ul = _TURN[(k + 1) % 8]
        ds, dl = us * self.sinc, ul * self.linc
        probe = self._snap((current[0] + ds, current[1] + dl), ds, dl)
        if turns == 0 or not self._usable(probe):
            return self.next_point(current, probe, turns + 1)
        return self._onto_limb(current, probe, last)

    def _onto_limb(self, current: Point, found: Point, missed: Point) -> Point:
        """Between the probe that missed and the one that found the body, the first
        point (whole pixels from the miss) that sees it: the walk follows the limb."""
        if self.sinc <= 1 and self.linc <= 1:
            return found
        ns, nl = self.image.samples, self.image.lines
        x = min(max(missed[0], 1), ns)
        y = min(max(missed[1], 1), nl)
        while not self.image((x, y)):
            x = float(int(x) - 1 if x > found[0] else int(x) + 1 if x < found[0] else int(x))
            y = float(int(y) - 1 if y > found[1] else int(y) + 1 if y < found[1] else int(y))
        return self._round_corner(current, (x, y))

    def _round_corner(self, current: Point, point: Point) -> Point:
        """A diagonal step slides back towards ``current`` along the valid pixels, so
        that the outline keeps a corner of the body it would cut."""
        ns, nl = self.image.samples, self.image.lines
        if self.sinc > ns or self.linc > nl:
            return point
        cs, cl = current
        s, ln = point
        kept = point
        if cs < s and cl > ln:
            while s >= cs and self.image((s, ln)):
                kept, s = (s, ln), s - 1
        elif cl < ln and cs < s:
            while ln >= cl and self.image((s, ln)):
                kept, ln = (s, ln), ln - 1
        elif cs > s and cl < ln:
            while s <= cs and self.image((s, ln)):
                kept, s = (s, ln), s + 1
        elif cl > ln and cs > s:
            while ln <= cl and self.image((s, ln)):
                kept, ln = (s, ln), ln + 1
        return point if kept == current else kept

    # -- the whole outline --------------------------------------------------------

    def first_point(self) -> Point:
        """The first pixel (sample by sample, line by line) that sees the body and is
        not cut off from the rest of it (ImagePolygon::FindFirstPoint)."""
        nl = self.image.lines
        any_seen = False
        for s in range(1, self.image.samples + 1):
            # Almost always the first pixel sees the body: try short runs of lines first.
            start, run = 1, 1
            while start <= nl:
                lines = np.arange(start, min(start + run, nl + 1), dtype=np.float64)
                seen = self.image.sees(np.full(lines.size, float(s)), lines)
                any_seen |= bool(seen.any())
                for ln in lines[seen]:
                    point = (float(s), float(ln))
                    if self.next_point(point, point) != point:
                        return point
                start, run = start + run, run * 64
        if not any_seen:  # no increment helps: fail now rather than retry
            raise FootprintError("no pixel of the image sees the target")
        raise _WalkFailed("no pixel that sees the target has a lattice step to another")

    def outline(self) -> list[Point]:
        """The closed outline on the lattice (first point repeated at the end)."""
        ns, nl = self.image.samples, self.image.lines
        first = self.first_point()
        trail = _Trail(first)
        points = trail.points
        current = last = first
        while True:
            step = min(self.sinc, self.linc)
            near_start = (self.sinc != 1 and self.linc != 1 and len(points) > 2
                          and self.sinc < ns and self.linc < nl
                          and (current[0] - first[0]) ** 2 + (current[1] - first[1]) ** 2
                          < step * step)
            nxt = self.next_point(current, last)
            if near_start:
                nxt = first  # a large step may jump over the start: close the ring
            elif (self.sinc > ns or self.linc > nl) and nxt in points:
                nxt = first
            if nxt == current:
                # Dead end: step back one point and turn on from the dead end.
                dead = nxt
                current, last = last, current
                if len(points) < 3:
                    raise _WalkFailed("no next point on the outline")
                trail.drop(1)
                nxt = self.next_point(current, last, 1)
                if nxt in (current, dead):
                    raise _WalkFailed("no next valid point on the outline")
            if (self.sinc > 1 or self.linc > 1) and len(points) >= 3:
                if points[-3] == nxt:
                    # A triangle the walk would loop around: drop it, walk finer.
                    trail.drop(3)
                    if not points:
                        raise _WalkFailed("the outline folds back on its start")
                    current = points[-1]
                    if self.sinc > 1:
                        self.sinc -= 1
                    if self.linc > 1:
                        self.linc -= 1
                if len(points) > _CYCLE_SEARCH and trail.repeats:
                    loop = _first_cycle(points)
                    if loop is not None:
                        points = loop
                        break
            last, current = current, nxt
            trail.add(current)
            if current == first:
                break
        if len(points) <= 3:
            raise _WalkFailed("too few points on the outline")
        return points

    def to_edges(self, points: list[Point]) -> list[Point]:
        """Each vertex pushed outwards (across the chord of its neighbours) to the
        edge of the image or the limb, by bisection (ImagePolygon::FindSubpixel)."""
        step = float(max(self.sinc, self.linc))
        pts = np.array(points, dtype=np.float64)
        n = len(pts) - 1  # the last point repeats the first
        # Every vertex but the first uses its original neighbours; the first, done last
        # in ISIS, uses its successor already moved.
        inner = np.arange(1, n)
        moved = pts.copy()
        moved[inner] = self._bisect(pts[inner], pts[inner - 1], pts[inner + 1], step)
        moved[0] = self._bisect(pts[:1], pts[n - 1:n], moved[1:2], step)[0]
        moved[n] = moved[0]
        return [(float(s), float(ln)) for s, ln in moved]

    def _bisect(self, start: np.ndarray, before: np.ndarray, after: np.ndarray,
                step: float) -> np.ndarray:
        good = start.copy()
        bad = start + np.column_stack([after[:, 1] - before[:, 1],
                                       before[:, 0] - after[:, 0]]) / step
        img = self.image
        for _ in range(_SUBPIXEL_STEPS):
            half = (good + bad) / 2
            s, ln = half[:, 0], half[:, 1]
            ok = (s >= 0.5) & (s <= img.samples + 0.5) & (ln > 0.5) & (ln <= img.lines + 0.5)
            if ok.any():
                ok[ok] = img.sees(s[ok], ln[ok])
            good[ok] = half[ok]
            bad[~ok] = half[~ok]
        return good


class _Trail:
    """The outline so far, counting repeated points (from the second on) as it goes,
    so that the search for a loop runs only when there is one."""

    def __init__(self, first: Point) -> None:
        self.points = [first]
        self._count: Counter[Point] = Counter()
        self.repeats = 0

    def add(self, point: Point) -> None:
        self.points.append(point)
        self._count[point] += 1
        self.repeats += self._count[point] == 2

    def drop(self, n: int) -> None:
        for _ in range(min(n, len(self.points))):
            point = self.points.pop()
            if not self.points:  # the first point is not counted
                break
            self.repeats -= self._count[point] == 2
            self._count[point] -= 1


def _first_cycle(points: list[Point]) -> list[Point] | None:
    """The stretch of ``points`` from the earliest point (after the first) that comes
    back, to its first return (ISIS's search, in one pass)."""
    seen: dict[Point, int] = {}
    best: tuple[int, int] | None = None
    for j in range(1, len(points)):
        i = seen.setdefault(points[j], j)
        if i != j and (best is None or i < best[0]):
            best = (i, j)
    return None if best is None else points[best[0]:best[1] + 1]


# ------------------------------------------------------------------ lon/lat, poles, seam


def _lonlat(image: _Image, points: list[Point]) -> np.ndarray:
    pts = np.array(points)
    ground = image.ground(pts[:, 0], pts[:, 1])
    if not np.isfinite(ground).all():
        raise _WalkFailed("an outline point does not see the target")
    lat, lon, _ = xyz_to_latlon(ground)
    return np.column_stack([lon, lat])


def _drop_twist(ring: np.ndarray) -> np.ndarray:
    """ISIS's check of the ring's start: when the quadrilateral of its first two and
    last two points is not a valid polygon, the last point before the closing one goes."""
    from shapely.geometry import Polygon

    if len(ring) < 5:
        return ring
    quad = Polygon([ring[0], ring[1], ring[-3], ring[-2], ring[0]])
    if quad.is_valid:
        return ring
    return np.delete(ring, len(ring) - 2, axis=0)


def _pole_in_image(image: _Image, lat: float) -> bool:
    """The pole is seen by the camera, inside the image (ISIS: SetUniversalGround, then
    SetImage at the pole's image point)."""
    ground = surface_points(image.shape, np.array([lat]), np.array([0.0]))
    if not np.isfinite(ground).all():
        return False
    at = image.sensor.ground_to_image(ground)
    if not np.isfinite(at).all() or not visible(image.sensor, image.shape, at, ground).all():
        return False
    s, ln = float(at[0, 1]) + 0.5, float(at[0, 0]) + 0.5
    return 0.5 <= s <= image.samples + 0.5 and 0.5 <= ln <= image.lines + 0.5 \
        and image((s, ln))


def _crossings(ring: np.ndarray) -> list[int]:
    """Indices i of the points after which the ring jumps 180 degrees or more in lon."""
    jumps = np.abs(np.diff(ring[:, 0])) >= 180.0
    return [int(i) for i in np.flatnonzero(jumps)]


def _close_over_pole(image: _Image, ring: np.ndarray) -> np.ndarray:
    """A ring that goes round a pole is opened at the seam crossing nearest the pole
    and closed along the 0 and 360 meridians through it (ImagePolygon::FixPolePoly)."""
    north = _pole_in_image(image, 90.0)
    south = _pole_in_image(image, -90.0)
    if north and south:
        raise FootprintError("the image holds both poles; footprintinit cannot outline it")
    cross = _crossings(ring)
    if not cross:
        return ring
    if north or south:
        pole = 90.0 if north else -90.0
    elif len(cross) % 2 == 1:
        # An odd number of crossings goes round a pole: the one nearer the ring (ISIS
        # measures in lon/lat degrees from (0, +-90)).
        d_north = np.min(ring[:, 0] ** 2 + (ring[:, 1] - 90.0) ** 2)
        d_south = np.min(ring[:, 0] ** 2 + (ring[:, 1] + 90.0) ** 2)
        pole = -90.0 if d_south < d_north else 90.0
    else:
        return ring
    lon180 = ring[cross, 0] - 360.0 * np.ceil((ring[cross, 0] - 180.0) / 360.0)
    k = cross[int(np.argmin(lon180 ** 2 + (ring[cross, 1] - pole) ** 2))]
    here, there = ring[k], ring[k + 1]
    # The crossing segment, unwrapped across the seam, meets the seam meridian at lat.
    seam = 360.0 if there[0] < here[0] else 0.0
    beyond = there[0] + (360.0 if there[0] < here[0] else -360.0)
    lat_cut = here[1] + (there[1] - here[1]) * (seam - here[0]) / (beyond - here[0])
    spacing = float(np.hypot(beyond - here[0], there[1] - here[1]))
    from_lon, to_lon = (0.0, 360.0) if there[0] > here[0] else (360.0, 0.0)
    step = spacing if pole > lat_cut else -spacing
    lats = []
    if step != 0:
        lat = lat_cut + step
        while min(lat_cut, pole) < lat < max(lat_cut, pole):
            lats.append(lat)
            lat += step
    side = [(from_lon, lat_cut), *((from_lon, v) for v in lats), (from_lon, pole)]
    back = [(to_lon, pole), *((to_lon, v) for v in reversed(lats)), (to_lon, lat_cut)]
    return np.vstack([ring[:k + 1], np.array(side + back), ring[k + 1:]])


def split_at_seam(ring: np.ndarray) -> MultiPolygon:
    """A closed lon/lat ring (0-360 east) -> MULTIPOLYGON cut at the 0/360 meridian
    (ImagePolygon::Fix360Poly): the ring is unwrapped across each seam crossing, cut
    with the 0-360 band and the band beyond, and what lies beyond comes back by 360."""
    import shapely
    from shapely.affinity import translate
    from shapely.geometry import MultiPolygon, Polygon, box

    lon = ring[:, 0].astype(np.float64).copy()
    lat = ring[:, 1]
    offset, shifting, direction = 0.0, False, 0.0
    crossed = False
    for i in range(1, len(lon)):
        jump = ring[i, 0] - ring[i - 1, 0]
        if abs(jump) > 180.0 and abs(lat[i - 1]) != 90.0:
            crossed = True
            if shifting:
                shifting, offset = False, 0.0
            else:
                offset = -360.0 if jump > 0 else 360.0
                direction = offset
                shifting = True
        lon[i] = ring[i, 0] + offset
    unwrapped = Polygon(np.column_stack([lon, lat]))
    if not crossed:
        return MultiPolygon([unwrapped])
    if not unwrapped.is_valid:
        unwrapped = shapely.make_valid(unwrapped)
    beyond = box(-360.0, -90.0, 0.0, 90.0) if direction < 0 else box(360.0, -90.0, 720.0, 90.0)
    parts = [translate(p, xoff=-direction) for p in
             _polygons(unwrapped.intersection(beyond))]
    parts += _polygons(unwrapped.intersection(box(0.0, -90.0, 360.0, 90.0)))
    return MultiPolygon(parts)


def _polygons(geometry) -> list:
    """The polygons of an overlay result (lines and points of a touching cut dropped)."""
    if geometry.is_empty:
        return []
    if geometry.geom_type == "Polygon":
        return [geometry]
    return [g for g in getattr(geometry, "geoms", []) if g.geom_type == "Polygon"
            and not g.is_empty]


# ----------------------------------------------------------------------- the footprint


def image_footprint(sensor: SensorModel, shape: ShapeModel, *, sinc: int = SINC,
                    linc: int = LINC, increase_precision: bool = False,
                    limb_test: str = "ellipsoid",
                    size: tuple[int, int] | None = None) -> Footprint:
    """The footprint ISIS's footprintinit would write for this camera and shape.

    ``sinc``/``linc``: the walk's lattice (pixels). ``increase_precision``: when the
    walk fails, retry with both increments times 2/3 (integer) while one is above 1, as
    INCREASEPRECISION does; otherwise fail at once. ``limb_test="ellipsoid"``: an image
    with a corner off the body is walked on the ellipsoid whatever ``shape`` is
    (LIMBTEST=ELLIPSOID, footprintinit's default). ``size``: (lines, samples) to walk,
    default the sensor's image (a crop's camera can walk its parent's). Raises
    :class:`FootprintError` (one line) when no outline can be found.
    """
    if sinc < 1 or linc < 1:
        raise FootprintError(f"SINC={sinc}, LINC={linc}: increments must be 1 or more")
    if limb_test not in LIMB_TESTS:
        raise FootprintError(f"LIMBTEST={limb_test!r}: use one of {', '.join(LIMB_TESTS)}")
    image = _Image(sensor, shape, size or sensor.image_size)
    if limb_test == "ellipsoid" and not isinstance(shape, EllipsoidShape):
        corners = [(1.0, 1.0), (float(image.samples), 1.0),
                   (float(image.samples), float(image.lines)), (1.0, float(image.lines))]
        if not all(image(c) for c in corners):
            log.info("limb image: the footprint is walked on the ellipsoid")
            image = _Image(sensor, cast(ShapeModel, EllipsoidShape(shape.radii)),
                           (image.lines, image.samples))
    while True:
        walk = _Walk(image, sinc, linc)
        try:
            points = walk.to_edges(walk.outline())
            ring = _drop_twist(_lonlat(image, points))
            break
        except _WalkFailed as exc:
            sinc, linc = sinc * 2 // 3, linc * 2 // 3
            if not (increase_precision and (sinc > 1 or linc > 1)):
                more = ("precision cannot be increased further" if increase_precision else
                        "the increments may be too large; try smaller --sinc/--linc or "
                        "--increaseprecision")
                raise FootprintError(f"no footprint outline found ({exc}): {more}") from None
            log.info("footprint walk failed (%s); retrying with SINC=%d LINC=%d", exc, sinc,
                     linc)
    polygon = split_at_seam(_close_over_pole(image, ring))
    if polygon.is_empty:
        raise FootprintError("the footprint outline encloses no area")
    return Footprint(polygon, walk.sinc, walk.linc)
