"""ISIS labels: read only the label bytes, parse them, write them back (with pvl).

An attached ISIS label is PVL text at the start of the cube, ending with a top-level
``End`` line; pixels and blobs follow at the byte offsets the label names (1-based
``StartByte``). A detached label is the same text in its own file, with ``^Core`` (or
``^Table``, ``^History`` ...) naming the file that holds the data.

We never read past the label's ``End``: the file is scanned in chunks until that line.
Dates and times stay strings (ISIS keeps them as text and pvl's date guessing costs most
of the parse time); ``#`` comment lines, which ISIS writes and pvl rejects, are blanked.
"""

from __future__ import annotations

import datetime
import logging
import math
import re
from collections.abc import Mapping
from functools import cache
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import LabelError
from .label_values import (
    LabelGroup,
    LabelModule,
    LabelObject,
    Quantity,
    from_pvl,
)

__all__ = [
    "read_label",
    "parse_label",
    "find_key",
    "get_object",
    "plain",
    "require_int",
    "require_float",
    "require_str",
    "data_location",
    "format_label",
    "is_object",
    "MAX_LABEL_BYTES",
]

log = logging.getLogger(__name__)

#: A label longer than this is refused (ISIS labels are tens of kilobytes).
MAX_LABEL_BYTES = 64 * 1024 * 1024
_CHUNK = 65536
# The top-level End: alone on its line (End_Object / End_Group never match).
_END_RE = re.compile(rb"(?mi)^[ \t]*END(?=[ \t]*(?:\r?\n|\r|\x00|$))")
_COMMENT_RE = re.compile(r"(?m)^[ \t]*#.*$")
# Whole-line C comments (PDS-style labels ISIS imports keep them, e.g. JunoCam's).
_C_COMMENT_RE = re.compile(r"(?ms)^[ \t]*/\*.*?\*/[ \t\r]*$")


@cache
def _pvl_parser() -> Any:
    """pvl's lenient (Omni) parser as ISIS labels need it, made on first use.

    ISIS's own grammar: without it pvl's decoder takes ODL's, where '+' is reserved and
    ISIS's unquoted ``INS-236820_LIGHTTIME_CORRECTION = LT+S`` does not parse. Dates and
    times stay strings (ISIS keeps them as text). pvl's error recovery (meant for blank
    values) turns the previous value into a token and re-parses; on damaged labels it
    ran for minutes, so it is off: blank values are filled with ``""`` before parsing
    instead (:func:`_check_statements`).
    """
    from pvl.decoder import OmniDecoder
    from pvl.grammar import OmniGrammar
    from pvl.parser import OmniParser

    class Decoder(OmniDecoder):
        def decode_datetime(self, value: str) -> Any:
            raise ValueError(value)

    class Parser(OmniParser):
        def parse_module_post_hook(self, module: Any, tokens: Any) -> Any:
            raise ValueError("no recovery")

    grammar = OmniGrammar()
    return Parser(grammar=grammar, decoder=Decoder(grammar=grammar))


def _read_label_bytes(path: Path) -> bytes:
    """The bytes of ``path`` up to and including the top-level ``End`` line."""
    buf = bytearray()
    try:
        with open(path, "rb") as f:
            while True:
                chunk = f.read(_CHUNK)
                scan_from = max(0, len(buf) - 8)  # an End split across two chunks
                buf += chunk
                m = _END_RE.search(buf, scan_from)
                # an End at the very end of the buffer may continue ("End_Object")
                if m is not None and (m.end() < len(buf) or not chunk):
                    return bytes(buf[: m.end()]) + b"\n"
                nul = buf.find(b"\x00", scan_from)
                if nul >= 0:
                    raise LabelError(
                        f"{path}: not an ISIS label (binary data at byte {nul} before any "
                        "top-level End); give an ISIS cube or detached .lbl"
                    )
                if not chunk:
                    raise LabelError(
                        f"{path}: no top-level End in the label ({len(buf)} bytes read); "
                        "the file is not an ISIS cube or its label is cut short"
                    )
                if len(buf) > MAX_LABEL_BYTES:
                    raise LabelError(
                        f"{path}: no top-level End in the first {MAX_LABEL_BYTES} bytes; "
                        "not an ISIS label"
                    )
    except OSError as exc:
        if isinstance(exc, LabelError):
            raise
        raise LabelError(f"{path}: cannot read the label ({exc.strerror or exc}); "
                         "check the path and permissions") from exc


