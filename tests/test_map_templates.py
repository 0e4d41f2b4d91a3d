"""ISIS's map templates: shipped, found as cam2map users name them, refused where cam2map
refuses them, and a Galileo and a CTX job projected with each of them."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest
import rasterio
from conftest import need

from csm2map_core.cli import main
from csm2map_core.errors import MapFileError, ProjectionError
from csm2map_core.grid.build import build_grid, image_boundary, isis_round
from csm2map_core.job.params import Cam2MapParameters
from csm2map_core.job.pipeline import Projector
from csm2map_core.projection.map_templates import list_templates, projection_mapping
from csm2map_core.projection.mapfile import (
    find_map_file,
    load_mapping,
    shipped_template,
    shipped_templates,
)
from csm2map_core.projection.registry import projection_class

# isis/appdata/templates/maps (DOI-USGS/ISIS3 at 7ca57fa), less its two ring-plane
# templates (planar, ringcylindrical), with the ProjectionName each one sets
ISIS_TEMPLATES = {
    "ellipsoidtransverseazimuthal.map": "UpturnedEllipsoidTransverseAzimuthal",
    "equirectangular.map": "Equirectangular",
    "lambertazimuthalequalarea.map": "LambertAzimuthalEqualArea",
    "lambertconformal.map": "LambertConformal",
    "mercator.map": "Mercator",
    "mollweide.map": "Mollweide",
    "obliquecylindrical.map": "ObliqueCylindrical",
    "orthographic.map": "Orthographic",
    "pointperspective.map": "PointPerspective",
    "polarstereographic.map": "PolarStereographic",
    "robinson.map": "Robinson",
    "simplecylindrical.map": "SimpleCylindrical",
    "sinusoidal.map": "Sinusoidal",
    "transversemercator.map": "TransverseMercator",
}
# What ISIS's constructors read and cannot default (checked in their source).
NO_DEFAULT = {
    "pointperspective.map": ("Distance",),
    "obliquecylindrical.map": ("PoleLatitude", "PoleLongitude", "PoleRotation"),
    "lambertconformal.map": ("FirstStandardParallel", "SecondStandardParallel"),
}
BODY_KEYS = ("TargetName", "EquatorialRadius", "PolarRadius", "LatitudeType",
             "LongitudeDirection", "LongitudeDomain", "MinimumLatitude", "MaximumLatitude",
             "MinimumLongitude", "MaximumLongitude", "PixelResolution")


def _commented(path: Path) -> dict[str, str]:
    """The keywords a template leaves commented out, with their example values."""
    out = {}
    for line in path.read_text().splitlines():
        m = re.match(r"#\s*(\w+)\s*=\s*(\S+)", line)
        if m:
            out[m.group(1)] = m.group(2)
    return out


# --------------------------------------------------------------------------- the files

def test_every_isis_template_ships_written_from_its_keywords(data_dir):
    assert {p.name for p in shipped_templates()} == set(ISIS_TEMPLATES)
    for name, projection in ISIS_TEMPLATES.items():
        path = shipped_template(name)
        assert load_mapping(path) == {"ProjectionName": projection}
        cls = projection_class(projection)
        commented = _commented(path)
        # the projection's own keywords (ISIS lists them all) and the body's
        assert set(cls._required) <= set(commented), name
        assert set(BODY_KEYS) <= set(commented), name
        assert NO_DEFAULT.get(name, ()) == cls.keywords_without_default()
    for name in ("sinusoidal.map", "equirectangular.map", "polarstereographic.map",
                 "simplecylindrical.map", "orthographic.map"):
        isis = need(data_dir / "maps" / name)
        ours = shipped_template(name)
        assert load_mapping(ours) == load_mapping(isis)
        assert set(_commented(isis)) <= set(_commented(ours))
        # our own text: no line of ISIS's comments is copied
        theirs = {ln.strip() for ln in isis.read_text().splitlines()
                  if ln.startswith("#") and "=" not in ln and len(ln.strip()) > 12}
        assert not theirs & {ln.strip() for ln in ours.read_text().splitlines()}


def test_map_names_resolve_as_cam2map_users_write_them(tmp_path, monkeypatch):
    """$ISISROOT/appdata/templates/maps/NAME.map: ISIS's file when $ISISROOT has it, our
    copy otherwise; $base/templates/maps/NAME.map and a bare NAME.map likewise."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("ISISROOT", raising=False)
    monkeypatch.delenv("ISISDATA", raising=False)
    monkeypatch.delenv("ISIS3DATA", raising=False)
    ours = shipped_template("robinson.map")
    for text in ("$ISISROOT/appdata/templates/maps/robinson.map",
                 "${ISISROOT}/appdata/templates/maps/robinson.map",
                 "$base/templates/maps/robinson.map", "robinson.map"):
        assert find_map_file(text) == ours, text
    isis = tmp_path / "isis"
    folder = isis / "appdata" / "templates" / "maps"
    folder.mkdir(parents=True)
    monkeypatch.setenv("ISISROOT", str(isis))
    # $ISISROOT set but without the file: still ours
    assert find_map_file("$ISISROOT/appdata/templates/maps/robinson.map") == ours
    (folder / "robinson.map").write_text("Group = Mapping\n  ProjectionName = Robinson\n"
                                         "  CenterLongitude = 170.0\nEnd_Group\n")
    assert find_map_file("$ISISROOT/appdata/templates/maps/robinson.map") == \
        folder / "robinson.map"
    # a file of that name here is the user's; a path into a folder is never ours
    (tmp_path / "robinson.map").write_text("Group = Mapping\n  ProjectionName = Robinson\n"
                                           "End_Group\n")
    assert find_map_file("robinson.map") == Path("robinson.map")
    assert find_map_file("elsewhere/robinson.map") == Path("elsewhere/robinson.map")
    assert find_map_file("$ISISROOT/other/robinson.map") == \
        Path("$ISISROOT/other/robinson.map")
    with pytest.raises(MapFileError, match="ring-plane projection"):
        load_mapping(find_map_file("$ISISROOT/appdata/templates/maps/planar.map"))


