"""NAIF text kernels: parse ``\\begindata`` sections and find the kernels a cube names.

Older cubes (ISIS 3.1) carry no ``NaifKeywords`` object, so the camera constants
(focal length, pixel pitch, distortion, body radii) come from the text kernels that
the cube's ``Kernels`` group names, e.g. ``$galileo/kernels/iak/ssiAddendum003.ti``.
Those paths are resolved under ``$ISISDATA`` (``$base`` -> ``$ISISDATA/base``,
``$galileo`` -> ``$ISISDATA/galileo``). A kernel given explicitly (the CLI's
``--kernel FILE``) replaces the kernel the label names for the same kind of
quantities (an instrument addendum replaces the addendum, a PCK the PCK), so the
label's file need not exist then.

Only text kernels are read; binary kernels (SPK, CK, binary PCK) are never needed
because the cube's SPICE tables already hold what they would give.
"""

from __future__ import annotations

import logging
import os
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import KernelError
from .isisdata import resolve_isis_path

__all__ = [
    "parse_text_kernel",
    "read_text_kernel",
    "resolve_kernel_path",
    "kernel_kind",
    "KernelPool",
    "build_kernel_pool",
]

log = logging.getLogger(__name__)

#: Kernels-group keywords that may name text kernels holding constants we use.
TEXT_KERNEL_KEYWORDS = ("InstrumentAddendum", "Instrument", "TargetAttitudeShape", "Frame")

_TEXT_SUFFIXES = {".ti", ".tpc", ".tf", ".tsc", ".tls", ".tm", ".txt"}

_TOKEN = re.compile(
    r"""\s*(?:
        (?P<str>'(?:[^']|'')*')
      | (?P<lp>\()
      | (?P<rp>\))
      | (?P<comma>,)
      | (?P<pluseq>\+=)
      | (?P<eq>=)
      | (?P<atom>[^\s=(),']+)
    )""",
    re.VERBOSE,
)
_INT = re.compile(r"[+-]?\d+$")
_FLOAT = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eEdD][+-]?\d+)?$")


def _data_sections(text: str) -> str:
    """Concatenate the ``\\begindata`` ... ``\\begintext`` sections of a kernel."""
    out: list[str] = []
    in_data = False
    for line in text.splitlines():
        marker = line.strip().lower()
        if marker == "\\begindata":
            in_data = True
            continue
        if marker == "\\begintext":
            in_data = False
            continue
        if in_data:
            out.append(line)
    return "\n".join(out)


def _value(token: str, kind: str) -> Any:
    if kind == "str":
        return token[1:-1].replace("''", "'")
    if _INT.match(token):
        return int(token)
    if _FLOAT.match(token):
        return float(token.replace("D", "E").replace("d", "e"))
    return token  # @-dates and anything else stay text


def parse_text_kernel(text: str, source: str = "<text>") -> dict[str, Any]:
    """Parse the data sections of a NAIF text kernel into ``{name: value}``.

    A bare value gives a scalar, a parenthesised list gives a list; ``+=`` appends
    (and always gives a list). Numbers with Fortran ``D`` exponents become floats,
    quoted strings lose their quotes (``''`` -> ``'``), ``@`` dates stay strings.
    Raises :class:`KernelError` when the data cannot be parsed.
    """
    data = _data_sections(text)
    tokens: list[tuple[str, str]] = []
    pos = 0
    while pos < len(data):
        m = _TOKEN.match(data, pos)
        if m is None:
            if data[pos:].strip() == "":
                break
            raise KernelError(
                f"{source}: cannot parse text kernel data near {data[pos:pos + 30]!r}; "
                "check the file is a NAIF text kernel"
            )
        pos = m.end()
        kind = m.lastgroup
        assert kind is not None
        tokens.append((kind, m.group(kind)))

    result: dict[str, Any] = {}
    i = 0
    n = len(tokens)
    while i < n:
        kind, name = tokens[i]
        if kind != "atom":
            raise KernelError(f"{source}: expected a variable name, found {name!r}")
        i += 1
        append = False
        if name.endswith("+") and i < n and tokens[i][0] == "eq":
            name, append = name[:-1], True
            i += 1
        elif i < n and tokens[i][0] in ("eq", "pluseq"):
            append = tokens[i][0] == "pluseq"
            i += 1
        else:
            raise KernelError(f"{source}: variable {name} has no '=' after it")
        if i >= n:
            raise KernelError(f"{source}: variable {name} has no value")
        values: list[Any]
        if tokens[i][0] == "lp":
            i += 1
            values = []
            while i < n and tokens[i][0] != "rp":
                tk, tv = tokens[i]
                if tk in ("atom", "str"):
                    values.append(_value(tv, tk))
                elif tk != "comma":
                    raise KernelError(f"{source}: unexpected {tv!r} in the value of {name}")
                i += 1
            if i >= n:
                raise KernelError(f"{source}: the value of {name} has no closing ')'")
            i += 1
            value: Any = values
        else:
            tk, tv = tokens[i]
            if tk not in ("atom", "str"):
                raise KernelError(f"{source}: unexpected {tv!r} as the value of {name}")
            value = _value(tv, tk)
            i += 1
        if append:
            old = result.get(name, [])
            old = old if isinstance(old, list) else [old]
            result[name] = old + (value if isinstance(value, list) else [value])
        else:
            result[name] = value
    return result


