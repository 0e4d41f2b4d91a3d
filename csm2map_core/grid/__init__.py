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
    "MapGrid": "build",
    "GroundRange": "build",
    "build_grid": "build",
    "grid_from_mapping": "build",
    "camera_ground_range": "build",
    "isis_round": "build",
    "footprint_to_map": "footprint",
    "footprint_mask": "footprint",
    "blocks": "tiles",
    "strips": "tiles",
    "map_tiles": "tiles",
    "default_workers": "tiles",
}
__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
