"""Exception types of csm2map.

Every error the engine raises derives from :class:`Csm2MapError`; most also derive
from the builtin that fits (``OSError``, ``ValueError``) so that callers can catch
either. Messages are one line: the file or key, what is wrong, and what to do.
"""

from __future__ import annotations

__all__ = [
    "Csm2MapError",
    "CubeError",
    "LabelError",
    "TruncatedCubeError",
    "PixelDataMissingError",
    "TableError",
    "NotSpiceinitError",
    "UnsupportedInstrumentError",
    "KernelError",
    "IsdError",
    "SensorModelError",
    "StateError",
    "ProjectionError",
    "MapFileError",
    "ShapeModelError",
    "GridError",
    "FootprintError",
    "OptionError",
    "OutputError",
    "BackendUnavailableError",
]


class Csm2MapError(Exception):
    """Root of every csm2map error."""


class CubeError(Csm2MapError, OSError):
    """An ISIS cube cannot be read as it claims to be."""


class LabelError(CubeError, ValueError):
    """A label is not PVL, or lacks a keyword that must be there."""


class TruncatedCubeError(CubeError):
    """The file is shorter than its label says."""


class PixelDataMissingError(CubeError):
    """The label is there but its pixels are not (a label-only file, or no data file)."""


class TableError(CubeError, ValueError):
    """An ``Object = Table`` (or blob) is missing or inconsistent."""


class NotSpiceinitError(CubeError):
    """The cube carries no SPICE (never spiceinit'd with ATTACH=TRUE)."""


class UnsupportedInstrumentError(Csm2MapError, ValueError):
    """No ISD builder exists for the instrument of a cube."""


class KernelError(Csm2MapError, OSError):
    """A text kernel is missing or lacks a needed constant."""


class IsdError(Csm2MapError, ValueError):
    """An ISD misses a key or holds an impossible value."""


class SensorModelError(Csm2MapError, ValueError):
    """A sensor model cannot be built or evaluated."""


class StateError(Csm2MapError, ValueError):
    """A CSM model state is malformed, of a model we do not evaluate, or does not fit."""


class ProjectionError(Csm2MapError, ValueError):
    """A map projection is unknown or its parameters are inconsistent."""


class MapFileError(Csm2MapError, ValueError):
    """A map file (PVL Mapping group) is invalid."""


class ShapeModelError(Csm2MapError, OSError):
    """A shape model (DEM) is missing or cannot be read."""


class GridError(Csm2MapError, ValueError):
    """An output grid cannot be built (empty range, no overlap, ...)."""


class FootprintError(Csm2MapError, ValueError):
    """An image footprint cannot be computed (no pixel sees the target, the walk fails)."""


class OptionError(Csm2MapError, ValueError):
    """A command-line option or parameter is wrong."""


class OutputError(Csm2MapError, OSError):
    """An output file cannot be written."""


class BackendUnavailableError(Csm2MapError, ImportError):
    """An optional backend (csmapi + usgscsm) is not importable."""
