"""ISIS map projections, vectorised, with ISIS's own formulas and conventions.

Each class reproduces one ``isis/src/base/objs/<Projection>`` class: ``to_map`` is
``SetGround`` (latitude/longitude in degrees in the Mapping group's own conventions ->
projection x/y in metres, rotated by the ``Rotation`` keyword), ``to_latlon`` is
``SetCoordinate`` and ``xy_range`` is ``XYRange``. ISIS mixes sphere and ellipsoid
formulas per projection and converts latitudes to planetographic where its formulas
need that; the same is done here, including ISIS's quirks (each is commented where it
is reproduced), because csm2map must produce cam2map's grids.

Points ISIS cannot project come back as NaN (ISIS's ``IsGood() == false``).

This module is the entry point (the factory); the base class and helpers are in
``base``, the projections in ``cylindrical`` / ``conformal`` / ``azimuthal``, ISIS's
boundary search in ``range_search``, the CRS builder in ``crs`` and the list of names
(which ``mapfile`` reads too) in ``names``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..errors import MapFileError, ProjectionError
from .azimuthal import LambertAzimuthalEqualArea, Orthographic, PointPerspective
from .base import (
    MapProjection,
    to_180_domain,
    to_360_domain,
    to_planetocentric,
    to_planetographic,
)
from .conformal import (
    LambertConformal,
    Mercator,
    PolarStereographic,
    TransverseMercator,
)
from .cylindrical import (
    Equirectangular,
    ObliqueCylindrical,
    SimpleCylindrical,
    Sinusoidal,
)
from .mapfile import normalise_mapping
from .names import SUPPORTED_PROJECTIONS

__all__ = [
    "MapProjection",
    "projection_from_mapping",
    "to_planetographic",
    "to_planetocentric",
    "to_360_domain",
    "to_180_domain",
]


_CLASSES: dict[str, type[MapProjection]] = {
    cls.name: cls for cls in (
        Equirectangular, Sinusoidal, SimpleCylindrical, PolarStereographic, Orthographic,
        Mercator, TransverseMercator, LambertConformal, LambertAzimuthalEqualArea,
        PointPerspective, ObliqueCylindrical)
}

def _fill_defaults(cls: type[MapProjection], m: dict[str, Any]) -> dict[str, Any]:
    """ISIS's allowDefaults: centres from the middle of the Min/Max range keywords."""
    out = dict(m)
    have_range = all(k in m for k in ("MinimumLatitude", "MaximumLatitude",
                                       "MinimumLongitude", "MaximumLongitude"))
    if have_range:
        mid_lat = (m["MinimumLatitude"] + m["MaximumLatitude"]) / 2.0
        mid_lon = (m["MinimumLongitude"] + m["MaximumLongitude"]) / 2.0
        if "CenterLongitude" in cls._required and cls is not ObliqueCylindrical:
            out.setdefault("CenterLongitude", mid_lon)
        if "CenterLatitude" in cls._required:
            if cls is PolarStereographic:
                out.setdefault("CenterLatitude", 90.0 if mid_lat > 0.0 else -90.0)
            else:
                out.setdefault("CenterLatitude", mid_lat)
    if cls is TransverseMercator:
        out.setdefault("ScaleFactor", 1.0)
    return out


def projection_from_mapping(mapping: Mapping[str, Any], allow_defaults: bool = False
                            ) -> MapProjection:
    """Build the projection a Mapping group describes.

    ``allow_defaults`` fills centre keywords from the Minimum/Maximum range keywords
    (and ScaleFactor 1) as ISIS does; otherwise a missing keyword is a
    :class:`MapFileError` naming it. Unknown projections raise :class:`ProjectionError`.
    """
    m = normalise_mapping(mapping)
    name = m.get("ProjectionName")
    if name is None:
        raise MapFileError("Mapping keyword ProjectionName is missing; add it to the map file")
    cls = _CLASSES.get(name)
    if cls is None:
        raise ProjectionError(f"projection {name!r} is not supported; use one of "
                              f"{', '.join(SUPPORTED_PROJECTIONS)}")
    if allow_defaults:
        m = _fill_defaults(cls, m)
    return cls(m)
