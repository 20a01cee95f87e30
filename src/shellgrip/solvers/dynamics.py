"""Implicit dynamics (HHT-alpha) with an optional scalar constraint, for quasi-static paths.

SPEC section 4 follows the gripper through its instabilities with implicit dynamics: a
slow (20 s) volume ramp, small inertia, stiffness-proportional Rayleigh damping.  This
module integrates

    M a + C v + f_int(u) - lam * dg(u) = f_ext(t),     g(u, t) = 0   (optional)

with the Hilber-Hughes-Taylor alpha method (Hilber, Hughes & Taylor 1977): second-order
accurate, unconditionally stable for linear problems, with numerical dissipation of the
high frequencies controlled by ``alpha`` in [-1/3, 0] (alpha = 0 is the trapezoidal rule;
-0.05 is ABAQUS/Standard's default for transient fidelity, -0.41 its "quasi-static"
choice).  C = beta K_t(u) is stiffness-proportional Rayleigh damping with the current
tangent, or C = beta K_d(u) with a positive semi-definite K_d the system supplies.
The constraint (e.g. a prescribed cavity volume) is enforced exactly at the end
of every step; its multiplier ``lam`` is the reaction (the cavity pressure).

The step size adapts between ``dt_min`` and ``dt_max``: it grows after easy steps (few
Newton iterations) and is cut back on failure; a step that fails at ``dt_min`` stops the run
with :class:`DynamicsError`, keeping every accepted step in the result.

DOF layout: flat vectors of length n.  Mass is a length-n diagonal (lumped).  Matrices
from the system may be dense numpy arrays or scipy.sparse matrices.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from shellgrip.solvers.linear import SingularMatrixError, factorize


class DynamicsError(RuntimeError):
    """The integrator could not continue; ``result`` holds the accepted steps."""

    def __init__(self, message: str, result: DynamicsResult):
        super().__init__(message)
        self.result = result


@dataclass(frozen=True)
class DynamicsOptions:
    """Options of :func:`integrate` (times in s)."""

    t_end: float = 20.0
    dt_initial: float = 0.02
    dt_min: float = 1e-4
    dt_max: float = 0.2
    alpha: float = -0.05
    rayleigh_beta: float = 0.01
    rtol: float = 1e-8  # residual norm relative to the reference force norm
    atol: float = 1e-12  # absolute residual floor (N)
    max_iterations: int = 15
    # once a full Newton step (after the first) of a time step fails to lower the residual
    # norm, that and the later corrections of the step are halved up to this many times
    # until it falls (0: plain Newton).  Steps whose residual falls are untouched.
    max_backtracks: int = 6
    # stall check (an option, off by default): from iteration ``stall_check`` on (0: off),
    # a step above dt_min whose residual norm is above ``stall_factor`` times its value
    # ``stall_window`` iterations earlier is given up at once and retried with a smaller
    # dt, instead of running on to max_iterations (at dt_min, where a failure ends the run,
    # every iteration is used: a backtracking Newton can crawl and then converge).  It
    # saves the work of stalled steps (a thin design at N = 28: 1.7x faster on the same
    # path) but gives up some steps that would have converged, and on a snapping design
    # that moved the snap (docs/deflation.md, session 8), so it is not the default.
    stall_check: int = 0
    stall_window: int = 3
    stall_factor: float = 0.5
    easy_iterations: int = 4  # grow dt after a step converging in at most this many
    # "current": C = beta K_t(u) at the iterate (its u-derivative, beta dK/du v, is left out
    # of the Newton matrix); "step_start": C = beta K_t(u_n), frozen over the step, so the
    # Newton matrix is exact (quadratic convergence also at the velocities of a snap)
    damping_tangent: str = "current"
    # Newton matrix: "full" -- the tangent at every iterate; "modified" -- the tangent is
    # kept (and its factorisation reused) while each correction cuts the residual by at
    # least ``modified_contraction``, and formed again at the iterate where one does not.
    # With DynamicsSystem.force (the internal force without its tangent) and the frozen
    # damping tangent, iterates whose tangent is not needed are evaluated without it (the
    # tangent is most of the cost of an evaluation), in both modes.
    newton: str = "full"
    modified_contraction: float = 0.25
    grow: float = 1.5
    cut: float = 0.25
    # step acceptance by the energy balance (needs DynamicsSystem.energy): a converged step
    # whose kinetic + potential energy grows by more than energy_tol * (kinetic + potential
    # + external work so far) beyond the work done on the system in the step (minus the
    # Rayleigh dissipation) is rejected and retried with a smaller dt; at dt_min the run
    # stops.  HHT is dissipative for linear systems, not for non-smooth ones (penalty
    # contact), where a step can gain energy from nothing.  None: no check.
    # energy_scale (J): a floor under that reference energy, so that the first steps from
    # rest (all energies ~0, the start-up impulse of a constraint) are not judged against 0
    energy_tol: float | None = None
    energy_scale: float = 0.0
    # what a step that still gains energy at dt_min does: "stop" the run, or "project" --
    # accept it with its velocity scaled down so that the step's energy balance holds (the
    # excess is taken out of the kinetic energy; a numerical device for quasi-static runs,
    # not physics: the energy removed is counted in DynamicsResult.energy_removed).  A step
    # whose excess exceeds its kinetic energy stops the run either way.
    energy_excess: str = "stop"
    # "project": this many projections in consecutive accepted steps stop the run (the
    # integrator keeps gaining energy at dt_min: projecting would only hide it)
    max_consecutive_projections: int = 20

    def __post_init__(self):
        if not (-1 / 3 - 1e-12 <= self.alpha <= 0):
            raise ValueError(f"HHT alpha must lie in [-1/3, 0], got {self.alpha}")
        if not (0 < self.dt_min <= self.dt_initial <= self.dt_max):
            raise ValueError("need 0 < dt_min <= dt_initial <= dt_max, got "
                             f"{self.dt_min}, {self.dt_initial}, {self.dt_max}")
        if not (isinstance(self.max_backtracks, int) and self.max_backtracks >= 0):
            raise ValueError(f"max_backtracks must be an integer >= 0, got "
                             f"{self.max_backtracks!r}")
        if self.rayleigh_beta < 0:
            raise ValueError(f"Rayleigh beta must be >= 0 s, got {self.rayleigh_beta}")
        if self.energy_tol is not None and not self.energy_tol > 0:
            raise ValueError(f"energy_tol must be > 0 or None, got {self.energy_tol}")
        if self.energy_excess not in ("stop", "project"):
            raise ValueError("energy_excess must be 'stop' or 'project', got "
                             f"{self.energy_excess!r}")
        if self.damping_tangent not in ("current", "step_start"):
            raise ValueError("damping_tangent must be 'current' or 'step_start', got "
                             f"{self.damping_tangent!r}")
        if self.newton not in ("full", "modified"):
            raise ValueError(f"newton must be 'full' or 'modified', got {self.newton!r}")
        if not (0 < self.modified_contraction < 1):
            raise ValueError(f"modified_contraction must lie in (0, 1), got "
                             f"{self.modified_contraction!r}")
        if not (isinstance(self.stall_window, int) and self.stall_window >= 1):
            raise ValueError(f"stall_window must be an integer >= 1, got {self.stall_window!r}")
        if not (isinstance(self.stall_check, int)
                and (self.stall_check == 0 or self.stall_check > self.stall_window)):
            raise ValueError(f"stall_check must be 0 (off) or an integer > stall_window = "
                             f"{self.stall_window}, got {self.stall_check!r}")
        if not (0 < self.stall_factor < 1):
            raise ValueError(f"stall_factor must lie in (0, 1), got {self.stall_factor!r}")


#: the DynamicsResult counters of steps whose Newton iteration failed (also carried in the
#: restart state, so a resumed run keeps counting)
REJECTION_FIELDS = ("newton_rejections", "rejected_iterations", "rejected_tangents")


def _resolved(C):
    """A damping stiffness given as a matrix or a deferred zero-argument callable."""
    return _as_sparse(C() if callable(C) else C)


@dataclass
class DynamicsSystem:
    """The discrete system being integrated.

    Attributes:
        mass: (n,) lumped mass (kg).
        internal: u -> (f_int (n,), K_t (n, n)), internal force (N) and tangent (N/m);
            or (f_int, K_t, K_d) with K_d a positive semi-definite stiffness (N/m) on
            which the Rayleigh damping C = beta K_d is built instead of K_t.  K_d may be
            a zero-argument callable returning it: it is then evaluated only where used
            (with ``damping_tangent = "step_start"`` once per accepted step, not at
            every Newton iteration).  (A damping
            proportional to an indefinite tangent -- compressive initial stress after
            buckling -- does negative work on the unstable directions and feeds them.)
        energy: u -> potential energy (J): strain plus any penalty (contact) energy, for
            the energy log and the energy-balance step check (optional).
        external: t -> f_ext (n,) (N) (optional).
        constraint: (u, t) -> (g, dg (n,), d2g (n, n) or None): a scalar constraint
            g(u, t) = 0 with multiplier lam (optional).
        fixed: indices of DOFs held at their initial value.
        force: u -> f_int (n,), the internal force of ``internal`` without its tangent
            (optional: where it is cheaper, the integrator evaluates iterates whose
            tangent it does not need with it; needs ``damping_tangent = "step_start"``).
    """

    mass: np.ndarray
    internal: Callable
    force: Callable | None = None
    energy: Callable | None = None
    external: Callable | None = None
    constraint: Callable | None = None
    fixed: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))


@dataclass
class DynamicsResult:
    """Accepted steps: times (s), displacements, velocities, multipliers, energies, log."""

    t: list = field(default_factory=list)
    u: list = field(default_factory=list)
    v: list = field(default_factory=list)
    lam: list = field(default_factory=list)
    kinetic: list = field(default_factory=list)
    strain: list = field(default_factory=list)
    iterations: list = field(default_factory=list)
    dissipated: list = field(default_factory=list)
    work: list = field(default_factory=list)
    elapsed_s: float = 0.0
    stopped: str | None = None
    energy_rejections: int = 0
    # steps whose Newton iteration failed (retried with a smaller dt), and the iterations
    # and Newton matrices those attempts cost: the work a run spends on rejected steps
    newton_rejections: int = 0
    rejected_iterations: int = 0
    rejected_tangents: int = 0
    energy_projections: int = 0  # steps accepted with their velocity scaled down
    energy_removed: float = 0.0  # kinetic energy those projections took out (J)


def _as_sparse(K):
    return K if sp.issparse(K) else sp.csc_matrix(K)


def integrate(system: DynamicsSystem, u0, options: DynamicsOptions = DynamicsOptions(),
              v0=None, lam0: float = 0.0, on_step: Callable | None = None,
              keep_every: int = 1, restart: dict | None = None) -> DynamicsResult:
    """Integrate from rest (or ``v0``) to ``options.t_end``.

    ``on_step(step_info: dict)`` is called after each accepted step (for progress logs
    and writing results as they go); returning ``False`` stops the run cleanly.  Its
    ``"restart"`` entry (a dict of arrays and numbers) is the integrator's whole state
    after that step: passed back as ``restart`` (``u0`` then only gives the size) the run
    continues exactly as if it had not been interrupted (checkpoints of long runs).
    """
    o = options
    n = u0.size
    m = np.asarray(system.mass, dtype=float)
    free = np.setdiff1d(np.arange(n), system.fixed)
    all_free = free.size == n
    alpha = o.alpha
    frozen_damping = o.damping_tangent == "step_start"
    gamma = 0.5 - alpha
    beta_nm = 0.25 * (1.0 - alpha) ** 2

    lazy = frozen_damping and system.force is not None
    modified = o.newton == "modified"

    def forces(u, t, lam, tangent=True):
        if not tangent:
            f = system.force(u)
            fe = system.external(t) if system.external is not None else 0.0
            g, dg, d2g = (system.constraint(u, t) if system.constraint is not None
                          else (0.0, None, None))
            return f, None, None, fe, g, dg, d2g
        out = system.internal(u)
        f, K = out[0], _as_sparse(out[1])
        C = out[2] if len(out) > 2 else K  # the damping stiffness
        if not (frozen_damping and callable(C)):
            C = _resolved(C)  # a deferred one waits until the step is accepted
        fe = system.external(t) if system.external is not None else 0.0
        if system.constraint is not None:
            g, dg, d2g = system.constraint(u, t)
        else:
            g, dg, d2g = 0.0, None, None
        return f, K, C, fe, g, dg, d2g

    if restart is not None:
        u = np.array(restart["u"], dtype=float)
        n = u.size
        v, a = np.array(restart["v"], dtype=float), np.array(restart["a"], dtype=float)
        lam, t = float(restart["lam"]), float(restart["t"])
    else:
        u = np.array(u0, dtype=float)
        v = np.zeros(n) if v0 is None else np.array(v0, dtype=float)
        lam = float(lam0)
        t = 0.0
    f_n, _, C_n, fe_n, _, dg_n, _ = forces(u, t, lam)
    # the state the frozen damping stiffness is formed at (the last iterate with a tangent
    # of the previous step, see the acceptance below; a restart carries it)
    u_damping = (np.array(restart["u_damping"], dtype=float)
                 if restart is not None and "u_damping" in restart else u)
    if u_damping is not u:
        C_n = forces(u_damping, t, lam)[2]
    C_n = _resolved(C_n)
    # the damping force at t_n (with a frozen damping tangent it was formed with the
    # previous step's K, so a restart takes it from the saved state)
    damping_n = (np.array(restart["damping"], dtype=float) if restart is not None
                 else o.rayleigh_beta * (C_n @ v))
    if restart is None:
        # initial acceleration from equilibrium of the first state
        rhs = fe_n - f_n - damping_n + (lam * dg_n if dg_n is not None else 0.0)
        a = np.zeros(n)
        a[free] = rhs[free] / np.where(m[free] > 0, m[free], 1.0)
    res = DynamicsResult()
    scale = max(np.linalg.norm(f_n[free]), np.linalg.norm(np.atleast_1d(fe_n)), 1e-30)
    if restart is not None:
        scale = float(restart["scale"])
        res.energy_removed = float(restart.get("energy_removed", 0.0))
        res.energy_projections = int(restart.get("energy_projections", 0))
        for k in REJECTION_FIELDS:
            setattr(res, k, int(restart.get(k, 0)))

    def potential(uu):
        return float(system.energy(uu)) if system.energy is not None else math.nan

    energy_check = o.energy_tol is not None and system.energy is not None
    U_n = potential(u)
    work = float(restart["work"]) if restart is not None else 0.0

    def record(it_count, dissip):
        res.t.append(t)
        res.u.append(u.copy())
        res.v.append(v.copy())
        res.lam.append(lam)
        res.kinetic.append(0.5 * float(v @ (m * v)))
        res.strain.append(U_n)
        res.iterations.append(it_count)
        res.dissipated.append(dissip)
        res.work.append(work)

    if restart is None:
        record(0, 0.0)
        dt, dissipated, step = o.dt_initial, 0.0, 0
    else:
        dt, dissipated = float(restart["dt"]), float(restart["dissipated"])
        step = int(restart["step"])

    def evaluate(u1, lam1, state, tangent=True):
        # the HHT residual of a step from ``state`` (its start: u, v, a, dt, t1, the damping
        # stiffness and force there, f - lam dg - f_ext there) at the iterate (u1, lam1),
        # with what the Newton matrix and the step's bookkeeping need (K1, C1 None when
        # evaluated without the tangent)
        u, v, a, dt, t1, C_n, damping_n, rest_n = state
        a1 = (u1 - u - dt * v - dt * dt * (0.5 - beta_nm) * a) / (beta_nm * dt * dt)
        v1 = v + dt * ((1 - gamma) * a + gamma * a1)
        f1, K1, C1, fe1, g1, dg1, d2g1 = forces(u1, t1, lam1, tangent or not lazy)
        cforce1 = lam1 * dg1 if dg1 is not None else 0.0
        damp1 = o.rayleigh_beta * ((C_n if frozen_damping else C1) @ v1)
        r = (m * a1 + (1 + alpha) * (damp1 + f1 - cforce1 - fe1)
             - alpha * (damping_n + rest_n))
        r[system.fixed] = 0.0
        rn = float(np.linalg.norm(r[free]))
        if not math.isfinite(rn):
            rn = math.inf
        return (u1, lam1, a1, v1, f1, K1, C1, fe1, g1, dg1, d2g1, damp1, r, rn)

    t0 = time.perf_counter()
    run_of_projections = 0
    while t < o.t_end - 1e-12 * o.t_end:
        dt = min(dt, o.t_end - t)
        t1 = t + dt
        # predictor: constant-acceleration Newmark update of u
        u1 = u + dt * v + dt * dt * (0.5 - beta_nm) * a
        u1[system.fixed] = u[system.fixed]
        lam1 = lam
        converged = False
        history = []
        cforce_n = lam * dg_n if dg_n is not None else 0.0
        state = (u, v, a, dt, t1, C_n, damping_n, f_n - cforce_n - fe_n)
        ev = evaluate(u1, lam1, state)
        tan = ev  # the evaluation whose tangent the Newton matrix was formed with
        solve = None  # the factorised Newton matrix
        stale = False  # the Newton matrix is from an earlier iterate (modified Newton)
        tangents = 0  # Newton matrices formed in this step
        search = False  # backtracking: on once a full Newton step failed to lower |r|
        for it in range(1, o.max_iterations + 1):
            u1, lam1, a1, v1, f1, K1, C1, fe1, g1, dg1, d2g1, damp1, r, rn = ev
            gn = abs(float(g1)) if system.constraint is not None else 0.0
            history.append(rn)
            if rn <= o.rtol * scale + o.atol and (system.constraint is None or
                                                  gn <= 1e-12 * (1 + abs(float(g1) + 1))):
                if it > 1 or rn == 0.0:
                    converged = True
                    break
            if not math.isfinite(rn):
                break
            if (o.stall_check and it >= o.stall_check and dt > o.dt_min * (1 + 1e-9)
                    and rn > o.stall_factor * history[it - 1 - o.stall_window]):
                break  # stalled: a smaller dt is cheaper than the remaining iterations
            if solve is None or not (modified and stale):
                if K1 is None:  # evaluated without its tangent: form it here
                    ev = evaluate(u1, lam1, state)
                    u1, lam1, a1, v1, f1, K1, C1, fe1, g1, dg1, d2g1, damp1, r, rn = ev
                c_a = 1.0 / (beta_nm * dt * dt)
                c_v = gamma / (beta_nm * dt)
                Kd = C_n if frozen_damping else C1
                Keff = (sp.diags(m * c_a) + (1 + alpha) * (K1 + o.rayleigh_beta * c_v * Kd))
                if system.constraint is not None and d2g1 is not None:
                    Keff = Keff - (1 + alpha) * lam1 * _as_sparse(d2g1)
                Kff = _as_sparse(Keff).tocsc()
                if not all_free:  # slicing copies the matrix: only where DOFs are fixed
                    Kff = Kff[free][:, free]
                try:
                    # symmetric SuperLU with diagonal pivots, checked by the residual
                    # (threshold pivoting on a poor solve): the default partial pivoting
                    # fills an N = 32 gripper's Keff (1815 DOFs) to 2.8e6 entries, 0.475 s
                    # per factorisation, against 5.4e5 and 0.030 s
                    # (benchmarks/bench_dynamics_kernels.py)
                    solve = factorize(Kff)
                except (RuntimeError, SingularMatrixError):
                    break
                tan, stale = ev, False
                tangents += 1
            du = np.zeros(n)
            if system.constraint is None:
                du[free] = solve(-r[free])
                dlam = 0.0
            else:
                # bordered system [Keff, -(1+alpha) dg; dg^T, 0] [du; dlam] = -[r; g]
                x1, x2 = solve(np.column_stack([-r[free], (1 + alpha) * dg1[free]])).T
                dgf = dg1[free]
                denom = float(dgf @ x2)
                if denom == 0.0 or not math.isfinite(denom):
                    break
                dlam = (-float(g1) - float(dgf @ x1)) / denom
                du[free] = x1 + dlam * x2
            if not np.all(np.isfinite(du)):
                break
            # the tangent at the trial is needed only for a full Newton step from it
            trial = evaluate(u1 + du, lam1 + dlam, state, tangent=False)
            if stale and trial[-1] > o.modified_contraction * rn:
                # the kept matrix no longer contracts well enough: form the tangent at
                # the current iterate and take the correction again (next iteration)
                solve, stale = None, False
                continue
            stale = modified
            if not search and it > 1 and trial[-1] >= rn and o.max_backtracks > 0:
                search = True
            if search:
                # halve the correction until the residual falls (where penalty contact
                # pairs switch, full Newton steps can cycle between two states: a
                # session-5 run of the default design at N = 24 stopped at dt_min with
                # |r| alternating 5.78e-2, 5.77e-2, ...); keep the last halving if none
                # does
                frac = 1.0
                for _ in range(o.max_backtracks):
                    if trial[-1] < (1.0 - 1e-4 * frac) * rn:
                        break
                    frac *= 0.5
                    trial = evaluate(u1 + frac * du, lam1 + frac * dlam, state,
                                     tangent=False)
            ev = trial
            u1 = ev[0]
            # a correction at round-off level also ends the iteration (residual floor) --
            # if the residual is at a round-off level too: a vanishing correction far out
            # on a flat force (a diverged iterate) is not a solution
            if it > 1 and np.linalg.norm(du) <= 1e-13 * max(np.linalg.norm(u1), 1e-300):
                u1, lam1, a1, v1, f1, K1, C1, fe1, g1, dg1, d2g1, damp1, r, rn = ev
                forces_size = max(float(np.linalg.norm(f1[free])),
                                  float(np.linalg.norm((m * a1)[free])), scale)
                if rn <= 1e-8 * forces_size:
                    converged = True
                break
        if not converged:
            res.newton_rejections += 1
            res.rejected_iterations += len(history)
            res.rejected_tangents += tangents
            if dt <= o.dt_min * (1 + 1e-9):
                res.elapsed_s = time.perf_counter() - t0
                res.stopped = (f"no convergence at t = {t1:.6g} s with dt = dt_min = {dt:.3g} s; "
                               f"residual history {[f'{h:.2e}' for h in history]}; try a "
                               "smaller dt_min, more damping (rayleigh_beta) or alpha = -1/3")
                raise DynamicsError(res.stopped, res)
            dt = max(o.dt_min, dt * o.cut)
            continue
        # the work of the damping forces the step actually applied, by the trapezoid rule
        # like the external work below (with a frozen tangent, a contact that closes within
        # the step is in K1 but was not damped: counting beta v1 K1 v1 dt there reported
        # a spurious energy gain)
        d_step = 0.5 * float((damping_n + damp1) @ (u1 - u))
        # work of the external and constraint forces over the step (trapezoid rule)
        du_step = u1 - u
        w_step = float(0.5 * np.dot(np.broadcast_to(fe_n + fe1, du_step.shape), du_step))
        if system.constraint is not None:
            # the constraint force lam dg along the step: the integral of dg . du is
            # g(u1, t1) - g(u_n, t1) exactly (for g = G(u) - c(t)); only lam is taken by the
            # trapezoid.  (The trapezoid of lam dg . du adds (lam1 - lam_n)(dg1 - dg_n) . du
            # / 4, which where the multiplier swings -- contact chatter at constant volume --
            # fed a spurious work into the balance and hid real energy growth.)
            g_n1 = float(system.constraint(u, t1)[0])
            w_step += 0.5 * (lam + lam1) * (float(g1) - g_n1)
        U_1 = potential(u1)
        projected = False
        if energy_check:
            E_n = 0.5 * float(v @ (m * v)) + U_n
            E_1 = 0.5 * float(v1 @ (m * v1)) + U_1
            excess = E_1 - E_n - w_step + d_step
            budget = o.energy_tol * max(abs(E_n), abs(E_1), abs(work), o.energy_scale, 1e-300)
            if excess > budget:
                res.energy_rejections += 1
                at_min = dt <= o.dt_min * (1 + 1e-9)
                kin1 = 0.5 * float(v1 @ (m * v1))
                if (at_min and o.energy_excess == "project" and excess < kin1
                        and run_of_projections < o.max_consecutive_projections):
                    # scale v1 so the step balances: kinetic energy kin1 - excess
                    v1 = v1 * math.sqrt((kin1 - excess) / kin1)
                    damp1 = o.rayleigh_beta * ((C_n if frozen_damping else C1) @ v1)
                    d_new = 0.5 * float((damping_n + damp1) @ (u1 - u))
                    removed_step = kin1 - 0.5 * float(v1 @ (m * v1))
                    res.energy_projections += 1
                    res.energy_removed += removed_step
                    run_of_projections += 1
                    d_step = d_new
                    projected = True
                elif at_min:
                    res.elapsed_s = time.perf_counter() - t0
                    why = ""
                    if o.energy_excess == "project":
                        why = (f"; after {run_of_projections} projected steps in a row"
                               if run_of_projections >= o.max_consecutive_projections else
                               f"; more than the kinetic energy {kin1:.3g} J, so no "
                               "velocity projection can balance it")
                    res.stopped = (f"energy grows by {excess:.3g} J in one step at t = {t1:.6g} s "
                                   f"with dt = dt_min = {dt:.3g} s (tolerance {budget:.3g} J"
                                   + why
                                   + "): the integration is unreliable here (non-smooth "
                                   "contact?)")
                    raise DynamicsError(res.stopped, res)
                else:
                    dt = max(o.dt_min, dt * o.cut)
                    continue
        # accept
        if not projected:
            run_of_projections = 0
        dissipated += d_step
        work += w_step
        U_n = U_1
        u, v, a, lam, t = u1, v1, a1, lam1, t1
        # the damping stiffness of the next step: at the converged state, or where it was
        # evaluated without its tangent, at the last iterate with one (one small Newton
        # correction away: a frozen numerical damping, not a physical quantity)
        f_n, C_n, fe_n, dg_n = f1, _resolved(C1 if C1 is not None else tan[6]), fe1, dg1
        u_damping = u1 if C1 is not None else tan[0]
        damping_n = damp1
        step += 1
        if step % keep_every == 0 or t >= o.t_end - 1e-12:
            record(it, dissipated)
        dt_step = dt
        # an easy step: few Newton iterations, or with modified Newton (whose iterations
        # are cheap and contract linearly) one matrix and twice as many
        if it <= o.easy_iterations or (modified and tangents <= 1
                                       and it <= 2 * o.easy_iterations):
            dt = min(o.dt_max, dt * o.grow)
        if on_step is not None:
            info = {"step": step, "t": t, "dt": dt_step, "iterations": it, "lam": lam,
                    "u": u, "v": v, "kinetic": 0.5 * float(v @ (m * v)),
                    "restart": {"u": u, "v": v, "a": a, "lam": lam, "t": t, "dt": dt,
                                "step": step, "dissipated": dissipated, "work": work,
                                "scale": scale, "damping": damping_n,
                                "u_damping": u_damping,
                                "energy_removed": res.energy_removed,
                                "energy_projections": res.energy_projections,
                                **{k: getattr(res, k) for k in REJECTION_FIELDS}}}
            if on_step(info) is False:
                res.stopped = "stopped by callback"
                break
    res.elapsed_s = time.perf_counter() - t0
    return res
