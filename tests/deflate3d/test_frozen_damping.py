"""The 'step_start' damping tangent of the HHT integrator (added for the 3D deflation)."""

import math

import numpy as np
import pytest

from shellgrip.solvers.dynamics import DynamicsOptions, DynamicsSystem, integrate


def _oscillator(k_of_u):
    def internal(u):
        k = k_of_u(u)
        return k * u, np.diag(k * np.ones(1) + 0 * u)
    return DynamicsSystem(mass=np.ones(1), internal=internal)


def test_linear_oscillator_is_unchanged_and_exact():
    """With a constant K both damping tangents are the same matrix: the same trajectory,
    and close to the exact damped oscillation x = e^{-zeta w t} cos(w_d t) (+ sine term)."""
    k, beta = (2 * math.pi) ** 2, 0.02
    sys_ = _oscillator(lambda u: k)
    base = DynamicsOptions(t_end=0.6, dt_initial=1e-3, dt_min=1e-3, dt_max=1e-3, alpha=0.0,
                           rayleigh_beta=beta, rtol=1e-12, atol=1e-14)
    a = integrate(sys_, np.ones(1), base, v0=np.zeros(1))
    b = integrate(sys_, np.ones(1), DynamicsOptions(**{**base.__dict__,
                                                       "damping_tangent": "step_start"}),
                  v0=np.zeros(1))
    np.testing.assert_allclose(np.array(a.u), np.array(b.u), rtol=0, atol=1e-12)
    w = math.sqrt(k)
    zeta = beta * w / 2
    wd = w * math.sqrt(1 - zeta**2)
    t = np.array(b.t)
    exact = np.exp(-zeta * w * t) * (np.cos(wd * t) + zeta * w / wd * np.sin(wd * t))
    assert np.max(np.abs(np.array(b.u)[:, 0] - exact)) < 1e-4


def test_option_is_validated():
    with pytest.raises(ValueError, match="damping_tangent"):
        DynamicsOptions(damping_tangent="lagged")
