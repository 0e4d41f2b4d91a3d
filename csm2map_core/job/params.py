"""The parameters of one csm2map job, checked once, whichever way they were given."""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field, fields
from pathlib import Path

from ..errors import OptionError

__all__ = ["Cam2MapParameters", "INTERP_ALIASES", "normalise_interp"]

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


def normalise_interp(name: str) -> str:
    """``nearest`` | ``bilinear`` | ``bicubic`` for any accepted spelling."""
    try:
        return INTERP_ALIASES[name.strip().lower()]
    except KeyError:
        raise OptionError(
            f"unknown interpolation {name!r}: use nearest, bilinear or bicubic"
        ) from None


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
        if self.step < 1:
            raise OptionError(f"--step {self.step}: the coarse-grid step must be >= 1")
        if self.warp not in ("exact", "isis"):
            raise OptionError(f"--warp {self.warp!r}: use exact or isis")
        if self.warp_tile is not None and (self.warp != "isis" or self.warp_tile < 4):
            raise OptionError("--warp-tile N needs --warp isis and N >= 4")
        if self.jobs is not None and self.jobs < 1:
            raise OptionError(f"--jobs {self.jobs}: must be >= 1")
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

    def check_output(self) -> None:
        """Fail before any work when the output cannot be written."""
        from ..writers import check_output_path

        if self.output is None:
            raise OptionError("no output file given: add TO=<file> (or a second argument)")
        check_output_path(self.output)

    @classmethod
    def from_namespace(cls, args: argparse.Namespace) -> Cam2MapParameters:
        """Build from the ``isistools csm2map`` (or ``csm2map-view``) namespace."""
        values = {f.name: getattr(args, f.name) for f in fields(cls) if hasattr(args, f.name)}
        values["input"] = Path(args.input)
        values["output"] = Path(args.output) if getattr(args, "output", None) else None
        values["map_file"] = Path(args.map) if getattr(args, "map", None) else None
        values["isd"] = Path(args.isd) if getattr(args, "isd", None) else None
        values["kernels"] = tuple(Path(k) for k in getattr(args, "kernel", []) or [])
        values["isis_style"] = bool(getattr(args, "isis_style", False))
        if getattr(args, "pixres", None) is None:
            values["pixres"] = "mpp" if getattr(args, "resolution", None) else "camera"
        return cls(**{k: v for k, v in values.items() if v is not None})