def test_projection_names_and_template_names():
    assert projection_mapping("robinson") == {"ProjectionName": "Robinson"}
    assert projection_mapping("Robinson") == {"ProjectionName": "Robinson"}
    assert projection_mapping("ellipsoidtransverseazimuthal.map") == {
        "ProjectionName": "UpturnedEllipsoidTransverseAzimuthal"}
    assert projection_mapping("upturnedellipsoidtransverseazimuthal") == {
        "ProjectionName": "UpturnedEllipsoidTransverseAzimuthal"}
    # no ISIS template, but ISIS knows the projection
    assert projection_mapping("lunarazimuthalequalarea") == {
        "ProjectionName": "LunarAzimuthalEqualArea"}
    with pytest.raises(ProjectionError, match="'Bonne' is not a projection ISIS knows"):
        projection_mapping("Bonne")
    with pytest.raises(ProjectionError, match="ring-plane"):
        projection_mapping("RingCylindrical")


def test_list_templates(capsys):
    with pytest.raises(SystemExit) as stop:   # as --help: no FROM or TO needed
        main(["csm2map", "--list-templates"])
    assert stop.value.code == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 1 + len(ISIS_TEMPLATES)
    rows = {ln.split()[0]: ln for ln in lines[1:]}
    assert set(rows) == set(ISIS_TEMPLATES)
    for name, projection in ISIS_TEMPLATES.items():
        assert rows[name].split()[1] == projection
    assert "Distance" in rows["pointperspective.map"]
    assert "FirstStandardParallel, SecondStandardParallel" in rows["lambertconformal.map"]
    assert "CenterLongitude = 0" in rows["ellipsoidtransverseazimuthal.map"]
    assert "the pole on the range's side" in rows["polarstereographic.map"]
    assert [i.name for i in list_templates()] == sorted(ISIS_TEMPLATES)


# ------------------------------------------------------------------------ bad input

def _galileo_args(data_dir) -> list[str]:
    g = data_dir / "galileo"
    return [f"from={need(g / '5165r.cub')}", f"--kernel={g / 'ssiAddendum005.ti'}",
            f"--kernel={g / 'pck00008_europa.tpc'}", "-q"]


