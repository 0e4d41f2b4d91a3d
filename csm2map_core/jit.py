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
import threading
from collections.abc import Iterator

import numba

from .errors import OptionError

__all__ = ["ngjit", "ngjit_parallel", "ngjit_pixel", "ngjit_kernel", "KERNEL_FLAGS", "prange",
           "jit_disabled", "max_threads", "thread_limit"]

log = logging.getLogger(__name__)

_PARALLEL_LOCK = threading.RLock()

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


def jit_disabled() -> bool:
    """True when ``NUMBA_DISABLE_JIT`` is set, i.e. kernels run as plain Python."""
    return bool(numba.config.DISABLE_JIT)


def max_threads() -> int:
    """The size of numba's thread pool (``NUMBA_NUM_THREADS``, default: all cores)."""
    return int(numba.config.NUMBA_NUM_THREADS)


def _concurrent_entry_safe() -> bool:
    """True once numba runs on OpenMP or TBB, whose pools take several callers at once."""
    try:
        return numba.threading_layer() in ("omp", "tbb")
    except ValueError:  # no parallel kernel has run yet, so no layer is chosen
        return False


@contextlib.contextmanager
def thread_limit(threads: int | None) -> Iterator[int]:
    """Run the enclosed parallel kernels on at most ``threads`` threads (of this Python
    thread: numba keeps the count per thread).

    ``None`` keeps the current setting. Values above the pool size are capped (numba
    cannot grow its pool after start-up). Yields the number of threads in use. Numba's
    fallback threading layer (workqueue, where neither OpenMP nor TBB is present)
    aborts the process when two Python threads enter it at once (the viewer's worker
    and its tracking can; so do csm2map's block workers): there, and until the layer
    is known, the enclosed kernels run one Python thread at a time.
    """
    if threads is not None and threads < 1:
        raise OptionError(f"threads={threads!r}: need at least 1 thread; pass a positive count")
    guard = contextlib.nullcontext() if _concurrent_entry_safe() else _PARALLEL_LOCK
    with guard:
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
