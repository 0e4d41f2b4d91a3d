"""The footprint, always: ISIS's footprintinit computed through our camera, split at the
seam, closed over a pole, written into the cube as ISIS's Polygon blob and read back.

References: ISIS's own tests of footprintinit and ImagePolygon (vertex counts of its
DefaultCube fixture, whose label and SPICE are in ``isis_tests/defaultImage``), and the
footprintinit polygons that three crops in ``instruments/cubes`` carry from their
parent image (their History records the call: SINC/LINC 100 for the Viking images,
SINC 30 LINC 50 for THEMIS IR), and the seam-split MULTIPOLYGON of
``formats/e0902065.cal.sub.cub``. A crop starts at its parent's first pixel without
scaling, so its camera walks the parent's outline when given the parent's size.

Tolerances are the cameras' known differences from ISIS's: THEMIS IR was walked by
ISIS on MOLA's 463 m DEM; we walk it on the 21 x 11 global MOLA of ``dem/``: one ground
pixel (measured 0.62 px at most, 0.13 px median). Viking: ISIS's VikingCamera warps the
focal plane by the reseau marks measured on each image (ReseauDistortionMap); our camera
does too, but only with ISIS's master reseau file from $ISISDATA, which the test data
lacks, so here it has no warp; on these two images ISIS's outline lies 2.6-3.3 % further
from the image centre than ours (17-22 px median, 24-31 px at most, radially
outwards), so ours lies inside ISIS's within 35 px.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import shapely
from conftest import need
from shapely.affinity import translate
from shapely.geometry import MultiPolygon, Polygon
from test_history import appended_entry
from test_thin_images import _position_table, _rotation_table

from csm2map_core.camera import sensor_from_isd
from csm2map_core.cli import footprintinit_cmd, main
from csm2map_core.cube.label import get_object, parse_label, plain
from csm2map_core.cube.reader import open_cube
from csm2map_core.cube.tables import (
    find_object,
    footprint_wkt,
    list_objects,
    parse_footprint,
    read_blob,
)
from csm2map_core.cube.writer import write_cube
from csm2map_core.errors import FootprintError, OptionError
from csm2map_core.grid import image_footprint as walk
from csm2map_core.grid.footprint import footprint_mask, footprint_to_map
from csm2map_core.grid.image_footprint import image_footprint, split_at_seam
from csm2map_core.isd.builder import isd_from_cube
from csm2map_core.job.footprintinit import write_footprint
from csm2map_core.job.pipeline import Projector
from csm2map_core.shape.ground import image_points_to_ground
from csm2map_core.shape.models import DemShape, EllipsoidShape, xyz_to_latlon

REPO = Path(__file__).resolve().parents[1]

#: crop -> (SINC, LINC of its History's footprintinit, tolerance in ground pixels)
CROPS = {"I52634011RDR_crop.cub": (30, 50, 1.0),
         "F704b51.lev1_slo_crop.cub": (100, 100, 35.0),
         "F857a32.lev1_slo_crop.cub": (100, 100, 35.0)}


# ----------------------------------------------------------------------------- helpers


def _vertices(polygon) -> int:
    """ISIS's ImagePolygon::numVertices: every ring point of every polygon."""
    return sum(len(p.exterior.coords) for p in polygon.geoms)


def _metres(a: np.ndarray, b: np.ndarray, radius: float) -> np.ndarray:
    """Great-circle distance (m) between lon/lat points (degrees) on a sphere."""
    lon1, lat1, lon2, lat2 = (np.radians(v) for v in (a[:, 0], a[:, 1], b[:, 0], b[:, 1]))
    h = (np.sin((lat2 - lat1) / 2) ** 2
         + np.cos(lat1) * np.cos(lat2) * np.sin((lon2 - lon1) / 2) ** 2)
    return 2 * radius * np.arcsin(np.sqrt(h))


def _pixel_metres(sensor) -> float:
    line_res, sample_res = sensor.ground_resolution(0.5, 0.5, ellipsoid="triaxial")
    return float((line_res[0] + sample_res[0]) / 2)


