"""Closed-form buckling loads (SPEC section 2, VERIFICATION.md #1-#4).

All pressures in Pa, with P > 0 compressing the shell (deflation).  These are classical
formulas, and the ring analogy for a dome is an *approximation* (it keeps only the base
ring and ignores the meridional stiffness of the shell), named as such.
"""

from __future__ import annotations

import numpy as np

#: Ring load factors k in q_cr = k E I / r^3 (Timoshenko & Gere, VERIFICATION.md #1).
RING_LOAD_FACTORS = {"follower": 3.0, "dead": 4.0, "central": 4.5}


def ring_pressure(E: float, nu: float, h, r, load: str = "follower"):
    """Critical external pressure of a long tube in plane strain (Pa).

    p_cr = k D / r^3 with D = E h^3 / (12 (1 - nu^2)); k = 3 for a follower
    (hydrostatic) load, 4 for constant direction, 4.5 for centrally directed
    (Timoshenko & Gere, Theory of Elastic Stability; VERIFICATION.md #1).  For the
    follower load this is E / (4 (1 - nu^2)) (h / r)^3.
    """
    if load not in RING_LOAD_FACTORS:
        raise ValueError(f"load must be one of {sorted(RING_LOAD_FACTORS)}, got {load!r}")
    h = np.asarray(h, dtype=float)
    r = np.asarray(r, dtype=float)
    D = E * h**3 / (12.0 * (1.0 - nu**2))
    return RING_LOAD_FACTORS[load] * D / r**3


def dome_ring_analogy_pressure(E: float, nu: float, hbar, theta):
    """Ring-analogy critical pressure of a free dome (Pa) -- an approximation.

    P_c = E / (4 (1 - nu^2)) hbar^3 csc(theta)^3 (SPEC section 2, VERIFICATION.md #3):
    the base ring of radius R sin(theta) buckling under the follower pressure.
    """
    hbar = np.asarray(hbar, dtype=float)
    theta = np.asarray(theta, dtype=float)
    return E / (4.0 * (1.0 - nu**2)) * hbar**3 / np.sin(theta) ** 3


def zoelly_pressure(E: float, nu: float, hbar):
    """Classical buckling pressure of a complete sphere (Zoelly 1915), Pa.

    P = 2 E hbar^2 / sqrt(3 (1 - nu^2)) (VERIFICATION.md #2).
    """
    hbar = np.asarray(hbar, dtype=float)
    return 2.0 * E * hbar**2 / np.sqrt(3.0 * (1.0 - nu**2))


def normalized_pressure(P, E: float, hbar):
    """P / (E hbar^3), the normalisation of SPEC section 2."""
    return np.asarray(P, dtype=float) / (E * np.asarray(hbar, dtype=float) ** 3)


def normalized_angle(theta, hbar):
    """theta / sqrt(hbar), the angle normalisation of SPEC section 2 (theta in rad)."""
    return np.asarray(theta, dtype=float) / np.sqrt(np.asarray(hbar, dtype=float))


def gent_balloon_pressure(stretch, Jm: float):
    """Normalised inflation pressure p R0 / (G t0) of a spherical Gent membrane balloon.

    p R0 / (G t0) = 2 (1/l - 1/l^7) Jm / (Jm - 2 l^2 - l^-4 + 3) (VERIFICATION.md #4);
    Jm = inf gives the neo-Hookean balloon 2 (1/l - 1/l^7).
    """
    lam = np.asarray(stretch, dtype=float)
    base = 2.0 * (1.0 / lam - 1.0 / lam**7)
    if np.isinf(Jm):
        return base
    return base * Jm / (Jm - 2.0 * lam**2 - lam**-4 + 3.0)
