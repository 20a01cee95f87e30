"""The rigid joint's second-order term in the harmonic checks of the gripper.

Without it the onsets of the default design depended on the length of the film's first
element at the joint alone (session 24): n = 1 at dVbar -0.343 / -0.261 with the default
grading and 12 / 24 film elements (first element 0.54 / 0.26 mm).  Independent answers:
mesh independence (the onset must not move with that element), and the 3D shell solver
(a second method): on the fundamental path of the default design the inertia of its
volume-constrained tangent turns negative for n = 3 at dVbar -0.412 and for n = 2 at
-0.418 (N = 128, 28 335 DOFs; N = 192: -0.413 / -0.417 extrapolated), from
``python benchmarks/bench_deflate3d.py prebuckling --meshes 128,32,32 --stability``
(docs/deflation.md, "Session 24").
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from shellgrip.axisym.deflation import DeflationOptions, gripper_deflation
from shellgrip.axisym.kinematics import joint_dihedral_angle
from shellgrip.design import GripperDesign

#: 3D shell solver, default design, N = 128 (docs/deflation.md, session 24)
SHELL_3D_N3, SHELL_3D_N2 = -0.412, -0.418


def _bifurcations(film_elements, joint_moment):
    opt = DeflationOptions(to=0.43, film_elements=film_elements, harmonics=(1, 2, 3),
                           joint_moment=joint_moment)
    r = gripper_deflation(GripperDesign(), opt)
    assert tuple(r["harmonics"]) == (1, 2, 3) and r["completed"]  # n = 1 checked to -0.43
    return {b["n"]: b["dVbar"] for b in r["bifurcations"]}, r["first_bifurcation"]


def test_joint_term_makes_the_onsets_independent_of_the_first_film_element_and_agree_with_3d():
    (b12, first12), (b24, first24) = _bifurcations(12, True), _bifurcations(24, True)
    (old12, _), (old24, _) = _bifurcations(12, False), _bifurcations(24, False)
    assert first12["n"] == first24["n"] == 3  # the 3D order: n = 3 before n = 2
    for n in (2, 3):
        assert b12[n] == pytest.approx(b24[n], abs=2e-3)
    assert b24[3] == pytest.approx(SHELL_3D_N3, abs=0.01)
    assert b24[2] == pytest.approx(SHELL_3D_N2, abs=0.01)
    # the n = 1 "rocking": without the term the same checks find it on both meshes, at an
    # onset that moves with the first film element (-0.34 on 12, -0.26 on 24: the
    # artefact); with the term n = 1 stays stable over the stroke on both, as the 3D
    # tangent's n = 1 eigenvalue, which does not fall with the pressure, says it must
    assert old12[1] < -0.30 and old24[1] > old12[1] + 0.05
    assert set(b12) == set(b24) == {2, 3}


def test_dihedral_angle_is_a_right_angle_at_rest_and_invariant_under_rotations():
    rng = np.random.default_rng(5)
    xs, xf, xp = np.array([0.0, 0.0, -1.0]), np.array([-1.0, 0.0, 0.0]), np.array([0, 0.02, 0])
    theta0 = float(joint_dihedral_angle(np.concatenate([xs, xf, xp])))
    assert abs(theta0) == pytest.approx(np.pi / 2)
    for _ in range(5):
        Rm = Rotation.random(random_state=rng).as_matrix()
        v = np.concatenate([Rm @ xs * 1.3, Rm @ xf * 0.7, Rm @ xp * 2.0])
        assert float(joint_dihedral_angle(v)) == pytest.approx(theta0, abs=1e-12)


def test_linear_harmonic_buckling_refuses_a_jointed_mesh():
    from shellgrip.axisym.buckling import harmonic_buckling
    from shellgrip.axisym.mesh import gripper_mesh
    from shellgrip.axisym.model import AxisymModel

    with pytest.raises(ValueError, match="jointed"):
        harmonic_buckling(AxisymModel(gripper_mesh(GripperDesign())), harmonics=[2])


class _NoContact:
    """Contact is left out here (it starts at dVbar -0.54, past this stroke); the
    film-shell contact model needs the two-branch mesh."""

    k, n_points, w = 0.0, 0, np.zeros(1)

    def __init__(self, model, factor=None):
        pass

    def gaps(self, q):
        return np.array([np.inf])


def test_a_collinear_joint_inside_the_shell_changes_no_onset(monkeypatch):
    """A second, collinear joint in the middle of the hemisphere (a joint inside a smooth
    shell, where the shell carries a bending moment) must leave the onsets unchanged: the
    joint term has to vanish there and the two joints' blocks must not interfere."""
    import shellgrip.axisym.deflation as D
    from shellgrip.axisym.mesh import Branch, MeridianMesh, gripper_mesh

    def split(design, n_shell=None, n_film=None):
        shell, film = gripper_mesh(design, n_shell, n_film).branches
        k = len(shell.nodes) // 2
        a = Branch("shell A", "sphere", shell.radius, shell.nodes[:k + 1], shell.h,
                   shell.material, start="clamped", end="joint")
        b = Branch("shell B", "sphere", shell.radius, shell.nodes[k:], shell.h,
                   shell.material, start="joint", end="joint")
        return MeridianMesh((a, b, film),
                            joints=(((0, "end"), (1, "start")), ((1, "end"), (2, "start"))))

    opt = DeflationOptions(to=0.43, harmonics=(2, 3), contact=False)
    whole = gripper_deflation(GripperDesign(), opt)
    monkeypatch.setattr(D, "gripper_mesh", split)
    monkeypatch.setattr(D, "FilmShellContact", _NoContact)
    parts = gripper_deflation(GripperDesign(), opt)
    # the same nodes: one more node copy at the inner joint (4 state DOFs, all tied but
    # its eps, which each branch has its own of)
    assert parts["mesh"]["state_dofs"] == whole["mesh"]["state_dofs"] + 1
    w = {b["n"]: b["dVbar"] for b in whole["bifurcations"]}
    p = {b["n"]: b["dVbar"] for b in parts["bifurcations"]}
    assert set(w) == set(p) == {2, 3}
    for n in (2, 3):
        assert p[n] == pytest.approx(w[n], abs=1e-3)
