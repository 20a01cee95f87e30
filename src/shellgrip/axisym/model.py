"""Energy, volume, loads and Fourier-harmonic second variations on a meridian mesh.

:class:`AxisymModel` binds a :class:`~shellgrip.axisym.mesh.MeridianMesh` to jitted JAX
kernels.  The axisymmetric state is the global vector ``q`` (layout ``(a, c, eps, beta)``
per node, :meth:`MeridianMesh.dof_map` with n = None); every harmonic problem has its own
vector (layout ``(a, b, c, eps, beta, gamma)`` per node, one numbering per n).

Harmonic second variation (the heart of the method): a perturbation of wave number n,
u = A(S) cos(n phi) e_r + B(S) sin(n phi) e_phi + C(S) cos(n phi) e_z, has a pointwise jet
J(S, phi) = cos(n phi) Jc(S) + sin(n phi) Js(S), linear in the meridian DOFs.  The
second variation of the full 3D shell energy density is a quadratic form Q(S) in J that,
by the rotational symmetry of the axisymmetric state, does not depend on phi in the local
frame; hence the exact circumferential integral

    int_0^2pi J^T Q J dphi = pi (Jc^T Q Jc + Js^T Q Js)       (n >= 1; 2 pi Jc^T Q Jc for n = 0)

(the same result as the trapezoid rule on M >= 2n + 1 points).  Q is the JAX Hessian of
:func:`shellgrip.axisym.kinematics.energy_density` with respect to the 18 jet entries.

Units: energies in J, stiffness matrices in J per DOF unit squared, volumes in m^3,
pressure loads per Pa.
"""

from __future__ import annotations

import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from shellgrip.axisym import kinematics as kin
from shellgrip.axisym._jit import bucket, enable_compile_cache, pad_rows
from shellgrip.axisym.mesh import MERIDIAN_GAUSS, MeridianMesh
from shellgrip.jaxconfig import ensure_x64

#: Gauss points through the thickness (the issue asks for 3 to 5; 3 integrates the
#: small-strain energy exactly)
THICKNESS_GAUSS = 3

TWO_PI = 2.0 * math.pi

#: DOF numberings by mesh structure (see :func:`_dof_map`)
_DOF_MAPS: dict = {}


def _dof_map(mesh: MeridianMesh, n):
    """``mesh.dof_map(n)``, memoised: the numbering depends only on the mesh's structure
    (node counts, kinds, ends, joints), so every mesh of the same structure shares it (a
    dome study builds one model per design).  The arrays are read-only."""
    key = (tuple((b.n_nodes, b.kind, b.start, b.end) for b in mesh.branches), mesh.joints, n)
    if key not in _DOF_MAPS:
        index, sign, count = mesh.dof_map(n)
        index.flags.writeable = False
        sign.flags.writeable = False
        _DOF_MAPS[key] = (index, sign, count)
    return _DOF_MAPS[key]


# --------------------------------------------------------------------------- element data

def _hermite(xi: np.ndarray, L: float):
    """Cubic Hermite values, d/dS and d2/dS2 at xi in [0, 1] for element length L.

    Returns three (len(xi), 4) arrays acting on (f0, f0', f1, f1') with f' = df/dS.
    """
    x = np.asarray(xi)
    H = np.stack([1 - 3 * x**2 + 2 * x**3, x - 2 * x**2 + x**3, 3 * x**2 - 2 * x**3,
                  -(x**2) + x**3], -1)
    dH = np.stack([-6 * x + 6 * x**2, 1 - 4 * x + 3 * x**2, 6 * x - 6 * x**2,
                   -2 * x + 3 * x**2], -1)
    d2H = np.stack([-6 + 12 * x, -4 + 6 * x, 6 - 12 * x, -2 + 6 * x], -1)
    scale = np.array([1.0, L, 1.0, L])
    return H * scale, dH * scale / L, d2H * scale / L**2


class _BranchData:
    """Precomputed arrays of one branch (numpy; shapes in comments)."""

    def __init__(self, branch, node_offset: int):
        self.branch = branch
        S = branch.nodes
        ne = branch.n_elements
        gx, gw = np.polynomial.legendre.leggauss(MERIDIAN_GAUSS)
        xi = 0.5 * (gx + 1.0)
        L = np.diff(S)
        # _hermite for all elements at once: the unit-length shapes scaled per element
        H1, dH1, d2H1 = _hermite(xi, 1.0)
        scale = np.stack([np.ones(ne), L, np.ones(ne), L], -1)[:, None, :]  # (ne, 1, 4)
        Lc = L[:, None, None]
        self.N = np.stack([H1[None] * scale, dH1[None] * scale / Lc,
                           d2H1[None] * scale / Lc**2], axis=2)  # (ne, ng, 3, 4)
        self.w = 0.5 * gw[None, :] * L[:, None]  # (ne, ng) weights in S (m)
        # isoparametric reference: the Hermite interpolant of the exact nodal positions and
        # unit tangents (O(L^4) from the exact curve), so that q = 0 is exactly strain-free
        Xn_, Tn_, _ = branch.geometry(S)
        e = np.arange(ne)
        Hr = np.stack([Xn_[e, 0], Tn_[e, 0], Xn_[e + 1, 0], Tn_[e + 1, 0]], -1)
        Hz = np.stack([Xn_[e, 1], Tn_[e, 1], Xn_[e + 1, 1], Tn_[e + 1, 1]], -1)
        self.ref_jet = _axisym_jet_np(np.einsum("egdk,ek->egd", self.N, Hr),
                                      np.einsum("egdk,ek->egd", self.N, Hz))
        Xn, Tn, _ = branch.geometry(S)
        self.Xn = Xn  # (n_nodes, 2)
        self.t0 = Tn
        self.n0 = np.stack([-Tn[:, 1], Tn[:, 0]], -1)
        local = np.arange(ne)
        self.elem_nodes = node_offset + np.stack([local, local + 1], -1)  # (ne, 2) global
        self.L = L
        e2 = np.stack([local, local + 1], -1)
        # per element, per node (ne, 2, 2): X, t0, n0
        self.eX = Xn[e2]
        self.et0 = self.t0[e2]
        self.en0 = self.n0[e2]
        self.h = float(branch.h)
        self.material = branch.material


