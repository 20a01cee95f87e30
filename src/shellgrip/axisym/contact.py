"""Frictionless film-shell contact of the closed gripper (penalty, part of the energy).

Near the end of the stroke the film comes up against the inside of the shell.  The two
mid-surface meridians must then stay (h + t) / 2 apart (half the shell thickness h plus
half the film thickness t).  The constraint enters the total energy as a penalty

    U_c(q) = sum_p w_p (k / 2) <-g_p(q)>^2,      <x> = max(x, 0),

over the film's meridian Gauss points p (weights w_p = 2 pi R0_p dS_p, the reference area
they stand for, m^2), with the signed gap

    g_p = (x_p - y(xi_p)) . (-n_s(xi_p)) - (h + t) / 2                      (m)

where x_p is the film point, y(xi) the shell's current Hermite meridian, n_s its outward
unit normal and xi_p the closest-point projection of x_p onto the shell (one-pass
node-to-curve: the film is the slave side).  The projection is found by Newton on
(y - x_p) . y' = 0 inside the shell element nearest to x_p; the last Newton step is kept
differentiable, so JAX's first and second derivatives of U_c include the sliding of the
projection point (dxi/dq) exactly -- the gradient and Hessian are consistent and are
checked against finite differences in tests/axisym/test_contact.py.  Frictionless: the
force is along n_s only.

Excluded: film points within (h + t) of the joint (reference arc length along the film).
At the rigid joint the two mid-surfaces meet by construction, so there the gap is negative
whatever the deformation (the solid corner is not resolved by two mid-surfaces); beyond
(h + t) a film point of a perpendicular joint is already (h + t) / 2 clear of the shell.

Penalty stiffness (an approximation, named): k = ``factor`` / ((h/2)/E_s + (t/2)/E_f), Pa/m,
``factor`` times the through-thickness stiffness of the two half layers in series (the
small-strain normal stiffness per unit area of the real contact pair).  With the default factor
10 a contact pressure p_c leaves a penetration p_c / k: for the default gripper
(E_s = 1.125 MPa, E_f = 58.3 kPa, h = 1.3 mm, t = 1.2 mm: k = 9.2e8 Pa/m) at p_c ~ the
cavity pressure at contact (1.8 kPa) that is 2e-6 m = 0.002 t; the largest penetration
measured up to dVbar = -0.86 is 0.0034 t (tests/axisym/test_contact.py, docs/axisym.md).
Larger factors reduce it further at the cost of a stiffer (worse-conditioned) Newton
system.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from shellgrip.axisym._jit import bucket, pad_rows
from shellgrip.axisym.mesh import MERIDIAN_GAUSS


def penalty_stiffness(shell_h: float, shell_E: float, film_t: float, film_E: float,
                      factor: float = 10.0) -> float:
    """Normal penalty stiffness k (Pa/m): ``factor`` / ((h/2)/E_s + (t/2)/E_f)."""
    if not factor > 0:
        raise ValueError(f"contact penalty factor must be > 0, got {factor!r}")
    return float(factor / (0.5 * shell_h / shell_E + 0.5 * film_t / film_E))


def _hermite_jnp(x, L):
    """Cubic Hermite values, d/dS, d2/dS2 (each (..., 4)) at xi = x for element length L."""
    H = jnp.stack([1 - 3 * x**2 + 2 * x**3, (x - 2 * x**2 + x**3) * L, 3 * x**2 - 2 * x**3,
                   (-(x**2) + x**3) * L], -1)
    dH = jnp.stack([(-6 * x + 6 * x**2) / L, 1 - 4 * x + 3 * x**2, (6 * x - 6 * x**2) / L,
                    -2 * x + 3 * x**2], -1)
    d2H = jnp.stack([(-6 + 12 * x) / L**2, (-4 + 6 * x) / L, (6 - 12 * x) / L**2,
                     (-2 + 6 * x) / L], -1)
    return H, dH, d2H


def _node_hermite(nodal, X, t0, n0):
    """Nodal (r, r', z, z') (..., 4) of branch nodes from their state (a, c, eps, beta) and
    reference position X, unit tangent t0 and normal n0 (each (..., 2))."""
    a, c, eps, beta = nodal[..., 0], nodal[..., 1], nodal[..., 2], nodal[..., 3]
    cb, sb = jnp.cos(beta)[..., None], jnp.sin(beta)[..., None]
    t = (1.0 + eps)[..., None] * (cb * t0 + sb * n0)
    return jnp.stack([X[..., 0] + a, t[..., 0], X[..., 1] + c, t[..., 1]], -1)


def _element_rz(nh):
    """Hermite vectors (4,) of r and z of one element from its two nodes' (r, r', z, z')."""
    return (jnp.stack([nh[0, 0], nh[0, 1], nh[1, 0], nh[1, 1]]),
            jnp.stack([nh[0, 2], nh[0, 3], nh[1, 2], nh[1, 3]]))


