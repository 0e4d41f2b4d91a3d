"""The isistools command line: ISIS-style parameters, GNU flags, one-line errors."""

from __future__ import annotations

import json
import sys

import pytest

from csm2map_core.cli import main
from csm2map_core.cli.options import isis_style_to_flags
from csm2map_core.errors import OptionError
from csm2map_core.job.params import Cam2MapParameters


def test_isis_key_values_become_flags():
    argv, seen = isis_style_to_flags(
        ["TO=out.tif", "from=in.cub", "MAP=x.map", "pixres=MPP", "resolution=10", "--dense"],
        ("map", "pixres", "resolution"), positional=("from", "to"))
    assert argv == ["in.cub", "out.tif", "--map", "x.map", "--pixres", "MPP",
                    "--resolution", "10", "--dense"]
    assert seen == {"from", "to", "map", "pixres", "resolution"}


def test_unknown_keys_and_paths_with_equals_are_left_alone():
    argv, seen = isis_style_to_flags(["a=b.cub", "weird=1"], ("map",), positional=("from",))
    assert argv == ["a=b.cub", "weird=1"] and not seen


def test_parameters_check_their_values():
    with pytest.raises(OptionError, match="RESOLUTION"):
        Cam2MapParameters(input="x.cub", pixres="mpp")
    with pytest.raises(OptionError, match="interpolation"):
        Cam2MapParameters(input="x.cub", interp="lanczos")
    with pytest.raises(OptionError, match="warp-tile"):
        Cam2MapParameters(input="x.cub", warp_tile=128)
    p = Cam2MapParameters(input="x.cub", interp="CUBICCONVOLUTION")
    assert p.interp == "bicubic"