# --------------------------------------------------------------------------- JAX kernels
# Only pointwise kernels are compiled: the energy density, the volume density and the
# follower-load form with their derivatives w.r.t. the 18 jet partials.  Everything along
# the meridian (Hermite interpolation, node maps, assembly) is linear algebra in numpy.
# This keeps the XLA graphs small: compile times of seconds, not minutes.

def _point_energy(jet, ref_jet, h, material, nxi):
    """(W, dW/dd (18,), d2W/dd2 (18, 18)) of the energy density at a point."""
    xi, wx = kin.gauss_thickness(nxi)

    def f(d):
        return kin.energy_density(jet + kin.perturbation_jet(d.reshape(3, 6)), ref_jet, h,
                                  material, xi, wx)

    def value_and_grad(d):
        v, g = jax.value_and_grad(f)(d)
        return g, (v, g)

    # one trace for value, gradient and Hessian (forward over reverse)
    H, (v, g) = jax.jacfwd(value_and_grad, has_aux=True)(jnp.zeros(18))
    return v, g, H


@partial(jax.jit, static_argnames=("material", "nxi"))
def _points_energy_jit(jets, ref_jets, h, material, nxi):
    return jax.vmap(partial(_point_energy, h=h, material=material, nxi=nxi))(jets, ref_jets)


def _points_energy(jets, ref_jets, h, material, nxi):
    """(W (k,), grad (k, 18), Hessian (k, 18, 18)) at k points (numpy in, numpy out)."""
    k = jets.shape[0]
    size = bucket(k)
    out = _points_energy_jit(jnp.asarray(pad_rows(np.asarray(jets), size)),
                             jnp.asarray(pad_rows(np.asarray(ref_jets), size)),
                             float(h), material, nxi)
    return tuple(np.asarray(v)[:k] for v in out)


def _point_Ksigma(ref_jet, dir_jet, h, material, nxi):
    xi, wx = kin.gauss_thickness(nxi)

    def f(d):
        return kin.initial_stress_density(ref_jet + kin.perturbation_jet(d.reshape(3, 6)),
                                          ref_jet, dir_jet, h, material, xi, wx)

    return jax.hessian(f)(jnp.zeros(18))


@partial(jax.jit, static_argnames=("material", "nxi"))
def _points_Ksigma_jit(ref_jets, dir_jets, h, material, nxi):
    return jax.vmap(partial(_point_Ksigma, h=h, material=material, nxi=nxi))(ref_jets, dir_jets)


def _points_Ksigma(ref_jets, dir_jets, h, material, nxi):
    """Initial-stress Hessians (k, 18, 18) at k reference points for state change dir_jets."""
    k = ref_jets.shape[0]
    size = bucket(k)
    out = _points_Ksigma_jit(jnp.asarray(pad_rows(np.asarray(ref_jets), size)),
                             jnp.asarray(pad_rows(np.asarray(dir_jets), size)), float(h),
                             material, nxi)
    return np.asarray(out)[:k]


def _point_volume(jet):
    def f(d):
        return kin.volume_density(jet + kin.perturbation_jet(d.reshape(3, 6)))

    d0 = jnp.zeros(18)
    return f(d0), jax.grad(f)(d0), jax.hessian(f)(d0)


def _point_Kp(jet):
    def f(dt, dr):
        return kin.follower_load_form(jet, dt.reshape(3, 6), dr.reshape(3, 6))

    return jax.jacfwd(jax.grad(f, 0), 1)(jnp.zeros(18), jnp.zeros(18))


@jax.jit
def _points_volume_and_load_jit(jets):
    V, gV, HV = jax.vmap(_point_volume)(jets)
    return V, gV, HV, jax.vmap(_point_Kp)(jets), jax.vmap(kin.area_vector)(jets)


def _points_volume_and_load(jets):
    """(V, grad V, Hess V, Kp, area vector) at k points (numpy in, numpy out)."""
    k = jets.shape[0]
    out = _points_volume_and_load_jit(jnp.asarray(pad_rows(np.asarray(jets), bucket(k))))
    return tuple(np.asarray(v)[:k] for v in out)


_joint_angle_grad = jax.jit(jax.grad(kin.joint_dihedral_angle))
_joint_angle_hess = jax.jit(jax.hessian(kin.joint_dihedral_angle))


# --------------------------------------------------------------------------- harmonic maps

