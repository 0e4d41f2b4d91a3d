"""ISIS's batch options on ``isistools csm2map``: ``-batchlist``, ``-errlist``, ``-onerror``.

They mean what ISIS's UserInterface makes of them (ISIS's "Command Line Usage",
reserved parameters):

* a reserved parameter starts with one ``-``, takes its value after ``=``, is
  case-insensitive and may be abbreviated while unique among ISIS's reserved names
  (``-batch=``, ``-e=``, ``-o=``);
* ``-batchlist=FILE``: each line of FILE is split into columns at spaces, tabs or
  commas (a comma with spaces around it is one separator, so ``a,,b`` has an empty
  middle column), quotes are removed, and every line must have as many columns as the
  first; ``$1`` ... ``$9`` in the value of any parameter stand for that column (a ``$``
  before anything else stays). Blank lines and lines starting with ``#`` are skipped;
* ``-errlist=FILE``: FILE receives the lines that did not give a product (a failure,
  and with ``-onerror=abort`` every line not run), so that ``-batchlist=FILE`` runs
  just those again; an older FILE is removed first;
* ``-onerror=abort`` (the default) stops the batch at the first failure, ``continue``
  goes on; ``-errlist`` and ``-onerror=continue`` need ``-batchlist``.

An ISIS-style batch is run as ``isistools csm2map-batch`` runs its cubes, on
dask.distributed; this module turns the call into that command's arguments.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

from ..errors import OptionError

__all__ = ["batch_argv", "read_batchlist", "substitute"]

#: ISIS's reserved parameters (UserInterface::loadCommandLine): abbreviations resolve
#: among all of them, though only the three batch options mean anything here.
_RESERVED = ("-GUI", "-NOGUI", "-BATCHLIST", "-LAST", "-RESTORE", "-WEBHELP", "-HELP",
             "-ERRLIST", "-ONERROR", "-SAVE", "-INFO", "-PREFERENCE", "-LOG", "-VERBOSE",
             "-PID")
_BATCH = ("-BATCHLIST", "-ERRLIST", "-ONERROR")
_RESERVED_TOKEN = re.compile(r"^(-[A-Za-z]+)=(.*)$", re.DOTALL)
#: csm2map-batch options that an ISIS-style call may carry (they are not csm2map's).
_ENGINE_VALUED = ("--scheduler", "--workers", "--report")
_ENGINE_FLAGS = ("--overwrite",)
_COLUMN = re.compile(r"\$(\d)")


def _resolve(name: str) -> str | None:
    """The reserved parameter ``name`` abbreviates, when it is one of the batch options."""
    upper = name.upper()
    full: str | None
    if upper in _RESERVED:
        full = upper
    else:
        matches = [r for r in _RESERVED if r.startswith(upper)]
        full = matches[0] if len(matches) == 1 else None
    return full if full in _BATCH else None


def batch_argv(argv: Sequence[str]) -> list[str] | None:
    """The ``csm2map-batch`` arguments of an ISIS-style ``csm2map`` batch call, or None
    when ``argv`` has no ``-batchlist``. The parameters (``$1`` and all) go unparsed to
    ``--template``, to be completed line by line."""
    reserved: dict[str, str] = {}
    engine: list[str] = []
    template: list[str] = []
    tokens = iter(argv)
    for token in tokens:
        match = _RESERVED_TOKEN.match(token)
        name = _resolve(match.group(1)) if match else None
        if match and name:
            reserved[name] = match.group(2)
        elif token in _ENGINE_VALUED:
            engine += [token, next(tokens, "")]
        elif token.startswith(tuple(f"{o}=" for o in _ENGINE_VALUED)) or token in _ENGINE_FLAGS:
            engine.append(token)
        else:
            template.append(token)
    on_error = reserved.get("-ONERROR", "abort").strip().lower()
    if on_error not in ("abort", "continue"):
        raise OptionError(f"[{reserved['-ONERROR']}] is an invalid value for -ONERROR, "
                          "options are ABORT or CONTINUE")
    if "-ERRLIST" in reserved and not reserved["-ERRLIST"].strip():
        raise OptionError("-ERRLIST expects a file name")
    if "-BATCHLIST" not in reserved:
        if "-ERRLIST" in reserved or on_error == "continue":
            raise OptionError("-ERRLIST and -ONERROR=continue cannot be used without the "
                              "-BATCHLIST option")
        return None
    out = ["--batchlist", reserved["-BATCHLIST"], "--on-error", on_error, *engine]
    if "-ERRLIST" in reserved:
        out += ["--errlist", reserved["-ERRLIST"]]
    if any(t in ("-q", "--quiet") for t in template):
        out.append("--quiet")
    return out + [f"--template={t}" for t in template]


def read_batchlist(path: str | Path) -> list[list[str]]:
    """The columns of each line of an ISIS batchlist (see the module's docstring)."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise OptionError(f"The batchlist file [{path}] could not be opened "
                          f"({getattr(exc, 'strerror', None) or exc})") from None
    rows: list[list[str]] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = " ".join(raw.replace("\t", " ").split())
        if not line or line.startswith("#"):
            continue
        line = line.replace(" ,", ",").replace(", ", ",").replace(" ", ",")
        columns = [re.sub(r"[\"']", "", c) for c in line.split(",")]
        if rows and len(columns) != len(rows[0]):
            raise OptionError(f"{path} line {number}: {len(columns)} columns, the first line "
                              f"has {len(rows[0])}; the number of columns must be constant "
                              "in a batchlist")
        rows.append(columns)
    if not rows:
        raise OptionError(f"The list file [{path}] does not contain any data")
    return rows


def substitute(value: str, columns: Sequence[str]) -> str:
    """``value`` with ``$1`` ... ``$9`` replaced by those columns of a batchlist line."""

    def column(match: re.Match[str]) -> str:
        n = int(match.group(1))
        if not 1 <= n <= len(columns):
            raise OptionError(f"{value}: ${n}, but the batchlist has {len(columns)} "
                              f"column(s) ($1 to ${len(columns)})")
        return columns[n - 1]

    return _COLUMN.sub(column, value)
