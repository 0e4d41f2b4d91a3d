"""The optional ale ISD backend: used where ale is importable, named where it is not."""

from __future__ import annotations

import importlib.util

import pytest
from conftest import data_root, need

from csm2map_core.cli import main
from csm2map_core.errors import BackendUnavailableError
from csm2map_core.isd import isd_from_cube

GALILEO = data_root() / "galileo" / "5165r.cub"
HAVE_ALE = importlib.util.find_spec("ale") is not None


@pytest.mark.skipif(HAVE_ALE, reason="ale is installed here")
def test_without_ale_the_error_names_it_and_how_to_get_it(tmp_path, capsys):
    cube = need(GALILEO)
    with pytest.raises(BackendUnavailableError, match="conda install -c conda-forge ale"):
        isd_from_cube(cube, backend="ale")
    out = tmp_path / "out.tif"
    assert main(["csm2map", str(cube), str(out), "--isd-backend", "ale", "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "--isd-backend ale needs ale" in err and err.count("\n") == 1
    assert not out.exists()


@pytest.mark.skipif(not HAVE_ALE, reason="ale is not importable (conda-forge only)")
def test_ale_backend_builds_an_isd():
    isd = isd_from_cube(need(data_root() / "ctx" / "B10_013341_1010_XN_79S172W.cub"),
                        backend="ale")
    assert isd["name_model"] == "USGS_ASTRO_LINE_SCANNER_SENSOR_MODEL"


def test_unknown_backend_is_an_option_error(capsys):
    with pytest.raises(SystemExit) as e:
        main(["isd", str(need(GALILEO)), "--isd-backend", "usgs"])
    assert e.value.code == 2 and "invalid choice" in capsys.readouterr().err