def _point_gap(u, c):
    """Signed gap (m) of one film point.

    u (16,): (a, c, eps, beta) of the film element's two nodes, then of the shell
    element's two nodes.  c: constants of the point (reference node data, the film point's
    Hermite values ``Nf`` (4,), the shell element length ``L``, the converged projection
    ``xi``, ``interior`` (1.0 if xi lies inside the element), ``half_gap``).
    """
    fr, fz = _element_rz(_node_hermite(u[:8].reshape(2, 4), c["Xf"], c["t0f"], c["n0f"]))
    p = jnp.stack([jnp.dot(c["Nf"], fr), jnp.dot(c["Nf"], fz)])
    hr, hz = _element_rz(_node_hermite(u[8:].reshape(2, 4), c["Xs"], c["t0s"], c["n0s"]))

    def curve(xi):
        H, dH, d2H = _hermite_jnp(xi, c["L"])
        return (jnp.stack([jnp.dot(H, hr), jnp.dot(H, hz)]),
                jnp.stack([jnp.dot(dH, hr), jnp.dot(dH, hz)]),
                jnp.stack([jnp.dot(d2H, hr), jnp.dot(d2H, hz)]))

    # xi is converged (numpy, derivative-free); one differentiable Newton step on
    # (y - p) . y' = 0 from it gives dxi/dq = -phi_q / phi_xi exactly (implicit function
    # theorem), which is all the Hessian needs since d g / d xi = 0 at the projection
    xi0 = c["xi"]
    y, y1, y2 = curve(xi0)
    phi = jnp.dot(y - p, y1)
    dphi = jnp.dot(y1, y1) + jnp.dot(y - p, y2)
    xi = xi0 - c["interior"] * phi / (dphi * c["L"])
    y, y1, _ = curve(xi)
    nrm = jnp.stack([-y1[1], y1[0]]) / jnp.sqrt(jnp.dot(y1, y1))
    return jnp.dot(p - y, -nrm) - c["half_gap"]


def _point_energy(u, c, k):
    g = jnp.minimum(_point_gap(u, c), 0.0)
    return 0.5 * k * c["w"] * g**2


@jax.jit
def _gaps_jit(U, C):
    return jax.vmap(_point_gap)(U, C)


@partial(jax.jit, static_argnames=("hessian",))
def _energy_jit(U, C, k, hessian):
    f = partial(_point_energy, k=k)
    E, g = jax.vmap(jax.value_and_grad(f))(U, C)
    H = jax.vmap(jax.hessian(f))(U, C) if hessian else None
    return E, g, H


def _hermite_np(xi, L):
    """numpy twin of :func:`_hermite_jnp` for arrays xi, L of the same shape."""
    x = np.asarray(xi)
    H = np.stack([1 - 3 * x**2 + 2 * x**3, (x - 2 * x**2 + x**3) * L, 3 * x**2 - 2 * x**3,
                  (-(x**2) + x**3) * L], -1)
    dH = np.stack([(-6 * x + 6 * x**2) / L, 1 - 4 * x + 3 * x**2, (6 * x - 6 * x**2) / L,
                   -2 * x + 3 * x**2], -1)
    d2H = np.stack([(-6 + 12 * x) / L**2, (-4 + 6 * x) / L, (6 - 12 * x) / L**2,
                    (-2 + 6 * x) / L], -1)
    return H, dH, d2H


