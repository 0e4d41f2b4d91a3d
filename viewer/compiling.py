"""Whether numba is compiling one of csm2map's kernels now (a first run), for the page.

One listener per process (installed on first use) counts the compilations of the
package's kernels in progress, from whichever thread compiles.
"""

from __future__ import annotations

import threading

__all__ = ["active", "install", "NOTICE"]

NOTICE = "compiling kernels, first run only"

_lock = threading.Lock()
_running = 0
_installed = False


def install() -> None:
    """Start counting (idempotent)."""
    global _installed
    with _lock:
        if _installed:
            return
        _installed = True
    from numba.core import event

    class _Counter(event.Listener):
        def on_start(self, ev: event.Event) -> None:
            global _running
            if _ours(ev):
                with _lock:
                    _running += 1

        def on_end(self, ev: event.Event) -> None:
            global _running
            if _ours(ev):
                with _lock:
                    _running = max(0, _running - 1)

    event.register("numba:compile", _Counter())


def _ours(ev) -> bool:
    func = getattr(ev.data.get("dispatcher"), "py_func", None)
    return func is not None and func.__module__.startswith(("csm2map_core", "viewer"))


def active() -> bool:
    """True while a kernel of the package compiles."""
    return _running > 0
