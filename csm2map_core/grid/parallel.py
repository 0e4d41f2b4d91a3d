"""Pieces of an output grid, and the threads that project them: the engine's one parallel model.

Every numba kernel is serial and releases the GIL (:mod:`csm2map_core.jit`), so the
engine runs in parallel by projecting independent pieces of the output on Python
threads, here and nowhere else (DESIGN.md's glossary: a piece is a block or a strip):

- a whole job cuts the grid into :data:`BLOCK` x :data:`BLOCK` blocks (:func:`blocks`),
  computed ahead of the writer (:func:`prefetched`);
- a single window (a viewer's viewport) is cut into strips of :data:`STRIP` rows
  (:func:`strips`) computed side by side (:func:`thread_map`).

Pieces are cut the same way whatever the number of threads, so a product does not
depend on it (nor on numba's threading layer, which no kernel uses).
"""

from __future__ import annotations

import contextlib
import os
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any, TypeVar

from .map_grid import MapGrid

__all__ = ["BLOCK", "STRIP", "default_workers", "blocks", "strips", "thread_map", "prefetched"]

T = TypeVar("T")
R = TypeVar("R")

#: Output block size of a full job: bounded memory (a few blocks in flight), input
#: windows that overlap little, and a multiple of the GeoTIFF tile (512). On the CTX job
#: 2048 took 10-15 % less CPU and wall time than 1024 (measured), for 90 MB more RSS.
BLOCK = 2048
#: Rows of a window's strips: a multiple of the coarse grid's default step (16) and of
#: ISIS's quad-tree tiles (4, 128), and small enough that a 1000 x 800 viewport makes
#: seven strips to share among the cores.
STRIP = 128


def default_workers() -> int:
    """Threads to use when the user gives none: the cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not on Linux
        return max(1, os.cpu_count() or 1)


def blocks(grid: MapGrid, size: int = BLOCK) -> list[tuple[int, int, int, int]]:
    """Output blocks (row0, col0, lines, samples) of ``grid``, row-major."""
    return [(r, c, min(size, grid.lines - r), min(size, grid.samples - c))
            for r in range(0, grid.lines, size) for c in range(0, grid.samples, size)]


def strips(window: MapGrid, rows: int = STRIP) -> list[MapGrid]:
    """``window`` cut into full-width strips of ``rows`` lines (the last one shorter)."""
    return [window.subgrid(r, 0, min(rows, window.lines - r), window.samples)
            for r in range(0, window.lines, rows)]


def thread_map(func: Callable[[T], R], items: Sequence[T], workers: int | None = None
              ) -> list[R]:
    """``[func(item) for item in items]``, on up to ``workers`` threads (None: all cores)."""
    workers = min(len(items), workers or default_workers())
    if workers <= 1:
        return [func(item) for item in items]
    with ThreadPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(func, items))


@contextlib.contextmanager
def prefetched(func: Callable[[T], R], items: Sequence[T], workers: int = 1
               ) -> Iterator[Iterator[tuple[T, R]]]:
    """Start computing ``func(item)`` for ``items`` now, on ``workers`` threads and at
    most one item more ahead, and give an iterator of (item, result) in order.

    The workers compute (kernels release the GIL) while the caller opens the output,
    compresses and writes; the bound keeps memory at a few blocks.
    """
    ahead = workers + 1
    with ThreadPoolExecutor(max_workers=workers) as pool:
        pending: deque[Any] = deque(pool.submit(func, item) for item in items[:ahead])

        def results() -> Iterator[tuple[T, R]]:
            for k, item in enumerate(items):
                result = pending.popleft().result()
                if k + ahead < len(items):
                    pending.append(pool.submit(func, items[k + ahead]))
                yield item, result

        try:
            yield results()
        finally:
            for future in pending:
                future.cancel()
