"""Structured triangulations: mapped grids (plates, cylinder and sphere patches) and the
ring meshes of domes, disks and the closed gripper.

Every generator returns a :class:`~shellgrip.mesh.core.Mesh` whose triangles are oriented
counter-clockwise about the outward normal (for a dome: away from the sphere centre; for
the gripper: away from the cavity).
"""

from __future__ import annotations

import math

import numpy as np

from shellgrip.mesh.core import Mesh

_PATTERNS = ("alternating", "right", "left", "crossed")


def _check_count(name: str, value: int, minimum: int) -> None:
    if not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")


def mapped_grid(mapping, nu: int, nv: int, pattern: str = "alternating") -> Mesh:
    """Triangulate the image of the unit square under ``mapping``.

    Args:
        mapping: vectorised function ``(U, V) -> (..., 3)`` of arrays in [0, 1] (m).
        nu, nv: number of cells along u and v.
        pattern: cell split: ``"alternating"`` (diagonals alternate, a chevron pattern),
            ``"right"``/``"left"`` (all diagonals one way) or ``"crossed"`` (a centre node
            and four triangles per cell).

    The triangles are oriented about d(mapping)/du x d(mapping)/dv.  Node sets ``u0``,
    ``u1``, ``v0``, ``v1`` hold the four sides, each ordered along the side.
    """
    _check_count("nu", nu, 1)
    _check_count("nv", nv, 1)
    if pattern not in _PATTERNS:
        raise ValueError(f"pattern must be one of {_PATTERNS}, got {pattern!r}")
    u = np.linspace(0.0, 1.0, nu + 1)
    v = np.linspace(0.0, 1.0, nv + 1)
    U, V = np.meshgrid(u, v, indexing="ij")
    pts = np.asarray(mapping(U.ravel(), V.ravel()), float).reshape(-1, 3)

    def node(i, j):
        return i * (nv + 1) + j

    I, J = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    I, J = I.ravel(), J.ravel()
    a, b, c, d = node(I, J), node(I + 1, J), node(I + 1, J + 1), node(I, J + 1)
    if pattern == "crossed":
        centre = np.asarray(
            mapping((I + 0.5) / nu, (J + 0.5) / nv), float
        ).reshape(-1, 3)
        e = len(pts) + np.arange(len(I))
        pts = np.vstack([pts, centre])
        tri = np.concatenate(
            [np.stack([a, b, e], 1), np.stack([b, c, e], 1), np.stack([c, d, e], 1),
             np.stack([d, a, e], 1)]
        )
    else:
        if pattern == "right":
            flip = np.zeros(len(I), bool)
        elif pattern == "left":
            flip = np.ones(len(I), bool)
        else:
            flip = (I + J) % 2 == 1
        t1 = np.where(flip[:, None], np.stack([a, b, d], 1), np.stack([a, b, c], 1))
        t2 = np.where(flip[:, None], np.stack([b, c, d], 1), np.stack([a, c, d], 1))
        tri = np.concatenate([t1, t2])
    sets = {
        "u0": node(0, np.arange(nv + 1)),
        "u1": node(nu, np.arange(nv + 1)),
        "v0": node(np.arange(nu + 1), 0),
        "v1": node(np.arange(nu + 1), nv),
    }
    # triangles are counter-clockwise in the (u, v) plane: normals follow f_u x f_v
    return Mesh(pts, tri, sets)


def plate_mesh(Lx: float, Ly: float, nx: int, ny: int, pattern: str = "alternating") -> Mesh:
    """Flat rectangle [0, Lx] x [0, Ly] in the plane z = 0, normal +z (m)."""
    return mapped_grid(
        lambda u, v: np.stack([u * Lx, v * Ly, 0.0 * u], -1), nx, ny, pattern
    )


def cylinder_patch_mesh(
    R: float, L: float, phi0: float, phi1: float, n_circ: int, n_len: int,
    pattern: str = "alternating",
) -> Mesh:
    """Cylinder patch, axis along y: (R sin phi, y, R cos phi), phi in [phi0, phi1] (rad),
    y in [0, L] (m); normal outward.  Sets ``u0``/``u1`` are the straight edges phi0/phi1,
    ``v0``/``v1`` the curved ends y = 0 / y = L."""
    return mapped_grid(
        lambda u, v: np.stack(
            [R * np.sin(phi0 + u * (phi1 - phi0)), v * L, R * np.cos(phi0 + u * (phi1 - phi0))],
            -1,
        ),
        n_circ, n_len, pattern,
    )


