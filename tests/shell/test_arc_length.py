"""Arc-length continuation: Crisfield's method on an exactly solvable snap-through /
snap-back system, and the shell wrapper against load control below any limit point."""

import math

import numpy as np
import pytest

from shellgrip.shell.static import (
    ArcLengthOptions,
    arc_length_crisfield,
    solve_arc_length,
    solve_load_steps,
)

# shallow von Mises truss (two bars, half-span A, rise H, axial stiffness EA) whose apex
# (deflection w1, downwards) is loaded through a soft spring K (load point w2)
A, H, EA, K = 1.0, 0.5, 1.0, 0.1
L0 = math.hypot(A, H)


def truss_force(w1):
    """Apex force of the two bars at deflection w1: 2 EA x (1/L - 1/L0), x = H - w1."""
    x = H - w1
    return 2 * EA * x * (1 / np.hypot(A, x) - 1 / L0)


def _truss_problem():
    def residual(x):
        w1, w2 = x
        s = K * (w2 - w1)
        return np.array([truss_force(w1) - s, s])

    def factor(x):
        w1 = x[0]
        L = math.hypot(A, H - w1)
        kt = -2 * EA * (A**2 / L**3 - 1 / L0)  # d truss_force / d w1 (x = H - w1)
        Kt = np.array([[kt + K, -K], [-K, K]])
        return lambda b: np.linalg.solve(Kt, b)

    return residual, factor


def test_crisfield_traces_snap_through_and_snap_back_of_von_mises_truss():
    """Exact answers: lam = truss_force(w1) on the whole path; the load maximum is at
    L = (A^2 L0)^(1/3) (d truss_force/dx = 0), F_max = 2 EA x* (1/L* - 1/L0); the load
    point w2 = w1 + lam / K snaps back because K < 2 EA (1/A - 1/L0)."""
    residual, factor = _truss_problem()
    Ls = (A**2 * L0) ** (1 / 3)
    xs = math.sqrt(Ls**2 - A**2)
    fmax = 2 * EA * xs * (1 / Ls - 1 / L0)
    lam_end = 1.5 * fmax
    path = arc_length_crisfield(residual, factor, np.array([0.0, 1.0]), np.zeros(2),
                                lam_end, options=ArcLengthOptions(dlam0=0.002, rtol=1e-12,
                                                                  ds_max=1.0))
    assert path.completed, path.message
    assert path.lams[-1] == pytest.approx(lam_end, rel=1e-12)
    w1, w2 = path.states[:, 0], path.states[:, 1]
    np.testing.assert_allclose(path.lams, truss_force(w1), atol=1e-10 * fmax)
    np.testing.assert_allclose(w2, w1 + path.lams / K, atol=1e-9)
    # through both load limit points (max F_max, min -F_max) and onto the stiff branch
    i_min = int(np.argmin(path.lams))
    # (the discrete path points bracket the extrema to O(ds^2): about 1e-4 here)
    assert path.lams[:i_min].max() == pytest.approx(fmax, rel=1e-3)
    assert path.lams[i_min] == pytest.approx(-fmax, rel=1e-3)
    assert path.limit_points[0] == pytest.approx(fmax, rel=5e-4)
    assert w1[-1] > H + xs
    # the load point moved backwards somewhere (snap-back): load control in w2 would fail
    assert np.any(np.diff(w2) < 0)


def test_crisfield_reports_a_stall_instead_of_raising():
    residual, factor = _truss_problem()
    path = arc_length_crisfield(residual, factor, np.array([0.0, 1.0]), np.zeros(2), 1.0,
                                options=ArcLengthOptions(dlam0=0.02, max_iter=0,
                                                         rtol=1e-14))
    assert not path.completed and "ds_min" in path.message
    assert len(path.lams) == 1  # only the start point


def test_shell_arc_length_matches_load_control_on_cantilever():
    """Sze cantilever (VERIFICATION.md #8) on a coarse mesh, to half its P_max: the
    arc-length path at lam = 1 must equal the load-control solution (no limit point on
    this path)."""
    from shellgrip.mesh import plate_mesh
    from shellgrip.shell.loads import point_loads
    from shellgrip.shell.material import KirchhoffPlaneStress
    from shellgrip.shell.model import ShellModel, Supports

    mesh = plate_mesh(10.0, 1.0, 8, 1, "alternating")
    s = mesh.node_sets
    model = ShellModel(mesh, KirchhoffPlaneStress(1.2e6, 0.0), 0.1,
                       Supports(clamped=s["u0"]))
    f = point_loads(model, s["u1"], [[0.0, 0.0, 1.0]])  # P = 2 on the tip edge
    lines = []
    path = solve_arc_length(model, f, 1.0, options=ArcLengthOptions(dlam0=0.2, rtol=1e-9),
                            log=lines.append)
    assert path.completed, path.message
    ref = solve_load_steps(model, f, [0.4, 0.7, 1.0], rtol=1e-9)[-1][1]
    tip = s["u1"]
    u_arc = model.displacements(path.states[-1])[tip]
    u_lc = model.displacements(ref)[tip]
    np.testing.assert_allclose(u_arc, u_lc, atol=1e-6 * np.abs(u_lc).max())
    assert np.abs(u_lc[:, 2]).max() > 4.0  # truly large deflection (w/L > 0.4)
    assert len(lines) >= len(path.lams) - 1 and "lam =" in lines[-1]
    assert np.all(np.diff(path.lams) > 0) and path.limit_points == ()


def test_limit_point_estimate_uses_the_arc_length_of_unequal_steps():
    """The parabola through the three points around a maximum is taken in the path's arc
    length: exact for a load factor quadratic in it, whatever the step lengths (in step
    units, as before session 25, it would be 1.11 here)."""
    from shellgrip.shell.static import _limit_points

    s = np.array([0.0, 0.5, 0.6, 1.5])
    lam = 1.0 - (s - 0.55) ** 2
    assert _limit_points(lam, np.diff(s, prepend=0.0)) == pytest.approx((1.0,), abs=1e-12)
    assert _limit_points(lam)[0] == pytest.approx(1.11)
