"""``python -m csm2map_core`` is ``isistools``."""

import sys

from .cli import main

sys.exit(main())