def sphere_patch_mesh(
    R: float, colat0: float, colat1: float, az0: float, az1: float, n_merid: int,
    n_circ: int, pattern: str = "alternating",
) -> Mesh:
    """Sphere patch of radius R centred at the origin, colatitude in [colat0, colat1] and
    azimuth in [az0, az1] (rad), normal outward.  ``u0``/``u1``: the colatitude edges,
    ``v0``/``v1``: the azimuth edges."""

    def f(u, v):
        p = colat0 + u * (colat1 - colat0)
        a = az0 + v * (az1 - az0)
        return np.stack([R * np.sin(p) * np.cos(a), R * np.sin(p) * np.sin(a), R * np.cos(p)], -1)

    return mapped_grid(f, n_merid, n_circ, pattern)


def _ring_counts(radii: np.ndarray, n_base: int, minimum: int, multiple: int) -> np.ndarray:
    """Nodes per ring in proportion to the ring radius, rounded to a multiple."""
    scale = n_base / radii.max()
    n = multiple * np.round(radii * scale / multiple).astype(int)
    return np.maximum(n, minimum)


def _zip_rings(a_idx, a_ang, b_idx, b_ang) -> list[tuple[int, int, int]]:
    """Triangulate the band between two closed rings by merging their angles.

    Returns triangles (unoriented) covering the band once: len(a) + len(b) of them.
    """
    na, nb = len(a_idx), len(b_idx)
    two_pi = 2.0 * math.pi
    # start ring b at the node nearest in angle to a[0]
    k0 = int(np.argmin(np.abs(np.angle(np.exp(1j * (b_ang - a_ang[0]))))))
    a_un = a_ang[0] + np.mod(a_ang - a_ang[0], two_pi)
    a_un = np.append(a_un, a_un[0] + two_pi)
    b_rot = np.roll(b_ang, -k0)
    b_idx_rot = np.roll(b_idx, -k0)
    b_un = b_rot[0] + np.mod(b_rot - b_rot[0], two_pi)
    if b_un[0] - a_un[0] > math.pi:
        b_un -= two_pi
    b_un = np.append(b_un, b_un[0] + two_pi)
    tris = []
    i = k = 0
    while i < na or k < nb:
        adv_a = k >= nb or (i < na and a_un[i + 1] <= b_un[k + 1])
        if adv_a:
            tris.append((a_idx[i % na], a_idx[(i + 1) % na], b_idx_rot[k % nb]))
            i += 1
        else:
            tris.append((a_idx[i % na], b_idx_rot[(k + 1) % nb], b_idx_rot[k % nb]))
            k += 1
    return tris


def _orient(points: np.ndarray, tri: np.ndarray, outward) -> np.ndarray:
    """Flip triangles whose normal points against ``outward(centroids)`` (m, 3)."""
    p = points[tri]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    flip = np.einsum("ij,ij->i", n, outward(p.mean(axis=1))) < 0
    tri = tri.copy()
    tri[flip] = tri[flip][:, [0, 2, 1]]
    return tri


def _graded(start: float, stop: float, n: int, grading: float) -> np.ndarray:
    """n+1 values from start to stop; spacing ratio first/last = ``grading``."""
    if not (math.isfinite(grading) and grading > 0):
        raise ValueError(f"grading must be a finite number > 0, got {grading!r}")
    if n == 1 or abs(grading - 1.0) < 1e-12:
        return np.linspace(start, stop, n + 1)
    q = grading ** (-1.0 / (n - 1))
    steps = q ** np.arange(n)
    return start + (stop - start) * np.concatenate([[0.0], np.cumsum(steps)]) / steps.sum()


