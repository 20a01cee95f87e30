"""Penalty contact (shellgrip.shell.contact.PenaltyContact): derivatives and enforcement.

A clamped film disk is pushed by pressure towards a thicker clamped disk a gap g0 above
it.  Without contact its centre travels past the upper disk; with contact the film stops
at the clearance (half the sum of the thicknesses) below the upper disk, which it pushes
up, the overlap staying below p / k (the penalty's own estimate for a contact pressure at
most the applied one).
"""

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from shellgrip.materials import ECOFLEX_00_30
from shellgrip.mesh.core import merge_meshes
from shellgrip.mesh.generators import disk_mesh
from shellgrip.shell.contact import ContactGroup, PenaltyContact
from shellgrip.shell.loads import follower_pressure_load, follower_pressure_stiffness
from shellgrip.shell.model import ShellModel, Supports

R, T, G0 = 0.02, 1.0e-3, 3.0e-3


def _setup(stiff_thickness=2e-3):
    low = disk_mesh(R, 16, 4, z=0.0, normal_sign=-1.0)
    up = disk_mesh(R, 16, 4, z=G0, normal_sign=1.0)
    mesh = merge_meshes(low, up)
    n_low = low.n_points
    tri_up = np.flatnonzero(mesh.triangles.min(axis=1) >= n_low)
    tri_low = np.setdiff1d(np.arange(mesh.n_triangles), tri_up)
    thick = np.where(np.isin(np.arange(mesh.n_triangles), tri_up), stiff_thickness, T)
    # one material: the stiff disk gets its stiffness from its thickness (bending ~ h^3)
    model = ShellModel(mesh, ECOFLEX_00_30, thick, Supports(clamped=mesh.node_sets["rim"]))
    film_v = np.setdiff1d(np.unique(mesh.triangles[tri_low]), mesh.node_sets["rim"])
    clearance = 0.5 * (T + stiff_thickness)
    area = np.zeros(mesh.n_points)
    for k in range(3):
        np.add.at(area, mesh.triangles[:, k], mesh.triangle_areas() / 3.0)
    k_pen = ECOFLEX_00_30.E / T
    contact = PenaltyContact((ContactGroup(film_v, tri_up, clearance, "film-plate"),),
                             k_pen, area, np.array(mesh.points), np.array(mesh.triangles),
                             exclusion=0.0)
    return model, contact, tri_low, clearance


def _solve(model, contact, tri_low, p, use_contact):
    d = np.zeros(model.ndof)
    free = model.free
    n3 = 3 * model.mesh.n_points
    def residual(d, p_k, with_tangent):
        r = model.gradient(d) - follower_pressure_load(model, d, p_k, tri_low)
        K = None
        if with_tangent:
            K = model.hessian(d) - follower_pressure_stiffness(model, d, p_k, tri_low)
        if use_contact:
            gc, Kc, _ = contact.forces_and_stiffness(model.deformed_points(d))
            r = r.copy()
            r[:n3] += gc
            if with_tangent:
                K = K + _restrict(Kc, model, free)
        return r[free], K

    for p_k in np.geomspace(0.5, p, 20):  # a flat film is very soft at first
        r, K = residual(d, p_k, True)
        for _ in range(40):
            step = spla.spsolve(K.tocsc(), -r)
            # residual backtracking: a Newton step can switch many contacts on or off
            alpha = 1.0
            while True:
                trial = d.copy()
                trial[free] += alpha * step
                r_new, _ = residual(trial, p_k, False)
                if np.linalg.norm(r_new) < np.linalg.norm(r) or alpha < 1e-3:
                    break
                alpha *= 0.5
            d = trial
            if np.linalg.norm(alpha * step) < 1e-12 + 1e-9 * np.linalg.norm(d[free]):
                break
            r, K = residual(d, p_k, True)
        else:
            raise AssertionError(f"no convergence at p = {p_k}")
    return d


def _restrict(Kc, model, free):
    import scipy.sparse as sp

    n3 = Kc.shape[0]
    full = sp.block_diag([Kc, sp.csr_matrix((model.ndof - n3, model.ndof - n3))]).tocsr()
    return full[free][:, free]


