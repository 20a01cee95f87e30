"""Free-dome linear buckling against VERIFICATION.md #3 / #3b and the ring analogy."""

import math

import numpy as np
import pytest

from shellgrip import theory
from shellgrip.axisym.buckling import harmonic_buckling
from shellgrip.axisym.mesh import dome_mesh
from shellgrip.axisym.model import AxisymModel
from shellgrip.design import Dome

#: VERIFICATION.md #3b: independent linear Sanders-Koiter shell-of-revolution code, free
#: hemisphere, nu = 0.4998, pole clamped over 2 deg, mid-surface pressure; P_c/(E hbar^3)
REF_3B = {
    (0.01, "dead"): (0.5324, 1.5414, 2.8867),
    (0.01, "follower"): (0.5591, 1.5537, 2.8874),
    (0.05, "dead"): (0.4945, 1.3452, 2.3864),
    (0.05, "follower"): (0.5136, 1.3403, 2.3620),
    (0.1, "dead"): (0.4563, 1.1675, 2.0297),
    (0.1, "follower"): (0.4683, 1.1519, 1.9947),
}


def _pnorm(hbar, load, harmonics=(2, 3, 4), n_elements=None, theta=math.pi / 2):
    d = Dome.from_normalized(hbar, theta)
    res = harmonic_buckling(AxisymModel(dome_mesh(d, n_elements)), load=load,
                            harmonics=harmonics)
    return np.array([r.loads[0] for r in res]) / (d.E * hbar**3)


@pytest.mark.parametrize("hbar,load", sorted(REF_3B))
def test_hemisphere_matches_3b(hbar, load):
    # VERIFICATION.md #3b tolerance: 2 % at hbar <= 0.01, 5 % at 0.05-0.1
    tol = 0.02 if hbar <= 0.01 else 0.05
    got = _pnorm(hbar, load)
    ref = np.array(REF_3B[(hbar, load)])
    assert np.all(np.abs(got / ref - 1) < tol), (got, ref)


def test_follower_n2_lowest_cubic_trend_and_ring_ratio():
    hbars = np.array([0.005, 0.02, 0.1])
    pcs = []
    for hb in hbars:
        d = Dome.from_normalized(hb)
        res = harmonic_buckling(AxisymModel(dome_mesh(d)), load="follower",
                                harmonics=range(0, 13))
        loads = [r.loads[0] for r in res]
        assert int(np.argmin(loads)) == 2  # the saddle mode n = 2 (SPEC section 3)
        pcs.append(min(loads))
    slope = np.polyfit(np.log(hbars), np.log(pcs), 1)[0]
    assert abs(slope - 3.0) < 0.15  # issue 3: near-cubic law, slope 3 +- 0.15
    # the shell is stiffer than the ring analogy (VERIFICATION.md #3b note: ~1.6x, since
    # #3b's 0.5136 / #3's 0.3332 = 1.54 at hbar 0.05); the issue says report, not force,
    # so this is a band around that independent ratio
    ring = theory.dome_ring_analogy_pressure(Dome().E, 0.4998, hbars[1], math.pi / 2)
    assert 1.3 < pcs[1] / ring < 2.0


def test_refinement_changes_first_eigenvalue_under_2_percent():
    coarse = _pnorm(0.005, "follower", (2,))[0]
    fine = _pnorm(0.005, "follower", (2,), n_elements=72)[0]
    assert abs(coarse / fine - 1) < 0.02


def test_clamped_base_is_stiffer_than_free():
    d = Dome.from_normalized(0.02, base="clamped")
    res = harmonic_buckling(AxisymModel(dome_mesh(d)), load="follower", harmonics=(2, 6))
    free = _pnorm(0.02, "follower", (2,))[0]
    assert min(r.loads[0] for r in res) / (d.E * 0.02**3) > 3 * free
