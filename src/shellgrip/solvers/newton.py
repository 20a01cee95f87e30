"""Newton's method with a backtracking line search, for dense or sparse systems.

API (stable; the 3D shell solver uses it too)::

    result = newton(residual, tangent, x0, solve=None, options=NewtonOptions())

* ``residual(x) -> r`` (n,) and ``tangent(x) -> K`` (n, n) (numpy array or scipy.sparse
  matrix), both callables of the current iterate;
* ``solve(K, r) -> dx`` solves K dx = r (default :func:`default_solve`: numpy for dense,
  ``scipy.sparse.linalg.spsolve`` for sparse);
* the step is dx = -solve(K, r); the line search halves it while the residual norm does not
  decrease enough (Armijo-like test on ||r||) or is not finite (e.g. a trial state outside
  a material's extension limit).

Convergence: ||r|| <= max(atol, rtol * ||r0||) or, with ``step_tol``, ||dx|| <= step_tol.
The result keeps the residual history so a failure can be reported with it (STYLE.md #13).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class NewtonOptions:
    """Options of :func:`newton`.

    Attributes:
        rtol: relative residual tolerance (w.r.t. the first residual).
        atol: absolute residual tolerance (units of the residual).
        step_tol: converged when ||dx|| <= step_tol (None: not used).
        max_iter: maximum Newton iterations.
        line_search: backtrack on the residual norm.
        max_backtracks: halvings per iteration.
        norm: vector norm (default Euclidean).
    """

    rtol: float = 1e-9
    atol: float = 0.0
    step_tol: float | None = None
    max_iter: int = 25
    line_search: bool = True
    max_backtracks: int = 8
    norm: Callable[[np.ndarray], float] | None = None


@dataclass(frozen=True)
class NewtonResult:
    """Outcome of :func:`newton`.

    Attributes:
        x: last iterate (the solution when converged), (n,).
        converged: whether the tolerance was met.
        iterations: Newton iterations done.
        residual_norms: ||r|| at every iterate, starting with x0.
        message: why it stopped.
    """

    x: np.ndarray
    converged: bool
    iterations: int
    residual_norms: tuple
    message: str


def default_solve(K, r):
    """Solve K x = r for a dense array or a scipy.sparse matrix."""
    import scipy.sparse as sp

    if sp.issparse(K):
        from scipy.sparse.linalg import spsolve

        return spsolve(K.tocsc(), r)
    return np.linalg.solve(K, r)


def newton(residual: Callable, tangent: Callable, x0, *, solve: Callable | None = None,
           options: NewtonOptions | None = None) -> NewtonResult:
    """Solve residual(x) = 0 by Newton's method with a backtracking line search."""
    opt = options or NewtonOptions()
    solve = solve or default_solve
    norm = opt.norm or (lambda v: float(np.linalg.norm(v)))
    x = np.array(x0, dtype=float, copy=True)
    r = np.asarray(residual(x), dtype=float)
    rn = norm(r)
    hist = [rn]
    if not np.isfinite(rn):
        return NewtonResult(x, False, 0, tuple(hist), "residual not finite at the start")
    target = max(opt.atol, opt.rtol * rn)
    if rn <= target and rn == 0.0:
        return NewtonResult(x, True, 0, tuple(hist), "zero residual")
    for it in range(1, opt.max_iter + 1):
        try:
            dx = -np.asarray(solve(tangent(x), r), dtype=float)
        except (np.linalg.LinAlgError, ValueError, RuntimeError) as exc:
            return NewtonResult(x, False, it - 1, tuple(hist), f"linear solve failed: {exc}")
        if not np.all(np.isfinite(dx)):
            return NewtonResult(x, False, it - 1, tuple(hist), "singular tangent (non-finite step)")
        alpha = 1.0
        for _ in range(opt.max_backtracks + 1):
            xt = x + alpha * dx
            try:
                rt = np.asarray(residual(xt), dtype=float)
                rtn = norm(rt)
            except (FloatingPointError, ValueError):
                rtn = np.inf
            if not opt.line_search:
                break
            if np.isfinite(rtn) and rtn <= (1.0 - 1e-4 * alpha) * rn:
                break
            alpha *= 0.5
        if not np.isfinite(rtn):
            return NewtonResult(x, False, it, tuple(hist), "residual not finite along the step")
        x, r, rn = xt, rt, rtn
        hist.append(rn)
        if rn <= target or (opt.step_tol is not None and alpha * norm(dx) <= opt.step_tol):
            return NewtonResult(x, True, it, tuple(hist), "converged")
        if opt.line_search and alpha < 2.0 ** (-opt.max_backtracks) * 1.5 and rn > hist[-2]:
            return NewtonResult(x, False, it, tuple(hist), "line search failed")
    return NewtonResult(x, False, opt.max_iter, tuple(hist),
                        f"no convergence in {opt.max_iter} iterations")


def residual_noise(residual: Callable, tangent: Callable, x, scale, *, samples: int = 4,
                   relative: float = 1e-12, seed: int = 0) -> float:
    """Round-off level of ``residual`` near x: the largest ||r(x + d) - r(x) - K d|| over
    a few random perturbations d of size ``relative * scale`` (per component).

    A Newton tolerance below this level cannot be met however good the step is: a
    residual built from positions X + u (rather than from the displacements u) carries an
    absolute error of about eps |X| times the stiffness, which grows with mesh refinement
    and with the ratio of membrane to bending stiffness.  The perturbation is large enough
    to change the floating-point state and small enough that the second-order Taylor
    remainder is far below the round-off; the linear part K d is subtracted.
    """
    x = np.asarray(x, dtype=float)
    scale = np.broadcast_to(np.asarray(scale, dtype=float), x.shape)
    r0 = np.asarray(residual(x), dtype=float)
    K = tangent(x)
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(samples):
        d = relative * scale * rng.standard_normal(x.shape)
        worst = max(worst, float(np.linalg.norm(np.asarray(residual(x + d)) - r0 - K @ d)))
    return worst
