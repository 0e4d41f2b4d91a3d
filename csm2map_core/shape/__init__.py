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
    "models": ("ShapeModel", "EllipsoidShape", "DemShape", "shape_from_option", "latlon_to_xyz",
               "xyz_to_latlon"),
    "ground": ("map_to_image", "ground_to_map", "image_points_to_ground", "visible", "occluded",
               "pixel_resolution", "require_surface"),
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
