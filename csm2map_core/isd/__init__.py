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
    "builder": ("isd_from_cube", "load_isd", "save_isd", "parse_isd_json", "validate_isd",
                "REQUIRED_KEYS", "SPICE_TABLES"),
    "naif_kernels": ("KernelPool", "build_kernel_pool", "read_text_kernel"),
    "isisdata": ("resolve_isis_path", "isisdata_root"),
    "quaternions": ("quaternion_to_matrix", "matrix_to_quaternion"),
    "spice_tables": ("PositionStates", "RotationStates"),
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