def harmonic_jet_maps(N: np.ndarray, n: int):
    """Maps from element Hermite DOFs to the jet partials, cos and sin parts.

    Args:
        N: (..., 3, 4) Hermite values / d/dS / d2/dS2 at Gauss points.
        n: wave number.

    Returns:
        Bc, Bs: (..., 18, 12) with the 18 partials ordered (a, b, c) x (value, S, phi, SS,
        Sphi, phiphi) and the 12 element DOFs ordered (a, b, c) x (f0, f0', f1, f1').
    """
    N0, N1, N2 = N[..., 0, :], N[..., 1, :], N[..., 2, :]
    shape = N.shape[:-2] + (18, 12)
    Bc = np.zeros(shape)
    Bs = np.zeros(shape)
    V, S_, P, SS, SP, PP = range(6)
    for comp in range(3):
        row, col = comp * 6, slice(comp * 4, comp * 4 + 4)
        if n == 0:
            Bc[..., row + V, col] = N0
            Bc[..., row + S_, col] = N1
            Bc[..., row + SS, col] = N2
            continue
        # a, c ~ cos(n phi); b ~ sin(n phi)
        main, other = (Bc, Bs) if comp != 1 else (Bs, Bc)
        sgn = -1.0 if comp != 1 else 1.0  # d/dphi cos = -n sin, d/dphi sin = n cos
        main[..., row + V, col] = N0
        main[..., row + S_, col] = N1
        main[..., row + SS, col] = N2
        main[..., row + PP, col] = -(n**2) * N0
        other[..., row + P, col] = sgn * n * N0
        other[..., row + SP, col] = sgn * n * N1
    return Bc, Bs


def harmonic_jet_coefficients(N: np.ndarray):
    """The jet maps of :func:`harmonic_jet_maps` for n >= 1 as polynomials in n.

    Bc(n) = Cc[0] + n Cc[1] + n^2 Cc[2] and Bs(n) likewise (the phi-derivatives bring one
    factor n each), so that every harmonic's matrix is a polynomial of degree 4 in n whose
    five coefficient matrices are assembled once for all n.

    Returns:
        Cc, Cs: (3, ..., 18, 12) each.
    """
    N0, N1, N2 = N[..., 0, :], N[..., 1, :], N[..., 2, :]
    shape = (3,) + N.shape[:-2] + (18, 12)
    Cc = np.zeros(shape)
    Cs = np.zeros(shape)
    V, S_, P, SS, SP, PP = range(6)
    for comp in range(3):
        row, col = comp * 6, slice(comp * 4, comp * 4 + 4)
        main, other = (Cc, Cs) if comp != 1 else (Cs, Cc)
        sgn = -1.0 if comp != 1 else 1.0
        main[0, ..., row + V, col] = N0
        main[0, ..., row + S_, col] = N1
        main[0, ..., row + SS, col] = N2
        main[2, ..., row + PP, col] = -N0
        other[1, ..., row + P, col] = sgn * N0
        other[1, ..., row + SP, col] = sgn * N1
    return Cc, Cs


def _node_frames(bd: _BranchData, qn: np.ndarray):
    """Current unit tangent, unit normal (n_nodes, 2) and stretch (n_nodes,) at nodes."""
    eps, beta = qn[:, 2], qn[:, 3]
    cb, sb = np.cos(beta)[:, None], np.sin(beta)[:, None]
    t = cb * bd.t0 + sb * bd.n0
    nrm = -sb * bd.t0 + cb * bd.n0
    return t, nrm, 1.0 + eps


def _element_transform(t, nrm, lam, e2):
    """(ne, 12, 12): element Hermite DOFs from the two nodes' harmonic DOFs."""
    ne = e2.shape[0]
    T = np.zeros((ne, 12, 12))
    for j in range(2):
        nd = e2[:, j]
        base = 6 * j
        T[:, 0 + 2 * j, base + 0] = 1.0
        T[:, 0 + 2 * j + 1, base + 3] = t[nd, 0]
        T[:, 0 + 2 * j + 1, base + 4] = lam[nd] * nrm[nd, 0]
        T[:, 4 + 2 * j, base + 1] = 1.0
        T[:, 4 + 2 * j + 1, base + 5] = 1.0
        T[:, 8 + 2 * j, base + 2] = 1.0
        T[:, 8 + 2 * j + 1, base + 3] = t[nd, 1]
        T[:, 8 + 2 * j + 1, base + 4] = lam[nd] * nrm[nd, 1]
    return T


def _scatter_matrix(Ke, gidx, gsgn, n_dof):
    """Dense (n_dof, n_dof) from element matrices (ne, k, k) and global indices (ne, k).

    Summed with one ``np.bincount`` over the flattened (row, column) indices (several
    times faster than ``np.add.at`` on these small matrices)."""
    g = np.where(gidx < 0, n_dof, gidx)
    Ks = Ke * gsgn[:, :, None] * gsgn[:, None, :]
    lin = (g[:, :, None] * (n_dof + 1) + g[:, None, :]).reshape(-1)
    K = np.bincount(lin, weights=Ks.reshape(-1), minlength=(n_dof + 1) ** 2)
    return K.reshape(n_dof + 1, n_dof + 1)[:n_dof, :n_dof]


def _scatter_vector(fe, gidx, gsgn, n_dof):
    g = np.where(gidx < 0, n_dof, gidx)
    f = np.bincount(g.reshape(-1), weights=(fe * gsgn).reshape(-1), minlength=n_dof + 1)
    return f[:n_dof]


def _weighted_gram(wt, B, F):
    """sum_g wt[e, g] B[e, g]^T F[e, g] B[e, g]: (ne, k, k) from B (ne, ng, 18, k)."""
    ne, ng, _, k = B.shape
    FB = np.matmul(F, B).reshape(ne, ng * 18, k)
    Bw = (B * wt[..., None, None]).reshape(ne, ng * 18, k)
    return np.matmul(Bw.transpose(0, 2, 1), FB)