def test_contact_derivatives_match_finite_differences():
    model, contact, _, c = _setup()
    rng = np.random.default_rng(3)
    x = np.array(model.mesh.points)
    lower = x[:, 2] < 1e-9
    x[lower, 2] += G0 - c + 0.3 * c * rng.random(lower.sum())  # overlapping by 0..0.3 c
    x += 1e-5 * rng.standard_normal(x.shape)
    g, K, summary = contact.forces_and_stiffness(x)
    assert summary["pairs"] > 10
    # the summary from the pairs alone: the same energy as the JAX kernel's
    assert contact.summary(x)["energy_J"] == pytest.approx(contact.energy(x), rel=1e-12)
    assert {k: v for k, v in contact.summary(x).items() if k != "energy_J"} == summary
    dx = 1e-6 * rng.standard_normal(x.shape)
    eps = 1e-3
    ep, em = contact.energy(x + eps * dx), contact.energy(x - eps * dx)
    assert (ep - em) / (2 * eps) == pytest.approx(g @ dx.ravel(), rel=1e-6)
    gp = contact.forces_and_stiffness(x + eps * dx)[0]
    gm = contact.forces_and_stiffness(x - eps * dx)[0]
    np.testing.assert_allclose((gp - gm) / (2 * eps), K @ dx.ravel(), rtol=1e-5,
                               atol=1e-8 * np.abs(K @ dx.ravel()).max())
    # the damping stiffness: positive semi-definite, the same eager or deferred
    Kp = contact.forces_and_stiffness(x, psd=True)[3]
    later = contact.forces_and_stiffness(x, psd="deferred")[3]
    np.testing.assert_array_equal(later().toarray(), Kp.toarray())
    lam = np.linalg.eigvalsh(Kp.toarray())
    assert lam.min() > -1e-9 * lam.max()


def test_film_stops_at_the_plate():
    model, contact, tri_low, c = _setup()
    p = 40.0  # Pa: drives the free film centre past the plate (about 2 g0)
    free_run = _solve(model, contact, tri_low, p, use_contact=False)
    assert model.displacements(free_run)[0, 2] > G0 - 0.5 * c  # deep into the upper disk
    d = _solve(model, contact, tri_low, p, use_contact=True)
    x = model.deformed_points(d)
    _, _, _, overlap, _, _ = contact.pairs(x)
    assert len(overlap) > 0
    # contact pressure <= p, so the overlap <= p / k (plus the plate's own give)
    assert overlap.max() < 1.5 * p / contact.stiffness
    assert overlap.max() < 0.05 * c
    # the film centre stays below the (deformed) upper disk's underside face
    top = int(np.argmin(np.linalg.norm(model.mesh.points - [0.0, 0.0, G0], axis=1)))
    assert x[top, 2] > G0  # the upper disk was pushed up: the contact carries load
    assert x[0, 2] < x[top, 2] - c + 0.05 * c


