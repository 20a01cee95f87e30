"""The solver='shell' branch of analysis.buckle: fields, files, eigen residuals, and the
cross-check against the shell-of-revolution solver's n = 2 value."""

import json
import math

import meshio
import numpy as np

from shellgrip.analysis.buckle import buckle
from shellgrip.design import Dome


def test_shell_branch_result_and_files(tmp_path):
    dome = Dome.from_normalized(0.01, math.pi / 2)
    r = buckle(dome, solver="shell", load="dead", modes=4, mesh=32, out=tmp_path)
    assert r.solver == "shell" and r.mesh["n_circ"] == 32 and r.mesh["nodes"] > 0
    ns = [row["n"] for row in r.rows]
    assert ns[:2] == [2, 2]  # the saddle mode and its rotated twin (SPEC section 3)
    assert all(row["residual"] < 1e-6 for row in r.rows)
    # VERIFICATION.md #3b: dead load, hbar = 0.01, n = 2: 0.5324 (coarse mesh: 2 %)
    assert abs(r.P_norm / 0.5324 - 1) < 0.02
    vtu = meshio.read(tmp_path / "modes.vtu")
    assert np.abs(vtu.point_data["mode_1"]).max() > 0
    data = json.loads((tmp_path / "buckling.json").read_text())
    assert data["modes"][0]["n"] == 2
