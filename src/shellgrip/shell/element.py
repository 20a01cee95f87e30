"""The rotation-free Kirchhoff-Love triangle: one element-energy function.

Formulation (details and references in docs/shell-formulation.md):

* first fundamental form of a flat triangle, a = [e1.e1, e1.e2; e1.e2, e2.e2] with
  e1 = x1 - x0, e2 = x2 - x0 (constant-strain membrane);
* second fundamental form from mid-edge normals (Crouzeix-Raviart interpolation of the
  normal, Grinspun et al. 2006; per-edge angle DOFs and the tangent of the tilt as in
  Weischedel 2012 / libshell's MidedgeAngleTan):

      b_ab = sum_i tan(phi_i) (e_a . tau_i)(e_b . tau_i) / (l_i A),   tau_i = edge_i x n,

  phi_i = c_i psi_i + sigma_i theta_i, where psi_i is the signed angle between the
  triangle normal and the normal across edge i (the neighbour's normal for an interior
  edge, weight c = 1/2; a prescribed direction for a clamped edge, c = 1; the mirror
  image for a symmetry edge, c = 1/2; none for a free edge, c = 0) and theta_i is the
  edge's angle DOF (sign sigma_i = +-1 by the edge's orientation in this triangle);
* energy = A0 * sum_k w_k W(tr(G^-1 g), det g / det G) at thickness points zeta_k with
  g = a + 2 zeta b (+ zeta^2 b a^-1 b), G = A + 2 zeta B (+ zeta^2 B A^-1 B).

Element DOF layout (21 values): the coordinates (m) of the triangle's vertices v0, v1,
v2, then of the three vertices across its edges o0, o1, o2 (edge i is opposite v_i), then
the three edge angles (rad).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from shellgrip.shell.material import shell_energy_density


def _cross(a, b):
    """Row-wise cross product of (..., 3) arrays (cheaper to compile than jnp.cross)."""
    return jnp.stack(
        [a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
         a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
         a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def _edges_and_tilts(x6, th3, slot):
    """Face quantities and the three edge tilts phi (rad) of one element (see
    :func:`fundamental_forms`; ``phi0`` is not applied here)."""
    v = x6[:3]
    e1, e2 = v[1] - v[0], v[2] - v[0]
    cr = _cross(e1, e2)
    two_area = jnp.sqrt(cr @ cr)
    n = cr / two_area
    # the three edges at once: edge i runs from v[i+1] to v[i+2]
    p = v[jnp.array([1, 2, 0])]
    q = v[jnp.array([2, 0, 1])]
    edge = q - p
    length = jnp.sqrt(jnp.sum(edge * edge, axis=1))
    cn = _cross(p - q, x6[3:] - q)
    n_neigh = cn / jnp.sqrt(jnp.sum(cn * cn, axis=1))[:, None]
    n_bdry = jnp.einsum("ijk,k->ij", slot["M"], n) + slot["v"]
    n_other = jnp.where(slot["interior"][:, None], n_neigh, n_bdry)
    nn = jnp.broadcast_to(n, (3, 3))
    sin_part = jnp.sum(_cross(nn, n_other) * edge, axis=1) / length
    psi = jnp.arctan2(sin_part, n_other @ n)
    phi = slot["c"] * psi + slot["sigma"] * th3
    return e1, e2, nn, edge, length, 0.5 * two_area, phi


def edge_tilts(x6, th3, slot):
    """(3,) tilt phi_i (rad) of the mid-edge normals from the face normal, before any rest
    tilt ``phi0`` is subtracted."""
    return _edges_and_tilts(x6, th3, slot)[-1]


def fundamental_forms(x6, th3, slot):
    """First and second fundamental forms (2, 2) of one element and its area.

    Args:
        x6: (6, 3) coordinates of v0, v1, v2, o0, o1, o2 (m).
        th3: (3,) edge angles (rad).
        slot: dict of per-edge data: ``interior`` (3,) bool, ``c`` (3,), ``sigma`` (3,),
            ``M`` (3, 3, 3) and ``v`` (3, 3): the normal across a boundary edge is
            ``M @ n + v``; optional ``phi0`` (3,) (rad), a rest tilt subtracted from the
            edge tilt (rigid joints with a rest fold, :mod:`shellgrip.shell.gripper`).
    """
    e1, e2, nn, edge, length, area, phi = _edges_and_tilts(x6, th3, slot)
    a = jnp.array([[e1 @ e1, e1 @ e2], [e1 @ e2, e2 @ e2]])
    if "phi0" in slot:
        # a joint with a rest fold (the gripper's crease): the tilt is measured from the
        # rest tilt of the shared mid-edge normal, i.e. from each side's own rest normal
        phi = phi - slot["phi0"]
    tau = _cross(edge, nn)
    w = jnp.stack([tau @ e1, tau @ e2], axis=1)
    coef = jnp.tan(phi) / (length * area)
    b = jnp.einsum("i,ia,ib->ab", coef, w, w)
    return a, b, area


def _inv2(m):
    det = m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]
    return jnp.array([[m[1, 1], -m[0, 1]], [-m[1, 0], m[0, 0]]]) / det, det


def thickness_rule(n_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre points and weights on [-1/2, 1/2] (multiply by h)."""
    z, w = np.polynomial.legendre.leggauss(n_points)
    return 0.5 * z, 0.5 * w


