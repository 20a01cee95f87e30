"""HHT-alpha integrator on exactly solvable systems (STYLE.md: PyElastica's practice).

Independent answers: the closed-form free response of a damped oscillator
m x'' + c x' + k x = 0, and the HHT method's known second-order convergence
(Hilber, Hughes & Taylor 1977, Earthquake Eng. Struct. Dyn. 5:283).
"""

import math

import numpy as np
import pytest

from shellgrip.solvers.dynamics import DynamicsError, DynamicsOptions, DynamicsSystem, integrate


def oscillator(m=2.0, k=50.0, beta=0.01):
    def internal(u):
        return k * u, np.array([[k]])

    return DynamicsSystem(mass=np.array([m]), internal=internal,
                          energy=lambda u: 0.5 * k * float(u @ u)), m, k, beta


def exact(t, x0, m, k, c):
    wn = math.sqrt(k / m)
    zeta = c / (2 * math.sqrt(k * m))
    wd = wn * math.sqrt(1 - zeta**2)
    return x0 * np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t))


def run(dt, alpha=-0.05, beta=0.01):
    sys_, m, k, b = oscillator(beta=beta)
    opts = DynamicsOptions(t_end=2.0, dt_initial=dt, dt_min=dt, dt_max=dt, alpha=alpha,
                           rayleigh_beta=beta, grow=1.0, rtol=1e-11)
    # start from rest at x0 = 0.01: an initial displacement needs u0 and a free start
    res = integrate(sys_, np.array([0.01]), opts)
    t = np.array(res.t)
    x = np.array([u[0] for u in res.u])
    return t, x, m, k, beta * k


@pytest.mark.parametrize("alpha", [0.0, -0.05, -0.3])
def test_damped_oscillator_second_order(alpha):
    errs = []
    dts = [0.02, 0.01, 0.005]
    for dt in dts:
        t, x, m, k, c = run(dt, alpha)
        errs.append(np.max(np.abs(x - exact(t, 0.01, m, k, c))))
    rate = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert rate == pytest.approx(2.0, abs=0.15)
    assert errs[-1] < 0.01 * 0.01  # under 1 % of the 10 mm amplitude at dt = 5 ms


def test_energy_balance_of_damped_oscillator():
    sys_, m, k, _ = oscillator()
    opts = DynamicsOptions(t_end=2.0, dt_initial=0.002, dt_min=0.002, dt_max=0.002, alpha=0.0,
                           rayleigh_beta=0.01, grow=1.0, rtol=1e-11)
    res = integrate(sys_, np.array([0.01]), opts)
    total0 = res.strain[0] + res.kinetic[0]
    total1 = res.strain[-1] + res.kinetic[-1] + res.dissipated[-1]
    assert total1 == pytest.approx(total0, rel=2e-3)


def test_constrained_pair_follows_prescribed_motion():
    # two masses on springs; constraint u0 + u1 = s(t) = 1e-3 t.  After the (overdamped)
    # start-up transient each mass moves at s'/2 with no acceleration, so the multiplier is
    # spring + Rayleigh damping force: k s/2 + beta k s'/2
    k = 1000.0
    K = np.array([[k, 0.0], [0.0, k]])
    s = lambda t: 1e-3 * t  # noqa: E731
    sys_ = DynamicsSystem(mass=np.array([1e-3, 1e-3]), internal=lambda u: (K @ u, K),
                          constraint=lambda u, t: (u[0] + u[1] - s(t), np.array([1.0, 1.0]),
                                                   None))
    res = integrate(sys_, np.zeros(2), DynamicsOptions(t_end=5.0, dt_initial=0.05, dt_max=0.2))
    for t, u in zip(res.t, res.u, strict=True):
        assert u[0] + u[1] == pytest.approx(s(t), abs=1e-14)
    assert res.lam[-1] == pytest.approx(k * s(5.0) / 2 + 0.01 * k * 1e-3 / 2, rel=1e-3)
    assert res.t[-1] == pytest.approx(5.0)


