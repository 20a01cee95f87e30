"""Sparse linear solves: SciPy SuperLU (required) with a symmetric ordering; CHOLMOD
(scikit-sparse) when importable and asked for.

The shell tangent is symmetric (dead loads) or nearly so (follower pressure on an open
surface), so SuperLU runs with ``permc_spec='MMD_AT_PLUS_A'`` and ``SymmetricMode``, which
keeps the fill of a symmetric factorisation; diagonal pivots are taken (threshold 0),
with full threshold pivoting if the factorisation fails or a solve's residual is poor.
"""

from __future__ import annotations

import contextlib

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


class SingularMatrixError(ValueError):
    """The tangent matrix is singular (a mechanism: add supports, or a bifurcation)."""


@contextlib.contextmanager
def single_threaded_blas():
    """Limit BLAS to one thread around repeated solves (threadpoolctl if installed).

    On a shared machine many BLAS threads fight over few cores; SuperLU gains little
    from them.  Without threadpoolctl this does nothing.
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        yield
        return
    with threadpool_limits(limits=1, user_api="blas"):
        yield


def factorize(K, backend: str = "superlu", rtol: float | None = None):
    """Factorise a square sparse matrix; returns ``solve(rhs) -> x``.

    Args:
        K: (n, n) sparse matrix.
        backend: ``"superlu"`` (SciPy, always available) or ``"cholmod"`` (symmetric
            positive definite only; needs scikit-sparse) or ``"auto"`` (CHOLMOD if
            importable, else SuperLU).
        rtol: SuperLU only: the relative residual above which a solve with diagonal
            pivots counts as inaccurate and the matrix is factorised again with
            threshold pivoting (default :attr:`_CheckedLU.RTOL`).  A caller whose
            matrices are ill-conditioned enough to give larger residuals with any
            pivoting, and who only needs Newton corrections, passes a looser one.
    """
    K = sp.csc_matrix(K)
    if K.shape[0] != K.shape[1]:
        raise ValueError(f"matrix must be square, got shape {K.shape}")
    if backend in ("cholmod", "auto"):
        try:
            from sksparse.cholmod import cholesky
        except ImportError:
            if backend == "cholmod":
                raise ValueError(
                    "backend 'cholmod' needs scikit-sparse (pip install scikit-sparse)"
                ) from None
        else:
            try:
                f = cholesky(K)
                return f
            except Exception:  # not positive definite: fall back to LU
                if backend == "cholmod":
                    raise
    elif backend != "superlu":
        raise ValueError(f"backend must be 'superlu', 'cholmod' or 'auto', got {backend!r}")
    # diagonal pivots first: with a threshold of 0.01 the fill grew 8x and the time 30x
    # on a 4k-DOF dome tangent (the edge-angle rows scale differently from the
    # displacement rows).  Diagonal pivoting can be silently inaccurate on an indefinite
    # matrix (a small diagonal taken as pivot), so every solve checks its residual and a
    # poor one switches this factorisation to full threshold pivoting.
    return _CheckedLU(K, rtol)


def _splu(K, thresh):
    return spla.splu(K, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=thresh,
                     options={"SymmetricMode": True})


class _CheckedLU:
    """``solve(rhs)`` by SuperLU with diagonal pivots, re-factorised with threshold
    pivoting (threshold 1) once a solve's relative residual exceeds ``rtol`` (default
    :attr:`RTOL`)."""

    RTOL = 1e-8

    def __init__(self, K, rtol: float | None = None):
        self.K = K
        self.rtol = self.RTOL if rtol is None else float(rtol)
        self.pivoting = False
        try:
            self.lu = _splu(K, 0.0)
        except RuntimeError:
            self._pivot()

    def _pivot(self):
        try:
            self.lu = _splu(self.K, 1.0)
        except RuntimeError as exc:
            raise SingularMatrixError(f"sparse LU failed: {exc}") from None
        self.pivoting = True

    def __call__(self, rhs):
        rhs = np.asarray(rhs, float)
        x = self.lu.solve(rhs)
        if self.pivoting:
            return x
        res = self.K @ x - rhs
        scale = np.linalg.norm(rhs) + 1e-300
        if not (np.all(np.isfinite(x)) and np.linalg.norm(res) <= self.rtol * scale):
            self._pivot()
            x = self.lu.solve(rhs)
        return x

    solve = __call__  # the SuperLU object's name for it


def trusted_solve(factor, n: int):
    """The solve of a :func:`factorize` result for many repeated right-hand sides: a
    SuperLU factorisation is checked once (a solve of a fixed pseudo-random vector, which
    switches it to threshold pivoting if its diagonal pivots are inaccurate) and then
    used without the per-solve residual check, which costs a matrix-vector product per
    solve.  For callers that check their own results (the eigen-solver checks every
    returned pair's residual)."""
    if not isinstance(factor, _CheckedLU):
        return factor
    factor(np.random.default_rng(0).standard_normal(n))
    return factor.lu.solve


def solve(K, r, backend: str = "superlu") -> np.ndarray:
    """Solve K x = r (r may be (n,) or (n, k))."""
    x = factorize(K, backend)(np.asarray(r, float))
    if not np.all(np.isfinite(x)):
        raise SingularMatrixError("sparse solve returned non-finite values: singular matrix")
    return x