def forms_vector(q, slot):
    """The six independent components (a11, a12, a22, b11, b12, b22) from a 21-vector."""
    a, b, _ = fundamental_forms(q[:18].reshape(6, 3), q[18:], slot)
    return jnp.array([a[0, 0], a[0, 1], a[1, 1], b[0, 0], 0.5 * (b[0, 1] + b[1, 0]), b[1, 1]])


@functools.lru_cache(maxsize=1)
def _hessian_compression() -> tuple[np.ndarray, np.ndarray]:
    """(T (13, 21) directions, SRC (21, 21) gather map) of
    :func:`forms_hessian_contracted`: entry (i, j) of the Hessian is entry SRC[i, j] of
    the flattened (13, 21) products H T^T (13 * 21 for a structural zero)."""
    T = np.zeros((13, 21))
    T[np.arange(9), np.arange(9)] = 1.0  # the triangle's own vertices, one by one
    for c in range(3):  # coordinate c of the three opposite vertices together
        T[9 + c, [9 + c, 12 + c, 15 + c]] = 1.0
    T[12, 18:21] = 1.0  # the three edge angles together
    zero = 13 * 21

    def edge(i):  # the edge an opposite-vertex or angle DOF belongs to
        return (i - 9) // 3 if i < 18 else i - 18

    src = np.full((21, 21), zero, np.int64)
    for i in range(21):
        for j in range(21):
            if j < 9:  # column j: the product along e_j
                src[i, j] = j * 21 + i
            elif i < 9:  # row i of a vertex DOF: column i, by symmetry
                src[i, j] = i * 21 + j
            elif edge(i) == edge(j):  # alone in the shared product of column j
                src[i, j] = ((9 + (j - 9) % 3) if j < 18 else 12) * 21 + i
    return T, src


def forms_hessian_contracted(q, lam, slot):
    """d^2 (lam . k(q)) / dq^2 (21, 21) of the six form components :func:`forms_vector`
    contracted with ``lam`` (6,), from 13 Hessian-vector products instead of 21.

    The forms are a sum of a face part and one term per edge: a depends on the
    triangle's vertices only, and b on them and, through edge i's term alone, on the
    opposite vertex o_i and the angle theta_i.  So the Hessian has no (o_i, o_j),
    (o_i, theta_j) or (theta_i, theta_j) entries for i != j, and the directions of o_0,
    o_1 and o_2 (one coordinate at a time) and of theta_0..theta_2 can share one product
    each (a symmetric compression of the sparse Hessian, as in Curtis, Powell & Reid
    1974 / Coleman & More 1984): 9 vertex directions + 3 + 1.  Every other-edge entry
    that a shared product mixes is a structural zero, and the vertex rows are read from
    the vertex columns by symmetry, so the result is the exact Hessian (the same to
    rounding as ``jax.hessian``; tests/shell/test_element.py), about 1.6x cheaper.
    """
    T, src = _hessian_compression()
    g = jax.grad(lambda qq: lam @ forms_vector(qq, slot))
    hv = jax.vmap(lambda t: jax.jvp(g, (q,), (t,))[1])(jnp.asarray(T))
    flat = jnp.concatenate([hv.ravel(), jnp.zeros(1, hv.dtype)])
    return flat[jnp.asarray(src)]


def element_hessian(density):
    """``hess(q, ref) -> (21, 21)``: the Hessian of ``density(forms_vector(q), ref)`` for
    one element, chained through the six form components k(q):
    H = J^T W_kk J + d^2 (W_k . k) / dq^2 with W_k frozen, the second term (most of the
    cost) by :func:`forms_hessian_contracted`.  Shared by ShellModel's kernels and the
    gripper's (:func:`shellgrip.shell.gripper.batched_kernels`)."""
    w_k, w_kk, k_q = jax.grad(density), jax.hessian(density), jax.jacfwd(forms_vector)

    def hess(q, ref):
        k = forms_vector(q, ref["slot"])
        J = k_q(q, ref["slot"])
        return J.T @ w_kk(k, ref) @ J + forms_hessian_contracted(q, w_k(k, ref), ref["slot"])

    return hess


