"""Sparse linear solves: SciPy SuperLU (required) with a symmetric ordering; CHOLMOD
(scikit-sparse) when importable and asked for.

The shell tangent is symmetric (dead loads) or nearly so (follower pressure on an open
surface), so SuperLU runs with ``permc_spec='MMD_AT_PLUS_A'`` and ``SymmetricMode``, which
keeps the fill of a symmetric factorisation; diagonal pivots are taken (threshold 0),
with a retry under full threshold pivoting if the factorisation fails.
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


def factorize(K, backend: str = "superlu"):
    """Factorise a square sparse matrix; returns ``solve(rhs) -> x``.

    Args:
        K: (n, n) sparse matrix.
        backend: ``"superlu"`` (SciPy, always available) or ``"cholmod"`` (symmetric
            positive definite only; needs scikit-sparse) or ``"auto"`` (CHOLMOD if
            importable, else SuperLU).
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
    # displacement rows); fall back to threshold pivoting only if that fails
    for thresh in (0.0, 1.0):
        try:
            lu = spla.splu(K, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=thresh,
                           options={"SymmetricMode": True})
        except RuntimeError as exc:
            err = exc
            continue
        return lu.solve
    raise SingularMatrixError(f"sparse LU failed: {err}")


def solve(K, r, backend: str = "superlu") -> np.ndarray:
    """Solve K x = r (r may be (n,) or (n, k))."""
    x = factorize(K, backend)(np.asarray(r, float))
    if not np.all(np.isfinite(x)):
        raise SingularMatrixError("sparse solve returned non-finite values: singular matrix")
    return x
