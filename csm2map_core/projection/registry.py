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
``base``, the projections in ``cylindrical`` / ``pseudocylindrical`` / ``conformal`` /
``azimuthal`` / ``equatorial_azimuthal``, ISIS's boundary search in ``range_search``, the
CRS builder in ``crs`` and the list of names (which ``mapfile`` reads too) in ``names``.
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
from .equatorial_azimuthal import LunarAzimuthalEqualArea, UpturnedEllipsoidTransverseAzimuthal
from .mapfile import normalise_mapping
from .names import RING_PROJECTIONS, SUPPORTED_PROJECTIONS
from .pseudocylindrical import Mollweide, Robinson

__all__ = [
    "MapProjection",
    "projection_from_mapping",
    "projection_class",
    "projection_defaults",
    "check_isis_keywords",
    "to_planetographic",
    "to_planetocentric",
    "to_360_domain",
    "to_180_domain",
]


_CLASSES: dict[str, type[MapProjection]] = {
    cls.name: cls for cls in (
        Equirectangular, Sinusoidal, SimpleCylindrical, PolarStereographic, Orthographic,
        Mercator, TransverseMercator, LambertConformal, LambertAzimuthalEqualArea,
        PointPerspective, ObliqueCylindrical, Robinson, Mollweide, LunarAzimuthalEqualArea,
        UpturnedEllipsoidTransverseAzimuthal)
}


def projection_class(name: Any, source: str | None = None) -> type[MapProjection]:
    """The class of an ISIS ProjectionName (ISIS's spelling, see ``names``).

    Raises :class:`ProjectionError` naming the projection for one ISIS does not know,
    and for ISIS's ring-plane projections, which cam2map does not take; ``source``
    (the map file) starts the message.
    """
    cls = _CLASSES.get(name)
    if cls is not None:
        return cls
    where = f"{source}: " if source else ""
    if name in RING_PROJECTIONS:
        raise ProjectionError(f"{where}ProjectionName {name} is one of ISIS's ring-plane "
                              "projections (ringscam2map, not cam2map); csm2map maps body "
                              "surfaces: use one of " + ", ".join(SUPPORTED_PROJECTIONS))
    raise ProjectionError(f"{where}ProjectionName {name!r} is not a projection ISIS knows; "
                          "use one of " + ", ".join(SUPPORTED_PROJECTIONS))


def check_isis_keywords(mapping: Mapping[str, Any], source: str = "the map file") -> None:
    """Refuse, as cam2map does, a Mapping group without a keyword its projection needs
    and ISIS cannot put in by itself (PointPerspective's Distance, ...).

    Raises :class:`MapFileError` naming the keywords, or :class:`ProjectionError` for
    a projection ISIS does not know.
    """
    cls = projection_class(mapping.get("ProjectionName"), source)
    missing = [k for k in cls.keywords_without_default() if k not in mapping]
    if missing:
        one = len(missing) == 1
        raise MapFileError(
            f"{source}: Mapping keyword{'' if one else 's'} {', '.join(missing)} "
            f"{'is' if one else 'are'} missing: {cls.name} needs {'it' if one else 'them'} "
            "and ISIS has no default (cam2map refuses this map too); add "
            f"{'it' if one else 'them'} to the map file")


def projection_defaults(mapping: Mapping[str, Any]) -> dict[str, float]:
    """The keywords ISIS's projection constructor fills in (allowDefaults) that the
    normalised Mapping group lacks: centres from the middle of the range, and so on."""
    return projection_class(mapping.get("ProjectionName")).isis_defaults(mapping)


def projection_from_mapping(mapping: Mapping[str, Any], allow_defaults: bool = False
                            ) -> MapProjection:
    """Build the projection a Mapping group describes.

    ``allow_defaults`` fills in what ISIS's constructor does (:func:`projection_defaults`:
    centres from the Minimum/Maximum range keywords, ScaleFactor 1, ...); otherwise a
    missing keyword is a :class:`MapFileError` naming it. Unknown projections raise
    :class:`ProjectionError`.
    """
    m = normalise_mapping(mapping)
    name = m.get("ProjectionName")
    if name is None:
        raise MapFileError("Mapping keyword ProjectionName is missing; add it to the map file")
    cls = projection_class(name)
    if allow_defaults:
        m = {**m, **cls.isis_defaults(m)}
    return cls(m)
