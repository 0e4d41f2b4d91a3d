"""Whole products shared by the sessions of one input, within a memory budget.

A session *leases* the product of its settings (:meth:`ProductStore.lease`): sessions
of the same settings share one product, built once (at once when small, else in the
background). A session gives its lease back when its settings change or when it ends
(:meth:`ProductStore.release`); a product nobody leases stays for a while, the last
``keep_idle`` of them (so that toggling a setting back is instant), and is freed after.
All products, leased or idle, fit in the budget; a lease that does not fit gets no
product (the session then shows live views, and says so).
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Hashable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field

from .product import BuildCancelled, ProductCache

__all__ = ["ProductJob", "ProductStore", "PRODUCT_MEMORY", "SYNC_PIXELS", "KEEP_IDLE",
           "physical_memory", "give_back_memory"]

log = logging.getLogger(__name__)


def physical_memory() -> int:
    """The machine's memory in bytes (8 GiB where the system does not say)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, OSError, ValueError):  # AttributeError: no sysconf (Windows)
        return 8 << 30


#: Memory the whole products of one input may hold together: 4 GiB, or a quarter of
#: the machine's memory where that is less.
PRODUCT_MEMORY = min(4 << 30, physical_memory() // 4)
#: Products up to this many pixels are built before the first view is shown (a second
#: or less); larger ones in the background while the first views are computed live.
SYNC_PIXELS = 4_000_000
#: Products nobody leases that are kept (the most recent first).
KEEP_IDLE = 1

Builder = Callable[[Callable[[float], None]], ProductCache]


def give_back_memory() -> None:
    """Return freed memory to the system: a session's arrays were made and freed on
    worker threads, whose malloc arenas otherwise keep the pages (glibc; elsewhere
    nothing is done)."""
    import ctypes
    import ctypes.util
    import gc

    gc.collect()
    name = ctypes.util.find_library("c")
    if not name:
        return
    try:
        libc = ctypes.CDLL(name)
        trim = libc.malloc_trim
    except (OSError, AttributeError):  # not glibc
        return
    trim(0)


@dataclass
class ProductJob:
    """A whole product being built (or built): ``future`` gives the ProductCache."""

    key: Hashable
    future: Future = field(default_factory=Future)
    started: float = field(default_factory=time.perf_counter)
    progress: float = 0.0
    leases: int = 0
    cancelled: bool = False

    def ready(self) -> ProductCache | None:
        """The product when it is built (None while building or when it failed)."""
        if not self.future.done() or self.future.exception() is not None:
            return None
        return self.future.result()

    def eta_s(self) -> float | None:
        """Seconds left, from the progress so far."""
        if self.progress <= 0.02:
            return None
        spent = time.perf_counter() - self.started
        return spent * (1.0 - self.progress) / self.progress


class ProductStore:
    """The whole products of one input: ``product_bytes`` each (an estimate), as many
    as ``budget`` bytes hold; ``pixels`` per product decide built at once or in the
    background."""

    def __init__(self, product_bytes: int, pixels: int, budget: int | None = None,
                 keep_idle: int = KEEP_IDLE) -> None:
        self.product_bytes = max(int(product_bytes), 1)
        self.pixels = pixels
        self.budget = PRODUCT_MEMORY if budget is None else budget
        self.keep_idle = keep_idle
        self._jobs: OrderedDict[Hashable, ProductJob] = OrderedDict()
        self._lock = threading.Lock()
        self._builder: ThreadPoolExecutor | None = None

    @property
    def fits_one(self) -> bool:
        """True when one whole product fits in the budget."""
        return self.product_bytes <= self.budget

    @property
    def jobs(self) -> list[ProductJob]:
        """The products held (leased or idle), oldest first."""
        with self._lock:
            return list(self._jobs.values())

    def lease(self, key: Hashable, build: Builder) -> ProductJob | None:
        """The product of ``key`` (built by ``build(progress)`` when not held yet), now
        leased by the caller; None when it does not fit next to the leased ones."""
        sync = self.pixels <= SYNC_PIXELS
        with self._lock:
            job = self._jobs.get(key)
            if job is not None:
                job.leases += 1
                self._jobs.move_to_end(key)
                return job
            idle = sum(j.leases == 0 for j in self._jobs.values())
            self._drop_idle(keep=max(0, idle - max(0, 1 - self._room())))
            if self._room() < 1:
                return None
            job = ProductJob(key, leases=1)
            self._jobs[key] = job
            if not sync:
                if self._builder is None:
                    self._builder = ThreadPoolExecutor(1, thread_name_prefix="csm2map-product")
                self._builder.submit(self._build, job, build)
        if sync:
            self._build(job, build)
        return job

    def release(self, job: ProductJob | None) -> None:
        """The caller no longer uses ``job``'s product."""
        if job is None:
            return
        with self._lock:
            job.leases = max(0, job.leases - 1)
            self._drop_idle(keep=self.keep_idle)

    def _room(self) -> int:
        return self.budget // self.product_bytes - len(self._jobs)

    def _drop_idle(self, keep: int) -> None:
        """Forget idle products beyond the ``keep`` most recent (lock held)."""
        idle = [k for k, j in self._jobs.items() if j.leases == 0]
        for key in idle[:max(0, len(idle) - keep)]:
            job = self._jobs.pop(key)
            job.cancelled = True  # a build in progress stops at its next block
            log.debug("product %s freed", key)

    def _build(self, job: ProductJob, build: Builder) -> None:
        def progress(f: float) -> None:
            if job.cancelled:
                raise BuildCancelled
            job.progress = f

        try:
            job.future.set_result(build(progress))
        except BuildCancelled as exc:
            job.future.set_exception(exc)
        except BaseException as exc:  # noqa: BLE001 - the sessions say it failed
            log.warning("whole product failed: %s", exc)
            job.future.set_exception(exc)

    def close(self) -> None:
        """Stop the builder thread (a build in progress is abandoned)."""
        with self._lock:
            for job in self._jobs.values():
                job.cancelled = True
            self._jobs.clear()
        if self._builder is not None:
            self._builder.shutdown(wait=False, cancel_futures=True)
            self._builder = None