_AGG_RE = re.compile(r"(?i)(begin_)?(object|group)\s*=\s*$")
_STMT_RE = re.compile(r"[^\s=]+\s*(=|$)")


def _check_statements(text: str, source: Any) -> str:
    """Check the statement structure before pvl sees it; fill blank values with "".

    A statement is ``name = value`` (one ``=`` outside quotes) or a bare ``End...``
    line; lines continuing a list or a quoted string hold no ``=`` of their own. pvl's
    own recovery from a stray ``=`` or a blank value could run for minutes on damaged
    labels, so we reject the first and rewrite the second (``A =`` -> ``A = ""``).
    """
    depth = 0
    quoted = False
    out = []
    for number, line in enumerate(text.splitlines(), 1):
        stripped = line.strip()
        statement = depth == 0 and not quoted
        if stripped and statement and (not _STMT_RE.match(stripped)
                                       or _AGG_RE.match(stripped)):
            raise LabelError(f"{source}: label line {number} ({stripped[:40]!r}) is not a "
                             "PVL statement; the label is damaged")
        equals = 0
        for ch in line:
            if ch == '"':
                quoted = not quoted
            elif quoted:
                continue
            elif ch == "=":
                equals += 1
            elif ch in "({":
                depth += 1
            elif ch in ")}":
                depth = max(0, depth - 1)
        if equals > (1 if statement else 0):
            raise LabelError(f"{source}: label line {number} ({stripped[:40]!r}) has a "
                             "stray '='; the label is damaged")
        out.append(line + ' ""' if statement and stripped.endswith("=") else line)
    return "\n".join(out) + "\n"


# ------------------------------------------------------------------ the fast parser
#
# pvl's lexer and parser work character by character in Python: 0.1 s for a 300-line
# label (Galileo 5165r), most of a small job's set-up. ISIS labels use a small part of
# PVL, which one regular expression tokenises; whatever falls outside it (comments
# between values, reserved characters, dashes at line ends, sets of sequences ...) is
# left to pvl, so the result is always pvl's own (tests/test_label_parser.py compares
# the two on every label of the test data).

_TOKEN_RE = re.compile(r"""
    (?P<space>\s+)
  | "(?P<dq>[^"]*)"
  | '(?P<sq>[^']*)'
  | <(?P<units>[^<>"']*)>
  | (?P<punct>[=(){},])
  | (?P<word>[^\s=(){},<>"']+)
""", re.VERBOSE)
#: Characters pvl's grammar reserves that the fast parser does not handle itself.
_PVL_RESERVED = frozenset("&[]!#%;~|\x00")
_RADIX_RE = re.compile(r"(?P<sign>[+-]?)(?:(?P<b>2)#(?P<bd>[01]+)|(?P<o>8)#(?P<od>[0-7]+)"
                       r"|(?P<h>16)#(?P<hd>[0-9A-Fa-f]+))#")
_AGGREGATIONS = {"object": LabelObject, "begin_object": LabelObject, "group": LabelGroup,
                 "begin_group": LabelGroup}
_ENDS = {"end_object": LabelObject, "end_group": LabelGroup}
_KEYWORDS = frozenset([*_AGGREGATIONS, *_ENDS, "end"])
_WHITESPACE_RE = re.compile(r"[ \t\n\r\v\f]+")
_DASH_RE = re.compile(r"-[\n\r\v\f][ \t\n\r\v\f]*")


class _Unsupported(Exception):
    """The label uses PVL the fast parser leaves to pvl."""


def _quoted(text: str) -> str:
    # pvl's Omni decoding of a quoted string: a dash at a line end joins the lines, and
    # every run of whitespace becomes one space, none at the ends
    if "-" in text:
        text = _DASH_RE.sub("", text)
    return _WHITESPACE_RE.sub(" ", text.strip(" \t\n\r\v\f"))


def _simple(word: str) -> Any:
    """A bare value as pvl decodes it (dates and times stay text)."""
    folded = word.casefold()
    if folded == "null":
        return None
    if folded == "true":
        return True
    if folded == "false":
        return False
    if "#" in word:
        m = _RADIX_RE.fullmatch(word)
        if m is None:
            raise _Unsupported(word)
        radix = m["b"] or m["o"] or m["h"]
        return int(m["sign"] + (m["bd"] or m["od"] or m["hd"]), int(radix))
    try:
        return int(word, 10)
    except ValueError:
        pass
    try:
        return float(word)
    except ValueError:
        pass
    if (folded in _KEYWORDS or word.endswith("-") or "/*" in word or "*/" in word
            or not _PVL_RESERVED.isdisjoint(word)):
        raise _Unsupported(word)
    return word


