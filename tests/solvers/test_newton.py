"""Generic Newton, bordered solves and arc-length on exactly solvable systems."""

import numpy as np
import scipy.sparse as sp

from shellgrip.solvers.continuation import ArcLengthOptions, arc_length, bordered_solve
from shellgrip.solvers.newton import NewtonOptions, newton


def test_newton_converges_quadratically_on_a_cubic_system():
    # x_i^3 + x_i = b_i has the unique real root; residual history drops quadratically
    b = np.array([2.0, 10.0, -3.0])
    res = newton(lambda x: x**3 + x - b, lambda x: np.diag(3 * x**2 + 1), np.zeros(3),
                 options=NewtonOptions(rtol=1e-14))
    assert res.converged
    assert np.allclose(res.x**3 + res.x, b)
    h = np.array(res.residual_norms)
    assert h[-1] < 1e-12 * h[0] and res.iterations < 15


def test_newton_line_search_handles_overshoot_and_sparse_matrices():
    # arctan: a full Newton step from x0 = 3 diverges; the line search saves it
    res = newton(lambda x: np.arctan(x), lambda x: sp.diags(1 / (1 + x**2)).tocsr(),
                 np.array([3.0, -2.5]), options=NewtonOptions(atol=1e-12))
    assert res.converged and np.allclose(res.x, 0, atol=1e-10)
    bad = newton(lambda x: np.arctan(x), lambda x: sp.diags(1 / (1 + x**2)).tocsr(),
                 np.array([3.0]), options=NewtonOptions(atol=1e-12, line_search=False,
                                                        max_iter=10))
    assert not bad.converged


def test_bordered_solve_with_singular_block():
    K = np.array([[1.0, 0.0], [0.0, 0.0]])  # singular alone
    x, y = bordered_solve(K, np.array([0.0, 1.0]), np.array([0.0, 1.0]), 0.0,
                          np.array([1.0, 2.0]), 3.0)
    assert np.allclose(x, [1.0, 3.0]) and abs(y - 2.0) < 1e-12
    xs, ys = bordered_solve(sp.csr_matrix(K), np.array([0.0, 1.0]), np.array([0.0, 1.0]), 0.0,
                            np.array([1.0, 2.0]), 3.0)
    assert np.allclose(xs, x) and abs(ys - y) < 1e-12


def test_arc_length_traces_an_s_curve_through_both_limit_points():
    # lam = x^3 - 3x (F = x^3 - 3x - lam): limit points at x = -1 (lam = 2), x = 1 (lam = -2)
    F = lambda x, lam: np.array([x[0] ** 3 - 3 * x[0] - lam])  # noqa: E731
    Fx = lambda x, lam: np.array([[3 * x[0] ** 2 - 3]])  # noqa: E731
    Fl = lambda x, lam: np.array([-1.0])  # noqa: E731
    x0 = np.array([-2.5])
    lam0 = float(x0[0] ** 3 - 3 * x0[0])
    res = arc_length(F, Fx, Fl, x0, lam0, lam_end=20.0,
                     options=ArcLengthOptions(ds=0.1, ds_max=0.2, tol=1e-12))
    assert res.message == "reached lam_end"
    x = res.xs[:, 0]
    assert np.allclose(x**3 - 3 * x, res.lams, atol=1e-9)
    assert res.lams.max() < 25 and abs(res.lams[x < 0].max() - 2.0) < 0.05
    assert abs(res.lams[(x > -1) & (x < 1.5)].min() + 2.0) < 0.05
    assert np.all(np.diff(x) > 0)  # monotone along the curve: no jump across the fold


def test_residual_noise_measures_the_round_off_of_a_position_based_residual():
    from shellgrip.solvers.newton import residual_noise

    # r(u) = k ((X + u) - X): the residual of a spring written with absolute positions X + u
    # carries an absolute error of about eps |X| k; written with u alone it has none
    X, k = 1e3 * np.ones(50), 1e6

    def offset(u):
        return k * ((X + u) - X)

    def linear(u):
        return k * u

    def tangent(u):
        return k * np.eye(50)

    u0 = np.zeros(50)
    eps_level = np.finfo(float).eps * 1e3 * k * np.sqrt(50)
    noisy = residual_noise(offset, tangent, u0, 1.0)
    assert 1e-2 * eps_level < noisy < 10 * eps_level
    assert residual_noise(linear, tangent, u0, 1.0) <= 1e-3 * eps_level
