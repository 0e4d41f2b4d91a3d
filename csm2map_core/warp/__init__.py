"""Stage 8, the warp: a window of the output grid -> input image coordinates.

In: a :class:`~csm2map_core.grid.MapGrid` window, a sensor model and a shape. Out:
the input line/sample of every output pixel, for :mod:`csm2map_core.resample`:
either a coarse grid of exact camera points refined where it cannot be trusted
(``coarse_grid``, the default), or ISIS's own ProcessRubberSheet approximations
(``isis_rubbersheet``, ``--warp isis``).
"""

from .._lazy import lazy_exports

_EXPORTS = {
    "CoordinateField": "coarse_grid",
    "coordinate_field": "coarse_grid",
    "expand_field": "coarse_grid",
    "DEFAULT_REFINE_TOLERANCE": "coarse_grid",
    "IsisWarp": "isis_rubbersheet",
    "IsisWarper": "isis_rubbersheet",
    "isis_warp": "isis_rubbersheet",
}
__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
