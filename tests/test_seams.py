"""Images across the 180 and the 0/360 meridians: LONSEAM=AUTO, ERROR, CONTINUE in both
LongitudeDomains, for a frame camera and a line scanner.

Fixtures: Clementine UVVIS (frame, the Moon) and MRO CTX (line scanner, Mars, cut to
512 detector columns) from the real ISDs, turned about the spin axis so that the image
centre sees longitude 180 or 0 (tests/geometry_cases.py); pixels are ramps that give
back the input coordinates. The grid keywords are derived here from the image outline
and cam2map's rules (Camera::GroundRange, IntersectsLongitudeDomain, the LONSEAM
switch, Equirectangular's formulas, CreateForCube's snapping); the pixels and the
valid mask are checked against the camera evaluated at every output pixel (the dense
exact projection), to 0.01 px.
"""

from __future__ import annotations

import math

import geometry_cases as gc
import numpy as np
import pytest
from conftest import need

from csm2map_core.errors import GridError
from csm2map_core.job.params import Cam2MapParameters
from csm2map_core.job.pipeline import Projector

#: name -> (ISD under the data folder, target, line scanner?, map resolution m)
CAMERAS = {
    "frame": ("isds/clem_uvvis_isd.json", "MOON", False, 121.0),
    "linescan": ("ctx/ctx_isd.json", "MARS", True, 5.0),
}


@pytest.fixture(scope="module")
def seam_cubes(data_dir, tmp_path_factory):
    """(camera, meridian) -> (cube, ISD path, ISD) with the image centre on the meridian."""
    folder = tmp_path_factory.mktemp("seams")
    out = {}
    for name, (path, target, line_scan, _res) in CAMERAS.items():
        isd = gc.load_isd_json(need(data_dir / path))
        if line_scan:
            isd = gc.narrowed_line_scan_isd(isd, 2272, 512)
        for meridian in (180.0, 0.0):
            moved = gc.longitude_shifted_isd(isd, meridian)
            cube, isd_path = gc.ramp_cube(folder / f"{name}_{int(meridian)}.cub", moved,
                                          target)
            out[name, meridian] = (cube, isd_path, moved)
    maps = {}
    for domain in (360, 180):
        maps[domain] = folder / f"equirectangular_{domain}.map"
        maps[domain].write_text("Group = Mapping\n  ProjectionName = Equirectangular\n"
                                f"  LongitudeDomain = {domain}\nEnd_Group\nEnd\n")
    return out, maps


def _projector(seam_cubes, camera, meridian, domain, lonseam, **kw) -> Projector:
    cubes, maps = seam_cubes
    cube, isd_path, _ = cubes[camera, meridian]
    return Projector.from_params(Cam2MapParameters(
        input=cube, isd=isd_path, map_file=maps[domain], lonseam=lonseam, pixres="mpp",
        resolution=CAMERAS[camera][3], interp="bilinear", **kw))


def _expected_equirectangular(isd, domain: int, res: float, full_domain: bool = False):
    """The Mapping keywords and size cam2map gives the image in an Equirectangular map
    of ``domain`` (MINIMIZE), from the image outline and ISIS's formulas."""
    lat, lon = gc.outline_latlon(isd)
    lon = gc.in_domain(lon, domain)
    minlat, maxlat = float(lat.min()), float(lat.max())
    if full_domain:
        minlon, maxlon = (0.0, 360.0) if domain == 360 else (-180.0, 180.0)
    else:
        minlon, maxlon = float(lon.min()), float(lon.max())
    clat, clon = (minlat + maxlat) / 2, (minlon + maxlon) / 2
    a = float(isd["radii"]["semimajor"]) * 1000.0
    b = float(isd["radii"]["semiminor"]) * 1000.0
    r = gc.local_radius(clat, a, b)
    x = r * math.cos(math.radians(clat)) * np.radians(lon - clon)
    y = r * np.radians(lat)
    ulx, uly, samples, lines = gc.snapped(float(x.min()), float(x.max()), float(y.min()),
                                          float(y.max()), res)
    keys = {"LongitudeDomain": domain, "MinimumLatitude": minlat, "MaximumLatitude": maxlat,
            "MinimumLongitude": minlon, "MaximumLongitude": maxlon, "CenterLatitude": clat,
            "CenterLongitude": clon, "UpperLeftCornerX": ulx, "UpperLeftCornerY": uly}
    return keys, samples, lines


def _assert_grid(projector: Projector, keys: dict, samples: int, lines: int) -> None:
    g = projector.grid
    m = g.mapping
    assert (g.samples, g.lines) == (samples, lines)
    assert int(m["LongitudeDomain"]) == keys["LongitudeDomain"]
    for key in ("MinimumLatitude", "MaximumLatitude", "MinimumLongitude",
                "MaximumLongitude", "CenterLatitude", "CenterLongitude"):
        # the walk and our outline see the same pixel edges: 1e-9 degree
        assert float(m[key]) == pytest.approx(keys[key], abs=1e-9), key
    for key in ("UpperLeftCornerX", "UpperLeftCornerY"):
        assert float(m[key]) == pytest.approx(keys[key], abs=1e-6), key


