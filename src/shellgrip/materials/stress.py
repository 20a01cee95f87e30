"""Stresses and tangents of a material, by autodiff of its energy.

Convention: ``C`` is a (3, 3) right Cauchy-Green tensor, ``F`` a (3, 3) deformation
gradient; stresses in Pa.  For incompressible materials the returned stress is the
constitutive part only: the hydrostatic pressure is fixed by boundary conditions, e.g.
``cauchy_stress(mat, F, free_direction=2)`` sets sigma_22 = 0.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from shellgrip.jaxconfig import ensure_x64


def energy_C(material, C):
    """W(C) in J/m^3 for a (..., 3, 3) right Cauchy-Green tensor.

    Only the symmetric part of C is used, so derivatives with respect to C have the minor
    symmetries of a stress and an elasticity tensor.
    """
    C = 0.5 * (C + jnp.swapaxes(C, -1, -2))
    I1 = jnp.trace(C, axis1=-2, axis2=-1)
    J = jnp.sqrt(jnp.linalg.det(C))
    return material.energy(I1, J)


@functools.lru_cache(maxsize=64)
def _derivatives(material):
    """JIT-compiled dW/dC and d2W/dCdC of one material (materials are hashable values)."""
    w = functools.partial(energy_C, material)
    return jax.jit(jax.grad(w)), jax.jit(jax.hessian(w))


def pk2_stress(material, C):
    """Second Piola-Kirchhoff stress S = 2 dW/dC, (3, 3) in Pa."""
    ensure_x64()
    C = jnp.asarray(C, dtype=jnp.float64)
    return 2.0 * _derivatives(material)[0](C)


def tangent_C(material, C):
    """Material tangent 4 d^2W/dC dC, (3, 3, 3, 3) in Pa."""
    ensure_x64()
    C = jnp.asarray(C, dtype=jnp.float64)
    return 4.0 * _derivatives(material)[1](C)


def cauchy_stress(material, F, free_direction: int | None = None):
    """Cauchy stress sigma = F S F^T / J (Pa).

    For incompressible materials pass ``free_direction`` (0, 1 or 2): the Lagrange
    pressure is chosen so that the normal stress in that direction vanishes.
    """
    ensure_x64()
    F = jnp.asarray(F, dtype=jnp.float64)
    C = F.T @ F
    J = jnp.linalg.det(F)
    sigma = F @ pk2_stress(material, C) @ F.T / J
    if material.incompressible:
        if free_direction is None:
            raise ValueError("incompressible material: give free_direction to fix the pressure")
        sigma = sigma - sigma[free_direction, free_direction] * jnp.eye(3)
    return sigma
