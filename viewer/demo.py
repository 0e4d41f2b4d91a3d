"""The embedded demo: the project's synthetic cube (csm2map_core.demo, in assets/)
against csm2map's own dense, exact projection, since no ISIS product of it exists."""

from __future__ import annotations

import logging

from csm2map_core.errors import Csm2MapError

from .data import ViewerData

__all__ = ["demo_data"]

log = logging.getLogger(__name__)


def demo_data() -> ViewerData:
    """The demo's inputs; the page says that the reference is the dense exact projection.
    When the demo cube cannot be made, a viewer that says why."""
    from csm2map_core.demo import demo_cube

    try:
        cube = demo_cube()
    except (Csm2MapError, OSError) as exc:
        log.warning("no demo cube: %s", exc)
        return ViewerData(None, None, None, None, None,
                          messages=[f"The demo cube cannot be made ({exc}); give a cube: "
                                    "isistools csm2map-view IN.cub --isis ISIS.cub"],
                          title="csm2map viewer: demo", demo=True)
    data = ViewerData.load(cube, None, reference="dense-exact")
    data.title = f"csm2map viewer: demo ({cube.name}, synthetic)"
    data.demo = True
    return data