class _Tokens:
    """The label's tokens (kind, text), whitespace dropped."""

    def __init__(self, text: str) -> None:
        self.items: list[tuple[str | None, str]] = []
        end = 0
        joining = False  # the last word ended with a dash at the end of its line
        for m in _TOKEN_RE.finditer(text):
            if m.start() != end:  # a character no token takes (a lone quote or '<')
                raise _Unsupported(text[end:m.start()])
            end = m.end()
            kind = m.lastgroup or "space"
            if kind == "space":
                last = self.items[-1] if self.items else (None, "")
                joining = (last[0] == "word" and last[1].endswith("-")
                           and m.group()[0] in "\n\r\v\f")
                continue
            if joining:
                # pvl's line continuation: the dash, the line end and the next line's
                # indent go, and a word there continues the word before
                joining = False
                word = self.items.pop()[1][:-1]
                if kind == "word":
                    self.items.append((kind, word + m.group(kind)))
                    continue
                self.items.append(("word", word))
            self.items.append((kind, m.group(kind)))
        if end != len(text):
            raise _Unsupported(text[end:end + 20])
        self.pos = 0

    def peek(self) -> tuple[str | None, str]:
        return self.items[self.pos] if self.pos < len(self.items) else (None, "")

    def take(self) -> tuple[str | None, str]:
        item = self.peek()
        self.pos += 1
        return item


def _value(tokens: _Tokens) -> Any:
    kind, text = tokens.take()
    if kind == "dq" or kind == "sq":
        value: Any = _quoted(text)
    elif kind == "word":
        value = _simple(text)
    elif kind == "punct" and text in "({":
        close = ")" if text == "(" else "}"
        items = []
        if tokens.peek() == ("punct", close):
            tokens.take()
        else:
            while True:
                items.append(_value(tokens))
                kind, sep = tokens.take()
                if kind != "punct" or sep not in ("," + close):
                    raise _Unsupported("sequence")
                if sep == close:
                    break
        value = items if close == ")" else frozenset(items)
    else:
        raise _Unsupported(text)
    if tokens.peek()[0] == "units":
        value = Quantity(value, tokens.take()[1].strip(" \t\n\r\v\f"))
    return value


def _fast_parse(text: str) -> LabelModule:
    """The label as pvl would parse it, or :class:`_Unsupported`."""
    tokens = _Tokens(text)
    module = LabelModule()
    open_blocks: list[tuple[Any, str]] = [(module, "")]  # (container, its name)
    while True:
        kind, key = tokens.take()
        if kind is None and len(open_blocks) == 1:
            return module  # no top-level End (map files): pvl ends at the text's end
        if kind != "word":
            raise _Unsupported(key or "an aggregation left open")
        folded = key.casefold()
        if folded == "end":
            if len(open_blocks) != 1 or tokens.peek()[0] is not None:
                raise _Unsupported("End inside an aggregation or text after it")
            return module
        if folded in _ENDS:
            block, name = open_blocks.pop()
            if not isinstance(block, _ENDS[folded]):
                raise _Unsupported(key)
            if tokens.peek() == ("punct", "="):
                tokens.take()
                if tokens.take() != ("word", name):
                    raise _Unsupported(f"{key} of {name}")
            continue
        if tokens.take() != ("punct", "="):
            raise _Unsupported(f"{key} without =")
        if folded in _AGGREGATIONS:
            kind, name = tokens.take()
            if kind != "word" or name.casefold() in _KEYWORDS:
                raise _Unsupported(name)
            block = _AGGREGATIONS[folded]()
            open_blocks[-1][0].append(name, block)
            open_blocks.append((block, name))
            continue
        open_blocks[-1][0].append(key, _value(tokens))


def parse_label(text: str, source: str | PathLike[str] = "<label>") -> LabelModule:
    """Parse ISIS label text as pvl does; :class:`LabelError` naming ``source`` if not PVL."""
    text = _C_COMMENT_RE.sub(lambda m: "\n" * m.group().count("\n"), text)
    cleaned = _check_statements(_COMMENT_RE.sub("", text), source)
    try:
        return _fast_parse(cleaned)
    except (_Unsupported, ValueError, OverflowError):
        log.debug("%s: label parsed by pvl", source)
    return _pvl_parse(cleaned, source)


