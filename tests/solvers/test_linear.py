"""shellgrip.solvers.linear: the checked SuperLU factorisation."""

import numpy as np
import pytest
import scipy.sparse as sp

from shellgrip.solvers.linear import SingularMatrixError, factorize, inertia, solve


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


def test_trusted_solve_checks_once_then_solves_plainly():
    """The one check solve must catch the poor diagonal pivots of the matrix above
    (switching to threshold pivoting) before the plain solves are handed out."""
    from shellgrip.solvers.linear import trusted_solve

    K = sp.csr_matrix(np.array([[1e-17, 1.0, 0.0], [1.0, 1.0, 1.0], [0.0, 1.0, 3.0]]))
    f = factorize(K)
    solve_plain = trusted_solve(f, 3)
    assert f.pivoting
    np.testing.assert_allclose(solve_plain(np.array([1.0, 2.0, 3.0])), [1 / 3, 1.0, 2 / 3],
                               rtol=1e-12)

    def other(rhs):  # another backend's solve (CHOLMOD's factor) passes through unchanged
        return rhs

    assert trusted_solve(other, 3) is other


def test_eigenpairs_with_a_given_factor_match_their_own():
    """buckling_eigenpairs(factor=LU of K0) must give the pairs it computes by itself:
    a symmetric pencil with known eigenvalues (K0 = diag(1..n), Kd = -I: lambda = 1..k)."""
    from shellgrip.solvers.eigen import buckling_eigenpairs

    n = 40
    K0 = sp.diags(np.arange(1.0, n + 1)).tocsr()
    Kd = -sp.identity(n, format="csr")
    own = buckling_eigenpairs(K0, Kd, k=4)
    lu, calls = factorize(K0), []

    def counted(rhs):  # the given factorisation, counting its solves
        calls.append(1)
        return lu(rhs)

    given = buckling_eigenpairs(K0, Kd, k=4, factor=counted)
    assert len(calls) >= 4  # it did the shift-invert solves
    np.testing.assert_allclose(own.values, [1, 2, 3, 4], rtol=1e-10)
    np.testing.assert_allclose(given.values, own.values, rtol=1e-12)


def test_an_ill_conditioned_matrix_keeps_diagonal_pivots():
    """A grounded chain of springs whose stiffnesses span 14 decades: the diagonal-pivot
    solve is backward stable (backward error ~1e-17) although its relative residual is
    0.35 by conditioning alone, which the check must not mistake for a bad pivot (the
    relative-residual check of sessions 1-22 refactorised such matrices with threshold
    pivoting for nothing: 6 GB and minutes on a 60k-DOF dome tangent)."""
    from shellgrip.solvers.linear import backward_error

    n = 400
    B = sp.diags([np.ones(n), -np.ones(n - 1)], [0, -1]).tocsc()
    K = (B.T @ sp.diags(10.0 ** np.linspace(0, 14, n)) @ B).tocsc()
    b = np.random.default_rng(0).standard_normal(n)
    f = factorize(K)
    x = f(b)
    assert not f.pivoting
    assert np.linalg.norm(K @ x - b) / np.linalg.norm(b) > 1e-3  # the residual is no guide
    assert backward_error(K, x, b) < 1e-14
    # the small pivot of the 3 x 3 matrix above has a large backward error
    K3 = sp.csr_matrix(np.array([[1e-17, 1.0, 0.0], [1.0, 1.0, 1.0], [0.0, 1.0, 3.0]]))
    assert backward_error(K3, np.array([0.0, 1.0, 2 / 3]), np.array([1.0, 2.0, 3.0])) > 0.01
    assert backward_error(K3, np.zeros((3, 2)), np.zeros((3, 2))) == 0.0


def test_inertia_counts_the_negative_eigenvalues():
    """Sylvester's inertia from the diagonal-pivot LU against dense eigenvalues
    (numpy.linalg.eigvalsh, an independent method) of a sparse symmetric matrix shifted
    through its spectrum."""
    A = sp.random(200, 200, density=0.03, random_state=3)
    A = (A + A.T + sp.diags(np.random.default_rng(3).uniform(0.5, 2.0, 200))).tocsc()
    for shift in (-1.0, 0.0, 0.7, 1.3):
        K = (A - shift * sp.eye(200)).tocsc()
        expected = int(np.count_nonzero(np.linalg.eigvalsh(K.toarray()) < 0))
        count, f = inertia(K)
        assert count == expected
        b = np.ones(200)
        np.testing.assert_allclose(K @ f(b), b, atol=1e-8)


def test_inertia_refuses_a_matrix_whose_diagonal_pivots_fail():
    K = sp.csr_matrix(np.array([[1e-17, 1.0, 0.0], [1.0, 1.0, 1.0], [0.0, 1.0, 3.0]]))
    with pytest.raises(SingularMatrixError, match="inertia"):
        inertia(K)
