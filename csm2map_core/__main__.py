"""``python -m csm2map_core`` is ``isistools``."""

from .cli import run

run()
