"""A forkserver for ``isistools``: each command a fork of a warm process (docs/forkserver.md).

A warm Galileo job is about 0.3 s of work inside 1 s of process: the rest is the
interpreter, importing numpy, numba, GDAL and PROJ, and loading numba's cached kernels.
Shell loops over thousands of cubes pay that every time. ``isistools forkserver start``
leaves a process that has imported all of it and loaded every cached kernel; while it
runs, an ``isistools`` command of the same installation connects to it over a Unix socket
in a folder only the user can open, and the server forks a child that runs the command
with the caller's argv, working folder, environment, umask and standard streams (passed as
file descriptors, so terminals, pipes and redirections behave as they would). The child's
exit status becomes the caller's; Ctrl-C and termination signals are passed on to it. Each
command is its own process, as without the server: nothing one job does is seen by the
next.

Only the standard library is imported here: a command that finds no server has paid a
millisecond or two and runs in its own process as usual.
"""

from __future__ import annotations

import array
import gc
import hashlib
import io
import json
import logging
import os
import selectors
import signal
import socket
import stat
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from .._version import __version__

__all__ = ["forward", "serve", "socket_path", "request", "NOT_FORWARDED", "ENV_SWITCH"]

log = logging.getLogger(__name__)

#: Set to 0 (or off, no, false) to run every command in its own process even while a
#: server is running.
ENV_SWITCH = "CSM2MAP_FORKSERVER"
#: Commands that always run in their own process: long-lived servers and batches with
#: their own worker processes, and the forkserver's own command.
NOT_FORWARDED = frozenset({"csm2map-view", "csm2map-batch", "forkserver"})
#: Environment variables read when numpy, numba, GDAL or PROJ are imported (or that
#: change what is imported): a server serves only callers with the same values.
_IMPORT_TIME_ENV = ("PYTHON", "NUMBA_", "OPENBLAS_", "OMP_", "MKL_", "GDAL_", "PROJ_", "CPL_")
#: Signals a caller passes on to the child running its command.
_RELAYED = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT)
_CHILD_SIGNALS = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT, signal.SIGCHLD}
#: Libraries the engine imports inside functions, imported by a server for its children.
_LIBRARIES = ("pyproj", "pyproj.crs", "pyproj.database", "pyproj.datadir", "rasterio.crs",
              "rasterio.io", "rasterio.windows", "rasterio.enums", "shapely", "shapely.geometry",
              "pvl", "sqlite3")
#: Seconds without a command after which a server ends.
DEFAULT_IDLE_S = 1800.0
_HEADER = 4  # bytes of a request's length
_MAX_SOCKET_PATH = 108  # bytes of sockaddr_un.sun_path on Linux, its final NUL included
#: Seconds between an idle server's checks that its package was not edited.
_RECHECK_S = 30.0


#: The environment as the process started (this module is imported before numpy, GDAL or
#: PROJ, some of which set variables of their own when imported).
_STARTING_ENV = dict(os.environ)
_PACKAGE = Path(__file__).resolve().parents[1]


def _package_stamp(root: Path) -> str:
    """The newest modification time of the package's sources: an edited installation
    (an editable install after a git pull) gets a new socket, never stale code."""
    newest = 0
    stack = [root]
    while stack:
        with os.scandir(stack.pop()) as entries:
            for entry in entries:
                if entry.is_dir(follow_symlinks=False):
                    if entry.name != "__pycache__":
                        stack.append(Path(entry.path))
                elif entry.name.endswith(".py"):
                    newest = max(newest, entry.stat().st_mtime_ns)
    return str(newest)


def _private_folder() -> Path | None:
    """The user's own folder for the socket (mode 0700), or None if it is not safe."""
    base = os.environ.get("XDG_RUNTIME_DIR") or tempfile.gettempdir()
    folder = Path(base) / f"csm2map-{os.getuid()}"
    try:
        folder.mkdir(mode=0o700, exist_ok=True)
        info = folder.lstat()
    except OSError:
        return None
    if (not stat.S_ISDIR(info.st_mode) or info.st_uid != os.getuid()
            or info.st_mode & 0o077):
        return None
    return folder


