"""pyproj CRSs for ISIS Mapping groups: the body's radii, its IAU_2015 datum where PROJ
knows one with the same radii, otherwise a datum named after the target; a local metric
CRS, saying why, for a projection PROJ has no equal of.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

from ..errors import ProjectionError

__all__ = [
    "build_crs",
    "local_crs",
]


@lru_cache(maxsize=64)
def _iau_geodetic(target: str, a: float, b: float) -> tuple[str, str] | None:
    """The IAU_2015 geographic CRS of a body whose ellipsoid has exactly radii a, b.

    Only CRSs with an east-positive longitude axis qualify: the planetographic IAU
    CRSs of prograde bodies count longitude westward, which GDAL does not expect.
    """
    from pyproj import CRS
    from pyproj.database import query_crs_info
    from pyproj.enums import PJType

    prefix = f"{target.strip().lower()} (2015)"
    for info in query_crs_info(auth_name="IAU_2015", pj_types=PJType.GEOGRAPHIC_2D_CRS):
        if not info.name.lower().startswith(prefix):
            continue
        crs = CRS.from_authority("IAU_2015", info.code)
        ell = crs.ellipsoid
        if ell is None:
            continue
        if (abs(ell.semi_major_metre - a) <= 1e-6 * a
                and abs(ell.semi_minor_metre - b) <= 1e-6 * a):
            if any(ax.direction == "west" for ax in crs.axis_info):
                return "datum", info.code
            return "IAU_2015", info.code
    return None


def _reference_meridian() -> Any:
    """Longitude 0 as an object: pyproj's default, the name "Greenwich", costs a search
    of PROJ's database by name (0.25-0.3 s, measured), for the same result."""
    from pyproj.crs.datum import PrimeMeridian

    return PrimeMeridian.from_json_dict({"type": "PrimeMeridian", "name": "Greenwich",
                                         "longitude": 0,
                                         "id": {"authority": "EPSG", "code": 8901}})


def build_crs(proj4: str, target: Any, a: float, b: float, projection: str) -> Any:
    from pyproj import CRS
    from pyproj.crs import GeographicCRS, ProjectedCRS
    from pyproj.crs.coordinate_system import Ellipsoidal2DCS
    from pyproj.crs.datum import CustomDatum, CustomEllipsoid

    body = str(target).strip().title() if target else "Unknown"
    code = _iau_geodetic(body, a, b) if target else None
    if code is not None and code[0] == "IAU_2015":
        base = CRS.from_authority(*code)
    elif code is not None:
        # Keep the IAU datum (and its identifier) but count longitude eastward.
        datum = CRS.from_authority("IAU_2015", code[1]).datum
        if datum is None:  # every IAU geographic CRS has one
            raise ProjectionError(f"PROJ's IAU_2015:{code[1]} has no datum; update pyproj")
        base = GeographicCRS(name=f"{datum.name} / Ographic, east",
                             datum=datum, ellipsoidal_cs=Ellipsoidal2DCS())
    else:
        ellipsoid = CustomEllipsoid(name=body, semi_major_axis=a, semi_minor_axis=b)
        base = GeographicCRS(name=f"GCS_{body}",
                             datum=CustomDatum(name=f"D_{body}", ellipsoid=ellipsoid,
                                               prime_meridian=_reference_meridian()))
    conversion = CRS.from_proj4(proj4 + " +units=m +no_defs +type=crs").coordinate_operation
    return ProjectedCRS(conversion=conversion, geodetic_crs=base,
                        name=f"{body} {projection}")


def local_crs(target: Any, projection: str, why: str) -> Any:
    """A local (engineering) CRS in metres, east and north, for a projection PROJ lacks.

    It tells a GIS the units and axes but not where the pixels are on the body: its
    remarks say so and why, and name the Mapping group (the sidecar) as the definition.
    """
    from pyproj import CRS

    body = str(target).strip().title() if target else "Unknown"
    remark = (f"ISIS {projection}: no PROJ equivalent ({why}); x/y are ISIS's projection "
              "metres, defined by the ISIS Mapping group (the .pvl sidecar)")
    # WKT2 strings are quoted with doubled quotes inside
    quoted = remark.replace('"', '""')
    return CRS.from_wkt(
        f'ENGCRS["{body} {projection} (ISIS)",EDATUM["{body}"],CS[Cartesian,2],'
        'AXIS["easting (X)",east,ORDER[1],LENGTHUNIT["metre",1]],'
        'AXIS["northing (Y)",north,ORDER[2],LENGTHUNIT["metre",1]],'
        f'REMARK["{quoted}"]]')
