"""The parameters of one csm2map job, checked once, whichever way they were given."""

from __future__ import annotations

import argparse
import os
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import OptionError

if TYPE_CHECKING:
    from ..grid.build import GridRequest

__all__ = ["Cam2MapParameters", "INTERP_ALIASES", "normalise_interp", "parse_yes_no"]

#: Every spelling of an interpolation we accept -> our name (ISIS's names included).
INTERP_ALIASES = {
    "nearest": "nearest",
    "nearestneighbor": "nearest",
    "bilinear": "bilinear",
    "bicubic": "bicubic",
    "cubic": "bicubic",
    "cubicconvolution": "bicubic",
}
FORMATS = ("gtiff", "cog", "isis")
COMPRESSIONS = ("zstd", "deflate", "lzw", "none")

_TRUE = {"yes", "y", "true", "t", "1", "on"}
_FALSE = {"no", "n", "false", "f", "0", "off"}

#: cam2map's names (and the CLI's option spellings) that differ from the field names.
_ALIASES = {"from": "input", "to": "output", "map": "map_file", "kernel": "kernels"}
_PATHS = ("input", "output", "map_file", "isd", "state")
_FLAGS = ("matchmap", "trim", "occlusion", "dense", "validate", "clip_to_footprint",
          "isis_style")
_FLOATS = ("resolution", "minlat", "maxlat", "minlon", "maxlon")
_INTEGERS = ("step", "warp_tile", "jobs")
_CHOICES = ("pixres", "defaultrange", "lonseam", "warp", "format", "compress")


def normalise_interp(name: str) -> str:
    """``nearest`` | ``bilinear`` | ``bicubic`` for any accepted spelling."""
    try:
        return INTERP_ALIASES[name.strip().lower()]
    except KeyError:
        raise OptionError(
            f"unknown interpolation {name!r}: use nearest, bilinear or bicubic"
        ) from None


def parse_yes_no(value: str | bool) -> bool:
    """ISIS booleans: yes/no, true/false, 1/0, on/off (any case); a bool as it is."""
    if isinstance(value, bool):
        return value
    text = str(value).strip().lower()
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    raise OptionError(f"expected yes or no, got {value!r}")


def _option_value(name: str, value: Any) -> Any:
    """One parameter's value as the field holds it (ISIS text converted; None: unset)."""
    if isinstance(value, str) and not value.strip():
        return None  # ISIS ``KEY=`` with nothing after it: the parameter is not given
    if name in _FLAGS:
        return parse_yes_no(value)
    if name in _CHOICES:
        return str(value).strip().lower()
    converters: dict[str, Any] = {**dict.fromkeys(_PATHS, Path),
                                  **dict.fromkeys(_FLOATS, float),
                                  **dict.fromkeys(_INTEGERS, int)}
    if name == "kernels":
        items = [value] if isinstance(value, (str, os.PathLike)) else value
        return tuple(Path(k) for k in items)
    if name not in converters:
        return value
    try:
        return converters[name](value)
    except (TypeError, ValueError):
        raise OptionError(f"{name}={value!r}: not a valid {name} (expected "
                          f"{converters[name].__name__})") from None


