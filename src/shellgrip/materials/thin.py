"""Thin-shell (plane-stress) reduction of a 3D material.

In a thin shell the normal stress vanishes.  Given the in-plane right Cauchy-Green
tensor ``C2`` (a 2x2 tensor in an orthonormal reference frame, or equivalently its
invariants ``tr C2`` and ``det C2``), the thickness stretch lambda3 follows from

* incompressible materials: lambda3^2 = C33 = 1 / det C2 (J = 1), exactly;
* compressible materials: dW/dC33 = 0 (S33 = 0), solved by Newton iterations started from
  the incompressible guess.  The iterations are unrolled, so autodiff through them gives
  the derivatives of the converged solution (Newton's error and its derivative's error
  both contract quadratically; 6 iterations reach round-off for nu >= 0.3 and any
  stretch of practical size).

The reduced energy w(C2) = W(I1 = tr C2 + C33, J = sqrt(det C2 C33)) is the energy per
unit *reference* volume.  Both shell solvers integrate it through the thickness.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

_NEWTON_ITERATIONS = 6


def thickness_stretch_squared(material, trC2, detC2):
    """C33 = lambda3^2 that makes the normal stress vanish (dimensionless)."""
    c33 = 1.0 / detC2
    if material.incompressible:
        return c33

    def w_of_c33(c):
        return material.energy(trC2 + c, jnp.sqrt(detC2 * c))

    dw = jax.grad(w_of_c33)
    d2w = jax.grad(dw)
    for _ in range(_NEWTON_ITERATIONS):
        c33 = c33 - dw(c33) / d2w(c33)
    return c33


def plane_stress_energy(material, trC2, detC2):
    """Reduced energy per unit reference volume (J/m^3) from the in-plane invariants."""
    c33 = thickness_stretch_squared(material, trC2, detC2)
    J = jnp.sqrt(detC2 * c33)
    if material.incompressible:
        J = jnp.ones_like(J)
    return material.energy(trC2 + c33, J)


def plane_stress_energy_C2(material, C2):
    """Reduced energy (J/m^3) for a (..., 2, 2) in-plane right Cauchy-Green tensor."""
    trC2 = C2[..., 0, 0] + C2[..., 1, 1]
    detC2 = C2[..., 0, 0] * C2[..., 1, 1] - C2[..., 0, 1] * C2[..., 1, 0]
    return plane_stress_energy(material, trC2, detC2)
