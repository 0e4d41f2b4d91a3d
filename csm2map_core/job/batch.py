"""Batches of csm2map jobs on dask.distributed: one task per cube.

:func:`run_batch` submits one task per :class:`BatchItem` to a dask.distributed client
(a :class:`~distributed.LocalCluster` of process workers from :func:`batch_client`, or
any cluster by its scheduler address) and collects a :class:`BatchReport`. A task runs
the whole ``isistools csm2map`` job in the worker process, which keeps its imports and
numba's compiled kernels for the next cube. A task never raises for a bad cube: it
returns the one-line error, so the batch goes on (or, with ``abort_on_error``, stops as
ISIS's ``-onerror=abort`` does). A worker process that dies takes only its running task
with it: the scheduler runs that cube again elsewhere; the writers' temporary names
and the completion markers (:mod:`.completion`) make sure that a product is either
complete or made again.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .._version import __version__
from ..errors import Csm2MapError, OptionError, OutputError
from . import completion
from .params import Cam2MapParameters

if TYPE_CHECKING:
    from distributed import Client

__all__ = ["BatchItem", "ItemResult", "BatchReport", "run_batch", "batch_client",
           "project_item"]

log = logging.getLogger(__name__)

ProgressCallback = Callable[[str, float, float], None]

#: Statuses of a cube: projected, skipped (complete from an earlier run), failed, or
#: not run (the batch was aborted or interrupted first).
DONE, SKIPPED, FAILED, NOT_RUN = "done", "skipped", "failed", "not run"


@dataclass(frozen=True)
class BatchItem:
    """One cube of a batch: its job, or why there is none (``error``, e.g. a batchlist
    line whose parameters are wrong), and the batchlist line it came from (for ISIS's
    errlist)."""

    params: Cam2MapParameters | None
    line: str | None = None
    error: str | None = None
    label: str = ""

    @property
    def name(self) -> str:
        """The cube, as the report names it."""
        return str(self.params.input) if self.params else self.label


@dataclass
class ItemResult:
    """What became of one cube."""

    input: str
    output: str | None
    status: str
    seconds: float = 0.0
    error: str | None = None
    worker: str | None = None
    line: str | None = None


@dataclass
class BatchReport:
    """The batch: per-cube results in input order, wall time, and the cluster used."""

    results: list[ItemResult]
    seconds: float
    scheduler: str | None = None
    dashboard: str | None = None
    workers: dict[str, dict[str, float]] = field(default_factory=dict)
    interrupted: bool = False

    def count(self, status: str) -> int:
        """How many cubes ended with ``status``."""
        return sum(r.status == status for r in self.results)

    @property
    def ok(self) -> bool:
        """True when every cube was projected or was complete already."""
        return all(r.status in (DONE, SKIPPED) for r in self.results)

    def as_dict(self) -> dict[str, Any]:
        """The JSON report."""
        processed = self.count(DONE)
        return {
            "csm2map": __version__,
            "seconds": round(self.seconds, 3),
            "cubes": len(self.results),
            "counts": {s: self.count(s) for s in (DONE, SKIPPED, FAILED, NOT_RUN)},
            "cubes_per_minute": round(60 * processed / self.seconds, 2) if self.seconds else 0,
            "scheduler": self.scheduler,
            "dashboard": self.dashboard,
            "workers": self.workers,
            "interrupted": self.interrupted,
            "items": [asdict(r) for r in self.results],
        }

    def summary(self) -> str:
        """One line: counts, time, throughput."""
        d = self.as_dict()
        counts = ", ".join(f"{n} {s}" for s, n in d["counts"].items() if n)
        return (f"{d['cubes']} cube(s): {counts or 'nothing to do'} in {self.seconds:.1f} s "
                f"({d['cubes_per_minute']:.1f} cubes/min)")

    def write_json(self, path: str | os.PathLike[str]) -> Path:
        """Write the JSON report (under a temporary name, then renamed)."""
        return _write_atomically(Path(path), json.dumps(self.as_dict(), indent=2) + "\n")

    def write_errlist(self, path: str | os.PathLike[str]) -> Path | None:
        """ISIS's errlist: the line of every cube that was not projected (failed or not
        run), in batch order, so that ``-batchlist=ERRLIST`` runs exactly those again.
        Items without a batchlist line give their input. Nothing is written (and an
        older file is removed) when every cube is fine, as ISIS does."""
        lines = [r.line if r.line is not None else r.input
                 for r in self.results if r.status in (FAILED, NOT_RUN)]
        path = Path(path)
        if not lines:
            path.unlink(missing_ok=True)
            return None
        return _write_atomically(path, "\n".join(lines) + "\n")


def _write_atomically(path: Path, text: str) -> Path:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"{path}: cannot write ({exc.strerror or exc})") from None
    return path


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    if isinstance(exc, Csm2MapError):
        return text
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


# ----------------------------------------------------------------- in the worker


def project_item(params: Cam2MapParameters, overwrite: bool = False) -> dict[str, Any]:
    """One cube of a batch, in a worker: skip it when complete, else project it.

    Returns ``status`` (done | skipped | failed), ``seconds``, ``error`` (one line) and
    ``worker``; never raises for a bad cube.
    """
    from .pipeline import run_csm2map

    t = time.perf_counter()
    outcome: dict[str, Any] = {"worker": _worker_name()}
    try:
        if not overwrite and completion.is_complete(params):
            outcome["status"] = SKIPPED
        else:
            completion.remove_leftovers(params)
            run_csm2map(params)
            completion.mark_complete(params)
            outcome["status"] = DONE
    except Exception as exc:
        if not isinstance(exc, Csm2MapError):
            log.exception("%s: unexpected error", params.input)
        outcome.update(status=FAILED, error=_one_line(exc))
    outcome["seconds"] = round(time.perf_counter() - t, 3)
    return outcome


def _worker_name() -> str | None:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return None


def _peak_rss_mb() -> float:
    import resource

    return round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)


# ----------------------------------------------------------------- the client side


def _check_outputs(items: Sequence[BatchItem]) -> None:
    seen: dict[Path, str] = {}
    for item in items:
        if item.params is None or item.params.output is None:
            continue
        out = item.params.output
        if out in seen:
            raise OptionError(f"{out}: both {seen[out]} and {item.params.input} would be "
                              "written there; give each cube its own output name")
        seen[out] = str(item.params.input)


def _result(item: BatchItem, status: str, **values: Any) -> ItemResult:
    p = item.params
    return ItemResult(input=item.name, output=str(p.output) if p and p.output else None,
                      status=status, line=item.line, **values)


def run_batch(items: Sequence[BatchItem], client: Client, *, overwrite: bool = False,
              abort_on_error: bool = False, progress: ProgressCallback | None = None
              ) -> BatchReport:
    """Project every item on ``client``'s cluster, one task per cube, and report.

    Items keep their order in the report. With ``abort_on_error`` (ISIS's
    ``-onerror=abort``) the first failure stops the batch: items after a line that
    could not be parsed are not submitted, and unfinished ones are cancelled (a task
    already running on a worker finishes, committing its product or nothing). Ctrl-C
    stops it the same way and returns the report (``interrupted``).
    """
    from distributed import as_completed

    _check_outputs(items)
    t0 = time.perf_counter()
    results: list[ItemResult | None] = [None] * len(items)
    submit: list[int] = []
    jobs: list[Cam2MapParameters] = []
    for k, item in enumerate(items):
        if item.params is None or item.error is not None:
            results[k] = _result(item, FAILED, error=item.error)
            if abort_on_error:
                break
        else:
            submit.append(k)
            # One thread per cube: the batch's parallelism is across cubes (and workers).
            jobs.append(replace(item.params, jobs=item.params.jobs or 1))
    done = sum(r is not None for r in results)
    if progress:
        progress("cubes", done, len(items))
    keys = [f"csm2map-{k}-{Path(items[k].name).stem}-{os.urandom(4).hex()}" for k in submit]
    futures = client.map(project_item, jobs, [overwrite] * len(jobs), key=keys, pure=False)
    index = {f.key: k for f, k in zip(futures, submit, strict=True)}
    interrupted = False
    try:
        for future in as_completed(futures):
            k = index[future.key]
            result = results[k] = _collect(items[k], future)
            done += 1
            if progress:
                progress("cubes", done, len(items))
            if result.status == FAILED and abort_on_error:
                log.info("%s failed: aborting the batch", items[k].name)
                break
    except KeyboardInterrupt:
        interrupted = True
    client.cancel([f for f in futures if not f.done()])
    for future in futures:  # finished while the batch was being stopped
        k = index[future.key]
        if results[k] is None and future.status == "finished":
            results[k] = _collect(items[k], future)
    final = [r or _result(item, NOT_RUN) for r, item in zip(results, items, strict=True)]
    return BatchReport(final, time.perf_counter() - t0, *_cluster_facts(client),
                       interrupted=interrupted)


def _collect(item: BatchItem, future: Any) -> ItemResult:
    try:
        outcome = future.result()
    except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: a cube that kills its
        outcome = {"status": FAILED, "error": _one_line(exc)}  # workers every time
    return _result(item, **outcome)


def _cluster_facts(client: Client) -> tuple[str | None, str | None, dict]:
    try:
        rss = client.run(_peak_rss_mb)
    except Exception:
        log.debug("peak RSS of the workers unavailable", exc_info=True)
        rss = {}
    workers = {address: {"peak_rss_mb": mb} for address, mb in sorted(rss.items())}
    address = client.scheduler.address if client.scheduler is not None else None
    return address, client.dashboard_link, workers


def _free_port(port: int) -> bool:
    import socket

    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


@contextlib.contextmanager
def batch_client(scheduler: str | None = None, workers: int | None = None,
                 quiet: bool = False) -> Iterator[Client]:
    """A dask.distributed client for a batch.

    ``scheduler`` (or ``$DASK_SCHEDULER_ADDRESS``): connect to that cluster (a
    dask-jobqueue or Kubernetes deployment), waiting for ``workers`` workers when given.
    Otherwise start a :class:`~distributed.LocalCluster` of ``workers`` process workers
    (default: one per core), one thread each, closed on leaving.
    """
    import dask
    from distributed import Client, LocalCluster

    address = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS") or dask.config.get(
        "scheduler-address", None)
    if workers is not None and workers < 1:
        raise OptionError(f"--workers {workers}: need at least one worker")
    if address:
        try:
            client = Client(address, timeout="30s")
        except (OSError, TimeoutError) as exc:
            raise OptionError(f"cannot reach the dask scheduler at {address} ({exc}); "
                              "check --scheduler / DASK_SCHEDULER_ADDRESS") from None
        with client:
            if workers:
                try:
                    client.wait_for_workers(workers, timeout=600)
                except TimeoutError:
                    have = len(client.scheduler_info().get("workers", {}))
                    raise OptionError(f"--workers {workers}: only {have} worker(s) joined "
                                      f"{address} in 10 minutes") from None
            yield client
        return
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    # dask starts workers with MALLOC_TRIM_THRESHOLD_ set, which turns off glibc's
    # adaptive mmap threshold: every block array (tens of MB) is then mapped and unmapped
    # afresh, page faults and all: +30 % CPU on the CTX job, +25 % on Galileo (measured).
    # Kept off for the cluster's whole life, as a restarted worker reads it again.
    environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ", {}))
    environ.pop("MALLOC_TRIM_THRESHOLD_", None)
    with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}):
        cluster = LocalCluster(
            n_workers=workers or cores or 1, threads_per_worker=1, processes=True,
            dashboard_address=":8787" if _free_port(8787) else ":0",
            silence_logs=logging.ERROR if quiet else logging.WARNING)
        with cluster, Client(cluster) as client:
            yield client