def _rotated(isd: dict, rotation: np.ndarray) -> dict:
    """The ISD with the body frame turned by ``rotation`` (body-fixed -> new body-fixed):
    the same camera over another place of the body."""
    out = copy.deepcopy(isd)
    body = out["body_rotation"]
    constant = np.asarray(body.get("constant_rotation", np.eye(3).ravel()), float).reshape(3, 3)
    body["constant_rotation"] = (rotation @ constant).ravel().tolist()
    return out


def _rz(deg: float) -> np.ndarray:
    """Body-fixed vectors turned so that longitude ``deg`` becomes 0."""
    a = math.radians(deg)
    return np.array([[math.cos(a), math.sin(a), 0], [-math.sin(a), math.cos(a), 0], [0, 0, 1]])


def _ry(deg: float) -> np.ndarray:
    """Body-fixed vectors at longitude 0 turned ``deg`` towards the north pole."""
    t = math.radians(deg)
    return np.array([[math.cos(t), 0, -math.sin(t)], [0, 1, 0], [math.sin(t), 0, math.cos(t)]])


def _lonlat_of(sensor, shape, line, sample) -> np.ndarray:
    lat, lon, _ = xyz_to_latlon(image_points_to_ground(sensor, shape, line, sample))
    return np.column_stack([lon, lat])


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def default_cube(data_dir, tmp_path_factory) -> Path:
    """ISIS's DefaultCube fixture (Viking VO1 VIS-B, 1204 x 1056): its label and its
    SPICE written as the cube's tables, as ISIS's Cube::fromIsd does."""
    d = data_dir / "isis_tests" / "defaultImage"
    label = parse_label(need(d / "defaultCube.pvl").read_text())
    spice = json.loads(need(d / "defaultCube.isd").read_text())
    isis = get_object(label, "IsisCube")
    groups = {g: plain(get_object(isis, g)) for g in ("Instrument", "Archive", "BandBin",
                                                        "Kernels", "Reseaus")}
    body = {**spice["body_rotation"], "constant_frames": [10014],
            "constant_rotation": np.eye(3).ravel().tolist()}  # no constant frame: identity
    tables = [_rotation_table("InstrumentPointing", spice["instrument_pointing"]),
              _position_table("InstrumentPosition", spice["instrument_position"], "Linear"),
              _rotation_table("BodyRotation", body),
              _position_table("SunPosition", spice["sun_position"], "Linear")]
    return write_cube(tmp_path_factory.mktemp("default") / "default.cub",
                      np.ones((1056, 1204), np.float32), pixel_type="UnsignedByte",
                      groups=groups, objects={"NaifKeywords": spice["naif_keywords"]},
                      tables=tables)


def _crop(data_dir: Path, name: str):
    path = need(data_dir / "instruments" / "cubes" / name)
    cube = open_cube(path)
    alpha = cube.alpha_cube()
    # the crop starts at its parent's first pixel, unscaled: parent pixel = crop pixel
    assert (alpha["AlphaStartingSample"], alpha["AlphaStartingLine"]) == (0.5, 0.5)
    assert alpha["AlphaEndingSample"] - 0.5 == alpha["BetaSamples"]
    parent = (int(alpha["AlphaLines"]), int(alpha["AlphaSamples"]))
    return path, cube.footprint(), sensor_from_isd(isd_from_cube(path)), parent


# ---------------------------------------------------------------- the walk, against ISIS


@pytest.mark.parametrize("inc, vertices", [(100, 49), (50, 95), (1, 4517)])
def test_walk_makes_isis_vertices_on_its_default_cube(default_cube, inc, vertices):
    """ISIS's FunctionalTestsFootprintinit (defaults: 49 vertices; LINC=SINC=50: 95)
    and UnitTestImagePolygon (increments of 1: 4517) on the DefaultCube: the walk's
    lattice, edge snapping, corners and closing give the same outline."""
    sensor = sensor_from_isd(isd_from_cube(default_cube))
    found = image_footprint(sensor, EllipsoidShape(sensor.triaxial_radii), sinc=inc, linc=inc)
    assert _vertices(found.polygon) == vertices
    assert len(found.polygon.geoms) == 1 and found.polygon.is_valid
    assert (found.sinc, found.linc) == (inc, inc)


