"""Linear buckling eigenproblem: (K0 + lambda K_delta) phi = 0.

K0 is the tangent at the pre-buckling reference, K_delta the derivative of the tangent
along the load pattern (initial stress, plus the load stiffness of a follower load, which
makes it non-symmetric on an open surface).  The lowest positive lambda come from ARPACK
on the shift-inverted operator

    T = -(K0 + sigma K_delta)^-1 K_delta,   T phi = mu phi,   mu = 1 / (lambda - sigma),

taking the eigenvalues of largest real part (lambda just above sigma; sigma = 0 by
default, so one sparse LU of K0 serves every iteration).  Each pair is checked by its
relative residual ||(K0 + lambda K_delta) phi|| / ||K0 phi||.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse.linalg as spla

from shellgrip.solvers.linear import factorize, single_threaded_blas, trusted_solve


class EigenError(RuntimeError):
    """The buckling eigenproblem did not converge or its residuals are too large."""


@dataclass(frozen=True)
class EigenPairs:
    """Buckling load factors (ascending, > sigma) with their modes and residuals.

    Attributes:
        values: (k,) load factors lambda.
        vectors: (n, k) modes (unit 2-norm columns, real).
        residuals: (k,) relative residuals ||(K0 + lambda Kd) phi|| / ||K0 phi|| of the
            pairs as computed (complex lambda and phi when K_delta is non-symmetric).
        imag: (k,) imaginary parts of lambda (0 for a symmetric problem; small for the
            split sin/cos pairs of a non-symmetric one).
    """

    values: np.ndarray
    vectors: np.ndarray
    residuals: np.ndarray
    imag: np.ndarray | None = None


def buckling_eigenpairs(K0, Kd, k: int = 6, sigma: float = 0.0, tol: float = 1e-10,
                        max_residual: float = 1e-6, backend: str = "superlu",
                        factor=None) -> EigenPairs:
    """Lowest ``k`` load factors above ``sigma`` of (K0 + lambda Kd) phi = 0.

    Args:
        K0, Kd: (n, n) sparse matrices (Kd may be non-symmetric).
        k: number of eigenpairs wanted.
        sigma: shift (load factor units); pairs with lambda > sigma are returned.
        tol: ARPACK tolerance.
        max_residual: raise :class:`EigenError` if any returned pair's relative residual
            exceeds it.
        factor: a factorisation of K0 + sigma Kd already made (a
            :func:`~shellgrip.solvers.linear.factorize` result, e.g. the LU of K0 that
            gave the pre-buckling state), used instead of factorising again.
    """
    n = K0.shape[0]
    if not (1 <= k < n - 1):
        raise ValueError(f"k must lie in [1, {n - 2}] for a {n}-DOF problem, got {k}")
    if factor is None:
        A = (K0 + sigma * Kd).tocsc() if sigma else K0.tocsc()
        factor = factorize(A, backend)
    solve = trusted_solve(factor, n)
    op = spla.LinearOperator((n, n), matvec=lambda x: -solve(Kd @ x), dtype=float)
    ncv = min(n - 1, max(2 * k + 1, 24))
    try:
        with single_threaded_blas():  # many repeated LU solves: no BLAS thread fights
            mu, vec = spla.eigs(op, k=k, which="LR", tol=tol, ncv=ncv, maxiter=20 * n)
    except spla.ArpackNoConvergence as exc:
        raise EigenError(
            f"ARPACK did not converge for k = {k} (got {len(exc.eigenvalues)}): ask for "
            "fewer modes or refine the shift sigma"
        ) from None
    keep = mu.real > 0
    mu, vec = mu[keep], vec[:, keep]
    lam_c = sigma + 1.0 / mu
    order = np.argsort(lam_c.real)
    lam_c, vec = lam_c[order], vec[:, order]
    # residuals of the pairs as ARPACK returns them (complex when a non-symmetric K_delta
    # splits a degenerate sin/cos pair into lambda +- i eps)
    res = np.array([
        np.linalg.norm(K0 @ v + l * (Kd @ v)) / max(np.linalg.norm(K0 @ v), 1e-300)
        for l, v in zip(lam_c, vec.T, strict=True)
    ])
    lam = lam_c.real
    # real modes: the larger of the real and imaginary parts of each vector
    vr = np.where(np.linalg.norm(vec.real, axis=0) >= np.linalg.norm(vec.imag, axis=0),
                  vec.real, vec.imag)
    vr = vr / np.linalg.norm(vr, axis=0)
    if np.any(res > max_residual):
        raise EigenError(
            f"buckling eigenpairs have relative residuals up to {res.max():.2e} "
            f"(> {max_residual:.0e}); tighten tol or check the matrices"
        )
    return EigenPairs(lam, vr, res, lam_c.imag.copy())
