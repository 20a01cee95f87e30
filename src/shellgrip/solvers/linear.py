"""Sparse linear solves: SciPy SuperLU (required) with a symmetric ordering; CHOLMOD
(scikit-sparse) when importable and asked for.

The shell tangent is symmetric (dead loads) or nearly so (follower pressure on an open
surface), so SuperLU runs with ``permc_spec='MMD_AT_PLUS_A'`` and ``SymmetricMode``, which
keeps the fill of a symmetric factorisation; diagonal pivots are taken (threshold 0),
with full threshold pivoting if the factorisation fails or a solve's backward error is
poor.
"""

from __future__ import annotations

import contextlib
import functools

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
    controller = _threadpool_controller()
    if controller is None:
        yield
        return
    with controller.limit(limits=1, user_api="blas"):
        yield


@functools.lru_cache(maxsize=1)
def _threadpool_controller():
    """threadpoolctl's view of the loaded BLAS libraries, made once per process (finding
    them costs milliseconds, more than a small buckling solve's LU); None without it."""
    try:
        from threadpoolctl import ThreadpoolController
    except ImportError:
        return None
    return ThreadpoolController()


def factorize(K, backend: str = "superlu", rtol: float | None = None):
    """Factorise a square sparse matrix; returns ``solve(rhs) -> x``.

    Args:
        K: (n, n) sparse matrix.
        backend: ``"superlu"`` (SciPy, always available) or ``"cholmod"`` (symmetric
            positive definite only; needs scikit-sparse) or ``"auto"`` (CHOLMOD if
            importable, else SuperLU).
        rtol: SuperLU only: the normwise backward error (:func:`backward_error`) above
            which a solve with diagonal pivots counts as inaccurate and the matrix is
            factorised again with threshold pivoting (default :attr:`_CheckedLU.RTOL`).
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
    # matrix (a small diagonal taken as pivot), so every solve checks its backward error
    # and a poor one switches this factorisation to full threshold pivoting.
    return _CheckedLU(K, rtol)


def backward_error(K, x, rhs, norm_K: float | None = None) -> float:
    """Normwise backward error of ``x`` as a solution of K x = rhs (Rigal & Gaches 1967;
    Higham, *Accuracy and Stability of Numerical Algorithms*, 2nd ed., thm. 7.1):
    ||K x - rhs|| / (||K|| ||x|| + ||rhs||) in the infinity norm, the largest over the
    columns of a 2D ``rhs``: the smallest relative change of K and rhs for which x is the
    exact solution.  Unlike the relative residual ||K x - rhs|| / ||rhs|| it does not grow
    with the matrix's condition number: a backward-stable solve of an ill-conditioned
    matrix has a backward error of a few units of rounding and a large relative residual
    (a free dome on 60k DOFs: 1.3e-8; a chain of springs over 14 decades: 0.35), a solve
    spoilt by a tiny pivot a large one (tests/solvers/test_linear.py)."""
    x, rhs = np.asarray(x, float), np.asarray(rhs, float)
    if norm_K is None:
        norm_K = float(abs(K).sum(axis=1).max())
    r = np.abs(K @ x - rhs).max(axis=0)
    den = norm_K * np.abs(x).max(axis=0) + np.abs(rhs).max(axis=0)
    # den = 0 only for x = rhs = 0, where r = 0 too: an exact solution
    return float(np.max(r / np.maximum(den, np.finfo(float).tiny)))


def _splu(K, thresh):
    return spla.splu(K, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=thresh,
                     options={"SymmetricMode": True})


class _CheckedLU:
    """``solve(rhs)`` by SuperLU with diagonal pivots, re-factorised with threshold
    pivoting (threshold 1) once a solve's backward error (:func:`backward_error`)
    exceeds ``rtol`` (default :attr:`RTOL`).

    Until session 23 the check was the relative residual: on large, ill-conditioned
    shell tangents it fails by conditioning alone (the free dome at 192 base nodes,
    60 656 DOFs: 1.3e-8 > 1e-8, with a backward error near rounding), and the threshold
    pivoting it then asked for filled the factors to more than 6 GB and ran for minutes
    instead of 3.5 s, without a smaller residual to show for it."""

    RTOL = 1e-8

    def __init__(self, K, rtol: float | None = None):
        self.K = K
        self.rtol = self.RTOL if rtol is None else float(rtol)
        self.norm_K = float(abs(K).sum(axis=1).max())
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
        if not (np.all(np.isfinite(x))
                and backward_error(self.K, x, rhs, self.norm_K) <= self.rtol):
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


def inertia(K) -> tuple[int, _CheckedLU]:
    """(number of negative eigenvalues of the symmetric sparse ``K``, its factorisation).

    Sylvester's law of inertia on the diagonal-pivot LU of :func:`factorize`: with the
    symmetric ordering and no pivoting off the diagonal, P K P^T = L D L^T with D the
    diagonal of U, so D has as many negative entries as K has negative eigenvalues.
    Counts the unstable directions of a tangent without an eigen-solver (a pair of
    harmonics crossing zero together, which leaves the determinant's sign unchanged, is
    counted too).  Raises :class:`SingularMatrixError` where the count cannot be read: the
    factorisation needed threshold pivoting or a check solve's backward error exceeds
    1e-10 (a pivot near zero: K is singular or nearly so)."""
    K = sp.csc_matrix(K)
    f = factorize(K)
    b = np.random.default_rng(0).standard_normal(K.shape[0])
    x = f(b)
    if f.pivoting or not np.array_equal(f.lu.perm_r, f.lu.perm_c):
        raise SingularMatrixError("the LU needed off-diagonal pivots: no inertia from it")
    if not backward_error(K, x, b, f.norm_K) <= 1e-10:
        raise SingularMatrixError("the diagonal-pivot LU is inaccurate (K nearly singular): "
                                  "no reliable inertia")
    return int(np.count_nonzero(f.lu.U.diagonal() < 0)), f


def solve(K, r, backend: str = "superlu") -> np.ndarray:
    """Solve K x = r (r may be (n,) or (n, k))."""
    x = factorize(K, backend)(np.asarray(r, float))
    if not np.all(np.isfinite(x)):
        raise SingularMatrixError("sparse solve returned non-finite values: singular matrix")
    return x
