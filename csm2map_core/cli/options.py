"""Argument handling shared by the subcommands.

ISIS applications take ``KEY=value`` parameters (case-insensitive keys); our
subcommands accept those beside GNU flags by rewriting each ``key=value`` whose key
the subcommand knows into ``--key value`` before argparse sees it.
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Iterable, Sequence
from typing import NoReturn

from ..errors import OptionError
from ..job.params import parse_yes_no

__all__ = ["OneLineParser", "isis_style_to_flags", "parse_bool"]

_KEY_VALUE = re.compile(r"^([A-Za-z][A-Za-z_]*)=(.*)$", re.DOTALL)


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line: what is wrong, and where to look."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def isis_style_to_flags(
    argv: Sequence[str], keys: Iterable[str], positional: Sequence[str] = ()
) -> tuple[list[str], set[str]]:
    """Rewrite ISIS ``key=value`` tokens into GNU flags.

    ``positional`` names ISIS parameters that are positional arguments here (``from``,
    ``to``); they are moved, in that order, to the front. ``KEY=`` with nothing after
    it is dropped (the parameter keeps its default, as in ISIS). Returns the new argument
    list and the set of ISIS keys that were given (lower case), so that a caller can
    apply cam2map's defaults to an ISIS-style call.
    """
    known = {k.lower() for k in keys} | {p.lower() for p in positional}
    flags: list[str] = []
    slots: dict[str, str] = {}
    seen: set[str] = set()
    for token in argv:
        match = _KEY_VALUE.match(token)
        if match and match.group(1).lower() in known:
            key, value = match.group(1).lower(), match.group(2)
            seen.add(key)
            if not value.strip():
                continue  # ISIS: KEY= with no value leaves the parameter at its default
            if key in positional:
                slots[key] = value
            else:
                flags += [f"--{key.replace('_', '-')}", value]
        else:
            flags.append(token)
    front = [slots[p] for p in positional if p in slots]
    return front + flags, seen


def parse_bool(text: str) -> bool:
    """ISIS booleans: yes/no, true/false, 1/0 (any case), for argparse."""
    try:
        return parse_yes_no(text)
    except OptionError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None

