"""Pour-over coating model: shell thickness from the recipe (SPEC section 6).

Viscous coating of a sphere (Lee et al. 2016, "Fabrication of slender elastic shells by
the coating of curved surfaces", Nat. Commun. 7:11155): a pour at waiting time tau_w
after mixing leaves, at zenith angle phi, the thickness

    h_f(phi) ~= sqrt(3 mu0 R / (4 rho g K)) (1 + phi^2 / 10)
    K = (k - exp(-beta tau_c)) / beta + tau_c exp(-beta tau_c) / (alpha - 1),
    k = exp(-beta tau_w).

The (1 + phi^2/10) factor is the small-angle expansion of the drainage solution -- an
approximation the paper uses up to the equator.  Each of N pours sees the radius grown
by the previous ones.  Units: SI (m, s, Pa s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class CoatingParameters:
    """Elastomer and process parameters (defaults: SPEC section 6)."""

    mu0: float = 7.1  # initial viscosity, Pa s
    alpha: float = 5.3  # curing exponent (-)
    beta: float = 2.06e-3  # curing rate, 1/s
    tau_c: float = 574.0  # curing time scale, s
    density: float = 1070.0  # kg/m^3
    g: float = 9.81  # m/s^2

    def __post_init__(self):
        for name in ("mu0", "beta", "tau_c", "density", "g"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"coating parameter {name} must be > 0, got {v!r}")
        if not (self.alpha > 1):
            raise ValueError(f"coating parameter alpha must be > 1, got {self.alpha!r}")


class CoatingPlanError(ValueError):
    """A target thickness the recipe window cannot reach (the message gives the nearest)."""


def curing_factor(tau_w: float, p: CoatingParameters) -> float:
    """K(tau_w) in seconds (SPEC section 6)."""
    k = math.exp(-p.beta * tau_w)
    e = math.exp(-p.beta * p.tau_c)
    K = (k - e) / p.beta + p.tau_c * e / (p.alpha - 1.0)
    if K <= 0:
        raise ValueError(f"waiting time tau_w = {tau_w:g} s gives K <= 0: the elastomer has cured")
    return K


def layer_thickness(R: float, tau_w: float, phi=0.0, params: CoatingParameters | None = None):
    """Thickness (m) of one pour on a sphere of radius R (m) at zenith angle phi (rad)."""
    p = params or CoatingParameters()
    K = curing_factor(tau_w, p)
    phi = np.asarray(phi, dtype=float)
    return math.sqrt(3.0 * p.mu0 * R / (4.0 * p.density * p.g * K)) * (1.0 + phi**2 / 10.0)


def predict_thickness(R0: float, tau_w, phi=None, params: CoatingParameters | None = None):
    """Thickness profile h(phi) (m) after the pours of ``tau_w`` (one waiting time per layer, s).

    Args:
        R0: mould radius (m).
        tau_w: sequence of waiting times, one per layer (s); a scalar is one layer.
        phi: zenith angles (rad); default 0..pi/2 in 46 points.
    Returns:
        (phi, h) arrays.
    """
    p = params or CoatingParameters()
    if not (math.isfinite(R0) and R0 > 0):
        raise ValueError(f"mould radius R0 must be > 0 m, got {R0!r}")
    taus = np.atleast_1d(np.asarray(tau_w, dtype=float))
    if taus.size == 0:
        raise ValueError("at least one layer is needed")
    if np.any(taus < 0) or not np.all(np.isfinite(taus)):
        raise ValueError(f"waiting times must be finite and >= 0 s, got {taus.tolist()}")
    phi = np.linspace(0.0, math.pi / 2, 46) if phi is None else np.asarray(phi, dtype=float)
    radius = np.full_like(phi, R0, dtype=float)
    for tw in taus:
        radius = radius + layer_thickness(1.0, tw, phi, p) * np.sqrt(radius)
    return phi, radius - R0


def equator_thickness(R0: float, n_layers: int, tau_w: float, params=None) -> float:
    """Equatorial thickness (m) after ``n_layers`` pours at the same waiting time."""
    _, h = predict_thickness(R0, [tau_w] * n_layers, [math.pi / 2], params)
    return float(h[0])


@dataclass(frozen=True)
class CoatingPlan:
    """A recipe: ``n_layers`` pours, each after waiting ``tau_w`` s (SI throughout)."""

    n_layers: int
    tau_w: float
    target: float
    equator_thickness: float
    phi: np.ndarray = field(repr=False)
    thickness: np.ndarray = field(repr=False)

    def to_dict(self) -> dict:
        return {
            "n_layers": self.n_layers,
            "tau_w_s": self.tau_w,
            "target_thickness_m": self.target,
            "equator_thickness_m": self.equator_thickness,
            "pole_thickness_m": float(self.thickness[0]),
            "profile": {"phi_deg": np.degrees(self.phi).round(3).tolist(),
                        "thickness_m": self.thickness.tolist()},
        }


def plan_coating(target: float, R0: float = 0.025, tau_window=(240.0, 360.0),
                 max_layers: int = 20, params: CoatingParameters | None = None) -> CoatingPlan:
    """Fewest layers N and a waiting time in ``tau_window`` hitting ``target`` at the equator.

    The equatorial thickness grows monotonically with tau_w (the elastomer thickens while
    it waits), so for each N the waiting time is found by bisection.  Of the layer counts
    that can reach the target, the one whose waiting time is nearest the window centre
    (the nominal recipe) is chosen.
    """
    p = params or CoatingParameters()
    lo, hi = map(float, tau_window)
    if not (0 <= lo <= hi):
        raise ValueError(f"waiting-time window must satisfy 0 <= lo <= hi, got {tau_window!r}")
    if not (math.isfinite(target) and target > 0):
        raise ValueError(f"target thickness must be > 0 m, got {target!r}")
    centre = 0.5 * (lo + hi)
    candidates = []
    reachable = []
    for n in range(1, max_layers + 1):
        h_lo, h_hi = equator_thickness(R0, n, lo, p), equator_thickness(R0, n, hi, p)
        reachable.append((n, h_lo, h_hi))
        if h_lo <= target <= h_hi:
            a, b = lo, hi
            for _ in range(80):
                m = 0.5 * (a + b)
                if equator_thickness(R0, n, m, p) < target:
                    a = m
                else:
                    b = m
            candidates.append((abs(0.5 * (a + b) - centre), n, 0.5 * (a + b)))
    if not candidates:
        nearest = min((abs(h - target), h, n, tw)
                      for n, h_lo, h_hi in reachable
                      for h, tw in ((h_lo, lo), (h_hi, hi)))
        _, h_near, n_near, tw_near = nearest
        raise CoatingPlanError(
            f"target {target * 1e3:.4g} mm cannot be reached with 1..{max_layers} layers and "
            f"tau_w in [{lo:g}, {hi:g}] s; nearest achievable: {h_near * 1e3:.4g} mm "
            f"({n_near} layers at tau_w = {tw_near:g} s). Widen the window or change max_layers."
        )
    _, n, tw = min(candidates)
    phi, h = predict_thickness(R0, [tw] * n, None, p)
    return CoatingPlan(n_layers=n, tau_w=tw, target=target, equator_thickness=float(h[-1]),
                       phi=phi, thickness=h)