def project_onto_meridian(p, Hr, Hz, L, e0, xi0, iterations: int = 30):
    """Closest points of p (P, 2) on a C1 Hermite meridian (numpy, vectorised).

    Newton on (y(xi) - p) . y'(xi) = 0 inside an element, moving to the neighbouring
    element when xi leaves [0, 1] (clamped at the meridian's two ends).

    Args:
        p: points (m).  Hr, Hz: (ne, 4) element Hermite vectors of r and z.
        L: (ne,) element lengths (m).  e0, xi0: (P,) starting element and local coordinate.

    Returns:
        (e (P,) int, xi (P,), interior (P,) bool: converged inside an element, not clamped
        at an end of the meridian).
    """
    ne = len(L)
    e = np.array(e0, dtype=int)
    xi = np.array(xi0, dtype=float)
    for _ in range(iterations):
        H, dH, d2H = _hermite_np(xi, L[e])
        y = np.stack([np.sum(H * Hr[e], -1), np.sum(H * Hz[e], -1)], -1)
        y1 = np.stack([np.sum(dH * Hr[e], -1), np.sum(dH * Hz[e], -1)], -1)
        y2 = np.stack([np.sum(d2H * Hr[e], -1), np.sum(d2H * Hz[e], -1)], -1)
        d = y - p
        phi = np.sum(d * y1, -1)
        dphi = np.sum(y1 * y1, -1) + np.sum(d * y2, -1)
        # guard against a concave stretch (dphi <= 0): a gradient step instead of Newton
        dphi = np.where(dphi > 0.1 * np.sum(y1 * y1, -1), dphi, np.sum(y1 * y1, -1))
        step = -phi / dphi / L[e]
        xi_new = xi + step
        # converged: xi to 1e-10 of an element (far below anything physical), or held at
        # an end of the meridian (the valve or the joint) with the minimum beyond it
        conv = ((np.abs(step) < 1e-10) | ((e == 0) & (xi_new <= 0.0))
                | ((e == ne - 1) & (xi_new >= 1.0)))
        down = (xi_new < -1e-12) & (e > 0) & ~conv
        up = (xi_new > 1 + 1e-12) & (e < ne - 1) & ~conv
        e = np.where(down, e - 1, np.where(up, e + 1, e))
        xi = np.where(down, 1.0, np.where(up, 0.0, np.clip(xi_new, 0.0, 1.0)))
        if np.all(conv):
            break
    interior = ~(((e == 0) & (xi <= 0.0)) | ((e == ne - 1) & (xi >= 1.0)))
    return e, xi, interior