@pytest.mark.parametrize("template, keywords", [
    ("pointperspective.map", "Mapping keyword Distance is missing"),
    ("obliquecylindrical.map", "Mapping keywords PoleLatitude, PoleLongitude, PoleRotation "
                               "are missing"),
    ("lambertconformal.map", "Mapping keywords FirstStandardParallel, SecondStandardParallel "
                             "are missing"),
    ("ellipsoidtransverseazimuthal.map", "MaximumLongitude = 177.262.* is more than 90 "
                                         "degrees from CenterLongitude = 0.0"),
])
def test_templates_cam2map_refuses_are_refused(template, keywords, data_dir, tmp_path,
                                               monkeypatch, capsys):
    monkeypatch.delenv("ISISROOT", raising=False)
    out = tmp_path / "out.tif"
    code = main(["csm2map", *_galileo_args(data_dir), f"to={out}",
                 f"map=$ISISROOT/appdata/templates/maps/{template}"])
    err = capsys.readouterr().err
    assert code == 1
    assert len(err.strip().splitlines()) == 1 and re.search(keywords, err), err
    assert not out.exists() and not out.with_suffix(".pvl").exists()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("text, message", [
    ("ProjectionName = Bonne\n  CenterLongitude = 0.0", "ProjectionName 'Bonne' is not a "
                                                         "projection ISIS knows; use one of"),
    ("ProjectionName = RingCylindrical\n  CenterRingLongitude = 0.0",
     "RingCylindrical is one of ISIS's ring-plane projections"),
    ("ProjectionName = LunarAzimuthalEqualArea", "Mapping keyword MaximumLibration is "
                                                 "missing"),
    ("ProjectionName = Mollweide\n  CenterLongitude = 0.0\n  LongitudeDomain = 270",
     "LongitudeDomain = 270"),
])
def test_bad_map_files_are_one_line_errors(text, message, data_dir, tmp_path, capsys):
    bad = tmp_path / "bad.map"
    bad.write_text(f"Group = Mapping\n  {text}\nEnd_Group\n")
    out = tmp_path / "out.tif"
    assert main(["csm2map", *_galileo_args(data_dir), f"to={out}", f"map={bad}"]) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and message in err, err
    assert not out.exists()


def test_unknown_projection_option(data_dir, tmp_path, capsys):
    g = data_dir / "galileo"
    out = tmp_path / "out.tif"
    assert main(["csm2map", str(need(g / "5165r.cub")), str(out), "--projection", "Bonne",
                 f"--kernel={g / 'ssiAddendum005.ti'}", f"--kernel={g / 'pck00008_europa.tpc'}",
                 "-q"]) == 1
    err = capsys.readouterr().err
    assert "ProjectionName 'Bonne' is not a projection ISIS knows" in err
    assert not out.exists()


# ------------------------------------------------------------- a job with every template

# The keywords ISIS cannot default, for each image (and UpturnedEllipsoidTransverse-
# Azimuthal's centre, whose default 0 lies more than 90 degrees from both images).
FILLED = {
    "galileo": {"pointperspective.map": {"Distance": "5000.0"},
                "obliquecylindrical.map": {"PoleLatitude": "50.0", "PoleLongitude": "200.0",
                                           "PoleRotation": "20.0"},
                "lambertconformal.map": {"FirstStandardParallel": "-10.0",
                                         "SecondStandardParallel": "-25.0"},
                "ellipsoidtransverseazimuthal.map": {"CenterLongitude": "171.0"}},
    "ctx": {"pointperspective.map": {"Distance": "500.0"},
            "obliquecylindrical.map": {"PoleLatitude": "20.0", "PoleLongitude": "100.0",
                                       "PoleRotation": "30.0"},
            "lambertconformal.map": {"FirstStandardParallel": "60.0",
                                     "SecondStandardParallel": "75.0"},
            "ellipsoidtransverseazimuthal.map": {"CenterLongitude": "174.0"}},
}


def _filled(template: str, values: dict[str, str], folder: Path) -> Path:
    """The shipped template with keywords uncommented and set, as a user edits it."""
    text = shipped_template(template).read_text()
    for key, value in values.items():
        text, n = re.subn(rf"^#\s*{key}\s*=.*$", f"  {key} = {value}", text, flags=re.M)
        assert n == 1, key
    path = folder / template
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def jobs(data_dir):
    """A projector per image (nearest neighbour, so that pixels can be checked exactly)."""
    g, c = data_dir / "galileo", data_dir / "ctx"
    out = {}
    for name, cube, extra in (
            ("galileo", g / "5165r.cub",
             dict(kernels=[g / "ssiAddendum005.ti", g / "pck00008_europa.tpc"])),
            ("ctx", c / "ctxTestImage.cub", dict(shape_model="ellipsoid"))):
        params = Cam2MapParameters.from_options(need(cube), interp="nearest", **extra)
        out[name] = Projector.from_params(params), params
    return out