def _assert_pixels(projector: Projector, window=None) -> dict:
    r = gc.against_dense(projector, window)
    assert r["mask_vs_exact"] == 0 and r["mask_vs_dense"] == 0, r
    assert r["line_error"] <= 0.01 and r["sample_error"] <= 0.01, r
    assert r["dense_error"] <= 1e-4, r  # the dense product is the exact one
    return r


# --------------------------------------------------------------------------- AUTO


@pytest.mark.parametrize("camera", list(CAMERAS))
@pytest.mark.parametrize("meridian", [180.0, 0.0])
@pytest.mark.parametrize("domain", [360, 180])
def test_lonseam_auto_projects_in_the_domain_the_image_does_not_cross(
        seam_cubes, camera, meridian, domain):
    """cam2map's switch: an image on the 180 meridian goes to 0..360, one on the prime
    meridian to -180..180, whichever domain the map file asked for (Camera::
    IntersectsLongitudeDomain with the map's domain, then the other one)."""
    projector = _projector(seam_cubes, camera, meridian, domain, "auto")
    isd = seam_cubes[0][camera, meridian][2]
    want = 360 if meridian == 180.0 else 180
    keys, samples, lines = _expected_equirectangular(isd, want, CAMERAS[camera][3])
    assert keys["MaximumLongitude"] - keys["MinimumLongitude"] < 5.0  # a compact range
    _assert_grid(projector, keys, samples, lines)
    r = _assert_pixels(projector)
    assert r["valid"] > 0.5 * samples * lines


# --------------------------------------------------------------------------- ERROR


@pytest.mark.parametrize("camera", list(CAMERAS))
@pytest.mark.parametrize(("meridian", "domain", "crosses"),
                         [(180.0, 180, True), (0.0, 360, True), (180.0, 360, False),
                          (0.0, 180, False)])
def test_lonseam_error_refuses_only_an_image_that_crosses_the_maps_seam(
        seam_cubes, camera, meridian, domain, crosses):
    if not crosses:
        projector = _projector(seam_cubes, camera, meridian, domain, "error")
        assert int(projector.grid.mapping["LongitudeDomain"]) == domain
        return
    with pytest.raises(GridError, match="crosses the longitude seam.*LONSEAM") as err:
        _projector(seam_cubes, camera, meridian, domain, "error")
    assert "\n" not in str(err.value)


# --------------------------------------------------------------------------- CONTINUE


@pytest.mark.parametrize("camera", list(CAMERAS))
@pytest.mark.parametrize(("meridian", "domain"), [(180.0, 180), (0.0, 360)])
def test_lonseam_continue_keeps_the_domain_and_loses_no_column(seam_cubes, camera,
                                                               meridian, domain):
    """The range spans the whole domain and the image is cut in two, at the map's two
    edges (as cam2map makes it). Every output pixel the camera sees inside the image
    holds its pixel, on both sides of the seam; nothing is drawn between the halves
    (ISIS3 #1413's streaks came from forward patches straddling the seam)."""
    projector = _projector(seam_cubes, camera, meridian, domain, "continue")
    isd = seam_cubes[0][camera, meridian][2]
    keys, samples, lines = _expected_equirectangular(isd, domain, CAMERAS[camera][3],
                                                     full_domain=True)
    _assert_grid(projector, keys, samples, lines)
    g = projector.grid
    auto = _projector(seam_cubes, camera, meridian, domain, "auto").grid
    width = auto.samples + 16
    assert g.samples > 100 * width  # the whole domain: far wider than the image
    left = _assert_pixels(projector, g.subgrid(0, 0, g.lines, width))
    right = _assert_pixels(projector, g.subgrid(0, g.samples - width, g.lines, width))
    middle = projector.project(g.subgrid(0, g.samples // 2 - width // 2, g.lines, width))
    assert not middle.valid.any()
    assert left["valid"] > 0 and right["valid"] > 0
    # each half touches its edge of the map, and its columns run without a gap
    for window, edge in ((g.subgrid(0, 0, g.lines, width), 0),
                         (g.subgrid(0, g.samples - width, g.lines, width), width - 1)):
        cols = np.flatnonzero(projector.project(window).valid.any(axis=0))
        assert edge in (cols[0], cols[-1])
        assert np.all(np.diff(cols) == 1)
        assert 0 < len(cols) < width - 8  # and ends inside the window


def test_a_range_on_the_other_side_of_the_planet_is_an_error(seam_cubes, tmp_path, capsys):
    """An image on the 180 meridian and a user range around the prime meridian."""
    from csm2map_core.cli import main

    cube, isd_path, _ = seam_cubes[0]["frame", 180.0]
    out = tmp_path / "out.tif"
    assert main(["csm2map", str(cube), str(out), f"--isd={isd_path}", "defaultrange=camera",
                 "minlon=-10", "maxlon=10", "-q"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "does not overlap the image" in err
    assert "MINLON" in err and not out.exists()
