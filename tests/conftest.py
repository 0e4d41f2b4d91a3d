"""Shared fixtures: where the real test data lives.

``$CSM2MAP_TEST_DATA`` points at the folder of real data (default ``../shared/data``
beside the repository); the usgscsm reference vectors are in ``golden/`` next to it
(``$CSM2MAP_GOLDEN`` overrides). Tests that need a file skip with the reason when it is
absent.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def data_root() -> Path:
    """The real-data folder: ``$CSM2MAP_TEST_DATA`` or ``../shared/data``."""
    return Path(os.environ.get("CSM2MAP_TEST_DATA", REPO.parent / "shared" / "data"))


def golden_root() -> Path:
    """The usgscsm reference vectors: ``$CSM2MAP_GOLDEN`` or ``golden/`` beside the data."""
    env = os.environ.get("CSM2MAP_GOLDEN")
    return Path(env) if env else data_root().parent / "golden"


def need(path: Path) -> Path:
    """Return ``path``, or skip the calling test when it does not exist."""
    if not path.exists():
        pytest.skip(f"test data {path} not found (set CSM2MAP_TEST_DATA)")
    return path


@pytest.fixture(scope="session")
def data_dir() -> Path:
    return need(data_root())


@pytest.fixture(scope="session")
def golden_dir() -> Path:
    return need(golden_root())


@pytest.fixture(scope="session")
def ctx_cube(tmp_path_factory, data_dir) -> Path:
    """A generated UnsignedByte cube of the full-size CTX ISD's size (11264 lines x 5000
    samples) for ``--isd ctx/ctxLineScan.json``: the benchmark's job with other pixels
    (benchmarks/bench_csm2map.py). Values 1..254 in a pattern that changes at every
    pixel, so that any shift of the geometry changes the product."""
    import json

    import numpy as np

    from csm2map_core.cube.writer import write_cube

    isd = need(data_dir / "ctx" / "ctxLineScan.json")
    meta = json.loads(isd.read_text())
    lines, samples = meta["image_lines"], meta["image_samples"]
    i = np.arange(lines, dtype=np.int32)[:, None]
    j = np.arange(samples, dtype=np.int32)[None, :]
    image = (1 + (7 * i + 3 * j + (i * j) // 97) % 254).astype(np.float32)
    path = tmp_path_factory.mktemp("ctx") / "ctx_generated.cub"
    return write_cube(path, image, pixel_type="UnsignedByte",
                      groups={"Instrument": {"SpacecraftName": "MARS_RECONNAISSANCE_ORBITER",
                                             "InstrumentId": "CTX", "TargetName": "Mars"}},
                      tile=(512, 512))


@pytest.fixture(scope="session")
def dask_cluster():
    """A dask.distributed LocalCluster of 2 process workers, 1 thread each, shared by
    the tests that need one (starting one costs seconds)."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster:
        yield cluster
