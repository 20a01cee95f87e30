"""shellgrip.solvers.linear: the checked SuperLU factorisation."""

import numpy as np
import scipy.sparse as sp

from shellgrip.solvers.linear import factorize, solve


def test_diagonal_pivoting_falls_back_on_a_poor_residual():
    """An indefinite matrix with a 1e-17 first diagonal: SuperLU with diagonal pivots
    returns a solution with residual about 1/3; the checked solve must notice and
    re-factorise with threshold pivoting.  Exact solution (1/3, 1, 2/3), by hand."""
    K = sp.csr_matrix(np.array([[1e-17, 1.0, 0.0], [1.0, 1.0, 1.0], [0.0, 1.0, 3.0]]))
    b = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(solve(K, b), [1 / 3, 1.0, 2 / 3], rtol=1e-12)
    f = factorize(K)
    np.testing.assert_allclose(f(b), [1 / 3, 1.0, 2 / 3], rtol=1e-12)
    assert f.pivoting  # switched for good


def test_definite_matrix_keeps_diagonal_pivots():
    rng = np.random.default_rng(0)
    A = rng.standard_normal((30, 30))
    K = sp.csr_matrix(A @ A.T + 30 * np.eye(30))
    b = rng.standard_normal((30, 2))
    f = factorize(K)
    np.testing.assert_allclose(K @ f(b), b, atol=1e-10)
    assert not f.pivoting
