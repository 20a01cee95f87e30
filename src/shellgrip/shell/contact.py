"""Film-shell proximity of the deformed gripper: contact detection and penalty contact.

At large deflation the film bulges into the cavity until it meets the shell, and the
collapsing shell lobes come together.  :func:`film_shell_gap` measures, for every film
vertex, its signed distance to the shell's deformed mid-surface minus the half-thicknesses
of both, the *gap* (m): positive while the two surfaces are apart, zero when their faces
touch, negative when they overlap.

Method: for each film vertex, the shell triangles that can be nearest (a k-d tree over
the shell triangles' centroids: the ``k`` nearest centroids bound the distance, and every
centroid within that bound plus the triangles' centroid-to-vertex reach is tested) are
tested with an exact point-triangle distance d.
The side comes from the offset along the closest triangle's normal (outward from the
cavity): on the cavity side the gap is d - (h + t)/2; a vertex that has passed through the
shell has gap -(d + (h + t)/2).

:class:`PenaltyContact` enforces frictionless contact (node-to-surface penalty, see its
docstring); the monitor above reports how well it holds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


def _point_triangle(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray):
    """Closest points on triangles (a, b, c) to points p, all (k, 3) (Ericson's regions)."""
    ab, ac, ap = b - a, c - a, p - a
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3 = np.einsum("ij,ij->i", ab, bp)
    d4 = np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5 = np.einsum("ij,ij->i", ab, cp)
    d6 = np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    out = np.empty_like(p)
    done = np.zeros(len(p), bool)

    def put(mask, value):
        m = mask & ~done
        out[m] = value[m]
        done[m] = True

    put((d1 <= 0) & (d2 <= 0), a)
    put((d3 >= 0) & (d4 <= d3), b)
    put((d6 >= 0) & (d5 <= d6), c)
    with np.errstate(divide="ignore", invalid="ignore"):
        v = d1 / (d1 - d3)
        put((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + v[:, None] * ab)
        w = d2 / (d2 - d6)
        put((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + w[:, None] * ac)
        w2 = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        put((va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0), b + w2[:, None] * (c - b))
        den = 1.0 / (va + vb + vc)
        vv, ww = vb * den, vc * den
        put(np.ones(len(p), bool), a + vv[:, None] * ab + ww[:, None] * ac)
    return out


def _vertex_normals(x: np.ndarray, tri: np.ndarray, n: int) -> np.ndarray:
    """(n, 3) area-weighted unit vertex normals of triangles ``tri`` at positions ``x``."""
    cr = np.cross(x[tri[:, 1]] - x[tri[:, 0]], x[tri[:, 2]] - x[tri[:, 0]])
    vn = np.zeros((n, 3))
    for k in range(3):
        np.add.at(vn, tri[:, k], cr)
    norm = np.linalg.norm(vn, axis=1, keepdims=True)
    return vn / np.where(norm > 0, norm, 1.0)


def _barycentric(q, a, b, c) -> np.ndarray:
    """(k, 3) barycentric coordinates of points q in triangles (a, b, c), all (k, 3)."""
    e1, e2, r = b - a, c - a, q - a
    g11 = np.einsum("ij,ij->i", e1, e1)
    g12 = np.einsum("ij,ij->i", e1, e2)
    g22 = np.einsum("ij,ij->i", e2, e2)
    r1 = np.einsum("ij,ij->i", r, e1)
    r2 = np.einsum("ij,ij->i", r, e2)
    det = g11 * g22 - g12 * g12
    l1 = (g22 * r1 - g12 * r2) / det
    l2 = (g11 * r2 - g12 * r1) / det
    return np.stack([1.0 - l1 - l2, l1, l2], axis=1)


def near_triangles(tree, points: np.ndarray, radius) -> tuple[np.ndarray, np.ndarray]:
    """(point index, triangle index) of every triangle whose centroid (the k-d ``tree``'s
    points) lies within ``radius`` (scalar or one per point) of each point.

    With ``radius`` = D + (the largest centroid-to-vertex distance of the triangles) this
    holds every triangle with any point within D: a fixed number of nearest centroids does
    not (session 12: on large shell triangles, 16 clearances long, the nearest triangle of
    a film vertex was the 13th nearest centroid, so the contact saw it only once deep)."""
    lists = tree.query_ball_point(points, r=radius)
    counts = np.fromiter((len(v) for v in lists), dtype=np.int64, count=len(lists))
    pi = np.repeat(np.arange(len(lists)), counts)
    ti = (np.concatenate([np.asarray(v, dtype=np.int64) for v in lists]) if counts.sum()
          else np.zeros(0, np.int64))
    return pi, ti


def _vertex_reach(P: np.ndarray) -> float:
    """Largest distance from a triangle's centroid to its vertices, over triangles P (m, 3, 3)."""
    return float(np.max(np.linalg.norm(P - P.mean(axis=1, keepdims=True), axis=2)))


def film_shell_gap(points: np.ndarray, triangles: np.ndarray, part: np.ndarray, h: float,
                   t: float, k: int = 8) -> np.ndarray:
    """(n_film_only,) gap (m) of every film vertex that is not a shell vertex.

    Args:
        points: (n, 3) deformed vertex positions (m).
        triangles: (m, 3) outward-oriented triangles; part: (m,) 0 shell, 1 film.
        h, t: shell and film thickness (m).
        k: nearest shell centroids per film vertex that bound its distance (every triangle
            that can be nearer is then tested).
    """
    from scipy.spatial import cKDTree

    part = np.asarray(part)
    st = triangles[part == 0]
    shell_nodes = np.unique(st)
    film_nodes = np.setdiff1d(np.unique(triangles[part == 1]), shell_nodes)
    P = points[st]
    cent = P.mean(axis=1)
    nrm = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    tree = cKDTree(cent)
    xf = points[film_nodes]
    # the k nearest centroids bound each film vertex's distance to the shell; every
    # triangle nearer than that bound has its centroid within bound + reach
    kk = min(k, len(st))
    _, cand = tree.query(xf, k=kk)
    cand = np.atleast_2d(cand).reshape(len(film_nodes), kk)
    ci = cand.ravel()
    xr = np.repeat(xf, kk, axis=0)
    q = _point_triangle(xr, P[ci, 0], P[ci, 1], P[ci, 2])
    bound = np.linalg.norm(xr - q, axis=1).reshape(len(film_nodes), kk).min(axis=1)
    pi, ti = near_triangles(tree, xf, bound * (1 + 1e-9) + _vertex_reach(P))
    q = _point_triangle(xf[pi], P[ti, 0], P[ti, 1], P[ti, 2])
    dist = np.linalg.norm(xf[pi] - q, axis=1)
    order = np.lexsort((dist, pi))  # per film vertex, nearest first
    first = order[np.flatnonzero(np.r_[True, pi[order][1:] != pi[order][:-1]])]
    tri_best, d = ti[first], dist[first]
    offset = np.einsum("ij,ij->i", xf - q[first], nrm[tri_best])
    half = 0.5 * (h + t)
    # cavity side (offset < 0): the faces are apart by d - half; passed through: negative
    return np.where(offset <= 0, d - half, -(d + half))


#: candidate master triangles per slave in the soft minimum (all those within
#: :data:`WINDOW` smoothing lengths of the nearest, up to this many)
NEAREST = 12
#: the soft minimum's window, in smoothing lengths beyond the nearest distance: a triangle
#: leaving it takes a term exp(-WINDOW) ~ 2e-9 of the sum with it, so the contact force is
#: smooth to that order when candidates come and go (the k-d tree preselects every
#: triangle with a point within 3 clearances, :func:`near_triangles`, so none is missed;
#: before session 12 it took the 12 nearest centroids, and a nearest triangle missed there
#: was a jump in the force).  Before session 11 the 6 nearest were kept whatever their
#: distance: around a master vertex, where 6 or more triangles are equally near, the
#: choice changed between Newton iterates and the force kinked; a thin design stopped at
#: dt_min on the residual floor this left.
WINDOW = 20.0
#: the candidate widths a slave's kernel row is cut to (the smallest holding its real
#: candidates, :meth:`PenaltyContact._evaluate`): one compiled shape per width and batch
WIDTHS = (2, 3, 6, NEAREST)
#: the smallest batch (slaves per kernel call, padded): each (width, batch) pair compiles
#: once per machine (about 8 s for the three kernels here), so small batches share one
MIN_BATCH = 32
#: side memory (:meth:`PenaltyContact.commit`): a slave's committed side is kept while it
#: stays farther than this many clearances from the master surface; nearer, the side is
#: read from the geometry again (where a vertex really crosses, the two sides' overlaps
#: c - d and c + d meet at d = 0, and differ by 2 SIDE_ZONE c at the zone's edge)
SIDE_ZONE = 0.25
#: the neighbour lists' skin, in clearances: a group's (slave, triangle) candidates are
#: every pair within 3 + SKIN clearances of each other when its list is built, and the
#: list serves while no vertex has moved more than SKIN / 2 clearances since (a
#: point-triangle distance then changes by at most SKIN clearances, so no pair within 3
#: clearances is missed: the Verlet list of molecular dynamics)
SKIN = 1.0


def _vertex_dofs(verts: np.ndarray) -> np.ndarray:
    """(k, 3 v) global DOFs of the (k, v) vertices of each slave's kernel row."""
    return (3 * verts[:, :, None] + np.arange(3)).reshape(len(verts), -1)


def _gradient(parts, n3: int) -> np.ndarray:
    """(n3,) sum of the per-width kernel gradients ``parts`` of :meth:`PenaltyContact._evaluate`
    over the global DOFs."""
    grad = np.zeros(n3)
    for verts, g in parts:
        grad += np.bincount(_vertex_dofs(verts).ravel(), g.ravel(), minlength=n3)
    return grad


def _pair_energy_kernels():
    """Jitted, slave-vmapped (energy, gradient (3 + 9 K,), Hessian) of one slave's contact
    with K candidate master triangles (K of :data:`WIDTHS`, up to :data:`NEAREST`; each K
    compiles its own shapes).

    Input per slave: ``xs`` (3 + 9 K,) = slave p then the K triangles' vertices, ``mask``
    (K,) 1 for real candidates, weight ``w`` (N/m), clearance ``c`` (m), side ``sigma``
    (+-1) and smoothing length ``eps`` (m).  The distance to the master surface is the
    soft minimum d = -eps log sum_k exp(-d_k / eps) of the exact point-triangle distances
    d_k (face, edge or vertex region), smooth where the nearest triangle changes (the
    plain minimum has a kink there, on which Newton cycles); d_min - eps log K <= d <=
    d_min.  E = w / 2 * g^2, g = c + sigma d."""
    import jax
    import jax.numpy as jnp

    def seg(p, a, b):
        ab = b - a
        u = jnp.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0)
        r = p - a - u * ab
        return jnp.sqrt(r @ r + 1e-300)

    def tri_distance(p, t):
        a, b, cc = t[0], t[1], t[2]
        e1, e2 = b - a, cc - a
        n = jnp.cross(e1, e2)
        n = n / jnp.sqrt(n @ n)
        s = (p - a) @ n
        r = p - a - s * n
        g11, g12, g22 = e1 @ e1, e1 @ e2, e2 @ e2
        det = g11 * g22 - g12 * g12
        l1 = (g22 * (r @ e1) - g12 * (r @ e2)) / det
        l2 = (g11 * (r @ e2) - g12 * (r @ e1)) / det
        inside = (l1 >= 0) & (l2 >= 0) & (l1 + l2 <= 1)
        d_edges = jnp.minimum(jnp.minimum(seg(p, a, b), seg(p, b, cc)), seg(p, cc, a))
        return jnp.where(inside, jnp.abs(s), d_edges)

    def energy(xs, mask, w, c, sigma, eps):
        p = xs[:3]
        tris = xs[3:].reshape(-1, 3, 3)
        dk = jax.vmap(lambda t: tri_distance(p, t))(tris)
        dk = jnp.where(mask > 0, dk, dk + 1e3 * c)
        dmin = jax.lax.stop_gradient(jnp.min(dk))
        d = dmin - eps * jnp.log(jnp.sum(jnp.exp(-(dk - dmin) / eps)))
        g = c + sigma * d
        return 0.5 * w * g ** 2

    from shellgrip.kernelcache import shared_kernel

    grad = jax.grad(energy)
    fns = (jax.jit(jax.vmap(energy)), jax.jit(jax.vmap(grad)),
           jax.jit(jax.vmap(jax.hessian(energy))))
    # traced once per machine (shellgrip.kernelcache); each width K is its own program
    return tuple(shared_kernel(f"contact-{kind}", "pair", f)
                 for kind, f in zip(("energy", "grad", "hess"), fns, strict=True))


_KERNELS = None


def _kernels():
    global _KERNELS
    if _KERNELS is None:
        _KERNELS = _pair_energy_kernels()
    return _KERNELS


@dataclass(frozen=True)
class ContactGroup:
    """Slave vertices against master triangles with one clearance.

    Attributes:
        slaves: (k,) vertex indices.
        masters: (j,) triangle indices (into the mesh's triangles).
        clearance: (m) distance between the mid-surfaces at touching faces (half the sum
            of the two thicknesses).
        name: label for reports (``"film-shell"``, ...).
        exclusion: (m) reference-distance exclusion of this group (None: the contact's).
        exclusion_to: what that distance is measured to in the reference state:
            ``"centroid"`` (the master triangle's centroid) or ``"surface"`` (the exact
            point-triangle distance: only pairs that touch where the parts meet by
            construction are left out).
    """

    slaves: np.ndarray
    masters: np.ndarray
    clearance: float
    name: str = ""
    exclusion: float | None = None
    exclusion_to: str = "centroid"

    def __post_init__(self):
        if self.exclusion_to not in ("centroid", "surface"):
            raise ValueError(f"exclusion_to must be 'centroid' or 'surface', got "
                             f"{self.exclusion_to!r}")


@dataclass(frozen=True, eq=False)
class PenaltyContact:
    """Frictionless node-to-surface penalty contact between parts of one closed mesh.

    For a slave vertex p and its nearest master triangle (exact point-triangle distance d,
    so the distance to the master surface is continuous as p moves across triangles), the
    overlap is g = c + sign(s) d, with s = (p - a) . n the side along the triangle's
    outward unit normal (the sides that meet face the cavity, so a vertex approaching from
    inside has s < 0 and g = c - d) and c the clearance (half-thicknesses).
    Active pairs (0 < g < 2 c) store

        E_c = (k A_p / 2) g^2,

    k (Pa/m) the penalty stiffness (contact pressure per metre of overlap) and A_p the
    slave's lumped reference area (a third of its triangles).  A contact pressure p_c then
    leaves an overlap p_c / k: with the default k = E_soft / t_min (the softer material's
    Young modulus over the smaller thickness) a 1 kPa contact pressure on the default
    gripper overlaps 0.02 mm, 2 % of the film thickness.

    The side of a slave is read from the geometry (vertex normals of the master,
    interpolated at the closest point) only where nothing better is known.  Beyond an open
    edge of the master surface (the shell's, at the joint) the closest point is on the
    edge and the offset lies almost in the master's plane, so that side is the sign of a
    near-zero number: read afresh at each evaluation, it flipped between Newton iterates
    and the overlap of a vertex a clearance away jumped from 0 to 2 c (docs/deflation.md,
    session 14).  A path-following solver therefore calls :meth:`commit` at each
    accepted state, and at its start (which replaces whatever an earlier path left):
    every slave within 3 clearances keeps the side it had there for the next states,
    until it comes within :data:`SIDE_ZONE` clearances of the master surface (where a
    real crossing happens) or leaves the 3 clearances.  These committed sides are the one
    mutable part of the object.  Without commits (static solves, single states) every
    side is read from the geometry.

    Approximations (named): the soft minimum over the nearest triangles (below),
    node-to-surface only (master
    vertices do not see slave triangles unless a second group says so), pairs re-selected
    at every evaluation (the tangent is exact for a fixed active set).  Master triangles
    whose reference centroid (or, for a group with ``exclusion_to="surface"``, whose
    nearest point) lies within ``exclusion`` of a slave's reference position are never
    paired with it (neighbours, and the joint where film and shell meet).  The
    distance is a soft minimum with smoothing length ``smoothing * c`` over the triangles
    within :data:`WINDOW` smoothing lengths of the nearest (up to :data:`NEAREST`; see
    :func:`_pair_energy_kernels`).
    """

    groups: tuple
    stiffness: float
    area: np.ndarray
    reference: np.ndarray
    triangles: np.ndarray
    exclusion: float
    smoothing: float = 0.02
    _ref_centroids: np.ndarray = field(init=False, repr=False)
    _sides: np.ndarray = field(init=False, repr=False)
    _lists: list = field(init=False, repr=False)

    def __post_init__(self):
        if not (math.isfinite(self.stiffness) and self.stiffness > 0):
            raise ValueError(f"contact stiffness must be > 0 Pa/m, got {self.stiffness!r}")
        object.__setattr__(self, "_ref_centroids",
                           self.reference[self.triangles].mean(axis=1))
        object.__setattr__(self, "_sides",
                           np.zeros((len(self.groups), len(self.reference)), np.int8))
        object.__setattr__(self, "_lists", [None] * len(self.groups))

    @property
    def sides(self) -> np.ndarray:
        """(groups, n) int8 copy of the committed sides (+-1; 0 where none is kept)."""
        return self._sides.copy()

    def restore_sides(self, sides) -> None:
        """Set the committed sides (as returned by :attr:`sides`, e.g. from a
        checkpoint)."""
        sides = np.asarray(sides)
        if sides.shape != self._sides.shape or not np.all(np.isin(sides, (-1, 0, 1))):
            raise ValueError(f"contact sides must be a {self._sides.shape} array of -1, 0 "
                             f"and 1, got shape {sides.shape}")
        self._sides[...] = sides

    def commit(self, x: np.ndarray) -> None:
        """Remember, at an accepted state ``x`` (n, 3), the side of every slave within 3
        clearances of its master surface (the side used there); the others are
        forgotten."""
        sides = np.zeros_like(self._sides)
        for gi, slave, _, _, _, side in self._near(x):
            sides[gi, slave] = side.astype(np.int8)
        self._sides[...] = sides

    def pairs(self, x: np.ndarray):
        """Active slaves at deformed positions ``x`` (n, 3): (slave (k,), candidate
        triangles (k, NEAREST) (padded with the nearest), mask (k, NEAREST), overlap
        (k,) m (with the soft-minimum distance), clearance (k,) m, side sigma (k,))."""
        K = NEAREST
        out = []
        for gi, slave, cand_t, mask, dsoft, sigma in self._near(x):
            c = self.groups[gi].clearance
            gap0 = c + sigma * dsoft
            active = (gap0 > 0) & (gap0 < 2.0 * c)
            if not np.any(active):
                continue
            out.append((slave[active], cand_t[active], mask[active], gap0[active],
                        np.full(active.sum(), c), sigma[active]))
        if not out:
            e = np.zeros(0, np.int64)
            return (e, np.zeros((0, K), np.int64), np.zeros((0, K)), np.zeros(0),
                    np.zeros(0), np.zeros(0))
        return tuple(np.concatenate(v) for v in zip(*out, strict=True))

    def _near(self, x: np.ndarray):
        """Per group with slaves within 3 clearances of its masters at ``x``: (group
        index, slave (k,), candidate triangles (k, NEAREST), mask (k, NEAREST),
        soft-minimum distance (k,) m, side (k,)), the side the committed one where it
        holds."""
        K = NEAREST
        for gi, g in enumerate(self.groups):
            slave, mt = self._candidates(gi, x)
            if slave.size == 0:
                continue
            tri = self.triangles[g.masters]
            a, b, c = (x[self.triangles[mt, k]] for k in range(3))
            q = _point_triangle(x[slave], a, b, c)
            d = np.linalg.norm(x[slave] - q, axis=1)
            # the side from the master's vertex normals interpolated at the closest
            # point: continuous across triangles (a face normal flips between the
            # triangles around a master vertex), so sigma changes only where d = 0
            vn = _vertex_normals(x, tri, len(x))
            lam = _barycentric(q, a, b, c)
            nq = np.einsum("ik,ikj->ij", lam, vn[self.triangles[mt]])
            sigma = np.where(np.einsum("ij,ij->i", x[slave] - q, nq) > 0, 1.0, -1.0)
            near = d < 3.0 * g.clearance
            slave, mt, d, sigma = slave[near], mt[near], d[near], sigma[near]
            if slave.size == 0:
                continue
            order = np.lexsort((d, slave))
            slave, mt, d, sigma = slave[order], mt[order], d[order], sigma[order]
            starts = np.flatnonzero(np.r_[True, slave[1:] != slave[:-1]])
            counts = np.diff(np.r_[starts, slave.size])
            rank = np.arange(slave.size) - np.repeat(starts, counts)
            cand_t = np.repeat(mt[starts][:, None], K, axis=1)
            mask = np.zeros((starts.size, K))
            dk = np.full((starts.size, K), np.inf)
            row = np.repeat(np.arange(starts.size), counts)
            # the soft minimum's window: triangles within WINDOW smoothing lengths of each
            # slave's nearest (sorted by distance, they come first in its group)
            eps = self.smoothing * g.clearance
            use = (rank < K) & (d <= np.repeat(d[starts], counts) + WINDOW * eps)
            cand_t[row[use], rank[use]] = mt[use]
            mask[row[use], rank[use]] = 1.0
            dk[row[use], rank[use]] = d[use]
            # activation on the same soft-minimum overlap the energy uses (continuity)
            dmin = dk[:, 0]
            dsoft = dmin - eps * np.log(np.sum(np.exp(-(dk - dmin[:, None]) / eps), axis=1))
            first = slave[starts]
            kept = self._sides[gi, first]
            side = np.where((kept != 0) & (dsoft > SIDE_ZONE * g.clearance), kept,
                            sigma[starts]).astype(float)
            yield gi, first, cand_t, mask, dsoft, side

    def _candidates(self, gi: int, x: np.ndarray):
        """(slave (k,), master triangle (k,)) of group ``gi`` that can be within 3
        clearances at ``x``: its neighbour list, rebuilt when a vertex has moved more than
        :data:`SKIN` / 2 clearances since the last build.

        A build takes every triangle with a point within 3 + SKIN clearances of a slave
        (a k-d tree over the deformed centroids, :func:`near_triangles`, then the exact
        distance), without the pairs the reference-distance exclusion leaves out."""
        from scipy.spatial import cKDTree

        g = self.groups[gi]
        skin = SKIN * g.clearance
        built = self._lists[gi]
        if built is not None:
            moved = np.sqrt(np.max(np.sum((x - built[0]) ** 2, axis=1)))
            if moved <= 0.5 * skin:  # False for NaN: rebuilt
                return built[1], built[2]
        reach = 3.0 * g.clearance + skin
        P = x[self.triangles[g.masters]]
        tree = cKDTree(P.mean(axis=1))
        si, ci = near_triangles(tree, x[g.slaves], reach + _vertex_reach(P))
        slave, mt = g.slaves[si], g.masters[ci]
        excl = self.exclusion if g.exclusion is None else g.exclusion
        X = self.reference[slave]
        if g.exclusion_to == "surface":
            T = self.triangles[mt]
            to = _point_triangle(X, *(self.reference[T[:, k]] for k in range(3)))
        else:
            to = self._ref_centroids[mt]
        far = np.linalg.norm(X - to, axis=1) > excl
        slave, mt = slave[far], mt[far]
        if slave.size:
            q = _point_triangle(x[slave], *(x[self.triangles[mt, k]] for k in range(3)))
            keep = np.linalg.norm(x[slave] - q, axis=1) < reach
            slave, mt = slave[keep], mt[keep]
        self._lists[gi] = (np.array(x, float), slave, mt)
        return slave, mt

    def _evaluate(self, x, which, pairs=None):
        """Kernel ``which`` (0 energy, 1 gradient, 2 Hessian) of every active slave at
        ``x``: a list of (vertices (k, 1 + W), values) per candidate width W of
        :data:`WIDTHS` (empty when no slave is active).

        A slave's real candidates are the first columns of its row (the soft minimum's
        window, nearest first), so its row is cut to the smallest width that holds them:
        the dropped columns are padding, whose exp(-1e3 c / eps) = 0 terms add nothing to
        the soft minimum and whose vertices get zero derivatives.  A Hessian is
        (3 + 9 W)^2, so a slave with 2 candidates costs about 1/30 of a full-width one."""
        slave, cand, mask, gap0, c, sigma = self.pairs(x) if pairs is None else pairs
        out = []
        if len(slave) == 0:
            return out
        width = np.asarray(WIDTHS)[np.searchsorted(WIDTHS, mask.sum(axis=1))]
        for W in WIDTHS:
            sel = np.flatnonzero(width == W)
            if sel.size == 0:
                continue
            verts = np.column_stack([slave[sel], self.triangles[cand[sel, :W]].reshape(
                sel.size, -1)])
            xs = x[verts].reshape(sel.size, -1)
            w = self.stiffness * self.area[slave[sel]]
            # padded to a power of two, at least MIN_BATCH: few compiled shapes
            m = max(MIN_BATCH, 1 << int(np.ceil(np.log2(sel.size))))
            pad = m - sel.size

            def padded(v, fill, pad=pad):
                return np.concatenate([v, np.repeat(fill[None], pad, 0)])

            cs = c[sel]
            args = (padded(xs, xs[0]), padded(mask[sel, :W], mask[sel[0], :W]),
                    padded(w, np.zeros(())), padded(cs, cs[0]), padded(sigma[sel], np.ones(())),
                    padded(self.smoothing * cs, self.smoothing * cs[0]))
            out.append((verts, np.asarray(_kernels()[which](*args))[: sel.size]))
        return out

    def summary(self, x: np.ndarray, pairs=None) -> dict:
        """Contact state at ``x`` (n, 3) from the active pairs alone (``pairs``: those of
        :meth:`pairs` at ``x``, if at hand): ``pairs`` (active slaves), ``max_overlap_m``,
        ``force_N`` (the total normal force, sum of k A g) and ``energy_J`` (sum of
        k A g^2 / 2, the energy of :meth:`energy` without its kernel call)."""
        slave, _, _, gap0, _, _ = self.pairs(x) if pairs is None else pairs
        w = self.stiffness * self.area[slave]
        return {"pairs": int(len(gap0)),
                "max_overlap_m": float(gap0.max()) if len(gap0) else 0.0,
                "force_N": float(np.sum(w * gap0)),
                "energy_J": float(np.sum(0.5 * w * gap0 ** 2))}

    def energy(self, x: np.ndarray) -> float:
        """Contact energy (J) at deformed positions ``x`` (n, 3)."""
        return float(sum(np.sum(e) for _, e in self._evaluate(x, 0)))

    def forces(self, x: np.ndarray) -> np.ndarray:
        """Gradient (3 n,) N of the contact energy at ``x`` (n, 3), without the Hessian
        (the first item of :meth:`forces_and_stiffness`)."""
        return _gradient(self._evaluate(x, 1), 3 * len(x))

    def forces_and_stiffness(self, x: np.ndarray, psd: bool | str = False):
        """(gradient (3 n,) N, Hessian (3 n, 3 n) CSR N/m, summary dict) at ``x`` (n, 3);
        with ``psd`` a fourth item, the same assembly of each pair's Hessian with its
        negative eigenvalues set to zero (positive semi-definite: for damping); with
        ``psd="deferred"`` a zero-argument function that assembles it when called.

        The summary has ``pairs`` (active slaves), ``max_overlap_m`` and ``force_N`` (the
        total normal contact force, sum of k A g)."""
        import scipy.sparse as sp

        from shellgrip.shell.model import psd_part

        n3 = 3 * len(x)
        pairs = self.pairs(x)  # once for the gradient and the Hessian
        summary = self.summary(x, pairs)
        del summary["energy_J"]
        grads = self._evaluate(x, 1, pairs)
        if not grads:
            empty = sp.csr_matrix((n3, n3))
            kp = (lambda: empty) if psd == "deferred" else empty
            return (np.zeros(n3), empty, summary) + ((kp,) if psd else ())
        grad = _gradient(grads, n3)
        rows, cols, blocks = [], [], []
        for verts, H in self._evaluate(x, 2, pairs):
            dofs = _vertex_dofs(verts)
            nd = dofs.shape[1]
            rows.append(np.repeat(dofs, nd, axis=1).ravel())
            cols.append(np.tile(dofs, (1, nd)).ravel())
            blocks.append(H)
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        K = sp.csr_matrix((np.concatenate([H.ravel() for H in blocks]), (rows, cols)),
                          shape=(n3, n3))
        if not psd:
            return grad, K, summary

        def positive_part():
            vals = np.concatenate([psd_part(H).ravel() for H in blocks])
            return sp.csr_matrix((vals, (rows, cols)), shape=(n3, n3))

        return grad, K, summary, (positive_part if psd == "deferred" else positive_part())


def gripper_contact(mesh, part: np.ndarray, h: float, t: float, stiffness: float,
                    self_contact: bool = True, exclusion: float | None = None
                    ) -> PenaltyContact:
    """The gripper's contact groups: film vertices against shell triangles and shell
    vertices against film triangles (clearance (h + t) / 2), and, with ``self_contact``,
    shell vertices against shell triangles (clearance h: the lobes meeting).

    Exclusion by reference distance: shell-shell pairs whose triangle centroid lies within
    ``exclusion`` (m; default 1.5 median edge lengths + 2 h: a shell vertex's own and
    next-ring triangles) are never formed; film-shell pairs only where the vertex lies
    within h + t (twice the clearance) of the triangle itself, i.e. where the two meet by
    construction at the joint.  The corner next to the joint closes in real deflations of
    thick shells and must stay in contact there (a centroid rule took the first film ring
    off the first shell row and let the corner fold through: docs/deflation.md,
    session 13)."""
    part = np.asarray(part)
    tri = mesh.triangles
    shell_t = np.flatnonzero(part == 0)
    film_t = np.flatnonzero(part == 1)
    shell_v = np.unique(tri[shell_t])
    film_v = np.setdiff1d(np.unique(tri[film_t]), shell_v)
    shell_only = np.setdiff1d(shell_v, np.unique(tri[film_t]))
    joint = h + t
    groups = [ContactGroup(film_v, shell_t, 0.5 * (h + t), "film-shell", joint, "surface"),
              ContactGroup(shell_only, film_t, 0.5 * (h + t), "shell-film", joint, "surface")]
    if self_contact:
        groups.append(ContactGroup(shell_only, shell_t, h, "shell-shell"))
    areas = mesh.triangle_areas()
    lumped = np.zeros(mesh.n_points)
    for k in range(3):
        np.add.at(lumped, tri[:, k], areas / 3.0)
    if exclusion is None:
        exclusion = 1.5 * float(np.median(mesh.edge_lengths())) + 2.0 * h
    return PenaltyContact(tuple(groups), stiffness, lumped, np.array(mesh.points),
                          np.array(tri), exclusion)
