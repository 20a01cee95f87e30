"""Thin-shell (plane-stress) reduction of a 3D material.

In a thin shell the normal stress vanishes.  Given the in-plane right Cauchy-Green
tensor ``C2`` (a 2x2 tensor in an orthonormal reference frame, or equivalently its
invariants ``tr C2`` and ``det C2``), the thickness stretch lambda3 follows from

* incompressible materials: lambda3^2 = C33 = 1 / det C2 (J = 1), exactly;
* compressible materials: dW/dC33 = 0 (S33 = 0), solved by Newton iterations started from
  the incompressible guess (6 iterations reach round-off for nu >= 0.3 at any stretch of
  practical size).  Derivatives of C33 come from the implicit function theorem through a
  ``jax.custom_jvp`` rule, not from differentiating the iterations, so gradients and
  Hessians of the reduced energy compile small and are exact at the converged state.

The reduced energy w(C2) = W(I1 = tr C2 + C33, J = sqrt(det C2 C33)) is the energy per
unit *reference* volume.  Both shell solvers integrate it through the thickness.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

_NEWTON_ITERATIONS = 6


def _dW_dc33(material, c33, trC2, detC2):
    """dW/dC33 at fixed in-plane invariants (zero at the plane-stress state)."""
    return jax.grad(lambda c: material.energy(trC2 + c, jnp.sqrt(detC2 * c)))(c33)


@functools.partial(jax.custom_jvp, nondiff_argnums=(0,))
def _c33_plane_stress(material, trC2, detC2):
    # Newton on dW/dC33 = 0 from the incompressible guess; not differentiated through
    # (the derivative comes from the implicit-function rule below)
    dw = jnp.vectorize(lambda c, a, b: _dW_dc33(material, c, a, b))
    d2w = jnp.vectorize(jax.grad(lambda c, a, b: _dW_dc33(material, c, a, b)))
    c33 = 1.0 / detC2
    for _ in range(_NEWTON_ITERATIONS):
        c33 = c33 - dw(c33, trC2, detC2) / d2w(c33, trC2, detC2)
    return c33


@_c33_plane_stress.defjvp
def _c33_plane_stress_jvp(material, primals, tangents):
    # implicit function theorem on F(c33, tr, det) = dW/dC33 = 0:
    # dc33 = -(F_tr dtr + F_det ddet) / F_c33; written in JAX ops, so it differentiates again
    trC2, detC2 = primals
    dtr, ddet = tangents
    c33 = _c33_plane_stress(material, trC2, detC2)

    def F(c, a, b):
        return _dW_dc33(material, c, a, b)

    Fc, Fa, Fb = (jnp.vectorize(jax.grad(F, argnums=k))(c33, trC2, detC2) for k in range(3))
    return c33, -(Fa * dtr + Fb * ddet) / Fc


def thickness_stretch_squared(material, trC2, detC2):
    """C33 = lambda3^2 that makes the normal stress vanish (dimensionless)."""
    if material.incompressible:
        return 1.0 / detC2
    trC2, detC2 = jnp.broadcast_arrays(jnp.asarray(trC2, float), jnp.asarray(detC2, float))
    return _c33_plane_stress(material, trC2, detC2)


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
