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
    assert (data["stiffness"], data["kinematics"]) == ("initial_stress", "shell_space")


def test_the_two_k_delta_and_the_two_kinematics_are_different_problems():
    """Session 21: at hbar = 0.1 the whole derivative dK/du[u1] (initial displacement and
    material terms as well) gives a lower n = 2 pressure than the classical initial
    stress, and the shell-space kinematics (third form, volume element) lower it too; the
    default pair is the axisymmetric solver's, whose n = 2 value it approaches from above
    (0.465967 follower; +1.03 % on 64 base nodes, docs/shell-formulation.md)."""
    import pytest

    from shellgrip.shell.buckling import buckle_dome

    dome = Dome.from_normalized(0.1, math.pi / 2)
    p = {(s, k): buckle_dome(dome, "follower", modes=2, mesh=48, stiffness=s,
                             kinematics=k).lowest_by_n[2]
         for s in ("initial_stress", "tangent_derivative")
         for k in ("shell_space", "koiter")}
    assert p[("tangent_derivative", "shell_space")] < p[("initial_stress", "shell_space")]
    assert p[("tangent_derivative", "koiter")] < p[("initial_stress", "koiter")]
    assert p[("initial_stress", "shell_space")] < p[("initial_stress", "koiter")]
    assert 0 < p[("initial_stress", "shell_space")] / 0.465967 - 1 < 0.02
    with pytest.raises(ValueError, match="stiffness"):
        buckle_dome(dome, mesh=16, stiffness="secant")
    with pytest.raises(ValueError, match="kinematics"):
        buckle_dome(dome, mesh=16, kinematics="mindlin")


def test_cli_json_names_the_buckling_problem():
    from typer.testing import CliRunner

    from shellgrip.cli import app

    r = CliRunner().invoke(app, ["buckle", "--hbar", "0.02", "--solver", "shell", "--mesh",
                                 "16", "--modes", "2", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert (d["stiffness"], d["kinematics"]) == ("initial_stress", "shell_space")
    assert d["P_norm"] > 0


def test_rest_hessian_is_the_hessian_at_the_stress_free_rest_state():
    """K0 of linear buckling from the material part J^T W_kk J alone: the stress term
    vanishes at the rest state, so it equals the full Hessian there (both kinematics);
    away from rest it does not (the stress term is then real)."""
    from shellgrip.shell.buckling import dome_model

    dome = Dome.from_normalized(0.05, math.pi / 2)
    for kin in ("shell_space", "koiter"):
        model = dome_model(dome, 16, kin)
        zero = np.zeros(model.ndof)
        H, K = model.hessian(zero), model.rest_hessian()
        assert abs(H - K).max() <= 1e-12 * abs(H).max()
    d = 1e-3 * dome.R * np.random.default_rng(0).standard_normal(model.ndof)
    d[model.fixed_mask] = 0.0
    assert abs(model.hessian(d) - K).max() > 1e-6 * abs(H).max()  # the check can fail


def test_default_mesh_family_converges_to_the_axisymmetric_solver():
    """The default dome mesh since session 25 (uniform meridional spacing at 2/3 of the
    base spacing, two valve rings): the follower n = 2 pressure at hbar 0.02 within 1 %
    of the shell-of-revolution solver (its second method) on 32 base nodes (+0.52 %) and
    closer on 48 (+0.44 %); the legacy default of the same base ring is 1.04 % above; under
    dead load at hbar 0.05 the n = 1 tilt mode about the clamp stays above n = 2 on 32
    base nodes, where uniform spacing without the valve rings put it below
    (docs/shell-formulation.md, "Session 25")."""
    import pytest

    from shellgrip.shell.buckling import DomeMeshSpec, buckle_dome

    dome = Dome.from_normalized(0.02, math.pi / 2)
    axisym = buckle(dome, solver="axisym", harmonics=[2], modes=1).lowest["P_norm"]
    assert DomeMeshSpec(32).rings(math.pi / 2) == 12
    err = {n: buckle_dome(dome, "follower", modes=2, mesh=n).lowest_by_n[2] / axisym - 1
           for n in (32, 48)}
    assert 0 < err[48] < err[32] < 0.01
    legacy = buckle_dome(dome, "follower", modes=2, mesh=DomeMeshSpec.legacy(32))
    assert legacy.lowest_by_n[2] / axisym - 1 > 0.01
    thick = Dome.from_normalized(0.05, math.pi / 2)
    for pole_rings, n1_above_n2 in ((2, True), (0, False)):
        r = buckle_dome(thick, "dead", modes=3, mesh=DomeMeshSpec(32, pole_rings=pole_rings))
        assert (r.lowest_by_n.get(1, math.inf) > r.lowest_by_n[2]) == n1_above_n2
    with pytest.raises(ValueError, match="ring_factor"):
        DomeMeshSpec(ring_factor=0.0)


def test_cli_sets_the_3d_rings_and_end_refinement():
    from typer.testing import CliRunner

    from shellgrip.cli import app

    r = CliRunner().invoke(app, ["buckle", "--hbar", "0.02", "--solver", "shell", "--mesh",
                                 "16", "--rings", "7", "--end-refinement", "0.3",
                                 "--pole-rings", "1", "--modes", "2", "--json"])
    assert r.exit_code == 0, r.output
    m = json.loads(r.stdout)["mesh"]
    assert (m["n_circ"], m["n_merid"], m["end_refinement"], m["pole_rings"]) == \
        (16, 7, 0.3, 1)
    r = CliRunner().invoke(app, ["buckle", "--rings", "6"])
    assert r.exit_code != 0 and "--solver shell" in r.output
