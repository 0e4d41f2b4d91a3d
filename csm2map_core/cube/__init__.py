"""Stage 1, the cube: ISIS cube files in and out.

In: a path to an ISIS cube (attached or detached label, Tile or BandSequential, any
pixel type and byte order). Out: a :class:`Cube` (the label as a dict, memory-mapped
pixel windows as float32 with NaN at special pixels plus a uint8 class array, tables,
blobs); and back: :func:`write_cube` writes pixels, tables and blobs as ISIS does.

Modules: ``label`` (PVL label text), ``label_values`` (what a parsed label holds),
``special`` (ISIS special pixels and pixel types), ``pixels`` (the compiled tile
decoder), ``tables`` (tables, blobs, footprint polygons), ``reader`` (:func:`open_cube`),
``writer`` (:func:`write_cube`), ``rewrite`` (:func:`rewrite_cube`: another label over
the same pixels, as csminit edits), ``describe`` (``cube-info``'s summary).
"""

from .._lazy import lazy_exports

_EXPORTS = {
    "reader": ("open_cube", "Cube", "Window"),
    "writer": ("write_cube", "TableSpec"),
    "rewrite": ("rewrite_cube", "BlobSpec"),
    "describe": ("describe_cube",),
    "label": ("read_label", "parse_label", "format_label"),
    "label_values": ("LabelModule", "LabelObject", "LabelGroup", "Quantity"),
    "tables": ("Table", "read_table", "read_blob", "parse_footprint", "footprint_wkt"),
    "special": ("VALID", "NULL", "LRS", "LIS", "HIS", "HRS", "CLASS_NAMES", "PIXEL_TYPES",
                "decode", "encode"),
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