def test_gripper_contact_is_idle_at_rest_and_catches_a_film_pushed_through_the_shell():
    """The exclusion radius must keep a vertex's own neighbours out (no contact in the
    rest state) without excluding the real contacts: the film pushed up to the shell's
    pole region must be caught."""
    import math

    from shellgrip.mesh import gripper_mesh
    from shellgrip.shell.contact import gripper_contact

    R = 0.025
    for (h, t), n in [((1.3e-3, 1.2e-3), 16), ((1.3e-3, 1.2e-3), 32), ((2.5e-3, 2.5e-4), 16),
                      ((1.25e-4, 2.25e-3), 32)]:
        mesh, part = gripper_mesh(R, math.pi / 2, n, n // 4, n // 4)
        c = gripper_contact(mesh, part, h, t, stiffness=1e7)
        assert len(c.pairs(np.array(mesh.points))[0]) == 0
        x = np.array(mesh.points)
        film = np.setdiff1d(np.unique(mesh.triangles[part == 1]), mesh.node_sets["equator"])
        # lift the film as a cap reaching just inside the shell's mid-surface
        r = np.hypot(x[film, 0], x[film, 1])
        x[film, 2] = np.sqrt(np.maximum(R**2 - r**2, 0.0)) - 0.3 * (h + t)
        slaves = c.pairs(x)[0]
        caught = np.intersect1d(slaves, film)
        assert len(caught) > 0.5 * len(film)


def test_the_closing_joint_corner_is_caught_by_the_first_shell_row():
    """The film's first ring folded up against the shell next to the joint (the corner
    closed, the film's mid-surface c / 2 inside the shell's, c the clearance) is in
    contact with the shell triangle it lies on.  With the session-12 exclusion (2 (h + t)
    from the triangle's centroid) the first ring never met the first shell row: thick
    designs' corners closed through the shell late in the stroke (docs/deflation.md,
    session 13)."""
    import math

    from shellgrip.mesh import gripper_mesh
    from shellgrip.shell.contact import _point_triangle, gripper_contact

    R = 0.025
    for (h, t), n in [((2.5e-3, 2.5e-3), 16), ((1.075e-3, 2.5e-3), 20),
                      ((7.6e-4, 2.4e-3), 24)]:
        mesh, part = gripper_mesh(R, math.pi / 2, n, n // 4, n // 4)
        con = gripper_contact(mesh, part, h, t, stiffness=1e7)
        c = 0.5 * (h + t)
        x = np.array(mesh.points)
        film = np.setdiff1d(np.unique(mesh.triangles[part == 1]), mesh.node_sets["equator"])
        r = np.hypot(x[film, 0], x[film, 1])
        ring = film[r > r.max() - 1e-9]  # the ring next to the joint
        s = R - r.max()  # its distance from the joint
        phi = np.arctan2(x[ring, 1], x[ring, 0])
        # fold it up onto the shell: the nearest point of the faceted mid-surface to
        # elevation s / R, then c / 2 inside along that facet's normal
        on = R * np.c_[np.cos(s / R) * np.cos(phi), np.cos(s / R) * np.sin(phi),
                       np.sin(s / R) * np.ones_like(phi)]
        P = x[mesh.triangles[part == 0]]
        nrm = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        for v, p in zip(ring, on, strict=True):
            pr = np.repeat(p[None], len(P), 0)
            q = _point_triangle(pr, P[:, 0], P[:, 1], P[:, 2])
            k = int(np.argmin(np.linalg.norm(pr - q, axis=1)))
            x[v] = q[k] - 0.5 * c * nrm[k]
        slave, _, _, overlap, _, _ = con.pairs(x)
        got = dict(zip(slave.tolist(), overlap.tolist(), strict=True))
        for v in ring:
            assert v in got, (h, t, n, v)
            # the triangle it lies on is found: overlap c / 2 (to the soft minimum's
            # eps log K, eps = 0.02 c)
            assert got[v] == pytest.approx(0.5 * c, abs=0.1 * c), (h, t, n, v)


def _full_width(contact, x):
    """Gradient and dense Hessian of the contact energy with every slave's kernel row at
    the full NEAREST width (the evaluation before the rows were cut to WIDTHS)."""
    from shellgrip.shell.contact import _kernels

    slave, cand, mask, _, c, sigma = contact.pairs(x)
    verts = np.column_stack([slave, contact.triangles[cand].reshape(len(slave), -1)])
    args = (x[verts].reshape(len(slave), -1), mask, contact.stiffness * contact.area[slave],
            c, sigma, contact.smoothing * c)
    g, H = (np.asarray(_kernels()[k](*args)) for k in (1, 2))
    dofs = (3 * verts[:, :, None] + np.arange(3)).reshape(len(slave), -1)
    n3 = 3 * len(x)
    grad = np.bincount(dofs.ravel(), g.ravel(), minlength=n3)
    K = np.zeros((n3, n3))
    for d, h in zip(dofs, H, strict=True):
        np.add.at(K, (d[:, None], d[None, :]), h)  # padding repeats the nearest's vertices
    return grad, K, mask.sum(axis=1)


def test_kernel_rows_cut_to_their_candidates_change_nothing():
    # slaves with 4-6 candidates (film against plate), 3 and 8 (at a fan's vertex) and 1
    # (under a face): every width of WIDTHS in use, each equal to the full-width
    # evaluation
    from shellgrip.shell.contact import NEAREST, WIDTHS

    model, contact, _, c = _setup()
    rng = np.random.default_rng(5)
    x = np.array(model.mesh.points)
    lower = x[:, 2] < 1e-9
    x[lower, 2] += G0 - c + 0.3 * c * rng.random(lower.sum())
    x += 1e-5 * rng.standard_normal(x.shape)
    cf = 1e-3

    def fan(n):  # a slave under the centre of a flat fan of n triangles: n candidates
        ang = 2 * np.pi * np.arange(n) / n
        pts = np.vstack([[0.0, 0.0, 0.0], np.c_[0.01 * np.cos(ang), 0.01 * np.sin(ang),
                                                np.zeros(n)], [1e-5, 0.0, -0.9 * cf]])
        tri = np.array([[0, 1 + k, 1 + (k + 1) % n] for k in range(n)])
        return PenaltyContact((ContactGroup(np.array([n + 1]), np.arange(n), cf, "fan"),),
                              1e6, np.full(n + 2, 1e-6), pts.copy(), tri, 0.0), pts

    # and a slave under the middle of one of two large triangles: one candidate
    tri_x = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.05, 0.0], [0.05, 0.05, 0.0],
                      [0.01, 0.01, -0.9 * cf]])
    face = PenaltyContact((ContactGroup(np.array([4]), np.arange(2), cf, "face"),), 1e6,
                          np.full(5, 1e-6), tri_x.copy(), np.array([[0, 1, 2], [1, 3, 2]]),
                          0.0)
    counts = []
    for con, pts in ((contact, x), fan(3), fan(8), (face, tri_x)):
        g_ref, K_ref, count = _full_width(con, pts)
        counts.extend(count)
        g, K, _ = con.forces_and_stiffness(pts)
        scale = np.abs(K_ref).max()
        np.testing.assert_allclose(g, g_ref, rtol=1e-12, atol=1e-14 * np.abs(g_ref).max())
        np.testing.assert_allclose(K.toarray(), K_ref, rtol=1e-12, atol=1e-14 * scale)
        assert con.energy(pts) == pytest.approx(con.summary(pts)["energy_J"], rel=1e-12)
    used = {WIDTHS[int(np.searchsorted(WIDTHS, k))] for k in counts}
    assert used == set(WIDTHS) and max(WIDTHS) == NEAREST


