"""The test command cannot hide a failure: the mechanisms of tests/run.sh and conftest.py.

- strict mode (``CSM2MAP_REQUIRE_DATA=1``, set by ``.ci/run``): a data file renamed away
  fails the test that needs it, a skip that is not on the allow-list fails, an allowed
  one passes, and the run's last lines count the skips by reason;
- ``tests/run.sh`` fails when ruff finds an error or when mypy's check of the engine does;
- no file of the repository cites a document outside it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO, allowed_skip, data_root, need

PYTHON = sys.executable


def _pytest(args: list[str], cwd: Path, **env: str) -> subprocess.CompletedProcess:
    environment = {**os.environ, **env}
    return subprocess.run([PYTHON, "-m", "pytest", "-q", "-p", "no:cacheprovider", *args],
                          cwd=cwd, env=environment, capture_output=True, text=True,
                          timeout=600)


@pytest.fixture
def data_without_one_file(tmp_path) -> Path:
    """The data folder as links, with galileo/5165r.map.cub renamed away."""
    need(data_root() / "galileo" / "5165r.map.cub")
    data = tmp_path / "data"
    for entry in data_root().iterdir():
        if entry.name != "galileo":
            (data / entry.name).parent.mkdir(parents=True, exist_ok=True)
            (data / entry.name).symlink_to(entry)
    (data / "galileo").mkdir(parents=True)
    for f in (data_root() / "galileo").iterdir():
        name = f.name if f.name != "5165r.map.cub" else "5165r.map.cub.renamed"
        (data / "galileo" / name).symlink_to(f)
    return data


def test_a_data_file_renamed_away_fails_a_strict_run(data_without_one_file):
    test = "tests/test_compare.py::test_galileo_product_against_itself"
    strict = _pytest([test], REPO, CSM2MAP_TEST_DATA=str(data_without_one_file),
                     CSM2MAP_REQUIRE_DATA="1")
    assert strict.returncode == 1, strict.stdout[-2000:]
    assert "5165r.map.cub not found" in strict.stdout
    assert "CSM2MAP_REQUIRE_DATA=1 allows no such skip" in strict.stdout
    plain = _pytest([test], REPO, CSM2MAP_TEST_DATA=str(data_without_one_file),
                    CSM2MAP_REQUIRE_DATA="")
    assert plain.returncode == 0 and "1 skipped" in plain.stdout
    assert plain.stdout.strip().splitlines()[-1].startswith("skips (not strict): 1: 1 x test data")


SKIPS = '''
import pytest

def test_unlisted():
    pytest.skip("no browser here")

def test_allowed():
    pytest.skip("csmapi/usgscsm not importable")

@pytest.mark.xfail(reason="passes, so a strict xfail fails")
def test_xpass():
    pass
'''


def test_only_allowed_skips_pass_a_strict_run(tmp_path):
    shutil.copy(REPO / "tests" / "conftest.py", tmp_path / "conftest.py")
    shutil.copy(REPO / "pyproject.toml", tmp_path / "pyproject.toml")
    (tmp_path / "test_skips.py").write_text(SKIPS)
    run = _pytest(["-rA", "test_skips.py", "--rootdir", str(tmp_path)], tmp_path,
                  CSM2MAP_REQUIRE_DATA="1")
    out = run.stdout
    assert run.returncode == 1
    assert "FAILED test_skips.py::test_unlisted" in out
    assert "SKIPPED" in out and "csmapi/usgscsm not importable" in out
    assert "FAILED test_skips.py::test_xpass" in out  # xfail_strict = true
    assert out.strip().splitlines()[-1].startswith("skips (strict): 2: ")
    assert allowed_skip("csmapi/usgscsm not importable")
    assert not allowed_skip(f"{Path('/usr/bin/chromium')} not installed")


def _checkout(tmp_path: Path) -> Path:
    """A copy of what tests/run.sh checks, sharing this checkout's .venv."""
    copy = tmp_path / "repo"
    copy.mkdir()
    for name in ("csm2map_core", "viewer", "tests", "benchmarks"):
        shutil.copytree(REPO / name, copy / name,
                        ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    shutil.copy(REPO / "pyproject.toml", copy / "pyproject.toml")
    (copy / ".venv").symlink_to(REPO / ".venv")
    (copy / ".venv" / ".installed").touch(exist_ok=True)
    os.utime(copy / "pyproject.toml", (0, 0))  # older than .venv/.installed: no reinstall
    return copy


def _checks(copy: Path) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", "tests/run.sh", "--checks-only"], cwd=copy,
                          capture_output=True, text=True, timeout=900)


@pytest.mark.slow
def test_run_sh_fails_on_a_lint_error(tmp_path):
    if not (REPO / ".venv" / "bin" / "ruff").exists():
        pytest.fail("tests/run.sh's .venv is missing: run bash tests/run.sh")
    copy = _checkout(tmp_path)
    target = copy / "csm2map_core" / "errors.py"
    target.write_text(target.read_text() + "\nimport os\n")
    run = _checks(copy)
    assert run.returncode != 0 and "F401" in run.stdout + run.stderr


@pytest.mark.slow
def test_run_sh_fails_on_a_type_error(tmp_path):
    copy = _checkout(tmp_path)
    target = copy / "csm2map_core" / "errors.py"
    target.write_text(target.read_text() + "\n\ndef _wrong() -> int:\n    return 'one'\n")
    run = _checks(copy)
    assert run.returncode != 0
    assert "errors.py" in run.stdout and "Incompatible return value" in run.stdout


def test_no_file_cites_a_document_outside_the_repository():
    tracked = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True,
                             check=True).stdout.split()
    # spelled in parts, so that this file does not cite it either
    markers = ("REFERENCE " + "\u00a7", "shared/" + "REFERENCE")
    offenders = [name for name in tracked if (REPO / name).is_file()
                 and any(m in (REPO / name).read_text(errors="ignore") for m in markers)]
    assert offenders == []