@pytest.mark.parametrize("image", ["galileo", "ctx"])
@pytest.mark.parametrize("template", sorted(ISIS_TEMPLATES))
def test_a_job_with_each_template(image, template, jobs, tmp_path, monkeypatch):
    monkeypatch.delenv("ISISROOT", raising=False)
    monkeypatch.chdir(tmp_path)
    base, params = jobs[image]
    params = dataclasses.replace(
        params, map_file=Path(f"$ISISROOT/appdata/templates/maps/{template}"))
    filled = FILLED[image].get(template)
    if image == "ctx" and template == "lambertazimuthalequalarea.map":
        # ISIS's LAEA forward converts a planetocentric latitude given in radians as if
        # in degrees (kept: test_projection.py), its inverse correctly: on Mars at 67.5
        # degrees the range walked through the forward lies 34 km from where the inverse
        # looks, and this 120 m image falls outside the grid, as in cam2map. The
        # planetographic map has no such mismatch.
        grid = build_grid(params.grid_request(), base.sensor, base.shape, base.target)
        assert not base.with_grid(grid).project().valid.any()
        filled = {"LatitudeType": "Planetographic"}
    elif filled:
        with pytest.raises(MapFileError, match="|".join(filled)):
            build_grid(params.grid_request(), base.sensor, base.shape, base.target)
    if filled:
        params = dataclasses.replace(params, map_file=_filled(template, filled, tmp_path))
    grid = build_grid(params.grid_request(), base.sensor, base.shape, base.target)
    m = grid.mapping
    projection = ISIS_TEMPLATES[template]
    cls = projection_class(projection)
    assert m["ProjectionName"] == projection and m["TargetName"] == base.target
    assert set(cls._required) <= set(m)
    # ISIS's defaults, from the range the Mapping group itself records
    lacking = {k: v for k, v in m.items() if k not in cls._defaults or (filled and k in filled)}
    for key, value in cls.isis_defaults(lacking).items():
        assert m[key] == isis_round(value), key
    # PIXRES=CAMERA: the camera's resolution whatever the projection; Scale from it
    default = dataclasses.replace(params, map_file=None, isis_style=True)
    sinusoidal = build_grid(default.grid_request(), base.sensor, base.shape, base.target)
    assert m["PixelResolution"] == sinusoidal.mapping["PixelResolution"]
    scale = 2 * math.pi * grid.projection.true_scale_radius / (360 * grid.resolution)
    assert m["Scale"] == pytest.approx(scale, rel=1e-12)
    # DEFAULTRANGE=MINIMIZE: the grid is the image outline's extent, to the pixel
    line, sample = image_boundary(base.sensor.image_size)
    ox, oy = base.with_grid(grid).image_to_map(line, sample)
    res = grid.resolution
    xmin, xmax, ymin, ymax = grid.ulx, grid.ulx + grid.samples * res, \
        grid.uly - grid.lines * res, grid.uly
    assert xmin <= np.nanmin(ox) < xmin + res and ymax - res < np.nanmax(oy) <= ymax
    assert abs(np.nanmax(ox) - xmax) <= res and abs(np.nanmin(oy) - ymin) <= res
    # every pixel is the input pixel the camera sees at its centre (nearest neighbour:
    # its value, or its special class, Null included), and no pixel seeing no image
    # holds data
    job = base.with_grid(grid)
    product = job.project()
    rows, cols = np.indices(grid.shape)
    x = grid.ulx + (cols.ravel() + 0.5) * res
    y = grid.uly - (rows.ravel() + 0.5) * res
    lines, samples = base.sensor.image_size
    il, isa = job.map_to_image(x, y)
    valid = product.valid.ravel()
    assert valid.sum() > 0.5 * min(lines * samples, valid.size)
    edge = 0.01   # the coarse grid's accuracy (px): a pixel at the image's edge may
    assert np.all((il[valid] >= -edge) & (il[valid] <= lines + edge)
                  & (isa[valid] >= -edge) & (isa[valid] <= samples + edge))
    seen = ((il > 0) & (il < lines) & (isa > 0) & (isa < samples)
            & (np.abs(il - np.round(il)) > 0.02) & (np.abs(isa - np.round(isa)) > 0.02))
    assert seen.sum() > 0.9 * valid.sum()
    values, classes = base.cube.read(1)
    li, si = np.floor(il[seen]).astype(int), np.floor(isa[seen]).astype(int)
    np.testing.assert_array_equal(product.special.ravel()[seen], classes[li, si])
    np.testing.assert_array_equal(product.values.ravel()[seen], values[li, si])


