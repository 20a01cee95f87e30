"""A discretised shell: mesh + material + thickness + supports, with assembled energy,
gradient and Hessian.

DOF layout of the global vector ``d`` (ndof = 3 n_points + n_edges): the displacement of
vertex k (m) is ``d[3k:3k+3]``; the angle DOF of edge e (rad) is ``d[3 n_points + e]``.
Hessians are returned on the free DOFs only (supports eliminated), as CSR matrices with a
sparsity pattern computed once.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import numpy as np
import scipy.sparse as sp

from shellgrip.mesh.core import Mesh
from shellgrip.shell.material import KirchhoffPlaneStress

#: elements per compiled kernel call (two fixed sizes: few compilations, all cacheable)
CHUNK = 2048
SMALL_CHUNK = 512


def psd_part(H: np.ndarray) -> np.ndarray:
    """Positive semi-definite part of symmetric matrices H (..., k, k): the negative
    eigenvalues set to zero (V max(w, 0) V^T).  Assembled from element matrices it gives a
    positive semi-definite global matrix: a stiffness-proportional damping built on it
    always dissipates, where one built on an indefinite tangent (compressive initial
    stress after buckling) does negative work on the unstable directions.

    A batch of at least :data:`PSD_SPLIT` matrices is split in two halves computed on two
    threads (NumPy's LAPACK loops release the GIL): each matrix's result is the same."""
    H = np.asarray(H)
    if H.ndim == 3 and len(H) >= PSD_SPLIT and (os.cpu_count() or 1) > 1:
        half = len(H) // 2
        return np.concatenate(list(_pool(os.getpid()).map(_psd_part,
                                                           (H[:half], H[half:]))))
    return _psd_part(H)


#: the smallest batch :func:`psd_part` splits over two threads (612 matrices of 21 x 21,
#: the default N = 32 gripper's elements: 30 -> 18 ms)
PSD_SPLIT = 128


def _psd_part(H):
    H = 0.5 * (H + np.swapaxes(H, -1, -2))
    w, V = np.linalg.eigh(H)
    # (V * w+) @ V^T: a batched matmul, 6x faster than the equivalent three-operand einsum
    # (benchmarks/bench_dynamics_kernels.py)
    return (V * np.maximum(w, 0.0)[..., None, :]) @ np.swapaxes(V, -1, -2)


@lru_cache(maxsize=1)
def _pool(pid: int):
    """The two-thread pool of this process (keyed by ``pid``: a forked child, which has
    none of its parent's threads, makes its own)."""
    from concurrent.futures import ThreadPoolExecutor

    return ThreadPoolExecutor(2, thread_name_prefix="shellgrip-psd")


def chunk_plan(m: int) -> list[tuple[int, int]]:
    """(start, size) of the element chunks: full :data:`CHUNK` chunks, then the rest in
    :data:`SMALL_CHUNK` chunks (the last one padded), so only two shapes compile and no
    more than SMALL_CHUNK - 1 elements are padding (a plain CHUNK-sized tail padded 2248
    elements to 4096: 1.1-1.6x slower, measured by the shell benchmarks)."""
    plan, s0 = [], 0
    while m - s0 >= CHUNK:
        plan.append((s0, CHUNK))
        s0 += CHUNK
    while s0 < m or not plan:
        plan.append((s0, SMALL_CHUNK))
        s0 += SMALL_CHUNK
    return plan


def _as_index(nodes) -> np.ndarray:
    return np.unique(np.asarray(nodes, dtype=np.int64).ravel())


@dataclass(frozen=True, eq=False)
class Supports:
    """Kinematic supports (all homogeneous).

    Attributes:
        clamped: nodes fixed in position; boundary edges joining two of them also keep
            their normal (a built-in edge).
        pinned: nodes fixed in position, free to rotate.
        fixed: ``(nodes, components)`` pairs: displacement components (0 = x, 1 = y,
            2 = z) held at zero, e.g. a rigid diaphragm.
        symmetry: ``(nodes, axis)`` pairs: the nodes lie on the plane x_axis = const,
            which is a plane of mirror symmetry: the normal displacement is zero and
            boundary edges on it keep a normal lying in the plane.
    """

    clamped: tuple = ()
    pinned: tuple = ()
    fixed: tuple = ()
    symmetry: tuple = ()


@dataclass(frozen=True, eq=False)
class ShellModel:
    """Thin shell on a triangle mesh (see :mod:`shellgrip.shell.element`).

    Attributes:
        mesh: the reference mid-surface (m).
        material: a shellgrip Material or :class:`~shellgrip.shell.material.KirchhoffPlaneStress`.
        thickness: scalar or (m,) per-triangle thickness (m).
        supports: :class:`Supports`.
        n_thickness: Gauss points through the thickness.
        third_form: include the zeta^2 (third fundamental form) term of the metric.
        shifter: integrate through the thickness with the parallel surfaces' volume
            element (:func:`~shellgrip.shell.element.make_density`); with ``third_form``
            the axisymmetric solver's shell-space kinematics.
    """

    mesh: Mesh
    material: object
    thickness: float | np.ndarray
    supports: Supports = field(default_factory=Supports)
    n_thickness: int = 3
    third_form: bool = False
    shifter: bool = False

    def __post_init__(self):
        from shellgrip.jaxconfig import enable_compilation_cache, ensure_x64

        ensure_x64()
        enable_compilation_cache()
        h = np.broadcast_to(np.asarray(self.thickness, float), (self.mesh.n_triangles,))
        if not np.all(np.isfinite(h)) or np.any(h <= 0):
            raise ValueError("ShellModel.thickness must be finite and > 0 m on every triangle")
        object.__setattr__(self, "_h", np.array(h))

    # ------------------------------------------------------------------ topology
    @property
    def n_points(self) -> int:
        return self.mesh.n_points

    @property
    def n_edges(self) -> int:
        return len(self.mesh.edges)

    @property
    def ndof(self) -> int:
        return 3 * self.n_points + self.n_edges

    @cached_property
    def _stencil(self):
        m = self.mesh
        tri, te, et, edges = m.triangles, m.triangle_edges, m.edge_triangles, m.edges
        nt = len(tri)
        f = np.arange(nt)
        opp = np.empty((nt, 3), np.int64)
        interior = np.zeros((nt, 3), bool)
        sigma = np.empty((nt, 3))
        for i in range(3):
            e = te[:, i]
            p, q = tri[:, (i + 1) % 3], tri[:, (i + 2) % 3]
            g = np.where(et[e, 0] == f, et[e, 1], et[e, 0])
            interior[:, i] = g >= 0
            gv = tri[np.maximum(g, 0)]
            third = np.where((gv != p[:, None]) & (gv != q[:, None]), gv, -1).max(axis=1)
            # a boundary slot points at the triangle's own opposite vertex: finite, unused
            opp[:, i] = np.where(interior[:, i], third, tri[:, i])
            sigma[:, i] = np.where(edges[e, 0] == p, 1.0, -1.0)
        return opp, interior, sigma

    @cached_property
    def _edge_modes(self):
        """Per-edge boundary treatment: 0 free/interior, 1 clamped, 2 symmetry; plane axis."""
        m = self.mesh
        mode = np.zeros(self.n_edges, np.int64)
        axis = -np.ones(self.n_edges, np.int64)
        bnd = np.zeros(self.n_edges, bool)
        bnd[m.boundary_edges] = True
        for nodes, ax in self.supports.symmetry:
            s = np.zeros(self.n_points, bool)
            s[_as_index(nodes)] = True
            on = bnd & s[m.edges[:, 0]] & s[m.edges[:, 1]]
            mode[on] = 2
            axis[on] = int(ax)
        if len(self.supports.clamped):
            s = np.zeros(self.n_points, bool)
            s[_as_index(self.supports.clamped)] = True
            on = bnd & s[m.edges[:, 0]] & s[m.edges[:, 1]]
            mode[on] = 1
        return mode, axis

    @cached_property
    def _slot(self):
        opp, interior, sigma = self._stencil
        mode, axis = self._edge_modes
        te = self.mesh.triangle_edges
        nt = len(te)
        normals = self.mesh.triangle_normals()
        c = np.where(interior, 0.5, 0.0)
        M = np.zeros((nt, 3, 3, 3))
        v = np.zeros((nt, 3, 3))
        for i in range(3):
            md = mode[te[:, i]]
            bd = ~interior[:, i]
            cl = bd & (md == 1)
            sy = bd & (md == 2)
            c[cl, i] = 1.0
            v[cl, i] = normals[cl]
            c[sy, i] = 0.5
            ax = axis[te[:, i]]
            for k in np.flatnonzero(sy):
                refl = np.eye(3)
                refl[ax[k], ax[k]] = -1.0
                M[k, i] = refl
            # keep the unused boundary normal finite for the free case
            fr = bd & (md == 0)
            M[fr, i] = np.eye(3)
        return {"interior": interior, "c": c, "sigma": sigma, "M": M, "v": v}

    @cached_property
    def element_dofs(self) -> np.ndarray:
        """(m, 21) global DOF indices of each element's DOF vector."""
        opp, _, _ = self._stencil
        verts = np.concatenate([self.mesh.triangles, opp], axis=1)
        xd = (3 * verts[:, :, None] + np.arange(3)).reshape(len(verts), 18)
        ed = 3 * self.n_points + self.mesh.triangle_edges
        return np.concatenate([xd, ed], axis=1)

    # --------------------------------------------------------------- supports
    @cached_property
    def fixed_mask(self) -> np.ndarray:
        """(ndof,) True where the DOF is held at zero."""
        fixed = np.zeros(self.ndof, bool)
        s = self.supports
        for nodes in (s.clamped, s.pinned):
            idx = _as_index(nodes)
            for k in range(3):
                fixed[3 * idx + k] = True
        for nodes, comps in s.fixed:
            idx = _as_index(nodes)
            for k in np.atleast_1d(comps):
                fixed[3 * idx + int(k)] = True
        for nodes, ax in s.symmetry:
            fixed[3 * _as_index(nodes) + int(ax)] = True
        mode, _ = self._edge_modes
        fixed[3 * self.n_points + np.flatnonzero(mode > 0)] = True
        return fixed

    @cached_property
    def free(self) -> np.ndarray:
        """Indices of the free DOFs."""
        return np.flatnonzero(~self.fixed_mask)

    def expand(self, d_free) -> np.ndarray:
        """Full (ndof,) vector from values on the free DOFs (zeros on the supports)."""
        d = np.zeros(self.ndof)
        d[self.free] = d_free
        return d

    # ---------------------------------------------------------------- kernels
    @cached_property
    def _kernels(self):
        from shellgrip.shell.element import make_batched

        return make_batched(self.material, self.n_thickness, self.third_form, self.shifter)

    @cached_property
    def reference_dofs(self) -> np.ndarray:
        """(ndof,) the reference configuration: coordinates then zero edge angles."""
        return np.concatenate([self.mesh.points.ravel(), np.zeros(self.n_edges)])

    def _element_q(self, d):
        d = np.asarray(d, float)
        if d.shape != (self.ndof,):
            raise ValueError(f"DOF vector must have shape ({self.ndof},), got {d.shape}")
        return (self.reference_dofs + d)[self.element_dofs]

    @cached_property
    def _chunks(self):
        """Element chunks of one fixed size, so each kernel compiles once (and the
        persistent compilation cache can serve it to later processes).  Each chunk
        carries its rest state ``ref``: the rest forms A, B, area, thickness, slot data."""
        import jax.numpy as jnp

        m = self.mesh.n_triangles
        q0 = self.reference_dofs[self.element_dofs]
        out = []
        for s0, size in chunk_plan(m):
            idx = np.arange(s0, s0 + size)
            idx = np.where(idx < m, idx, 0)
            slot = {k: jnp.asarray(v[idx]) for k, v in self._slot.items()}
            A, B, area = self._kernels[3](jnp.asarray(q0[idx]), slot)
            ref = {"A": A, "B": B, "area": area, "h": jnp.asarray(self._h[idx]), "slot": slot}
            if isinstance(self.material, KirchhoffPlaneStress):
                ref["nu"] = jnp.full(size, float(self.material.nu))
            out.append((s0, min(size, m - s0), idx, ref))
        return out

    def _run(self, kernel, *per_element):
        """``kernel(*chunk of each per-element array, ref)`` over the chunks, joined."""
        parts = []
        for _, count, idx, ref in self._chunks:
            parts.append(np.asarray(kernel(*(a[idx] for a in per_element), ref))[:count])
        return np.concatenate(parts)

    def strain_energy(self, d) -> float:
        """Total strain energy (J) at the DOF vector ``d``."""
        return float(np.sum(self.element_energies(d)))

    def element_energies(self, d) -> np.ndarray:
        """(m,) strain energy of each triangle (J)."""
        return self._run(self._kernels[0], self._element_q(d))

    def gradient(self, d) -> np.ndarray:
        """(ndof,) internal force vector dE/dd (N, or N m for edge angles)."""
        ge = self._run(self._kernels[1], self._element_q(d))
        return np.bincount(self.element_dofs.ravel(), ge.ravel(), minlength=self.ndof)

    @cached_property
    def _pattern(self):
        """COO -> CSR map of the element matrices restricted to free DOFs."""
        red = -np.ones(self.ndof, np.int64)
        red[self.free] = np.arange(len(self.free))
        ed = red[self.element_dofs]
        rows = np.broadcast_to(ed[:, :, None], (len(ed), 21, 21)).ravel()
        cols = np.broadcast_to(ed[:, None, :], (len(ed), 21, 21)).ravel()
        keep = (rows >= 0) & (cols >= 0)
        nf = len(self.free)
        key = rows[keep] * nf + cols[keep]
        uniq, inv = np.unique(key, return_inverse=True)
        r, c = uniq // nf, uniq % nf
        indptr = np.searchsorted(r, np.arange(nf + 1))
        return keep, inv, c, indptr, nf

    def _assemble(self, ke) -> sp.csr_matrix:
        keep, inv, cols, indptr, nf = self._pattern
        data = np.bincount(inv, np.asarray(ke).ravel()[keep], minlength=len(cols))
        return sp.csr_matrix((data, cols, indptr), shape=(nf, nf))

    def element_hessians(self, d) -> np.ndarray:
        """(m, 21, 21) element stiffness matrices at ``d``."""
        return self._run(self._kernels[2], self._element_q(d))

    def hessian(self, d) -> sp.csr_matrix:
        """Tangent stiffness on the free DOFs (CSR, symmetric)."""
        return self._assemble(self.element_hessians(d))

    def rest_hessian(self) -> sp.csr_matrix:
        """The tangent stiffness at the rest state (d = 0) on the free DOFs: the material
        part J^T W_kk J of each element Hessian alone (its stress term vanishes there,
        the rest state being stress free; the same to rounding as ``hessian(0)``, tested),
        about a third of the cost of :meth:`hessian`."""
        from shellgrip.shell.element import make_material_stiffness_kernel

        kernel = make_material_stiffness_kernel(self.material, self.n_thickness,
                                                self.third_form, self.shifter)
        return self._assemble(self._run(kernel, self._element_q(np.zeros(self.ndof))))

    def hessian_derivative(self, d, dd, step: float | None = None) -> sp.csr_matrix:
        """d/ds H(d + s dd) at s = 0 on the free DOFs: the initial-stress stiffness of
        the increment ``dd`` (linear in it).

        Computed as a central difference of exact (JAX) Hessians, an approximation with
        error O(step^2): the default step scales ``dd`` to 1e-5 of the mesh size, which
        gives about 10 significant digits (checked against a JAX jvp in the tests).
        """
        dd = np.asarray(dd, float)
        if step is None:
            umax = np.abs(self.displacements(dd)).max()
            size = np.ptp(self.mesh.points, axis=0).max()
            step = 1e-5 * size / max(umax, 1e-300)
        hp = self.element_hessians(np.asarray(d) + step * dd)
        hm = self.element_hessians(np.asarray(d) - step * dd)
        return self._assemble((hp - hm) / (2.0 * step))

    def initial_stress_stiffness(self, d, dd) -> sp.csr_matrix:
        """The classical initial-stress stiffness at ``d`` of the stresses that the
        increment ``dd`` adds (linear in ``dd``), on the free DOFs: exact (one JAX kernel,
        :func:`~shellgrip.shell.element.element_initial_stress`), without the
        initial-displacement and material terms that :meth:`hessian_derivative` also has.
        """
        from shellgrip.shell.element import make_initial_stress_kernel

        dd = np.asarray(dd, float)
        if dd.shape != (self.ndof,):
            raise ValueError(f"DOF vector must have shape ({self.ndof},), got {dd.shape}")
        kernel = make_initial_stress_kernel(self.material, self.n_thickness,
                                            self.third_form, self.shifter)
        return self._assemble(self._run(kernel, self._element_q(d), dd[self.element_dofs]))

    def assemble_element_matrices(self, ke) -> sp.csr_matrix:
        """Assemble (m, 21, 21) element matrices onto the free DOFs."""
        return self._assemble(ke)

    # ---------------------------------------------------------------- helpers
    def displacements(self, d) -> np.ndarray:
        """(n, 3) vertex displacements (m) from the DOF vector."""
        return np.asarray(d)[: 3 * self.n_points].reshape(-1, 3)

    def deformed_points(self, d) -> np.ndarray:
        return self.mesh.points + self.displacements(d)

    def node_dofs(self, nodes, component: int) -> np.ndarray:
        return 3 * np.asarray(nodes, np.int64) + component
