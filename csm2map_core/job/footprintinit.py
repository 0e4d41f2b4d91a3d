"""``isistools footprintinit``: ISIS's footprintinit, computed through our camera.

The cube's camera (its ISD, or one given) and shape model walk the image outline
(:func:`csm2map_core.grid.image_footprint`), and the MULTIPOLYGON goes into the cube as
ISIS's Polygon blob (``Object = Polygon``, ``Name = Footprint``, WKT), in place and
atomically (:func:`csm2map_core.cube.write_footprint`), so that ISIS's tools and ours
read it. docs/footprint.md says where this follows ISIS and where it departs.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..cube.update import write_footprint
from ..errors import CubeError
from ..grid.image_footprint import LINC, SINC, image_footprint
from .params import Cam2MapParameters
from .pipeline import open_camera

__all__ = ["FootprintReport", "footprintinit"]


@dataclass(frozen=True)
class FootprintReport:
    """What footprintinit wrote: the cube, the polygon, the increments it used."""

    cube: Path
    polygon: Any
    sinc: int
    linc: int

    def summary(self) -> str:
        parts = len(self.polygon.geoms)
        vertices = sum(len(p.exterior.coords) for p in self.polygon.geoms)
        return (f"{self.cube}: footprint written (Polygon Footprint, MULTIPOLYGON of {parts} "
                f"polygon{'s' if parts != 1 else ''}, {vertices} vertices); SINC = "
                f"{self.sinc}, LINC = {self.linc}")


def footprintinit(params: Cam2MapParameters, *, sinc: int = SINC, linc: int = LINC,
                  increase_precision: bool = False, limb_test: str = "ellipsoid",
                  write: bool = True) -> FootprintReport:
    """Compute the footprint of ``params.input`` (a level-1, spiceinit'd cube; ``isd``,
    ``kernels``, ``isd_backend`` and ``shape_model`` of ``params`` as for csm2map) as
    footprintinit does, and write it into the cube unless ``write`` is False.

    Raises the library's one-line errors (CubeError for a map-projected cube,
    NotSpiceinitError, FootprintError, OutputError ...); the cube is then untouched.
    """
    from ..cube.reader import open_cube

    cube = open_cube(params.input)
    if cube.mapping() is not None:
        raise CubeError(f"{params.input}: a map-projected (level-2) cube; footprintinit here "
                        "walks the camera: give the level-1 cube it was projected from")
    _, _, sensors, shape = open_camera(params)  # band 1's camera, as footprintinit's
    found = image_footprint(sensors[0], shape, sinc=sinc, linc=linc,
                            increase_precision=increase_precision, limb_test=limb_test)
    if write:
        write_footprint(params.input, found.polygon)
    return FootprintReport(Path(params.input), found.polygon, found.sinc, found.linc)