def read_text_kernel(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read and parse a text kernel file; :class:`KernelError` if it is unreadable."""
    p = Path(path)
    try:
        text = p.read_text(encoding="latin-1")
    except OSError as exc:
        raise KernelError(
            f"{p}: cannot read kernel ({exc.strerror or exc}); check the path given to --kernel"
        ) from exc
    return parse_text_kernel(text, source=str(p))


def resolve_kernel_path(spec: str) -> Path | None:
    """Turn a Kernels-group entry such as ``$base/kernels/pck/pck00008.tpc`` into a file.

    ``$name`` resolves under ``$ISISDATA/name`` (see :mod:`csm2map_core.isd.isisdata`);
    ISIS version wildcards (``?``) pick the highest version present. Returns ``None``
    when the file is not found (or no ``$ISISDATA`` is set).
    """
    spec = spec.strip()
    head, _, name = spec.rpartition("/")
    if "?" not in name:
        path = resolve_isis_path(spec)
        return path if path is not None and path.is_file() else None
    folder = resolve_isis_path(head) if head else Path(".")
    if folder is None or not folder.is_dir():
        return None
    matches = sorted(p for p in folder.glob(name) if p.is_file())
    return matches[-1] if matches else None


def kernel_kind(path_or_spec: str | os.PathLike[str], keyword: str | None = None) -> str:
    """Classify a text kernel by what it provides: ``ik``, ``iak``, ``pck``, ``fk`` ...

    The label keyword decides when given; otherwise the file's suffix and name do
    (``.ti`` files named ``*addendum*`` or kept in an ``iak`` folder are addenda).
    """
    if keyword is not None:
        return {
            "InstrumentAddendum": "iak",
            "Instrument": "ik",
            "TargetAttitudeShape": "pck",
            "Frame": "fk",
        }.get(keyword, keyword.lower())
    p = Path(os.fspath(path_or_spec))
    suffix = p.suffix.lower()
    if suffix == ".ti":
        lowered = p.name.lower()
        return "iak" if ("addendum" in lowered or p.parent.name.lower() == "iak") else "ik"
    return {".tpc": "pck", ".tf": "fk", ".tsc": "sclk", ".tls": "lsk"}.get(suffix, "other")


@dataclass
class KernelPool:
    """Constants from NaifKeywords and text kernels, with where each came from.

    ``values`` maps NAIF variable names to values; ``missing`` maps a kernel kind to
    the label entry that could not be found, so that a failed lookup can say which
    file would have provided the key and how to supply it.
    """

    values: dict[str, Any] = field(default_factory=dict)
    sources: dict[str, str] = field(default_factory=dict)
    missing: dict[str, str] = field(default_factory=dict)
    cube: str = ""

    def __contains__(self, key: str) -> bool:
        return key in self.values

    def get(self, key: str, default: Any = None) -> Any:
        """Value of ``key`` or ``default``."""
        return self.values.get(key, default)

    def require(self, key: str) -> Any:
        """Value of ``key``; :class:`KernelError` naming the kernel to supply if absent."""
        if key in self.values:
            return self.values[key]
        kinds = ("pck",) if key.startswith("BODY") else ("iak", "ik")
        for kind in kinds:
            if kind in self.missing:
                raise KernelError(
                    f"{self.cube}: {key} is needed but the kernel the label names, "
                    f"{self.missing[kind]}, was not found under $ISISDATA; pass the file "
                    "with --kernel FILE (kernels=[...]) or set $ISISDATA"
                )
        what = "a PCK" if key.startswith("BODY") else "an instrument kernel or addendum"
        raise KernelError(
            f"{self.cube}: {key} is in neither the cube's NaifKeywords nor its kernels; "
            f"pass {what} that defines it with --kernel FILE (kernels=[...])"
        )

    def require_float(self, key: str) -> float:
        """``require(key)`` as a float (first element of a one-element list)."""
        value = self.require(key)
        if isinstance(value, list):
            if len(value) != 1:
                raise KernelError(f"{self.cube}: {key} holds {len(value)} values, expected 1")
            value = value[0]
        try:
            return float(value)
        except (TypeError, ValueError) as exc:
            raise KernelError(f"{self.cube}: {key} = {value!r} is not a number") from exc

    def require_list(self, key: str, size: int | None = None) -> list[float]:
        """``require(key)`` as a list of floats, optionally of a given length."""
        value = self.require(key)
        values = value if isinstance(value, list) else [value]
        try:
            out = [float(v) for v in values]
        except (TypeError, ValueError) as exc:
            raise KernelError(f"{self.cube}: {key} = {value!r} is not a list of numbers") from exc
        if size is not None and len(out) != size:
            raise KernelError(f"{self.cube}: {key} holds {len(out)} values, expected {size}")
        return out


def _label_entries(kernels_group: Mapping[str, Any] | None) -> list[tuple[str, str]]:
    """(keyword, spec) for every text kernel the Kernels group names."""
    out: list[tuple[str, str]] = []
    if not kernels_group:
        return out
    for keyword in TEXT_KERNEL_KEYWORDS:
        value = kernels_group.get(keyword)
        if value is None:
            continue
        for spec in value if isinstance(value, list | tuple) else [value]:
            spec = str(spec).strip()
            if not spec or spec.lower() in ("null", "table", "nadir"):
                continue
            if Path(spec).suffix.lower() not in _TEXT_SUFFIXES:
                continue  # binary PCK and the like: the cube's tables replace them
            out.append((keyword, spec))
    return out


def build_kernel_pool(
    naif_keywords: Mapping[str, Any] | None,
    kernels_group: Mapping[str, Any] | None,
    kernels: Iterable[str | os.PathLike[str]] | None = None,
    *,
    cube: str = "",
) -> KernelPool:
    """Collect the constants for one cube.

    Order of precedence (later wins): the text kernels the label names (only read
    when the cube has no NaifKeywords), the cube's NaifKeywords, then the explicit
    ``kernels``. An explicit kernel of a kind (``iak``, ``pck`` ...) stops the
    label's kernel of that kind from being looked up at all. Missing label kernels
    are not an error here; :meth:`KernelPool.require` reports them when a constant
    they would hold is needed.
    """
    pool = KernelPool(cube=cube)
    explicit = [Path(os.fspath(k)) for k in (kernels or [])]
    explicit_kinds = {kernel_kind(p) for p in explicit}

    if not naif_keywords:
        for keyword, spec in _label_entries(kernels_group):
            kind = kernel_kind(spec, keyword)
            if kind in explicit_kinds:
                log.info("%s: %s %s replaced by an explicit kernel", cube, keyword, spec)
                continue
            path = resolve_kernel_path(spec)
            if path is None:
                pool.missing.setdefault(kind, spec)
                log.info("%s: kernel %s not found", cube, spec)
                continue
            for key, value in read_text_kernel(path).items():
                pool.values[key] = value
                pool.sources[key] = str(path)
    else:
        for key, value in naif_keywords.items():
            pool.values[str(key)] = value
            pool.sources[str(key)] = "NaifKeywords"

    for path in explicit:
        for key, value in read_text_kernel(path).items():
            pool.values[key] = value
            pool.sources[key] = str(path)
    return pool