def _pvl_parse(cleaned: str, source: str | PathLike[str]) -> LabelModule:
    import pvl

    try:
        module = pvl.loads(cleaned, parser=_pvl_parser())
    except Exception as exc:  # pvl raises many kinds on bad input; all mean "not PVL"
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise LabelError(f"{source}: label is not valid PVL ({msg[:200]}); "
                         "the file is not an ISIS cube or its label is damaged") from exc
    if not isinstance(module, Mapping):
        raise LabelError(f"{source}: label did not parse to a PVL module")
    return from_pvl(module)


def read_label(path: str | PathLike[str]) -> tuple[LabelModule, str]:
    """Read and parse the label of an ISIS cube or detached label file.

    Returns ``(module, text)``: the parsed pvl module and the label text (up to the
    top-level ``End``). Only the label bytes are read.
    """
    p = Path(path)
    raw = _read_label_bytes(p)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    return parse_label(text, p), text


def find_key(container: Mapping[str, Any], key: str) -> str | None:
    """The key of ``container`` equal to ``key``, ignoring case as ISIS does; or None."""
    if key in container:
        return key
    low = key.lower()
    for k in container.keys():  # pvl mappings iterate as (key, value) pairs
        if isinstance(k, str) and k.lower() == low:
            return k
    return None


def get_object(container: Mapping[str, Any], key: str) -> Mapping[str, Any] | None:
    """The PVL object/group ``key`` of ``container`` (case-insensitive), or None."""
    k = find_key(container, key)
    if k is None:
        return None
    value = container[k]
    return value if isinstance(value, Mapping) else None


def plain(value: Any) -> Any:
    """A pvl value as plain Python: Quantity -> its value, groups -> dicts, lists kept.

    Units are dropped (the full label keeps them); repeated keys keep the first value.
    """
    if isinstance(value, Quantity):
        return plain(value.value)
    if isinstance(value, Mapping):
        out: dict[str, Any] = {}
        for k, v in value.items():
            if k not in out:
                out[k] = plain(v)
        return out
    if isinstance(value, (list, tuple, set, frozenset)):
        return [plain(v) for v in value]
    if isinstance(value, (datetime.date, datetime.time)):
        return value.isoformat()
    return value


def _where(source: Any, where: str, key: str) -> str:
    return f"{source}: {where + ' ' if where else ''}keyword {key}"


def _lookup(container: Mapping[str, Any], key: str, source: Any, where: str) -> Any:
    k = find_key(container, key)
    if k is None:
        raise LabelError(f"{_where(source, where, key)} is missing; the label is incomplete")
    value = container[k]
    return value.value if isinstance(value, Quantity) else value


def require_int(container: Mapping[str, Any], key: str, source: Any, where: str = "",
                minimum: int | None = None, default: int | None = None) -> int:
    """Keyword ``key`` as an int (>= ``minimum``), else :class:`LabelError`."""
    if default is not None and find_key(container, key) is None:
        return default
    value = _lookup(container, key, source, where)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise LabelError(f"{_where(source, where, key)} = {value!r} is not an integer")
    if isinstance(value, float):
        if not value.is_integer():
            raise LabelError(f"{_where(source, where, key)} = {value!r} is not an integer")
        value = int(value)
    if minimum is not None and value < minimum:
        raise LabelError(f"{_where(source, where, key)} = {value} is below {minimum}")
    return int(value)


def require_float(container: Mapping[str, Any], key: str, source: Any, where: str = "",
                  default: float | None = None) -> float:
    """Keyword ``key`` as a finite float, else :class:`LabelError`."""
    if default is not None and find_key(container, key) is None:
        return default
    value = _lookup(container, key, source, where)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise LabelError(f"{_where(source, where, key)} = {value!r} is not a number")
    try:
        number = float(value)
    except OverflowError:
        number = math.inf
    if not math.isfinite(number):
        raise LabelError(f"{_where(source, where, key)} = {value!r} is not finite")
    return number


