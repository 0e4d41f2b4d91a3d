"""A rich progress bar for long library calls (silenced by ``--quiet``)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

__all__ = ["progress_reporter", "ProgressCallback"]

ProgressCallback = Callable[[str, float, float], None]


@contextmanager
def progress_reporter(quiet: bool = False) -> Iterator[ProgressCallback | None]:
    """Yield ``callback(stage, done, total)`` drawing a bar on stderr, or None when quiet."""
    if quiet:
        yield None
        return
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
