"""Designs: immutable, validated values (issue 2, item 2)."""

import dataclasses
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from shellgrip import Dome, GripperDesign
from shellgrip.design import DesignError, ThinShellWarning


def test_default_design_is_spec_section_1():
    d = GripperDesign()
    assert d.R == 0.025 and d.theta == math.pi / 2
    assert d.hbar == pytest.approx(0.052) and d.tbar == pytest.approx(0.048)
    assert d.h == pytest.approx(1.3e-3) and d.t == pytest.approx(1.2e-3)
    assert d.mass == pytest.approx(9.6e-3)
    assert d.shell.name == "Elite Double 32" and d.film.name == "Ecoflex 00-30"


def test_from_normalized_matches_si():
    d = GripperDesign.from_normalized(hbar=0.052, tbar=0.048)
    assert d == GripperDesign(h=0.052 * 0.025, t=0.048 * 0.025)


def test_designs_are_immutable():
    d = GripperDesign()
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.h = 1.0
    assert d.replace(h=2e-3).h == 2e-3 and d.h == 1.3e-3


@pytest.mark.parametrize("field,value,msg", [
    ("h", 0.0, "h must be"), ("t", -1e-3, "t must be"), ("R", math.nan, "R must be"),
    ("theta", 0.0, r"theta must lie in \(0, pi\]"), ("theta", 4.0, "theta must lie"),
])
def test_invalid_values_name_value_and_range(field, value, msg):
    with pytest.raises(DesignError, match=msg):
        GripperDesign(**{field: value})


def test_thin_shell_warning():
    with pytest.warns(ThinShellWarning, match="hbar"):
        GripperDesign.from_normalized(hbar=0.2, tbar=0.05)


def test_cavity_volume_of_hemisphere():
    d = GripperDesign()
    assert d.cavity_volume == pytest.approx(2 / 3 * math.pi * d.R**3, rel=1e-12)


def test_dome_and_base_validation():
    dome = GripperDesign().dome(base="clamped")
    assert isinstance(dome, Dome) and dome.base == "clamped" and dome.hbar == pytest.approx(0.052)
    with pytest.raises(DesignError, match="base must be"):
        Dome(base="glued")
    with pytest.raises(DesignError, match="valve_angle"):
        Dome(theta=0.01, valve_angle=0.02)


@given(st.floats(0.001, 0.14), st.floats(0.001, 0.2), st.floats(0.05, math.pi))
def test_any_admissible_design_constructs(hbar, tbar, theta):
    d = GripperDesign.from_normalized(hbar=hbar, tbar=tbar, theta=theta)
    assert d.hbar == pytest.approx(hbar) and d.cavity_volume > 0