def _edge_graded(length: float, s_edge: float, s_bulk: float, growth: float) -> np.ndarray:
    """Positions from 0 (the edge) to ``length``: the first interval ``s_edge``, each next
    one ``growth`` times longer up to ``s_bulk``, then uniform; all scaled by the one
    factor that makes them end at ``length`` exactly."""
    if not (math.isfinite(growth) and growth >= 1.0):
        raise ValueError(f"growth must be a finite number >= 1, got {growth!r}")
    if not (0.0 < s_edge <= s_bulk and math.isfinite(s_bulk)):
        raise ValueError(f"need 0 < edge spacing <= bulk spacing, got {s_edge!r}, {s_bulk!r}")
    steps, total, s = [], 0.0, s_edge
    while total + 0.5 * s < length:
        steps.append(s)
        total += s
        s = min(s * growth, s_bulk)
    steps = np.array(steps or [length])
    return np.concatenate([[0.0], np.cumsum(steps)]) * (length / steps.sum())


def _local_spacing(pos: np.ndarray) -> np.ndarray:
    """Spacing at each position of an increasing sequence: the mean of the neighbouring
    intervals (the one interval at either end)."""
    d = np.diff(pos)
    return np.concatenate([[d[0]], 0.5 * (d[:-1] + d[1:]), [d[-1]]])


def _counts_from_spacing(radii, spacing, aspect: float, minimum: int, multiple: int):
    """Nodes per ring so that the ring's spacing is ``aspect`` times the local spacing
    across the rings, rounded to a multiple."""
    n = multiple * np.round(2 * math.pi * radii / (aspect * spacing) / multiple).astype(int)
    return np.maximum(n, minimum)