class FilmShellContact:
    """Penalty contact between the film (branch 1) and the shell (branch 0) of a gripper
    :class:`~shellgrip.axisym.model.AxisymModel` (mesh from
    :func:`~shellgrip.axisym.mesh.gripper_mesh`).

    Args:
        model: the gripper model.
        factor: penalty factor (see :func:`penalty_stiffness`).
        stiffness: the penalty stiffness k (Pa/m) directly (overrides ``factor``).
    """

    def __init__(self, model, factor: float = 10.0, stiffness: float | None = None):
        mesh = model.mesh
        if len(mesh.branches) != 2 or mesh.branches[1].name != "film":
            raise ValueError("film-shell contact needs the two-branch gripper mesh (shell, film)")
        self.model = model
        shell, film = model.branches
        self.shell, self.film = shell, film
        self.h, self.t = float(shell.h), float(film.h)
        self.k = (float(stiffness) if stiffness is not None else
                  penalty_stiffness(self.h, shell.material.E, self.t, film.material.E, factor))
        if not self.k > 0:
            raise ValueError(f"contact stiffness must be > 0 Pa/m, got {self.k!r}")
        gx, _ = np.polynomial.legendre.leggauss(MERIDIAN_GAUSS)
        xi = 0.5 * (gx + 1.0)
        Sf = film.branch.nodes
        S_pts = Sf[:-1, None] + xi[None, :] * np.diff(Sf)[:, None]  # (ne, ng), from joint
        keep = (S_pts > self.h + self.t).reshape(-1)
        e_f = np.repeat(np.arange(film.branch.n_elements), MERIDIAN_GAUSS)[keep]
        Nf = film.N[:, :, 0, :].reshape(-1, 4)[keep]  # (P, 4) Hermite values
        R0 = np.einsum("pk,pk->p", Nf, np.stack([film.Xn[e_f, 0], film.t0[e_f, 0],
                                                 film.Xn[e_f + 1, 0], film.t0[e_f + 1, 0]],
                                                -1))
        self._keep = keep
        self.n_points = int(keep.sum())
        self.w = 2.0 * np.pi * film.w.reshape(-1)[keep] * R0  # (P,) m^2
        self._e_f = e_f
        off_f = mesh.node_offsets()[1]
        self._film_nodes = off_f + np.stack([e_f, e_f + 1], -1)  # (P, 2) global nodes
        two = np.stack([e_f, e_f + 1], -1)
        self._const_f = {"Xf": film.Xn[two], "t0f": film.t0[two], "n0f": film.n0[two],
                         "Nf": Nf, "w": self.w,
                         "half_gap": np.full(self.n_points, 0.5 * (self.h + self.t))}
        idx, sgn = model.index.reshape(-1), model.sign.reshape(-1)
        self._rows = np.nonzero(idx >= 0)[0]
        self._cols = idx[self._rows]
        self._sgn = sgn[self._rows]

    # ---- geometry of the current state
    def _points(self, q, far: float | None = None):
        """Film points (P, 2), the projection (e, xi, interior) and the point data.

        With ``far``: returns None when every film point is farther than ``far`` (m) from
        the shell meridian (no projection needed).  The test uses the nearest shell Gauss
        point: the distance to the curve is at least that distance minus the largest
        spacing of consecutive Gauss points (any curve point lies within half of it)."""
        model = self.model
        qn = model.node_values(q)
        sh, fi = self.shell, self.film
        Hf, *_ = model._hermite(fi, model._branch_nodes(fi, qn))
        Nf = self._const_f["Nf"]
        p = np.stack([np.sum(Nf * Hf[self._e_f, :4], -1), np.sum(Nf * Hf[self._e_f, 4:], -1)],
                     -1)
        # start from the nearest shell Gauss point
        jets = model.jets(q)[0][..., 0, :][..., [0, 2]].reshape(-1, 2)
        d2 = np.sum((p[:, None, :] - jets[None, :, :]) ** 2, -1)
        j = np.argmin(d2, axis=1)
        dmin = float(np.sqrt(d2[np.arange(len(j)), j].min()))
        if far is not None:
            spacing = float(np.max(np.linalg.norm(np.diff(jets, axis=0), axis=1)))
            if dmin - spacing > far:
                return None
        Hs, *_ = model._hermite(sh, model._branch_nodes(sh, qn))
        gx, _ = np.polynomial.legendre.leggauss(MERIDIAN_GAUSS)
        e, xi, interior = project_onto_meridian(p, Hs[:, :4], Hs[:, 4:], sh.L,
                                                j // MERIDIAN_GAUSS,
                                                0.5 * (gx[j % MERIDIAN_GAUSS] + 1.0))
        return qn, e, xi, interior, dmin

    def _local(self, qn, e, xi, interior):
        """Per-point local DOFs U (P, 16), constants C and the nodal flat indices (P, 16)."""
        sh = self.shell
        snodes = np.stack([e, e + 1], -1)
        nodes = np.concatenate([self._film_nodes, snodes], axis=1)  # (P, 4)
        U = qn[nodes].reshape(self.n_points, 16)
        C = dict(self._const_f)
        C.update(Xs=sh.Xn[snodes], t0s=sh.t0[snodes], n0s=sh.n0[snodes], L=sh.L[e], xi=xi,
                 interior=interior.astype(float))
        flat = (4 * nodes[:, :, None] + np.arange(4)[None, None, :]).reshape(-1, 16)
        # pad the batch to a power of two (copies of point 0 with zero weight) so that
        # meshes of different sizes share the compiled kernels
        size = bucket(self.n_points, 32)
        U = pad_rows(U, size)
        C = {k: pad_rows(np.asarray(v), size) for k, v in C.items()}
        C["w"] = np.where(np.arange(size) < self.n_points, C["w"], 0.0)
        return jnp.asarray(U), {k: jnp.asarray(v) for k, v in C.items()}, flat

    def _to_q(self, flat, gl, Hl=None):
        """Scatter per-point gradients (P, 16) / Hessians (P, 16, 16) to the state q."""
        m = self.model
        nn = m.index.size
        gn = np.zeros(nn)
        np.add.at(gn, flat, gl)
        g = np.zeros(m.n_dof)
        np.add.at(g, self._cols, self._sgn * gn[self._rows])
        if Hl is None:
            return g, None
        # nodal -> q: nodal_flat = S q with one +-1 per row (index/sign map)
        col = np.full(nn, -1)
        col[self._rows] = self._cols
        sg = np.zeros(nn)
        sg[self._rows] = self._sgn
        c, s = col[flat], sg[flat]  # (P, 16)
        ok = c >= 0
        H = np.zeros((m.n_dof + 1, m.n_dof + 1))
        cc = np.where(ok, c, m.n_dof)
        np.add.at(H, (cc[:, :, None], cc[:, None, :]), Hl * (s[:, :, None] * s[:, None, :]))
        return g, H[: m.n_dof, : m.n_dof]

    # ---- public
    def harmonic_stiffness(self, q, n: int) -> np.ndarray:
        """Linearised penalty stiffness of harmonic n about state q (an approximation).

        For u = A cos(n phi) e_r + B sin(n phi) e_phi + C cos(n phi) e_z the gap of an
        active point (g < 0) changes by dg = cos(n phi) (du_film - du_shell) . m, m the
        gap direction (-n_s), and the penalty's second variation is k int dg^2 dA =
        k w (1/2 for n >= 1, 1 for n = 0) (dg_c)^2 per point.  Approximations: the contact
        is linearised as *bilateral* (a cos(n phi) mode presses the film in on half the
        circumference and would lift it off on the other, so this overstates the support);
        the terms k g d2g (curvature of the gap, O(penetration / radius)) and the sliding of
        the projection are left out.

        Returns:
            (n_dof_n, n_dof_n) matrix in the harmonic-n layout (zeros without contact).
        """
        from shellgrip.axisym.model import _element_transform, _node_frames, _scatter_matrix

        model = self.model
        index, sign, nd = model.harmonic_dofs(n)
        K = np.zeros((nd, nd))
        pts = self._points(q, far=0.5 * (self.h + self.t))
        if pts is None:
            return K
        qn, e, xi, interior, _ = pts
        U, C, _ = self._local(qn, e, xi, interior)
        g = np.asarray(_gaps_jit(U, C))[: self.n_points]
        act = g < 0
        if not np.any(act):
            return K
        sh, fi = self.shell, self.film
        Hs, *_ = model._hermite(sh, model._branch_nodes(sh, qn))
        e_s, xi_s = e[act], xi[act]
        H0, H1, _ = _hermite_np(xi_s, sh.L[e_s])
        y1 = np.stack([np.sum(H1 * Hs[e_s, :4], -1), np.sum(H1 * Hs[e_s, 4:], -1)], -1)
        m = np.stack([y1[:, 1], -y1[:, 0]], -1) / np.linalg.norm(y1, axis=1)[:, None]
        rows = []
        for bd, el, N0, sgn in ((fi, self._e_f[act], self._const_f["Nf"][act], 1.0),
                                (sh, e_s, H0, -1.0)):
            t, nrm, lam = _node_frames(bd, model._branch_nodes(bd, qn))
            T = _element_transform(t, nrm, lam, bd.elem_nodes - bd.elem_nodes[0, 0])[el]
            ra = np.einsum("pk,pkj->pj", N0, T[:, 0:4, :])
            rc = np.einsum("pk,pkj->pj", N0, T[:, 8:12, :])
            rows.append(sgn * (m[:, 0:1] * ra + m[:, 1:2] * rc))
        D = np.concatenate(rows, axis=1)  # (P_active, 24)
        fac = 1.0 if n == 0 else 0.5
        Ke = (fac * self.k * self.w[act])[:, None, None] * D[:, :, None] * D[:, None, :]
        gf, sf = model._gidx(fi, index, sign)
        gs_, ss = model._gidx(sh, index, sign)
        gi = np.concatenate([gf[self._e_f[act]], gs_[e_s]], axis=1)
        gsg = np.concatenate([sf[self._e_f[act]], ss[e_s]], axis=1)
        return _scatter_matrix(Ke, gi, gsg, nd)

    def warm_up(self) -> None:
        """Trace / compile (or load from the persistent cache) the contact kernels at the
        reference state, so that a timed run does not pay for it where contact starts."""
        q = np.zeros(self.model.n_dof)
        qn, e, xi, interior, _ = self._points(q)
        U, C, _ = self._local(qn, e, xi, interior)
        for hessian in (True, False):
            _energy_jit(U, C, self.k, hessian)
        _gaps_jit(U, C)

    def gaps(self, q) -> np.ndarray:
        """Signed gaps (P,) (m) of the film's contact points at state q; < 0 overlaps."""
        qn, e, xi, interior, _ = self._points(q)
        U, C, _ = self._local(qn, e, xi, interior)
        return np.asarray(_gaps_jit(U, C))[: self.n_points]

    def min_gap(self, q) -> float:
        """Smallest signed gap (m) at state q."""
        return float(self.gaps(q).min())

    def force(self, q) -> float:
        """Total normal contact force (N) at state q: sum_p w_p k <-g_p>."""
        return float(np.sum(self.w * self.k * np.maximum(-self.gaps(q), 0.0)))

    def derivatives(self, q, hessian: bool = True):
        """Penalty energy (J), gradient (n_dof,) and Hessian (n_dof, n_dof) at state q.

        Returns exact zeros without calling JAX while every film point is farther than
        (h + t) / 2 from the shell mid-surface (the penalty is inactive there)."""
        n = self.model.n_dof
        pts = self._points(q, far=0.5 * (self.h + self.t))
        if pts is None:
            return 0.0, np.zeros(n), (np.zeros((n, n)) if hessian else None)
        qn, e, xi, interior, _ = pts
        U, C, flat = self._local(qn, e, xi, interior)
        E, gl, Hl = _energy_jit(U, C, self.k, bool(hessian))
        P = self.n_points
        g, H = self._to_q(flat, np.asarray(gl)[:P], None if Hl is None else np.asarray(Hl)[:P])
        return float(np.sum(np.asarray(E)[:P])), g, H
