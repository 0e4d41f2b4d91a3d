"""``isistools forkserver start|stop|status``: keep a warm process for shell loops."""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

from ..errors import Csm2MapError
from . import forkserver

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "forkserver",
        help="keep a warm process that runs each isistools command as a fork of itself "
        "(for shell loops over many cubes: 0.5-1 s less per command)",
        description="start: leave a background process that has imported the engine and "
        "loaded numba's cached kernels. While it runs, each isistools command of this "
        "installation (same interpreter, package and NUMBA_*/GDAL_*/PROJ_*/PYTHON* "
        "environment) is run by a fork of it, with the caller's arguments, folder, "
        "environment and terminal, and exits with its status. It listens on a Unix socket "
        "in a folder only you can open, and ends after --idle seconds without a command. "
        f"{forkserver.ENV_SWITCH}=0 makes a command run in its own process anyway. "
        "csm2map-view and batches always do. stop: end it. status: say whether it runs.",
    )
    p.add_argument("action", choices=("start", "stop", "status"),
                   help="start a server, stop it, or say whether one runs (exit status 1: none)")
    p.add_argument("--idle", type=float, default=forkserver.DEFAULT_IDLE_S, metavar="SECONDS",
                   help="start: end after this many seconds without a command (default "
                   f"{forkserver.DEFAULT_IDLE_S:.0f})")
    p.add_argument("--foreground", action="store_true",
                   help="start: serve in this process (until Ctrl-C) instead of the background")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    say = (lambda _text: None) if args.quiet else (lambda text: print(text, file=sys.stderr))
    if args.action == "status":
        answer = forkserver.request("status")
        if answer is None:
            say("no forkserver is running for this installation")
            return 1
        say(f"forkserver {answer['pid']} at {answer['path']}: {answer['served']} commands "
            f"served, {answer['running']} running, up {time.time() - answer['started']:.0f} s, "
            f"{answer['kernels']} kernel specialisations loaded")
        return 0
    if args.action == "stop":
        answer = forkserver.request("stop")
        say("no forkserver was running" if answer is None
            else f"forkserver {answer['stopped']} stopped")
        return 0
    if args.idle <= 0:
        raise Csm2MapError(f"--idle {args.idle:g}: give a number of seconds above 0")
    path = forkserver.socket_path()
    if path is None:
        raise Csm2MapError("no usable folder for the forkserver's socket (it must be yours "
                           "alone, mode 0700, and its path short): set XDG_RUNTIME_DIR to "
                           "such a folder")
    if (answer := forkserver.request("status")) is not None:
        say(f"forkserver {answer['pid']} is already running at {answer['path']}")
        return 0
    if args.foreground:
        say(f"forkserver at {path}; Ctrl-C ends it")
        forkserver.serve(path, _main(), idle_s=args.idle)
        return 0
    return _start_in_background(path, args.idle, say)


def _main() -> Callable[[list[str]], int]:
    from . import main  # the package imports this module by name, when parsing argv

    return main


def _start_in_background(path: Path, idle_s: float, say: Callable[[str], None]) -> int:
    """Fork a detached server (its own session, streams to its log file) and wait until
    it listens or says why not."""
    log_file = path.with_suffix(".log")
    read_end, write_end = os.pipe()
    if os.fork() == 0:  # the server: detached from the terminal and its signals
        os.close(read_end)
        os.setsid()
        if os.fork() != 0:
            os._exit(0)
        devnull = os.open(os.devnull, os.O_RDWR)
        out = os.open(log_file, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o600)
        os.dup2(devnull, 0)
        os.dup2(out, 1)
        os.dup2(out, 2)
        os.chdir("/")
        logging.basicConfig(level=logging.INFO, stream=sys.stderr, force=True,
                            format="%(asctime)s %(levelname)s %(name)s: %(message)s")
        try:
            forkserver.serve(path, _main(), idle_s=idle_s, ready=write_end)
        except BaseException:  # logged to the server's file: nobody else to tell
            logging.getLogger(__name__).exception("forkserver failed")
            os._exit(1)
        os.unlink(log_file)  # nothing went wrong: nothing to keep
        os._exit(0)
    os.close(write_end)
    os.wait()  # the first child ends at once
    with os.fdopen(read_end, "rb") as pipe:
        answer = pipe.read().decode(errors="replace")
    if not answer.startswith("ready"):
        raise Csm2MapError(f"the forkserver did not start: {answer or 'no answer'} "
                           f"(see {log_file})")
    _word, pid, loaded = answer.split()
    say(f"forkserver {pid} listening at {path} ({loaded} kernel specialisations loaded; "
        f"it ends after {idle_s:.0f} s without a command, or with `isistools forkserver stop`)")
    return 0
