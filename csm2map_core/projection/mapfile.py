"""ISIS Mapping groups: read them from map files or cube labels, print them like ISIS.

A Mapping group is handled as a plain ``dict`` whose keys are spelled as ISIS spells
them (``ProjectionName``, ``CenterLongitude``, ...). Lengths are metres, angles
degrees, ``PixelResolution`` metres/pixel, ``Scale`` pixels/degree. Text values of the
convention keywords are normalised to ISIS's spelling (``Planetocentric``,
``PositiveEast``) and ``LongitudeDomain`` is the integer 180 or 360.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..cube.label import parse_label, read_label
from ..errors import LabelError, MapFileError
from .names import canonical_projection_name

__all__ = [
    "load_mapping",
    "load_mapping_text",
    "normalise_mapping",
    "update_mapping",
    "default_map_file",
    "find_map_file",
    "shipped_template",
    "shipped_templates",
    "format_mapping",
    "format_number",
    "MAPPING_KEY_ORDER",
]

log = logging.getLogger(__name__)

_TEMPLATES = Path(__file__).resolve().parent / "templates"
_MAX_MAP_FILE = 1 << 20  # map files are a few hundred bytes
_RING_TEMPLATES = {"planar.map", "ringcylindrical.map"}   # ISIS's, for ring planes

# The order in which ISIS's TProjection::Mapping() and the projections append keywords.
MAPPING_KEY_ORDER: tuple[str, ...] = (
    "ProjectionName", "CenterLongitude", "TargetName", "EquatorialRadius", "PolarRadius",
    "LatitudeType", "LongitudeDirection", "LongitudeDomain", "MinimumLatitude",
    "MaximumLatitude", "MinimumLongitude", "MaximumLongitude", "UpperLeftCornerX",
    "UpperLeftCornerY", "PixelResolution", "Scale", "Rotation", "TrueScaleLatitude",
    "CenterLatitude", "CenterLatitudeRadius", "FirstStandardParallel",
    "SecondStandardParallel", "ScaleFactor", "Distance", "PoleLatitude", "PoleLongitude",
    "PoleRotation", "MaximumLibration", "XAxisVector", "YAxisVector", "ZAxisVector",
)

_TEXT_KEYS = {"ProjectionName", "TargetName", "LatitudeType", "LongitudeDirection"}
_LENGTH_KEYS = {"EquatorialRadius", "PolarRadius", "UpperLeftCornerX", "UpperLeftCornerY",
                "CenterLatitudeRadius"}
_VECTOR_KEYS = {"XAxisVector", "YAxisVector", "ZAxisVector"}
_CANONICAL = {k.lower(): k for k in MAPPING_KEY_ORDER}
_CHOICES = {
    "LatitudeType": ("Planetocentric", "Planetographic"),
    "LongitudeDirection": ("PositiveEast", "PositiveWest"),
}
_UNITS = {
    "EquatorialRadius": "meters", "PolarRadius": "meters", "UpperLeftCornerX": "meters",
    "UpperLeftCornerY": "meters", "PixelResolution": "meters/pixel",
    "Scale": "pixels/degree",
}
_KM = {"km", "kilometers", "kilometer", "kilometres", "kilometre"}
_M = {"m", "meters", "meter", "metres", "metre"}


def default_map_file() -> Path:
    """The shipped copy of ISIS's default cam2map template (``sinusoidal.map``)."""
    return _TEMPLATES / "sinusoidal.map"


def shipped_templates() -> list[Path]:
    """csm2map's copies of ISIS's map templates, in file-name order."""
    return sorted(_TEMPLATES.glob("*.map"))


def shipped_template(name: str) -> Path | None:
    """csm2map's copy of the ISIS map template ``name`` (``robinson.map``), or None."""
    path = _TEMPLATES / Path(name).name
    return path if path.suffix == ".map" and path.is_file() else None


