"""Bordered systems and pseudo-arc-length continuation (dense or sparse).

API (stable; the 3D shell solver uses it too):

* :func:`bordered_matrix` builds [[K, c], [b^T, d]] for one scalar constraint (dense
  numpy or scipy.sparse, following K); :func:`bordered_solve` solves it.  This is the
  tangent of a problem with a Lagrange multiplier (e.g. the cavity pressure under volume
  control: unknowns (u, P), equations grad U + P grad V = 0, V(u) = V_target).
* :func:`arc_length` traces F(x, lam) = 0 through limit points in lam (snap-through and
  snap-back) by pseudo-arc-length continuation: predictor along the path tangent, Newton
  corrector on [F; t . W (y - y_pred)] = 0 (a bordered system), adaptive step with
  cut-back.  A ``callback`` sees every converged point and may stop the run.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from shellgrip.solvers.newton import default_solve


def bordered_matrix(K, c, b, d: float = 0.0):
    """[[K, c], [b^T, d]] with c, b (n,) vectors; sparse if K is sparse."""
    import scipy.sparse as sp

    c = np.asarray(c, dtype=float).reshape(-1, 1)
    b = np.asarray(b, dtype=float).reshape(1, -1)
    if sp.issparse(K):
        return sp.bmat([[K, sp.csr_matrix(c)], [sp.csr_matrix(b), sp.csr_matrix([[d]])]],
                       format="csr")
    return np.block([[np.asarray(K), c], [b, np.array([[d]])]])


def bordered_solve(K, c, b, d, r, g, solve: Callable | None = None):
    """Solve [[K, c], [b^T, d]] [x; y] = [r; g]: returns (x (n,), y float).

    The whole bordered matrix is factorised (not block elimination), so K itself may be
    singular, as it is at a limit point of the unconstrained problem.
    """
    solve = solve or default_solve
    A = bordered_matrix(K, c, b, d)
    z = np.asarray(solve(A, np.append(np.asarray(r, dtype=float), g)), dtype=float)
    return z[:-1], float(z[-1])


@dataclass(frozen=True)
class ArcLengthOptions:
    """Options of :func:`arc_length`.

    Attributes:
        ds: first arc-length step (in the scaled variables).
        ds_min, ds_max: step bounds.
        max_steps: maximum continuation steps.
        tol: corrector tolerance on ||F|| relative to ``residual_scale``.
        residual_scale: typical size of F (its units), for the tolerance.
        max_iter: corrector iterations per step.
        target_iter: iterations at which the step is kept; fewer grow it, more shrink it.
        lam_weight: weight psi of the load parameter in the arc length
            ds^2 = |dx / x_scale|^2 + psi^2 (dlam / lam_scale)^2.
    """

    ds: float = 0.05
    ds_min: float = 1e-6
    ds_max: float = 0.5
    max_steps: int = 500
    tol: float = 1e-9
    residual_scale: float = 1.0
    max_iter: int = 12
    target_iter: int = 4
    lam_weight: float = 1.0


@dataclass(frozen=True)
class ArcLengthResult:
    """Converged path points: xs (m, n), lams (m,), plus why the run stopped."""

    xs: np.ndarray
    lams: np.ndarray
    message: str
    steps: int


def arc_length(F: Callable, F_x: Callable, F_lam: Callable, x0, lam0: float, *,
               lam_end: float, x_scale=1.0, lam_scale: float = 1.0,
               options: ArcLengthOptions | None = None, solve: Callable | None = None,
               callback: Callable | None = None, direction: float = 1.0) -> ArcLengthResult:
    """Trace F(x, lam) = 0 from a solution (x0, lam0) until lam passes ``lam_end``.

    Args:
        F: (x, lam) -> (n,) residual.  F_x: (x, lam) -> (n, n) Jacobian (dense or sparse).
        F_lam: (x, lam) -> (n,) derivative in lam.
        x0, lam0: a converged starting point.
        lam_end: stop once lam reaches it (the last point is corrected onto lam_end).
        x_scale: (n,) or scalar typical magnitudes of x, lam_scale of lam.
        direction: +1 or -1, the initial sense of lam.
        callback: f(x, lam, step) called at each converged point; return True to stop.
    """
    opt = options or ArcLengthOptions()
    solve = solve or default_solve
    xs_ = np.broadcast_to(np.asarray(x_scale, dtype=float), np.shape(x0)).copy()
    x = np.array(x0, dtype=float)
    lam = float(lam0)
    psi = opt.lam_weight
    n = x.size

    def tangent(x, lam, prev):
        Fx = F_x(x, lam)
        Fl = np.asarray(F_lam(x, lam), dtype=float)
        if prev is None:
            dx = -np.asarray(solve(Fx, Fl), dtype=float)
            t = np.append(dx, 1.0) * direction
        else:
            w = np.append(prev[:n] / xs_**2, psi**2 * prev[n] / lam_scale**2)
            dx, dl = bordered_solve(Fx, Fl, w[:n], w[n], np.zeros(n), 1.0, solve)
            t = np.append(dx, dl)
        nrm = np.sqrt(np.sum((t[:n] / xs_) ** 2) + (psi * t[n] / lam_scale) ** 2)
        return t / nrm

    path_x, path_l = [x.copy()], [lam]
    ds = opt.ds
    prev_t = None
    steps = 0
    sgn_end = np.sign(lam_end - lam0) or 1.0
    while steps < opt.max_steps:
        t = tangent(x, lam, prev_t)
        y0 = np.append(x, lam)
        accepted = False
        while ds >= opt.ds_min:
            yp = y0 + ds * t
            y = yp.copy()
            w = np.append(t[:n] / xs_**2, psi**2 * t[n] / lam_scale**2)
            ok = False
            iters = 0
            for _ in range(opt.max_iter):
                iters += 1
                try:
                    r = np.asarray(F(y[:n], y[n]), dtype=float)
                except (FloatingPointError, ValueError):
                    break
                if not np.all(np.isfinite(r)):
                    break
                g = float(np.dot(w, y - yp))
                if np.linalg.norm(r) <= opt.tol * opt.residual_scale and abs(g) <= 1e-12:
                    ok = True
                    break
                try:
                    dx, dl = bordered_solve(F_x(y[:n], y[n]), F_lam(y[:n], y[n]), w[:n], w[n],
                                            -r, -g, solve)
                except (np.linalg.LinAlgError, ValueError, RuntimeError):
                    break
                y = y + np.append(dx, dl)
            if ok:
                accepted = True
                break
            ds *= 0.5
        if not accepted:
            return ArcLengthResult(np.array(path_x), np.array(path_l),
                                   f"step below ds_min = {opt.ds_min} at lam = {lam:.6g}", steps)
        steps += 1
        x, lam = y[:n], float(y[n])
        prev_t = t
        path_x.append(x.copy())
        path_l.append(lam)
        if callback is not None and callback(x, lam, steps):
            return ArcLengthResult(np.array(path_x), np.array(path_l), "stopped by callback",
                                   steps)
        if sgn_end * (lam - lam_end) >= 0:
            return ArcLengthResult(np.array(path_x), np.array(path_l), "reached lam_end", steps)
        ds = min(opt.ds_max, ds * (1.5 if iters <= opt.target_iter - 1 else
                                   (0.7 if iters > opt.target_iter + 2 else 1.0)))
    return ArcLengthResult(np.array(path_x), np.array(path_l),
                           f"max_steps = {opt.max_steps} reached", steps)