def test_parent_outline_through_a_crop_is_isis_footprint_themis(data_dir):
    """THEMIS IR: the parent's 320 x 3600 outline walked through the crop's camera
    with the History's SINC 30, LINC 50, INCREASEPRECISION: ISIS's 167 vertices, in
    ISIS's order, each within one ground pixel of ISIS's."""
    path, isis, sensor, parent = _crop(data_dir, "I52634011RDR_crop.cub")
    dem = DemShape(need(data_dir / "dem" / "mola_compressed_prep.cub"), sensor.triaxial_radii)
    found = image_footprint(sensor, dem, sinc=30, linc=50, increase_precision=True,
                            size=parent)
    ours = np.asarray(found.polygon.geoms[0].exterior.coords)
    theirs = np.asarray(isis.geoms[0].exterior.coords)
    assert len(found.polygon.geoms) == len(isis.geoms) == 1
    assert len(ours) == len(theirs) == 167
    off = _metres(ours, theirs, np.mean(sensor.triaxial_radii)) / _pixel_metres(sensor)
    assert off.max() <= 1.0
    assert np.median(off) <= 0.25  # the DEMs differ in places; the walk does not


@pytest.mark.parametrize("name", ["F704b51.lev1_slo_crop.cub", "F857a32.lev1_slo_crop.cub"])
def test_parent_outline_through_a_crop_viking_inside_isis(data_dir, name):
    """Viking: ISIS's 49 vertices in ISIS's order; ours inside ISIS's outline and each
    within the reseau warp our camera lacks (module docstring) of ISIS's."""
    path, isis, sensor, parent = _crop(data_dir, name)
    dem = DemShape(need(data_dir / "dem" / "mola_compressed_prep.cub"), sensor.triaxial_radii)
    found = image_footprint(sensor, dem, size=parent)
    ours = np.asarray(found.polygon.geoms[0].exterior.coords)
    theirs = np.asarray(isis.geoms[0].exterior.coords)
    assert len(ours) == len(theirs) == 49
    off = _metres(ours, theirs, np.mean(sensor.triaxial_radii)) / _pixel_metres(sensor)
    assert off.max() <= CROPS[name][2]
    assert isis.covers(found.polygon)


@pytest.mark.parametrize("name", list(CROPS))
def test_crop_outline_lies_on_or_inside_isis_footprint(data_dir, name):
    """The 5 x 5 crop's own footprint (footprintinit's defaults: increments larger than
    the image) lies inside its parent's ISIS polygon, its first vertex (the parent's
    first corner) on ISIS's first vertex, within the tolerance (module docstring)."""
    path, isis, sensor, _ = _crop(data_dir, name)
    crop = image_footprint(sensor, EllipsoidShape(sensor.triaxial_radii)).polygon
    radius = float(np.mean(sensor.triaxial_radii))
    tol_m = CROPS[name][2] * _pixel_metres(sensor)
    corner = np.asarray(crop.geoms[0].exterior.coords)[:1]
    first = np.asarray(isis.geoms[0].exterior.coords)[:1]
    assert _metres(corner, first, radius)[0] <= tol_m
    tol_deg = math.degrees(tol_m / radius) / math.cos(math.radians(first[0, 1]))
    assert isis.buffer(tol_deg).covers(crop)
    assert _vertices(crop) == 5  # four corners and the closing point


# ------------------------------------------------------------------- the seam and poles


def test_seam_split_is_isis_split_of_e0902065(data_dir):
    """ISIS's own seam split: the two parts of e0902065's polygon, joined across the
    meridian into one ring and split again, come back as ISIS wrote them."""
    isis = open_cube(need(data_dir / "formats" / "e0902065.cal.sub.cub")).footprint()
    east, west = sorted(isis.geoms, key=lambda p: p.bounds[0])  # 0..1.4 and 359..360
    joined = shapely.union(translate(east, xoff=360.0), west).simplify(0)
    assert joined.geom_type == "Polygon"
    ring = np.asarray(joined.exterior.coords)
    ring[:, 0] %= 360.0  # back to 0..360: the ring now jumps at the seam
    split = split_at_seam(ring)
    assert split.is_valid and len(split.geoms) == 2
    assert split.symmetric_difference(isis).area <= 1e-12 * isis.area
    assert split.bounds == isis.bounds


