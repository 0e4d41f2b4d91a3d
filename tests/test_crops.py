"""Cubes made by ISIS crop, reduce, enlarge and chains of them (the AlphaCube group).

Parents: Galileo SSI 5165r (frame, 800 x 800) and the LRO NAC crop M143947267L (line
scanner, 400 x 400, itself an ISIS crop of a 5064 x 52224 image, so every child is a
chain), real spiceinit'd cubes. Their children are written here with our cube writer
and the AlphaCube ISIS's SubArea and AlphaCube::Rehash give them
(tests/geometry_cases.py). The ISD of a child must carry its offsets and scales (ale
#601 loses them; ISIS 8.0.2 failed on cropped cubes, #5615): the camera of a child,
mapped to the parent through the crop and scale arithmetic written out here, must see
what the parent's camera sees, to 1e-6 px; the child's product on the parent's grid
must be the parent's product over the child's area, pixel for pixel (real pixels, crop)
or through the resampling (ramp pixels, every chain); the child's own grid must be the
one the parent's camera gives the child's area.
"""

from __future__ import annotations

from pathlib import Path

import geometry_cases as gc
import numpy as np
import pytest
from conftest import need

from csm2map_core.cube import special as sp
from csm2map_core.cube.reader import open_cube
from csm2map_core.cube.writer import TableSpec, write_cube
from csm2map_core.job.params import Cam2MapParameters
from csm2map_core.job.pipeline import Projector

#: camera -> (cube under the data folder, kernels, map resolution m)
PARENTS = {
    "frame": ("galileo/5165r.cub", ("galileo/ssiAddendum005.ti",
                                    "galileo/pck00008_europa.tpc"), 230.0),
    "linescan": ("formats/M143947267L.cal.echo.crop.cub", (), 1.0),
}

#: chain -> steps; crop steps are (line, sample, nlines, nsamples), 1-based as ISIS's crop
CHAINS = {
    "crop": [("crop", (101, 151, 300, 250))],
    "reduce": [("reduce", 2)],
    "enlarge": [("crop", (201, 101, 120, 160)), ("enlarge", 2)],
    "crop-reduce-crop": [("crop", (51, 31, 300, 340)), ("reduce", 2),
                         ("crop", (21, 11, 100, 120))],
    "reduce-enlarge": [("reduce", 2), ("enlarge", 2)],
}


def _parent_map(steps) -> tuple[np.ndarray, np.ndarray]:
    """(scale, offset) per axis (line, sample) with parent CSM = scale * child + offset,
    from the chain's own arithmetic (not from any AlphaCube)."""
    scale, offset = np.ones(2), np.zeros(2)
    for kind, arg in steps:
        if kind == "crop":
            line, sample, _, _ = arg
            step_scale, step_offset = np.ones(2), np.array([line - 1.0, sample - 1.0])
        else:
            f = float(arg) if kind == "reduce" else 1.0 / float(arg)
            step_scale, step_offset = np.full(2, f), np.zeros(2)
        offset = offset + scale * step_offset  # parent = scale * (s' c + o') + offset
        scale = scale * step_scale
    return scale, offset


def _ramp_twin(real: Path, out: Path) -> Path:
    """The real cube's labels, NaifKeywords and SPICE tables with ramp pixels."""
    cube = open_cube(real)
    _, lines, samples = cube.shape
    groups = {g: cube.group(g) for g in ("Instrument", "BandBin", "Kernels", "AlphaCube")
              if cube.group(g) is not None}
    tables = [TableSpec(n, cube.table(n).fields, cube.table(n).keywords)
              for n in cube.table_names()]
    objects = {"NaifKeywords": cube.naif_keywords()} if cube.naif_keywords() else {}
    return write_cube(out, gc.ramp_image(lines, samples), groups=groups, tables=tables,
                      objects=objects)


def _make_chain(parent: Path, steps, folder: Path, tag: str) -> Path:
    current = parent
    for k, (kind, arg) in enumerate(steps):
        out = folder / f"{tag}_{k}_{kind}.cub"
        if kind == "crop":
            line, sample, nlines, nsamples = arg
            current = gc.crop_cube(current, out, line=line, sample=sample, nlines=nlines,
                                   nsamples=nsamples)
        elif kind == "reduce":
            current = gc.reduce_cube(current, out, arg)
        else:
            current = gc.enlarge_cube(current, out, arg)
    return current


