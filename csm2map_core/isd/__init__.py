"""Stage 2, the ISD: an ISIS cube or label -> usgscsm Image Support Data.

In: a :class:`~csm2map_core.cube.Cube` (or a label-only file) with its SPICE tables and
NaifKeywords, or NAIF kernels (``--kernel FILE ...``, or the ones its Kernels group
names, found through ``$ISISDATA``). Out: the usgscsm ISD as a dict (the same JSON keys
ale writes, whichever route), for :mod:`csm2map_core.camera`.

Routes (``builder.isd_route``): binary kernels or a meta-kernel given -> kernels,
exactly those in order; else readable SPICE tables -> tables (text kernels given
replace the label's constants); else the label's kernels; else NotSpiceinitError.

One driver per instrument family serves both routes through
:class:`~csm2map_core.isd.ephemeris.EphemerisSource` (``BuildContext.source``):
``clock_to_et(count, sclk)``, ``utc_to_et(text)``, ``exposure_time(recipe)`` (frame
cameras: the cached time on tables, ``recipe()`` on kernels), ``instrument_position``,
``instrument_pointing``, ``body_rotation``, ``sun_position`` (``PositionStates`` /
``RotationStates`` at the times asked; the table source returns its tables), and
``pool`` (constants: the kernel pool first, then NaifKeywords, on the kernel route).
A driver returns its camera keys and may steer the sampling with the keys
``_ephemeris_times``, ``_abcorr`` (light-time correction instead of the IK's),
``_sensor_frame`` and ``_spacecraft`` (NAIF codes instead of the instrument code and
``ik / 1000``), which the builder removes.

Sampling on the kernel route: frame cameras at ``center_ephemeris_time``; line
scanners at ``lines + 1`` equal steps from the first line's start to the last line's
end, at most 4001; body rotation and Sun at the first and last of those times.
Light time and aberration as the IK / IAK says (``LIGHTTIME_CORRECTION``,
``SWAP_OBSERVER_TARGET``, ``LT_SURFACE_CORRECT``), pointing at ``t + CK_TIME_BIAS``,
positions at ``t + SPK_TIME_BIAS``. Details: ``ephemeris`` and ``naif/naif_source``.

Modules: ``spice_tables`` (ISIS's SPICE tables -> states), ``naif_kernels`` (NAIF text
kernels and the keyword pool), ``isisdata`` (``$ISISDATA`` paths), ``quaternions``,
``ephemeris`` (the source interface, the table source, sampling), ``naif/`` (the kernel
route: furnishing, pool, frame chains, :class:`NaifSource`), ``instruments/`` (one
driver per instrument family), ``builder`` (:func:`isd_from_cube`, one band's ISD;
:func:`band_isds`, every band's, shared where ISIS's camera does not change with the
band; ISD JSON files), ``support`` (:func:`instrument_support`: route, driver, whether
the ISD builds and which bands share a geometry, for ``cube-info``).
"""

from .._lazy import lazy_exports

_EXPORTS = {
    "builder": ("isd_from_cube", "band_isds", "isd_route", "load_isd", "save_isd", "parse_isd_json",
                "validate_isd", "REQUIRED_KEYS", "SPICE_TABLES"),
    "ephemeris": ("EphemerisSource", "TableSource", "sample_times"),
    "naif_kernels": ("KernelPool", "build_kernel_pool", "read_text_kernel"),
    "isisdata": ("resolve_isis_path", "isisdata_root"),
    "quaternions": ("quaternion_to_matrix", "matrix_to_quaternion"),
    "spice_tables": ("PositionStates", "RotationStates"),
    "support": ("instrument_support", "band_geometry"),
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
