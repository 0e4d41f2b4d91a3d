"""NAIF text kernels: parser, $ISISDATA look-up, explicit kernels replacing the label's."""

from __future__ import annotations

import pytest
from conftest import need

from csm2map_core.cube.reader import open_cube
from csm2map_core.errors import KernelError
from csm2map_core.isd.naif_kernels import (
    build_kernel_pool,
    kernel_kind,
    parse_text_kernel,
    read_text_kernel,
    resolve_kernel_path,
)

SAMPLE = r"""
KPL/IK
Comment lines before any data are ignored: FOO = 1
\begindata
   INS-1_FOCAL_LENGTH = 1.5D+3
   INS-1_K1=-.25d-4
   INS-1_ITRANSS = ( 0.0  65.6167979,
                     0.0 )
   NAME_Q = 'it''s quoted'
   EPOCH = @1972-JAN-1
   LIST += ( 1 2 )
   LIST += 3
   COUNT = 42
\begintext
   BAR = 2 is text, not data
\begindata
   NAMES += ( 'A' )
"""


def test_parse_values_lists_strings_appends():
    k = parse_text_kernel(SAMPLE)
    assert k["INS-1_FOCAL_LENGTH"] == 1500.0
    assert k["INS-1_K1"] == pytest.approx(-2.5e-5, rel=1e-15)
    assert k["INS-1_ITRANSS"] == [0.0, 65.6167979, 0.0]
    assert k["NAME_Q"] == "it's quoted"
    assert k["EPOCH"] == "@1972-JAN-1"
    assert k["LIST"] == [1, 2, 3]
    assert k["COUNT"] == 42 and isinstance(k["COUNT"], int)
    assert k["NAMES"] == ["A"]
    assert "FOO" not in k and "BAR" not in k


@pytest.mark.parametrize(
    ("text", "match"),
    [("\\begindata\nX = ( 1 2\n", "closing"), ("\\begindata\nX 1\n", "'='"),
     ("\\begindata\nX =\n", "no value"), ("\\begindata\n= 3\n", "variable name")],
)
def test_parse_errors_are_kernel_errors(text, match):
    with pytest.raises(KernelError, match=match):
        parse_text_kernel(text, "bad.ti")


def test_galileo_addendum(data_dir):
    k = read_text_kernel(need(data_dir / "galileo" / "ssiAddendum005.ti"))
    assert k["INS-77001_FOCAL_LENGTH"] == 1500.46655964
    assert k["INS-77001_K1"] == pytest.approx(-0.000024976983626, rel=1e-15)
    assert k["INS-77001_ITRANSL"] == [0.0, 0.0, 65.6167979]
    assert k["FRAME_-77001_NAME"] == "GLL_SSI_PLATFORM"
    assert k["NAIF_BODY_CODE"] == [-77001]
    pck = read_text_kernel(data_dir / "galileo" / "pck00008_europa.tpc")
    assert pck == {"BODY502_RADII": [1564.13, 1561.23, 1560.93]}


def test_missing_kernel_file(tmp_path):
    with pytest.raises(KernelError, match="cannot read kernel") as info:
        read_text_kernel(tmp_path / "nope.ti")
    assert "\n" not in str(info.value)


def test_resolve_under_isisdata_with_version_wildcard(tmp_path, monkeypatch):
    iak = tmp_path / "galileo" / "kernels" / "iak"
    iak.mkdir(parents=True)
    for v in ("003", "005"):
        (iak / f"ssiAddendum{v}.ti").write_text("\\begindata\nX = 1\n")
    monkeypatch.setenv("ISISDATA", str(tmp_path))
    folder = "$galileo/kernels/iak/"
    assert resolve_kernel_path(folder + "ssiAddendum003.ti") == iak / "ssiAddendum003.ti"
    assert resolve_kernel_path(folder + "ssiAddendum???.ti") == iak / "ssiAddendum005.ti"
    assert resolve_kernel_path("$galileo/kernels/iak/ssiAddendum009.ti") is None
    monkeypatch.delenv("ISISDATA")
    monkeypatch.delenv("ISIS3DATA", raising=False)
    assert resolve_kernel_path("$galileo/kernels/iak/ssiAddendum003.ti") is None


