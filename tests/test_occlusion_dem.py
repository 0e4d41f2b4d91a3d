"""A DEM shape end to end, and cam2map's OCCLUSION behind a ridge."""

from __future__ import annotations

import numpy as np
import pytest

from csm2map_core.demo import demo_cube, write_demo_dem
from csm2map_core.job.pipeline import Projector

RIDGE_LON = 83.45  # the demo image's centre longitude; the camera looks east at it


@pytest.fixture(scope="module")
def ridge_dem(tmp_path_factory):
    """A Mars radius DEM over the demo's footprint: flat, with a 12 km north-south ridge."""
    path = tmp_path_factory.mktemp("dem") / "ridge.cub"
    return write_demo_dem(path, lambda lat, lon: 12000.0 * np.exp(-((lon - RIDGE_LON) / 0.02)
                                                                 ** 2),
                          lat_range=(17.0, 19.5), lon_range=(82.0, 85.0), res_deg=0.005)


def test_dem_changes_the_geometry_and_occlusion_hides_the_far_side_of_the_ridge(ridge_dem):
    flat = Projector.from_cube(demo_cube())
    grid = flat.grid
    on_dem = flat.with_params(shape_model=str(ridge_dem))
    hidden = on_dem.with_params(occlusion=True)
    a, b, c = flat.project(), on_dem.project(), hidden.project()
    valid_a, valid_b, valid_c = a.valid, b.valid, c.valid
    # The DEM moves the ridge's pixels: the products differ where it stands.
    assert np.nanmax(np.abs(a.values - b.values)) > 20
    # Occlusion removes the ridge's shadow as the camera sees it: a band east of the crest
    # (the camera looks east, 20-30 degrees off nadir), no wider than 12 km x tan(35 deg).
    lost = valid_b & ~valid_c
    assert 0.1 * valid_b.sum() < lost.sum() < 0.3 * valid_b.sum()
    x, _ = grid.pixel_centres()
    ridge_x = grid.projection.to_map(np.array([18.3]), np.array([RIDGE_LON]))[0][0]
    dx = x[np.nonzero(lost)[1]] - ridge_x
    assert dx.min() > 0 and dx.max() < 12000 * np.tan(np.radians(35))
    # On the ellipsoid nothing is occluded.
    ell = flat.with_params(occlusion=True).project()
    assert (ell.valid == valid_a).all()


def test_clip_to_footprint_clips(data_dir):
    """The demo's own Polygon blob clips (a cube without one: tests/test_footprint.py)."""
    demo = Projector.from_cube(demo_cube())
    assert demo.footprint_source == "read"
    clipped = demo.with_params(clip_to_footprint=True)
    full, clip = demo.project(), clipped.project()
    assert clip.valid.sum() <= full.valid.sum()
    assert (clip.valid & ~full.valid).sum() == 0
