"""csm2map: map-project ISIS cubes through the Community Sensor Model.

The engine, in the order data flows: :func:`open_cube` (cube) -> :func:`isd_from_cube`
(ISD) -> :func:`sensor_from_isd` (camera) -> :class:`Projector` (grid, transform,
resample) -> :func:`run_csm2map` (write), or :func:`project` (the product as a lazy
xarray DataArray). :func:`compare_products` is csm2map-compare.
Names are imported on first use, so that ``import csm2map_core`` stays cheap.
"""

from __future__ import annotations

import logging

from ._lazy import lazy_exports
from ._version import __version__

logging.getLogger(__name__).addHandler(logging.NullHandler())

_PUBLIC = {
    "cube": ("open_cube", "write_cube"),
    "isd": ("isd_from_cube", "load_isd"),
    "camera": ("sensor_from_isd",),
    "projection": ("load_mapping", "projection_from_mapping"),
    "grid": ("MapGrid",),
    "job": ("Projector", "run_csm2map", "Cam2MapParameters", "project",
            "project_dataset"),
    "compare": ("compare_products", "compare_arrays"),
    "errors": ("Csm2MapError",),
}

__getattr__, __dir__, _names = lazy_exports(__name__, _PUBLIC)
__all__ = ["__version__", *_names]
