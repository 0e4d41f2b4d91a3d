"""Stage 8, the warp: a window of the output grid -> input image coordinates.

In: a :class:`~csm2map_core.grid.MapGrid` window, a sensor model and a shape. Out:
the input line/sample of every output pixel, for :mod:`csm2map_core.resample`:
either a coarse grid of exact camera points refined where it cannot be trusted
(``coarse_grid``, the default), or ISIS's own ProcessRubberSheet approximations
(``isis_rubbersheet``, ``--warp isis``).
"""

from .._lazy import lazy_exports

_EXPORTS = {
    "coarse_grid": ("CoordinateField", "coordinate_field", "expand_field",
                    "DEFAULT_REFINE_TOLERANCE"),
    "isis_rubbersheet": ("IsisWarp", "IsisWarper", "isis_warp"),
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
