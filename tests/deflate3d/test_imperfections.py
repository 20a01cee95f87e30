"""Dome buckling modes used as imperfections (SPEC sections 3-4)."""

import math

import numpy as np
import pytest

from shellgrip.analysis.regimes import ovalisation
from shellgrip.design import GripperDesign
from shellgrip.mesh import gripper_mesh
from shellgrip.shell import imperfections as imp
from shellgrip.shell.gripper import shell_material_for_kernels


@pytest.fixture(scope="module")
def meshes():
    mesh, part = gripper_mesh(0.025, math.pi / 2, 16, 4, 3)
    return mesh, part, imp.hemisphere_submesh(mesh, part)


def test_pressure_load_is_exact_on_a_closed_surface(meshes):
    """On the closed gripper the follower load must equal -dV/dx and its load stiffness
    d2V/dx2 (shellgrip.shell.cavity, an independent implementation)."""
    from shellgrip.shell.cavity import volume_gradient, volume_hessian

    mesh, _, _ = meshes
    rng = np.random.default_rng(0)
    x = mesh.points + 1e-3 * rng.standard_normal(mesh.points.shape)
    f, Kp = imp.pressure_load(x, mesh.triangles)
    np.testing.assert_allclose(f, -volume_gradient(x, mesh.triangles), atol=1e-15)
    assert abs(Kp - volume_hessian(x, mesh.triangles)).max() < 1e-15


def test_free_and_clamped_dome_modes(meshes):
    d = GripperDesign()
    _, _, dome = meshes
    mat = shell_material_for_kernels(d.shell)
    E, hb = d.shell.E, d.hbar
    P_free, phi = imp.dome_buckling_mode(dome, mat, d.h, "free")
    P_cl, _ = imp.dome_buckling_mode(dome, mat, d.h, "clamped")
    # VERIFICATION.md #3b: free hemisphere, follower load, hbar = 0.05: P/(E hbar^3) = 0.5136
    # (n = 2); this 16-node-equator mesh is coarse, so a loose band (the converged value is
    # in docs/deflation.md)
    assert 0.35 < P_free / (E * hb**3) < 0.8
    # the free mode ovalises the base (n = 2 dominates the base ring's radial motion)
    base = dome.node_sets["base"]
    x = dome.points[base]
    ang = np.arctan2(x[:, 1], x[:, 0])
    ur = np.einsum("ij,ij->i", phi[base][:, :2], x[:, :2] / np.linalg.norm(x[:, :2], axis=1,
                                                                           keepdims=True))
    amps = [abs(np.sum(ur * np.exp(-1j * n * ang))) for n in range(5)]
    assert int(np.argmax(amps)) == 2
    assert ovalisation(x, x + 1e-4 * phi[base]).n2_amplitude > 0
    # clamping the base stiffens the dome; nothing buckles above Zoelly (VERIFICATION #2)
    zoelly = 2 * E * hb**2 / math.sqrt(3 * (1 - 0.25))
    assert P_free < P_cl < 1.1 * zoelly


def test_seed_amplitudes_and_film_extension(meshes):
    mesh, part, dome = meshes
    d = GripperDesign()
    seed = imp.dome_mode_imperfection(d, mesh, part, 0.01, 0.02)
    w = seed.offsets
    assert w.shape == (mesh.n_points, 3)
    # each mode has unit largest norm, so the sum is bounded by (0.01 + 0.02) h
    assert np.linalg.norm(w, axis=1).max() <= 0.03 * d.h * (1 + 1e-12)
    assert np.linalg.norm(w, axis=1).max() >= 0.01 * d.h
    # film centre does not move; the rim moves with the shell
    assert np.linalg.norm(w[mesh.node_sets["film_centre"]]) < 1e-15
    info = seed.to_dict()
    assert info["amplitude_free_h"] == 0.01 and info["amplitude_clamped_h"] == 0.02


def test_mode_file(tmp_path, meshes):
    mesh, _, _ = meshes
    rng = np.random.default_rng(3)
    path = tmp_path / "m.npz"
    np.savez(path, mode=rng.standard_normal((mesh.n_points, 3)))
    seed = imp.file_imperfection(path, mesh, 1e-3, 0.05)
    assert np.linalg.norm(seed.offsets, axis=1).max() == pytest.approx(5e-5)
    np.savez(path, wrong=np.zeros(3))
    with pytest.raises(ValueError, match="offsets"):
        imp.file_imperfection(path, mesh, 1e-3)
    np.savez(path, offsets=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="shape"):
        imp.file_imperfection(path, mesh, 1e-3)
