"""Materials: energies, autodiff stresses, thin-shell reduction (issue 2, item 3).

Independent answers: hand-derived Cauchy stresses for uniaxial and equibiaxial stretch
(Ogden, Non-linear Elastic Deformations, ch. 7 for the neo-Hookean forms; the Gent
forms follow from W'(I1) = G Jm / (2 (Jm - I1 + 3))), linear elasticity in the
small-strain limit, the closed-form Gent balloon curve of VERIFICATION.md #4, and
finite differences.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import brentq

from shellgrip import theory
from shellgrip.materials import (
    ECOFLEX_00_30,
    ELITE_DOUBLE_32,
    CompressibleNeoHookean,
    Gent,
    IncompressibleNeoHookean,
    cauchy_stress,
    energy_C,
    pk2_stress,
    plane_stress_energy,
    plane_stress_energy_C2,
    tangent_C,
    thickness_stretch_squared,
)

G = 0.375e6
ALL = [ELITE_DOUBLE_32, ECOFLEX_00_30, IncompressibleNeoHookean(G),
       CompressibleNeoHookean(G, poisson=0.3)]


def test_presets_have_spec_values():
    # SPEC section 1
    assert ELITE_DOUBLE_32.G == 0.375e6 and ELITE_DOUBLE_32.nu == 0.4998
    assert ELITE_DOUBLE_32.E == pytest.approx(1.12485e6, rel=1e-12)
    assert ECOFLEX_00_30.G == 19.43e3 and ECOFLEX_00_30.Jm == 37.54
    assert ELITE_DOUBLE_32.density == ECOFLEX_00_30.density == 1070.0


def test_invalid_parameters_are_rejected():
    with pytest.raises(ValueError, match="shear modulus"):
        Gent(G=-1.0, Jm=10)
    with pytest.raises(ValueError, match="Jm"):
        Gent(G=1.0, Jm=0.0)
    with pytest.raises(ValueError, match="nu must lie"):
        CompressibleNeoHookean(G=1.0, poisson=0.5)


@pytest.mark.parametrize("mat", [ELITE_DOUBLE_32, CompressibleNeoHookean(G, poisson=0.3)])
def test_zero_stress_in_reference_state_3d(mat):
    assert np.allclose(pk2_stress(mat, np.eye(3)), 0.0, atol=1e-9 * mat.G)


@pytest.mark.parametrize("mat", ALL)
def test_zero_stress_in_reference_state_thin(mat):
    grad = jax.jit(jax.grad(lambda c: plane_stress_energy_C2(mat, c)))(jnp.eye(2))
    assert np.allclose(grad, 0.0, atol=1e-9 * mat.G)
    assert float(plane_stress_energy_C2(mat, jnp.eye(2))) == pytest.approx(0.0, abs=1e-9 * mat.G)


@pytest.mark.parametrize("nu", [0.0, 0.3, 0.45, 0.4998])
def test_small_strain_limit_3d_gives_lame_constants(nu):
    mat = CompressibleNeoHookean(G, poisson=nu)
    CC = np.asarray(tangent_C(mat, np.eye(3)))
    lam = 2 * G * nu / (1 - 2 * nu)  # Lame's first parameter from E and nu
    d = np.eye(3)
    expected = (lam * np.einsum("ij,kl->ijkl", d, d)
                + G * (np.einsum("ik,jl->ijkl", d, d) + np.einsum("il,jk->ijkl", d, d)))
    assert np.allclose(CC, expected, rtol=1e-8, atol=1e-6 * G)


@pytest.mark.parametrize("mat", ALL)
def test_small_strain_limit_thin_gives_plane_stress_moduli(mat):
    # w = 1/2 eps:Q:eps with C2 = I + 2 eps, Q11 = E/(1-nu^2), Q12 = nu E/(1-nu^2)
    H = np.asarray(jax.jit(jax.hessian(lambda c: plane_stress_energy_C2(mat, c)))(jnp.eye(2)))
    E, nu = mat.E, mat.nu
    Q11, Q12 = E / (1 - nu**2), nu * E / (1 - nu**2)
    assert 4 * H[0, 0, 0, 0] == pytest.approx(Q11, rel=1e-7)
    assert 4 * H[0, 0, 1, 1] == pytest.approx(Q12, rel=1e-7)


def test_small_strain_uniaxial_gives_E_and_nu():
    mat = ELITE_DOUBLE_32
    eps = 1e-6
    # lateral stretch from sigma_22 = 0 (uniaxial stress), solved numerically
    def s22(mu):
        return float(cauchy_stress(mat, np.diag([1 + eps, mu, mu]))[1, 1])
    mu = brentq(s22, 1 - eps, 1.0, xtol=1e-16)
    sigma = float(cauchy_stress(mat, np.diag([1 + eps, mu, mu]))[0, 0])
    assert sigma / eps == pytest.approx(mat.E, rel=1e-5)
    assert -(mu - 1) / eps == pytest.approx(mat.nu, rel=1e-5)


@pytest.mark.parametrize("lam", [0.7, 1.3, 2.0, 3.0])
def test_uniaxial_cauchy_stress_incompressible(lam):
    F = np.diag([lam, lam**-0.5, lam**-0.5])
    nh = IncompressibleNeoHookean(G)
    assert float(cauchy_stress(nh, F, free_direction=1)[0, 0]) == pytest.approx(
        G * (lam**2 - 1 / lam), rel=1e-12)
    gent = Gent(G, Jm=37.54)
    I1 = lam**2 + 2 / lam
    expected = G * 37.54 / (37.54 - I1 + 3) * (lam**2 - 1 / lam)
    assert float(cauchy_stress(gent, F, free_direction=2)[0, 0]) == pytest.approx(expected,
                                                                                  rel=1e-12)


@pytest.mark.parametrize("lam", [0.8, 1.5, 2.5])
def test_equibiaxial_cauchy_stress_incompressible(lam):
    F = np.diag([lam, lam, lam**-2])
    gent = Gent(G, Jm=37.54)
    I1 = 2 * lam**2 + lam**-4
    expected = G * 37.54 / (37.54 - I1 + 3) * (lam**2 - lam**-4)
    s = np.asarray(cauchy_stress(gent, F, free_direction=2))
    assert s[0, 0] == pytest.approx(expected, rel=1e-12)
    assert s[1, 1] == pytest.approx(expected, rel=1e-12)


def test_compressible_cauchy_matches_hand_formula():
    # sigma = G J^(-5/3) (b - I1/3 I) + K (J - 1) I for the split neo-Hookean
    mat = CompressibleNeoHookean(G, poisson=0.45)
    F = np.array([[1.3, 0.2, 0.0], [0.1, 0.9, 0.05], [0.0, -0.1, 1.1]])
    J = np.linalg.det(F)
    b = F @ F.T
    expected = G * J ** (-5 / 3) * (b - np.trace(b) / 3 * np.eye(3)) + mat.K * (J - 1) * np.eye(3)
    assert np.allclose(cauchy_stress(mat, F), expected, rtol=1e-11, atol=1e-6)


def test_gent_tends_to_neo_hookean():
    F = np.diag([1.8, 1.8**-0.5, 1.8**-0.5])
    nh = float(cauchy_stress(IncompressibleNeoHookean(G), F, free_direction=1)[0, 0])
    errors = []
    for Jm in (10.0, 100.0, 1000.0, 10000.0):
        g = float(cauchy_stress(Gent(G, Jm), F, free_direction=1)[0, 0])
        errors.append(abs(g - nh) / nh)
    errors = np.array(errors)
    # the relative difference is Jm/(Jm - x) - 1 = x/(Jm - x), x = I1 - 3: it vanishes like 1/Jm
    x = 1.8**2 + 2 / 1.8 - 3
    Jm = np.array([10.0, 100.0, 1000.0, 10000.0])
    assert np.allclose(errors, x / (Jm - x), rtol=1e-9)
    assert errors[-1] < 2e-4


def test_thin_reduction_incompressible_thickness_stretch():
    assert float(thickness_stretch_squared(ECOFLEX_00_30, 5.0, 4.0)) == pytest.approx(0.25)


def test_thin_reduction_compressible_has_zero_normal_stress():
    mat = CompressibleNeoHookean(G, poisson=0.3)
    C2 = np.array([[1.6, 0.2], [0.2, 0.8]])
    c33 = float(thickness_stretch_squared(mat, np.trace(C2), np.linalg.det(C2)))
    C = np.zeros((3, 3))
    C[:2, :2] = C2
    C[2, 2] = c33
    S = np.asarray(pk2_stress(mat, C))
    assert abs(S[2, 2]) < 1e-9 * G
    # for nu = 0.4998 the thickness stretch is close to the incompressible one
    c33_shell = float(thickness_stretch_squared(ELITE_DOUBLE_32, np.trace(C2), np.linalg.det(C2)))
    assert c33_shell == pytest.approx(1 / np.linalg.det(C2), rel=2e-3)


def _balloon_curve(mat, lam):
    """p R0 / (G t0) = w'(lambda) / lambda^2 / G from virtual work on the membrane energy."""
    w = lambda l: plane_stress_energy(mat, 2 * l**2, l**4)  # noqa: E731
    return float(jax.grad(w)(lam)) / lam**2 / mat.G


