"""Stage 11, the comparison: two products -> where and how much they agree.

In: an ISIS cam2map product and a csm2map product (ISIS cubes or GeoTIFFs), or two
arrays on one grid. Out: the grid check, coverage, DN-difference statistics, local
sigma and the 4-class disagreement mask (``csm2map-compare``).

Modules: ``products`` (a product file -> values, special classes and grid; grid
matching), ``comparison`` (:func:`compare_products`, :func:`compare_arrays`;
:func:`classify_pixels`, the same comparison pixel by pixel).
"""

from .._lazy import lazy_exports

_EXPORTS = {
    "comparison": ("compare_products", "compare_arrays", "Comparison", "load_isis_product",
                   "MASK_CLASSES", "classify_pixels", "mask_classes", "PixelClasses"),
    "products": ("Product", "load_product", "match_grids", "write_mask_geotiff"),
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