def find_map_file(name: str | os.PathLike[str]) -> Path:
    """The file a MAP= value names, as a user of ISIS means it.

    An existing path is itself. A ``$VARIABLE/...`` path is the file it names when the
    variable (or ISIS's data area under ``$ISISDATA``) is set and the file exists.
    Failing that, one of ISIS's template paths (``$ISISROOT/appdata/templates/maps/
    NAME.map``, ``$base/templates/maps/NAME.map``) or a bare ``NAME.map`` is csm2map's
    copy of that template. Otherwise the path is returned as given (and reading it
    says it is missing).
    """
    from ..isd.isisdata import resolve_isis_path

    path = Path(name)
    if path.exists():
        return path
    text = str(name)
    found = resolve_isis_path(text)
    if found is not None:
        return found
    shipped = shipped_template(path.name)
    in_templates = text.startswith("$") and path.parent.as_posix().endswith("templates/maps")
    if shipped is not None and (in_templates or path.name == text):
        log.info("MAP=%s: using csm2map's copy of the ISIS template %s", name, path.name)
        return shipped
    return path


def _find_mapping(node: Any) -> Any | None:
    """Depth-first search for a group named Mapping (ISIS's Pvl::Traverse)."""
    if not hasattr(node, "items"):
        return None
    for key, value in node.items():
        if str(key).lower() == "mapping" and hasattr(value, "items"):
            return value
    for _key, value in node.items():
        if hasattr(value, "items"):
            found = _find_mapping(value)
            if found is not None:
                return found
    return None


def _mapping_of(module: Mapping[str, Any], source: str) -> dict[str, Any]:
    group = _find_mapping(module)
    if group is None:
        if any(str(k).lower() == "projectionname" for k in module.keys()):
            group = module
        else:
            raise MapFileError(f"{source}: no Mapping group and no ProjectionName keyword; "
                               "give a .map file or a map-projected cube")
    return normalise_mapping(group, source)


def load_mapping_text(text: str, source: str = "<text>") -> dict[str, Any]:
    """Parse PVL text holding a Mapping group (or bare Mapping keywords)."""
    try:
        module = parse_label(text, source)
    except LabelError as exc:
        raise MapFileError(f"{source}: not a PVL map file ({_reason(exc)}); "
                           "give a .map file or a map-projected cube") from None
    return _mapping_of(module, source)


def _reason(exc: Exception) -> str:
    text = str(exc)
    inner = text[text.find("(") + 1:text.rfind(")")] if "(" in text else text
    return inner[:160]


def load_mapping(source: str | os.PathLike[str] | Mapping[str, Any]) -> dict[str, Any]:
    """The Mapping group of a ``.map`` PVL file or of a map-projected cube's label.

    ``source`` may also be a dict (it is normalised). Keys come back in ISIS's
    spelling, radii in metres. Raises :class:`MapFileError` naming the file and the problem.
    """
    if isinstance(source, Mapping):
        return normalise_mapping(source, "<mapping>")
    path = Path(source)
    if not path.is_file():
        if path.name.lower() in _RING_TEMPLATES:
            raise MapFileError(f"{path}: not found; {path.name} is ISIS's template of a "
                               "ring-plane projection (for ringscam2map), which csm2map does "
                               "not ship: it maps body surfaces")
        raise MapFileError(f"{path}: map file not found; check the MAP= path")
    try:
        # Cubes and labels: only the label bytes, up to the top-level End.
        module, _text = read_label(path)
    except LabelError:
        # Map files usually end without a top-level End: read the (small) file whole.
        if path.stat().st_size > _MAX_MAP_FILE:
            raise MapFileError(f"{path}: not a map file or cube label (no PVL End within "
                               "the label); give a .map file or a map-projected cube") from None
        raw = path.read_bytes()
        if b"\x00" in raw:
            raise MapFileError(f"{path}: binary data, not a PVL map file; give a .map file "
                               "or a map-projected cube") from None
        return load_mapping_text(raw.decode("latin-1"), str(path))
    mapping = _mapping_of(module, str(path))
    log.debug("read Mapping group of %s: %s", path, mapping.get("ProjectionName"))
    return mapping