def test_soft_minimum_takes_every_equally_near_triangle():
    # a slave just inside the clearance below the centre of a flat fan of 8 triangles:
    # all 8 are at the same distance (the shared vertex), so the soft minimum is
    # d - eps log 8 and the overlap c - d + eps log 8.  (Keeping only the 6 nearest, as
    # before session 11, gave eps log 6 and a force that kinked where the choice of 6
    # changed between Newton iterates.)
    from shellgrip.shell.contact import WINDOW

    n, c, delta = 8, 1e-3, 1e-4
    ang = 2 * np.pi * np.arange(n) / n
    points = np.vstack([[0.0, 0.0, 0.0], np.c_[0.01 * np.cos(ang), 0.01 * np.sin(ang),
                                                np.zeros(n)], [0.0, 0.0, -(c - delta)]])
    tri = np.array([[0, 1 + k, 1 + (k + 1) % n] for k in range(n)])  # normals +z
    contact = PenaltyContact((ContactGroup(np.array([n + 1]), np.arange(n), c, "fan"),),
                             1e6, np.full(n + 2, 1e-6), points.copy(), tri, exclusion=0.0)
    slave, _, mask, overlap, _, _ = contact.pairs(points)
    eps = contact.smoothing * c
    assert list(slave) == [n + 1] and mask.sum() == n
    assert overlap[0] == pytest.approx(delta + eps * np.log(n), rel=1e-9)
    # triangles beyond the window are left out: off-centre by 3 mm, the far side's
    # triangles are 2.2 mm further away than the one below the slave (WINDOW eps = 0.4 mm)
    assert WINDOW * eps < 2.2e-3
    points[-1, 0] = 3e-3
    _, _, mask, overlap, _, _ = contact.pairs(points)
    assert 0 < mask.sum() < n
    assert overlap[0] == pytest.approx(delta + eps * np.log(mask.sum()), rel=1e-6)


