"""Static solutions of a :class:`~shellgrip.shell.model.ShellModel`: linear, load control
(:func:`solve_load_steps`; a uniform dead or follower pressure by
:func:`solve_pressure_steps`) and arc-length continuation through limit points
(:func:`solve_arc_length`, Crisfield's method in :func:`arc_length_crisfield`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shellgrip.solvers.linear import solve


def solve_linear(model, f) -> np.ndarray:
    """Small-displacement solution K0 d = f about the reference state.

    Args:
        model: the shell model (supports eliminated).
        f: (ndof,) load vector (N).

    Returns the full (ndof,) DOF vector (m, rad).
    """
    K = model.hessian(np.zeros(model.ndof))
    return model.expand(solve(K, np.asarray(f, float)[model.free]))


def solve_load_steps(model, f_ref, factors, d0=None, rtol: float = 1e-7, max_iter: int = 30,
                     log=None, load=None, load_stiffness=None):
    """Geometrically nonlinear equilibrium under proportional loads, load control.

    Solves grad E(d) = lam f_ref for each ``lam`` in ``factors`` (ascending) by full
    Newton steps (:func:`shellgrip.solvers.newton.newton` with its residual line search
    off: the first step of an increment raises the residual norm as a rule -- membrane
    forces appear -- and the quadratic convergence follows), each step started from the
    previous solution; a step that fails is cut in half (up to 5 times).  Converged when
    ||r|| <= rtol ||lam f|| or the step is below 1e-10 of the model size.

    A load that depends on the state (a follower pressure): ``load(d) -> (ndof,)`` the
    reference load at the DOF vector d (``f_ref`` then only sets the convergence scale:
    pass ``load(d0)``) and ``load_stiffness(d)`` its stiffness -d load / d d on the free
    DOFs (sparse; not symmetric for a follower pressure on an open surface); the Newton
    matrix is then the whole tangent K(d) + lam load_stiffness(d), solved as it is.

    Returns a list of (lam, d (ndof,), NewtonResult).  Raises ValueError naming the load
    factor and the residual history when a step cannot be converged.
    """
    from shellgrip.solvers.linear import single_threaded_blas
    from shellgrip.solvers.linear import solve as sparse_solve
    from shellgrip.solvers.newton import NewtonOptions, newton

    if (load is None) != (load_stiffness is None):
        raise ValueError("a state-dependent load needs both load and load_stiffness")
    free = model.free
    f = np.asarray(f_ref, float)
    d = np.zeros(model.ndof) if d0 is None else np.asarray(d0, float).copy()
    scale = max(np.linalg.norm(f[free]), 1e-300)
    size = float(np.ptp(model.mesh.points, axis=0).max())
    out = []
    lam_done = 0.0
    pending = list(factors)
    cuts = 0
    while pending:
        lam = pending[0]

        if load is None:
            def residual(x, lam=lam):
                return model.gradient(model.expand(x))[free] - lam * f[free]

            def tangent(x):
                return model.hessian(model.expand(x))
        else:
            def residual(x, lam=lam):
                dx = model.expand(x)
                return model.gradient(dx)[free] - lam * np.asarray(load(dx), float)[free]

            def tangent(x, lam=lam):
                dx = model.expand(x)
                return model.hessian(dx) + lam * load_stiffness(dx)

        with single_threaded_blas():
            res = newton(residual, tangent, d[free], solve=sparse_solve,
                         options=NewtonOptions(rtol=0.0, atol=rtol * scale * lam,
                                               step_tol=1e-10 * size, max_iter=max_iter,
                                               line_search=False))
        if not res.converged:
            if cuts >= 5:
                raise ValueError(
                    f"load step to factor {lam:.4g} did not converge ({res.message}); "
                    f"residual history {[f'{r:.2e}' for r in res.residual_norms]}; "
                    "use smaller load steps")
            pending.insert(0, 0.5 * (lam_done + lam))
            cuts += 1
            continue
        d = model.expand(res.x)
        lam_done = lam
        pending.pop(0)
        cuts = 0
        out.append((lam, d, res))
        if log is not None:
            log(f"load factor {lam:.4g}: {res.iterations} Newton iterations, "
                f"|r| = {res.residual_norms[-1]:.2e}")
    return out


def solve_pressure_steps(model, pressures, load: str = "follower", triangles=None, d0=None,
                         rtol: float = 1e-7, max_iter: int = 30, log=None):
    """Geometrically nonlinear equilibrium under a uniform pressure, load control.

    Args:
        model: the shell model.
        pressures: ascending pressures (Pa; positive pushes against the surface normal,
            the external pressure of a closed surface with outward normals).
        load: ``"follower"`` (on the deformed surface, with its exact load stiffness,
            non-symmetric on an open surface: :func:`~shellgrip.shell.loads.
            follower_pressure_stiffness`) or ``"dead"`` (reference normals and areas).
        triangles: the loaded triangles (default all).
        d0, rtol, max_iter, log: as :func:`solve_load_steps`.

    Returns :func:`solve_load_steps`'s list of (p, d, NewtonResult).
    """
    ps = np.asarray(pressures, float)
    if ps.ndim != 1 or len(ps) == 0 or not np.all(np.isfinite(ps)) or np.any(np.diff(ps) <= 0):
        raise ValueError(f"pressures must be a non-empty ascending sequence of finite "
                         f"numbers (Pa), got {pressures!r}")
    f, state_load, stiffness = _pressure_load(model, load, triangles)
    if f is None:  # follower: its value at d0 sets the convergence scale
        f = state_load(np.zeros(model.ndof) if d0 is None else np.asarray(d0, float))
    return solve_load_steps(model, f, list(ps), d0, rtol, max_iter, log, load=state_load,
                            load_stiffness=stiffness)


def _pressure_load(model, load: str, triangles):
    """(dead load vector or None, state-dependent load or None, its stiffness or None) of
    a unit uniform pressure, for the load-control and arc-length solvers."""
    from shellgrip.shell.loads import (
        dead_pressure_load,
        follower_pressure_load,
        follower_pressure_stiffness,
    )

    if load == "dead":
        return dead_pressure_load(model, 1.0, triangles), None, None
    if load != "follower":
        raise ValueError(f"load must be 'follower' or 'dead', got {load!r}")
    return (None, lambda d: follower_pressure_load(model, d, 1.0, triangles),
            lambda d: follower_pressure_stiffness(model, d, 1.0, triangles))


# --------------------------------------------------------------------------- arc length
@dataclass(frozen=True)
class ArcLengthOptions:
    """Options of :func:`arc_length_crisfield` and :func:`solve_arc_length`.

    Attributes:
        dlam0: load-factor increment of the first step (sets the first arc length).
        ds_max: largest arc length, as a multiple of the first one.
        ds_min: smallest arc length (cut-back limit), as a fraction of the first one.
        max_steps: continuation steps at most.
        rtol: equilibrium tolerance ||r|| <= rtol ||f|| max(|lam|, 0.01 |lam_end|).
        xtol: also converged when the weighted corrector step ||dx||_W <= xtol ds (the
            residual has reached its round-off floor: on stiff membranes E h x strain
            round-off can exceed rtol at small loads).
        max_iter: corrector iterations per step before a cut-back.
        target_iter: desired corrector iterations; the next arc length is scaled by
            sqrt(target_iter / iterations), clipped to [0.5, 2] (Crisfield's rule).
        psi: weight of the load term in the arc length (0: the cylindrical arc length,
            the robust choice for snap-through; 1: the spherical one).
        dlam_max: largest load-factor change per step (None: no limit): the next arc
            length is shrunk in proportion when a step exceeds it, so that a path which
            stiffens (small displacement per load) is still resolved in load.
    """

    dlam0: float = 0.05
    ds_max: float = 8.0
    ds_min: float = 1e-4
    max_steps: int = 400
    rtol: float = 1e-7
    xtol: float = 1e-10
    max_iter: int = 15
    target_iter: int = 5
    psi: float = 0.0
    dlam_max: float | None = None


@dataclass(frozen=True)
class ArcLengthPath:
    """Equilibrium path traced by arc-length continuation.

    Attributes:
        lams: (m,) load factors of the converged points (the start point included).
        states: (m, n) the unknown vector at each point (for a shell: full (ndof,) DOF
            vectors in m and rad).
        ds: (m,) arc length of the step that reached each point (0 for the start).
        iterations: (m,) corrector iterations of each step.
        residuals: m tuples, the residual norms of each step's corrector iterations.
        cutbacks: total number of step halvings.
        limit_points: load factors at the local maxima of lam along the path (limit
            points, where load control would snap), from a parabola in the path's arc
            length through the three points around each maximum.
        completed: whether lam_end was reached (the last point is then exactly on it).
        message: why the run stopped.
    """

    lams: np.ndarray
    states: np.ndarray
    ds: np.ndarray
    iterations: np.ndarray
    residuals: tuple
    cutbacks: int
    limit_points: tuple
    completed: bool
    message: str


def _limit_points(lams, ds=None) -> tuple:
    """Local maxima of the load factor along a path: the vertex of the parabola through
    the three points around each, in the path's arc length (``ds``: the arc length of the
    step that reached each point; equal steps if None), so that steps of unequal length
    near the maximum do not bias it."""
    lams = np.asarray(lams, float)
    s = np.arange(len(lams), dtype=float) if ds is None else np.cumsum(ds)
    out = []
    for i in range(1, len(lams) - 1):
        a, b, c = lams[i - 1], lams[i], lams[i + 1]
        if b > a and b >= c:
            h0, h1 = s[i] - s[i - 1], s[i + 1] - s[i]
            # lam(t) = b + g t + k t^2 / 2 through t = -h0, 0, h1
            g = ((c - b) * h0 / h1 + (b - a) * h1 / h0) / (h0 + h1)
            k = 2.0 * ((c - b) / h1 - (b - a) / h0) / (h0 + h1)
            out.append(float(b - g * g / (2.0 * k)) if k < 0 else float(b))
    return tuple(out)


def arc_length_crisfield(residual, factor, f, x0, lam_end: float, *, lam0: float = 0.0,
                         weights=None, options: ArcLengthOptions | None = None,
                         log=None, callback=None, store=None, load=None) -> ArcLengthPath:
    """Trace residual(x) = lam f through limit points by Crisfield's arc-length method.

    Equations: R(x, lam) = residual(x) - lam f = 0 plus the arc-length constraint of each
    step, ||x - x_n||_W^2 + psi^2 (lam - lam_n)^2 ||f||^2 = ds^2 (W = diag(weights)).
    Each corrector iteration factorises the tangent once and solves for two right-hand
    sides (block elimination, Crisfield 1981): dx = dx_r + dlam dx_f with K dx_r = -R,
    K dx_f = f, dlam the root of the quadratic constraint that keeps the increment
    closest in direction to the previous one.  The predictor follows the tangent, with
    the sign of the previous increment (so the path is followed through a limit point,
    where det K changes sign).  A step that does not converge in ``max_iter``
    iterations, or whose quadratic has no real root, or that hits a non-finite residual
    is halved (cut-back); the next arc length grows or shrinks with the iteration count.

    Args:
        residual: x (n,) -> (n,) internal force minus fixed loads.
        factor: x (n,) -> solve, a function rhs (n,) -> K(x)^-1 rhs.
        f: (n,) reference load (the load is lam f).
        x0: (n,) converged state at ``lam0``.
        lam_end: stop at this load factor (the last point is put on it by a Newton
            solve at fixed lam from the point before: assumes no limit point between).
        weights: (n,) non-negative weights of x in the arc length (default 1).
        log: callable(str): one line per step (load, arc length, iterations, residual).
        callback: f(x, lam, step) at each converged point; return True to stop.
        store: g(x) -> array kept per point instead of the whole x (default: x).
        load: x -> f(x) (n,), a reference load that depends on the state (a follower
            pressure): the load is then lam f(x), ``f`` only its value at x0 (may be
            None), and ``factor`` is called as factor(x, lam) and must solve with the
            whole tangent dR/dx = K(x) - lam df/dx (the load stiffness included).

    Returns an :class:`ArcLengthPath`; it does not raise on a stall but stops with
    ``completed=False`` and a message naming the load factor, the residual history of
    the last attempt and the option to change, keeping every point computed.
    """
    opt = options or ArcLengthOptions()
    x = np.array(x0, float)
    if load is None:
        f_const = np.asarray(f, float)

        def F(xx):
            return f_const

        def fac(xx, lm):
            return factor(xx)
    else:
        def F(xx):
            return np.asarray(load(xx), float)

        def fac(xx, lm):
            return factor(xx, lm)
    f = F(x)
    n = x.size
    w = np.ones(n) if weights is None else np.asarray(weights, float)
    lam = float(lam0)
    fnorm = max(float(np.linalg.norm(f)), 1e-300)
    psi2F2 = opt.psi**2 * fnorm**2
    keep = store or (lambda v: np.array(v, copy=True))
    sgn_end = 1.0 if lam_end >= lam0 else -1.0

    def wdot(a, b):
        return float(np.dot(w * a, b))

    def tol(lm):
        return opt.rtol * fnorm * max(abs(lm), 0.01 * abs(lam_end))

    solve0 = fac(x, lam0)
    dxf = solve0(f)
    ds0 = abs(opt.dlam0) * np.sqrt(wdot(dxf, dxf) + psi2F2)
    if not np.isfinite(ds0) or ds0 <= 0:
        raise ValueError("arc_length_crisfield: the reference load produces no weighted "
                         "displacement (check f and weights)")
    ds = ds0
    lams, states, dss, its, hists = [lam], [keep(x)], [0.0], [0], [()]
    prev_dx, prev_dl = None, None
    cutbacks = 0
    message = f"max_steps = {opt.max_steps} reached at lam = {lam:.6g}"
    completed = False
    last_hist: list = []
    for step in range(1, opt.max_steps + 1):
        accepted = False
        while ds >= opt.ds_min * ds0:
            # predictor along the tangent K^-1 f at the current point
            a0 = np.sqrt(wdot(dxf, dxf) + psi2F2)
            dl = ds / a0
            if prev_dx is None:
                dl *= sgn_end
            elif wdot(prev_dx, dxf) + psi2F2 * prev_dl < 0:
                dl = -dl
            Dx, Dl = dl * dxf, dl
            ref_dx = Dx.copy()
            hist = []
            last_duf = None
            ok = False
            for it in range(opt.max_iter + 1):
                try:
                    f_it = F(x + Dx)
                    r = np.asarray(residual(x + Dx), float) - (lam + Dl) * f_it
                except (FloatingPointError, ValueError):
                    break
                rn = float(np.linalg.norm(r))
                hist.append(rn)
                if not np.isfinite(rn):
                    break
                if rn <= tol(lam + Dl):
                    ok = True
                    break
                if it == opt.max_iter:
                    break
                try:
                    sol = fac(x + Dx, lam + Dl)
                    du_r = -sol(r)
                    du_f = sol(f_it)
                except (ValueError, RuntimeError, np.linalg.LinAlgError):
                    break
                if not (np.all(np.isfinite(du_r)) and np.all(np.isfinite(du_f))):
                    break
                last_duf = du_f
                y = Dx + du_r
                qa = wdot(du_f, du_f) + psi2F2
                qb = 2.0 * (wdot(y, du_f) + psi2F2 * Dl)
                qc = wdot(y, y) + psi2F2 * Dl**2 - ds**2
                disc = qb * qb - 4.0 * qa * qc
                if disc < 0:
                    break
                roots = ((-qb + np.sqrt(disc)) / (2 * qa), (-qb - np.sqrt(disc)) / (2 * qa))
                # the root whose increment stays closest to the previous one (no reversal)
                cand = [(wdot(y + rt * du_f, ref_dx) + psi2F2 * (Dl + rt) * Dl, rt)
                        for rt in roots]
                dlam = max(cand)[1]
                corr = du_r + dlam * du_f
                Dx = Dx + corr
                Dl = Dl + dlam
                ref_dx = Dx
                if np.sqrt(wdot(corr, corr)) <= opt.xtol * ds:
                    r = np.asarray(residual(x + Dx), float) - (lam + Dl) * F(x + Dx)
                    hist.append(float(np.linalg.norm(r)))
                    ok = bool(np.isfinite(hist[-1]))
                    break
            last_hist = hist
            if ok:
                accepted = True
                break
            ds *= 0.5
            cutbacks += 1
            if log is not None:
                log(f"arc-length step {step}: no convergence from lam = {lam:.6g} "
                    f"(residuals {[f'{v:.2e}' for v in hist]}), halving ds to {ds:.3g}")
        if not accepted:
            message = (f"arc length fell below ds_min = {opt.ds_min:g} x the first step at "
                       f"lam = {lam:.6g}; last residual history "
                       f"{[f'{v:.2e}' for v in last_hist]}; try a smaller dlam0, a larger "
                       "max_iter or a smaller ds_min")
            break
        x_old, lam_old = x, lam
        x, lam = x + Dx, lam + Dl
        prev_dx, prev_dl = Dx, Dl
        iters = len(hist) - 1
        if log is not None:
            log(f"arc-length step {step}: lam = {lam:.6g}, ds = {ds:.3g}, {iters} "
                f"iterations, |r| = {hist[-1]:.2e}")
        if sgn_end * (lam - lam_end) >= 0:
            # put the last point on lam_end: Newton at fixed load from the interpolant
            s = (lam_end - lam_old) / (lam - lam_old)
            xe = x_old + s * (x - x_old)
            eh = []
            done = False
            for _ in range(opt.max_iter):
                r = np.asarray(residual(xe), float) - lam_end * F(xe)
                eh.append(float(np.linalg.norm(r)))
                if done or eh[-1] <= tol(lam_end):
                    done = bool(np.isfinite(eh[-1]))
                    break
                corr = fac(xe, lam_end)(r)
                xe = xe - corr
                done = np.sqrt(wdot(corr, corr)) <= opt.xtol * ds
            if done:
                x, lam, hist = xe, float(lam_end), eh
                completed = True
                message = "reached lam_end"
            else:
                message = (f"passed lam_end but the fixed-load correction onto it did not "
                           f"converge (residuals {[f'{v:.2e}' for v in eh]})")
        lams.append(lam)
        states.append(keep(x))
        dss.append(ds)
        its.append(iters)
        hists.append(tuple(hist))
        if completed or (callback is not None and callback(x, lam, step)):
            if not completed:
                message = "stopped by callback"
            break
        # the next predictor: the tangent of the last corrector iteration (one
        # factorisation saved per step), or a fresh one after an exact predictor
        dxf = last_duf if (last_duf is not None and not completed) else fac(x, lam)(F(x))
        ds = min(opt.ds_max * ds0,
                 ds * float(np.clip(np.sqrt(opt.target_iter / max(iters, 1)), 0.5, 2.0)))
        if opt.dlam_max is not None and abs(Dl) > opt.dlam_max:
            ds *= opt.dlam_max / abs(Dl)
    lam_arr = np.array(lams)
    return ArcLengthPath(lam_arr, np.array(states), np.array(dss), np.array(its),
                         tuple(hists), cutbacks, _limit_points(lam_arr, np.array(dss)), completed,
                         message)


def solve_arc_length(model, f_ref, lam_end: float = 1.0, d0=None,
                     options: ArcLengthOptions | None = None, log=None,
                     callback=None, load=None, load_stiffness=None) -> ArcLengthPath:
    """Geometrically nonlinear equilibrium path of a shell under a proportional load
    lam f_ref, traced through limit points (snap-through, snap-back) by
    :func:`arc_length_crisfield` from d0 (default: the reference state, lam = 0).

    The arc length measures vertex displacements only (m); the edge-angle DOFs (rad) get
    weight 0, so the two units are not mixed.  Each corrector iteration assembles the
    tangent once and factorises it with SuperLU (diagonal pivots; threshold pivoting when
    the solve is not accurate (backward error > 1e-8,
    :func:`shellgrip.solvers.linear.factorize`), as can happen on the unstable branch past
    a limit point).

    Args:
        model: the :class:`~shellgrip.shell.model.ShellModel`.
        f_ref: (ndof,) reference load (N); None with ``load``.
        lam_end: final load factor.
        d0: (ndof,) starting DOF vector, in equilibrium at lam = 0 (default zeros).
        log: callable(str) for one progress line per step.
        load, load_stiffness: a state-dependent load, as in :func:`solve_load_steps`
            (``load(d)`` (ndof,) per unit factor, ``load_stiffness(d)`` its -d load / d d on
            the free DOFs); every corrector then solves with K(d) + lam load_stiffness(d).

    Returns an :class:`ArcLengthPath` whose ``states`` are full (ndof,) DOF vectors.
    """
    from shellgrip.solvers.linear import factorize, single_threaded_blas

    if (load is None) != (load_stiffness is None):
        raise ValueError("a state-dependent load needs both load and load_stiffness")
    opt = options or ArcLengthOptions()
    free = model.free
    x0 = np.zeros(len(free)) if d0 is None else np.asarray(d0, float)[free]
    w = np.zeros(model.ndof)
    w[: 3 * model.n_points] = 1.0
    w = w[free]

    def residual(x):
        return model.gradient(model.expand(x))[free]

    if load is None:
        f, state_load = np.asarray(f_ref, float)[free], None

        def factor(x):
            return factorize(model.hessian(model.expand(x)))
    else:
        f = None

        def state_load(x):
            return np.asarray(load(model.expand(x)), float)[free]

        def factor(x, lam):
            d = model.expand(x)
            return factorize(model.hessian(d) + lam * load_stiffness(d))

    with single_threaded_blas():
        return arc_length_crisfield(residual, factor, f, x0, lam_end, weights=w,
                                    options=opt, log=log, store=model.expand, load=state_load,
                                    callback=(None if callback is None else
                                              (lambda x, lm, s: callback(model.expand(x),
                                                                         lm, s))))


def solve_pressure_arc_length(model, p_end: float, load: str = "follower", triangles=None,
                              d0=None, options: ArcLengthOptions | None = None, log=None,
                              callback=None) -> ArcLengthPath:
    """Equilibrium path of a shell under a uniform pressure p (Pa, against the surface
    normal), traced through limit points by :func:`arc_length_crisfield` from d0 (default
    the reference state, p = 0) to ``p_end``; the load factor of the path is p in Pa.

    ``load="follower"``: the pressure acts on the deformed surface and every corrector
    solves with the whole tangent K(d) + p (-df/dd), its load stiffness not symmetrised
    (:func:`~shellgrip.shell.loads.follower_pressure_stiffness`; on an open surface its
    skew part sits on the free-edge rows).  ``"dead"``: reference normals and areas,
    :func:`solve_arc_length`.  The arc length weighs the vertex displacements only, as in
    :func:`solve_arc_length`.
    """
    if not (math.isfinite(p_end) and p_end != 0.0):
        raise ValueError(f"p_end must be a finite, non-zero pressure (Pa), got {p_end!r}")
    f, state_load, stiffness = _pressure_load(model, load, triangles)
    return solve_arc_length(model, f, p_end, d0, options, log, callback, load=state_load,
                            load_stiffness=stiffness)
