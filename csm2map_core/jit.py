"""Numba decorators, defined once for the whole package, and the list of our kernels.

Every kernel is serial, compiled in nopython mode without the GIL and cached on disk:
parallelism is over pieces of the output (blocks, strips), on Python threads
(:mod:`csm2map_core.grid.parallel`), never inside a kernel, so no numba thread pool
starts and the threading layer (OpenMP, TBB or workqueue) makes no difference.
``parallel=True`` kernels also took twice as long to compile (measured). With
``NUMBA_DISABLE_JIT=1`` numba hands back the plain Python functions, which lets the
test suite check the kernels' logic (and coverage tools see them).

Each decorated function is recorded (:func:`kernels`), so that ``isistools warmup`` can
check from numba's cache index that it compiled and cached all of them
(:func:`uncompiled_kernels`).
"""

from __future__ import annotations

import hashlib
import os
import sys
from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any

import numba
from numba.core.caching import FunctionCache


def _load_array_math_without_blas_probe() -> None:
    """Import numba's array-math module with scipy's BLAS module hidden.

    At import it probes for BLAS by importing scipy.linalg, 0.2 s of a 2.4 s CTX job
    (measured), so that ``np.dot``-like calls can use it. No kernel here does linear
    algebra; hidden, the probe answers "no BLAS" and numba's inner products
    (``np.cov``, ``np.correlate``) use its own loop. Where scipy.linalg is already
    loaded, nothing is hidden. ``np.linalg`` in numba code still finds scipy: numba
    imports it again when it compiles such a call.
    """
    name = "scipy.linalg.cython_blas"
    if name in sys.modules:
        import numba.np.arraymath
        return
    sys.modules[name] = None  # type: ignore[assignment]  # import then raises ImportError
    try:
        import numba.np.arraymath  # noqa: F401
    finally:
        if sys.modules.get(name, False) is None:
            del sys.modules[name]


_load_array_math_without_blas_probe()

__all__ = ["ngjit", "ngjit_kernel", "ngjit_inline", "KERNEL_FLAGS", "KERNEL_MODULES",
           "jit_disabled", "kernels", "kernel_name", "cache_index", "uncompiled_kernels"]

#: Every module that defines numba kernels (tests/test_warmup.py holds the list whole).
KERNEL_MODULES = (
    "csm2map_core.cube.pixels",
    "csm2map_core.camera.base",
    "csm2map_core.camera.distortion",
    "csm2map_core.camera.interpolation",
    "csm2map_core.camera.frame",
    "csm2map_core.camera.linescan",
    "csm2map_core.camera.pushframe",
    "csm2map_core.camera.isis_distortion",
    "csm2map_core.camera.isis_reseau",
    "csm2map_core.resample",
    "csm2map_core.warp.isis_rubbersheet",
)
#: Modules whose constants kernels compile in (pixel classes).
_CONSTANT_MODULES = ("csm2map_core.cube.special",)

_KERNELS: list[Any] = []

# Caching is switched on by _record, with our cache class (_KernelCache).
_ngjit = numba.jit(nopython=True, nogil=True)

#: Float freedoms for the per-pixel kernels: fused multiply-add, reciprocals and fast
#: library calls. Never 'nnan'/'ninf' (NaN marks special pixels and failed points) nor
#: 'reassoc' (ISIS's order of summation is kept). Measured on the cubic kernel here:
#: 1.3x faster.
KERNEL_FLAGS = frozenset({"contract", "arcp", "afn"})
_ngjit_kernel = numba.jit(nopython=True, nogil=True, fastmath=set(KERNEL_FLAGS))
_ngjit_inline = numba.jit(nopython=True, nogil=True, fastmath=set(KERNEL_FLAGS),
                          inline="always")


@cache
def _sources_stamp() -> str:
    """A hash of the source of every module a kernel's machine code depends on."""
    root = Path(__file__).parent
    digest = hashlib.sha256()
    for name in (*KERNEL_MODULES, *_CONSTANT_MODULES, __name__):
        path = root.joinpath(*name.split(".")[1:]).with_suffix(".py")
        try:
            digest.update(path.read_bytes())
        except OSError:  # no source beside the package (a zip): numba's own stamp only
            digest.update(name.encode())
    return digest.hexdigest()


