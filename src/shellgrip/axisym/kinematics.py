"""Pointwise Kirchhoff-Love shell energy, volume and pressure load (jax.numpy).

A point of a shell of revolution is described by the *surface jet* of its position in the
local cylindrical frame (e_r, e_phi, e_z) at phi = 0: the derivatives of the mid-surface
position ``x(S, phi)`` with respect to the meridian coordinate S (reference arc length, m)
and the circumferential angle phi (rad)::

    jet = (x, x_S, x_phi, x_SS, x_Sphi, x_phiphi)    six (3,) vectors, shape (6, 3)

Because the frame is orthonormal, the energy is computed from these components exactly as
from Cartesian ones, and because the shell (and the axisymmetric state) is invariant under
rotation about the axis, the same pointwise function serves every circumferential angle:
this is what makes the Fourier-harmonic second variation exact.

Energy: Kirchhoff-Love kinematics x(zeta) = x + zeta n through the reference thickness
zeta in [-h/2, h/2], reference X(zeta) = X + zeta N, in-plane right Cauchy-Green tensor
C2 = G(zeta)^-1 g(zeta) (curvilinear), condensed plane-stress material
(:func:`shellgrip.materials.plane_stress_energy`), Gauss-Legendre points through the
thickness, reference volume element sqrt(det G(zeta)) dzeta dS dphi.  The result is the
energy per unit (S, phi) parameter area, J/(m rad).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from shellgrip.materials import plane_stress_energy


def axisymmetric_jet(r, rs, rss, z, zs, zss):
    """Surface jet (6, 3) of an axisymmetric surface from its meridian (r(S), z(S)).

    x = (r, 0, z), x_S = (r', 0, z'), x_phi = (0, r, 0), x_SS = (r'', 0, z''),
    x_Sphi = (0, r', 0), x_phiphi = (-r, 0, 0) in the local frame (e_r, e_phi, e_z).
    """
    zero = jnp.zeros_like(r)
    return jnp.stack([
        jnp.stack([r, zero, z]),
        jnp.stack([rs, zero, zs]),
        jnp.stack([zero, r, zero]),
        jnp.stack([rss, zero, zss]),
        jnp.stack([zero, rs, zero]),
        jnp.stack([-r, zero, zero]),
    ])


def perturbation_jet(d):
    """Jet (6, 3) of a displacement u = a e_r + b e_phi + c e_z from its partials.

    ``d`` has shape (3, 6): rows a, b, c (m); columns the value and the partials
    (S, phi, SS, Sphi, phiphi).  The frame turns with phi (de_r/dphi = e_phi,
    de_phi/dphi = -e_r), which gives the extra terms below.
    """
    a, b, c = d[0], d[1], d[2]
    v, s, p, ss, sp, pp = range(6)
    return jnp.stack([
        jnp.stack([a[v], b[v], c[v]]),
        jnp.stack([a[s], b[s], c[s]]),
        jnp.stack([a[p] - b[v], a[v] + b[p], c[p]]),
        jnp.stack([a[ss], b[ss], c[ss]]),
        jnp.stack([a[sp] - b[s], a[s] + b[sp], c[sp]]),
        jnp.stack([a[pp] - 2.0 * b[p] - a[v], 2.0 * a[p] + b[pp] - b[v], c[pp]]),
    ])


def _normal_and_derivatives(jet):
    x1, x2, x11, x12, x22 = jet[1], jet[2], jet[3], jet[4], jet[5]
    m = jnp.cross(x1, x2)
    mn = jnp.sqrt(jnp.dot(m, m))
    n = m / mn
    m1 = jnp.cross(x11, x2) + jnp.cross(x1, x12)
    m2 = jnp.cross(x12, x2) + jnp.cross(x1, x22)
    n1 = (m1 - n * jnp.dot(n, m1)) / mn
    n2 = (m2 - n * jnp.dot(n, m2)) / mn
    return n, n1, n2


#: Poisson's ratio above which a compressible material is condensed as incompressible
INCOMPRESSIBLE_NU = 0.49


def condensed_energy(material, trC2, detC2):
    """Energy per unit reference volume (J/m^3) with the thickness stretch condensed.

    Incompressible materials, and nearly incompressible ones (nu > :data:`INCOMPRESSIBLE_NU`,
    such as the shell rubber with nu = 0.4998), use C33 = 1 / det C2 and W(I1, J = 1): an
    approximation for the latter, documented here, that changes the small-strain
    E / (1 - nu^2) by 0.05 % at nu = 0.4998 (it makes the sheet exactly incompressible) and
    keeps the JAX derivatives cheap.  Other compressible materials use the plane-stress
    condition S33 = 0 of :func:`shellgrip.materials.plane_stress_energy`.
    """
    if material.incompressible or material.nu > INCOMPRESSIBLE_NU:
        return material.energy(trC2 + 1.0 / detC2, 1.0)
    return plane_stress_energy(material, trC2, detC2)


def gauss_thickness(n_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre points and weights on [-1, 1] (n_points,)."""
    return np.polynomial.legendre.leggauss(int(n_points))


def thickness_metrics(jet, ref_jet, h, xi):
    """Current and reference metrics through the thickness.

    Returns (g, G), each (nz, 3): the components (g11, g12, g22) of the metric of the
    surface parallel to the mid-surface at zeta = h xi / 2, current and reference.
    """
    x1, x2 = jet[1], jet[2]
    X1, X2 = ref_jet[1], ref_jet[2]
    _, n1, n2 = _normal_and_derivatives(jet)
    _, N1, N2 = _normal_and_derivatives(ref_jet)
    zeta = 0.5 * h * jnp.asarray(xi)[:, None]  # (nz, 1): vectorised, a small XLA graph
    g1, g2 = x1 + zeta * n1, x2 + zeta * n2
    G1, G2 = X1 + zeta * N1, X2 + zeta * N2

    def dot(u, v):
        return jnp.sum(u * v, axis=-1)

    g = jnp.stack([dot(g1, g1), dot(g1, g2), dot(g2, g2)], -1)
    G = jnp.stack([dot(G1, G1), dot(G1, G2), dot(G2, G2)], -1)
    return g, G


def metric_energy(material, g, G):
    """Condensed energy per unit reference volume (J/m^3) from metric components (..., 3).

    tr C2 = G^ab g_ab and det C2 = det g / det G.
    """
    detG = G[..., 0] * G[..., 2] - G[..., 1] ** 2
    trC = (G[..., 2] * g[..., 0] - 2.0 * G[..., 1] * g[..., 1] + G[..., 0] * g[..., 2]) / detG
    detC = (g[..., 0] * g[..., 2] - g[..., 1] ** 2) / detG
    return condensed_energy(material, trC, detC)


def _volume_element(G):
    return jnp.sqrt(G[..., 0] * G[..., 2] - G[..., 1] ** 2)


def energy_density(jet, ref_jet, h, material, xi, w):
    """Strain energy per unit (S, phi) parameter area, J/(m rad).

    Args:
        jet, ref_jet: current and reference surface jets, (6, 3) each (m).
        h: reference thickness (m).
        material: a :class:`shellgrip.materials.Material` (static).
        xi, w: Gauss points and weights on [-1, 1] through the thickness (numpy, static).
    """
    g, G = thickness_metrics(jet, ref_jet, h, xi)
    W = metric_energy(material, g, G)
    return 0.5 * h * jnp.sum(jnp.asarray(w) * W * _volume_element(G))


def initial_stress_density(jet, ref_jet, dir_jet, h, material, xi, w):
    """Initial-stress energy density of the stresses of a linear pre-buckling state.

    The second Piola-Kirchhoff stress is S^ab = 2 dW/dg_ab (zero at the reference).  Its
    derivative S1 along the state change ``dir_jet`` (the jet of the pre-buckling
    displacement per unit load) weights half the current metric:
    (h/2) sum_q w_q dA_q (dW/dg_ab)_1 g_ab(jet).  The Hessian of this density in the
    perturbation is the classical initial-stress stiffness K_sigma per unit load (the
    second variation of the Green strain weighted by the linear pre-buckling stress).
    """
    def conj(j):
        g, G = thickness_metrics(j, ref_jet, h, xi)
        return jax.grad(lambda gg: jnp.sum(metric_energy(material, gg, G)))(g)

    _, s1 = jax.jvp(conj, (ref_jet,), (dir_jet,))
    g, G = thickness_metrics(jet, ref_jet, h, xi)
    return 0.5 * h * jnp.sum(jnp.asarray(w) * _volume_element(G) * jnp.sum(s1 * g, -1))


def volume_density(jet):
    """(1/3) x . (x_S x x_phi): enclosed-volume density per unit (S, phi) area (m^3/(m rad)).

    Integrated over a closed surface with outward x_S x x_phi it gives the enclosed volume
    (divergence theorem).
    """
    return jnp.dot(jet[0], jnp.cross(jet[1], jet[2])) / 3.0


def area_vector(jet):
    """x_S x x_phi (m^2/(m rad)): outward normal times the area element, (3,)."""
    return jnp.cross(jet[1], jet[2])


def follower_load_form(jet, d_test, d_trial):
    """Pointwise load stiffness of a unit follower pressure (1/(m rad) per Pa).

    The virtual work of an external pressure P acting on the current surface is
    -P int du . (x_S x x_phi); its linearisation gives the bilinear form
    k(du, Du) = du . (Du_S x x_phi + x_S x Du_phi), which is *not* symmetric on an open
    shell (the antisymmetric part is a boundary term at free edges).  ``d_test`` and
    ``d_trial`` are (3, 6) partial arrays as in :func:`perturbation_jet`.
    """
    dt = perturbation_jet(d_test)
    dr = perturbation_jet(d_trial)
    return jnp.dot(dt[0], jnp.cross(dr[1], jet[2]) + jnp.cross(jet[1], dr[2]))


def joint_dihedral_angle(v):
    """Dihedral angle (rad) between two shell branches along their joint circle.

    ``v`` (9,) = (x_S of the first branch, x_S of the second, x_phi), the meridian
    tangents of both branches and the circle's tangent at one point of the joint.  Each
    branch's normal is x_S x x_phi (normalised); the angle is measured about x_phi.  A
    rigid joint keeps it at its reference value; its second variation, times the joint
    moment, is the joint's part of the harmonic second variation
    (:meth:`shellgrip.axisym.model.AxisymModel.joint_harmonic_blocks`).
    """
    xs, xf, xp = v[0:3], v[3:6], v[6:9]
    ns = jnp.cross(xs, xp)
    nf = jnp.cross(xf, xp)
    ns = ns / jnp.linalg.norm(ns)
    nf = nf / jnp.linalg.norm(nf)
    e = xp / jnp.linalg.norm(xp)
    return jnp.arctan2(jnp.dot(jnp.cross(ns, nf), e), jnp.dot(ns, nf))
