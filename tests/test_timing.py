"""The stage clock: CPU charged to the innermost stage, per thread, and the job report
that ``isistools csm2map --report`` writes (the benchmark's stage table)."""

from __future__ import annotations

import json
import threading
import time

from csm2map_core.cli import main
from csm2map_core.demo import demo_cube
from csm2map_core.job.pipeline import _compression_threads
from csm2map_core.timing import STAGES, JobClock, stage


def _spin(seconds: float) -> None:
    end = time.thread_time() + seconds
    while time.thread_time() < end:
        pass


def test_a_thread_is_charged_to_its_innermost_stage():
    clock = JobClock()
    before = time.thread_time()
    with stage("warp"):
        _spin(0.02)
        with stage("camera"):
            _spin(0.03)
        _spin(0.01)
    spent = time.thread_time() - before
    (own,) = [t for t in clock.report() if t.name == threading.current_thread().name]
    assert own.cpu["camera"] >= 0.03 and own.cpu["warp"] >= 0.03
    assert own.cpu["camera"] < 0.03 + 0.01 and own.cpu["warp"] < 0.03 + 0.01 + 0.01
    # every CPU second of the thread is in one stage (outside any: "other")
    assert abs(sum(own.cpu.values()) - spent) < 0.005 + 0.05 * spent


def test_worker_threads_report_their_own_stages_and_span():
    clock = JobClock()

    def work() -> None:
        with stage("resample"):
            _spin(0.02)
        time.sleep(0.05)  # waiting, not working: idle
        with stage("decode"):
            _spin(0.01)

    thread = threading.Thread(target=work, name="block-worker")
    thread.start()
    thread.join()
    (worker,) = [t for t in clock.report() if t.name == "block-worker"]
    assert set(worker.cpu) >= {"resample", "decode"}
    assert worker.span_s >= 0.08 and worker.idle_s > 0.0
    assert worker.idle_s <= worker.span_s - sum(worker.cpu.values()) + 1e-9


def test_earlier_work_is_not_the_next_jobs():
    with stage("setup"):
        _spin(0.02)
    clock = JobClock()
    with stage("write"):
        _spin(0.005)
    (own,) = [t for t in clock.report() if t.name == threading.current_thread().name]
    assert "setup" not in own.cpu and own.cpu["write"] > 0


def test_the_job_report_of_the_cli(tmp_path):
    report = tmp_path / "report.json"
    assert main(["csm2map", str(demo_cube()), str(tmp_path / "demo.tif"), "-q",
                 f"--report={report}"]) == 0
    data = json.loads(report.read_text())
    assert set(data["cpu_s"]) <= set(STAGES)
    assert {"startup", "setup", "camera", "warp", "resample", "write"} <= set(data["cpu_s"])
    assert data["startup"]["cpu_s"] == data["cpu_s"]["startup"] > 0
    assert data["grid"]["samples"] > 0 and data["valid_pixels"] > 0
    threads = data["threads"]
    assert threads[0]["name"] == "MainThread" and "setup" in threads[0]["cpu_s"]
    workers = [t for t in threads if "resample" in t["cpu_s"]]
    assert workers and all(t["span_s"] > 0 for t in workers)
    summed = {}
    for t in threads:
        for k, v in t["cpu_s"].items():
            summed[k] = summed.get(k, 0.0) + v
    for key, value in summed.items():
        assert abs(data["cpu_s"][key] - value) < 1e-3 * len(threads), key


def test_gdal_compresses_on_the_writing_thread_up_to_four_workers():
    assert [_compression_threads(n) for n in (1, 2, 4, 7, 8, 16)] == [1, 1, 1, 1, 2, 4]
