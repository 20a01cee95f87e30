"""Film-shell proximity of the deformed gripper: contact *detection* (not enforcement).

At large deflation the film bulges into the cavity until it meets the shell.  This module
measures, for every film vertex, its signed distance to the shell's deformed mid-surface
minus the half-thicknesses of both, the *gap* (m): positive while the two surfaces are
apart, zero when their faces touch, negative when they overlap.

Method: for each film vertex, the nearest shell triangles by centroid (a k-d tree over
the shell triangles, ``k`` candidates) are tested with an exact point-triangle distance d.
The side comes from the offset along the closest triangle's normal (outward from the
cavity): on the cavity side the gap is d - (h + t)/2; a vertex that has passed through the
shell has gap -(d + (h + t)/2).

This is a monitor: the deflation reports the first increment with a non-positive gap, and
results past it are flagged.  Enforcing the contact (penalty or barrier forces) is not
implemented.
"""

from __future__ import annotations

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


def film_shell_gap(points: np.ndarray, triangles: np.ndarray, part: np.ndarray, h: float,
                   t: float, k: int = 8) -> np.ndarray:
    """(n_film_only,) gap (m) of every film vertex that is not a shell vertex.

    Args:
        points: (n, 3) deformed vertex positions (m).
        triangles: (m, 3) outward-oriented triangles; part: (m,) 0 shell, 1 film.
        h, t: shell and film thickness (m).
        k: candidate shell triangles per film vertex (nearest by centroid).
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
    kk = min(k, len(st))
    _, cand = tree.query(points[film_nodes], k=kk)
    cand = np.atleast_2d(cand).reshape(len(film_nodes), kk)
    x = np.repeat(points[film_nodes], kk, axis=0)
    ci = cand.ravel()
    q = _point_triangle(x, P[ci, 0], P[ci, 1], P[ci, 2])
    dist = np.linalg.norm(x - q, axis=1).reshape(len(film_nodes), kk)
    best = np.argmin(dist, axis=1)
    rows = np.arange(len(film_nodes))
    tri_best = cand[rows, best]
    d = dist[rows, best]
    offset = np.einsum("ij,ij->i", points[film_nodes] - q.reshape(len(film_nodes), kk, 3)[
        rows, best], nrm[tri_best])
    half = 0.5 * (h + t)
    # cavity side (offset < 0): the faces are apart by d - half; passed through: negative
    return np.where(offset <= 0, d - half, -(d + half))
