"""Stage 11, the comparison: two products -> where and how much they agree.

In: an ISIS cam2map product and a csm2map product (ISIS cubes or GeoTIFFs), or two
arrays on one grid. Out: the grid check, coverage, DN-difference statistics, local
sigma and the 4-class disagreement mask (``csm2map-compare``).

Modules: ``products`` (a product file -> values, special classes and grid; grid
matching), ``comparison`` (:func:`compare_products`, :func:`compare_arrays`).
"""

from .._lazy import lazy_exports

_EXPORTS = {
    "compare_products": "comparison",
    "compare_arrays": "comparison",
    "Comparison": "comparison",
    "load_isis_product": "comparison",
    "MASK_CLASSES": "comparison",
    "Product": "products",
    "ProductGrid": "products",
    "load_product": "products",
    "match_grids": "products",
    "write_mask_geotiff": "products",
}
__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