def test_work_log_of_a_rigid_pendulum_is_gravity_alone():
    # a mass on a massless rod of length L (constraint |x|^2 / L^2 - 1 = 0), released
    # horizontally: the rod's tension swings from 0 to 3 m g and does no work, so the
    # integrator's work log must be gravity's m g (y_0 - y) at every step.  The trapezoid
    # of the constraint force lam dg . du made up a work of order dlam ddg . du / 4 per step.
    m, g0, L = 0.1, 9.81, 0.2

    def constraint(u, t):
        return (float(u @ u) / L**2 - 1.0, 2.0 * u / L**2, 2.0 * np.eye(2) / L**2)

    sys_ = DynamicsSystem(mass=np.array([m, m]),
                          internal=lambda u: (np.zeros(2), np.zeros((2, 2))),
                          energy=lambda u: 0.0, external=lambda t: np.array([0.0, -m * g0]),
                          constraint=constraint)
    opts = DynamicsOptions(t_end=0.5, dt_initial=0.01, dt_min=0.01, dt_max=0.01, alpha=-0.05,
                           rayleigh_beta=0.0, grow=1.0, rtol=1e-12, atol=1e-14)
    res = integrate(sys_, np.array([L, 0.0]), opts)
    y = np.array([u[1] for u in res.u])
    assert y.min() < -0.9 * L  # it swung through the bottom
    assert np.max(np.abs(np.array(res.lam))) > 0  # with a tension that varies
    np.testing.assert_allclose(res.work, -m * g0 * y, rtol=0, atol=1e-9 * m * g0 * L)


def test_failure_keeps_accepted_steps():
    # a force that becomes NaN after u > 1: the integrator stops with a clear message
    def internal(u):
        f = np.where(u > 0.5, np.nan, 10 * u)
        return f, np.array([[10.0]])

    sys_ = DynamicsSystem(mass=np.array([1.0]), internal=internal,
                          external=lambda t: np.array([100.0 * t]))
    with pytest.raises(DynamicsError, match="no convergence") as exc:
        integrate(sys_, np.zeros(1), DynamicsOptions(t_end=10, dt_initial=0.01, dt_min=1e-3))
    res = exc.value.result
    assert len(res.t) > 2
    # the failed attempts are counted: they cut dt down to dt_min (at least two of them);
    # most stop at their first (NaN) residual, before a Newton matrix is formed
    assert res.newton_rejections >= 2
    assert res.rejected_iterations >= res.newton_rejections
    assert 0 <= res.rejected_tangents < res.rejected_iterations


def test_options_validation():
    with pytest.raises(ValueError, match="alpha"):
        DynamicsOptions(alpha=0.2)
    with pytest.raises(ValueError, match="dt_min"):
        DynamicsOptions(dt_min=1.0, dt_initial=0.1)


def _bouncing_ball(energy_tol, dt_min=1e-7, energy_excess="stop", beta=0.0,
                   damping_tangent="current"):
    # a 1 kg ball dropped from 10 mm onto a stiff one-sided spring (a penalty contact):
    # exactly, no energy is lost or gained, so it returns to 10 mm after each bounce
    m, g, kc, h0 = 1.0, 9.81, 1e6, 0.01

    def internal(u):
        return np.array([kc * min(u[0], 0.0)]), np.array([[kc if u[0] < 0 else 0.0]])

    sys_ = DynamicsSystem(mass=np.array([m]), internal=internal,
                          energy=lambda u: 0.5 * kc * min(u[0], 0.0) ** 2,
                          external=lambda t: np.array([-m * g]))
    o = DynamicsOptions(t_end=0.5, dt_initial=0.005, dt_min=dt_min, dt_max=0.005, alpha=0.0,
                        rayleigh_beta=beta, rtol=1e-12, atol=1e-12, energy_tol=energy_tol,
                        energy_excess=energy_excess, damping_tangent=damping_tangent)
    r = integrate(sys_, np.array([h0]), o)
    u = np.array([x[0] for x in r.u])
    # mechanical energy incl. gravity's potential, relative to the initial m g h0
    E = (np.array(r.kinetic) + np.array(r.strain) + m * g * u) / (m * g * h0)
    return r, E


def test_energy_check_stops_penalty_contact_from_gaining_energy():
    # the trapezoidal rule with a non-smooth penalty force gains energy at the impacts
    # (here 17x over 0.5 s: the ball bounces far above its start); with the energy check the
    # gaining steps are retried with smaller dt and the energy never exceeds its start
    plain, E_plain = _bouncing_ball(None)
    assert E_plain.max() > 2.0 and plain.energy_rejections == 0
    checked, E = _bouncing_ball(1e-3)
    assert checked.energy_rejections > 0
    assert E.max() <= 1.0 + 1e-3 * len(E)
    assert min(checked.t[i + 1] - checked.t[i] for i in range(len(checked.t) - 1)) < 0.005
    assert checked.t[-1] == pytest.approx(0.5)