def test_gent_balloon_from_energy_matches_closed_form():
    # VERIFICATION.md #4 closed form, derived independently of the material code
    for lam in np.linspace(1.01, 4.4, 40):
        assert _balloon_curve(ECOFLEX_00_30, lam) == pytest.approx(
            float(theory.gent_balloon_pressure(lam, 37.54)), rel=1e-9)


def test_gent_balloon_extrema_from_energy():
    # VERIFICATION.md #4: max 1.2804 at 1.4282, min 1.0661 at 2.5839 (Jm = 37.54)
    dp = jax.grad(lambda l: jax.grad(
        lambda m: plane_stress_energy(ECOFLEX_00_30, 2 * m**2, m**4))(l) / l**2)
    lam_max = brentq(lambda l: float(dp(l)), 1.2, 2.0, xtol=1e-14)
    lam_min = brentq(lambda l: float(dp(l)), 2.0, 3.5, xtol=1e-14)
    assert lam_max == pytest.approx(1.4282, abs=5e-5)
    assert _balloon_curve(ECOFLEX_00_30, lam_max) == pytest.approx(1.2804, abs=5e-5)
    assert lam_min == pytest.approx(2.5839, abs=5e-5)
    assert _balloon_curve(ECOFLEX_00_30, lam_min) == pytest.approx(1.0661, abs=5e-5)
    # and the extrema agree with the closed form's own extrema to 1e-6
    from scipy.optimize import minimize_scalar
    cf = minimize_scalar(lambda l: -theory.gent_balloon_pressure(l, 37.54), (1.2, 1.4, 2.0))
    assert lam_max == pytest.approx(cf.x, abs=1e-6)
    # neo-Hookean limit: maximum 1.2395 at 7^(1/6)
    nh = IncompressibleNeoHookean(1.0)
    assert _balloon_curve(nh, 7 ** (1 / 6)) == pytest.approx(1.2395, abs=5e-5)