def test_help_describes_both_call_styles(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["csm2map", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "from=IN.cub" in out and "--map" in out and "equirectangular" in out
    for flag in ("--shape-model", "--clip-to-footprint", "--warp", "--warp-tile", "--isd",
                 "--kernel", "--format", "--jobs", "--quiet", "--step", "--dense",
                 "--validate", "--projection", "--minlat", "--interp"):
        assert flag in out


def test_wrong_option_is_one_line_and_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["csm2map", "in.cub", "out.tif", "--bogus"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--bogus" in err and "--help" in err


def test_bad_isis_value_is_one_line(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["csm2map", "from=in.cub", "to=out.tif", "defaultrange=everywhere"])
    assert exc.value.code == 2
    assert "defaultrange" in capsys.readouterr().err


def test_missing_input_cube_is_our_error(tmp_path, capsys):
    code = main(["csm2map", str(tmp_path / "nothere.cub"), str(tmp_path / "out.tif"), "-q"])
    err = capsys.readouterr().err.strip()
    assert code == 1 and len(err.splitlines()) == 1 and "nothere.cub" in err
    assert not list(tmp_path.iterdir())


def test_output_in_a_missing_folder_fails_before_work(tmp_path, capsys):
    code = main(["csm2map", str(tmp_path / "in.cub"), str(tmp_path / "no" / "out.tif"), "-q"])
    err = capsys.readouterr().err
    assert code == 1 and "does not exist" in err


def test_cube_info_text_and_json(data_dir, capsys):
    cube = data_dir / "galileo" / "5165r.map.cub"
    assert main(["cube-info", str(cube), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["dimensions"] == "1278 samples x 886 lines x 1 bands"
    assert info["pixel_type"] == "UnsignedByte"
    assert info["projected"] is True
    assert info["Mapping"]["ProjectionName"] == "Sinusoidal"
    assert info["target"] == "EUROPA"
    assert main(["cube-info", str(data_dir / "ctx" / "B10_013341_1010_XN_79S172W.cub")]) == 0
    out = capsys.readouterr().out
    assert "InstrumentPointing" in out and "naif_keywords" in out and "present" in out


def test_version_names_the_stack(capsys):
    with pytest.raises(SystemExit):
        main(["--version"])
    out = capsys.readouterr().out
    assert "csm2map" in out and "PROJ" in out and "GDAL" in out


def test_package_root_exports_the_engine_lazily():
    import subprocess
    import sys

    import csm2map_core

    assert csm2map_core.open_cube.__module__ == "csm2map_core.cube.reader"
    assert csm2map_core.Projector.__module__ == "csm2map_core.job.pipeline"
    with pytest.raises(AttributeError):
        csm2map_core.not_a_name  # noqa: B018
    # Importing the package alone does not pull in numba (the CLI's --help stays fast).
    code = "import sys, csm2map_core; print('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.stdout.strip() == "False"


def test_progress_bar_only_on_a_terminal(monkeypatch) -> None:
    """No bar (and no rich) into logs and pipes; a bar on a terminal; none with --quiet."""
    from csm2map_core.cli.progress import progress_reporter

    monkeypatch.setattr(sys.stderr, "isatty", lambda: False, raising=False)
    with progress_reporter() as callback:
        assert callback is None
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    with progress_reporter() as callback:
        assert callable(callback)
        callback("projecting", 1, 2)
    with progress_reporter(quiet=True) as callback:
        assert callback is None


@pytest.mark.parametrize("args, named", [
    (["--isis", "{tmp}/nope.cub"], "nope.cub"),
    (["map={tmp}/nonexistent.map"], "nonexistent.map"),
    (["--dem", "{tmp}/nodem.cub"], "nodem.cub"),
    (["--dem-dir", "{tmp}/nofolder"], "nofolder"),
    (["--state", "{tmp}/nostate.json"], "nostate.json"),
])
def test_viewer_with_a_missing_file_fails_before_serving(tmp_path, args, named):
    """``csm2map-view IN.cub map=/nonexistent.map`` (and any other path that does not
    exist): one line on stderr naming it, exit 1, no server (before: a page opened)."""
    import subprocess
    from pathlib import Path

    demo = Path(__file__).resolve().parents[1] / "assets" / "demo_frame.cub"
    res = subprocess.run([sys.executable, "-m", "csm2map_core", "csm2map-view", str(demo),
                          *[a.format(tmp=tmp_path) for a in args], "--no-browser"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 1
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and named in lines[0], res.stderr
    assert "csm2map-view: error:" in lines[0] and "http://" not in res.stdout


def test_viewer_help_describes_every_option(capsys):
    """``csm2map-view --help``: every option says what it does (before: most had no
    description), the address option says who can reach the viewer."""
    from csm2map_core.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    view = sub.choices["csm2map-view"]
    bare = [a.option_strings or a.dest for a in view._actions if not a.help]
    assert not bare, bare
    with pytest.raises(SystemExit):
        main(["csm2map-view", "--help"])
    out = capsys.readouterr().out
    for flag in ("--address", "--allow-websocket-origin", "--dem", "--dem-dir", "--warp",
                 "--warp-tile", "--clip-to-footprint", "--state", "--kernel"):
        assert flag in out
    assert "127.0.0.1" in out


def test_viewer_warns_when_served_beyond_this_machine(monkeypatch, capsys):
    """``--address 0.0.0.0`` is taken, deliberately, with a warning on stderr."""
    import viewer.serve

    served = {}
    monkeypatch.setattr(viewer.serve, "serve_viewer", lambda *a, **kw: served.update(kw))
    assert main(["csm2map-view", "--address", "0.0.0.0", "--no-browser", "--port", "1"]) == 0
    assert served["address"] == "0.0.0.0"
    err = capsys.readouterr().err
    assert "warning: serving on 0.0.0.0" in err and "whoever reaches" in err


def test_one_settings_type_checks_every_change():
    from csm2map_core.demo import demo_cube
    from csm2map_core.job.pipeline import Projector

    projector = Projector.from_cube(demo_cube())
    assert projector.params.step == 16 and projector.params.trim is False
    with pytest.raises(OptionError, match="--step 3: use a power of two"):
        projector.with_params(step=3)
    with pytest.raises(OptionError, match="--warp 'x': use exact or isis"):
        projector.with_params(warp="x")
    nearest = projector.with_params(interp="nearest")
    assert nearest.params.interp == "nearest" and nearest.grid is projector.grid
    request = projector.params.grid_request()
    assert (request.pixres, request.defaultrange, request.map_file) == ("camera", "minimize",
                                                                        None)


def test_trim_is_read_from_the_grid_of_the_projector():
    from csm2map_core.demo import demo_cube
    from csm2map_core.job.pipeline import Projector

    plain = Projector.from_cube(demo_cube(), defaultrange="camera")
    assert plain.trim_range is None
    trimmed = plain.with_params(trim=True)
    m = trimmed.grid.mapping
    assert trimmed.trim_range == (m["MinimumLatitude"], m["MaximumLatitude"],
                                  m["MinimumLongitude"], m["MaximumLongitude"])
    assert Projector.from_cube(demo_cube(), trim=True).trim_range is None  # MINIMIZE: no TRIM


@pytest.mark.parametrize("style, expected, projection", [
    ("isis", "MAP not given: cam2map's default, ISIS's sinusoidal template", "Sinusoidal"),
    ("gnu", "no map file given: Equirectangular of the cube's target", "Equirectangular"),
])
def test_the_default_map_is_said_on_the_terminal_and_in_the_sidecar(style, expected,
                                                                     projection, tmp_path,
                                                                     capsys):
    from csm2map_core.demo import demo_cube
    from csm2map_core.projection.mapfile import load_mapping

    out = tmp_path / "out.tif"
    call = ([f"from={demo_cube()}", f"to={out}"] if style == "isis"
            else [str(demo_cube()), str(out)])
    assert main(["csm2map", *call]) == 0
    err = capsys.readouterr().err
    assert f"isistools csm2map: {expected}" in err
    side = out.with_suffix(".pvl").read_text()
    assert side.startswith(f"/* {expected}") and load_mapping(out.with_suffix(".pvl"))[
        "ProjectionName"] == projection
    # quiet: nothing on the terminal; a map given: no note anywhere
    assert main(["csm2map", *call, "--map", "sinusoidal.map", "-q"]) == 0
    assert capsys.readouterr().err == "" and not out.with_suffix(".pvl").read_text().startswith(
        "/*")


def test_project_says_its_default_map():
    from csm2map_core import project
    from csm2map_core.demo import demo_cube

    da = project(demo_cube())
    assert da.attrs["ProjectionName"] == "Equirectangular"
    assert da.attrs["map_default"].startswith("no map file given: Equirectangular")
    assert "map_default" not in project(demo_cube(), map="sinusoidal.map").attrs


def test_the_console_says_once_that_kernels_compile_on_a_first_run(capsys):
    """A first run compiles csm2map's kernels for a minute: the console says so, once
    (the viewer's console too: ``always``, as its stderr is a log); other code's
    compilations say nothing."""
    import numba

    from csm2map_core.cli.progress import COMPILING, compile_notice

    def ours(x):
        return x + 1

    def theirs(x):
        return x - 1

    ours.__module__ = "csm2map_core.fresh_kernel"  # a kernel of ours, never compiled yet
    theirs.__module__ = "elsewhere"
    with compile_notice(always=True):
        numba.njit(theirs)(1)
        assert capsys.readouterr().err == ""
        kernel = numba.njit(ours)
        assert kernel(1) == 2 and kernel(2.5) == 3.5  # two compilations
    err = capsys.readouterr().err
    assert err.count(COMPILING) == 1 and "first run only" in err, err