def socket_path() -> Path | None:
    """The socket of a server for this installation, interpreter and import-time
    environment (None: no private folder to put it in, or its path is too long for a
    socket's address)."""
    folder = _private_folder()
    if folder is None:
        return None
    digest = hashlib.sha256()
    for part in (sys.executable, sys.version, str(_PACKAGE), __version__,
                 _package_stamp(_PACKAGE)):
        digest.update(part.encode() + b"\0")
    for key in sorted(_STARTING_ENV):
        if key.startswith(_IMPORT_TIME_ENV):
            digest.update(f"{key}={_STARTING_ENV[key]}\0".encode())
    path = folder / f"forkserver-{digest.hexdigest()[:16]}.sock"
    return path if len(os.fsencode(path)) < _MAX_SOCKET_PATH else None


def _command(argv: Sequence[str]) -> str | None:
    return next((a for a in argv if not a.startswith("-")), None)


def _switched_off() -> bool:
    return os.environ.get(ENV_SWITCH, "").strip().lower() in {"0", "off", "no", "false"}


def _send(conn: socket.socket, message: dict[str, Any], fds: Sequence[int] = ()) -> None:
    body = json.dumps(message).encode()
    data = len(body).to_bytes(_HEADER, "big") + body
    if fds:
        sent = socket.send_fds(conn, [data], list(fds))
        conn.sendall(data[sent:])
    else:
        conn.sendall(data)


def _receive(conn: socket.socket, max_fds: int = 0) -> tuple[dict[str, Any], list[int]]:
    data, fds, _flags, _addr = socket.recv_fds(conn, 1 << 16, max_fds) if max_fds else (
        conn.recv(1 << 16), [], 0, None)
    while len(data) < _HEADER or len(data) < _HEADER + int.from_bytes(data[:_HEADER], "big"):
        more = conn.recv(1 << 16)
        if not more:
            raise ConnectionError("the connection closed inside a message")
        data += more
    return json.loads(data[_HEADER:_HEADER + int.from_bytes(data[:_HEADER], "big")]), fds


def _connect(path: Path) -> socket.socket | None:
    conn = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        conn.connect(str(path))
    except OSError:
        conn.close()
        return None
    return conn


def request(op: str) -> dict[str, Any] | None:
    """Send ``op`` ("status", "stop") to this installation's server; its answer, or None
    when none is running."""
    path = socket_path()
    conn = _connect(path) if path is not None else None
    if conn is None:
        return None
    with conn:
        _send(conn, {"op": op})
        try:
            return _receive(conn)[0]
        except (OSError, ValueError):
            return None


def forward(argv: Sequence[str]) -> int | None:
    """Run ``isistools argv`` in a running server's child and return its exit status;
    None when it is to run here (no server, switched off, or a command never sent)."""
    command = _command(argv)
    if (command is None or command in NOT_FORWARDED or _switched_off()
            or any(a.lower().startswith("-batchlist") for a in argv)):
        return None
    path = socket_path()
    conn = _connect(path) if path is not None else None
    if conn is None:
        return None
    with conn:
        streams = {name: getattr(getattr(sys, name), "encoding", None) or "utf-8"
                   for name in ("stdin", "stdout", "stderr")}
        umask = os.umask(0)
        os.umask(umask)
        child: list[int] = []  # its pid, once the server has said it
        pending: list[int] = []  # signals that came before it

        def relay(signum: int, _frame: Any) -> None:
            if child:
                _kill(child[0], signum)
            else:
                pending.append(signum)

        saved = {sig: signal.signal(sig, relay) for sig in _RELAYED}
        try:
            try:
                _send(conn, {"op": "run", "argv": list(argv), "cwd": os.getcwd(),
                             "env": dict(os.environ), "umask": umask, "encodings": streams},
                      fds=(0, 1, 2))
                child.append(_receive(conn)[0]["pid"])
            except (OSError, ValueError, KeyError):
                if pending:  # interrupted before anything ran
                    return 128 + pending[0]
                return None  # nothing ran: run it here
            for signum in pending:
                _kill(child[0], signum)
            try:
                status = _receive(conn)[0]["status"]
            except (OSError, ValueError, KeyError):
                print("isistools: the forkserver ended before the command did; run it again "
                      f"with {ENV_SWITCH}=0 to run it in its own process", file=sys.stderr)
                return 1
        finally:
            for sig, handler in saved.items():
                signal.signal(sig, handler)
    return status if status >= 0 else 128 - status


def _kill(pid: int, signum: int) -> None:
    try:
        os.kill(pid, signum)
    except ProcessLookupError:
        pass


