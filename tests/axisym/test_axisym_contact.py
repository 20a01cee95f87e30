"""Film-shell penalty contact of the gripper deflation (axisym/contact.py)."""

import math

import numpy as np
import pytest

from shellgrip.axisym.contact import FilmShellContact
from shellgrip.axisym.deflation import DeflationOptions, GripperPath, gripper_deflation
from shellgrip.design import GripperDesign

#: coarse meridian mesh (shell, film) that keeps these runs to seconds
MESH = (24, 16)


def _options(**kw):
    return DeflationOptions(to=0.86, check_bifurcation=False, shell_elements=MESH[0],
                            film_elements=MESH[1], step=0.03, step_max=0.06, step_min=1e-4,
                            **kw)


def test_gap_of_a_lifted_film_is_the_distance_to_the_sphere():
    # independent answer: a film point (r, dz) inside the hemisphere of radius R is
    # R - sqrt(r^2 + dz^2) from it (along the ray from the centre), so the signed gap is
    # that minus (h + t) / 2; the film lifted by dz everywhere but at the joint node
    d = GripperDesign()
    path = GripperPath(d, _options())
    m = path.model
    c = path.contact
    dz = 0.3 * d.R
    off = m.mesh.node_offsets()[1]
    q = np.zeros(m.n_dof)
    cidx = m.index[off + 1:, 1]
    q[cidx[cidx >= 0]] = dz
    g = c.gaps(q)
    qn = m.node_values(q)
    e_f = c._e_f
    far = e_f >= 1  # elements not touching the joint node lie flat at z = dz
    H, *_ = m._hermite(c.film, m._branch_nodes(c.film, qn))
    r = np.sum(c._const_f["Nf"] * H[e_f, :4], -1)
    exact = d.R - np.sqrt(r**2 + dz**2) - 0.5 * (d.h + d.t)
    # ... where that ray meets the shell's meridian, not the fixed valve cap around the axis
    far &= np.arctan2(r, dz) > 1.5 * d.valve_angle
    assert np.max(np.abs(g[far] - exact[far])) < 1e-6 * d.R


@pytest.fixture(scope="module")
def traced(tmp_path_factory):
    d = GripperDesign()
    out_off = tmp_path_factory.mktemp("off")
    out_on = tmp_path_factory.mktemp("on")
    on = gripper_deflation(d, _options(contact=True), out=out_on)
    off = gripper_deflation(d, _options(contact=False), out=out_off)
    return (d, on, off, np.load(out_off / "state.npz")["y"],
            np.load(out_on / "state.npz")["y"])


def test_contact_keeps_the_film_out_of_the_shell(traced):
    d, on, off, _, _ = traced
    # without contact the film passes through the shell (the test can fail) ...
    assert off["contact_gap_m"].min() < -0.1 * d.t
    assert np.all(off["contact_force_N"] == 0)
    # ... with it the overlap stays below the stated residual penetration of the penalty
    assert on["completed"] and on["contact_start"] is not None
    assert on["contact_gap_m"].min() > -0.05 * d.t
    assert on["contact_force_N"][-1] > 0
    assert on["contact"]["largest_penetration_m"] < 0.05 * d.t
    # contact starts late in the stroke (docs: ~ -0.84 on the default design)
    assert -0.87 < on["contact_start"]["dVbar"] < -0.8
    # before contact the penalty is inactive: both paths agree to round-off
    before = on["dVbar"] > on["contact_start"]["dVbar"] + 1e-9
    n = int(before.sum())
    assert n > 5 and np.allclose(on["P_Pa"][:n], off["P_Pa"][:n], rtol=1e-9, atol=1e-9)
    # the contact support raises the suction needed for the same stroke
    assert on["P_Pa"][-1] > off["P_Pa"][-1]


def test_contact_derivatives_match_finite_differences(traced):
    d, _, _, y, _ = traced
    path = GripperPath(d, _options())
    c = FilmShellContact(path.model)
    q = y[: path.n]
    assert np.sum(c.gaps(q) < 0) > 5  # a penetrated state: the penalty is active
    E, g, H = c.derivatives(q)
    rng = np.random.default_rng(7)
    dq = rng.standard_normal(path.n) * path.model.state_scale(1e-2) * 1e-3
    s = 1e-3
    Ep, gp, _ = c.derivatives(q + s * dq)
    Em, gm, _ = c.derivatives(q - s * dq)
    assert abs((Ep - Em) / (2 * s) - g @ dq) < 1e-6 * abs(g @ dq)
    assert np.linalg.norm((gp - gm) / (2 * s) - H @ dq) < 1e-6 * np.linalg.norm(H @ dq)
    assert np.allclose(H, H.T, rtol=0, atol=1e-12 * np.abs(H).max())
    # the total force is the penalty's: sum w k <-g>
    assert math.isclose(c.force(q), float(np.sum(c.w * c.k * np.maximum(-c.gaps(q), 0))))


def test_penalty_stiffness_rejects_bad_factor():
    with pytest.raises(ValueError, match="contact_factor"):
        DeflationOptions(contact_factor=0.0)


def test_harmonic_contact_stiffness_n0_is_the_axisymmetric_penalty_hessian(traced):
    # second derivation: the n = 0 harmonic of the linearised (bilateral) penalty, restricted
    # to the axisymmetric DOFs, is the penalty Hessian of the axisymmetric state up to the
    # terms k g d2g it leaves out, O(penetration / element length) ~ 3e-3 t / 1 mm here
    d, _, _, _, y_on = traced
    path = GripperPath(d, _options())
    m, c = path.model, path.contact
    q = y_on[: path.n]
    _, _, H = c.derivatives(q)
    K0 = c.harmonic_stiffness(q, 0)
    idx0, _, _ = m.harmonic_dofs(0)
    sel = {}
    for node in range(m.mesh.n_nodes):
        for dax, dh in ((0, 0), (1, 2), (2, 3), (3, 4)):
            if m.index[node, dax] >= 0 and idx0[node, dh] >= 0:
                sel[m.index[node, dax]] = idx0[node, dh]
    ia = np.array(list(sel))
    ih = np.array([sel[k] for k in ia])
    A, B = H[np.ix_(ia, ia)], K0[np.ix_(ih, ih)]
    assert np.abs(A).max() > 0
    assert np.abs(A - B).max() < 5e-3 * np.abs(A).max()
    K2 = c.harmonic_stiffness(q, 2)
    assert np.allclose(K2, K2.T) and np.all(np.linalg.eigvalsh(K2) > -1e-9 * np.abs(K2).max())
