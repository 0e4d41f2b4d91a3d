"""Stage 7, the output grid: cam2map's rules -> the product's pixels in map space.

In: a :class:`GridRequest` (the map, range and resolution asked for), a sensor model,
a shape. Out: a :class:`MapGrid` (upper-left corner, resolution, size, the output
Mapping group; also the grid of a map product read from a file), any window of it, the
image footprint (footprintinit's, computed through the camera) and its mask on it, and
its blocks (of a job) and strips (of a window) with the threads that project them.

Modules: ``map_grid`` (the one grid type), ``build`` (cam2map's camera walk for range
and resolution, PIXRES, DEFAULTRANGE, MATCHMAP), ``footprint`` (footprintinit polygons on a grid),
``image_footprint`` (the footprint ISIS's footprintinit computes, through the camera),
``parallel`` (the engine's one parallel model: blocks and strips on a thread pool).
"""

from .._lazy import lazy_exports

_EXPORTS = {
    "map_grid": ("MapGrid", "grid_from_mapping"),
    "build": ("GridRequest", "GroundRange", "build_grid", "camera_ground_range", "isis_round"),
    "footprint": ("footprint_to_map", "footprint_mask"),
    "image_footprint": ("image_footprint", "Footprint", "split_at_seam"),
    "parallel": ("blocks", "strips", "thread_map", "default_workers"),
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
