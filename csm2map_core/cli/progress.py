"""A rich progress bar for long library calls, on a terminal (silenced by ``--quiet``),
and the one-line notice that numba is compiling on a first run.

Where stderr is not a terminal (logs, pipelines, subprocess capture) no bar is drawn,
as pip does: a bar's final frame in a log says nothing the summary line does not, and
rich is not even imported then.
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

__all__ = ["progress_reporter", "compile_notice", "ProgressCallback", "COMPILING"]

COMPILING = "compiling kernels, first run only"

ProgressCallback = Callable[[str, float, float], None]


@contextmanager
def progress_reporter(quiet: bool = False) -> Iterator[ProgressCallback | None]:
    """Yield ``callback(stage, done, total)`` drawing a bar on stderr, or None when quiet
    or when stderr is not a terminal."""
    if quiet or not sys.stderr.isatty():
        yield None
        return
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        Progress,
        TaskID,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = (
        TextColumn("{task.description:<14}"),
        BarColumn(),
        TextColumn("{task.percentage:>5.1f}%"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
    )
    with Progress(*columns, console=Console(stderr=True), transient=False) as bar:
        tasks: dict[str, TaskID] = {}

        def update(stage: str, done: float, total: float) -> None:
            if stage not in tasks:
                tasks[stage] = bar.add_task(stage, total=total)
            bar.update(tasks[stage], completed=done, total=total)

        yield update



@contextmanager
def compile_notice(quiet: bool = False, *, always: bool = False) -> Iterator[None]:
    """While active, say once on a terminal when numba starts compiling one of the
    package's kernels (an empty cache: a fresh install, container or worker), so that
    the first run's compile time is not taken for the tool's speed.

    Numba's compile events say it exactly, from whichever thread compiles; nothing is
    said on a warm cache, nor when stderr is not a terminal unless ``always`` (a
    server's console is its log: the viewer).
    """
    if quiet or not (always or sys.stderr.isatty()):
        yield
        return
    from numba.core import event

    said = threading.Event()

    class Notice(event.Listener):
        def on_start(self, ev: event.Event) -> None:
            func = getattr(ev.data.get("dispatcher"), "py_func", None)
            if (not said.is_set() and func is not None
                    and func.__module__.startswith("csm2map_core")):
                said.set()
                print(f"{COMPILING} (isistools warmup does it ahead)", file=sys.stderr,
                      flush=True)

        def on_end(self, ev: event.Event) -> None:
            pass

    with event.install_listener("numba:compile", Notice()):
        yield