@dataclass(frozen=True)
class Cam2MapParameters:
    """What cam2map (and csm2map's own options) were asked to do.

    ``map_file`` None means: ISIS's sinusoidal template for an ISIS-style call, or an
    equirectangular projection of the cube's target centred on the image otherwise
    (``projection`` names another ISIS projection for that generated map).
    """

    input: Path
    output: Path | None = None
    map_file: Path | None = None
    matchmap: bool = False
    pixres: str = "camera"
    resolution: float | None = None
    defaultrange: str = "minimize"
    minlat: float | None = None
    maxlat: float | None = None
    minlon: float | None = None
    maxlon: float | None = None
    trim: bool = False
    occlusion: bool = False
    lonseam: str = "auto"
    interp: str = "bicubic"
    projection: str | None = None
    isis_style: bool = False
    step: int = 16
    dense: bool = False
    validate: bool = False
    clip_to_footprint: bool = False
    shape_model: str = "auto"
    warp: str = "exact"
    warp_tile: int | None = None
    isd: Path | None = None
    #: a usgscsm model state file (text, ASP's .adjusted_state.json, msgpack): the
    #: camera instead of the cube's (docs/csm_state.md)
    state: Path | None = None
    isd_backend: str = "native"
    kernels: tuple[Path, ...] = field(default_factory=tuple)
    format: str | None = None
    compress: str = "zstd"
    jobs: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "interp", normalise_interp(self.interp))
        if self.pixres not in ("camera", "map", "mpp", "ppd"):
            raise OptionError(f"PIXRES={self.pixres!r}: use camera, map, mpp or ppd")
        if self.pixres in ("mpp", "ppd") and not (self.resolution and self.resolution > 0):
            raise OptionError(f"PIXRES={self.pixres.upper()} needs RESOLUTION=<positive number>")
        if self.defaultrange not in ("minimize", "camera", "map"):
            raise OptionError(
                f"DEFAULTRANGE={self.defaultrange!r}: use minimize, camera or map"
            )
        if self.lonseam not in ("auto", "error", "continue"):
            raise OptionError(f"LONSEAM={self.lonseam!r}: use auto, error or continue")
        from ..grid.parallel import STRIP  # here: the grid stage loads numba

        if self.step < 1 or self.step & (self.step - 1) or self.step > STRIP:
            # blocks and strips are multiples of STRIP pixels: each then starts on a
            # node of the coarse grid, and the product does not depend on how it is cut
            raise OptionError(f"--step {self.step}: use a power of two from 1 to {STRIP}")
        if self.warp not in ("exact", "isis"):
            raise OptionError(f"--warp {self.warp!r}: use exact or isis")
        if self.warp_tile is not None and (self.warp != "isis" or self.warp_tile < 4):
            raise OptionError("--warp-tile N needs --warp isis and N >= 4")
        if self.jobs is not None and self.jobs < 1:
            raise OptionError(f"--jobs {self.jobs}: must be >= 1")
        if self.isd is not None and self.state is not None:
            raise OptionError("give --isd or --state, not both")
        if self.matchmap and self.map_file is None:
            raise OptionError("MATCHMAP=yes needs MAP=<a map-projected cube>")
        if self.compress not in COMPRESSIONS:
            raise OptionError(f"--compress {self.compress!r}: use {', '.join(COMPRESSIONS)}")
        if self.format is not None and self.format not in FORMATS:
            raise OptionError(f"--format {self.format!r}: use gtiff, cog or isis")
        for name in ("minlat", "maxlat"):
            value = getattr(self, name)
            if value is not None and not -90.0 <= value <= 90.0:
                raise OptionError(f"{name.upper()}={value}: latitudes lie in [-90, 90]")

    @property
    def output_format(self) -> str:
        """gtiff, cog or isis: the explicit choice, else from the output's extension."""
        if self.format:
            return self.format
        suffix = self.output.suffix.lower() if self.output else ".tif"
        return "isis" if suffix in (".cub", ".lbl") else "gtiff"

    def grid_request(self) -> GridRequest:
        """What the grid stage needs of these parameters."""
        from ..grid.build import GridRequest

        shared = {f.name for f in fields(GridRequest)} - {"name", "user_range"}
        return GridRequest(name=str(self.input),
                           user_range=(self.minlat, self.maxlat, self.minlon, self.maxlon),
                           **{k: getattr(self, k) for k in shared})

    def map_default(self) -> str | None:
        """Which map a job without MAP= gets, and why (None when a map is given).

        The two call styles differ here, as users of both expect: an ISIS-style call
        (``from=``/``to=``) gets cam2map's own default, ISIS's sinusoidal template; a
        GNU-style call (and :func:`csm2map_core.project`) an equirectangular projection
        of the cube's target centred on the image (``projection`` names another).
        """
        if self.map_file is not None:
            return None
        if self.isis_style:
            return ("MAP not given: cam2map's default, ISIS's sinusoidal template "
                    "(an ISIS-style call, from=/to=)")
        name = self.projection or "Equirectangular"
        return (f"no map file given: {name} of the cube's target centred on the image (a "
                "GNU-style call; map=sinusoidal.map gives cam2map's default)")

    @property
    def output_path(self) -> Path:
        """The output file; OptionError when none was given."""
        if self.output is None:
            raise OptionError("no output file given: add TO=<file> (or a second argument)")
        return self.output

    def check_output(self) -> None:
        """Fail before any work when the output cannot be written."""
        from ..writers import check_output_path

        check_output_path(self.output_path)

    @classmethod
    def from_options(cls, input: str | os.PathLike[str] | None = None, **options: Any
                     ) -> Cam2MapParameters:
        """Build from cam2map's names or the CLI's, as keywords: ``from_options("x.cub",
        map="sinusoidal.map", pixres="mpp", resolution=100, interp="cubicconvolution",
        shape_model="ellipsoid", kernels=[...])``.

        Names are case-insensitive and may use ``-`` for ``_`` (``clip-to-footprint``);
        values may be ISIS text (``"yes"``, ``"100"``); None or an empty string leaves a
        parameter at its default. PIXRES defaults to MPP when a resolution is given.
        """
        known = {f.name for f in fields(cls)}
        values: dict[str, Any] = {}
        if input is not None:
            options = {"input": input, **options}
        for key, value in options.items():
            name = key.strip().lower().replace("-", "_")
            name = _ALIASES.get(name, name)
            if name not in known:
                raise OptionError(f"unknown parameter {key!r}: use cam2map's names (from, "
                                  "to, map, pixres, ...) or csm2map's options")
            value = None if value is None else _option_value(name, value)
            if value is not None:
                values[name] = value
        if "input" not in values:
            raise OptionError("no input cube given: add FROM=<cube> (or a first argument)")
        if "pixres" not in values:
            values["pixres"] = "mpp" if values.get("resolution") else "camera"
        return cls(**values)

    @classmethod
    def from_namespace(cls, args: argparse.Namespace) -> Cam2MapParameters:
        """Build from the ``isistools csm2map`` (or ``csm2map-view``) namespace."""
        names = {f.name for f in fields(cls)} | set(_ALIASES)
        return cls.from_options(**{k: v for k, v in vars(args).items() if k in names})

    def resolved(self) -> Cam2MapParameters:
        """The same parameters with every file that exists here given as an absolute
        path, so that they mean the same in another process or on another machine
        (names that are not files here, such as ISIS's template ``sinusoidal.map``, are
        kept as they are)."""
        def absolute(path: Path | None) -> Path | None:
            # abspath, not resolve: a symbolic link keeps its own name
            return Path(os.path.abspath(path)) if path is not None and path.exists() else path

        changes: dict[str, Any] = {name: absolute(getattr(self, name)) for name in _PATHS}
        if self.output is not None:
            changes["output"] = Path(os.path.abspath(self.output))
        changes["kernels"] = tuple(absolute(k) for k in self.kernels)
        if self.shape_model.lower() not in ("auto", "ellipsoid"):
            changes["shape_model"] = str(absolute(Path(self.shape_model)))
        return replace(self, **changes)
