"""ISIS's names of the projections csm2map implements, and their canonical spelling.

A plain list below the Mapping-group code (``mapfile`` spells names as ISIS does) and
the projection classes (``registry`` checks that every class is listed here).
"""

from __future__ import annotations

__all__ = ["SUPPORTED_PROJECTIONS", "RING_PROJECTIONS", "canonical_projection_name"]

#: ISIS's ProjectionName values, in the order the registry lists its classes.
SUPPORTED_PROJECTIONS: tuple[str, ...] = (
    "Equirectangular", "Sinusoidal", "SimpleCylindrical", "PolarStereographic",
    "Orthographic", "Mercator", "TransverseMercator", "LambertConformal",
    "LambertAzimuthalEqualArea", "PointPerspective", "ObliqueCylindrical", "Robinson",
    "Mollweide", "LunarAzimuthalEqualArea", "UpturnedEllipsoidTransverseAzimuthal",
)

#: ISIS's ring-plane projections (RingPlaneProjection: ringscam2map, not cam2map).
RING_PROJECTIONS: tuple[str, ...] = ("Planar", "RingCylindrical")


def canonical_projection_name(name: str) -> str:
    """ISIS's spelling of a projection name (case-insensitive); unknown names unchanged."""
    for known in SUPPORTED_PROJECTIONS + RING_PROJECTIONS:
        if known.lower() == str(name).strip().lower():
            return known
    return str(name).strip()