def _preload() -> int:
    """Import what commands use and load every kernel numba has cached for this machine;
    the number of kernel specialisations loaded."""
    import importlib
    import pkgutil

    from ..warmup import all_kernels

    # Every module of the engine (a job imports its stages, its instrument's driver and
    # its writer as it needs them) and the libraries they import inside functions.
    names = [m.name for m in pkgutil.walk_packages([str(_PACKAGE)], "csm2map_core.")
             if not m.name.endswith(".__main__")]  # that one runs isistools
    for name in (*names, *_LIBRARIES):
        try:
            importlib.import_module(name)
        except ImportError as exc:  # an optional backend (csmapi) or library
            log.info("forkserver: %s not imported (%s)", name, exc)
    import rasterio

    with rasterio.Env():  # GDAL registers its drivers once per process
        pass
    loaded = 0
    for kernel in all_kernels():
        cache_file = getattr(getattr(kernel, "_cache", None), "_cache_file", None)
        if cache_file is None:
            continue
        try:
            index = cache_file._load_index()
            magic = kernel.targetctx.codegen().magic_tuple()
        except Exception:  # noqa: BLE001 - numba's private layout changed: load nothing
            continue
        for key in index:
            if isinstance(key, tuple) and len(key) >= 2 and key[1] == magic:
                kernel.compile(key[0])  # found in the cache: loaded, not compiled
                loaded += 1
    return loaded


def serve(path: Path, command: Callable[[list[str]], int], idle_s: float = DEFAULT_IDLE_S,
          ready: int | None = None) -> None:
    """Listen on ``path`` and fork a child per command, which runs ``command(argv)`` (the
    CLI's ``main``), until ``idle_s`` seconds pass without one, or a "stop" request.
    ``ready``: a file descriptor told "ready" (or the error) once listening, then closed."""
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    stamp = _package_stamp(_PACKAGE)
    try:
        loaded = _preload()
        if path.exists():
            if (probe := _connect(path)) is not None:
                probe.close()
                raise OSError(f"a forkserver is already listening at {path}")
            path.unlink()
        listener.bind(str(path))
        os.chmod(path, 0o600)
        listener.listen(64)
    except BaseException as exc:
        listener.close()
        if ready is not None:
            os.write(ready, f"error: {exc}".encode())
            os.close(ready)
        raise
    gc.collect()
    # The server's objects live as long as any child: frozen, the children's
    # collections never scan them (the job of the threshold cli.run sets in a
    # process of its own) and their pages stay shared.
    gc.freeze()
    wake_r, wake_w = socket.socketpair()
    wake_w.setblocking(False)
    old_wakeup = signal.set_wakeup_fd(wake_w.fileno())
    signal.signal(signal.SIGCHLD, lambda *_: None)  # only to wake the selector
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    jobs: dict[int, socket.socket] = {}
    started, served = time.time(), 0
    sel = selectors.DefaultSelector()
    sel.register(listener, selectors.EVENT_READ)
    sel.register(wake_r, selectors.EVENT_READ)
    log.info("forkserver %d at %s (%d kernel specialisations loaded)", os.getpid(), path,
             loaded)
    if ready is not None:
        os.write(ready, f"ready {os.getpid()} {loaded}".encode())
        os.close(ready)
    last = time.monotonic()
    try:
        while True:
            timeout = None if jobs else max(0.0, idle_s - (time.monotonic() - last))
            if not jobs and timeout == 0.0:
                log.info("forkserver %d: %.0f s without a command, ending", os.getpid(), idle_s)
                break
            if not jobs and _package_stamp(_PACKAGE) != stamp:
                log.info("forkserver %d: the package was edited, ending (its commands go "
                         "to another server now)", os.getpid())
                break
            timeout = None if timeout is None else min(timeout, _RECHECK_S)
            for key, _events in sel.select(timeout):
                if key.fileobj is wake_r:
                    wake_r.recv(4096)
                    continue
                conn, _ = listener.accept()
                if not _same_user(conn):
                    conn.close()
                    continue
                op = _peek_op(conn)
                if op == "run":
                    # Until the child has its own handlers, a signal must not run the
                    # server's (which would end the server's loop in the child).
                    signal.pthread_sigmask(signal.SIG_BLOCK, _CHILD_SIGNALS)
                    pid = os.fork()
                    if pid == 0:
                        try:
                            sel.close()
                            listener.close()
                            wake_r.close()
                            wake_w.close()
                            for other in jobs.values():
                                other.close()
                        finally:
                            _child(conn, command)
                    signal.pthread_sigmask(signal.SIG_UNBLOCK, _CHILD_SIGNALS)
                    jobs[pid] = conn
                    served += 1
                    _try_send(conn, {"pid": pid})
                else:
                    with conn:
                        if op == "status":
                            _try_send(conn, {"pid": os.getpid(), "path": str(path),
                                             "started": started, "served": served,
                                             "running": len(jobs), "kernels": loaded,
                                             "idle_s": idle_s})
                        elif op == "stop":
                            _try_send(conn, {"stopped": os.getpid()})
                            return
            busy = bool(jobs)
            _reap(jobs)
            if busy:  # idle time counts from the end of the last command
                last = time.monotonic()
    except KeyboardInterrupt:  # SIGTERM
        pass
    finally:
        signal.set_wakeup_fd(old_wakeup)
        sel.close()
        listener.close()
        path.unlink(missing_ok=True)
        for conn in jobs.values():
            conn.close()


