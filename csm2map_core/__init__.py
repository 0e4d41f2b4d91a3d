"""csm2map: map-project ISIS cubes through the Community Sensor Model.

The engine: cube -> isd -> camera -> grid/transform -> resample -> write.
"""

from __future__ import annotations

import logging

__version__ = "0.1.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())