def test_a_large_master_triangle_is_found_behind_many_nearer_centroids():
    # session 12: a film vertex over the corner of a large shell triangle (16 clearances
    # long) whose centroid was the 13th nearest; the k-d tree took the 12 nearest
    # centroids, so the contact missed the triangle until the vertex was 0.73 c deep.
    # Here 16 small triangles 2 c away have nearer centroids than the large one.
    c, depth = 1e-3, 0.3e-3
    big = np.array([[0.0, 0.0, 0.0], [16 * c, 0.0, 0.0], [0.0, 16 * c, 0.0]])
    pts, tri = [big], [[0, 1, 2]]
    for k in range(16):
        a = 2 * np.pi * k / 16
        p0 = np.array([2 * c * np.cos(a) - 0.5 * c, 2 * c * np.sin(a) - 0.5 * c, -2 * c])
        pts.append(p0 + np.array([[0, 0, 0], [0.1 * c, 0, 0], [0, 0.1 * c, 0]]))
        tri.append([3 + 3 * k, 4 + 3 * k, 5 + 3 * k])
    slave = np.array([[0.2 * c, 0.2 * c, -(c - depth)]])  # below the big triangle's corner
    points = np.vstack(pts + [slave])
    tri = np.array(tri)
    s = len(points) - 1
    cen = points[tri].mean(axis=1)
    dist = np.linalg.norm(cen - points[s], axis=1)
    assert (dist < dist[0]).sum() >= 12  # the big triangle is beyond the 12 nearest centroids
    contact = PenaltyContact((ContactGroup(np.array([s]), np.arange(len(tri)), c, "big"),),
                             1e6, np.full(len(points), 1e-6), points.copy(), tri,
                             exclusion=0.0)
    slave_ids, cand, mask, overlap, _, _ = contact.pairs(points)
    assert list(slave_ids) == [s]
    assert cand[0, 0] == 0 and mask.sum() == 1  # the small ones are outside the window
    assert overlap[0] == pytest.approx(depth, rel=1e-9)


def _open_edge_patch(c):
    # a flat master square in x < 0 (normals +z), its open edge along x = 0, and one slave
    points = np.array([[-0.02, -0.01, 0.0], [0.0, -0.01, 0.0], [0.0, 0.01, 0.0],
                       [-0.02, 0.01, 0.0], [0.0, 0.0, 0.0]])
    tri = np.array([[0, 1, 2], [0, 2, 3]])
    return PenaltyContact((ContactGroup(np.array([4]), np.arange(2), c, "edge"),), 1e6,
                          np.full(5, 1e-6), points.copy(), tri, exclusion=0.0)


def test_a_committed_side_holds_beyond_an_open_edge():
    # session 14: a film vertex beyond the open rim of the shell surface (the joint) has its
    # closest point on the rim edge, and the offset from it lies almost in the master's
    # plane: the geometric side is the sign of a near-zero product.  Read afresh, the
    # overlap of a vertex 0.95 c from the edge jumps from 0.05 c to 1.95 c when it moves
    # 0.2 c across the plane; the committed side keeps it at 0.05 c.
    c = 1e-3
    contact = _open_edge_patch(c)
    below = np.array([np.sqrt(0.95**2 - 0.1**2) * c, 0.0, -0.1 * c])
    above = below * [1, 1, -1]
    x = np.array(contact.reference)

    def overlap(p):
        x[4] = p
        slave, _, _, g, _, sigma = contact.pairs(x)
        assert list(slave) == [4]
        return g[0], sigma[0]

    assert overlap(below) == pytest.approx((0.05 * c, -1.0), abs=1e-9 * c)
    assert overlap(above) == pytest.approx((1.95 * c, 1.0), abs=1e-9 * c)  # the jump
    x[4] = below
    contact.commit(x)
    assert contact.sides[0, 4] == -1 and np.count_nonzero(contact.sides) == 1
    assert overlap(above) == pytest.approx((0.05 * c, -1.0), abs=1e-9 * c)
    # the energy and its gradient use the committed side too (no jump in the force)
    x[4] = above
    f_above = contact.forces(x)[12:15]
    x[4] = below
    f_below = contact.forces(x)[12:15]
    assert np.linalg.norm(f_above) == pytest.approx(np.linalg.norm(f_below), rel=1e-6)
    assert np.linalg.norm(f_above) == pytest.approx(1e6 * 1e-6 * 0.05 * c, rel=1e-6)