def _same_user(conn: socket.socket) -> bool:
    """Whether the peer is this user (the folder is private; this checks it again)."""
    try:
        creds = conn.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED,
                                array.array("i", [0, 0, 0]).itemsize * 3)
    except (OSError, AttributeError):
        return False
    _pid, uid, _gid = array.array("i", creds)
    return uid == os.getuid()


def _peek_op(conn: socket.socket) -> str | None:
    """The request's "op", read without taking it (the child reads the whole request
    with its file descriptors)."""
    conn.settimeout(5.0)
    try:
        head = b""
        while len(head) < _HEADER + 64:
            more = conn.recv(_HEADER + 64, socket.MSG_PEEK)
            if len(more) == len(head):
                break
            head = more
        body = head[_HEADER:].decode(errors="replace")
    except OSError:
        return None
    finally:
        conn.settimeout(None)
    for op in ("run", "status", "stop"):
        if body.startswith(f'{{"op": "{op}"'):
            return op
    return None


def _try_send(conn: socket.socket, message: dict[str, Any]) -> None:
    try:
        _send(conn, message)
    except OSError:
        pass


def _reap(jobs: dict[int, socket.socket]) -> None:
    """Tell each finished child's caller its exit status."""
    while jobs:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        conn = jobs.pop(pid, None)
        if conn is not None:
            _try_send(conn, {"status": os.waitstatus_to_exitcode(status)})
            conn.close()


def _child(conn: socket.socket, command: Callable[[list[str]], int]) -> NoReturn:
    """In the forked child: take on the caller's streams, folder and environment, run
    the command, exit with its status."""
    code = 1
    try:
        # Signals are blocked since the fork. A Ctrl-C during the set-up is taken when
        # the command starts, which says so.
        for sig in (signal.SIGCHLD, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT):
            signal.signal(sig, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _CHILD_SIGNALS - {signal.SIGINT})
        signal.set_wakeup_fd(-1)
        message, fds = _receive(conn, max_fds=3)
        conn.close()
        for target, fd in enumerate(fds):
            os.dup2(fd, target)
            os.close(fd)
        _reopen_streams(message["encodings"])
        os.chdir(message["cwd"])
        os.environ.clear()
        os.environ.update(message["env"])
        os.umask(message["umask"])
        sys.argv = ["isistools", *message["argv"]]
        root = logging.getLogger()
        for handler in root.handlers[:]:  # the server's log file: main() sets its own
            root.removeHandler(handler)
        from .ending import exit_now

        try:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
            code = command(message["argv"])
        except SystemExit as exc:  # argparse: --help, a wrong option
            code = exc.code if isinstance(exc.code, int) else int(exc.code is not None)
        except KeyboardInterrupt:  # before main() took it over
            print(f"isistools {_command(message['argv'])}: interrupted", file=sys.stderr)
            code = 130
        exit_now(code)
    except BaseException:  # a child never returns into the server's loop
        logging.getLogger(__name__).exception("forkserver child failed")
    os._exit(code)


def _reopen_streams(encodings: dict[str, str]) -> None:
    """Python's standard streams over the caller's descriptors (0, 1, 2), buffered as
    Python would buffer them in the caller's process."""
    for fd, name, mode in ((0, "stdin", "r"), (1, "stdout", "w"), (2, "stderr", "w")):
        tty = os.isatty(fd)
        raw = io.FileIO(fd, mode, closefd=False)
        buffered: Any = io.BufferedReader(raw) if mode == "r" else io.BufferedWriter(raw)
        stream = io.TextIOWrapper(buffered, encoding=encodings.get(name, "utf-8"),
                                  errors="backslashreplace" if fd == 2 else "strict",
                                  line_buffering=tty or fd == 2, write_through=fd == 2)
        setattr(sys, name, stream)
        setattr(sys, f"__{name}__", stream)