def element_material_stiffness(density):
    """``km(q, ref) -> (21, 21)``: the material part J^T W_kk J of :func:`element_hessian`,
    without the stress term d^2 (W_k . k) / dq^2.  At a stress-free state (W_k = 0: the
    rest state, whose forms are the rest forms) it is the whole Hessian, at a fraction of
    its cost, since the stress term is nearly all of it (linear buckling's K0)."""
    w_kk, k_q = jax.hessian(density), jax.jacfwd(forms_vector)

    def km(q, ref):
        k = forms_vector(q, ref["slot"])
        J = k_q(q, ref["slot"])
        return J.T @ w_kk(k, ref) @ J

    return km


def element_initial_stress(density):
    """``ks(q, dq, ref) -> (21, 21)``: the classical initial-stress stiffness of one element
    at ``q`` for the stress increment of the displacement increment ``dq``,

        K_sigma = d^2 (S1 . k(q)) / dq^2,   S1 = W_kk(k(q)) (dk/dq dq),

    the Hessian of the six form components k weighted by the change S1 of their conjugate
    stresses W_k along ``dq``, with S1 held fixed.  It is the part of d/ds H(q + s dq) that
    the initial stress makes; the rest of that derivative (the change of dk/dq along dq,
    the initial-displacement terms, and of W_kk, the material's third derivative) is left
    out, as in classical linear buckling (Brush & Almroth; the axisymmetric solver's
    ``initial_stress_density``; CalculiX's *BUCKLE).  One call costs about one element
    Hessian (the contracted form Hessian of :func:`forms_hessian_contracted`)."""
    w_kk, k_q = jax.hessian(density), jax.jacfwd(forms_vector)

    def ks(q, dq, ref):
        k = forms_vector(q, ref["slot"])
        s1 = w_kk(k, ref) @ (k_q(q, ref["slot"]) @ dq)
        return forms_hessian_contracted(q, s1, ref["slot"])

    return ks


def make_density(material, n_thickness: int = 3, third_form: bool = False,
                 shifter: bool = False):
    """Build ``density(k, ref) -> J`` of the six form components ``k`` (pure JAX).

    ``ref`` holds the rest state of the element: ``A`` and ``B`` (2, 2) rest forms, ``area``
    (m^2) and ``h`` thickness (m).  By default the density is integrated over the reference
    mid-surface area (no shifter), the standard Koiter-type thin-shell approximation; its
    error is O(h/R) in the bending stiffness of curved shells.  ``shifter``: weight each
    thickness point by the reference volume element sqrt(det G(zeta) / det A) of the
    parallel surface instead; with ``third_form`` as well this is the shell-space
    kinematics of the axisymmetric solver (``shellgrip.axisym.kinematics``: g_a = x_a +
    zeta n_a, volume element sqrt(det G)), so the two solvers then discretise the same
    energy (session 21).
    """
    zq, wq = thickness_rule(n_thickness)

    def density(k, ref):
        a = jnp.array([[k[0], k[1]], [k[1], k[2]]])
        b = jnp.array([[k[3], k[4]], [k[4], k[5]]])
        A, B, h = ref["A"], ref["B"], ref["h"]
        detA = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0] if shifter else None
        if third_form:
            ainv, _ = _inv2(a)
            Ainv, _ = _inv2(A)
            c, C = b @ ainv @ b, B @ Ainv @ B
        total = 0.0
        for zk, wk in zip(zq, wq, strict=True):
            zeta = zk * h
            g = a + 2.0 * zeta * b
            G = A + 2.0 * zeta * B
            if third_form:
                g = g + zeta * zeta * c
                G = G + zeta * zeta * C
            Ginv, detG = _inv2(G)
            detg = g[0, 0] * g[1, 1] - g[0, 1] * g[1, 0]
            trC = jnp.sum(Ginv * g.T)
            # the parallel surface's reference area per mid-surface area (shifter)
            vol = jnp.sqrt(detG / detA) if shifter else 1.0
            total = total + wk * vol * shell_energy_density(material, trC, detg / detG,
                                                            ref.get("nu"))
        return ref["area"] * h * total

    return density


def make_element_energy(material, n_thickness: int = 3, third_form: bool = False,
                        shifter: bool = False):
    """``energy(q, ref) -> J`` of one element from its 21-vector ``q`` (for tests)."""
    density = make_density(material, n_thickness, third_form, shifter)

    def energy(q, ref):
        return density(forms_vector(q, ref["slot"]), ref)

    return energy


