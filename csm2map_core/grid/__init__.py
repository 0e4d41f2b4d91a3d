"""Stage 7, the output grid: cam2map's rules -> the product's pixels in map space.

In: the job's parameters, a sensor model, a shape, a projection. Out: a
:class:`MapGrid` (upper-left corner, resolution, size, the output Mapping group), any
window of it, the footprint polygon's mask on it, and its tiles (blocks of a job,
strips of a window) with the threads that project them.

Modules: ``build`` (cam2map's camera walk for range and resolution, PIXRES,
DEFAULTRANGE, MATCHMAP, TRIM), ``footprint`` (footprintinit polygons on a grid),
``tiles`` (the engine's one parallel model: tiles on a thread pool).
"""

from .._lazy import lazy_exports

_EXPORTS = {
    "build": ("MapGrid", "GroundRange", "build_grid", "grid_from_mapping", "camera_ground_range",
              "isis_round"),
    "footprint": ("footprint_to_map", "footprint_mask"),
    "tiles": ("blocks", "strips", "map_tiles", "default_workers"),
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
