"""Film-shell gap monitor (shellgrip.shell.contact)."""

import math

import numpy as np
import pytest

from shellgrip.mesh import gripper_mesh
from shellgrip.shell.contact import _point_triangle, film_shell_gap


def test_point_triangle_matches_brute_force():
    rng = np.random.default_rng(0)
    a, b, c = (rng.standard_normal((50, 3)) for _ in range(3))
    p = 2 * rng.standard_normal((50, 3))
    q = _point_triangle(p, a, b, c)
    # brute force over a fine barycentric grid: the exact closest point is no farther
    s = np.linspace(0, 1, 201)
    U, V = np.meshgrid(s, s)
    keep = U + V <= 1
    U, V = U[keep], V[keep]
    for i in range(50):
        pts = a[i] + U[:, None] * (b[i] - a[i]) + V[:, None] * (c[i] - a[i])
        brute = np.linalg.norm(pts - p[i], axis=1).min()
        exact = np.linalg.norm(q[i] - p[i])
        assert exact <= brute + 1e-12
        assert exact >= brute - 0.02 * np.linalg.norm(b[i] - a[i]) - 1e-12


def test_gap_of_the_flat_film_and_of_a_film_through_the_shell():
    R, h, t = 0.025, 1.3e-3, 1.2e-3
    mesh, part = gripper_mesh(R, math.pi / 2, 32, 8, 5)
    gap = film_shell_gap(mesh.points, mesh.triangles, part, h, t)
    assert np.all(gap > 0)
    # the film centre sees the whole hemisphere at distance R (inscribed facets: up to
    # a facet sagitta closer, 1.2 % here)
    c = mesh.node_sets["film_centre"][0]
    film_only = np.setdiff1d(np.unique(mesh.triangles[part == 1]),
                             np.unique(mesh.triangles[part == 0]))
    k = int(np.flatnonzero(film_only == c)[0])
    assert gap[k] == pytest.approx(R - (h + t) / 2, rel=0.02)
    # push the film centre 1 mm beyond the pole: it has passed through the shell
    x = mesh.points.copy()
    x[c] = [0.0, 0.0, R + 1e-3]
    gap2 = film_shell_gap(x, mesh.triangles, part, h, t)
    assert gap2[k] == pytest.approx(-(1e-3 + (h + t) / 2), rel=0.02)


def test_film_shell_gap_finds_a_large_shell_triangle_behind_nearer_centroids():
    # the monitor's nearest shell triangle: a large one (16 mm) under a film vertex, and
    # 16 small shell triangles 2 mm away whose centroids are nearer (session 12: the 8
    # nearest centroids alone would report the small ones' gap)
    c = 1e-3  # (h + t) / 2
    pts = [[0.0, 0.0, 0.0], [16 * c, 0.0, 0.0], [0.0, 16 * c, 0.0]]
    tri, part = [[0, 1, 2]], [0]
    for k in range(16):
        a = 2 * np.pi * k / 16
        p0 = np.array([2 * c * np.cos(a) - 0.5 * c, 2 * c * np.sin(a) - 0.5 * c, -2 * c])
        pts += [p0, p0 + [0.1 * c, 0, 0], p0 + [0, 0.1 * c, 0]]
        tri.append([3 + 3 * k, 4 + 3 * k, 5 + 3 * k])
        part.append(0)
    n = len(pts)
    pts += [[0.2 * c, 0.2 * c, -0.7 * c], [0.2 * c, 0.0, -60 * c], [0.0, 0.2 * c, -60 * c]]
    tri.append([n, n + 1, n + 2])  # a film triangle; its first vertex 0.7 c under the shell
    part.append(1)
    gap = film_shell_gap(np.array(pts), np.array(tri), np.array(part), h=c, t=c)
    assert gap[0] == pytest.approx(0.7 * c - c, rel=1e-9)  # overlap 0.3 c
