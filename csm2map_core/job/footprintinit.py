"""``isistools footprintinit``: ISIS's footprintinit, computed through our camera.

The cube's camera (its CSMState blob or SPICE, or a state or ISD given) and shape model
walk the image outline (:func:`csm2map_core.grid.image_footprint`), and the
MULTIPOLYGON goes into the cube as ISIS's Polygon blob (``Object = Polygon``, ``Name =
Footprint``, WKT), replacing one there, through :func:`csm2map_core.cube.rewrite_cube`
(a new file renamed over the cube), so that ISIS's tools and ours read it.
docs/footprint.md says where this follows ISIS and where it departs.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..cube.rewrite import BlobSpec, rewrite_cube
from ..cube.tables import footprint_wkt
from ..errors import CubeError, OutputError
from ..grid.image_footprint import LINC, SINC, image_footprint
from .params import Cam2MapParameters
from .pipeline import open_camera

__all__ = ["FootprintReport", "footprintinit", "write_footprint"]

FOOTPRINTINIT_DESCRIPTION = "the image footprint computed through the camera, written as a " \
    "Polygon blob (csm2map's footprintinit)"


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
    """Compute the footprint of ``params.input`` (a level-1 cube with a camera; its
    ``state``, ``isd``, ``kernels``, ``isd_backend`` and ``shape_model`` as for csm2map)
    as footprintinit does, and write it into the cube unless ``write`` is False.

    Raises the library's one-line errors (CubeError for a map-projected cube,
    NotSpiceinitError, FootprintError, OutputError ...); the cube is then untouched.
    """
    from ..cube.reader import open_cube

    given = Path(params.input)
    probe = open_cube(given)
    if probe.mapping() is not None:
        raise CubeError(f"{given}: a map-projected (level-2) cube; footprintinit here walks "
                        "the camera: give the level-1 cube it was projected from")
    if write:
        _check_writable(probe, given)
    cube, camera, shape = open_camera(params)
    # band 1's camera, as footprintinit's
    found = image_footprint(camera.sensor, shape, sinc=sinc, linc=linc,
                            increase_precision=increase_precision, limb_test=limb_test)
    if write:
        write_footprint(given, found.polygon, history={
            "FROM": given, "SINC": found.sinc, "LINC": found.linc,
            "INCREASEPRECISION": "yes" if increase_precision else "no"})
    return FootprintReport(given, found.polygon, found.sinc, found.linc)


def _check_writable(cube: Any, given: Path) -> Path:
    target = given.resolve()  # through a symbolic link: update the file it names
    if cube.data_path.resolve() != target:
        raise OutputError(f"{given}: a detached label; footprintinit writes into the cube "
                          "file (attach it with ISIS cubeatt first)")
    if not os.access(target, os.W_OK):
        raise OutputError(f"{given}: not writable; check its permissions")
    return target


def write_footprint(path: str | os.PathLike[str], polygon: Any,
                    history: Mapping[str, Any] | None = None) -> Path:
    """Write a lon/lat MULTIPOLYGON into the cube at ``path`` as ISIS's Polygon blob named
    Footprint (replacing one), through a new file renamed over the cube; its mode is
    kept. With ``history`` (footprintinit's parameters by ISIS's names) the cube's
    History gets a footprintinit entry, as ISIS's footprintinit adds (docs/history.md).
    Returns ``path``."""
    from ..cube.history import history_update
    from ..cube.reader import open_cube

    given = Path(path)
    cube = open_cube(given)
    target = _check_writable(cube, given)
    mode = target.stat().st_mode
    remove = [("Polygon", "Footprint")]
    blobs = [BlobSpec("Polygon", "Footprint", footprint_wkt(polygon))]
    if history is not None:
        dropped, entry = history_update(cube, "footprintinit", FOOTPRINTINIT_DESCRIPTION,
                                        history)
        remove += dropped
        blobs.append(entry)
    rewrite_cube(cube, target, remove=remove, blobs=blobs)
    os.chmod(target, mode)
    return given