def test_energy_projection_at_dt_min_balances_the_gaining_steps():
    # with dt_min = 1e-4 s the impacts still gain energy at dt_min: "stop" ends the run
    # there, "project" takes the excess out of the kinetic energy and goes on, and the
    # energy never exceeds its start.  (Steps that lose energy at an impact are accepted,
    # so the ball loses energy over the bounces: the check is one-sided by design.)
    with pytest.raises(DynamicsError, match="energy grows"):
        _bouncing_ball(1e-3, dt_min=1e-4)
    r, E = _bouncing_ball(1e-3, dt_min=1e-4, energy_excess="project")
    assert r.t[-1] == pytest.approx(0.5)
    assert r.energy_projections > 0 and r.energy_removed > 0
    assert E.max() <= 1.0 + 1e-3 * len(E)
    assert E[-1] + r.energy_removed / (9.81 * 0.01) <= 1.0 + 1e-3 * len(E)


def test_frozen_damping_counts_only_the_damping_it_applied():
    # with the damping tangent frozen at the step start, the contact's stiffness is not in
    # the damping of the step in which the ball reaches the spring; the energy log must
    # count the dissipation that was applied (counting beta K_1 v^2 there adds a large
    # spurious term, which the energy check would take for a gain).  Balance: mechanical
    # energy + dissipated = the start, to the check's tolerance
    r, E = _bouncing_ball(1e-3, dt_min=1e-5, beta=1e-3, damping_tangent="step_start")
    assert r.t[-1] == pytest.approx(0.5)
    D = np.array(r.dissipated) / (9.81 * 0.01)
    assert D[-1] > 0.05  # the contact is damped while it is closed
    assert np.all(E + D <= 1.0 + 1e-3 * np.arange(1, len(E) + 1))


def _double_well(psd: bool):
    # a mass in the double well U = k (u^2 - a^2)^2 / 4, released from the hump's flank:
    # K_t = k (3 u^2 - a^2) < 0 for |u| < a / sqrt(3), where damping proportional to K_t
    # pushes the mass along instead of holding it back
    m, k, a = 1.0, 4.0e6, 0.01

    def internal(u):
        f = k * u * (u * u - a * a)
        K = k * (3 * u * u - a * a)
        return (f, K, np.maximum(K, 0.0)) if psd else (f, K)

    sys_ = DynamicsSystem(mass=np.array([m]), internal=internal,
                          energy=lambda u: 0.25 * k * float(u[0] ** 2 - a * a) ** 2)
    o = DynamicsOptions(t_end=1.0, dt_initial=1e-3, dt_min=1e-3, dt_max=1e-3, alpha=-0.05,
                        rayleigh_beta=0.01, damping_tangent="step_start", grow=1.0,
                        rtol=1e-12, atol=1e-14)
    return integrate(sys_, np.array([0.1 * a]), o)


@pytest.mark.parametrize("tangent", ["step_start", "current"])
def test_deferred_damping_stiffness_gives_the_same_run(tangent):
    # K_d passed as a zero-argument callable: the same trajectory as the matrix itself,
    # and with a frozen (step_start) damping it is evaluated once per accepted step (plus
    # the initial state) instead of at every Newton iteration
    m, k, a = 1.0, 4.0e6, 0.01
    calls = {"n": 0}

    def internal(u, deferred):
        f = k * u * (u * u - a * a)
        K = k * (3 * u * u - a * a)

        def kd():
            calls["n"] += 1
            return np.maximum(K, 0.0)

        return (f, K, kd) if deferred else (f, K, np.maximum(K, 0.0))

    o = DynamicsOptions(t_end=0.05, dt_initial=1e-3, dt_min=1e-3, dt_max=1e-3, alpha=-0.05,
                        rayleigh_beta=0.01, damping_tangent=tangent, grow=1.0,
                        rtol=1e-12, atol=1e-14)
    runs = [integrate(DynamicsSystem(mass=np.array([m]),
                                     internal=lambda u, dfr=dfr: internal(u, dfr)),
                      np.array([0.1 * a]), o) for dfr in (False, True)]
    np.testing.assert_array_equal(np.ravel(runs[0].u), np.ravel(runs[1].u))
    np.testing.assert_array_equal(runs[0].dissipated, runs[1].dissipated)
    steps, iterations = len(runs[1].t) - 1, int(np.sum(runs[1].iterations))
    if tangent == "step_start":
        assert calls["n"] == steps + 1 < iterations
    else:
        assert calls["n"] >= iterations


def test_damping_on_an_indefinite_tangent_does_negative_work():
    # beta K_t: the logged dissipation falls while the mass crosses the hump region;
    # beta K_d with K_d = max(K_t, 0) (a positive semi-definite damping stiffness) never
    # does, and the mass settles into a well with less energy than it started with
    plain = np.diff(_double_well(psd=False).dissipated)
    assert plain.min() < 0
    r = _double_well(psd=True)
    assert np.diff(r.dissipated).min() >= -1e-15
    E = np.array(r.kinetic) + np.array(r.strain)
    assert E[-1] < E[0] and abs(r.u[-1][0]) > 0.005