def _fd_grad(f, x, h=1e-6):
    g = np.zeros_like(x)
    for idx in np.ndindex(x.shape):
        e = np.zeros_like(x)
        e[idx] = h
        g[idx] = (f(x + e) - f(x - e)) / (2 * h)
    return g


@pytest.mark.parametrize("mat", ALL)
def test_gradients_and_hessians_against_finite_differences(mat):
    rng = np.random.default_rng(3)
    A = np.eye(2) + 0.2 * rng.standard_normal((2, 2))
    C2 = A.T @ A
    w = jax.jit(lambda c: plane_stress_energy_C2(mat, c))
    grad = jax.jit(jax.grad(lambda c: plane_stress_energy_C2(mat, c)))
    f = lambda c: float(w(jnp.asarray(c)))  # noqa: E731
    g_ad = np.asarray(grad(jnp.asarray(C2)))
    assert np.allclose(g_ad, _fd_grad(f, C2), rtol=1e-6, atol=1e-6 * mat.G)
    H_ad = np.asarray(jax.jit(jax.hessian(lambda c: plane_stress_energy_C2(mat, c)))(
        jnp.asarray(C2)))
    gfun = lambda c: np.asarray(grad(jnp.asarray(c)))  # noqa: E731
    H_fd = np.zeros((2, 2, 2, 2))
    for idx in np.ndindex(2, 2):
        e = np.zeros((2, 2))
        e[idx] = 1e-6
        H_fd[..., idx[0], idx[1]] = (gfun(C2 + e) - gfun(C2 - e)) / 2e-6
    assert np.allclose(H_ad, H_fd, rtol=1e-5, atol=1e-5 * mat.G)


def test_3d_energy_gradient_against_finite_differences():
    mat = CompressibleNeoHookean(G, poisson=0.45)
    rng = np.random.default_rng(5)
    F = np.eye(3) + 0.15 * rng.standard_normal((3, 3))
    C = F.T @ F
    f = lambda c: float(energy_C(mat, jnp.asarray(c)))  # noqa: E731
    assert np.allclose(np.asarray(pk2_stress(mat, C)) / 2, _fd_grad(f, C), rtol=1e-6,
                       atol=1e-6 * G)
