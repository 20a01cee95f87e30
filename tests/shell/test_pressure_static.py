"""Geometrically nonlinear static solves under a uniform pressure (follower and dead) on
an open surface: the cantilever strip of #8 against the elastica, solved independently
as a boundary-value problem (shellgrip.shell.benchmarks.elastica_cantilever)."""

import numpy as np
import pytest

from shellgrip.shell import benchmarks as b


def test_elastica_reference_has_the_linear_limits():
    """Small load: tip deflection q L^4 / (8 EI) and rotation q L^3 / (6 EI), both loads
    (Timoshenko & Gere); a follower and a dead load differ only at large deflection."""
    for follower in (True, False):
        X, Z, th = b.elastica_cantilever(1e-3, follower, continuation=1)
        assert Z / -1e-3 == pytest.approx(1 / 8, rel=1e-5)
        assert th / -1e-3 == pytest.approx(1 / 6, rel=1e-5)
        assert X == pytest.approx(1.0, abs=1e-6)
    follower, dead = b.elastica_cantilever(10.0, True), b.elastica_cantilever(10.0, False)
    assert follower[2] < -1.5 < -1.1 < dead[2] < -1.0  # tip turned 89 deg against 60 deg
    with pytest.raises(ValueError, match="load_parameter"):
        b.elastica_cantilever(-1.0)


@pytest.mark.parametrize("load", ["follower", "dead"])
def test_pressure_cantilever_matches_the_elastica(load):
    """q L^3 / EI = 10 on 32x4 in 5 load steps: the tip within 0.5 % of the elastica
    (measured -0.31 / -0.04 % follower, -0.09 / +0.01 % dead; docs/shell-formulation.md);
    the follower pressure's load stiffness on this open surface is not symmetric, and the
    Newton matrix keeps it."""
    rows = b.pressure_cantilever_case(load, nx=32, ny=4, steps=5, tolerance=0.005)
    assert len(rows) == 2 and all(r.passed for r in rows), [r.to_dict() for r in rows]
    # the two loads give different tips: the test tells them apart
    other = b.elastica_cantilever(10.0, follower=(load != "follower"))
    assert abs(rows[0].result - (1 - other[0])) > 0.2


def test_follower_newton_converges_quadratically_with_the_nonsymmetric_tangent():
    """One load step of the strip (q L^3 / EI from 5 to 7.5): with the exact load stiffness
    (not symmetric on this open surface) Newton ends quadratically (last contraction
    1.5e-5, measured); with its symmetric part instead it converges linearly (0.04-0.3
    per iteration) and needs more iterations to the same tolerance."""
    from shellgrip.mesh import plate_mesh
    from shellgrip.shell.loads import follower_pressure_load, follower_pressure_stiffness
    from shellgrip.shell.material import KirchhoffPlaneStress
    from shellgrip.shell.model import ShellModel, Supports
    from shellgrip.shell.static import solve_load_steps, solve_pressure_steps

    mesh = plate_mesh(10.0, 1.0, 16, 2)
    model = ShellModel(mesh, KirchhoffPlaneStress(1.2e6, 0.0), 0.1,
                       Supports(clamped=mesh.node_sets["u0"]))
    d0 = solve_pressure_steps(model, [0.25, 0.5])[-1][1]  # p = 1 Pa is q L^3 / EI = 10
    Kp = follower_pressure_stiffness(model, d0, 1.0)
    assert abs(Kp - Kp.T).max() > 1e-3 * abs(Kp).max()  # open surface: not symmetric
    full = solve_pressure_steps(model, [0.75], d0=d0)[-1][2]

    def symmetric_part(d):
        K = follower_pressure_stiffness(model, d, 1.0)
        return 0.5 * (K + K.T)

    sym = solve_load_steps(model, follower_pressure_load(model, d0, 1.0), [0.75], d0=d0,
                           load=lambda d: follower_pressure_load(model, d, 1.0),
                           load_stiffness=symmetric_part)[-1][2]

    def contractions(r):
        return np.array(r[1:]) / np.array(r[:-1])

    assert contractions(full.residual_norms)[-1] < 1e-3
    assert contractions(sym.residual_norms)[-2:].max() > 1e-2
    assert full.iterations < sym.iterations
    with pytest.raises(ValueError, match="ascending"):
        solve_pressure_steps(model, [0.75, 0.5])
    with pytest.raises(ValueError, match="load"):
        solve_pressure_steps(model, [0.75], load="hydrostatic")
    with pytest.raises(ValueError, match="both"):
        solve_load_steps(model, follower_pressure_load(model, d0, 1.0), [0.75],
                         load=lambda d: follower_pressure_load(model, d, 1.0))


def test_follower_arc_length_matches_load_control_and_finds_the_cap_snap():
    """Arc length under a follower pressure: on the strip it ends on the load-control
    state (no limit point there); on a clamped shallow cap (lambda = 3.9) it passes the
    axisymmetric snap-through, whose limit pressure the axisymmetric solver gives as
    0.64933 p_cl (its own continuation, the same to 1e-6 on 32-120 elements): 64x24
    within 2.5 % (measured -1.46 %; -0.8 % on 96x36, docs/shell-formulation.md)."""
    from shellgrip.mesh import plate_mesh
    from shellgrip.shell.material import KirchhoffPlaneStress
    from shellgrip.shell.model import ShellModel, Supports
    from shellgrip.shell.static import (
        ArcLengthOptions,
        solve_pressure_arc_length,
        solve_pressure_steps,
    )

    mesh = plate_mesh(10.0, 1.0, 16, 2)
    model = ShellModel(mesh, KirchhoffPlaneStress(1.2e6, 0.0), 0.1,
                       Supports(clamped=mesh.node_sets["u0"]))
    lc = solve_pressure_steps(model, np.linspace(0.1, 1.0, 10))[-1][1]
    path = solve_pressure_arc_length(model, 1.0, options=ArcLengthOptions(dlam0=0.1))
    assert path.completed and path.lams[-1] == pytest.approx(1.0)
    assert np.abs(path.states[-1] - lc).max() < 1e-8 * np.abs(lc).max()
    with pytest.raises(ValueError, match="p_end"):
        solve_pressure_arc_length(model, 0.0)

    (row,) = b.pressure_cap_snap_case(64, 24, dlam_max=0.03, tolerance=0.025)
    assert row.passed and row.reference == pytest.approx(0.64933, abs=1e-4), row.to_dict()
