"""The files a page may open: only those the command line allowed, by name.

A served page is reachable by whoever can reach its port, and a link or a page input
is text anyone can type. So the page never passes a path to the engine: it names one of
the files allowed at start (``--dem FILE``, the DEM cubes of ``--dem-dir DIR``, the
``--shape-model`` given), and this module maps the name to the path. A name that is not
on the list (``/etc/passwd``, ``../x.cub``, a symbolic link leading out of the folder)
is refused without touching the file system, so the refusal says nothing about what
exists on the server.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from csm2map_core.errors import OptionError

__all__ = ["AllowedFiles", "DEM_SUFFIXES"]

log = logging.getLogger(__name__)

#: What a DEM folder lists: ISIS cubes.
DEM_SUFFIXES = (".cub",)


def _inside(path: Path, folder: Path) -> bool:
    """True when ``path`` (resolved: links followed) lies in ``folder`` (resolved)."""
    try:
        return os.path.commonpath([path, folder]) == str(folder)
    except ValueError:  # different drives
        return False


@dataclass
class AllowedFiles:
    """Names the page may use -> the files they stand for.

    ``files`` are given one by one (their names are their file names, or
    ``parent/name`` where two share a name); ``folder`` adds the DEM cubes directly in it
    (links that lead out of it left out), listed when asked (:meth:`names`)."""

    files: dict[str, Path] = field(default_factory=dict)
    folder: Path | None = None

    @classmethod
    def for_dems(cls, dems: Iterable[str | os.PathLike[str]] = (),
                 folder: str | os.PathLike[str] | None = None,
                 shape_model: str | None = None) -> AllowedFiles:
        """The DEMs of ``--dem`` (and of ``--shape-model`` when it is a path) and the
        folder of ``--dem-dir``."""
        paths = [Path(d) for d in dems]
        if shape_model and shape_model.strip().lower() not in ("auto", "ellipsoid"):
            paths.append(Path(shape_model))
        files: dict[str, Path] = {}
        for path in paths:
            path = path.absolute()
            name = path.name
            if name in files and files[name] != path:
                name = f"{path.parent.name}/{path.name}"
            files[name] = path
        return cls(files, Path(folder).resolve() if folder is not None else None)

    def names(self) -> list[str]:
        """Every name the page may offer (the folder listed now)."""
        return sorted({*self.files, *self._listing()})

    def _listing(self) -> dict[str, Path]:
        folder = self.folder
        if folder is None:
            return {}
        out: dict[str, Path] = {}
        try:
            entries = list(folder.iterdir())
        except OSError as exc:
            log.warning("DEM folder %s cannot be listed: %s", folder, exc)
            return {}
        for entry in entries:
            if entry.suffix.lower() not in DEM_SUFFIXES:
                continue
            real = entry.resolve()
            if _inside(real, folder) and real.is_file():
                out[entry.name] = real
        return out

    def resolve(self, name: str) -> Path:
        """The file a name stands for; OptionError for a name not allowed (checked
        against the lists only: nothing is looked up on disk for it)."""
        if name in self.files:
            return self.files[name]
        if self.folder is not None and "/" not in name and "\\" not in name \
                and name not in ("", ".", ".."):
            listed = self._listing().get(name)
            if listed is not None:
                return listed
        raise OptionError(f"{name!r} is not one of the DEMs this viewer was started with; "
                          "start it with --dem FILE or --dem-dir DIR to offer others")

    def name_of(self, path: str | os.PathLike[str]) -> str | None:
        """The name of an allowed file given by path (None: not allowed)."""
        target = Path(path).absolute()
        for name, p in self.files.items():
            if p == target:
                return name
        if self.folder is not None:
            real = target.resolve()
            for name, p in self._listing().items():
                if p == real:
                    return name
        return None