@pytest.fixture(scope="module")
def clementine(data_dir):
    """A real frame camera over the Moon (a sphere: turning the body moves the
    footprint without changing it), and where its image centre looks."""
    isd = json.loads(need(data_dir / "isds" / "clem_uvvis_isd.json").read_text())
    sensor = sensor_from_isd(isd)
    assert len(set(sensor.triaxial_radii)) == 1
    shape = EllipsoidShape(sensor.triaxial_radii)
    lines, samples = sensor.image_size
    centre = _lonlat_of(sensor, shape, [lines / 2], [samples / 2])[0]
    return isd, shape, centre


def _turned_back(points: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    xyz = np.column_stack([np.cos(np.radians(points[:, 1])) * np.cos(np.radians(points[:, 0])),
                           np.cos(np.radians(points[:, 1])) * np.sin(np.radians(points[:, 0])),
                           np.sin(np.radians(points[:, 1]))]) @ rotation  # R^T v
    lat, lon, _ = xyz_to_latlon(xyz)
    return np.column_stack([lon, lat])


def _interior_covered(isd: dict, shape, polygon) -> None:
    sensor = sensor_from_isd(isd)
    lines, samples = sensor.image_size
    ll, ss = np.meshgrid(np.linspace(0.5, lines - 0.5, 30), np.linspace(0.5, samples - 0.5, 30))
    inside = _lonlat_of(sensor, shape, ll.ravel(), ss.ravel())
    assert shapely.covers(polygon, shapely.points(inside)).all()


@pytest.mark.parametrize("inc", [100, 20])
def test_seam_crossing_footprint_is_a_multipolygon(clementine, inc):
    """Turned to straddle the 0/360 meridian: two polygons, one ending at 0, one at 360,
    holding the unturned outline's vertices moved by the turn, the same area (a shift
    in longitude keeps areas in lon/lat), every image point inside."""
    isd, shape, (lon0, _) = clementine
    plain_fp = image_footprint(sensor_from_isd(isd), shape, sinc=inc, linc=inc).polygon
    turn = lon0 + 0.3  # the image centre at lon 359.7, its east part past 0
    turned = _rotated(isd, _rz(turn))
    fp = image_footprint(sensor_from_isd(turned), shape, sinc=inc, linc=inc).polygon
    assert fp.is_valid and len(fp.geoms) == 2
    assert sorted((p.bounds[0], p.bounds[2]) for p in fp.geoms)[0][0] == 0.0
    assert max(p.bounds[2] for p in fp.geoms) == 360.0
    assert fp.area == pytest.approx(plain_fp.area, rel=1e-9)
    moved = np.asarray(plain_fp.geoms[0].exterior.coords[:-1])
    moved[:, 0] = (moved[:, 0] - turn) % 360.0
    corners = np.vstack([np.asarray(p.exterior.coords) for p in fp.geoms])
    cut = np.isin(corners[:, 0], (0.0, 360.0))
    d = np.abs(corners[~cut][:, None, :] - moved[None, :, :]).max(axis=2).min(axis=1)
    assert d.max() < 1e-9 and (~cut).sum() >= len(moved)
    _interior_covered(turned, shape, fp)


def test_real_seam_footprint_usgscsm_framer(data_dir):
    """usgscsm's test framer looks at lon 0, lat 0: two parts meeting at the seam."""
    isd = json.loads(need(data_dir / "isds" / "orbitalFramer.json").read_text())
    sensor = sensor_from_isd(isd)
    shape = EllipsoidShape(sensor.triaxial_radii)
    fp = image_footprint(sensor, shape).polygon
    assert fp.is_valid and len(fp.geoms) == 2 and (fp.bounds[0], fp.bounds[2]) == (0, 360)
    _interior_covered(isd, shape, fp)


@pytest.mark.parametrize("pole", [90.0, -90.0])
def test_pole_footprint_is_closed_over_the_pole(clementine, pole, tmp_path):
    """Turned so that the image holds a pole: one polygon from lon 0 to 360 reaching
    the pole (ISIS's FixPolePoly), its other vertices the turned outline's; projected
    polar stereographic it covers every pixel csm2map projects from the image (so
    --clip-to-footprint removes none), and not one ring of pixels more."""
    isd, shape, (lon0, lat0) = clementine
    plain_fp = image_footprint(sensor_from_isd(isd), shape).polygon
    rotation = _rz(-40.0) @ _ry(pole - lat0 - math.copysign(0.2, pole)) @ _rz(lon0)
    turned = _rotated(isd, rotation)
    fp = image_footprint(sensor_from_isd(turned), shape).polygon
    assert fp.is_valid and len(fp.geoms) == 1
    assert (fp.bounds[0], fp.bounds[2]) == (0.0, 360.0)
    assert (fp.bounds[3] if pole > 0 else fp.bounds[1]) == pole
    ring = np.asarray(fp.geoms[0].exterior.coords)
    walked = ring[~np.isin(ring[:, 0], (0.0, 360.0))]
    back = _turned_back(walked, rotation)
    original = np.asarray(plain_fp.geoms[0].exterior.coords)
    d = _metres(back[:, None, :].repeat(len(original), 1).reshape(-1, 2),
                np.tile(original, (len(back), 1)), 1.0).reshape(len(back), -1).min(axis=1)
    assert np.degrees(d).max() < 1e-9
    _interior_covered(turned, shape, fp)

    lines, samples = sensor_from_isd(turned).image_size
    (tmp_path / "turned.json").write_text(json.dumps(turned))
    cube = write_cube(tmp_path / "turned.cub", np.ones((lines, samples), np.float32),
                      groups={"Instrument": {"TargetName": "Moon"}})
    polar = tmp_path / "polar.map"
    polar.write_text(f"Group = Mapping\n  ProjectionName = PolarStereographic\n"
                     f"  CenterLatitude = {pole}\n  CenterLongitude = 0\nEnd_Group\nEnd\n")
    projector = Projector.from_cube(cube, isd=tmp_path / "turned.json", map=polar,
                                    shape_model="ellipsoid")
    assert projector.footprint_source == "computed"
    valid = projector.project().valid
    mask = footprint_mask(projector.footprint_map(), projector.grid)
    assert not (valid & ~mask).any()
    clipped = projector.with_params(clip_to_footprint=True).project()
    assert (clipped.valid == valid).all()
    # Near a pole a straight lon/lat chord bows outwards on the ground (a few pixels
    # over 100-pixel steps, as ISIS's polygons do); walked finer, outline and image meet.
    fine = image_footprint(projector.sensor, shape, sinc=5, linc=5).polygon
    mask = footprint_mask(footprint_to_map(fine, projector.grid.projection), projector.grid)
    edge = sum(projector.grid.shape)
    assert (valid & ~mask).sum() <= 0.01 * edge and (mask & ~valid).sum() <= 0.05 * edge


def test_real_pole_footprint_dawn(data_dir):
    """Dawn FC over Vesta's south pole: one valid polygon down to -90, lon 0..360."""
    isd = json.loads(need(data_dir / "isds" / "dawnfc_isd.json").read_text())
    sensor = sensor_from_isd(isd)
    shape = EllipsoidShape(sensor.triaxial_radii)
    fp = image_footprint(sensor, shape).polygon
    assert fp.is_valid and len(fp.geoms) == 1
    assert fp.bounds[0] == 0.0 and fp.bounds[1] == -90.0 and fp.bounds[2] == 360.0
    _interior_covered(isd, shape, fp)


def test_limb_image_is_walked_on_the_ellipsoid(data_dir):
    """LIMBTEST=ELLIPSOID: a corner off the body makes the walk use the ellipsoid
    whatever the shape (here a DEM); SPICEINIT keeps the shape."""
    isd = json.loads(need(data_dir / "isds" / "galileossi_isd.json").read_text())
    sensor = sensor_from_isd(isd)
    corners = image_points_to_ground(sensor, EllipsoidShape(sensor.triaxial_radii),
                                     [0.5, 0.5], [0.5, sensor.image_size[1] - 0.5])
    assert np.isnan(corners[:, 0]).any()  # a limb image
    ellipsoid = image_footprint(sensor, EllipsoidShape(sensor.triaxial_radii)).polygon
    dem = _FlatDem(sensor.triaxial_radii, 20_000.0)
    assert image_footprint(sensor, dem).polygon.equals(ellipsoid)
    raised = image_footprint(sensor, dem, limb_test="spiceinit").polygon
    assert raised.is_valid and not raised.equals(ellipsoid)


@dataclass(frozen=True)
class _FlatDem:
    """A shape model that is not the ellipsoid: the ellipsoid raised by ``height`` m."""

    radii: tuple[float, float, float]
    height: float
    name: str = "raised ellipsoid"

    def _raised(self) -> EllipsoidShape:
        return EllipsoidShape(tuple(r + self.height for r in self.radii))

    def radius(self, lat_c, lon_e):
        return self._raised().radius(lat_c, lon_e)

    def intersect(self, origin, direction):
        return self._raised().intersect(origin, direction)


def test_increase_precision_retries_at_two_thirds(data_dir):
    """A limb image walked at 300 pixels has no closed outline: footprintinit fails
    (one line, naming INCREASEPRECISION), and with it retries at 300 * 2 / 3 = 200;
    at 400 no pixel has a lattice step to another: 400 -> 266 -> 177."""
    isd = json.loads(need(data_dir / "isds" / "galileossi_isd.json").read_text())
    sensor = sensor_from_isd(isd)
    shape = EllipsoidShape(sensor.triaxial_radii)
    for inc, used in ((300, 200), (400, 177)):
        with pytest.raises(FootprintError, match="increaseprecision") as err:
            image_footprint(sensor, shape, sinc=inc, linc=inc)
        assert "\n" not in str(err.value)
        found = image_footprint(sensor, shape, sinc=inc, linc=inc, increase_precision=True)
        assert (found.sinc, found.linc) == (used, used) and found.polygon.is_valid


def test_no_pixel_seeing_the_target_is_one_line(data_dir):
    """A camera whose pixel centres all miss the body: a one-line FootprintError."""
    isd = json.loads(need(data_dir / "isds" / "orbitalFramer.json").read_text())
    isd["focal_length_model"]["focal_length"] *= 0.0003  # so wide that every pixel misses
    sensor = sensor_from_isd(isd)
    with pytest.raises(FootprintError, match="no pixel") as err:
        image_footprint(sensor, EllipsoidShape(sensor.triaxial_radii))
    assert "\n" not in str(err.value)
    with pytest.raises(FootprintError, match="SINC=0"):
        image_footprint(sensor, EllipsoidShape(sensor.triaxial_radii), sinc=0)


# --------------------------------------------------------------- the blob, in the cube


def test_footprint_wkt_is_isis_text(data_dir):
    """Our WKT of ISIS's own polygon is ISIS's bytes (MULTIPOLYGON, 16 decimals)."""
    path = need(data_dir / "formats" / "e0902065.cal.sub.cub")
    cube = open_cube(path)
    raw = read_blob(find_object(cube.label, "Polygon", "Footprint"), "Polygon", cube.path)
    assert footprint_wkt(parse_footprint(raw, path)) == raw


def test_write_read_round_trip_keeps_the_wkt(data_dir, tmp_path):
    """Written into a copy of a cube and read back: the same WKT bytes and polygon,
    one Polygon object however often it is written, and the pixels, tables, other
    blobs and groups as they were."""
    src = need(data_dir / "galileo" / "5165r.cub")
    cube_path = tmp_path / "5165r.cub"
    shutil.copyfile(src, cube_path)
    cube_path.chmod(0o640)
    poly = MultiPolygon([Polygon([(10.25, -5.5), (20.125, -5.5), (20.125, 5.0), (10.25, -5.5)]),
                         Polygon([(350.0, 0.1), (360.0, 0.1), (360.0, 1.0), (350.0, 0.1)])])
    original = open_cube(src)
    for polygon in (poly, MultiPolygon([poly.geoms[0]]), shapely.segmentize(poly, 0.5)):
        write_footprint(cube_path, polygon)
        cube = open_cube(cube_path)
        obj = find_object(cube.label, "Polygon", "Footprint")
        assert list(obj.keys()) == ["Name", "StartByte", "Bytes"]  # ISIS's Blob label
        assert read_blob(obj, "Polygon", cube.path) == footprint_wkt(polygon)
        assert cube.footprint().equals_exact(polygon, 1e-12)
        assert len(list_objects(cube.label, "Polygon")) == 1
    assert cube.read(1)[0].tobytes() == original.read(1)[0].tobytes()
    assert cube.table_names() == original.table_names()
    for name in original.table_names():
        for field_name in original.table(name).fields:
            np.testing.assert_array_equal(cube.table(name)[field_name],
                                          original.table(name)[field_name])
    assert cube.history() == original.history()
    for group in ("Instrument", "Kernels", "BandBin", "Archive"):
        assert cube.group(group) == original.group(group)
    assert cube_path.stat().st_mode & 0o777 == 0o640
    assert not list(tmp_path.glob(".*.tmp"))


def test_isistools_footprintinit_writes_what_projector_reads(data_dir, tmp_path, capsys):
    """``isistools footprintinit`` on Galileo 5165r (no Polygon blob): the cube then
    holds ISIS's Polygon object, and csm2map reads it ("read") as it computed it."""
    g = need(data_dir / "galileo")
    cube_path = tmp_path / "5165r.cub"
    shutil.copyfile(g / "5165r.cub", cube_path)
    kernels = [str(g / "ssiAddendum005.ti"), str(g / "pck00008_europa.tpc")]
    before = Projector.from_cube(cube_path, kernels=kernels)
    assert before.footprint_source == "computed"
    assert main(["footprintinit", str(cube_path), *(f"--kernel={k}" for k in kernels)]) == 0
    err = capsys.readouterr().err
    assert "footprint written" in err and "33 vertices" in err and "SINC = 100" in err
    cube = open_cube(cube_path)
    assert find_object(cube.label, "Polygon", "Footprint") is not None
    params = appended_entry(open_cube(g / "5165r.cub").history(), cube.history(),
                            "footprintinit")
    assert params == {"FROM": str(cube_path), "SINC": "100", "LINC": "100",
                      "INCREASEPRECISION": "no"}
    after = Projector.from_cube(cube_path, kernels=kernels)
    assert after.footprint_source == "read"
    assert after.footprint_lonlat.equals_exact(before.footprint_lonlat, 1e-12)
    # ISIS style, as footprintinit takes it: a finer walk replaces the polygon
    assert main(["footprintinit", f"from={cube_path}", "sinc=50", "linc=50",
                 "increaseprecision=yes", *(f"--kernel={k}" for k in kernels), "-q"]) == 0
    assert _vertices(open_cube(cube_path).footprint()) == 65
    assert len(list_objects(open_cube(cube_path).label, "Polygon")) == 1


def test_bad_input_is_one_line_and_leaves_the_cube_untouched(data_dir, tmp_path, capsys):
    """Not a level-1 cube, no SPICE, not a cube at all, a detached label: exit 1, one
    line on stderr, the file byte for byte as it was, no temporary left."""
    cases = {"projected.cub": need(data_dir / "formats" / "isis3_unit_test.cub"),
             "nospice.cub": need(data_dir / "formats" /
                                 "FC21B0037339_15142232818F1C_3bands_truncated.cub")}
    text = tmp_path / "notes.cub"
    text.write_text("not a cube\n")
    for name, src in cases.items():
        shutil.copyfile(src, tmp_path / name)
    detached = _detached_copy(data_dir, tmp_path)
    for path in [*(tmp_path / n for n in cases), text, detached]:
        sha = _sha(path)
        code = main(["footprintinit", str(path), "--shape-model", "ellipsoid"])
        err = capsys.readouterr().err
        assert code == 1, path.name
        assert err.count("\n") == 1 and err.startswith("isistools footprintinit: error: ")
        assert _sha(path) == sha
    assert not list(tmp_path.glob(".*.tmp"))


def _detached_copy(data_dir: Path, tmp_path: Path) -> Path:
    """The demo cube's label detached from its pixels (a label and a data file)."""
    demo = REPO / "assets" / "demo_frame.cub"
    cube = open_cube(demo)
    data = tmp_path / "demo.data"
    shutil.copyfile(demo, data)
    text = cube.label_text.replace("    StartByte   = 65537\n",
                                   f"    ^Core       = {data.name}\n    StartByte   = 65537\n", 1)
    assert text != cube.label_text
    label = tmp_path / "demo.lbl"
    label.write_text(text)
    assert open_cube(label).data_path == data
    return label


# ------------------------------------------------------------- the projector and the CLI


def test_clip_to_footprint_works_on_a_cube_without_polygon(data_dir):
    """Galileo 5165r has no Polygon blob: the projector computes one, and the clip
    keeps only pixels inside it (the message appears only where computing fails)."""
    g = need(data_dir / "galileo")
    projector = Projector.from_cube(g / "5165r.cub", shape_model="ellipsoid",
                                    kernels=[g / "ssiAddendum005.ti", g / "pck00008_europa.tpc"],
                                    clip_to_footprint=True)
    assert projector.footprint_source == "computed"
    assert _vertices(projector.footprint_lonlat) == 33
    window = projector.grid.subgrid(0, 0, 256, 256)
    clipped = projector.project(window)
    full = projector.with_params(clip_to_footprint=False).project(window)
    assert not (clipped.valid & ~full.valid).any()
    assert (full.valid & ~clipped.valid).sum() <= 2 * 256  # an edge's worth, no more


def test_clip_message_only_when_computing_fails(data_dir, tmp_path):
    """A camera that sees the body in 4 pixel centres (and 9 pixel corners: the grid
    builds): no outline of more than 3 points at any increment, as in ISIS: only then
    the clip is refused."""
    isd = json.loads(need(data_dir / "isds" / "orbitalFramer.json").read_text())
    isd["focal_length_model"]["focal_length"] *= 0.001
    (tmp_path / "wide.json").write_text(json.dumps(isd))
    cube = write_cube(tmp_path / "wide.cub", np.ones((16, 16), np.float32),
                      groups={"Instrument": {"TargetName": "Test"}})
    plain_projector = Projector.from_cube(cube, isd=tmp_path / "wide.json",
                                          shape_model="ellipsoid")
    with pytest.raises(FootprintError):
        _ = plain_projector.footprint_source
    with pytest.raises(OptionError, match="none can be computed .*precision cannot be "
                       "increased further") as err:
        plain_projector.with_params(clip_to_footprint=True)
    assert "\n" not in str(err.value)


def test_cli_defaults_are_footprintinit_s():
    assert (footprintinit_cmd.SINC, footprintinit_cmd.LINC) == (walk.SINC, walk.LINC) == (100, 100)
    assert footprintinit_cmd.LIMB_TESTS == walk.LIMB_TESTS


def test_cli_starts_without_the_camera_stage():
    """Registering the subcommand imports no camera (a second at every start-up)."""
    code = ("import sys, csm2map_core.cli as c; c.build_parser(); "
            "print('csm2map_core.grid.image_footprint' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=REPO)
    assert out.stdout.strip() == "False"


def test_crossing_points_and_seam_split_units():
    """split_at_seam on rings that never cross, cross twice, and touch the pole."""
    square = np.array([[10, 0], [20, 0], [20, 10], [10, 10], [10, 0]], float)
    assert split_at_seam(square).equals(MultiPolygon([Polygon(square)]))
    across = np.array([[358, 0], [2, 0], [2, 10], [358, 10], [358, 0]], float)
    parts = split_at_seam(across)
    assert len(parts.geoms) == 2 and parts.area == pytest.approx(40.0)
    assert sorted(p.bounds for p in parts.geoms) == [(0, 0, 2, 10), (358, 0, 360, 10)]
    # round the north pole, closed along the 0 and 360 meridians as FixPolePoly does:
    # the jump at the pole is no crossing
    capped = np.array([[10, 80], [5, 80], [0, 80], [0, 90], [360, 90], [360, 80], [355, 80],
                       [270, 80], [180, 80], [90, 80], [15, 80], [10, 80]], float)
    cap = split_at_seam(capped)
    assert len(cap.geoms) == 1 and cap.area == pytest.approx(3600.0)
