"""Unit suffixes at the edges (issue 2, item 8)."""

import math

import pytest

from shellgrip.units import UnitError, parse_quantity


@pytest.mark.parametrize("text,kind,si", [
    ("1.3mm", "length", 1.3e-3), ("25mL", "volume", 25e-6), ("70mL/min", "flow", 70e-6 / 60),
    ("9.6g", "mass", 9.6e-3), ("2kPa", "pressure", 2000.0), ("90deg", "angle", math.pi / 2),
    ("5min", "time", 300.0), ("8cm/s", "speed", 0.08), (" 3e-3 m ", "length", 3e-3),
])
def test_suffixes(text, kind, si):
    assert parse_quantity(text, kind) == pytest.approx(si)


def test_bare_number_default_unit():
    assert parse_quantity("1.3", "length", "mm") == pytest.approx(1.3e-3)
    assert parse_quantity(2.0, "volume") == 2.0


@pytest.mark.parametrize("text", ["abc", "1.3 furlongs", "nan mm", ""])
def test_errors(text):
    with pytest.raises(UnitError):
        parse_quantity(text, "length")
