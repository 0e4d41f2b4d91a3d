"""Where a job's CPU time goes: CPU seconds per stage of work, per thread.

Code marks what its thread is doing with :func:`stage` (``with stage("resample"): ...``).
Each thread keeps its own record: the CPU seconds (``time.thread_time``) spent in each
stage, exclusive of the stages entered inside it (the camera's share of the warp is the
camera's; CPU outside every stage is ``other``), the wall-clock span it worked in, and
on Linux the time it waited for a core (``/proc/thread-self/schedstat``), so that a busy
machine is not mistaken for idle threads. A mark costs two clock reads.

:class:`JobClock` is what a job reports: from its start, the records of the threads
that work for the job and, on Linux, the CPU of the process's threads that Python did
not start (GDAL's compression threads) as ``compress``.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

__all__ = ["stage", "JobClock", "ThreadReport", "STAGES", "process_age"]

#: The stages of a job's report, in the order data flows: start-up (interpreter and
#: imports, measured by the CLI), setup (cube, ISD, camera, grid), camera evaluation,
#: the shape model (a DEM's radii), the warp's own work (coarse grid, refinement),
#: decoding input pixels, resampling, writing (handing blocks to GDAL, and what GDAL
#: does on that thread), GDAL's compression threads, and CPU outside every stage.
STAGES = ("startup", "setup", "camera", "shape", "warp", "decode", "resample", "write",
          "compress", "other")


class _Record:
    """One thread's CPU seconds per stage, its working span and its wait for a core."""

    __slots__ = ("name", "native_id", "cpu", "stack", "mark", "first", "last", "wait")

    def __init__(self) -> None:
        self.name = threading.current_thread().name
        self.native_id = threading.get_native_id()
        self.cpu: dict[str, float] = {}
        self.stack: list[str] = []
        self.mark = 0.0  # thread_time() counts from the thread's start
        self.first = 0.0
        self.last = 0.0
        self.wait = _core_wait()

    def charge(self) -> None:
        """Charge this thread's CPU since the last mark to its innermost stage (called
        on the record's own thread only: ``thread_time`` is the caller's)."""
        now = time.thread_time()
        top = self.stack[-1] if self.stack else "other"
        self.cpu[top] = self.cpu.get(top, 0.0) + now - self.mark
        self.mark = now


_local = threading.local()
_records: list[_Record] = []
_records_lock = threading.Lock()


def _own_record() -> _Record:
    rec = getattr(_local, "record", None)
    if rec is None:
        rec = _local.record = _Record()
        with _records_lock:
            _records.append(rec)
    return rec


def _python_thread_ids() -> set[int]:
    """Native ids of the threads Python started. The calling thread's is asked afresh:
    after a fork (csm2map_core.cli.forkserver) Python keeps the parent's id for it."""
    current = threading.current_thread()
    ids = {t.native_id for t in threading.enumerate() if t.native_id and t is not current}
    ids.add(threading.get_native_id())
    return ids


def _forget_parent_threads() -> None:
    """In a forked child: the parent's records are of threads this process does not have."""
    _records.clear()
    _local.__dict__.pop("record", None)


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_parent_threads)


def _core_wait() -> float | None:
    """Seconds this thread has waited on a run queue so far (Linux), or None."""
    try:
        with open("/proc/thread-self/schedstat") as f:
            return int(f.read().split()[1]) * 1e-9
    except (OSError, IndexError, ValueError):
        return None


@contextmanager
def stage(name: str) -> Iterator[None]:
    """Charge this thread's CPU time inside the block to stage ``name``."""
    rec = _own_record()
    outer = not rec.stack
    rec.charge()
    if outer and not rec.first:
        rec.first = time.perf_counter()
    rec.stack.append(name)
    try:
        yield
    finally:
        rec.charge()
        rec.stack.pop()
        if outer:
            rec.last = time.perf_counter()
            rec.wait = _core_wait()


def process_age() -> float | None:
    """Wall seconds since this process started (Linux, to 10 ms), or None."""
    try:
        with open("/proc/self/stat") as f:
            started = int(f.read().rsplit(")", 1)[1].split()[19]) / os.sysconf("SC_CLK_TCK")
        with open("/proc/uptime") as f:
            return max(0.0, float(f.read().split()[0]) - started)
    except (OSError, IndexError, ValueError, AttributeError):
        return None


def _native_threads() -> dict[int, float]:
    """CPU seconds (user + system) of each thread of this process by id (Linux; else
    empty)."""
    out: dict[int, float] = {}
    try:
        ids = os.listdir("/proc/self/task")
        tick = os.sysconf("SC_CLK_TCK")
    except (OSError, AttributeError, ValueError):
        return out
    for tid in ids:
        try:
            with open(f"/proc/self/task/{tid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            out[int(tid)] = (int(fields[11]) + int(fields[12])) / tick
        except (OSError, IndexError, ValueError):
            continue
    return out


@dataclass
class ThreadReport:
    """One thread's part of a job: CPU seconds per stage, span, and wait for a core."""

    name: str
    cpu: dict[str, float]
    span_s: float
    waiting_s: float | None = None

    @property
    def idle_s(self) -> float:
        """Seconds of its span this thread neither ran nor waited for a core."""
        return max(0.0, self.span_s - sum(self.cpu.values()) - (self.waiting_s or 0.0))

    def as_dict(self) -> dict[str, object]:
        """JSON-ready, rounded to 0.1 ms."""
        return {"name": self.name, "cpu_s": {k: round(v, 4) for k, v in self.cpu.items()},
                "span_s": round(self.span_s, 4), "idle_s": round(self.idle_s, 4),
                "waiting_for_a_core_s": None if self.waiting_s is None
                else round(self.waiting_s, 4)}


class JobClock:
    """The CPU of one job from the clock's creation, per stage and per thread.

    The creating thread counts from then on (its span is the whole job), and so does
    every thread that enters a stage; threads Python did not start count as
    ``compress`` (GDAL's: no other library here starts threads). Jobs running at the
    same time in one process would share the records of their threads.
    """

    def __init__(self) -> None:
        own = _own_record()
        own.charge()
        self.start = time.perf_counter()
        alive = _python_thread_ids()
        with _records_lock:
            # the records of finished threads cannot change any more: a batch worker
            # would otherwise keep one per thread of every job it ran
            _records[:] = [r for r in _records if r.native_id in alive]
            self._before = {id(r): (dict(r.cpu), r.wait) for r in _records}
        self._native_before = _native_threads()

    def report(self) -> list[ThreadReport]:
        """Each thread's CPU per stage since the clock started; native threads last."""
        end = time.perf_counter()
        own = _own_record()
        own.charge()
        own.wait = _core_wait()
        with _records_lock:
            records = list(_records)
        reports = []
        for rec in records:
            cpu0, wait0 = self._before.get(id(rec), ({}, 0.0))
            cpu = {k: v - cpu0.get(k, 0.0) for k, v in rec.cpu.items() if v > cpu0.get(k, 0.0)}
            if not cpu:
                continue
            if rec is own:
                span = end - self.start
            else:
                span = max(0.0, min(rec.last, end) - max(rec.first, self.start))
            waiting = None if rec.wait is None else rec.wait - (wait0 or 0.0)
            reports.append(ThreadReport(rec.name, cpu, span, waiting))
        python_threads = {r.native_id for r in records} | _python_thread_ids()
        for tid, seconds in sorted(_native_threads().items()):
            extra = seconds - self._native_before.get(tid, 0.0)
            if tid not in python_threads and extra > 0.0:
                reports.append(ThreadReport(f"native {tid}", {"compress": extra},
                                            end - self.start))
        return reports
