"""Shared fixtures: where the real test data lives, and how a run may skip.

``$CSM2MAP_TEST_DATA`` points at the folder of real data (default ``../shared/data``
beside the repository); the usgscsm reference vectors are in ``golden/`` next to it
(``$CSM2MAP_GOLDEN`` overrides). A test that needs a file calls :func:`need`, which
skips when the file is absent.

``CSM2MAP_REQUIRE_DATA=1`` (CI sets it, ``.ci/run``) makes the run strict: a missing
data file fails its test, and so does every skip whose reason is not on
:data:`ALLOWED_SKIPS` (a missing browser, a missing dependency, a skip at collection).
Every run ends with one line that counts the skips by reason.
"""

from __future__ import annotations

import os
import re
from collections import Counter
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

#: Set by CI: missing data or an unlisted skip fails the run.
REQUIRE_DATA = os.environ.get("CSM2MAP_REQUIRE_DATA", "") == "1"

#: The only skips a strict run accepts (a pattern of the reason -> why it is fine): what
#: a plain ``pip install`` from PyPI cannot have, and the suite's no-JIT mode.
ALLOWED_SKIPS = {
    r"csmapi/usgscsm not importable": "usgscsm's Python bindings are on conda-forge only",
    r"ale is not importable": "ale is on conda-forge only",
    r"ale is installed here": "checks the message when ale is absent",
    r"without JIT|numba JIT|numba's JIT": "under NUMBA_DISABLE_JIT=1 (the kernels' logic in "
                                          "plain Python) the tests that need JIT skip",
}


def data_root() -> Path:
    """The real-data folder: ``$CSM2MAP_TEST_DATA`` or ``../shared/data``."""
    return Path(os.environ.get("CSM2MAP_TEST_DATA", REPO.parent / "shared" / "data"))


def golden_root() -> Path:
    """The usgscsm reference vectors: ``$CSM2MAP_GOLDEN`` or ``golden/`` beside the data."""
    env = os.environ.get("CSM2MAP_GOLDEN")
    return Path(env) if env else data_root().parent / "golden"


def need(path: Path) -> Path:
    """Return ``path``; when it does not exist, skip the calling test (which fails it in
    a strict run, ``CSM2MAP_REQUIRE_DATA=1``)."""
    if not path.exists():
        pytest.skip(f"test data {path} not found (set CSM2MAP_TEST_DATA)")
    return path


def allowed_skip(reason: str) -> bool:
    """True when a strict run accepts a skip with this reason."""
    return any(re.search(pattern, reason) for pattern in ALLOWED_SKIPS)


def _skip_reason(report: pytest.CollectReport | pytest.TestReport) -> str:
    longrepr = report.longrepr
    if isinstance(longrepr, tuple) and len(longrepr) == 3:
        return str(longrepr[2]).removeprefix("Skipped: ")
    return str(longrepr)


_SKIPS: Counter[str] = Counter()


def _police(report: pytest.CollectReport | pytest.TestReport) -> None:
    """Count a skip; in a strict run turn one not on the allow-list into a failure."""
    if not report.skipped or hasattr(report, "wasxfail"):
        return
    reason = _skip_reason(report)
    _SKIPS[reason] += 1
    if REQUIRE_DATA and not allowed_skip(reason):
        report.outcome = "failed"
        report.longrepr = (f"skipped, and CSM2MAP_REQUIRE_DATA=1 allows no such skip: {reason} "
                           "(tests/conftest.py ALLOWED_SKIPS lists the allowed ones)")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    _police(outcome.get_result())


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    outcome = yield
    _police(outcome.get_result())


def pytest_unconfigure(config) -> None:
    """The run's last line: the skips by reason (after pytest's own summary)."""
    reporter = config.pluginmanager.get_plugin("terminalreporter")
    if reporter is None:
        return
    mode = "strict" if REQUIRE_DATA else "not strict"
    if not _SKIPS:
        reporter.write_line(f"skips ({mode}): none")
        return
    parts = "; ".join(f"{n} x {reason}" for reason, n in _SKIPS.most_common())
    reporter.write_line(f"skips ({mode}): {sum(_SKIPS.values())}: {parts}")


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
    import distributed

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster:
        yield cluster