@pytest.fixture(scope="module")
def family(data_dir, tmp_path_factory):
    """camera -> {"real": parent, "ramp": its ramp twin, chain: child of the twin,
    "real crop": the crop of the real parent}, and the kernels."""
    folder = tmp_path_factory.mktemp("crops")
    out = {}
    for camera, (path, kernels, _res) in PARENTS.items():
        real = need(data_dir / path)
        twin = _ramp_twin(real, folder / f"{camera}_ramp.cub")
        cubes = {"real": real, "ramp": twin,
                 "real crop": _make_chain(real, CHAINS["crop"], folder, f"{camera}_real")}
        for chain, steps in CHAINS.items():
            cubes[chain] = _make_chain(twin, steps, folder, f"{camera}_{chain}")
        out[camera] = (cubes, tuple(need(data_dir / k) for k in kernels))
    return out


def _params(camera, cube, kernels, **kw) -> Cam2MapParameters:
    return Cam2MapParameters(input=cube, kernels=kernels, projection="Equirectangular",
                             pixres="mpp", resolution=PARENTS[camera][2], **kw)


def _coordinates(projector: Projector, grid) -> tuple[np.ndarray, np.ndarray]:
    x, y = grid.pixel_centres()
    xx, yy = np.meshgrid(x, y)
    line, sample = projector.map_to_image(xx, yy)
    return line.reshape(grid.shape), sample.reshape(grid.shape)


def _inside(line, sample, size, margin=0.0) -> np.ndarray:
    lines, samples = size
    with np.errstate(invalid="ignore"):
        return ((line >= margin) & (line <= lines - margin) & (sample >= margin)
                & (sample <= samples - margin))


@pytest.mark.parametrize("camera", list(PARENTS))
@pytest.mark.parametrize("chain", list(CHAINS))
def test_child_is_the_parent_over_its_area(family, camera, chain):
    cubes, kernels = family[camera]
    parent = Projector.from_params(_params(camera, cubes["ramp"], kernels,
                                           interp="bilinear"))
    grid = parent.grid
    child = Projector.from_params(_params(camera, cubes[chain], kernels, interp="bilinear"),
                                  grid=grid)
    scale, offset = _parent_map(CHAINS[chain])
    # the child's camera sees what the parent's sees (the ISD keeps the AlphaCube)
    pl, ps = _coordinates(parent, grid)
    cl, cs = _coordinates(child, grid)
    both = np.isfinite(pl) & np.isfinite(cl)
    assert both.mean() > 0.3
    # a line scanner's child starts its lines at another ephemeris time: 1e-3 px is
    # a few units in the last place of the time (3e8 s, 3e-4 s per line)
    exact = 1e-6 if camera == "frame" else 1e-3
    assert np.abs(scale[0] * cl + offset[0] - pl)[both].max() < exact
    assert np.abs(scale[1] * cs + offset[1] - ps)[both].max() < exact
    # the valid mask: output pixels the child's camera sees inside the child
    lines, samples = child.sensor.image_size
    with np.errstate(invalid="ignore"):
        edge = np.fmin(np.fmin(cl, lines - cl), np.fmin(cs, samples - cs))
    values = [child.project(band=b) for b in (1, 2)]
    valid = values[0].special != sp.NULL
    assert np.array_equal(valid[~(np.abs(edge) < 1e-6)], (edge >= 0)[~(np.abs(edge) < 1e-6)])
    assert valid.sum() > 1000
    # the pixels: the child's DNs are the parent's coordinates (ramp), so its product
    # is the parent's product resampled: to 0.01 child pixel where the child's
    # bilinear window lies inside it (and, for enlarged children, away from the pixel
    # of each edge that the enlargement took from the edge pixel)
    margin = 0.52 + (1.0 if any(k == "enlarge" for k, _ in CHAINS[chain]) else 0.0)
    use = valid & (edge >= margin)
    # 0.01 px of the larger of the child's pixel and the output's (the parent's size),
    # in the parent's pixels
    tolerance = 0.01 * max(scale.max(), 1.0 / scale.min())
    assert np.abs(values[0].values - gc.OFFSET - pl)[use].max() <= tolerance
    assert np.abs(values[1].values - gc.OFFSET - ps)[use].max() <= tolerance
    parent_values = parent.project(band=1)
    assert np.abs(values[0].values - parent_values.values)[use].max() <= tolerance + 1e-4