def _unit_of(value: Any) -> tuple[Any, str | None]:
    if hasattr(value, "units") and hasattr(value, "value"):
        return value.value, (str(value.units).strip().lower() if value.units else None)
    return value, None


def _number(key: str, value: Any, source: str) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise MapFileError(f"{source}: keyword {key} = {value!r} is not a number") from None


def normalise_mapping(group: Mapping[str, Any], source: str = "<mapping>") -> dict[str, Any]:
    """Return a new dict with ISIS key spelling, metres and normalised text values."""
    out: dict[str, Any] = {}
    for key, value in group.items():
        name = _CANONICAL.get(str(key).lower(), str(key))
        value, unit = _unit_of(value)
        if name in _TEXT_KEYS:
            text = str(value).strip()
            if name in _CHOICES:
                match = [c for c in _CHOICES[name] if c.lower() == text.lower()]
                if not match:
                    raise MapFileError(f"{source}: {name} = {text!r} is invalid; "
                                       f"use {' or '.join(_CHOICES[name])}")
                text = match[0]
            out[name] = text
        elif name == "LongitudeDomain":
            num = _number(name, value, source)
            if num not in (180.0, 360.0):
                raise MapFileError(f"{source}: LongitudeDomain = {value!r} is invalid; "
                                   "use 180 or 360")
            out[name] = int(num)
        elif name in _VECTOR_KEYS:
            seq = value if isinstance(value, list | tuple) else [value]
            out[name] = [_number(name, v, source) for v in seq]
        elif name in MAPPING_KEY_ORDER:
            num = _number(name, value, source)
            if name in _LENGTH_KEYS and unit is not None:
                if unit in _KM:
                    num *= 1000.0
                elif unit not in _M:
                    raise MapFileError(f"{source}: {name} has unit <{unit}>; "
                                       "use <meters> or <kilometers>")
            out[name] = num
        else:
            # Keywords ISIS does not interpret are kept untouched.
            out[name] = value
    if "ProjectionName" in out:
        out["ProjectionName"] = canonical_projection_name(out["ProjectionName"])
    return out


def update_mapping(mapping: Mapping[str, Any], **keywords: Any) -> dict[str, Any]:
    """A normalised copy of ``mapping`` with ``keywords`` set (``None`` deletes a key)."""
    merged = dict(mapping)
    for key, value in keywords.items():
        name = _CANONICAL.get(key.lower(), key)
        merged.pop(name, None)
        if value is not None:
            merged[name] = value
    return normalise_mapping(merged)


def format_number(value: Any) -> str:
    """A number as ISIS prints it in labels: 14 significant digits, ``.0`` on integers."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return str(value)
    if isinstance(value, int):
        return str(value)
    text = f"{value:.14g}"
    if "e" in text:
        mantissa, exponent = text.split("e")
        if "." not in mantissa:
            mantissa += ".0"
        return f"{mantissa}e{exponent}"
    if "." not in text and "n" not in text:
        text += ".0"
    return text


def format_mapping(mapping: Mapping[str, Any], indent: int = 2) -> str:
    """PVL text of ``Group = Mapping ... End_Group`` with ISIS's key order and units."""
    keys = [k for k in MAPPING_KEY_ORDER if k in mapping]
    keys += [k for k in mapping if k not in keys]
    width = max((len(k) for k in keys), default=0)
    pad = " " * indent
    lines = ["Group = Mapping"]
    for key in keys:
        value = mapping[key]
        if isinstance(value, list | tuple):
            text = "(" + ", ".join(format_number(v) for v in value) + ")"
        else:
            text = format_number(value)
        unit = _UNITS.get(key)
        if unit is not None and isinstance(value, int | float):
            text += f" <{unit}>"
        lines.append(f"{pad}{key.ljust(width)} = {text}")
    lines.append("End_Group")
    return "\n".join(lines) + "\n"
