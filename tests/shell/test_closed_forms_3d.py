"""Closed-form checks of the 3D shell: the ring / long tube under pressure
(VERIFICATION.md #1) and the Gent balloon under volume control (VERIFICATION.md #4)."""

import math

import numpy as np
import pytest

from shellgrip import theory
from shellgrip.shell import benchmarks as b
from shellgrip.shell.cavity import enclosed_volume


@pytest.mark.parametrize("load, k", [("follower", 3.0), ("dead", 4.0)])
def test_tube_plane_strain_follower_3_dead_4(load, k):
    # Timoshenko & Gere (VERIFICATION.md #1): p_cr = 3 D / r^3 for a pressure that
    # follows the surface, 4 D / r^3 for one of constant direction, D = E h^3 /
    # (12 (1 - nu^2)) (plane strain), 1 %; the mode must be the n = 2 oval
    r = b.tube_ring_case(load, n_circ=16)
    assert r.reference == k
    assert "n=2:" in r.benchmark
    assert r.passed, r.to_dict()


def test_icosphere_is_closed_symmetric_and_outward():
    m = b.icosphere_mesh(2.0, 2)
    assert m.n_points == 10 * 4**2 + 2
    assert np.allclose(np.linalg.norm(m.points, axis=1), 2.0)
    assert len(m.boundary_edges) == 0
    V = enclosed_volume(m.points, m.triangles)
    assert 0.95 * 4 / 3 * math.pi * 8 < V < 4 / 3 * math.pi * 8  # inscribed polyhedron
    for k, ax in enumerate("xyz"):
        p = m.points[m.node_sets[ax][0]]
        assert np.allclose(p, 2.0 * np.eye(3)[k])
        mirrored = m.points * np.where(np.arange(3) == k, -1.0, 1.0)
        d = np.linalg.norm(mirrored[:, None] - m.points[None], axis=2).min(axis=1)
        assert d.max() < 1e-12  # the supports rely on this mirror symmetry


def test_gent_balloon_volume_control_through_max_and_min():
    # VERIFICATION.md #4, Jm = 37.54: maximum 1.2804 at lambda 1.4282, minimum 1.0661 at
    # 2.5839, 0.5 %; the whole path against the closed form with R0 = 3 V0 / A0 of the
    # discrete sphere (the membrane energy of the homothetic state gives exactly that
    # closed form; bending and the non-homothetic relaxation are O(1e-4) here)
    st = np.concatenate([np.linspace(1.05, 1.3, 6), np.linspace(1.36, 1.5, 8),
                         np.linspace(1.6, 2.4, 5), np.linspace(2.48, 2.68, 11),
                         [2.8, 3.0]])
    bp = b.gent_balloon_path(level=2, t_over_R=0.01, stretches=st)
    exact = theory.gent_balloon_pressure(bp.stretch, 37.54)
    assert np.abs(bp.normalized / exact - 1).max() < 1e-3
    # the nominal radius would be 1.5 % off: the discrete sphere's own R_eff enters
    assert abs(3 * bp.V0 / bp.A0 / bp.R - 1) > 0.01
    lmax, pmax = b._extremum(bp.stretch, bp.normalized, "max")
    lmin, pmin = b._extremum(bp.stretch, bp.normalized, "min")
    assert abs(pmax / 1.2804 - 1) < 0.005 and abs(lmax - 1.4282) < 0.01
    assert abs(pmin / 1.0661 - 1) < 0.005 and abs(lmin - 2.5839) < 0.02
    # the pressure falls between the extrema: pressure control could not follow it
    i = (bp.stretch > lmax) & (bp.stretch < lmin)
    assert np.all(np.diff(bp.normalized[i]) < 0)
    assert 0 < np.abs(bp.bending).max() < 1e-3 * pmax


def test_gent_balloon_follower_pressure_arc_length_through_max_and_min():
    # VERIFICATION.md #4 again, now under pressure control: a follower pressure (nodal
    # forces p dV/dx, load stiffness p d2V/dx2) traced by arc length through the pressure
    # maximum (a limit point that load control cannot pass) and the minimum after it
    bp = b.gent_balloon_pressure_path(level=1, t_over_R=0.01, stretch_end=3.0)
    assert bp.completed and bp.stretch[-1] >= 3.0
    exact = theory.gent_balloon_pressure(bp.stretch[1:], 37.54)
    err = np.abs(bp.normalized[1:] / exact - 1)
    # the 12 flat facets of level 1 bend at small stretch (0.8 % at stretch 1.02); past
    # 1.3 the membrane closed form (R0 = R_eff of the discrete sphere) holds to 0.2 %
    assert err.max() < 1e-2 and err[bp.stretch[1:] >= 1.3].max() < 2e-3
    lmax, pmax = b._extremum(bp.stretch, bp.normalized, "max")
    lmin, pmin = b._extremum(bp.stretch, bp.normalized, "min")
    assert abs(pmax / 1.2804 - 1) < 0.005 and abs(lmax - 1.4282) < 0.01
    assert abs(pmin / 1.0661 - 1) < 0.005 and abs(lmin - 2.5839) < 0.02
    assert len(bp.limit_points) == 1 and abs(bp.limit_points[0] / 1.2804 - 1) < 0.005
    i = (bp.stretch > lmax + 0.05) & (bp.stretch < lmin - 0.05)
    assert i.sum() >= 3 and np.all(np.diff(bp.normalized[i]) < 0)  # load factor falls