def test_geotiffs_of_projections_with_and_without_proj(data_dir, tmp_path, monkeypatch):
    """Robinson has no PROJ equal: a local CRS, a note saying so, the Mapping group in
    the sidecar. Mollweide's CRS is PROJ's moll, and places the pixels where ISIS does."""
    from csm2map_core.projection.registry import projection_from_mapping

    monkeypatch.delenv("ISISROOT", raising=False)
    cube = need(data_dir / "ctx" / "ctxTestImage.cub")
    for name in ("robinson", "mollweide"):
        out = tmp_path / f"{name}.tif"
        assert main(["csm2map", f"from={cube}", f"to={out}", "--shape-model", "ellipsoid",
                     f"map=$ISISROOT/appdata/templates/maps/{name}.map", "-q"]) == 0
        mapping = load_mapping(out.with_suffix(".pvl"))
        p = projection_from_mapping(mapping)
        with rasterio.open(out) as ds:
            tags, crs, t = ds.tags(), ds.crs, ds.transform
        assert (t.c, t.f, t.a) == (mapping["UpperLeftCornerX"], mapping["UpperLeftCornerY"],
                                   mapping["PixelResolution"])
        if name == "robinson":
            assert crs.to_wkt().startswith("LOCAL_CS")
            assert "ISIS Robinson: no PROJ equivalent" in tags["CRS_NOTE"]
            assert "sidecar" in tags["CRS_NOTE"]
        else:
            from pyproj import CRS, Transformer

            proj = CRS.from_wkt(tags["CRS_WKT2"])
            assert "CRS_NOTE" not in tags and proj.to_dict()["proj"] == "moll"
            lat, lon = p.to_latlon(t.c + 5.5 * t.a, t.f - 7.5 * t.a)
            px, py = Transformer.from_crs(proj.geodetic_crs, proj, always_xy=True).transform(
                lon, lat)
            assert math.hypot(px - (t.c + 5.5 * t.a), py - (t.f - 7.5 * t.a)) < 1e-6


def test_a_template_from_an_isis_installation_is_used(data_dir, tmp_path, monkeypatch):
    """With ISIS installed, $ISISROOT's own template is read (its CenterLongitude kept)."""
    folder = tmp_path / "isis" / "appdata" / "templates" / "maps"
    folder.mkdir(parents=True)
    (folder / "robinson.map").write_text("Group = Mapping\n  ProjectionName = Robinson\n"
                                         "  CenterLongitude = 170.0\nEnd_Group\n")
    monkeypatch.setenv("ISISROOT", str(tmp_path / "isis"))
    out = tmp_path / "out.tif"
    cube = need(data_dir / "ctx" / "ctxTestImage.cub")
    assert main(["csm2map", f"from={cube}", f"to={out}", "--shape-model", "ellipsoid",
                 "map=$ISISROOT/appdata/templates/maps/robinson.map", "-q"]) == 0
    assert load_mapping(out.with_suffix(".pvl"))["CenterLongitude"] == 170.0


@pytest.mark.parametrize("how", [["map=robinson.map"], ["--projection", "robinson"],
                                 ["--projection", "Robinson"], ["map=$base/templates/maps/"
                                                                "robinson.map"]])
def test_template_by_name_or_projection(how, data_dir, tmp_path, monkeypatch):
    """map=NAME.map, --projection NAME (a template's or a projection's name) and older
    ISIS's $base path all give the same product."""
    for key in ("ISISROOT", "ISISDATA", "ISIS3DATA", "base"):
        monkeypatch.delenv(key, raising=False)
    monkeypatch.chdir(tmp_path)
    cube = need(data_dir / "ctx" / "ctxTestImage.cub")
    out = tmp_path / "out.tif"
    args = ["csm2map", str(cube), str(out)] if how[0].startswith("--") else \
        ["csm2map", f"from={cube}", f"to={out}"]
    assert main([*args, *how, "--shape-model", "ellipsoid", "-q"]) == 0
    mapping = load_mapping(out.with_suffix(".pvl"))
    assert mapping["ProjectionName"] == "Robinson"
    assert mapping["CenterLongitude"] == isis_round(
        (mapping["MinimumLongitude"] + mapping["MaximumLongitude"]) / 2)