@pytest.mark.parametrize("camera", list(PARENTS))
def test_crop_of_real_pixels_is_the_parents_product(family, camera):
    """Real DNs, cubic convolution, exact projection: where the child's 4 x 4 window
    lies inside it, its product is the parent's to float32 rounding."""
    cubes, kernels = family[camera]
    parent = Projector.from_params(_params(camera, cubes["real"], kernels, dense=True))
    child = Projector.from_params(_params(camera, cubes["real crop"], kernels, dense=True),
                                  grid=parent.grid)
    a, b = parent.project(), child.project()
    cl, cs = _coordinates(child, parent.grid)
    inner = _inside(cl, cs, child.sensor.image_size, 2.0)
    both = inner & (a.special == 0) & (b.special == 0)
    assert both.sum() > 1000
    assert np.abs(a.values - b.values)[both].max() <= 1e-3
    assert np.array_equal(b.valid[inner], a.valid[inner])


@pytest.mark.parametrize("camera", list(PARENTS))
@pytest.mark.parametrize("chain", ["crop", "crop-reduce-crop", "enlarge"])
def test_childs_own_grid_is_the_parents_camera_over_its_area(family, camera, chain):
    """MINIMIZE on the child: the ground range the parent's camera gives the child's
    outline (Camera::GroundRange on the AlphaCube'd camera)."""
    cubes, kernels = family[camera]
    child = Projector.from_params(_params(camera, cubes[chain], kernels))
    parent = Projector.from_params(_params(camera, cubes["ramp"], kernels))
    scale, offset = _parent_map(CHAINS[chain])
    lines, samples = child.sensor.image_size
    s = np.arange(samples + 1, dtype=float)
    ln = np.arange(lines + 1, dtype=float)
    line = np.concatenate([np.zeros_like(s), np.full_like(s, lines), ln, ln])
    sample = np.concatenate([s, s, np.zeros_like(ln), np.full_like(ln, samples)])
    from csm2map_core.shape.ground import image_points_to_ground
    from csm2map_core.shape.models import xyz_to_latlon

    ground = image_points_to_ground(parent.sensor, parent.shape, scale[0] * line + offset[0],
                                    scale[1] * sample + offset[1])
    lat, lon, _ = xyz_to_latlon(ground)
    m = child.grid.mapping
    for key, want in (("MinimumLatitude", lat.min()), ("MaximumLatitude", lat.max()),
                      ("MinimumLongitude", lon.min()), ("MaximumLongitude", lon.max())):
        # 1e-8 degree: 0.3 mm on the Moon (a line scanner's child times, see above)
        assert float(m[key]) == pytest.approx(float(want), abs=1e-8), key


@pytest.mark.parametrize("camera", list(PARENTS))
@pytest.mark.parametrize("chain", ["reduce", "reduce-enlarge"])
def test_camera_resolution_of_a_scaled_cube_is_the_instruments(family, camera, chain):
    """PIXRES=CAMERA: ISIS's PixelResolution is the detector's resolution times the
    instrument's summing (Camera::LineResolution, SampleResolution), which the
    AlphaCube does not change: a reduced or enlarged cube gets its parent's resolution,
    over its own ground range."""
    cubes, kernels = family[camera]
    parent = Projector.from_params(Cam2MapParameters(input=cubes["ramp"], kernels=kernels,
                                                     projection="Equirectangular"))
    child = Projector.from_params(Cam2MapParameters(input=cubes[chain], kernels=kernels,
                                                    projection="Equirectangular"))
    ratio = child.grid.resolution / parent.grid.resolution
    # the child walks every other parent edge (or every half one): its finest point
    # need not be the parent's, within 1e-3 here
    assert ratio == pytest.approx(1.0, abs=1e-3)


def test_isis_output_of_a_crop_keeps_its_alphacube(family, tmp_path):
    """cam2map's output carries the input's groups (Process::SetOutputCube) and writes
    its own AlphaCube only when the input has none: a crop's product names the crop's
    place in the raw image."""
    from csm2map_core.cli import main

    cubes, kernels = family["frame"]
    out = tmp_path / "crop.map.cub"
    assert main(["csm2map", str(cubes["crop-reduce-crop"]), str(out), "--projection",
                 "Equirectangular", "-r", "460", "-q",
                 *(f"--kernel={k}" for k in kernels)]) == 0
    assert open_cube(out).alpha_cube() == open_cube(cubes["crop-reduce-crop"]).alpha_cube()
    whole = tmp_path / "whole.map.cub"
    assert main(["csm2map", str(cubes["ramp"]), str(whole), "--projection",
                 "Equirectangular", "-r", "460", "-q",
                 *(f"--kernel={k}" for k in kernels)]) == 0
    assert open_cube(whole).alpha_cube() == {
        "AlphaSamples": 800, "AlphaLines": 800, "AlphaStartingSample": 0.5,
        "AlphaStartingLine": 0.5, "AlphaEndingSample": 800.5, "AlphaEndingLine": 800.5,
        "BetaSamples": 800, "BetaLines": 800}
