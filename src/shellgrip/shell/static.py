"""Static solutions of a :class:`~shellgrip.shell.model.ShellModel`."""

from __future__ import annotations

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
                     log=None):
    """Geometrically nonlinear equilibrium under proportional dead loads, load control.

    Solves grad E(d) = lam f_ref for each ``lam`` in ``factors`` (ascending) by full
    Newton steps (:func:`shellgrip.solvers.newton.newton` with its residual line search
    off: the first step of an increment raises the residual norm as a rule -- membrane
    forces appear -- and the quadratic convergence follows), each step started from the
    previous solution; a step that fails is cut in half (up to 5 times).  Converged when
    ||r|| <= rtol ||lam f|| or the step is below 1e-10 of the model size.

    Returns a list of (lam, d (ndof,), NewtonResult).  Raises ValueError naming the load
    factor and the residual history when a step cannot be converged.
    """
    from shellgrip.solvers.linear import single_threaded_blas
    from shellgrip.solvers.linear import solve as sparse_solve
    from shellgrip.solvers.newton import NewtonOptions, newton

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

        def residual(x, lam=lam):
            return model.gradient(model.expand(x))[free] - lam * f[free]

        def tangent(x):
            return model.hessian(model.expand(x))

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
