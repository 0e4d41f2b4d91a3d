"""What csm2map is compared with, and the raw cube: pixels loaded once per input.

:class:`Reference` is the product on the comparison grid (the ISIS cam2map cube, or in
the demo csm2map's own dense exact projection), :class:`RawImage` the cube's first band
for the raw pane. GUI-free, shared by every session.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from csm2map_core.cube import special as sp

from .aggregate import mean_pyramid
from .stretch import Stretch, compute_stretch

if TYPE_CHECKING:
    from csm2map_core.grid.map_grid import MapGrid

__all__ = ["Reference", "RawImage", "dn_format", "STRETCH_SAMPLE"]

#: Display stretches of larger images read every n-th pixel, up to this many.
STRETCH_SAMPLE = 4_000_000
_INTEGER_TYPES = ("UnsignedByte", "SignedWord", "UnsignedWord")


def dn_format(pixel_type: str | None, base: float = 0.0, multiplier: float = 1.0) -> str:
    """Format of stored DNs: integers for unscaled integer cubes, else 3 decimals."""
    integer = (pixel_type in _INTEGER_TYPES and multiplier == 1.0
               and float(base).is_integer())
    return ".0f" if integer else ".3f"


@dataclass(frozen=True)
class Reference:
    """The product csm2map is compared with, on ``grid`` (lines x samples).

    ``values`` float32 DN with NaN at special pixels; ``special`` the classes of
    csm2map_core.cube.special (None: NaN means no data); ``saturation`` the DNs that
    Lrs/Lis and His/Hrs stand for (see csm2map_core.compare); ``name`` how the panes call
    it; ``dn_format`` how its DNs print (integers for an integer cube); ``pixel_type``,
    ``base``, ``multiplier`` how the cube stores them (None: not a cube).
    """

    values: np.ndarray
    grid: MapGrid
    name: str
    description: str
    special: np.ndarray | None = None
    saturation: tuple[float, float] | None = None
    dn_format: str = ".3f"
    pixel_type: str | None = None
    base: float = 0.0
    multiplier: float = 1.0

    @property
    def integer(self) -> bool:
        """True for a cube of integer pixels (csm2map is then compared as stored)."""
        return self.pixel_type in _INTEGER_TYPES

    @cached_property
    def dn(self) -> np.ndarray:
        """The values with saturated pixels at their saturation DN (as compared)."""
        if self.special is None or self.saturation is None:
            return self.values
        out = self.values.copy()
        out[(self.special == sp.LRS) | (self.special == sp.LIS)] = self.saturation[0]
        out[(self.special == sp.HIS) | (self.special == sp.HRS)] = self.saturation[1]
        return out

    @cached_property
    def levels(self) -> list[np.ndarray]:
        """Mean pyramid of ``dn`` (level 0: the pixels)."""
        return mean_pyramid(self.dn)

    def valid_sample(self, limit: int = 4_000_000) -> np.ndarray:
        """Values of non-special pixels (every n-th of a large product)."""
        step = max(1, -(-self.values.size // limit))
        v = self.values.reshape(-1)[::step]
        return v[np.isfinite(v)]

    def class_name(self, row: int, col: int) -> str:
        """ISIS's name of the pixel's class ("Valid", "Null", "Hrs", ...)."""
        if self.special is None:
            return "Valid" if np.isfinite(self.values[row, col]) else "Null"
        return sp.CLASS_NAMES[int(self.special[row, col])]


@dataclass
class RawImage:
    """The cube's first band: ``values`` float32 DN (NaN at Null, saturated pixels at
    the pixel type's extremes), ``special`` the classes, and how its DNs print;
    ``levels`` its mean pyramid for the raw pane."""

    values: np.ndarray
    special: np.ndarray | None
    dn_format: str = ".3f"
    _stretches: dict[str, Stretch] = field(default_factory=dict, repr=False)

    @cached_property
    def levels(self) -> list[np.ndarray]:
        return mean_pyramid(self.values)

    def stretch(self, mode: str) -> Stretch:
        """The raw pane's stretch of the valid pixels (every n-th of a large cube), once
        per mode for all sessions."""
        if mode not in self._stretches:
            ok = self.values if self.special is None else self.values[self.special == sp.VALID]
            step = max(1, ok.size // STRETCH_SAMPLE)
            self._stretches[mode] = compute_stretch(ok.reshape(-1)[::step], mode)
        return self._stretches[mode]

    def class_name(self, line: int, sample: int) -> str:
        if self.special is None:
            return "Valid"
        return sp.CLASS_NAMES[int(self.special[line, sample])]
