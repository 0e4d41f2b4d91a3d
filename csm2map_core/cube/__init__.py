"""Stage 1, the cube: ISIS cube files in and out.

In: a path to an ISIS cube (attached or detached label, Tile or BandSequential, any
pixel type and byte order). Out: a :class:`Cube` (the label as a dict, memory-mapped
pixel windows as float32 with NaN at special pixels plus a uint8 class array, tables,
blobs); and back: :func:`write_cube` writes pixels, tables and blobs as ISIS does.

Modules: ``label`` (PVL label text), ``special`` (ISIS special pixels and pixel types),
``pixels`` (the compiled tile decoder), ``tables`` (tables, blobs, footprint polygons),
``reader`` (:func:`open_cube`), ``writer`` (:func:`write_cube`), ``describe``
(``cube-info``'s summary).
"""

from .._lazy import lazy_exports

_EXPORTS = {
    "open_cube": "reader",
    "Cube": "reader",
    "Window": "reader",
    "write_cube": "writer",
    "TableSpec": "writer",
    "describe_cube": "describe",
    "read_label": "label",
    "parse_label": "label",
    "format_label": "label",
    "Table": "tables",
    "read_table": "tables",
    "read_blob": "tables",
    "parse_footprint": "tables",
    "VALID": "special",
    "NULL": "special",
    "LRS": "special",
    "LIS": "special",
    "HIS": "special",
    "HRS": "special",
    "CLASS_NAMES": "special",
    "PIXEL_TYPES": "special",
    "decode": "special",
    "encode": "special",
}
__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
