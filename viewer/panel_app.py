"""The viewer as a Panel script, for ``panel serve`` and for notebooks.

    panel serve viewer/panel_app.py --args IN.cub --isis ISIS.cub [csm2map options]
    panel serve viewer/panel_app.py            # the demo

In a notebook: ``from viewer.panel_app import build_app; build_app("IN.cub", isis=...)``.
The loaded inputs are cached per process, so that every session (``panel serve`` runs
this script once per session) shares one projector.
"""

from __future__ import annotations

import sys
from typing import Any

import panel as pn

from viewer.paths import AllowedFiles  # absolute: `panel serve` runs this as a script
from viewer.serve import load_data, make_app

__all__ = ["build_app", "parse_args"]


def _namespace(argv: list[str]):
    import argparse

    from csm2map_core.cli import view_cmd

    parser = argparse.ArgumentParser(prog="panel serve viewer/panel_app.py --args")
    view_cmd.register(parser.add_subparsers(dest="command"))
    argv, isis_style = view_cmd.rewrite(list(argv))
    args = parser.parse_args(["csm2map-view", *argv])
    args.isis_style = isis_style
    view_cmd.check_paths(args)
    return args


def parse_args(argv: list[str]) -> tuple[Any, str | None]:
    """(Cam2MapParameters or None for the demo, ISIS product) from csm2map-view's
    command-line arguments (the same parser as ``isistools csm2map-view``)."""
    from csm2map_core.job.params import Cam2MapParameters

    args = _namespace(argv)
    params = Cam2MapParameters.from_namespace(args) if args.input else None
    return params, args.isis


def allowed_dems(argv: list[str]) -> AllowedFiles:
    """The DEMs the command line allows the page to offer (--dem, --dem-dir,
    --shape-model)."""
    args = _namespace(argv)
    return AllowedFiles.for_dems(args.dem, args.dem_dir, args.shape_model)


def build_app(cube: Any = None, isis: str | None = None, *, dems: AllowedFiles | None = None,
              **csm2map_params: Any):
    """A viewer of ``cube`` (path or Cam2MapParameters; None: the demo)."""
    key = f"csm2map-view:{cube!r}:{isis!r}:{dems!r}:{sorted(csm2map_params.items())!r}"
    data = pn.state.as_cached(key, lambda: load_data(cube, isis, dems=dems, **csm2map_params))
    return make_app(data)


if pn.state.served or __name__.startswith("bokeh_app"):
    pn.extension()
    _params, _isis = parse_args(sys.argv[1:])
    build_app(_params, _isis, dems=allowed_dems(sys.argv[1:])).servable(title="csm2map viewer")
