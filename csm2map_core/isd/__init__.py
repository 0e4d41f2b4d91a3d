"""Stage 2, the ISD: a spiceinit'd cube -> usgscsm Image Support Data.

In: a :class:`~csm2map_core.cube.Cube` with its SPICE tables and NaifKeywords (or the
text kernels its Kernels group names, found through ``$ISISDATA``). Out: the usgscsm
ISD as a dict (the same JSON keys ale writes), for :mod:`csm2map_core.camera`.

Modules: ``spice_tables`` (ISIS's InstrumentPosition/Pointing/BodyRotation/SunPosition
tables -> states), ``naif_kernels`` (NAIF text kernels and the keyword pool),
``isisdata`` (``$ISISDATA`` paths), ``quaternions`` (rotation matrices <-> SPICE
quaternions), ``instruments/`` (one builder per instrument family), ``builder``
(:func:`isd_from_cube`, ISD JSON files).
"""

from .._lazy import lazy_exports

_EXPORTS = {
    "isd_from_cube": "builder",
    "load_isd": "builder",
    "save_isd": "builder",
    "parse_isd_json": "builder",
    "validate_isd": "builder",
    "REQUIRED_KEYS": "builder",
    "SPICE_TABLES": "builder",
    "KernelPool": "naif_kernels",
    "build_kernel_pool": "naif_kernels",
    "read_text_kernel": "naif_kernels",
    "resolve_isis_path": "isisdata",
    "isisdata_root": "isisdata",
    "quaternion_to_matrix": "quaternions",
    "matrix_to_quaternion": "quaternions",
    "PositionStates": "spice_tables",
    "RotationStates": "spice_tables",
}
__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