class _KernelCache(FunctionCache):
    """Numba's on-disk cache of a kernel, loading without numba's context refresh.

    Before loading a cached kernel numba refreshes its whole typing and lowering
    context (it imports and registers every numba extension: 0.2-0.4 s of every process,
    measured, more than loading all our kernels), which only a compilation uses. The
    machine code needs only numba's runtime (NRT) linked in, which this initialises; a
    cache miss compiles as usual, and numba's compiler refreshes the context itself.
    """

    def load_overload(self, sig: Any, target_context: Any) -> Any:
        from numba.core.runtime import rtsys

        rtsys.initialize(target_context)
        with self._guard_against_spurious_io_errors():
            return self._load_overload(sig, target_context)


def _record(dispatcher: Any) -> Any:
    if hasattr(dispatcher, "_cache"):  # not with NUMBA_DISABLE_JIT (a plain function)
        dispatcher._cache = _KernelCache(dispatcher.py_func)
    # Numba stamps a kernel's cache with the kernel's own file only, but the cached code
    # holds its callees from other modules, compiled in: an edit there (a git pull on
    # an editable install) would leave stale machine code. Every kernel's stamp gets
    # the hash of all kernel sources, so any such edit recompiles.
    cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
    if cache_file is not None and hasattr(cache_file, "_source_stamp"):
        cache_file._source_stamp = (cache_file._source_stamp, _sources_stamp())
    _KERNELS.append(dispatcher)
    return dispatcher


def ngjit(func: Callable) -> Any:
    """A serial nopython function without the GIL, cached on disk."""
    return _record(_ngjit(func))


def ngjit_kernel(func: Callable) -> Any:
    """:func:`ngjit` with the float freedoms of :data:`KERNEL_FLAGS` (per-pixel kernels)."""
    return _record(_ngjit_kernel(func))


def ngjit_inline(func: Callable) -> Any:
    """:func:`ngjit_kernel`, inlined into its callers by numba: for a kernel's per-pixel
    fast path only (a call there costs 2x). Numba's inliner re-types the caller at every
    call site: forced on all the resampler's helpers, it took 12 of the 14 s its cubic
    kernel compiled in; on the three of the fast path, 0.4 s. Not a kernel of its own
    (compiled as part of its callers, never alone), so not recorded.
    """
    return _ngjit_inline(func)


def jit_disabled() -> bool:
    """True when ``NUMBA_DISABLE_JIT`` is set, i.e. kernels run as plain Python."""
    return bool(getattr(numba.config, "DISABLE_JIT", 0))


def kernels() -> list[Any]:
    """Every function decorated here so far (those of the modules imported)."""
    return list(_KERNELS)


def kernel_name(kernel: Any) -> str:
    """``module.qualname`` of a kernel."""
    func = getattr(kernel, "py_func", kernel)
    return f"{func.__module__}.{func.__qualname__}"


def cache_index(kernel: Any) -> str | None:
    """The index file of a kernel in numba's on-disk cache (None: not cached at all).

    Numba keeps one per function; where it lives (beside the source, NUMBA_CACHE_DIR or
    the user's cache folder) is its cache locator's choice.
    """
    cache_file = getattr(getattr(kernel, "_cache", None), "_cache_file", None)
    return getattr(cache_file, "_index_path", None)


def _cached(kernel: Any) -> bool:
    cache_file = getattr(getattr(kernel, "_cache", None), "_cache_file", None)
    if cache_file is None:
        return False
    try:  # empty when absent, or written for another version of the source
        return bool(cache_file._load_index())
    except Exception:  # noqa: BLE001 - numba's private layout changed: trust the file
        return os.path.exists(cache_file._index_path)


def uncompiled_kernels(candidates: list[Any] | None = None) -> list[str]:
    """Names of the kernels with nothing usable in numba's on-disk cache yet.

    Reads only the cache's small index files: cheap enough to run before every
    command. Empty when the JIT is disabled (nothing will compile).
    """
    if jit_disabled():
        return []
    return [kernel_name(k) for k in (kernels() if candidates is None else candidates)
            if not _cached(k)]
