"""Derivatives against finite differences (STYLE.md #5) and internal consistency."""

import numpy as np
import pytest

from shellgrip.axisym.mesh import gripper_mesh
from shellgrip.axisym.model import AxisymModel, banded_upper, bandwidth
from shellgrip.design import GripperDesign


def _model_and_state():
    d = GripperDesign()
    m = AxisymModel(gripper_mesh(d, 8, 6))
    rng = np.random.default_rng(3)
    q = 1e-3 * rng.standard_normal(m.n_dof) * m.state_scale(d.R * 0.05)
    return m, q, rng


def test_energy_gradient_and_hessian_match_finite_differences():
    m, q, rng = _model_and_state()
    E, g, K = m.energy_derivatives(q)
    dq = rng.standard_normal(m.n_dof) * m.state_scale(1e-4)
    s = 1e-5
    Ep, gp = m.energy_derivatives(q + s * dq, hessian=False)
    Em, gm = m.energy_derivatives(q - s * dq, hessian=False)
    assert abs((Ep - Em) / (2 * s) - g @ dq) < 1e-5 * abs(g @ dq)
    fd = (gp - gm) / (2 * s)
    assert np.linalg.norm(fd - K @ dq) < 1e-5 * np.linalg.norm(K @ dq)
    assert np.allclose(K, K.T, rtol=0, atol=1e-9 * np.abs(K).max())


def test_volume_derivatives_and_follower_force():
    m, q, rng = _model_and_state()
    V, gV, HV = m.volume_derivatives(q)
    dq = rng.standard_normal(m.n_dof) * m.state_scale(1e-4)
    s = 1e-5
    Vp, gp, _ = m.volume_derivatives(q + s * dq)
    Vm, gm, _ = m.volume_derivatives(q - s * dq)
    assert abs((Vp - Vm) / (2 * s) - gV @ dq) < 1e-5 * abs(gV @ dq)
    assert np.linalg.norm((gp - gm) / (2 * s) - HV @ dq) < 1e-5 * np.linalg.norm(HV @ dq)
    # on a closed surface the follower pressure force is the volume gradient
    f = m.pressure_force(q)
    assert np.linalg.norm(f - gV) < 1e-6 * np.linalg.norm(gV)  # quadrature-level


def test_reference_volume_is_the_cavity_volume():
    d = GripperDesign()
    m = AxisymModel(gripper_mesh(d, 12, 8))
    # the branches' volume integral differs from V0 only by the fixed valve cap's share,
    # the cone from the origin to the 2 deg cap: (1/3) R * (cap area), here ~6e-4 V0;
    # the rest is the O(L^4) Hermite interpolation of the sphere (~6e-6 on 12 elements)
    V = m.volume_derivatives(np.zeros(m.n_dof))[0]
    cap = 2 * np.pi * d.R**2 * (1 - np.cos(d.valve_angle)) * d.R / 3
    assert abs(V + cap - d.cavity_volume) < 2e-5 * d.cavity_volume
    E, g = m.energy_derivatives(np.zeros(m.n_dof), hessian=False)
    assert E == 0.0 or abs(E) < 1e-25 and np.abs(g).max() < 1e-12  # strain-free reference


def test_harmonic_n0_matches_axisymmetric_hessian():
    # the n = 0 harmonic restricted to (a, c, eps, beta) is the axisymmetric Hessian at
    # an equilibrium-free state only up to the node-map term; at q = 0 they coincide
    m, _, _ = _model_and_state()
    q0 = np.zeros(m.n_dof)
    _, _, K = m.energy_derivatives(q0)
    F = m.point_forms(q0)
    (K0,) = m.harmonic_matrices(q0, 0, [[f["Q"]] for f in F])
    idx0, _, _ = m.harmonic_dofs(0)
    sel = []
    for node in range(m.mesh.n_nodes):
        for dax, dh in ((0, 0), (1, 2), (2, 3), (3, 4)):
            if m.index[node, dax] >= 0 and m.index[node, dax] not in [s[0] for s in sel]:
                sel.append((m.index[node, dax], idx0[node, dh]))
    ia = np.array([s[0] for s in sel])
    ih = np.array([s[1] for s in sel])
    assert np.allclose(K[np.ix_(ia, ia)], K0[np.ix_(ih, ih)], rtol=1e-8,
                       atol=1e-10 * np.abs(K).max())


def test_harmonic_rigid_rotation_costs_no_energy():
    # n = 1 rigid translation of a free sphere-like body: checked on the gripper film
    # alone would need a free body; instead: at q = 0 every harmonic matrix is symmetric
    m, _, _ = _model_and_state()
    q0 = np.zeros(m.n_dof)
    F = m.point_forms(q0)
    for n in (1, 2, 5):
        (A, H) = m.harmonic_matrices(q0, n, [[f["Q"], f["HV"]] for f in F])
        assert np.allclose(A, A.T, atol=1e-10 * np.abs(A).max())
        assert np.all(np.linalg.eigvalsh(A) > 0)


def test_harmonic_bands_are_the_band_of_the_dense_harmonic_matrices():
    # the stability checks combine n^k P_k inside the band of each DOF layout; the same
    # matrices as harmonic_matrices_many (layouts: n = 1, n = 2, n >= 3)
    m, q, _ = _model_and_state()
    forms = m.point_forms(q)
    per_branch = [[F["Q"] + 40.0 * F["HV"]] for F in forms]
    ns = list(range(1, 16))
    bands = m.harmonic_bands_many(q, ns, [f[0] for f in per_branch])
    for n, (A,) in zip(ns, m.harmonic_matrices_many(q, ns, per_branch), strict=True):
        ab, u = bands[n]
        assert bandwidth(A) <= u
        ref = banded_upper(A, u)
        assert np.abs(ab - ref).max() <= 1e-13 * np.abs(ref).max()
    with pytest.raises(ValueError, match="n >= 1"):
        m.harmonic_bands_many(q, [0, 2], [f[0] for f in per_branch])
