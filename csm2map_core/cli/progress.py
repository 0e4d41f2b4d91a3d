"""A rich progress bar for long library calls, on a terminal (silenced by ``--quiet``).

Where stderr is not a terminal (logs, pipelines, subprocess capture) no bar is drawn,
as pip does: a bar's final frame in a log says nothing the summary line does not, and
rich is not even imported then.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

__all__ = ["progress_reporter", "ProgressCallback"]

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
        tasks: dict[str, int] = {}

        def update(stage: str, done: float, total: float) -> None:
            if stage not in tasks:
                tasks[stage] = bar.add_task(stage, total=total)
            bar.update(tasks[stage], completed=done, total=total)

        yield update
