"""How an ``isistools`` process ends: at once, once its products are committed."""

from __future__ import annotations

import logging
import os
import sys
from typing import NoReturn

__all__ = ["exit_now"]


def exit_now(code: int) -> NoReturn:
    """Flush logging and the standard streams, and end the process with ``code`` at once
    (no interpreter teardown: see :func:`csm2map_core.cli.run`)."""
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe: nothing more can be said
            pass
    os._exit(code)
