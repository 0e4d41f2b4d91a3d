"""ISIS's map templates as csm2map ships them (``templates/``): what each one is, what
it needs, and the Mapping group ``--projection NAME`` stands for.

The files are our own, written from the keyword lists of ISIS's
``appdata/templates/maps``; ``mapfile.find_map_file`` resolves a MAP= value to them.
ISIS's two ring-plane templates (planar, ringcylindrical) are not shipped: they are
for ringscam2map, and a map naming those projections is refused with a message
saying so.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from .mapfile import load_mapping, shipped_templates
from .names import canonical_projection_name
from .registry import projection_class

__all__ = ["TemplateInfo", "list_templates", "projection_mapping"]

@dataclass(frozen=True)
class TemplateInfo:
    """One shipped template: file name, ISIS projection, what ISIS cannot default."""

    name: str
    projection: str
    needs: tuple[str, ...]
    defaults: tuple[str, ...]
    path: Path

    def line(self) -> str:
        """One line of ``--list-templates``."""
        needs = ", ".join(self.needs) if self.needs else "-"
        return (f"{self.name:<34} {self.projection:<38} {needs:<47} "
                f"{'; '.join(self.defaults) or '-'}")


def _describe(cls: Any) -> tuple[str, ...]:
    """What ISIS puts in for the template's projection, briefly."""
    middle = [k for k, how in cls._defaults.items() if how in ("lon", "lat")]
    out = []
    if cls.name == "PolarStereographic":
        middle.remove("CenterLatitude")
        out.append("CenterLatitude = the pole on the range's side")
    if middle:
        out.insert(0, f"{', '.join(middle)} = middle of the range")
    out += [f"{k} = {how:g}" for k, how in cls._defaults.items() if k not in middle
            and not isinstance(how, str)]
    return tuple(out)


@cache
def list_templates() -> tuple[TemplateInfo, ...]:
    """Every shipped template, in file-name order."""
    infos = []
    for path in shipped_templates():
        name = load_mapping(path)["ProjectionName"]
        cls = projection_class(name)
        infos.append(TemplateInfo(path.name, name, cls.keywords_without_default(),
                                  _describe(cls), path))
    return tuple(infos)


def projection_mapping(name: str) -> dict[str, Any]:
    """The Mapping group ``--projection NAME`` means: the shipped template of that name
    (``robinson``, ``ellipsoidtransverseazimuthal.map``) or of that projection
    (``UpturnedEllipsoidTransverseAzimuthal``), else just the ProjectionName.

    Raises :class:`ProjectionError` for a projection ISIS does not know.
    """
    stem = Path(str(name).strip()).name.lower().removesuffix(".map")
    projection = canonical_projection_name(name)
    for info in list_templates():
        if info.name[:-4] == stem or info.projection == projection:
            return load_mapping(info.path)
    return {"ProjectionName": projection_class(projection).name}
