"""Stage 4, the map projection: a Mapping group -> ISIS's projection formulas.

In: a Mapping group (from a map file, a map-projected cube or keywords). Out: a
:class:`MapProjection` (latitude/longitude <-> projection metres with ISIS's own
formulas and quirks, ISIS's XYRange search, the pyproj CRS GDAL gives the group).

Modules: ``mapfile`` (map files, where a MAP= value points, Mapping keyword order),
``names`` (ISIS's projection names), ``base`` (the projection base class and ISIS's
helpers), ``cylindrical`` / ``pseudocylindrical`` / ``conformal`` / ``azimuthal`` /
``equatorial_azimuthal`` (the projection families), ``range_search`` (ISIS's boundary
search for oblique cases), ``crs`` (pyproj CRS), ``registry``
(:func:`projection_from_mapping`, ISIS's defaults and refusals), ``map_templates`` (the
shipped copies of ISIS's map templates). docs/projections.md has the formulas' sources.
"""

from .._lazy import lazy_exports

_EXPORTS = {
    "base": ("MapProjection",),
    "registry": ("projection_from_mapping", "projection_defaults", "check_isis_keywords"),
    "map_templates": ("list_templates", "projection_mapping"),
    "names": ("canonical_projection_name", "SUPPORTED_PROJECTIONS"),
    "mapfile": ("load_mapping", "load_mapping_text", "normalise_mapping", "update_mapping",
                "format_mapping", "find_map_file", "default_map_file"),
    "crs": ("build_crs",),
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