def test_energy_check_leaves_a_smooth_oscillator_alone():
    sys_, m, k, _ = oscillator()
    opts = DynamicsOptions(t_end=1.0, dt_initial=0.002, dt_min=0.002, dt_max=0.002, alpha=-0.05,
                           rayleigh_beta=0.01, grow=1.0, rtol=1e-11, energy_tol=1e-3)
    res = integrate(sys_, np.array([0.01]), opts)
    assert res.energy_rejections == 0 and res.t[-1] == pytest.approx(1.0)


@pytest.mark.parametrize("newton,with_force", [("full", False), ("full", True),
                                               ("modified", True)])
def test_restart_from_a_step_state_continues_exactly(newton, with_force):
    # stop after 12 steps, continue from the reported state: the same trajectory as one run
    # (frozen damping tangent, whose damping force depends on the previous step's K -- with
    # a force function, on the K of the step's last iterate with a tangent)
    k = 50.0

    def internal(u):
        return k * u + 40.0 * u**3, np.diag(k + 120.0 * u**2)

    sys_ = DynamicsSystem(mass=np.array([2.0, 1.0]), internal=internal,
                          force=(lambda u: k * u + 40.0 * u**3) if with_force else None,
                          energy=lambda u: float(0.5 * k * u @ u + 10.0 * np.sum(u**4)),
                          external=lambda t: np.array([3.0 * t, -1.0]))
    opts = DynamicsOptions(t_end=1.0, dt_initial=0.01, dt_max=0.05, alpha=-0.1,
                           damping_tangent="step_start", energy_tol=0.05, rtol=1e-12,
                           newton=newton)
    whole = integrate(sys_, np.zeros(2), opts)
    saved = {}

    def stop(info):
        if info["step"] == 12:
            saved.update(info["restart"])
            return False

    integrate(sys_, np.zeros(2), opts, on_step=stop)
    assert saved["step"] == 12 and len(whole.t) > 20
    rest = integrate(sys_, np.zeros(2), opts, restart=saved)
    assert rest.t[-1] == pytest.approx(whole.t[-1], abs=1e-12)
    assert np.allclose(rest.u[-1], whole.u[-1], rtol=1e-13, atol=1e-15)
    assert np.allclose(rest.v[-1], whole.v[-1], rtol=1e-12, atol=1e-14)


def _softening_spring(max_backtracks):
    # a massless DOF on a softening spring f = k a arctan(u / a), started at u0 = 1.7 a out
    # of equilibrium: the implicit step solves arctan(u1 / a) = 0 from a predictor (1.64 a)
    # beyond 1.39 a, where Newton's full steps overshoot further every iteration (the
    # textbook divergence of Newton on arctan) -- like a penalty contact switching pairs,
    # full steps that do not lower the residual
    k, a = 1.0, 1e-3

    def internal(u):
        return k * a * np.arctan(u / a), np.array([[k / (1.0 + (u[0] / a) ** 2)]])

    o = DynamicsOptions(t_end=1.0, dt_initial=0.5, dt_min=0.5, dt_max=0.5, alpha=0.0,
                        rayleigh_beta=0.0, max_backtracks=max_backtracks, rtol=1e-10)
    steps = []
    res = integrate(DynamicsSystem(mass=np.array([0.0]), internal=internal),
                    np.array([1.7 * a]), o, on_step=lambda info: steps.append(info["step"]))
    # the step counter is the integrator's own, whatever the line search did
    assert steps == [1, 2] and all(isinstance(s, int) for s in steps)
    return res


def test_backtracking_rescues_a_newton_step_that_overshoots():
    with pytest.raises(DynamicsError, match="no convergence") as exc, \
            np.errstate(over="ignore", invalid="ignore"):
        _softening_spring(0)  # plain Newton runs away along the flat arctan
    failed = exc.value.result  # one attempt at the only dt, its Newton matrices counted
    assert failed.newton_rejections == 1 and failed.rejected_tangents >= 1
    assert failed.rejected_iterations >= failed.rejected_tangents
    res = _softening_spring(6)
    assert res.stopped is None
    assert abs(res.u[-1][0]) < 1e-12  # the spring's only equilibrium


