"""Closed-form buckling (issue 2, item 4); references in VERIFICATION.md #1-#4."""

import math

import numpy as np
import pytest

from shellgrip import theory

E, NU = 1.12485e6, 0.4998


def test_ring_factors_timoshenko():
    # VERIFICATION.md #1: 3 EI/r^3 follower, 4 dead, 4.5 central (plane strain D)
    D = E * 0.001**3 / (12 * (1 - NU**2))
    for load, k in (("follower", 3), ("dead", 4), ("central", 4.5)):
        assert theory.ring_pressure(E, NU, 0.001, 0.02, load) == pytest.approx(k * D / 0.02**3)
    assert theory.ring_pressure(E, NU, 0.001, 0.02) == pytest.approx(
        E / (4 * (1 - NU**2)) * (0.001 / 0.02) ** 3)
    with pytest.raises(ValueError, match="load must be"):
        theory.ring_pressure(E, NU, 1, 1, "sideways")


def test_hemisphere_ring_analogy_value():
    # VERIFICATION.md #3: P_c/(E hbar^3) = 0.3332 for the hemisphere at nu = 0.4998
    pc = theory.dome_ring_analogy_pressure(E, NU, 0.05, math.pi / 2)
    assert theory.normalized_pressure(pc, E, 0.05) == pytest.approx(0.3332, abs=5e-5)


def test_ring_analogy_is_cubic_and_rises_at_both_limits():
    hb = np.geomspace(0.005, 0.1, 9)
    p = theory.dome_ring_analogy_pressure(E, NU, hb, math.pi / 2)
    assert np.polyfit(np.log(hb), np.log(p), 1)[0] == pytest.approx(3.0, abs=1e-12)
    th = np.radians([5, 90, 175])
    p = theory.dome_ring_analogy_pressure(E, NU, 0.02, th)
    assert p[0] > 100 * p[1] and p[2] > 100 * p[1]


def test_zoelly():
    # VERIFICATION.md #2: about (4/3) E hbar^2 for nu -> 0.5
    assert theory.zoelly_pressure(E, 0.5, 0.01) == pytest.approx(4 / 3 * E * 1e-4, rel=1e-12)


def test_normalisations():
    assert theory.normalized_angle(math.pi / 2, 0.04) == pytest.approx(math.pi / 2 / 0.2)
    assert theory.normalized_pressure(8.0, 1.0, 2.0) == pytest.approx(1.0)


def test_gent_balloon_closed_form_extrema():
    # VERIFICATION.md #4
    from scipy.optimize import minimize_scalar
    mx = minimize_scalar(lambda l: -theory.gent_balloon_pressure(l, 37.54), (1.1, 1.4, 2.0))
    mn = minimize_scalar(lambda l: theory.gent_balloon_pressure(l, 37.54), (2.0, 2.6, 3.5))
    assert mx.x == pytest.approx(1.4282, abs=5e-5) and -mx.fun == pytest.approx(1.2804, abs=5e-5)
    assert mn.x == pytest.approx(2.5839, abs=5e-5) and mn.fun == pytest.approx(1.0661, abs=5e-5)
    assert mx.x**3 == pytest.approx(2.913, abs=1e-3) and mn.x**3 == pytest.approx(17.25, abs=1e-2)
    nh = theory.gent_balloon_pressure(7 ** (1 / 6), math.inf)
    assert nh == pytest.approx(1.2395, abs=5e-5)
