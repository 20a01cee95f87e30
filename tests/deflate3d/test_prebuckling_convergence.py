"""The 3D pre-buckling pressure converges to the axisymmetric solver's (a second method).

Default design, no imperfection, static volume control (``GripperModel.volume_path``).  The
3D pressure converges from below at second order from N = 64 on; the heavy version
(``python benchmarks/bench_deflate3d.py prebuckling --meshes 32,8,8 64,16,16 128,32,32
192,48,48``, docs/deflation.md, session 24) gives -16.2 / -4.7 / -1.2 / -0.5 % at dVbar
-0.02 and -14.5 / -6.1 / -1.9 / -0.9 % at -0.10 on N = 32 / 64 / 128 / 192, within 1 %
of it at every volume on N = 192.  The light version here: N = 32 and 64 must be below
the reference, and the error must shrink by more than 2x from 32 to 64.  The reference
is read from a path in steps of 0.0025 through a cubic spline (``np.interp`` on the
default adaptive path lies above the convex P(V) by up to 4.4 %).
"""

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from shellgrip.axisym.deflation import DeflationOptions, gripper_deflation
from shellgrip.design import GripperDesign
from shellgrip.shell.gripper import GripperMesh, gripper_model

VOLUMES = (0.01, 0.02, 0.05, 0.10)


def _pressures_3d(n):
    m = gripper_model(GripperDesign(), GripperMesh.from_level(n), contact=False)
    out = {}
    for v, u, p, _ in m.volume_path(VOLUMES):
        assert m.volume(u) / m.V0 - 1 == pytest.approx(-v, abs=1e-12)  # met exactly
        out[v] = p
    assert list(out) == list(VOLUMES), f"no equilibrium beyond {list(out)} on N = {n}"
    return out


@pytest.mark.slow
def test_3d_prebuckling_pressure_converges_to_the_axisymmetric_one_from_below():
    ax = gripper_deflation(GripperDesign(), DeflationOptions(
        to=0.11, step=0.0025, step_max=0.0025, check_bifurcation=False))
    ref = CubicSpline(-np.asarray(ax["dVbar"]), np.asarray(ax["P_Pa"]))
    p32, p64 = _pressures_3d(32), _pressures_3d(64)
    for v in (0.02, 0.10):
        e32, e64 = p32[v] / float(ref(v)) - 1, p64[v] / float(ref(v)) - 1
        assert e32 < e64 < 0
        assert abs(e64) < abs(e32) / 2
        assert abs(e64) < 0.07
