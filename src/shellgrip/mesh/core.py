"""The :class:`Mesh` value and topology helpers (edges, boundary)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from types import MappingProxyType

import numpy as np


def _frozen(a, dtype) -> np.ndarray:
    a = np.array(a, dtype=dtype, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangulated surface.

    Attributes:
        points: (n, 3) vertex coordinates (m).
        triangles: (m, 3) vertex indices, counter-clockwise about the outward normal.
        node_sets: named (k,) index arrays, e.g. ``"base"`` (the free edge of a dome, in
            angular order), ``"valve"``, ``"equator"``.
    """

    points: np.ndarray
    triangles: np.ndarray
    node_sets: Mapping[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self):
        pts = _frozen(self.points, float)
        tri = _frozen(self.triangles, np.int64)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise ValueError(f"Mesh.points must have shape (n, 3), got {pts.shape}")
        if tri.ndim != 2 or tri.shape[1] != 3:
            raise ValueError(f"Mesh.triangles must have shape (m, 3), got {tri.shape}")
        if tri.size and (tri.min() < 0 or tri.max() >= len(pts)):
            raise ValueError(
                f"Mesh.triangles index a vertex outside 0..{len(pts) - 1} "
                f"(min {tri.min()}, max {tri.max()})"
            )
        if not np.all(np.isfinite(pts)):
            raise ValueError("Mesh.points contain NaN or inf")
        sets = {str(k): _frozen(v, np.int64) for k, v in dict(self.node_sets).items()}
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "triangles", tri)
        object.__setattr__(self, "node_sets", MappingProxyType(sets))

    @property
    def n_points(self) -> int:
        return len(self.points)

    @property
    def n_triangles(self) -> int:
        return len(self.triangles)

    @cached_property
    def edges(self) -> np.ndarray:
        """(ne, 2) unique undirected edges, each stored as (low, high) vertex index."""
        return self._edge_data[0]

    @cached_property
    def triangle_edges(self) -> np.ndarray:
        """(m, 3) edge index of the edge opposite vertex i of each triangle."""
        return self._edge_data[1]

    @cached_property
    def edge_triangles(self) -> np.ndarray:
        """(ne, 2) the triangles on each side of an edge; -1 where there is none."""
        return self._edge_data[2]

    @cached_property
    def _edge_data(self):
        t = self.triangles
        # edge opposite vertex i joins vertices i+1 and i+2
        a = np.stack([t[:, 1], t[:, 2], t[:, 0]], axis=1).ravel()
        b = np.stack([t[:, 2], t[:, 0], t[:, 1]], axis=1).ravel()
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        key = lo * self.n_points + hi
        uniq, inv = np.unique(key, return_inverse=True)
        edges = np.stack([uniq // self.n_points, uniq % self.n_points], axis=1)
        tri_edges = inv.reshape(-1, 3)
        counts = np.bincount(inv, minlength=len(uniq))
        if counts.max(initial=0) > 2:
            bad = edges[np.argmax(counts)]
            raise ValueError(
                f"non-manifold mesh: edge {tuple(bad)} is shared by {counts.max()} triangles"
            )
        et = -np.ones((len(uniq), 2), dtype=np.int64)
        owner = np.repeat(np.arange(len(t)), 3)
        order = np.argsort(inv, kind="stable")
        inv_s, own_s = inv[order], owner[order]
        first = np.ones(len(inv_s), bool)
        first[1:] = inv_s[1:] != inv_s[:-1]
        et[inv_s[first], 0] = own_s[first]
        et[inv_s[~first], 1] = own_s[~first]
        return edges, tri_edges, et

    @cached_property
    def boundary_edges(self) -> np.ndarray:
        """Indices of the edges with only one triangle."""
        return np.flatnonzero(self.edge_triangles[:, 1] < 0)

    @cached_property
    def boundary_nodes(self) -> np.ndarray:
        return np.unique(self.edges[self.boundary_edges].ravel())

    def triangle_normals(self) -> np.ndarray:
        """(m, 3) unit normals of the triangles (outward for a well-oriented mesh)."""
        p = self.points[self.triangles]
        n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    def triangle_areas(self) -> np.ndarray:
        p = self.points[self.triangles]
        return 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)

    def vertex_normals(self) -> np.ndarray:
        """(n, 3) area-weighted unit vertex normals."""
        p = self.points[self.triangles]
        n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        vn = np.zeros_like(self.points)
        for k in range(3):
            np.add.at(vn, self.triangles[:, k], n)
        return vn / np.linalg.norm(vn, axis=1, keepdims=True)

    def nodes_where(self, predicate) -> np.ndarray:
        """Indices of the vertices x (n, 3) for which ``predicate(x)`` (vectorised) is true."""
        return np.flatnonzero(np.asarray(predicate(self.points), bool))

    def with_points(self, points) -> Mesh:
        """The same connectivity on new coordinates (e.g. a deformed or imperfect shape)."""
        return Mesh(points, self.triangles, dict(self.node_sets))

    def with_node_sets(self, **sets) -> Mesh:
        merged = dict(self.node_sets)
        merged.update(sets)
        return Mesh(self.points, self.triangles, merged)

    def edge_lengths(self) -> np.ndarray:
        e = self.edges
        return np.linalg.norm(self.points[e[:, 1]] - self.points[e[:, 0]], axis=1)


def merge_meshes(a: Mesh, b: Mesh, tol: float = 1e-9) -> Mesh:
    """Union of two meshes with coincident vertices (within ``tol`` times the size) merged.

    Node sets of ``b`` are renumbered; sets with the same name are concatenated.
    """
    pts = np.vstack([a.points, b.points])
    scale = max(np.ptp(pts, axis=0).max(), 1e-300)
    key = np.round(pts / (tol * scale)).astype(np.int64)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inv = inv.ravel()
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    new_index = rank[inv]
    new_pts = pts[first[order]]
    tri = np.vstack([new_index[a.triangles], new_index[b.triangles + a.n_points]])
    sets: dict[str, np.ndarray] = {k: new_index[v] for k, v in a.node_sets.items()}
    for k, v in b.node_sets.items():
        idx = new_index[v + a.n_points]
        sets[k] = np.concatenate([sets[k], idx]) if k in sets else idx
    return Mesh(new_pts, tri, sets)