def test_kernel_kinds():
    assert kernel_kind("ssiAddendum005.ti") == "iak"
    assert kernel_kind("/x/iak/mroctx005.ti") == "iak"
    assert kernel_kind("lro_lroc_v18.ti") == "ik"
    assert kernel_kind("pck00008_europa.tpc") == "pck"
    assert kernel_kind("$base/kernels/pck/pck00008.tpc", "TargetAttitudeShape") == "pck"


def galileo_kernels_group(data_dir):
    return open_cube(need(data_dir / "galileo" / "5165r.cub")).group("Kernels")


def test_explicit_kernels_replace_the_labels(data_dir, monkeypatch):
    monkeypatch.delenv("ISISDATA", raising=False)
    monkeypatch.delenv("ISIS3DATA", raising=False)
    group = galileo_kernels_group(data_dir)
    pool = build_kernel_pool(None, group, [data_dir / "galileo" / "ssiAddendum005.ti",
                                           data_dir / "galileo" / "pck00008_europa.tpc"],
                             cube="5165r.cub")
    assert pool.missing == {}  # the label's 003 addendum and pck00008 were never looked for
    assert pool.require_float("INS-77001_FOCAL_LENGTH") == 1500.46655964
    assert pool.require_list("BODY502_RADII", 3) == [1564.13, 1561.23, 1560.93]
    assert pool.sources["BODY502_RADII"].endswith("pck00008_europa.tpc")


def test_missing_label_kernel_names_file_and_remedy(data_dir, monkeypatch):
    monkeypatch.delenv("ISISDATA", raising=False)
    monkeypatch.delenv("ISIS3DATA", raising=False)
    pool = build_kernel_pool(None, galileo_kernels_group(data_dir), None, cube="5165r.cub")
    assert pool.missing["iak"] == "$galileo/kernels/iak/ssiAddendum003.ti"
    with pytest.raises(KernelError) as info:
        pool.require("INS-77001_FOCAL_LENGTH")
    message = str(info.value)
    assert "ssiAddendum003.ti" in message and "--kernel" in message and "$ISISDATA" in message
    assert "\n" not in message
    with pytest.raises(KernelError, match="pck00008.tpc"):
        pool.require("BODY502_RADII")


def test_label_kernels_found_under_isisdata(data_dir, tmp_path, monkeypatch):
    (tmp_path / "galileo" / "kernels" / "iak").mkdir(parents=True)
    (tmp_path / "base" / "kernels" / "pck").mkdir(parents=True)
    (tmp_path / "galileo" / "kernels" / "iak" / "ssiAddendum003.ti").write_bytes(
        (data_dir / "galileo" / "ssiAddendum005.ti").read_bytes())
    (tmp_path / "base" / "kernels" / "pck" / "pck00008.tpc").write_bytes(
        (data_dir / "galileo" / "pck00008_europa.tpc").read_bytes())
    monkeypatch.setenv("ISISDATA", str(tmp_path))
    pool = build_kernel_pool(None, galileo_kernels_group(data_dir), None, cube="5165r.cub")
    assert pool.missing == {}
    assert pool.require_float("INS-77001_K1") == pytest.approx(-2.4976983626e-05, rel=1e-15)
    assert pool.require_list("BODY502_RADII")[2] == 1560.93


def test_explicit_kernel_overrides_naif_keywords(tmp_path):
    override = tmp_path / "fix.ti"
    override.write_text("\\begindata\nINS-1_FOCAL_LENGTH = 99.5\n")
    pool = build_kernel_pool({"INS-1_FOCAL_LENGTH": 10.0, "BODY_CODE": 499}, {}, [override])
    assert pool.require_float("INS-1_FOCAL_LENGTH") == 99.5
    assert pool.require_float("BODY_CODE") == 499
    with pytest.raises(KernelError, match="INS-1_PIXEL_PITCH"):
        pool.require("INS-1_PIXEL_PITCH")
    with pytest.raises(KernelError, match="holds 1 values, expected 3"):
        pool.require_list("INS-1_FOCAL_LENGTH", 3)