def test_backtracking_leaves_monotone_newton_steps_alone():
    # a run whose residual falls at every iteration is the same with and without it
    system, m, k, beta = oscillator()
    runs = []
    for nb in (0, 6):
        o = DynamicsOptions(t_end=0.5, dt_initial=0.01, dt_min=1e-4, dt_max=0.05,
                            rayleigh_beta=beta, max_backtracks=nb)
        runs.append(integrate(system, np.array([0.01]), o))
    np.testing.assert_array_equal(np.ravel(runs[0].u), np.ravel(runs[1].u))
    with pytest.raises(ValueError, match="max_backtracks"):
        DynamicsOptions(max_backtracks=-1)


def _bistable_counted(newton, with_force):
    # a bistable spring m u'' + k u (u^2 - a^2) = 0 released at 0.1 a: it falls into a
    # well through the hump (a tangent that changes sign); counts tangent evaluations
    m, k, a = 1.0, 4.0e6, 0.01
    calls = {"tangent": 0, "force": 0}

    def force(u):
        calls["force"] += 1
        return k * u * (u * u - a * a)

    def internal(u):
        calls["tangent"] += 1
        K = k * (3 * u * u - a * a)
        return k * u * (u * u - a * a), K, np.maximum(K, 0.0)

    o = DynamicsOptions(t_end=0.05, dt_initial=1e-3, dt_min=1e-5, dt_max=1e-3, alpha=-0.05,
                        rayleigh_beta=0.01, damping_tangent="step_start", grow=1.0,
                        rtol=1e-10, atol=1e-12, newton=newton)
    system = DynamicsSystem(mass=np.array([m]), internal=internal,
                            force=force if with_force else None)
    return integrate(system, np.array([0.1 * a]), o), calls


def test_iterates_without_their_tangent_and_modified_newton_follow_the_same_path():
    # the same run (to the Newton tolerance) with: the tangent at every iterate (no
    # force function given: exactly the integrator as it was); converging iterates
    # evaluated without their tangent; modified Newton -- each with fewer tangents
    ref, c_ref = _bistable_counted("full", False)
    lazy, c_lazy = _bistable_counted("full", True)
    mod, c_mod = _bistable_counted("modified", True)
    assert c_ref["force"] == 0
    for res in (lazy, mod):
        assert res.stopped is None and len(res.t) == len(ref.t)
        np.testing.assert_allclose(np.ravel(res.u), np.ravel(ref.u), rtol=0, atol=1e-9 * 0.01)
    assert c_mod["tangent"] < c_lazy["tangent"] < c_ref["tangent"]
    # the converging iterate of every step is evaluated without its tangent
    steps = len(ref.t) - 1
    assert c_ref["tangent"] - c_lazy["tangent"] == steps
    with pytest.raises(ValueError, match="newton"):
        DynamicsOptions(newton="quasi")
    with pytest.raises(ValueError, match="modified_contraction"):
        DynamicsOptions(modified_contraction=1.0)


def test_a_stalled_newton_iteration_is_given_up_early():
    """A Newton matrix 100x too stiff makes each correction shrink the residual by only
    1 %: such a step cannot converge, and the stall check gives it up at iteration
    stall_check = 6 (its residual has not halved over 3 iterations) instead of running
    all 15 -- except at dt_min, the last attempt, which runs to max_iterations; with
    stall_check = 0 every attempt does."""
    k = 1.0

    def internal(u):
        return k * u, np.array([[100.0 * k]])

    system = DynamicsSystem(mass=np.array([1e-12]), internal=internal,
                            external=lambda t: np.array([t]))
    per_attempt = {}
    for check in (6, 0):
        o = DynamicsOptions(t_end=1.0, dt_initial=0.01, dt_min=1e-3, dt_max=0.01,
                            alpha=0.0, rayleigh_beta=0.0, max_backtracks=0,
                            stall_check=check)
        with pytest.raises(DynamicsError, match="no convergence") as exc:
            integrate(system, np.zeros(1), o)
        r = exc.value.result
        assert r.newton_rejections == 3 and len(r.t) == 1  # dt 0.01, 0.0025, dt_min
        per_attempt[check] = r.rejected_iterations
    assert per_attempt == {6: 6 + 6 + 15, 0: 3 * 15}


def test_stall_check_options_are_validated():
    with pytest.raises(ValueError, match="stall_check"):
        DynamicsOptions(stall_check=3)  # must exceed stall_window = 3
    with pytest.raises(ValueError, match="stall_factor"):
        DynamicsOptions(stall_factor=1.0)
    with pytest.raises(ValueError, match="stall_window"):
        DynamicsOptions(stall_window=0)
    assert DynamicsOptions(stall_check=0).stall_check == 0
