"""csm2map_core.project: the product as a lazy xarray DataArray, equal to the CLI's."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import rasterio
import xarray as xr

import csm2map_core
from csm2map_core.cli import build_parser, main
from csm2map_core.cli.csm2map_cmd import rewrite
from csm2map_core.cube.reader import open_cube
from csm2map_core.cube.special import HRS, NULL
from csm2map_core.demo import demo_cube
from csm2map_core.errors import OptionError
from csm2map_core.job import lazy_array
from csm2map_core.job.params import Cam2MapParameters


@pytest.fixture(scope="module")
def galileo(data_dir):
    g = data_dir / "galileo"
    return {"cube": g / "5165r.cub", "isis": g / "5165r.map.cub",
            "kernels": [g / "ssiAddendum005.ti", g / "pck00008_europa.tpc"]}


def _cli(*argv: str) -> None:
    assert main(["csm2map", *map(str, argv), "-q"]) == 0


def _read(path):
    with rasterio.open(path) as ds:
        return ds.read(), ds.transform, ds.crs


def _bits(a) -> np.ndarray:
    return np.asarray(a, np.float32).view(np.uint32)


@pytest.fixture
def projected_blocks(monkeypatch):
    """How many output blocks have been projected (in this process)."""
    calls = []
    original = lazy_array.project_block

    def counting(*args, **kwargs):
        calls.append(args[2])
        return original(*args, **kwargs)

    monkeypatch.setattr(lazy_array, "project_block", counting)
    return calls


def test_galileo_lazy_product_is_the_cli_product(galileo, tmp_path, projected_blocks):
    kernels = [f"--kernel={k}" for k in galileo["kernels"]]
    out = tmp_path / "5165r.tif"
    _cli(f"from={galileo['cube']}", f"to={out}", "map=sinusoidal.map", "pixres=camera",
         "defaultrange=minimize", "interp=cubicconvolution", *kernels)
    da = csm2map_core.project(galileo["cube"], map="sinusoidal.map", pixres="camera",
                              defaultrange="minimize", interp="cubicconvolution",
                              kernels=galileo["kernels"], isis_style=True)
    assert projected_blocks == []  # the grid is built; no pixel is projected yet
    assert da.dims == ("band", "y", "x") and da.shape == (1, 886, 1278)
    assert da.chunks == ((1,), (886,), (1278,))
    values = da.compute(scheduler="threads")
    assert projected_blocks == [(0, 0, 886, 1278)]
    ref, transform, crs = _read(out)
    np.testing.assert_array_equal(_bits(values), _bits(ref))
    assert da.rio.transform() == transform and da.rio.crs == crs
    assert np.isnan(da.rio.nodata)
    # The Mapping group of ISIS's own cam2map product, as attributes.
    isis = open_cube(galileo["isis"]).mapping()
    for key in ("PixelResolution", "UpperLeftCornerX", "UpperLeftCornerY", "CenterLongitude"):
        assert da.attrs[key] == pytest.approx(isis[key], rel=1e-10), key  # README: 4e-12
    assert da.attrs["ProjectionName"] == "Sinusoidal"
    res = isis["PixelResolution"]
    assert float(da.x[0]) == pytest.approx(isis["UpperLeftCornerX"] + res / 2, rel=1e-10)
    assert float(da.y[-1]) == pytest.approx(isis["UpperLeftCornerY"] - 885.5 * res, rel=1e-10)


def test_special_classes_are_the_isis_cube_products(galileo, tmp_path):
    """The Dataset's ``special`` equals the classes of csm2map's ISIS cube output; the
    saturated Hrs pixels are data (255) in ``values``."""
    out = tmp_path / "5165r.cub"
    kernels = [f"--kernel={k}" for k in galileo["kernels"]]
    _cli(galileo["cube"], out, "--map=sinusoidal.map", *kernels)
    ds = csm2map_core.project_dataset(galileo["cube"], map="sinusoidal.map",
                                      kernels=galileo["kernels"]).compute()
    values, classes = open_cube(out).read(1)
    np.testing.assert_array_equal(ds["special"].values[0], classes)
    assert (classes == HRS).sum() > 100 and (classes == NULL).sum() > 100
    assert np.all(ds["values"].values[0][classes == HRS] == 255.0)
    assert np.all(np.isnan(ds["values"].values[0][classes == NULL]))
    valid = classes == 0  # the cube holds the values rounded to its 8-bit DNs
    rounded = np.clip(ds["values"].values[0][valid], 1, 254)
    assert np.abs(values[valid] - rounded).max() <= 0.5
    assert ds["special"].attrs["flag_meanings"].split()[:2] == ["valid", "null"]


CTX_JOB = {"defaultrange": "map", "pixres": "mpp", "resolution": 24,
           "interp": "cubicconvolution"}


def test_ctx_lazy_product_is_the_cli_product(ctx_cube, data_dir, tmp_path):
    isd, map_file = data_dir / "ctx" / "ctxLineScan.json", data_dir / "maps" / "bench_ctx_equi.map"
    out = tmp_path / "ctx.tif"
    _cli(ctx_cube, out, f"--map={map_file}", "--defaultrange=map", "-r", "24",
         "-i", "cubicconvolution", f"--isd={isd}")
    da = csm2map_core.project(ctx_cube, map=map_file, isd=isd, **CTX_JOB)
    assert da.shape == (1, 2993, 1830) and da.chunks[1:] == ((2048, 945), (1830,))
    values = da.compute(scheduler="threads")
    ref, transform, _ = _read(out)
    np.testing.assert_array_equal(_bits(values), _bits(ref))
    assert da.rio.transform() == transform
    # Other chunks: other coarse-grid cells (0.01 px apart), the same valid pixels; the
    # pattern changes by up to 60 DN per pixel, so values move by a few DN at most.
    small = csm2map_core.project(ctx_cube, map=map_file, isd=isd, chunks=(512, 1024),
                                 **CTX_JOB)
    assert small.chunks[1:] == ((512,) * 5 + (433,), (1024, 806))
    other = small.values
    valid = np.isfinite(ref)
    np.testing.assert_array_equal(np.isfinite(other), valid)
    diff = np.abs(other[valid] - ref[valid])
    assert valid.sum() > 4_000_000 and np.median(diff) == 0
    assert np.percentile(diff, 99) < 2.0 and np.percentile(diff, 99.9) < 6.0


def test_to_raster_and_to_zarr(tmp_path):
    out = tmp_path / "demo.tif"
    _cli(demo_cube(), out)
    ref, transform, crs = _read(out)
    ds = csm2map_core.project_dataset(demo_cube())
    da = ds["values"]
    # rioxarray recomputes the geotransform from the coordinates unless told not to:
    # the last bits of the pixel size then differ (1e-15 relative).
    da.rio.to_raster(tmp_path / "rio.tif", tiled=True, compress="zstd")
    back, back_transform, back_crs = _read(tmp_path / "rio.tif")
    np.testing.assert_array_equal(_bits(back), _bits(ref))
    assert back_transform.almost_equals(transform, precision=1e-9) and back_crs == crs
    da.rio.to_raster(tmp_path / "exact.tif", tiled=True, recalc_transform=False)
    exact, exact_transform, _ = _read(tmp_path / "exact.tif")
    np.testing.assert_array_equal(_bits(exact), _bits(ref))
    assert exact_transform == transform
    with rasterio.open(tmp_path / "rio.tif") as f:
        assert f.profile["tiled"] and np.isnan(f.nodata)
    ds.to_zarr(tmp_path / "demo.zarr")
    z = xr.open_zarr(tmp_path / "demo.zarr", decode_coords="all")
    np.testing.assert_array_equal(_bits(z["values"].values), _bits(ref))
    np.testing.assert_array_equal(z["special"].values, ds["special"].values)
    assert z["values"].rio.crs == crs and z.attrs["PixelResolution"] == da.attrs["PixelResolution"]
    da.to_zarr(tmp_path / "values.zarr")
    one = xr.open_dataset(tmp_path / "values.zarr", engine="zarr", decode_coords="all")
    np.testing.assert_array_equal(_bits(one["values"].values), _bits(ref))


def test_the_graph_runs_on_process_workers(dask_cluster):
    """A spec of a few KB pickles; each worker process rebuilds the projector once and
    the values are those of the threaded scheduler."""
    import distributed

    da = csm2map_core.project(demo_cube(), resolution=20, chunks=256)
    graph = da.__dask_graph__()
    blocks = next(name for name in graph.layers if name.startswith("csm2map-blocks-"))
    spec = next(iter(graph.layers[blocks].values()))[1]
    assert isinstance(spec, lazy_array.ProjectorSpec) and len(pickle.dumps(spec)) < 32_000
    local = da.compute(scheduler="threads")
    with distributed.Client(dask_cluster) as client:
        remote = da.compute()
        built = client.run(lambda: spec.token in lazy_array._PROJECTORS)
    np.testing.assert_array_equal(_bits(remote), _bits(local))
    assert any(built.values())
    assert len(da.chunks[1]) * len(da.chunks[2]) > 4


# ------------------------------------------------------------ the parameters


def test_options_take_cam2map_and_gnu_names(tmp_path):
    p = Cam2MapParameters.from_options(
        "x.cub", MAP="sinusoidal.map", PixRes="MPP", resolution="100",
        interp="CubicConvolution", **{"clip-to-footprint": "yes", "shape_model": "ellipsoid"},
        kernels="a.ti", minlat="", trim=False)
    assert p.map_file.name == "sinusoidal.map" and p.pixres == "mpp" and p.resolution == 100.0
    assert p.interp == "bicubic" and p.clip_to_footprint is True and p.minlat is None
    assert p.kernels == (type(p.map_file)("a.ti"),) and p.shape_model == "ellipsoid"
    assert Cam2MapParameters.from_options("x.cub", resolution=5).pixres == "mpp"
    with pytest.raises(OptionError, match="unknown parameter 'pixelres'"):
        Cam2MapParameters.from_options("x.cub", pixelres=5)
    with pytest.raises(OptionError, match="resolution='fine'"):
        Cam2MapParameters.from_options("x.cub", resolution="fine")
    with pytest.raises(OptionError, match="yes or no"):
        Cam2MapParameters.from_options("x.cub", trim="maybe")


@pytest.mark.parametrize("argv", [
    ["from=a.cub", "to=b.tif", "map=m.map", "pixres=ppd", "resolution=512", "trim=yes",
     "defaultrange=camera", "minlat=10", "--kernel=k.ti", "--kernel=l.tpc"],
    ["a.cub", "b.tif", "-r", "9", "--clip-to-footprint", "--shape-model", "ellipsoid",
     "--isd", "x.json", "-i", "nearest", "--warp", "isis", "--warp-tile", "128"],
])
def test_api_parameters_equal_the_cli_parameters(argv):
    rest, isis_style = rewrite(argv)
    args = build_parser().parse_args(["csm2map", *rest])
    args.isis_style = isis_style
    cli = Cam2MapParameters.from_namespace(args)
    keywords = {k.split("=")[0].lstrip("-"): k.split("=", 1)[1] for k in argv
                if "=" in k and not k.startswith("--kernel")}
    if isis_style:
        api = Cam2MapParameters.from_options(
            **keywords, kernels=["k.ti", "l.tpc"], isis_style=True)
    else:
        api = Cam2MapParameters.from_options(
            "a.cub", output="b.tif", resolution=9, clip_to_footprint=True,
            shape_model="ellipsoid", isd="x.json", interp="nearest", warp="isis",
            warp_tile=128)
    assert api == cli
