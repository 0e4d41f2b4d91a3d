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
    "open_cube": "cube",
    "write_cube": "cube",
    "isd_from_cube": "isd",
    "load_isd": "isd",
    "sensor_from_isd": "camera",
    "load_mapping": "projection",
    "projection_from_mapping": "projection",
    "MapGrid": "grid",
    "Projector": "job",
    "Settings": "job",
    "run_csm2map": "job",
    "project": "job",
    "project_dataset": "job",
    "Cam2MapParameters": "job",
    "compare_products": "compare",
    "compare_arrays": "compare",
    "Csm2MapError": "errors",
}

__all__ = ["__version__", *_PUBLIC]
__getattr__, __dir__ = lazy_exports(__name__, _PUBLIC)
