"""The fast label parser gives pvl's result: on every label of the test data and on the
PVL an ISIS label may hold; what it leaves to pvl still parses (and fails) as pvl does.
"""

from __future__ import annotations

import math

import pytest
from conftest import data_root

from csm2map_core.cube import label as L
from csm2map_core.cube.label_values import Aggregation, Quantity
from csm2map_core.errors import LabelError

LABEL_SUFFIXES = {".cub", ".lbl", ".pvl", ".map", ".isd"}


def _cleaned(text: str) -> str:
    text = L._C_COMMENT_RE.sub(lambda m: "\n" * m.group().count("\n"), text)
    return L._check_statements(L._COMMENT_RE.sub("", text), "<test>")


def _labels() -> list:
    root = data_root()
    out = []
    for path in sorted(root.rglob("*")):
        if path.is_file() and path.suffix.lower() in LABEL_SUFFIXES:
            try:
                text = L._read_label_bytes(path).decode("utf-8", "replace")
                cleaned = _cleaned(text)
                reference = L._pvl_parse(cleaned, path)
            except LabelError:  # not an ISIS label (a JSON ISD named .isd, ...)
                continue
            out.append((path.relative_to(root), cleaned, reference))
    return out


def test_every_label_of_the_test_data_parses_fast_as_pvl_parses_it():
    labels = _labels()
    assert len(labels) >= 90, f"only {len(labels)} labels under {data_root()}"
    for name, cleaned, reference in labels:
        fast = L._fast_parse(cleaned)  # no fallback to pvl for any of them
        assert fast == reference, name


SNIPPETS = {
    "numbers": "A = 1\nB = -2.5E+03\nC = +5\nD = .5\nE = 5.\nF = 0123\nG = 1_000\nH = -0.0\n"
               "I = 1e5\n",
    "keywords": "A = Null\nB = TRUE\nC = false\nD = NULL\n",
    "radix": "A = 16#FF#\nB = 2#1010#\nC = -8#17#\n",
    "text": "A = LT+S\nB = 2009-01-01T00:00:00.000\nC = 0x10\nD = ^Core\nE = file.cub\n",
    "quoted": 'A = "multi\n     line   text  "\nB = "a, b"\nC = \'single q\'\nD = ""\n'
              'E = "dash-\n      continued"\nF = "y (z) = 3"\n',
    "units": "A = 3396190.0 <meters>\nB = abc <  m/s  >\nC = \"q\" <u>\nD = (1, 2) <m>\n"
             "E = (1 <m>, 2 <m>)\n",
    "sequences": "A = (a, (b, c))\nB = ( 1.0,\n        2.0 )\nC = ()\nD = (\"x\", \"y (z)\")\n",
    "sets": "A = {a, b}\nB = {1, 2, 3}\n",
    "continued words": "A = ($messenger/kernels/ck/msgr_1504-\n       30v1.bc, b)\n"
                       "B = abc-\n      def\nC = (a-\n  , b)\n",
    "repeated keys": "A = 1\nA = 2\n",
}


def _wrap(body: str) -> str:
    inner = "".join(f"    {line}\n" for line in body.splitlines())
    return (f"Object = IsisCube\n  Group = Things\n{inner}  End_Group\n"
            "  Object = Inner\n    Name = x\n  End_Object = Inner\nEnd_Object\nEnd\n")


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1, a)
                                                      == math.copysign(1, b))
    if isinstance(a, Quantity) or isinstance(b, Quantity):
        return type(a) is type(b) and _same(a.value, b.value) and a.units == b.units
    if isinstance(a, Aggregation):
        return (type(a) is type(b) and len(a) == len(b)
                and all(ka == kb and _same(va, vb)
                        for (ka, va), (kb, vb) in zip(a.items(), b.items(), strict=True)))
    if isinstance(a, list):
        return (type(b) is list and len(a) == len(b)
                and all(_same(x, y) for x, y in zip(a, b, strict=True)))
    return type(a) is type(b) and a == b


@pytest.mark.parametrize("name", sorted(SNIPPETS))
def test_isis_pvl_parses_fast_as_pvl_parses_it(name):
    cleaned = _cleaned(_wrap(SNIPPETS[name]))
    fast = L._fast_parse(cleaned)
    assert _same(fast, L._pvl_parse(cleaned, "<test>"))


def test_a_label_may_end_without_end_as_map_files_do():
    cleaned = _cleaned("Group = Mapping\n  ProjectionName = Sinusoidal\nEnd_Group\n")
    assert L._fast_parse(cleaned) == L._pvl_parse(cleaned, "<test>")


def test_values_the_fast_parser_decodes():
    m = L._fast_parse(_cleaned(_wrap(SNIPPETS["numbers"] + SNIPPETS["units"])))
    things = m["IsisCube"]["Things"]
    assert things["B"] == -2500.0 and things["G"] == 1000 and things["F"] == 123
    assert things.getall("A") == [1, Quantity(3396190.0, "meters")]
    assert things.getall("D") == [0.5, Quantity([1, 2], "m")]


@pytest.mark.parametrize("body", [
    "A = (1, 2) /* a comment between values */\n",  # comments pvl skips anywhere
    "A = x & y\n",                                  # reserved characters
    "A = [1, 2]\n",
    "A = abc-\n",                                   # a dash before the next key
    "A = 12#AB#\n",                                 # a radix pvl does not know
])
def test_what_the_fast_parser_leaves_to_pvl_parses_as_pvl(body):
    text = _wrap(body)
    cleaned = _cleaned(text)
    with pytest.raises(L._Unsupported):
        L._fast_parse(cleaned)
    try:
        expected = L._pvl_parse(cleaned, "<test>")
    except LabelError as exc:
        with pytest.raises(LabelError) as got:
            L.parse_label(text, "<test>")
        assert str(got.value) == str(exc)
    else:
        assert _same(L.parse_label(text), expected)


def test_a_damaged_label_is_still_one_line_error():
    with pytest.raises(LabelError, match="not valid PVL|not a PVL statement"):
        L.parse_label("Object = IsisCube\n  A = (1, 2\nEnd_Object\nEnd\n", "bad.cub")


def test_a_value_with_units_converts_as_pvls_does():
    """``int()``/``float()`` of a value with units give the value (pvl's Quantity does:
    code reading ``NaifFrameCode = -98903 <SPICE ID>`` relies on it)."""
    m = L._fast_parse(_cleaned(_wrap("  Code = -98903 <SPICE ID>\n  R = 3396.19 <km>\n")))
    things = m["IsisCube"]["Things"]
    assert int(things["Code"]) == -98903 and float(things["R"]) == 3396.19
