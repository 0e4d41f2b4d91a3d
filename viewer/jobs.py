"""Work off the event loop for one viewer session, its results applied in the document.

Each *slot* ("view", "stats", ...) runs one job at a time on its own thread; a request
overtaken by a newer one of its slot is dropped, before it starts or when it finishes.
In a served session results come back through ``Document.add_next_tick_callback`` (the
only thread-safe way into a Bokeh document); with an event loop but no session (a test,
a notebook) through the loop; with neither, jobs run in the caller.
"""

from __future__ import annotations

import asyncio
import logging
import os
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from typing import Any

import panel as pn

__all__ = ["Jobs", "BACKGROUND_SLOTS", "later"]

log = logging.getLogger(__name__)

#: Slots whose threads yield the CPU to the views: on a shared 2-core machine a 5-s
#: statistics job otherwise doubled the display time of the next pans (measured).
BACKGROUND_SLOTS = ("stats", "whole", "hist-whole", "hist-view", "hotspots")


def _lower_priority() -> None:
    """Lower this worker thread's scheduling priority (Linux: per thread)."""
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 10)
    except (AttributeError, OSError):  # not Linux, or not allowed: run as is
        pass


def _in_doc(doc, fn: Callable, *args: Any) -> None:
    from panel.io.state import set_curdoc

    with set_curdoc(doc):
        fn(*args)


def later(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> None:
    """Call ``fn`` on the session's next tick (now, outside a served session): after the
    watchers of the change being handled, the URL's among them, have run."""
    doc = pn.state.curdoc
    if doc is None or doc.session_context is None:
        fn(*args, **kwargs)
        return
    doc.add_next_tick_callback(partial(_in_doc, doc, partial(fn, *args, **kwargs)))


class Jobs:
    """The job slots of one session; ``doc`` the served document (None: not served).

    ``seq`` holds each slot's latest request number, ``dropped`` counts the stale
    "view" requests; ``on_busy`` is told when work starts and ends. While
    ``starting`` (the session is being made, before its page is sent) "view" jobs run
    in the caller and the others wait for :meth:`start`: a next-tick callback added to
    a document before its session runs was sometimes never called (seen in tests).
    """

    def __init__(self, doc: Any, on_busy: Callable[[bool], None] | None = None) -> None:
        self.doc = doc
        self.seq: dict[str, int] = {}
        self.dropped = 0
        self.pending = 0
        self.starting = False
        self._waiting: list[tuple] = []
        self._calls: list[Callable[[], Any]] = []
        self._lock = threading.Lock()
        self._on_busy = on_busy or (lambda busy: None)
        self._executors: dict[str, ThreadPoolExecutor] = {}

    def _executor(self, slot: str) -> ThreadPoolExecutor:
        if slot not in self._executors:
            init = _lower_priority if slot in BACKGROUND_SLOTS else None
            self._executors[slot] = ThreadPoolExecutor(
                1, thread_name_prefix=f"csm2map-{slot}", initializer=init)
        return self._executors[slot]

    @staticmethod
    def _loop():
        try:
            return asyncio.get_running_loop()
        except RuntimeError:
            return None

    def poster(self, fn: Callable[..., Any]) -> Callable[..., None]:
        """A function that, called from any thread, runs ``fn`` with its arguments in
        the document (or on the event loop running now; with neither, right there)."""
        doc, loop = self.doc, None if self.doc is not None else self._loop()

        def post(*args: Any) -> None:
            if doc is not None:
                with self._lock:
                    if self.starting:  # see the class docstring
                        self._calls.append(partial(fn, *args))
                        return
                doc.add_next_tick_callback(partial(_in_doc, doc, fn, *args))
            elif loop is not None:
                loop.call_soon_threadsafe(partial(fn, *args))
            else:
                fn(*args)

        return post

    def schedule(self, slot: str, work: Callable[[], Any],
                 apply: Callable[[Any, int], None], delay: float = 0.0) -> None:
        """Run ``work`` off the event loop and ``apply(result, request)`` in the document,
        unless a newer request of the same ``slot`` came in meanwhile (then dropped);
        ``delay`` seconds first, so that a request soon overtaken costs nothing. A
        failing ``work`` hands its exception to ``apply``."""
        if self.starting and slot != "view" and self.doc is not None:
            self._waiting.append((slot, work, apply, delay))
            return
        self.seq[slot] = req = self.seq.get(slot, 0) + 1
        doc = self.doc
        if (doc is None and self._loop() is None) or (self.starting and slot == "view"):
            try:
                out = work()
            except Exception as exc:  # noqa: BLE001 - handed to the callback, which reports it
                out = exc
            apply(out, req)
            return
        self.pending += 1
        self._on_busy(True)

        def finish(out: Any) -> None:
            self.pending -= 1
            try:
                if req != self.seq[slot]:
                    self.dropped += slot == "view"
                elif doc is not None:
                    with pn.io.hold(doc):  # one message to the page
                        apply(out, req)
                else:
                    apply(out, req)
            except Exception:  # a bug: say where, and keep the session going
                log.exception("applying the %s job failed", slot)
            finally:
                if self.pending == 0:
                    self._on_busy(False)

        post = self.poster(finish)  # bound here: the worker has no event loop

        def run() -> None:
            out: Any = None
            if delay and req == self.seq[slot]:
                time.sleep(delay)
            if req == self.seq[slot]:
                try:
                    out = work()
                except Exception as exc:  # noqa: BLE001 - handed to the callback, which says it
                    out = exc
            post(out)

        self._executor(slot).submit(run)

    def start(self) -> None:
        """The session runs (in it): what waited for it is scheduled or called now."""
        with self._lock:
            self.starting = False
            waiting, self._waiting = self._waiting, []
            calls, self._calls = self._calls, []
        for job in waiting:
            self.schedule(*job)
        for call in calls:
            call()

    def close(self) -> None:
        """Stop the worker threads (queued jobs are cancelled)."""
        for ex in self._executors.values():
            ex.shutdown(wait=False, cancel_futures=True)
        self._executors.clear()
