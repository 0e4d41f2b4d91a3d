"""``isistools forkserver``: commands run as forks of a warm process, as they would alone.

Every command here is a real ``python -m csm2map_core`` process with its own private
socket folder (``XDG_RUNTIME_DIR`` in tmp_path), so that the tests neither see nor leave
a server of the developer's.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import rasterio

from csm2map_core.cli import forkserver
from csm2map_core.cube.reader import open_cube
from csm2map_core.demo import demo_cube


def _isistools(env: dict[str, str], *args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "csm2map_core", *args], env=env,
                          capture_output=True, text=True, timeout=300, **kw)


def _status(env: dict[str, str]) -> dict | None:
    """The status answer, asked as a process started with ``env`` would ask it."""
    saved, starting = dict(os.environ), dict(forkserver._STARTING_ENV)
    try:
        for mapping in (os.environ, forkserver._STARTING_ENV):
            mapping.clear()
            mapping.update(env)
        return forkserver.request("status")
    finally:
        for mapping, before in ((os.environ, saved), (forkserver._STARTING_ENV, starting)):
            mapping.clear()
            mapping.update(before)


@pytest.fixture()
def private_env() -> Iterator[dict[str, str]]:
    # Short: a socket's path has at most 107 bytes (pytest's tmp_path can be longer).
    run = Path(tempfile.mkdtemp(prefix="fs-", dir="/tmp"))
    env = dict(os.environ, XDG_RUNTIME_DIR=str(run))
    env.pop(forkserver.ENV_SWITCH, None)
    yield env
    shutil.rmtree(run, ignore_errors=True)


@pytest.fixture()
def server(private_env):
    started = _isistools(private_env, "forkserver", "start", "--idle", "300")
    assert started.returncode == 0, started.stderr
    assert "listening at" in started.stderr
    yield private_env
    assert _isistools(private_env, "forkserver", "stop").returncode == 0


def test_a_command_runs_in_the_server_and_makes_what_its_own_process_makes(server, tmp_path):
    own = dict(server, **{forkserver.ENV_SWITCH: "0"})
    alone = _isistools(own, "demo", "--output-dir", str(tmp_path / "alone"), "-q")
    assert alone.returncode == 0, alone.stderr
    assert _status(server)["served"] == 0  # switched off: not sent
    forked = _isistools(server, "demo", "--output-dir", str(tmp_path / "forked"), "-q")
    assert forked.returncode == 0, forked.stderr
    assert _status(server)["served"] == 1
    # The caller's stdout and stderr are the child's: the same lines, in this pipe.
    assert forked.stdout.replace("forked", "alone") == alone.stdout
    assert [ln.split(";")[0].replace("forked", "alone") for ln in forked.stderr.splitlines()] \
        == [ln.split(";")[0] for ln in alone.stderr.splitlines()]
    a, b = (open_cube(tmp_path / side / "demo.cub") for side in ("alone", "forked"))
    assert np.array_equal(a.read_raw(), b.read_raw(), equal_nan=True)
    with rasterio.open(tmp_path / "alone" / "demo.tif") as a, \
            rasterio.open(tmp_path / "forked" / "demo.tif") as b:
        assert a.transform == b.transform and a.crs == b.crs
        assert np.array_equal(a.read(), b.read(), equal_nan=True)


def test_the_child_has_the_callers_folder_environment_and_status(server, tmp_path):
    here = tmp_path / "work"
    here.mkdir()
    env = dict(server, CSM2MAP_TEST_MARK="1")
    # A relative output path is the caller's folder's, not the server's ("/").
    done = _isistools(env, "csm2map", str(demo_cube()), "out.tif", "-q", "--report", "r.json",
                      cwd=here)
    assert done.returncode == 0, done.stderr
    assert (here / "out.tif").exists()
    # The job's clock knows the child's own main thread (Python keeps the server's id
    # for it after the fork): its setup is its own, not counted as a native thread.
    threads = {t["name"]: t["cpu_s"] for t in json.loads((here / "r.json").read_text())["threads"]}
    assert threads["MainThread"].get("setup", 0) > 0
    assert not any(name.startswith("native") and "setup" in cpu for name, cpu in threads.items())
    # A wrong input: the one-line error and exit status 1, as in its own process.
    own = dict(server, **{forkserver.ENV_SWITCH: "0"})
    bad = [_isistools(e, "cube-info", str(tmp_path / "missing.cub")) for e in (server, own)]
    assert [b.returncode for b in bad] == [1, 1]
    assert bad[0].stderr == bad[1].stderr and len(bad[0].stderr.splitlines()) == 1
    # A wrong option: argparse's status 2.
    assert _isistools(server, "csm2map", "--no-such-option").returncode == 2
    assert _status(server)["served"] == 3


def test_ctrl_c_reaches_the_child_and_leaves_no_partial_product(server, tmp_path):
    out = tmp_path / "big.tif"
    caller = subprocess.Popen(
        [sys.executable, "-m", "csm2map_core", "csm2map", f"from={demo_cube()}", f"to={out}",
         "pixres=mpp", "resolution=3", "-q"],
        env=server, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while (_status(server) or {}).get("running", 0) == 0:
        assert caller.poll() is None and time.monotonic() < deadline
        time.sleep(0.01)
    caller.send_signal(signal.SIGINT)
    _stdout, stderr = caller.communicate(timeout=120)
    assert caller.returncode == 130, stderr
    assert "interrupted" in stderr
    assert not out.exists() and not list(tmp_path.glob("*.tif*"))
    assert _status(server)["running"] == 0


def test_a_socket_folder_others_can_open_is_not_used(private_env, tmp_path):
    folder = Path(private_env["XDG_RUNTIME_DIR"]) / f"csm2map-{os.getuid()}"
    folder.mkdir(mode=0o755)
    folder.chmod(0o755)
    started = _isistools(private_env, "forkserver", "start")
    assert started.returncode == 1
    assert started.stderr.count("\n") == 1 and "XDG_RUNTIME_DIR" in started.stderr
    assert not list(folder.iterdir())
    # Commands still run, in their own process.
    assert _isistools(private_env, "cube-info", str(demo_cube())).returncode == 0


def test_status_and_stop(private_env):
    assert _isistools(private_env, "forkserver", "status").returncode == 1
    assert _isistools(private_env, "forkserver", "start", "-q").returncode == 0
    answer = _status(private_env)
    assert answer is not None and answer["kernels"] >= 0
    sock = Path(answer["path"])
    assert sock.exists() and oct(sock.stat().st_mode & 0o777) == "0o600"
    again = _isistools(private_env, "forkserver", "start")
    assert again.returncode == 0 and "already running" in again.stderr
    assert _isistools(private_env, "forkserver", "stop").returncode == 0
    assert _status(private_env) is None and not sock.exists()


def test_the_socket_is_for_one_installation_and_import_time_environment(monkeypatch,
                                                                      private_env):
    monkeypatch.setenv("XDG_RUNTIME_DIR", private_env["XDG_RUNTIME_DIR"])
    plain = forkserver.socket_path()
    # The environment the process started with counts (libraries set variables of
    # their own when imported).
    monkeypatch.setitem(forkserver._STARTING_ENV, "CSM2MAP_TEST_MARK", "1")  # run time
    assert forkserver.socket_path() == plain
    monkeypatch.setitem(forkserver._STARTING_ENV, "NUMBA_OPT", "1")  # import time: another
    assert forkserver.socket_path() != plain
    monkeypatch.setenv("XDG_RUNTIME_DIR", "/tmp/" + "x" * 120)  # too long for a socket
    assert forkserver.socket_path() is None


def test_an_edited_source_is_a_new_stamp(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "a.py").write_text("")
    (tmp_path / "sub" / "b.py").write_text("")
    os.utime(tmp_path / "a.py", ns=(1, 1_000))
    os.utime(tmp_path / "sub" / "b.py", ns=(1, 2_000))
    assert forkserver._package_stamp(tmp_path) == "2000"
    os.utime(tmp_path / "a.py", ns=(1, 3_000))
    assert forkserver._package_stamp(tmp_path) == "3000"


def test_view_batches_and_its_own_command_are_never_sent():
    assert forkserver.forward(["csm2map-view", "x.cub"]) is None
    assert forkserver.forward(["csm2map", "-batchlist=list.lis", "from=$1"]) is None
    assert forkserver.forward(["forkserver", "status"]) is None
    assert forkserver.forward(["--version"]) is None


def test_idle_time_counts_from_the_end_of_the_last_command(private_env, tmp_path):
    assert _isistools(private_env, "forkserver", "start", "-q", "--idle", "1").returncode == 0
    # A command longer than the idle time: the server is still there when it ends...
    long_job = _isistools(private_env, "csm2map", f"from={demo_cube()}",
                          f"to={tmp_path / 'out.tif'}", "pixres=mpp", "resolution=3", "-q")
    assert long_job.returncode == 0, long_job.stderr
    answer = _status(private_env)
    assert answer is not None and answer["served"] == 1
    # ...and ends, its socket removed, once idle for --idle seconds.
    deadline = time.monotonic() + 30
    while _status(private_env) is not None:
        assert time.monotonic() < deadline
        time.sleep(0.1)
    assert not Path(answer["path"]).exists()