def _axisym_jet_np(rv, zv):
    """numpy twin of :func:`kinematics.axisymmetric_jet` for (..., 3) values/derivatives of
    r and z: returns (..., 6, 3)."""
    jet = np.zeros(rv.shape[:-1] + (6, 3))
    jet[..., 0, 0], jet[..., 0, 2] = rv[..., 0], zv[..., 0]
    jet[..., 1, 0], jet[..., 1, 2] = rv[..., 1], zv[..., 1]
    jet[..., 2, 1] = rv[..., 0]
    jet[..., 3, 0], jet[..., 3, 2] = rv[..., 2], zv[..., 2]
    jet[..., 4, 1] = rv[..., 1]
    jet[..., 5, 0] = -rv[..., 0]
    return jet


class AxisymModel:
    """A meridian mesh bound to its energy, volume and load kernels.

    Args:
        mesh: the meridian mesh.
        thickness_points: Gauss points through the thickness (2 to 7).
    """

    def __init__(self, mesh: MeridianMesh, thickness_points: int = THICKNESS_GAUSS):
        ensure_x64()
        enable_compile_cache()
        if not 2 <= int(thickness_points) <= 7:
            raise ValueError(f"thickness_points must lie in 2..7, got {thickness_points!r}")
        self.mesh = mesh
        self.nxi = int(thickness_points)
        offs = mesh.node_offsets()
        self.branches = [_BranchData(b, offs[i]) for i, b in enumerate(mesh.branches)]
        self.index, self.sign, self.n_dof = _dof_map(mesh, None)
        self._harm: dict[int, tuple] = {}
        self._jet_maps: dict[tuple, tuple] = {}
        self._bands: dict[tuple, int] = {}  # harmonic layout -> half-bandwidth
        self._kcache: dict = {}
        # n = 0 jet maps restricted to the meridian components (a, c): (ne, ng, 18, 8)
        self._B0 = []
        for bd in self.branches:
            Bc, _ = harmonic_jet_maps(bd.N, 0)
            self._B0.append(np.concatenate([Bc[..., 0:4], Bc[..., 8:12]], axis=-1))

    # ---- state DOFs
    def node_values(self, q: np.ndarray) -> np.ndarray:
        """(n_nodes, 4) nodal (a, c, eps, beta) from the global state vector q (n_dof,)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n_dof,):
            raise ValueError(f"state vector must have shape ({self.n_dof},), got {q.shape}")
        qpad = np.append(q, 0.0)
        return qpad[np.where(self.index < 0, self.n_dof, self.index)] * self.sign

    def state_scale(self, length: float) -> np.ndarray:
        """(n_dof,) typical magnitudes of the state DOFs: ``length`` (m) for a, c and 1 for
        eps, beta (for arc-length metrics and scaled norms)."""
        s = np.ones(self.n_dof)
        for d in (0, 1):
            ok = self.index[:, d] >= 0
            s[self.index[ok, d]] = length
        return s

    def _branch_nodes(self, bd, qn):
        lo = bd.elem_nodes[0, 0]
        return qn[lo: lo + bd.branch.n_nodes]

    def _hermite(self, bd, qbn):
        """Element Hermite vectors (ne, 8) = (r0, r0', r1, r1', z0, z0', z1, z1') and the
        node-map Jacobian pieces: current unit tangent t, normal n (n_nodes, 2), stretch."""
        t, nrm, lam = _node_frames(bd, qbn)
        r = bd.Xn[:, 0] + qbn[:, 0]
        z = bd.Xn[:, 1] + qbn[:, 1]
        rp, zp = lam * t[:, 0], lam * t[:, 1]
        e = np.arange(bd.branch.n_elements)
        H = np.stack([r[e], rp[e], r[e + 1], rp[e + 1], z[e], zp[e], z[e + 1], zp[e + 1]], -1)
        return H, t, nrm, lam

    def jets(self, q):
        """Per branch: current surface jets at the Gauss points, (ne, ng, 6, 3)."""
        qn = self.node_values(q)
        out = []
        for bd in self.branches:
            H, *_ = self._hermite(bd, self._branch_nodes(bd, qn))
            rv = np.einsum("egdk,ek->egd", bd.N, H[:, :4])
            zv = np.einsum("egdk,ek->egd", bd.N, H[:, 4:])
            out.append(_axisym_jet_np(rv, zv))
        return out

    def _state_chain(self, bd, qbn, gH, HH):
        """Chain rule from Hermite space to the element state DOFs (a, c, eps, beta) x 2.

        gH (ne, 8), HH (ne, 8, 8) are derivatives w.r.t. the element Hermite vector.
        Returns ge (ne, 8), Ke (ne, 8, 8) w.r.t. (a0, c0, eps0, beta0, a1, c1, eps1, beta1).
        """
        _, t, nrm, lam = self._hermite(bd, qbn)
        ne = bd.branch.n_elements
        Jm = np.zeros((ne, 8, 8))
        second = np.zeros((ne, 8, 8))
        for j in range(2):
            nd = np.arange(ne) + j
            qa, qc, qe, qb = 4 * j, 4 * j + 1, 4 * j + 2, 4 * j + 3
            hr, hrp, hz, hzp = 2 * j, 2 * j + 1, 4 + 2 * j, 4 + 2 * j + 1
            Jm[:, hr, qa] = 1.0
            Jm[:, hz, qc] = 1.0
            Jm[:, hrp, qe] = t[nd, 0]
            Jm[:, hrp, qb] = lam[nd] * nrm[nd, 0]
            Jm[:, hzp, qe] = t[nd, 1]
            Jm[:, hzp, qb] = lam[nd] * nrm[nd, 1]
            # second derivatives of x' = lam (cos b t0 + sin b n0): d2/de db = n, d2/db2 = -lam t
            for comp, hp in ((0, hrp), (1, hzp)):
                g = gH[:, hp]
                second[:, qe, qb] += g * nrm[nd, comp]
                second[:, qb, qe] += g * nrm[nd, comp]
                second[:, qb, qb] += -g * lam[nd] * t[nd, comp]
        ge = np.einsum("ehq,eh->eq", Jm, gH)
        Ke = None if HH is None else np.einsum("ehq,ehk,ekp->eqp", Jm, HH, Jm) + second
        return ge, Ke

    def _gidx(self, bd, index, sign):
        k = index.shape[1]
        return (index[bd.elem_nodes].reshape(-1, 2 * k), sign[bd.elem_nodes].reshape(-1, 2 * k))

    # ---- pointwise kernels of the last state (a Newton iteration, the stability check and
    # the recorded row evaluate the same converged state: the kernels run once for it)
    def _kernel(self, q, which: str):
        """Per branch, the pointwise kernel outputs at state q: ``"energy"`` -> (W, grad,
        Hessian), ``"volume"`` -> (V, grad, Hessian, Kp, area), numpy, flat over points."""
        key = np.asarray(q, dtype=float).tobytes()
        if self._kcache.get("key") != key:
            self._kcache = {"key": key, "jets": self.jets(q)}
        if which not in self._kcache:
            out = []
            for bd, jet in zip(self.branches, self._kcache["jets"], strict=True):
                flat = jet.reshape(-1, 6, 3)
                if which == "energy":
                    res = _points_energy(flat, bd.ref_jet.reshape(-1, 6, 3), bd.h,
                                         bd.material, self.nxi)
                else:
                    res = _points_volume_and_load(flat)
                out.append(tuple(np.asarray(v) for v in res))
            self._kcache[which] = out
        return self._kcache[which]

    # ---- energy
    def energy_derivatives(self, q, hessian: bool = True):
        """Strain energy (J), gradient (n_dof,) and Hessian (n_dof, n_dof) at state q."""
        qn = self.node_values(q)
        E, g = 0.0, np.zeros(self.n_dof)
        K = np.zeros((self.n_dof, self.n_dof)) if hessian else None
        for bd, (W, gd, Qd), B in zip(self.branches, self._kernel(q, "energy"), self._B0,
                                      strict=True):
            ne, ng = bd.w.shape
            wt = TWO_PI * bd.w
            E += float(np.sum(wt * W.reshape(ne, ng)))
            gH = np.einsum("eg,egdk,egd->ek", wt, B, gd.reshape(ne, ng, 18))
            HH = _weighted_gram(wt, B, Qd.reshape(ne, ng, 18, 18)) if hessian else None
            ge, Ke = self._state_chain(bd, self._branch_nodes(bd, qn), gH, HH)
            gi, gs = self._gidx(bd, self.index, self.sign)
            g += _scatter_vector(ge, gi, gs, self.n_dof)
            if hessian:
                K += _scatter_matrix(Ke, gi, gs, self.n_dof)
        return (E, g, K) if hessian else (E, g)

    def volume_derivatives(self, q):
        """Volume integral (1/3) int x . n da over the branches (m^3), gradient, Hessian.

        Over a closed surface (the gripper: shell + film + the fixed valve cap) it is the
        enclosed volume up to the constant of the fixed parts.
        """
        qn = self.node_values(q)
        V, g, H = 0.0, np.zeros(self.n_dof), np.zeros((self.n_dof, self.n_dof))
        for bd, (v, gv, hv, _, _), B in zip(self.branches, self._kernel(q, "volume"),
                                            self._B0, strict=True):
            ne, ng = bd.w.shape
            wt = TWO_PI * bd.w
            V += float(np.sum(wt * v.reshape(ne, ng)))
            gH = np.einsum("eg,egdk,egd->ek", wt, B, gv.reshape(ne, ng, 18))
            HH = _weighted_gram(wt, B, hv.reshape(ne, ng, 18, 18))
            ge, Ke = self._state_chain(bd, self._branch_nodes(bd, qn), gH, HH)
            gi, gs = self._gidx(bd, self.index, self.sign)
            g += _scatter_vector(ge, gi, gs, self.n_dof)
            H += _scatter_matrix(Ke, gi, gs, self.n_dof)
        return V, g, H

    def pressure_force(self, q, qfix=None):
        """Generalised force (n_dof,) of a unit external pressure.

        The area vectors x_S x x_phi are those of state ``qfix``: ``qfix = q`` (default)
        is the follower load, ``qfix = zeros`` the dead (fixed-direction, reference-area)
        load.  An external pressure P > 0 (deflation) enters the equilibrium as
        grad U + P * force = 0.
        """
        qn = self.node_values(q)
        fix_jets = self.jets(q if qfix is None else qfix)
        f = np.zeros(self.n_dof)
        for bd, jet, B in zip(self.branches, fix_jets, self._B0, strict=True):
            area = np.cross(jet[..., 1, :], jet[..., 2, :])
            ne, ng = bd.w.shape
            fd = np.zeros((ne, ng, 18))
            fd[..., 0], fd[..., 6], fd[..., 12] = area[..., 0], area[..., 1], area[..., 2]
            gH = np.einsum("eg,egdk,egd->ek", TWO_PI * bd.w, B, fd)
            ge, _ = self._state_chain(bd, self._branch_nodes(bd, qn), gH, None)
            gi, gs = self._gidx(bd, self.index, self.sign)
            f += _scatter_vector(ge, gi, gs, self.n_dof)
        return f

    # ---- harmonic forms
    def harmonic_dofs(self, n: int):
        """(index, sign, n_dof) of the harmonic-n layout (see MeridianMesh.dof_map)."""
        if n not in self._harm:
            self._harm[n] = _dof_map(self.mesh, n)
        return self._harm[n]

    def point_forms(self, q):
        """Per branch, pointwise forms at the Gauss points of state q, each (ne, ng, 18, 18):
        ``{"Q": energy Hessian, "HV": volume Hessian, "Kp": unit follower load stiffness}``."""
        out = []
        for bd, (_, _, Q), (_, _, HV, Kp, _) in zip(self.branches, self._kernel(q, "energy"),
                                                    self._kernel(q, "volume"), strict=True):
            ne, ng = bd.w.shape
            out.append({k: np.asarray(v).reshape(ne, ng, 18, 18)
                        for k, v in (("Q", Q), ("HV", HV), ("Kp", Kp))})
        return out

    def direction_jets(self, dq):
        """Per branch: the jet change (ne, ng, 6, 3) at the reference per unit state change dq
        (the node map linearised at q = 0: x_S' = eps t0 + beta n0)."""
        dn = self.node_values(dq)
        out = []
        for bd in self.branches:
            qb = self._branch_nodes(bd, dn)
            e = np.arange(bd.branch.n_elements)
            tr = qb[:, 2] * bd.t0[:, 0] + qb[:, 3] * bd.n0[:, 0]
            tz = qb[:, 2] * bd.t0[:, 1] + qb[:, 3] * bd.n0[:, 1]
            Hr = np.stack([qb[e, 0], tr[e], qb[e + 1, 0], tr[e + 1]], -1)
            Hz = np.stack([qb[e, 1], tz[e], qb[e + 1, 1], tz[e + 1]], -1)
            rv = np.einsum("egdk,ek->egd", bd.N, Hr)
            zv = np.einsum("egdk,ek->egd", bd.N, Hz)
            out.append(_axisym_jet_np(rv, zv))
        return out

    def point_initial_stress(self, dq):
        """Per branch: initial-stress Hessians K_sigma (ne, ng, 18, 18) at the reference for
        the linear stresses of the state change dq (classical linear buckling)."""
        out = []
        for bd, dj in zip(self.branches, self.direction_jets(dq), strict=True):
            ne, ng = bd.w.shape
            rj = bd.ref_jet.reshape(-1, 6, 3)
            K = _points_Ksigma(rj, dj.reshape(-1, 6, 3), bd.h, bd.material, self.nxi)
            out.append(K.reshape(ne, ng, 18, 18))
        return out

    def point_forms_Q(self, q):
        """Per branch: the pointwise energy Hessian Q (ne, ng, 18, 18) at state q."""
        return [Q.reshape(*bd.w.shape, 18, 18)
                for bd, (_, _, Q) in zip(self.branches, self._kernel(q, "energy"), strict=True)]

    def harmonic_matrices(self, q, n: int, forms):
        """Assemble pointwise forms into harmonic-n matrices.

        Args:
            q: the axisymmetric state (its node frames define the DOF transform).
            n: wave number.
            forms: per branch, a sequence of pointwise (ne, ng, 18, 18) forms (the same
                number of forms for every branch).

        Returns:
            One (n_dof_n, n_dof_n) matrix per form, the circumferential integral (pi, or
            2 pi for n = 0) included.
        """
        return self.harmonic_matrices_many(q, [n], forms)[0]

    def harmonic_matrices_many(self, q, harmonics, forms):
        """:meth:`harmonic_matrices` for several wave numbers at once (a list, one entry
        per n, of the per-form matrices).

        For n >= 1 the element matrices are polynomials of degree 4 in n
        (:func:`harmonic_jet_coefficients`): their five coefficients are formed once per
        form and combined per n (round-off-level differences from forming each n apart).
        """
        harmonics = [int(n) for n in harmonics]
        qn = self.node_values(q)
        per_n: dict[int, list] = {}
        for bi, (bd, fl) in enumerate(zip(self.branches, forms, strict=True)):
            T = self._harmonic_transform(bd, qn)
            ne, ng = bd.w.shape
            coeffs = None
            for n in harmonics:
                index, sign, nd = self.harmonic_dofs(n)
                gi, gs = self._gidx(bd, index, sign)
                if n == 0:
                    key = (bi, 0)
                    if key not in self._jet_maps:  # state-independent: once per model
                        self._jet_maps[key] = harmonic_jet_maps(bd.N, 0)
                    Bc, _ = self._jet_maps[key]
                    Bc = np.matmul(Bc, T)
                    Bcw = (Bc * (TWO_PI * bd.w)[..., None, None]).reshape(ne, ng * 18, 12)
                    Kes = [np.matmul(Bcw.transpose(0, 2, 1),
                                     np.matmul(F, Bc).reshape(ne, ng * 18, 12)) for F in fl]
                else:
                    if coeffs is None:
                        coeffs = self._harmonic_coefficients(bi, bd, T, fl)
                    Kes = [sum(float(n) ** k * Pk[k] for k in range(5)) for Pk in coeffs]
                out = [_scatter_matrix(Ke, gi, gs, nd) for Ke in Kes]
                prev = per_n.get(n)
                per_n[n] = out if prev is None else [m + o for m, o in
                                                     zip(prev, out, strict=True)]
        return [per_n[n] for n in harmonics]

    def harmonic_bands_many(self, q, harmonics, form) -> dict:
        """The upper banded storage (u + 1, n_dof_n) of one pointwise form's harmonic-n
        matrix for several n >= 1 (``form``: per branch, one (ne, ng, 18, 18) array):
        ``{n: (ab, u)}``, u the half-bandwidth.  The same matrices as
        :meth:`harmonic_matrices_many` (to round-off), formed faster when many wave numbers
        share a DOF layout (all n >= 3 do): the five coefficients P_k of sum_k n^k P_k are
        scattered once per layout and combined per n inside the band."""
        harmonics = [int(n) for n in harmonics]
        if any(n < 1 for n in harmonics):
            raise ValueError(f"harmonic_bands_many takes n >= 1, got {harmonics}")
        qn = self.node_values(q)
        groups: dict = {}  # DOF layout -> wave numbers
        for n in harmonics:
            index, sign, nd = self.harmonic_dofs(n)
            groups.setdefault((nd, index.tobytes(), sign.tobytes()), []).append(n)
        coeffs = [self._harmonic_coefficients(bi, bd, self._harmonic_transform(bd, qn), [F])[0]
                  for bi, (bd, F) in enumerate(zip(self.branches, form, strict=True))]
        out = {}
        for key, ns in groups.items():
            index, sign, nd = self.harmonic_dofs(ns[0])
            P = [0.0] * 5
            for bd, Pb in zip(self.branches, coeffs, strict=True):
                gi, gs = self._gidx(bd, index, sign)
                for k in range(5):
                    P[k] = P[k] + _scatter_matrix(Pb[k], gi, gs, nd)
            if key not in self._bands:  # the band depends on the layout only
                self._bands[key] = bandwidth(sum(np.abs(Pk) for Pk in P))
            u = self._bands[key]
            bands = [banded_upper(Pk, u) for Pk in P]
            for n in ns:
                ab = bands[4]
                for k in (3, 2, 1, 0):  # Horner in n
                    ab = ab * float(n) + bands[k]
                out[n] = (ab, u)
        return out

    def joint_harmonic_blocks(self, q, P: float, harmonics) -> dict:
        """The rigid joints' part of the harmonic-n second variation at state q under the
        cavity pressure P (Pa, the multiplier of the volume in the caller's Lagrangian):
        ``{n: [(idx, C), ...]}``, one block per joint, each C (k, k) to be added to the
        harmonic matrix at the global DOFs ``idx`` (k,; a tied DOF may appear twice), for
        n >= 1; empty without joints.

        A joint ties the displacement and the meridional rotation beta of the two branch
        nodes.  That is the rigid joint to first order; at second order a harmonic
        perturbation changes the dihedral angle between the branches (through their
        meridional stretches, the gamma = u_S . e_phi of each and the circle's own motion),
        and the joint moment m does work on that change: the constrained second
        variation gains pi m (J1^T H J1 + J2^T H J2), H the Hessian of
        :func:`~shellgrip.axisym.kinematics.joint_dihedral_angle` and J1, J2 the cos and
        sin parts of its arguments.  m comes from the second branch's equilibrium of its
        own beta at the joint, d(E + P V)/d beta_j + 2 pi m dTheta/dbeta_j = 0.  Without
        this term (up to session 24) the gripper's harmonic checks had a mode in the
        film's first element at the joint whose onset moved earlier without limit as that
        element shrank (n = 1 at dVbar -0.261, n = 2 at -0.369 on the default mesh, where
        the 3D shell solver gives n = 3 at -0.41 and n = 2 at -0.42; docs/axisym.md).
        The axisymmetric state itself is exact: its beta is the rotation angle.
        """
        harmonics = [int(n) for n in harmonics]
        if any(n < 1 for n in harmonics):
            raise ValueError(f"joint_harmonic_blocks takes n >= 1, got {harmonics}")
        if not self.mesh.joints:
            return {}
        qn = self.node_values(q)
        offs = self.mesh.node_offsets()
        grads = {}
        out: dict[int, list] = {n: [] for n in harmonics}
        for (bi, be), (bj, bs) in self.mesh.joints:
            ends = []
            for b, end in ((bi, be), (bj, bs)):
                bd = self.branches[b]
                qb = self._branch_nodes(bd, qn)
                t, nrm, lam = _node_frames(bd, qb)
                k = 0 if end == "start" else -1
                ends.append((offs[b] if end == "start" else offs[b + 1] - 1, t[k], nrm[k],
                             lam[k], bd.Xn[k, 0] + qb[k, 0]))
            if bj not in grads:  # branch bj's gradient of E + P V in its state DOFs
                bd = self.branches[bj]
                ne, ng = bd.w.shape
                wt = TWO_PI * bd.w
                ge = 0.0
                for which, factor in (("energy", 1.0), ("volume", P)):
                    gd = self._kernel(q, which)[bj][1]
                    gH = np.einsum("eg,egdk,egd->ek", wt, self._B0[bj],
                                   gd.reshape(ne, ng, 18))
                    ge = ge + factor * self._state_chain(bd, self._branch_nodes(bd, qn),
                                                         gH, None)[0]
                grads[bj] = ge
            # beta of bj's joint node: local node 0 of element 0 (start) or 1 of the last
            g_beta = grads[bj][0, 3] if bs == "start" else grads[bj][-1, 7]
            (ni, ti, nri, li, r), (nj, tj, nrj, lj, _) = ends
            v0 = np.array([li * ti[0], 0.0, li * ti[1], lj * tj[0], 0.0, lj * tj[1],
                           0.0, r, 0.0])
            G = np.asarray(_joint_angle_grad(jnp.asarray(v0)))
            H = np.asarray(_joint_angle_hess(jnp.asarray(v0)))
            m = -g_beta / (TWO_PI * (G[3:6] @ np.array([lj * nrj[0], 0.0, lj * nrj[1]])))
            for n in harmonics:
                index, sign, _ = self.harmonic_dofs(n)
                # node DOFs (a, b, c, eps, beta, gamma): cos part (a, c, eps, beta),
                # sin part (b, gamma); jets at phi = 0 in (e_r, e_phi, e_z)
                cols = [(ni, d) for d in range(6)] + [(nj, 3), (nj, 4), (nj, 5)]
                J1 = np.zeros((9, len(cols)))
                J2 = np.zeros((9, len(cols)))
                for off, (e_col, b_col, g_col), t, nrm, lam in (
                        (0, (3, 4, 5), ti, nri, li), (3, (6, 7, 8), tj, nrj, lj)):
                    J1[off + 0, e_col], J1[off + 0, b_col] = t[0], lam * nrm[0]
                    J1[off + 2, e_col], J1[off + 2, b_col] = t[1], lam * nrm[1]
                    J2[off + 1, g_col] = 1.0
                J1[7, 0], J1[7, 1] = 1.0, float(n)        # x_phi . e_phi: a + n b
                J2[6, 0], J2[6, 1] = -float(n), -1.0      # x_phi . e_r: -(n a + b)
                J2[8, 2] = -float(n)                      # x_phi . e_z: -n c
                C = math.pi * m * (J1.T @ H @ J1 + J2.T @ H @ J2)
                idx = np.array([index[node, d] for node, d in cols])
                sgn = np.array([sign[node, d] for node, d in cols])
                keep = idx >= 0
                C = (C * sgn[:, None] * sgn[None, :])[np.ix_(keep, keep)]
                out[n].append((idx[keep], C))
        return out

    def _harmonic_transform(self, bd, qn):
        """(ne, 1, 12, 12) element DOF transform of branch ``bd`` at nodal state ``qn``
        (its node frames), as the harmonic element matrices use it."""
        t, nrm, lam = _node_frames(bd, self._branch_nodes(bd, qn))
        return _element_transform(t, nrm, lam, bd.elem_nodes - bd.elem_nodes[0, 0])[:, None]

    def _harmonic_coefficients(self, bi, bd, T, fl):
        """Per form, the coefficients P_k (k = 0..4, each (ne, 12, 12)) of the n >= 1
        element matrices sum_k n^k P_k (pi and the quadrature weights included)."""
        key = (bi, "coef")
        if key not in self._jet_maps:
            self._jet_maps[key] = harmonic_jet_coefficients(bd.N)
        Cc, Cs = self._jet_maps[key]
        ne, ng = bd.w.shape
        wt = (math.pi * bd.w)[..., None, None]
        Bc = [np.matmul(Cc[i], T) for i in range(3)]
        Bs = [np.matmul(Cs[i], T) for i in range(3)]
        Bcw = [(b * wt).reshape(ne, ng * 18, 12).transpose(0, 2, 1) for b in Bc]
        Bsw = [(b * wt).reshape(ne, ng * 18, 12).transpose(0, 2, 1) for b in Bs]
        out = []
        for F in fl:
            FBc = [np.matmul(F, b).reshape(ne, ng * 18, 12) for b in Bc]
            FBs = [np.matmul(F, b).reshape(ne, ng * 18, 12) for b in Bs]
            P = [np.zeros((ne, 12, 12)) for _ in range(5)]
            for i in range(3):
                for j in range(3):
                    P[i + j] += np.matmul(Bcw[i], FBc[j]) + np.matmul(Bsw[i], FBs[j])
            out.append(P)
        return out


def bandwidth(A: np.ndarray) -> int:
    """Half-bandwidth of a square matrix (largest |i - j| with A[i, j] != 0)."""
    i, j = np.nonzero(A)
    return int(np.abs(i - j).max()) if len(i) else 0


def banded_upper(A: np.ndarray, u: int | None = None) -> np.ndarray:
    """Upper banded storage (u + 1, N) of a symmetric matrix for scipy.linalg's *_banded."""
    N = A.shape[0]
    u = bandwidth(A) if u is None else u
    ab = np.zeros((u + 1, N))
    for k in range(u + 1):
        ab[u - k, k:] = np.diagonal(A, k)
    return ab


def cholesky_banded(A: np.ndarray, u: int | None = None):
    """Banded Cholesky factor of a symmetric matrix (scipy.linalg.cholesky_banded, upper);
    raises numpy.linalg.LinAlgError when A is not positive definite.  ``u``: the known
    half-bandwidth (default: found from A; the harmonic layouts have u <= 11)."""
    import scipy.linalg as sla

    if u is None:
        # DOFs are numbered node by node, so a band of 2 * 6 covers any element
        u = min(A.shape[0] - 1, 12)
        if np.any(np.triu(A, u + 1)):
            u = bandwidth(A)
    return sla.cholesky_banded(banded_upper(A, u), lower=False, check_finite=False)