def require_str(container: Mapping[str, Any], key: str, source: Any, where: str = "",
                choices: tuple[str, ...] | None = None, default: str | None = None) -> str:
    """Keyword ``key`` as a string (one of ``choices``, case-insensitive), else LabelError."""
    if default is not None and find_key(container, key) is None:
        return default
    value = _lookup(container, key, source, where)
    if not isinstance(value, str):
        raise LabelError(f"{_where(source, where, key)} = {value!r} is not text")
    if choices is not None:
        for c in choices:
            if c.lower() == value.lower():
                return c
        raise LabelError(f"{_where(source, where, key)} = {value!r} is not one of "
                         f"{', '.join(choices)}")
    return value


def data_location(obj: Mapping[str, Any], name: str, label_path: Path,
                  where: str = "") -> tuple[Path, int]:
    """Where the data of an object starts: ``(file, 0-based byte offset)``.

    An attached object has ``StartByte`` (1-based) in the label's own file. A detached
    one names its file in ``^<name>`` (``^Core = file`` or ``^Core = (file, start)``),
    relative to the label's folder, with ``StartByte`` inside that file.
    """
    pointer_key = find_key(obj, "^" + name)
    start = require_int(obj, "StartByte", label_path, where, minimum=1, default=1
                        if pointer_key is not None else None)
    if pointer_key is None:
        return label_path, start - 1
    pointer = obj[pointer_key]
    if isinstance(pointer, (list, tuple)) and len(pointer) == 2:
        pointer, start_value = pointer
        start_value = start_value.value if isinstance(start_value, Quantity) else start_value
        if isinstance(start_value, bool) or not isinstance(start_value, int) or start_value < 1:
            raise LabelError(f"{label_path}: {where} ^{name} start {start_value!r} is not a "
                             "1-based byte number")
        start = start_value
    if not isinstance(pointer, str) or not pointer:
        raise LabelError(f"{label_path}: {where} ^{name} = {pointer!r} is not a file name")
    target = Path(pointer)
    if not target.is_absolute():
        target = label_path.parent / target
    return target, start - 1


def _py(value: Any) -> Any:
    """Values ready for pvl's encoder: numpy -> Python, quantities as pvl's."""
    from pvl.collections import Quantity as PvlQuantity

    if isinstance(value, (Quantity, PvlQuantity)):
        return PvlQuantity(_py(value.value), value.units)
    if isinstance(value, np.ndarray):
        return [_py(v) for v in value.tolist()]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (list, tuple)):
        return [_py(v) for v in value]
    return value


def is_object(value: Any) -> bool:
    """True for an ``Object`` aggregation (ours or pvl's); other mappings are groups."""
    if isinstance(value, LabelObject):
        return True
    if isinstance(value, LabelGroup) or not isinstance(value, Mapping):
        return False
    from pvl.collections import PVLObject

    return isinstance(value, PVLObject)


def _to_pvl(mapping: Mapping[str, Any], cls: type) -> Any:
    from pvl.collections import PVLGroup, PVLObject

    items = []
    for k, v in mapping.items():
        if isinstance(v, Mapping):
            items.append((k, _to_pvl(v, PVLObject if is_object(v) else PVLGroup)))
        else:
            items.append((k, _py(v)))
    return cls(items)


_END_AGG_RE = re.compile(r"(?m)^([ \t]*)(End_Group|End_Object) = .*$")


def format_label(module: Mapping[str, Any], width: int = 80) -> str:
    """PVL text of a label in ISIS's style (``End_Object``, final ``End`` + newline).

    Nested plain dicts become groups unless they are objects (:func:`is_object`).
    Floats are written with ``repr`` so that they read back bit for bit. Lines are
    wrapped at ``width`` (pvl wraps inside quoted text too, which changes its spaces:
    give a large width for text whose spaces matter).
    """
    import pvl
    import pvl.encoder

    mod = _to_pvl(module, pvl.PVLModule)
    try:
        text = pvl.dumps(mod, encoder=pvl.encoder.ISISEncoder(width=width))
    except Exception as exc:
        raise LabelError(f"cannot encode label as PVL ({exc})") from exc
    text = _END_AGG_RE.sub(r"\1\2", text)
    text = re.sub(r"(?m)^([ \t]*\S+[ \t]*)=[ \t]*$", r'\1= ""', text)  # empty text
    text = re.sub(r"(?m)^END[ \t]*$", "End", text).rstrip() + "\n"
    return text  # GDAL finds the label's end only as "\nEnd\n"
