"""Stage 6, the shape of the target and the geometry of looking at it.

In: a sensor model, the target's radii, an optional DEM cube. Out: a
:class:`ShapeModel` (ellipsoid or DEM radius, ray intersection) and the per-point
geometry cam2map uses: image -> ground -> map and back, visibility, occlusion,
pixel resolution.

Modules: ``models`` (ellipsoid and DEM shapes, lat/lon <-> body-fixed xyz),
``ground`` (map <-> image per point through a sensor and a shape).
"""

from .._lazy import lazy_exports

_EXPORTS = {
    "ShapeModel": "models",
    "EllipsoidShape": "models",
    "DemShape": "models",
    "shape_from_option": "models",
    "latlon_to_xyz": "models",
    "xyz_to_latlon": "models",
    "map_to_image": "ground",
    "ground_to_map": "ground",
    "image_points_to_ground": "ground",
    "visible": "ground",
    "occluded": "ground",
    "pixel_resolution": "ground",
}
__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