def test_a_real_crossing_takes_the_geometric_side_and_leaving_forgets_it():
    c = 1e-3
    contact = _open_edge_patch(c)
    x = np.array(contact.reference)
    x[4] = [-0.005, -0.005, -0.5 * c]  # below one triangle, half a clearance deep
    contact.commit(x)
    assert contact.sides[0, 4] == -1
    # pushed through the mid-surface (0.1 c beyond it, within SIDE_ZONE c): the geometric
    # side, overlap c + d, so the penalty keeps pushing it back
    from shellgrip.shell.contact import SIDE_ZONE

    assert 0.1 < SIDE_ZONE
    x[4, 2] = 0.1 * c
    _, _, _, g, _, sigma = contact.pairs(x)
    assert sigma[0] == 1.0 and g[0] == pytest.approx(1.1 * c, rel=1e-9)
    # the same vertex 0.5 c beyond, outside the zone: the committed side (c - d)
    x[4, 2] = 0.5 * c
    _, _, _, g, _, sigma = contact.pairs(x)
    assert sigma[0] == -1.0 and g[0] == pytest.approx(0.5 * c, rel=1e-9)
    # a commit with the vertex beyond 3 clearances forgets its side
    x[4, 2] = -3.5 * c
    contact.commit(x)
    assert not np.any(contact.sides)
    with pytest.raises(ValueError, match="contact sides"):
        contact.restore_sides(np.full((1, 5), 2))
    with pytest.raises(ValueError, match="contact sides"):
        contact.restore_sides(np.zeros((2, 5)))
    contact.restore_sides(np.array([[0, 0, 0, 0, 1]]))
    assert contact.sides[0, 4] == 1


def test_neighbour_lists_change_no_pair(monkeypatch):
    # the film lifted in 40 steps from rest to a cap inside the shell (contact growing),
    # with jitter on every vertex: at every state the pairs from the reused neighbour
    # lists equal those of a fresh contact (which builds its lists at that state), array
    # for array; the lists are both reused and rebuilt along the way
    import dataclasses
    import math

    import shellgrip.shell.contact as contact_module
    from shellgrip.mesh import gripper_mesh

    R, h, t = 0.025, 1.3e-3, 1.2e-3
    mesh, part = gripper_mesh(R, math.pi / 2, 16, 4, 4)
    contact = contact_module.gripper_contact(mesh, part, h, t, stiffness=1e7)
    x0 = np.array(mesh.points)
    film = np.setdiff1d(np.unique(mesh.triangles[part == 1]), mesh.node_sets["equator"])
    cap = x0.copy()
    r = np.hypot(x0[film, 0], x0[film, 1])
    cap[film, 2] = np.sqrt(np.maximum(R**2 - r**2, 0.0)) - 0.3 * (h + t)
    builds = []
    search = contact_module.near_triangles
    monkeypatch.setattr(contact_module, "near_triangles",
                        lambda *a: builds.append(1) or search(*a))
    rng = np.random.default_rng(7)
    steps, rebuilt, active = 80, 0, 0
    for s in np.linspace(0.0, 1.0, steps + 1):
        x = x0 + s * (cap - x0) + 0.01 * (h + t) * rng.standard_normal(x0.shape)
        n0 = len(builds)
        got = contact.pairs(x)
        rebuilt += len(builds) - n0
        want = dataclasses.replace(contact).pairs(x)
        for a, b in zip(got, want, strict=True):
            np.testing.assert_array_equal(a, b)
        active = max(active, len(got[0]))
    assert active > 10
    # 3 groups: each list is rebuilt when any vertex has moved SKIN / 2 clearances
    # (0.6 mm) since; the film rises 0.3 mm per step here
    assert 3 < rebuilt < 3 * (steps + 1) / 2
