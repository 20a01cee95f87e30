"""Cavity volume and its derivatives (issue 5, item 1).

Independent answers: the volume of a sphere and of a cube, the volume converging at
second order on refined sphere meshes, finite differences of gradient and Hessian, and
Boyle's law from shellgrip.rig.compressibility (written independently).
"""

import math

import numpy as np
import pytest

from shellgrip.mesh.generators import gripper_mesh
from shellgrip.rig.compressibility import cavity_volume_change
from shellgrip.shell.cavity import (
    IsothermalGas,
    enclosed_volume,
    volume_gradient,
    volume_hessian,
)


def cube():
    p = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    # outward-oriented faces of the unit cube (vertex index = 4x + 2y + z)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tri = []
    for a, b, c, d in quads:
        tri += [(a, b, c), (a, c, d)]
    return p, np.array(tri)


def test_cube_volume_exact():
    p, t = cube()
    assert enclosed_volume(p, t) == pytest.approx(1.0, abs=1e-15)
    assert enclosed_volume(p + 3.7, t) == pytest.approx(1.0, abs=1e-13)  # origin-independent


def test_gripper_mesh_volume_converges_at_second_order():
    R = 0.025
    exact = 2 / 3 * math.pi * R**3  # hemisphere over its base plane
    errs, hs = [], []
    for n in (16, 32, 64):
        mesh, _ = gripper_mesh(R, n_circ=n, n_merid=n // 4, n_film=n // 8)
        errs.append(abs(enclosed_volume(mesh.points, mesh.triangles) - exact) / exact)
        hs.append(1 / n)
    rate = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert rate == pytest.approx(2.0, abs=0.25)
    assert errs[-1] < 5e-3


def test_gradient_and_hessian_against_finite_differences():
    mesh, _ = gripper_mesh(0.025, n_circ=12, n_merid=4, n_film=2)
    rng = np.random.default_rng(0)
    x = mesh.points + 1e-3 * rng.standard_normal(mesh.points.shape)
    t = mesh.triangles
    g = volume_gradient(x, t)
    H = volume_hessian(x, t).toarray()
    assert np.allclose(H, H.T, atol=1e-15)
    h = 1e-7
    flat = x.ravel()
    for i in rng.choice(flat.size, 12, replace=False):
        e = np.zeros_like(flat)
        e[i] = h
        vp = enclosed_volume((flat + e).reshape(-1, 3), t)
        vm = enclosed_volume((flat - e).reshape(-1, 3), t)
        assert g[i] == pytest.approx((vp - vm) / (2 * h), rel=1e-6, abs=1e-12)
        gp = volume_gradient((flat + e).reshape(-1, 3), t)
        gm = volume_gradient((flat - e).reshape(-1, 3), t)
        assert np.allclose(H[:, i], (gp - gm) / (2 * h), rtol=1e-5, atol=1e-10)


def test_isothermal_gas_matches_boyle_correction():
    gas = IsothermalGas(V0_system=150e-6, V0_cavity=33e-6)
    dv_cav, dv_syr = 12e-6, 14e-6
    P = gas.suction(33e-6 - dv_cav, dv_syr)
    assert P > 0
    # the rig's Boyle correction (independent code) recovers the cavity change
    assert float(cavity_volume_change(dv_syr, P, 150e-6)) == pytest.approx(dv_cav, rel=1e-12)
    h = 1e-12
    fd = (gas.suction(21e-6 + h, dv_syr) - gas.suction(21e-6 - h, dv_syr)) / (2 * h)
    assert gas.dsuction_dV(21e-6, dv_syr) == pytest.approx(fd, rel=1e-5)
    with pytest.raises(ValueError, match="V0_system"):
        IsothermalGas(V0_system=1e-6, V0_cavity=2e-6)