def unit_modulus(material):
    """(material with unit modulus, the modulus factor): energies are linear in G (or E).

    Compiling with the unit-modulus material keeps the compiled kernels independent of
    the modulus, so the persistent compilation cache serves every stiffness.
    """
    from dataclasses import fields, replace

    from shellgrip.shell.material import KirchhoffPlaneStress

    if isinstance(material, KirchhoffPlaneStress):
        # nu travels as data (ref["nu"]): one compiled kernel for every E and nu
        return KirchhoffPlaneStress(1.0, 0.0), float(material.E)
    names = {f.name for f in fields(material)}
    for name in ("G", "E"):
        if name in names:
            return replace(material, **{name: 1.0}), float(getattr(material, name))
    return material, 1.0


def _scaled_kernel(name: str, key: str, f, scale: float):
    """The process's shared compiled, element-vmapped ``f`` (:func:`shellgrip.kernelcache.
    shared_kernel` under ``shell-<name>`` and ``key``), times the modulus ``scale``: the
    modulus multiplies outside the compiled code, so it is not baked into it."""
    from shellgrip.kernelcache import shared_kernel

    jf = shared_kernel(f"shell-{name}", key, jax.jit(jax.vmap(f)))

    def run(*args):
        return scale * jf(*args)

    return run


def _kernel_key(unit, n_thickness: int, third_form: bool, shifter: bool) -> str:
    """The compiled kernels' cache key of a unit-modulus material and thickness rule
    ("|shifter" only with it, so the Koiter kernels keep the keys they always had)."""
    key = f"{type(unit).__qualname__}|{unit!r}|n={n_thickness}|third={third_form}"
    return key + "|shifter" if shifter else key


@functools.lru_cache(maxsize=16)
def make_batched(material, n_thickness: int = 3, third_form: bool = False,
                 shifter: bool = False):
    """JIT-compiled, element-vmapped energy, gradient, Hessian and rest forms.

    Each takes ``Q`` (m, 21) element DOF vectors (coordinates then edge angles) and the
    batched ``ref`` and returns (m,), (m, 21) and (m, 21, 21).  The derivatives are
    chained by hand through the six form components, k(q) -> W(k), which keeps the
    compiled programs small (the Hessian by :func:`element_hessian`).
    """
    unit, scale = unit_modulus(material)
    density = make_density(unit, n_thickness, third_form, shifter)
    w_k = jax.grad(density)
    k_q = jax.jacfwd(forms_vector)

    def one_energy(q, ref):
        return density(forms_vector(q, ref["slot"]), ref)

    def one_grad(q, ref):
        k = forms_vector(q, ref["slot"])
        return w_k(k, ref) @ k_q(q, ref["slot"])

    key = _kernel_key(unit, n_thickness, third_form, shifter)
    energy = _scaled_kernel("one_energy", key, one_energy, scale)
    grad = _scaled_kernel("one_grad", key, one_grad, scale)
    hess = _scaled_kernel("one_hess", key, element_hessian(density), scale)
    forms = jax.jit(jax.vmap(lambda q, slot: fundamental_forms(q[:18].reshape(6, 3), q[18:], slot)))
    return energy, grad, hess, forms


@functools.lru_cache(maxsize=16)
def make_material_stiffness_kernel(material, n_thickness: int = 3, third_form: bool = False,
                                   shifter: bool = False):
    """JIT-compiled, element-vmapped :func:`element_material_stiffness`: ``(Q (m, 21),
    ref) -> (m, 21, 21)``, with the modulus outside the compiled code as in
    :func:`make_batched`."""
    unit, scale = unit_modulus(material)
    density = make_density(unit, n_thickness, third_form, shifter)
    return _scaled_kernel("one_kmat", _kernel_key(unit, n_thickness, third_form, shifter),
                          element_material_stiffness(density), scale)


@functools.lru_cache(maxsize=16)
def make_initial_stress_kernel(material, n_thickness: int = 3, third_form: bool = False,
                               shifter: bool = False):
    """JIT-compiled, element-vmapped :func:`element_initial_stress`: ``(Q (m, 21), dQ (m,
    21), ref) -> (m, 21, 21)``, with the modulus outside the compiled code as in
    :func:`make_batched`."""
    unit, scale = unit_modulus(material)
    density = make_density(unit, n_thickness, third_form, shifter)
    return _scaled_kernel("one_ksigma", _kernel_key(unit, n_thickness, third_form, shifter),
                          element_initial_stress(density), scale)