def dome_mesh(
    R: float,
    theta: float,
    n_circ: int = 64,
    n_merid: int = 16,
    valve_angle: float = math.radians(2.0),
    pole: bool = False,
    grading: float = 1.0,
    ring_multiple: int = 4,
    end_refinement: float = 0.0,
    coarsening: float = 1.0,
    growth: float = 1.25,
    pole_rings: int = 0,
) -> Mesh:
    """Spherical cap of radius R (m), cap angle ``theta`` (rad) about +z, pole at the top.

    Rings of nodes at colatitudes from ``valve_angle`` (the edge of the polar hole, node
    set ``"valve"``) to ``theta`` (the base, node set ``"base"``, ``n_circ`` nodes in
    angular order starting on the +x axis).  Rings carry a node count proportional to
    their radius (a multiple of ``ring_multiple``), so triangles stay near-equilateral;
    neighbouring rings are zipped by angle.  ``grading`` is the ratio of the meridional
    spacing at the pole side to that at the base (> 1 refines towards the base).
    ``end_refinement`` = a in [0, 1) refines both ends instead: the meridional spacing
    varies as 1 - a cos(2 pi s) along the meridian (s in [0, 1]), so the ends get
    (1 - a)/(1 + a) of the spacing in the middle.

    ``pole_rings`` = k adds k rings inside the first meridional interval, at 1/2^k ..
    1/2 of it from the valve edge: a refinement of the valve edge alone (the tilt mode
    about a small clamp lives there), the rest of the meridian unchanged.

    With ``pole=True`` the cap is closed by a polar node; the valve set is then the pole
    and the first ring (at ``valve_angle``), a clamped region rather than a hole edge.

    ``coarsening`` > 1 grades the mesh away from the base instead (``n_merid``,
    ``grading`` and ``end_refinement`` are then not used): square cells of the base
    ring's spacing s = 2 pi R sin(theta) / n_circ at the base, each next ring's
    meridional spacing ``growth`` times the previous one up to ``coarsening`` s, and
    every ring's node count from its local meridional spacing (square cells throughout),
    so the rings get fewer nodes away from the base faster than their radius shrinks.
    """
    _check_count("n_circ", n_circ, 8)
    _check_count("n_merid", n_merid, 1)
    if not (0.0 < theta <= math.pi):
        raise ValueError(f"theta must lie in (0, pi] rad, got {theta!r}")
    if not (0.0 < valve_angle < theta):
        raise ValueError(
            f"valve_angle must lie in (0, theta) = (0, {theta:.4g}) rad, got {valve_angle!r}"
        )
    if n_circ % ring_multiple:
        raise ValueError(f"n_circ = {n_circ} must be a multiple of ring_multiple = {ring_multiple}")
    if not (isinstance(pole_rings, (int, np.integer)) and 0 <= pole_rings <= 10):
        raise ValueError(f"pole_rings must be an integer in 0..10, got {pole_rings!r}")
    if not (0.0 <= end_refinement < 1.0):
        raise ValueError(f"end_refinement must lie in [0, 1), got {end_refinement!r}")
    if coarsening != 1.0:
        if not (math.isfinite(coarsening) and coarsening > 1.0):
            raise ValueError(f"coarsening must be a finite number >= 1, got {coarsening!r}")
        s_base = 2 * math.pi * R * math.sin(theta) / n_circ
        arc = _edge_graded(R * (theta - valve_angle), s_base, coarsening * s_base, growth)
        colat = theta - arc[::-1] / R
        colat[0] = valve_angle
    elif end_refinement > 0.0:
        sv = np.linspace(0.0, 1.0, n_merid + 1)
        sv = sv - end_refinement * np.sin(2 * math.pi * sv) / (2 * math.pi)
        colat = valve_angle + (theta - valve_angle) * sv
    else:
        colat = _graded(valve_angle, theta, n_merid, grading)
    if pole_rings:
        # extra rings in the first interval at 1/2^k of it: refines the valve edge alone
        frac = 0.5 ** np.arange(pole_rings, 0, -1)
        colat = np.concatenate([colat[:1], colat[0] + (colat[1] - colat[0]) * frac,
                                colat[1:]])
    radii = R * np.sin(colat)
    if coarsening != 1.0:
        counts = _counts_from_spacing(radii, R * _local_spacing(colat), 1.0,
                                      max(ring_multiple, 8), ring_multiple)
        counts[-1] = n_circ
    else:
        counts = _ring_counts(radii, n_circ, max(ring_multiple, 8), ring_multiple)
    if abs(math.sin(theta) - np.sin(colat).max()) < 1e-12:
        counts[-1] = n_circ
    pts = []
    rings = []
    start = 0
    if pole:
        pts.append(np.array([[0.0, 0.0, R]]))
        start = 1
    ang_list = []
    for j, (phi, n) in enumerate(zip(colat, counts, strict=True)):
        offset = 0.5 * ((len(colat) - 1 - j) % 2)
        ang = 2.0 * math.pi * (np.arange(n) + offset) / n
        ring = np.stack(
            [R * math.sin(phi) * np.cos(ang), R * math.sin(phi) * np.sin(ang),
             np.full(n, R * math.cos(phi))], 1
        )
        rings.append(start + np.arange(n))
        ang_list.append(ang)
        pts.append(ring)
        start += n
    points = np.vstack(pts)
    tris: list = []
    if pole:
        r0 = rings[0]
        tris += [(0, r0[k], r0[(k + 1) % len(r0)]) for k in range(len(r0))]
    for j in range(len(rings) - 1):
        tris += _zip_rings(rings[j], ang_list[j], rings[j + 1], ang_list[j + 1])
    tri = _orient(points, np.array(tris, dtype=np.int64), lambda c: c)
    valve = np.concatenate([[0], rings[0]]) if pole else rings[0]
    return Mesh(points, tri, {"valve": valve, "base": rings[-1]})


