"""Furnishing NAIF kernels: one process-wide kernel pool, used by one build at a time.

CSPICE keeps every loaded kernel in global state and is not thread-safe, so a build
holds :data:`SPICE_LOCK` from the first ``furnsh`` to the last query and leaves the
pool empty (``kclear``) on the way in and out: kernels of one cube never leak into the
next. Files are furnished in the order given, so later files win where two define the
same constant or overlap in coverage (NAIF's rule). Meta-kernels (``KERNELS_TO_LOAD``)
are handled by CSPICE itself; relative ``PATH_VALUES`` in them are relative to the
current directory, as in every CSPICE program.

The kernels of a label are the ones its Kernels group names, in ISIS's order
(``Spice::init``: TargetPosition, InstrumentPosition, InstrumentPointing, Frame,
TargetAttitudeShape, Instrument, InstrumentAddendum, LeapSecond, SpacecraftClock,
Extra), ``$mission/...`` resolved under ``$ISISDATA``.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

from ...errors import KernelError
from ..isisdata import isisdata_root
from ..naif_kernels import resolve_kernel_path

__all__ = [
    "SPICE_LOCK",
    "LABEL_KERNEL_KEYWORDS",
    "furnished",
    "spice_call",
    "kernel_format",
    "label_kernels",
]

#: Held while the kernel pool is in use (furnish, queries, kclear).
SPICE_LOCK = threading.RLock()

#: Kernels-group keywords in the order ISIS furnishes them (Spice.cpp, Spice::init).
LABEL_KERNEL_KEYWORDS = ("TargetPosition", "InstrumentPosition", "InstrumentPointing",
                         "Frame", "TargetAttitudeShape", "Instrument", "InstrumentAddendum",
                         "LeapSecond", "SpacecraftClock", "Extra")

_NOT_KERNELS = {"", "null", "table", "nadir"}

T = TypeVar("T")


def kernel_format(path: str | os.PathLike[str]) -> str:
    """``"binary"`` (DAF/DAS: SPK, CK, binary PCK, DSK), ``"meta"`` (a meta-kernel) or
    ``"text"`` (any other text kernel), from the file's first bytes."""
    p = Path(path)
    try:
        with p.open("rb") as f:
            head = f.read(8)
            if head.startswith((b"DAF/", b"DAS/", b"NAIF/DAF")):
                return "binary"
            text = head + f.read(1 << 20)
    except OSError as exc:
        raise KernelError(f"{p}: cannot read kernel ({exc.strerror or exc}); check the path "
                          "given to --kernel") from exc
    if head.startswith(b"KPL/MK") or b"KERNELS_TO_LOAD" in text.upper():
        return "meta"
    return "text"


def spice_call(what: str, func: Callable[..., T], *args: Any) -> T:
    """``func(*args)`` with a CSPICE failure turned into one-line :class:`KernelError`
    (``what`` says what was asked, e.g. ``"position of -74 at ET 3.1e8"``)."""
    from spiceypy.utils.exceptions import SpiceyError

    try:
        return func(*args)
    except SpiceyError as exc:
        short = getattr(exc, "short", "") or type(exc).__name__
        detail = " ".join(str(getattr(exc, "long", "") or exc).split())[:300]
        raise KernelError(f"{what}: CSPICE {short}: {detail}; check that the kernels cover "
                          "this body, frame and time (pass them with --kernel FILE)") from exc


@contextmanager
def furnished(paths: Sequence[str | os.PathLike[str]], source: str = "") -> Iterator[None]:
    """Load ``paths`` in order into an empty pool for the duration of the block."""
    # spiceypy takes 0.1-0.2 s to import: only jobs that furnish kernels pay it (this
    # module also answers which kernels a label names and what kind a file is)
    import spiceypy

    missing = [str(p) for p in paths if not Path(p).is_file()]
    if missing:
        raise KernelError(f"{source}: kernel file{'s' if len(missing) > 1 else ''} not found: "
                          f"{', '.join(missing)}; check the paths given to --kernel")
    with SPICE_LOCK:
        spiceypy.kclear()
        try:
            for path in paths:
                spice_call(f"{source}: furnishing {path}", spiceypy.furnsh, str(path))
            yield
        finally:
            spiceypy.kclear()


def _entries(value: Any) -> Iterable[str]:
    for item in value if isinstance(value, list | tuple) else [value]:
        text = "" if item is None else str(item).strip()
        if text.lower() not in _NOT_KERNELS:
            yield text


def label_kernels(kernels_group: Mapping[str, Any], source: str = "") -> list[Path]:
    """The kernel files a Kernels group names, in ISIS's furnish order.

    ``Table`` / ``Null`` / ``Nadir`` entries and the ShapeModel are skipped. Raises
    :class:`KernelError` listing every entry that cannot be found under ``$ISISDATA``.
    """
    found: list[Path] = []
    missing: list[str] = []
    for keyword in LABEL_KERNEL_KEYWORDS:
        for spec in _entries(kernels_group.get(keyword)):
            path = resolve_kernel_path(spec)
            if path is None:
                missing.append(f"{spec} ({keyword})")
            else:
                found.append(path)
    if missing:
        root = isisdata_root()
        where = f"$ISISDATA is {root}" if root is not None else "$ISISDATA is not set"
        raise KernelError(
            f"{source}: kernel{'s' if len(missing) > 1 else ''} named by the Kernels group "
            f"not found: {', '.join(missing)}; {where}: set it to the ISIS data area, or pass "
            "the kernels with --kernel FILE"
        )
    return found
