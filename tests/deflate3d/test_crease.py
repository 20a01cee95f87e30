"""The crease (a rigid joint with a 90 degree rest fold) against beam theory.

An L-shaped folded plate: plate A (x in [0, L], y in [0, b], z = 0) clamped at x = 0,
joined at x = L to plate B rising along z, loaded at its top edge by a force F along x.
With nu = 0 the bending is cylindrical and exact beam theory applies: B is a cantilever
(F L^3 / (3 D b)), A carries the constant moment F L and turns the joint by F L^2 / (D b),
so the tip moves

    u = F L^3 / (3 D b) + L * F L^2 / (D b) = (4/3) F L^3 / (D b),   D = E t^3 / 12

(membrane stretching of A by F is O((t / L)^2) smaller).  The gripper's equator is such
a joint.
"""

import numpy as np
import pytest

from shellgrip.mesh.core import Mesh, merge_meshes
from shellgrip.mesh.generators import plate_mesh
from shellgrip.shell.gripper import CompositeShellModel
from shellgrip.shell.loads import point_loads
from shellgrip.shell.material import KirchhoffPlaneStress
from shellgrip.shell.model import Supports
from shellgrip.shell.static import solve_linear

E, T, L, B, F = 1e6, 0.01, 1.0, 0.25, 1e-3


def folded_tip_ratio(nx: int, crease: str) -> float:
    ny = max(1, nx // 4)
    a = plate_mesh(L, B, nx, ny)
    p = plate_mesh(L, B, nx, ny)
    up = Mesh(np.stack([np.full(p.n_points, L), p.points[:, 1], p.points[:, 0]], 1),
              p.triangles, {})
    mesh = merge_meshes(a, up)
    x = mesh.points
    clamp = np.flatnonzero(np.abs(x[:, 0]) < 1e-12)
    tip = np.flatnonzero(np.abs(x[:, 2] - L) < 1e-12)
    on = (np.abs(x[:, 0] - L) < 1e-12) & (np.abs(x[:, 2]) < 1e-12)
    tri = mesh.triangles
    fold = np.stack([on[tri[:, (i + 1) % 3]] & on[tri[:, (i + 2) % 3]] for i in range(3)], 1)
    assert fold.sum() == 2 * ny  # one edge per joint triangle, two triangles per segment
    mat = KirchhoffPlaneStress(E, 0.0)
    model = CompositeShellModel(mesh, mat, T, Supports(clamped=clamp), materials=(mat,),
                                fold_edges=fold if crease == "joint" else None)
    forces = np.tile([F / len(tip), 0.0, 0.0], (len(tip), 1))
    d = solve_linear(model, point_loads(model, tip, forces))
    u = model.displacements(d)[tip, 0].mean()
    return float(u / (4.0 / 3.0 * F * L**3 / (E * T**3 / 12.0 * B)))


def test_rigid_joint_matches_beam_theory_at_second_order():
    r4, r8 = folded_tip_ratio(4, "joint"), folded_tip_ratio(8, "joint")
    assert abs(r8 - 1.0) < 0.005
    # O(h^2): halving the mesh cuts the error about four times
    assert 3.0 < abs(r4 - 1.0) / abs(r8 - 1.0) < 6.0


def test_plain_tan_crease_is_too_stiff():
    """Without the rest-fold offset the 45 degree rest tilt doubles d tan(phi) / d phi on
    the joint edge: the strip of joint elements is four times too stiff in bending, an
    O(h) error (measured 6 % low at nx = 8)."""
    assert folded_tip_ratio(8, "tan") < 0.95
    assert folded_tip_ratio(8, "joint") == pytest.approx(1.0, abs=0.005)
