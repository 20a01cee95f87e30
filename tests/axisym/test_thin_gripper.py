"""Thin gripper shells (hbar = 0.005) along the axisymmetric deflation path, and the
shift-invert fallback of the harmonic eigenvalue solver.

The thin designs used to stop at dVbar = -0.185 (Newton at a scaled residual of 1e-5):
the residual of a thin shell on a fine mesh carries round-off far above the old fixed
tolerance, and the bifurcation checks stopped at n = 12 while the first bifurcation of
this design is n = 17.  Independent answer: mesh refinement (the first bifurcation must
not move with the meridian mesh) and a second eigenvalue method (dense QZ).
"""

import numpy as np
import pytest
import scipy.linalg as sla

from shellgrip.axisym.buckling import (
    _shift_invert_largest,
    lowest_positive_eigenvalues,
    prebuckling,
)
from shellgrip.axisym.deflation import DeflationOptions, default_harmonics, gripper_deflation
from shellgrip.axisym.mesh import dome_mesh
from shellgrip.axisym.model import AxisymModel
from shellgrip.design import Dome, GripperDesign


def _first_bifurcation(shell_elements):
    design = GripperDesign.from_normalized(hbar=0.005, tbar=0.05)
    opt = DeflationOptions(to=0.25, shell_elements=shell_elements, harmonics=tuple(range(14, 21)),
                           stop_at_bifurcation=True, contact=False)
    return gripper_deflation(design, opt)


def test_thin_gripper_passes_the_old_stall_and_bifurcates_at_n17_mesh_independently():
    coarse, fine = _first_bifurcation(40), _first_bifurcation(64)
    for r in (coarse, fine):
        b = r["first_bifurcation"]
        assert b is not None, r["message"]
        assert b["n"] == 17  # inside the checked range 14..20, so not an edge artefact
        # the round-off level was measured and the tolerance raised above it
        assert r["newton"]["atol"] >= 10 * r["newton"]["residual_noise"]
    bc, bf = coarse["first_bifurcation"], fine["first_bifurcation"]
    assert bc["dVbar"] < -0.184  # beyond the old stall at -0.185 (located to ~2e-4)
    assert abs(bc["dVbar"] / bf["dVbar"] - 1) < 5e-3
    assert abs(bc["P_norm"] / bf["P_norm"] - 1) < 5e-3


def test_default_harmonics_grow_for_thin_shells():
    assert default_harmonics(0.2) == tuple(range(1, 13))
    assert default_harmonics(0.005)[-1] >= 41  # n = 41 is first at hbar = tbar = 0.005
    with pytest.raises(ValueError):
        default_harmonics(0.0)


@pytest.mark.parametrize("load", ["follower", "dead"])
def test_shift_invert_matches_dense_qz_where_the_direct_iteration_is_slow(load):
    # n = 0 and 1 of a thin dome: the wanted eigenvalues of -A^-1 B sit next to ~80 larger
    # negative ones, where the direct Arnoldi iteration needs 300+ matvecs
    model = AxisymModel(dome_mesh(Dome.from_normalized(0.005)))
    u1, _ = prebuckling(model)
    q0 = np.zeros(model.n_dof)
    forms, dQ = model.point_forms(q0), model.point_initial_stress(u1)
    per_branch = [[F["Q"], d + F["Kp"]] if load == "follower" else [F["Q"], d]
                  for F, d in zip(forms, dQ, strict=True)]
    for n, (A, B) in zip((0, 1), model.harmonic_matrices_many(q0, [0, 1], per_branch),
                         strict=True):
        if load == "dead":  # a symmetric pencil: the symmetric solver is the reference
            w = sla.eigh(-B, A, eigvals_only=True)
            ref = np.sort(1.0 / w[w > 0])[:2]
        else:  # dense QZ (it is good to ~5e-7 here: round-off in the ill-conditioned A)
            ref, _ = lowest_positive_eigenvalues(A, B, 2, dense=True)
        # the lowest; the second to 1e-6 (ARPACK's tolerance is relative to the largest
        # Ritz value of the inverted operator; its random start vector moves the dead-load
        # n = 1 value by up to 2e-8 between runs: 1.7e-8 seen in a clean-clone CI run)
        tol = 1e-7 if load == "dead" else 1e-6
        mu, _ = _shift_invert_largest(A, B, 2, None)
        auto, _ = lowest_positive_eigenvalues(A, B, 2)
        for lam in (np.sort(1.0 / mu.real), auto):
            assert len(lam) == len(ref) and abs(lam[0] / ref[0] - 1) < tol, n
            assert np.allclose(lam, ref, rtol=1e-6), n


def test_volume_control_starts_from_rest_under_a_thick_film():
    # a thin shell under a thick film (hbar 0.005, tbar 0.1): at the flat rest state the
    # film has no membrane tension and the first Newton iterate overshoots (residual x 600)
    # before converging quadratically; the residual-decrease line search used to block it
    # (volume control then stalled even at 2e-5 of the stroke).  Second method: arc length
    # in (q, P) reaches the same equilibrium at the end of the stroke
    design = GripperDesign.from_normalized(hbar=0.005, tbar=0.1)
    vol = gripper_deflation(design, DeflationOptions(to=0.01, check_bifurcation=False))
    assert vol["completed"] and vol["method"] == "volume"
    assert len(vol["dVbar"]) <= 4  # no cut-backs: the first step of 0.01 converges
    arc = gripper_deflation(design, DeflationOptions(to=0.01, check_bifurcation=False,
                                                     method="arclength"))
    assert arc["completed"] and arc["dVbar"][-1] == pytest.approx(-0.01, abs=1e-10)
    assert vol["P_Pa"][-1] == pytest.approx(arc["P_Pa"][-1], rel=1e-6)


def test_volume_control_falls_back_to_arc_length_where_it_stalls(monkeypatch):
    # a stall is simulated: Newton at prescribed volume fails between 0.4 % and 0.8 % of
    # the stroke; arc length in (q, P) goes on from the last converged point, and its last
    # point is corrected onto the end of the stroke (where volume control works again)
    from shellgrip.axisym import deflation as mod
    from shellgrip.solvers.newton import NewtonResult

    design = GripperDesign.from_normalized(hbar=0.02, tbar=0.05)
    solve_at = mod.GripperPath.solve_at

    def stalling(self, y_guess, target):
        if 0.004 < target < 0.008:
            return NewtonResult(y_guess, False, 14, (1.0,), "no convergence in 14 iterations")
        return solve_at(self, y_guess, target)

    monkeypatch.setattr(mod.GripperPath, "solve_at", stalling)
    no_fallback = gripper_deflation(design, DeflationOptions(
        to=0.01, step=0.002, check_bifurcation=False, arclength_fallback=False))
    assert not no_fallback["completed"] and no_fallback["message"].startswith("no convergence")
    r = gripper_deflation(design, DeflationOptions(to=0.01, step=0.002,
                                                   check_bifurcation=False))
    assert r["completed"] and r["method"] == "volume+arclength"
    assert r["dVbar"][-1] == pytest.approx(-0.01, abs=1e-10)
    assert np.all(np.diff(r["dVbar"]) < 0) and np.all(r["P_Pa"][1:] > 0)