def disk_mesh(
    radius: float, n_circ: int = 64, n_rad: int = 8, z: float = 0.0, normal_sign: float = 1.0,
    ring_multiple: int = 4, base_angles: np.ndarray | None = None, grading: float = 1.0,
    coarsening: float = 1.0, growth: float = 1.25,
) -> Mesh:
    """Flat disk of the given radius (m) in the plane ``z``, centre node 0, outer ring
    (node set ``"rim"``, ``n_circ`` nodes from the +x axis).  Oriented about
    ``normal_sign * e_z``.  ``grading`` is the ratio of the radial spacing at the centre
    to that at the rim (> 1 refines towards the rim).

    ``coarsening`` > 1 grades the rings away from the rim instead (``n_rad`` and
    ``grading`` are then not used): the radial spacing at the rim is 4 radius / n_circ
    (that of n_circ / 4 uniform rings), each next ring's ``growth`` times the previous
    one up to ``coarsening`` times the rim's, and every ring's node count gives it a
    circumferential spacing pi / 2 times its local radial spacing (the cell shape of the
    uniform rings at the rim)."""
    _check_count("n_circ", n_circ, 8)
    _check_count("n_rad", n_rad, 1)
    if coarsening != 1.0:
        if not (math.isfinite(coarsening) and coarsening > 1.0):
            raise ValueError(f"coarsening must be a finite number >= 1, got {coarsening!r}")
        s_rim = 4.0 * radius / n_circ
        r = radius - _edge_graded(radius, s_rim, coarsening * s_rim, growth)[::-1]
        counts = _counts_from_spacing(r, _local_spacing(r), 0.5 * math.pi, 6, ring_multiple)
        r, counts = r[1:], counts[1:]
    else:
        r = _graded(0.0, radius, n_rad, grading)[1:]
        counts = _ring_counts(r, n_circ, 6, ring_multiple)
    counts[-1] = n_circ
    pts = [np.array([[0.0, 0.0, z]])]
    rings, angs = [], []
    start = 1
    for j, (rj, n) in enumerate(zip(r, counts, strict=True)):
        offset = 0.5 * ((len(r) - 1 - j) % 2)
        ang = 2.0 * math.pi * (np.arange(n) + offset) / n
        if j == len(r) - 1 and base_angles is not None:
            ang = np.asarray(base_angles, float)
        pts.append(np.stack([rj * np.cos(ang), rj * np.sin(ang), np.full(n, z)], 1))
        rings.append(start + np.arange(n))
        angs.append(ang)
        start += n
    points = np.vstack(pts)
    r0 = rings[0]
    tris = [(0, r0[k], r0[(k + 1) % len(r0)]) for k in range(len(r0))]
    for j in range(len(rings) - 1):
        tris += _zip_rings(rings[j], angs[j], rings[j + 1], angs[j + 1])
    tri = _orient(points, np.array(tris, dtype=np.int64),
                  lambda c: np.broadcast_to([0.0, 0.0, normal_sign], c.shape))
    return Mesh(points, tri, {"centre": [0], "rim": rings[-1]})


def gripper_mesh(
    R: float, theta: float = math.pi / 2, n_circ: int = 64, n_merid: int = 16,
    n_film: int = 8, valve_angle: float = math.radians(2.0), grading: float = 1.0,
    coarsening: float = 1.0, growth: float = 1.25,
) -> tuple[Mesh, np.ndarray]:
    """Closed gripper: spherical cap (with its polar valve region) plus the flat film at
    its base, sharing the base ring nodes (the crease).

    ``coarsening`` > 1 grades both parts away from the equator (``dome_mesh`` and
    ``disk_mesh`` with the same ``coarsening`` and ``growth``; ``n_merid``, ``n_film``
    and ``grading`` are then not used): ``n_circ`` nodes on the equator, cells that grow
    towards the pole and the film centre up to ``coarsening`` times the equator's.

    Returns ``(mesh, part)``: ``part`` (m,) is 0 for shell triangles and 1 for film
    triangles.  Node sets: ``valve``, ``equator`` (the shared ring), ``film_centre``.
    Normals point out of the cavity.
    """
    dome = dome_mesh(R, theta, n_circ, n_merid, valve_angle, pole=True, grading=grading,
                     coarsening=coarsening, growth=growth)
    base = dome.node_sets["base"]
    zb = R * math.cos(theta)
    ang = np.arctan2(dome.points[base, 1], dome.points[base, 0])
    film = disk_mesh(R * math.sin(theta), n_circ, n_film, z=zb, normal_sign=-1.0,
                     base_angles=np.mod(ang, 2 * math.pi), coarsening=coarsening,
                     growth=growth)
    rim = film.node_sets["rim"]
    # renumber the film: its rim nodes become the dome's base nodes
    new = np.empty(film.n_points, np.int64)
    interior = np.setdiff1d(np.arange(film.n_points), rim)
    new[interior] = dome.n_points + np.arange(len(interior))
    new[rim] = base
    points = np.vstack([dome.points, film.points[interior]])
    tri = np.vstack([dome.triangles, new[film.triangles]])
    part = np.concatenate([np.zeros(dome.n_triangles, int), np.ones(film.n_triangles, int)])
    mesh = Mesh(points, tri, {"valve": dome.node_sets["valve"], "equator": base,
                              "film_centre": new[film.node_sets["centre"]]})
    return mesh, part
