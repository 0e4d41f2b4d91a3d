"""Numba decorators and thread control, defined once for the whole package.

``ngjit`` compiles a function in nopython mode without the GIL; ``ngjit_parallel`` does
the same with ``parallel=True`` so that ``prange`` loops run on numba's thread pool.
Both cache the machine code on disk, because a cold compile of the resampling kernels
costs more than resampling a whole CTX image. With ``NUMBA_DISABLE_JIT=1`` numba hands
back the plain Python functions and ``prange`` is ``range``, which lets the test suite
check the kernels' logic (and coverage tools see them).
"""

from __future__ import annotations

import contextlib
import logging
import os
import threading
from collections.abc import Iterator

import numba

from .errors import OptionError

__all__ = ["ngjit", "ngjit_parallel", "ngjit_pixel", "ngjit_kernel", "KERNEL_FLAGS", "prange",
           "jit_disabled", "max_threads", "thread_limit", "prefer_sleeping_pool"]

log = logging.getLogger(__name__)

_PARALLEL_LOCK = threading.Lock()

ngjit = numba.jit(nopython=True, nogil=True, cache=True)
ngjit_parallel = numba.jit(nopython=True, nogil=True, parallel=True, cache=True)

#: Float freedoms for the per-pixel kernels: fused multiply-add, reciprocals and fast
#: library calls. Never 'nnan'/'ninf' (NaN marks special pixels and failed points) nor
#: 'reassoc' (ISIS's order of summation is kept). Measured on the cubic kernel here:
#: 1.3x faster; with inlining of the per-pixel helpers, 2.3x.
KERNEL_FLAGS = frozenset({"contract", "arcp", "afn"})
#: A per-pixel helper: always inlined into the kernel that calls it.
ngjit_pixel = numba.jit(nopython=True, nogil=True, cache=True, inline="always",
                        fastmath=set(KERNEL_FLAGS))
#: A parallel per-pixel kernel (prange over output rows).
ngjit_kernel = numba.jit(nopython=True, nogil=True, parallel=True, cache=True,
                         fastmath=set(KERNEL_FLAGS))
prange = numba.prange


def prefer_sleeping_pool() -> None:
    """Use numba's workqueue threading layer, unless the user chose a layer.

    For a whole-product job: between two parallel kernels OpenMP's idle workers spin,
    on the core that is compressing the output meanwhile (15 % of the CTX job's CPU
    samples were in libgomp); workqueue's workers sleep. Parallel kernels run one at a
    time (:func:`thread_limit`), so workqueue's single-caller limit is kept. Call it
    before the first parallel kernel: numba fixes the layer on first use.
    """
    if not os.environ.get("NUMBA_THREADING_LAYER"):
        numba.config.THREADING_LAYER = "workqueue"


def jit_disabled() -> bool:
    """True when ``NUMBA_DISABLE_JIT`` is set, i.e. kernels run as plain Python."""
    return bool(numba.config.DISABLE_JIT)


def max_threads() -> int:
    """The size of numba's thread pool (``NUMBA_NUM_THREADS``, default: all cores)."""
    return int(numba.config.NUMBA_NUM_THREADS)


@contextlib.contextmanager
def thread_limit(threads: int | None) -> Iterator[int]:
    """Run the enclosed parallel kernels on at most ``threads`` threads.

    ``None`` keeps the current setting. Values above the pool size are capped (numba
    cannot grow its pool after start-up). Yields the number of threads in use. Parallel
    kernels run one at a time: they use every core anyway, and numba's fallback
    threading layer (workqueue, where neither OpenMP nor TBB is present) aborts the
    process when two Python threads enter it at once (the viewer's worker and its
    tracking can).
    """
    if threads is not None and threads < 1:
        raise OptionError(f"threads={threads!r}: need at least 1 thread; pass a positive count")
    with _PARALLEL_LOCK:
        previous = numba.get_num_threads()
        if threads is None:
            yield previous
            return
        n = min(int(threads), max_threads())
        if n < threads:
            log.debug("thread_limit: %d threads requested, pool has %d", threads, n)
        numba.set_num_threads(n)
        try:
            yield n
        finally:
            numba.set_num_threads(previous)
