"""The closed gripper as one discrete shell: hemisphere + film, two materials, a crease.

:func:`gripper_model` turns a :class:`~shellgrip.design.GripperDesign` into a
:class:`GripperModel`: the closed mid-surface mesh of :func:`shellgrip.mesh.gripper_mesh`
(shell triangles ``part == 0``, film triangles ``part == 1``), a
:class:`CompositeShellModel` (the rotation-free Kirchhoff-Love shell of
:mod:`shellgrip.shell.model`, with one material and thickness per part), the clamped valve
region, the lumped mass and the cavity volume.

Multi-material support is composed here, without changing :class:`ShellModel`: the
composite evaluates one jitted element kernel per material on its own elements and
assembles them into the same global vectors and CSR pattern.

The crease.  Shell and film meet at a right angle along the equator.  The element's rest
curvature ``B`` there is a concentrated fold, |kappa| ~ 1/l_edge, and the exact
through-thickness metric G(zeta) = A + 2 zeta B degenerates once h |kappa| ~ 1 (already at
n_circ = 64 for the default h = 1.3 mm).  Elements with an edge on the equator therefore use
the *Koiter-shifted* density (:func:`make_gripper_density`): the strain at height zeta is
measured from the rest metric, g(zeta) - G(zeta) ~ (a - A) + 2 zeta (b - B), with the
density evaluated as W(tr(A^-1 g), det g / det A), g = a + 2 zeta (b - B).  It is the
standard Koiter approximation (exact to O(h kappa_0) in the bending stiffness, the same
order the element already neglects by integrating over the mid-surface area) and it stays
well defined for any rest fold.  Every other element uses the exact density of
:mod:`shellgrip.shell.element` (the same kernel, switched per element by a flag).

DOF layout: that of :class:`~shellgrip.shell.model.ShellModel` (3 per vertex, then one
angle per edge); the dynamics run on the free DOFs only (``model.free``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from shellgrip.mesh.core import Mesh
from shellgrip.shell.model import ShellModel, Supports


def make_gripper_density(material, n_thickness: int = 3):
    """Element density ``density(k, ref) -> J`` of the six form components ``k``, exact or
    Koiter-shifted per element by the flag ``ref["shift"]`` (0 or 1).

    With s = ref["shift"], at height zeta the deformed and rest metrics are
    g = a + 2 zeta (b - s B) and G = A + 2 zeta (1 - s) B, and the energy per unit
    reference volume is W(tr(G^-1 g), det g / det G).  s = 0 is the exact thin-shell
    density of :func:`shellgrip.shell.element.make_density` (without the third form);
    s = 1 measures the strain from the rest metric (see the module doc), harmless for a
    sharp rest fold B.  One kernel serves both kinds, so a material compiles once.
    """
    import jax.numpy as jnp

    from shellgrip.shell.element import thickness_rule
    from shellgrip.shell.material import shell_energy_density

    zq, wq = thickness_rule(n_thickness)

    def inv2(m):
        det = m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]
        return jnp.array([[m[1, 1], -m[0, 1]], [-m[1, 0], m[0, 0]]]) / det, det

    def density(k, ref):
        a = jnp.array([[k[0], k[1]], [k[1], k[2]]])
        b = jnp.array([[k[3], k[4]], [k[4], k[5]]])
        A, B, h, s = ref["A"], ref["B"], ref["h"], ref["shift"]
        total = 0.0
        for zk, wk in zip(zq, wq, strict=True):
            zeta = zk * h
            g = a + 2.0 * zeta * (b - s * B)
            Ginv, detG = inv2(A + 2.0 * zeta * (1.0 - s) * B)
            detg = g[0, 0] * g[1, 1] - g[0, 1] * g[1, 0]
            total = total + wk * shell_energy_density(material, jnp.sum(Ginv * g.T),
                                                      detg / detG)
        return ref["area"] * h * total

    return density


def batched_kernels(density, scale: float = 1.0, key: str | None = None):
    """Jitted, element-vmapped (energy, gradient, Hessian) of ``scale * density(k(q), ref)``
    for (m, 21) element vectors and the batched ``ref``.

    The Hessian is :func:`shellgrip.shell.element.element_hessian`, chained through the
    six form components; its costly term takes 13 Hessian-vector products where
    ``jacfwd(grad)`` of the whole energy, used until session 16, takes 21 (the same to
    rounding; 1.3x faster per call on the default gripper's element groups,
    docs/shell-formulation.md, "A compressed Hessian").

    With ``key`` (what fixes the traced program besides the source: the material, the
    thickness rule, ``scale``) the kernels are :class:`shellgrip.kernelcache.BatchedKernel`
    (traced once per machine); without it, plain jitted functions.
    """
    import jax

    from shellgrip.kernelcache import shared_kernel
    from shellgrip.shell.element import element_hessian, forms_vector

    def flat(q, ref):
        return scale * density(forms_vector(q, ref["slot"]), ref)

    chained = element_hessian(density)

    def hess(q, ref):
        return scale * chained(q, ref)

    fns = (jax.jit(jax.vmap(flat)), jax.jit(jax.vmap(jax.grad(flat))),
           jax.jit(jax.vmap(hess)))
    if key is None:
        return fns
    return tuple(shared_kernel(f"gripper-{kind}", key, f)
                 for kind, f in zip(("energy", "grad", "hess"), fns, strict=True))


#: batch sizes (elements per kernel call) the gripper's material groups may use: powers
#: of two, so each kernel compiles for few shapes (the persistent compilation cache serves
#: them to later runs)
GROUP_BATCHES = (64, 128, 256, 512, 1024, 2048)
#: one kernel call costs about as much as this many elements' Hessians
#: (benchmarks/bench_dynamics_kernels.py, session 7: 0.12-0.15 ms per element, a call
#: about 3.5 ms more)
CALL_COST_ELEMENTS = 25


def _chunk_size(m: int) -> int:
    """The batch size of a group of ``m`` elements: the one of :data:`GROUP_BATCHES` with
    the least modelled cost, calls x (batch + :data:`CALL_COST_ELEMENTS`).  The next
    power of two alone padded 352 + 260 triangles (N = 32) to 512 + 512; this gives
    3 x 128 + 5 x 64 = 704 (element Hessians 0.168 -> 0.107 s)."""
    return min(GROUP_BATCHES, key=lambda b: -(-m // b) * (b + CALL_COST_ELEMENTS))


@dataclass(frozen=True, eq=False)
class CompositeShellModel(ShellModel):
    """A :class:`ShellModel` with a material per element group.

    Attributes (in addition to ShellModel's; ``material`` is unused when ``materials`` is
    given):
        materials: tuple of shell materials.
        part: (m,) index into ``materials`` per triangle.
        shifted: (m,) bool, elements evaluated with the Koiter-shifted kernel
            (:func:`make_gripper_density`); default none.
        fold_edges: (m, 3) bool, element edges on a rigid joint with a rest fold: their
            tilt is measured from the rest tilt (``phi0`` of
            :func:`shellgrip.shell.element.fundamental_forms`); default none.
    """

    materials: tuple = ()
    part: np.ndarray | None = None
    shifted: np.ndarray | None = None
    fold_edges: np.ndarray | None = None

    def __post_init__(self):
        super().__post_init__()
        m = self.mesh.n_triangles
        mats = tuple(self.materials) or (self.material,)
        part = np.zeros(m, np.int64) if self.part is None else np.asarray(self.part, np.int64)
        if part.shape != (m,):
            raise ValueError(f"part must have shape ({m},) (one entry per triangle), "
                             f"got {part.shape}")
        if part.min() < 0 or part.max() >= len(mats):
            raise ValueError(f"part indexes materials 0..{len(mats) - 1}, got values "
                             f"{part.min()}..{part.max()}")
        if self.third_form or self.shifter:
            raise ValueError("CompositeShellModel does not implement third_form or shifter "
                             "(its kernels are the Koiter ones)")
        sh = np.zeros(m, bool) if self.shifted is None else np.asarray(self.shifted, bool)
        if sh.shape != (m,):
            raise ValueError(f"shifted must have shape ({m},), got {sh.shape}")
        fold = (np.zeros((m, 3), bool) if self.fold_edges is None
                else np.asarray(self.fold_edges, bool))
        if fold.shape != (m, 3):
            raise ValueError(f"fold_edges must have shape ({m}, 3), got {fold.shape}")
        object.__setattr__(self, "materials", mats)
        object.__setattr__(self, "part", part)
        object.__setattr__(self, "shifted", sh)
        object.__setattr__(self, "fold_edges", fold)

    @cached_property
    def groups(self) -> list[tuple[int, np.ndarray]]:
        """(material index, element indices) of every non-empty material group."""
        return [(k, np.flatnonzero(self.part == k)) for k in range(len(self.materials))
                if np.any(self.part == k)]

    @cached_property
    def _group_kernels(self):
        from shellgrip.shell.element import unit_modulus

        ker = []
        for k, _ in self.groups:
            unit, scale = unit_modulus(self.materials[k])
            # the traced program is fixed by the material, the thickness rule and the
            # modulus factor baked into it (shellgrip.kernelcache)
            key = f"{type(unit).__qualname__}|{unit!r}|n={self.n_thickness}|scale={scale!r}"
            ker.append(batched_kernels(make_gripper_density(unit, self.n_thickness), scale,
                                       key))
        return ker

    @cached_property
    def _group_chunks(self):
        """Per group: [(element indices (size,), count, rest data)] in fixed-size chunks.

        The rest data (forms A, B, area, thickness, per-edge slot data) are computed here
        from the reference DOFs with :func:`shellgrip.shell.element.fundamental_forms`."""
        import jax
        import jax.numpy as jnp

        from shellgrip.shell.element import edge_tilts, fundamental_forms

        forms = jax.jit(jax.vmap(lambda x, s: fundamental_forms(x[:18].reshape(6, 3), x[18:],
                                                                    s)))
        tilts = jax.jit(jax.vmap(lambda x, s: edge_tilts(x[:18].reshape(6, 3), x[18:], s)))
        q0 = self.reference_dofs[self.element_dofs]
        base = {k: jnp.asarray(v) for k, v in self._slot.items()}
        phi0 = np.where(self.fold_edges, np.asarray(tilts(jnp.asarray(q0), base)), 0.0)
        slots = dict(self._slot, phi0=phi0)
        out = []
        for _, idx in self.groups:
            size = _chunk_size(idx.size)
            chunks = []
            for s0 in range(0, idx.size, size):
                sel = np.arange(s0, s0 + size)
                el = idx[np.where(sel < idx.size, sel, 0)]
                slot = {k: jnp.asarray(np.asarray(v)[el]) for k, v in slots.items()}
                A, B, area = forms(jnp.asarray(q0[el]), slot)
                ref = {"A": A, "B": B, "area": area, "h": jnp.asarray(self._h[el]),
                       "shift": jnp.asarray(self.shifted[el].astype(float)), "slot": slot}
                chunks.append((el, min(size, idx.size - s0), ref))
            out.append(chunks)
        return out

    def _per_group(self, d, which: int, shape):
        q = self._element_q(d)
        out = np.empty((self.mesh.n_triangles,) + shape)
        for (_, idx), ker, chunks in zip(self.groups, self._group_kernels,
                                            self._group_chunks, strict=True):
            # NumPy arguments go to the compiled kernel directly (jnp.asarray first costs
            # about 70 us a call)
            parts = [np.asarray(ker[which](q[el], ref))[:count]
                     for el, count, ref in chunks]
            out[idx] = np.concatenate(parts)
        return out

    def element_energies(self, d) -> np.ndarray:
        return self._per_group(d, 0, ())

    def strain_energy(self, d) -> float:
        return float(np.sum(self.element_energies(d)))

    def gradient(self, d) -> np.ndarray:
        ge = self._per_group(d, 1, (21,))
        return np.bincount(self.element_dofs.ravel(), ge.ravel(), minlength=self.ndof)

    def hessian(self, d) -> sp.csr_matrix:
        return self._assemble(self.element_hessians(d))

    def element_hessians(self, d) -> np.ndarray:
        return self._per_group(d, 2, (21, 21))

    def initial_stress_stiffness(self, d, dd):
        """Not implemented for the grouped kernels: ShellModel's version would evaluate
        every triangle with the first material.  (The gripper's imperfection modes use
        :meth:`hessian_derivative`, which goes through :meth:`element_hessians`.)"""
        raise NotImplementedError("CompositeShellModel has no initial-stress kernel per "
                                  "material group; use hessian_derivative")


@dataclass(frozen=True)
class GripperMesh:
    """Mesh resolution of the gripper (see :func:`shellgrip.mesh.gripper_mesh`).

    Attributes:
        n_circ: nodes on the equator (multiple of 4, >= 8).
        n_merid: node rings on the hemisphere between valve and equator.
        n_film: node rings on the film.
        grading: meridional spacing ratio pole side / equator side (> 1 refines the equator).
        coarsening: > 1 grades both parts away from the equator instead
            (:func:`shellgrip.mesh.gripper_mesh`; ``n_merid``, ``n_film`` and ``grading``
            are then not used): cells of the equator's spacing there, growing by
            ``growth`` per ring up to ``coarsening`` times that spacing: equator nodes
            without refining the rest.  Measured (docs/deflation.md, session 18): closer
            to the axisymmetric pre-buckling pressure in the membrane regime for the
            DOFs than uniform meshes, not in the plate regime (the film's interior
            matters there).
        growth: ring-to-ring spacing ratio of the graded layout.
    """

    n_circ: int = 32
    n_merid: int = 8
    n_film: int = 8
    grading: float = 1.0
    coarsening: float = 1.0
    growth: float = 1.25

    @classmethod
    def from_level(cls, n: int) -> GripperMesh:
        """Mesh from one number, the equator node count ``n`` (multiple of 4):
        n_merid = n / 4 rings on the hemisphere and n_film = n / 4 on the film (both
        near-square cells at the equator).

        With the rigid-joint crease, the pre-buckling pressure of the default design at
        dVbar = -0.10 is 21 / 14.5 / 9.2 / 6.1 / 1.9 / 0.9 % below the axisymmetric
        solver's at n = 16 / 32 / 48 / 64 / 128 / 192 (second order from 64 on;
        docs/deflation.md, session 24); n / 2 film rings changed it by under 2 % at n = 32
        for 45 % more DOFs."""
        if not isinstance(n, (int, np.integer)) or n < 8 or n % 4:
            raise ValueError(f"mesh level (nodes on the equator) must be a multiple of 4 and "
                             f">= 8, got {n!r}")
        return cls(int(n), max(2, n // 4), max(3, n // 4))

    def to_dict(self) -> dict:
        out = {"n_circ": self.n_circ, "n_merid": self.n_merid, "n_film": self.n_film,
               "grading": self.grading}
        if self.coarsening != 1.0:
            out.update(coarsening=self.coarsening, growth=self.growth)
        return out


@dataclass(frozen=True, eq=False)
class GripperModel:
    """The discrete gripper.

    Attributes:
        design: the GripperDesign (SI).
        mesh: the (possibly imperfect) closed reference mid-surface, normals out of the cavity.
        perfect_points: (n, 3) the perfect geometry (m), for reference equator positions.
        part: (m,) 0 shell, 1 film.
        shell: the :class:`CompositeShellModel` (valve nodes clamped).
        mass: (ndof,) lumped mass (kg) per DOF; zero on the edge-angle DOFs.
        V0: enclosed volume of ``mesh`` (m^3): the reference of dVbar.
        resolution: the :class:`GripperMesh` used.
        contact: a :class:`~shellgrip.shell.contact.PenaltyContact` added to the internal
            forces and tangent (None: surfaces may pass through each other).
    """

    design: object
    mesh: Mesh
    perfect_points: np.ndarray
    part: np.ndarray
    shell: CompositeShellModel
    mass: np.ndarray
    V0: float
    resolution: GripperMesh = field(default_factory=GripperMesh)
    contact: object = None

    @property
    def equator(self) -> np.ndarray:
        return self.mesh.node_sets["equator"]

    @property
    def n_free(self) -> int:
        return len(self.shell.free)

    @cached_property
    def _vertex_selector(self) -> sp.csr_matrix:
        """(n_free, 3 n_points) 0/1 map from vertex coordinates to the free DOFs."""
        free = self.shell.free
        n3 = 3 * self.mesh.n_points
        rows = np.flatnonzero(free < n3)
        return sp.csr_matrix((np.ones(rows.size), (rows, free[rows])),
                             shape=(len(free), n3))

    def full(self, u_free) -> np.ndarray:
        """(ndof,) DOF vector from the free DOFs."""
        return self.shell.expand(u_free)

    def points(self, u_free) -> np.ndarray:
        """(n, 3) deformed vertex positions (m)."""
        return self.shell.deformed_points(self.full(u_free))

    def volume(self, u_free) -> float:
        """Enclosed cavity volume (m^3) of the deformed mid-surface."""
        from shellgrip.shell.cavity import enclosed_volume

        return enclosed_volume(self.points(u_free), self.mesh.triangles)

    def volume_derivatives(self, u_free):
        """(V (m^3), dV/du (n_free,) (m^2), d2V/du2 (n_free, n_free) CSR (m))."""
        from shellgrip.shell.cavity import enclosed_volume, volume_gradient

        x = self.points(u_free)
        tri = self.mesh.triangles
        S = self._vertex_selector
        return (enclosed_volume(x, tri), S @ volume_gradient(x, tri),
                self._free_volume_hessian(x))

    @cached_property
    def _volume_hessian_plan(self):
        """d2V/dx2 (:func:`shellgrip.shell.cavity.volume_hessian`) is linear in the
        positions: entry e of its free-DOF restriction adds ``coef[e] * x.ravel()[src[e]]``
        at CSR slot ``slot[e]`` of a fixed pattern (indices, indptr)."""
        tri = self.mesh.triangles
        n3 = 3 * self.mesh.n_points
        free = self.shell.free
        rows_f = np.flatnonzero(free < n3)
        where = np.full(n3, -1)
        where[free[rows_f]] = rows_f
        # [w]_x: (row, column, component of w, sign)
        skew = ((0, 1, 2, -1.0), (0, 2, 1, 1.0), (1, 0, 2, 1.0), (1, 2, 0, -1.0),
                (2, 0, 1, -1.0), (2, 1, 0, 1.0))
        r, c, src, coef = [], [], [], []
        for i in range(3):
            j, k = (i + 1) % 3, (i + 2) % 3
            # d2V / dx_i dx_j = -[x_k]_x / 6 ; d2V / dx_i dx_k = +[x_j]_x / 6
            for other, vertex, sign in ((j, k, -1.0), (k, j, 1.0)):
                for a, b, comp, sg in skew:
                    r.append(3 * tri[:, i] + a)
                    c.append(3 * tri[:, other] + b)
                    src.append(3 * tri[:, vertex] + comp)
                    coef.append(np.full(len(tri), sign * sg / 6.0))
        r, c = where[np.concatenate(r)], where[np.concatenate(c)]
        src, coef = np.concatenate(src), np.concatenate(coef)
        keep = (r >= 0) & (c >= 0)
        nf = len(free)
        key = r[keep] * nf + c[keep]
        uniq, slot = np.unique(key, return_inverse=True)
        indptr = np.searchsorted(uniq // nf, np.arange(nf + 1))
        return src[keep], coef[keep], slot, (uniq % nf).astype(np.int32), indptr, nf

    def _free_volume_hessian(self, x) -> sp.csr_matrix:
        """d2V/du2 on the free DOFs at positions ``x`` (n, 3): ``S H S^T`` of the full
        Hessian, from :attr:`_volume_hessian_plan` (one bincount instead of a COO
        assembly and two sparse products per call)."""
        src, coef, slot, indices, indptr, nf = self._volume_hessian_plan
        data = np.bincount(slot, coef * np.ravel(x)[src], minlength=len(indices))
        return sp.csr_matrix((data, indices, indptr), shape=(nf, nf))

    def internal(self, u_free, damping: bool | str = False):
        """(f_int (n_free,), K (n_free, n_free) CSR) of the shell at the free DOFs, with
        the penalty contact forces and stiffness when ``contact`` is set.

        With ``damping`` a third item: the damping stiffness K_d, the same assembly with
        every element's (and contact pair's) Hessian replaced by its positive
        semi-definite part (:func:`shellgrip.shell.model.psd_part`), for Rayleigh damping
        beta K_d that dissipates also where K is indefinite (after buckling).  With
        ``damping="deferred"`` the third item is a zero-argument function that assembles
        K_d from this call's element Hessians when called (the integrator needs it once
        per accepted step, not at every iteration: the per-element eigen-decompositions
        cost about 0.3 of a call: benchmarks/bench_dynamics_kernels.py)."""
        from shellgrip.shell.model import psd_part

        if damping not in (False, True, "deferred"):
            raise ValueError(f"damping must be False, True or 'deferred', got {damping!r}")
        d = self.full(u_free)
        f = self.shell.gradient(d)[self.shell.free]
        ke = self.shell.element_hessians(d)
        K = self.shell.assemble_element_matrices(ke)
        contact_psd = None
        if self.contact is not None:
            out = self.contact.forces_and_stiffness(self.shell.deformed_points(d),
                                                    psd="deferred" if damping else False)
            gc, Kc = out[0], out[1]
            if Kc.nnz:
                S = self._vertex_selector
                f = f + S @ gc
                K = (K + S @ Kc @ S.T).tocsr()
                if damping:
                    contact_psd = out[3]
        if not damping:
            return f, K

        def damping_stiffness():
            Kd = self.shell.assemble_element_matrices(psd_part(ke))
            if contact_psd is None:
                return Kd
            S = self._vertex_selector
            return (Kd + S @ contact_psd() @ S.T).tocsr()

        return f, K, (damping_stiffness if damping == "deferred" else damping_stiffness())

    def internal_force(self, u_free) -> np.ndarray:
        """The force of :meth:`internal` (n_free,) without the tangent (shell gradient
        plus contact forces): about 1/20 of its cost (the element Hessians are the rest)."""
        d = self.full(u_free)
        f = self.shell.gradient(d)[self.shell.free]
        if self.contact is not None:
            f = f + self._vertex_selector @ self.contact.forces(self.shell.deformed_points(d))
        return f

    def commit(self, u_free) -> None:
        """An accepted state of a path: the contact keeps the sides its slaves have here
        (:meth:`shellgrip.shell.contact.PenaltyContact.commit`); nothing without
        contact."""
        if self.contact is not None:
            self.contact.commit(self.points(u_free))

    def contact_state(self, u_free) -> dict:
        """Contact summary at ``u_free``: ``pairs``, ``max_overlap_m``, ``force_N``
        (zeros without contact), and ``energy_J``."""
        if self.contact is None:
            return {"pairs": 0, "max_overlap_m": 0.0, "force_N": 0.0, "energy_J": 0.0}
        return self.contact.summary(self.points(u_free))

    def strain_energy(self, u_free) -> float:
        return self.shell.strain_energy(self.full(u_free))

    def potential_energy(self, u_free) -> float:
        """Strain energy plus the penalty contact energy (J): the potential whose
        gradient is :meth:`internal`'s force."""
        d = self.full(u_free)
        e = self.shell.strain_energy(d)
        if self.contact is not None:
            e += self.contact.energy(self.shell.deformed_points(d))
        return float(e)

    def free_mass(self) -> np.ndarray:
        return self.mass[self.shell.free]

    def volume_path(self, volumes, halvings: int = 3):
        """Static equilibria at the increasing strokes ``volumes`` (-dVbar > 0) from rest:
        yields (stroke, u_free, P, Newton iterations) for each, in order, and stops early
        where :meth:`equilibrium_at_volume` fails even after ``halvings`` halvings of the
        step (the caller sees fewer items than volumes).

        Each start is the secant through the last two solutions (from rest, the rest
        state); a failed step is retried from the last solution at half the step, and
        the intermediate solutions feed the secant.  For the smooth pre-buckling path (no
        contact control): ``benchmarks/bench_deflate3d.py prebuckling`` and the tests."""
        hist = [(0.0, np.zeros(self.n_free), 0.0)]
        for target in volumes:
            iterations = 0
            while hist[-1][0] != target:
                for k in range(halvings + 1):
                    at = target if k == 0 else hist[-1][0] + (target - hist[-1][0]) / 2**k
                    (t1, u1, p1), (t2, u2, p2) = hist[-2:] if len(hist) > 1 else hist * 2
                    s = (at - t2) / (t2 - t1) if t2 > t1 else 0.0
                    sol = self.equilibrium_at_volume(-at, u2 + s * (u2 - u1),
                                                     p2 + s * (p2 - p1))
                    if sol is not None:
                        break
                else:
                    return
                hist.append((at, sol[0], sol[1]))
                iterations += sol[2]
            yield target, hist[-1][1].copy(), hist[-1][2], iterations

    def equilibrium_at_volume(self, dVbar: float, u_free, P: float, max_iter: int = 25,
                              tol: float = 1e-10):
        """Static equilibrium at the prescribed volume V = V0 (1 + dVbar) by bordered
        Newton from the state ``u_free`` and pressure ``P`` (Pa, SPEC sign: the
        multiplier with f_int + P dV/du = 0): (u_free, P, iterations), or None when
        Newton does not converge in ``max_iter`` steps (or meets a singular tangent).

        No line search, no contact switching control: for the smooth pre-buckling path
        (:meth:`volume_path` predicts each start); the deflation paths of
        :mod:`shellgrip.analysis.deflate3d` are the general tool.  Converged when the
        displacement correction is below ``tol`` of the displacement and the volume is
        met to 1e-12 relative."""
        from shellgrip.solvers.linear import SingularMatrixError, factorize

        n = self.n_free
        u, lam = np.array(u_free, dtype=float), float(P)
        for it in range(1, max_iter + 1):
            f, K = self.internal(u)
            V, gV, HV = self.volume_derivatives(u)
            g = (V - self.V0) / self.V0 - dVbar
            A = sp.bmat([[K + lam * HV, gV[:, None]], [gV[None, :] / self.V0, None]])
            try:
                dx = factorize(A)(-np.append(f + lam * gV, g))
            except SingularMatrixError:
                return None
            if not np.all(np.isfinite(dx)):
                return None
            u += dx[:n]
            lam += dx[n]
            if np.linalg.norm(dx[:n]) < tol * max(1e-3, np.linalg.norm(u)) and abs(g) < 1e-12:
                return u, lam, it
        return None


def lumped_mass(mesh: Mesh, thickness: np.ndarray, density: np.ndarray, n_edges: int
                ) -> np.ndarray:
    """(3 n + n_edges,) row-sum lumped mass (kg): a third of each triangle's rho h A to each
    of its vertices, on all three components; the edge-angle DOFs carry none (a Kirchhoff
    shell has no rotary inertia)."""
    m_tri = density * thickness * mesh.triangle_areas()
    m_node = np.zeros(mesh.n_points)
    for k in range(3):
        np.add.at(m_node, mesh.triangles[:, k], m_tri / 3.0)
    return np.concatenate([np.repeat(m_node, 3), np.zeros(n_edges)])


def crease_elements(mesh: Mesh) -> np.ndarray:
    """(m,) bool: triangles with an edge on the equator (both ends in the equator set)."""
    on = np.zeros(mesh.n_points, bool)
    on[mesh.node_sets["equator"]] = True
    return on[mesh.triangles].sum(axis=1) >= 2


def crease_edges(mesh: Mesh) -> np.ndarray:
    """(m, 3) bool: element edge i (opposite vertex i) lies on the equator."""
    on = np.zeros(mesh.n_points, bool)
    on[mesh.node_sets["equator"]] = True
    t = mesh.triangles
    return np.stack([on[t[:, (i + 1) % 3]] & on[t[:, (i + 2) % 3]] for i in range(3)], axis=1)


def shell_material_for_kernels(material, incompressible: bool = True):
    """The shell material the kernels use.

    A compressible neo-Hookean with nu close to 1/2 (Elite Double 32: nu = 0.4998) is
    condensed as incompressible when ``incompressible`` (an approximation): the plane-stress
    thickness stretch then is C33 = 1 / det C2 in closed form instead of an unrolled Newton
    solve, which makes the compiled kernels several times smaller and faster.  The
    energies differ by O(G / K) = O(3 (1 - 2 nu) / (2 (1 + nu))) = 4e-4 relative for
    nu = 0.4998.  Other materials are returned unchanged.
    """
    from shellgrip.materials import CompressibleNeoHookean, IncompressibleNeoHookean

    if incompressible and isinstance(material, CompressibleNeoHookean) and material.nu > 0.49:
        return IncompressibleNeoHookean(G=material.G, density=material.density,
                                        name=f"{getattr(material, 'name', 'shell')} "
                                             "(incompressible condensation)")
    return material


def gripper_model(design, resolution: GripperMesh = GripperMesh(),
                  imperfection=None, n_thickness: int = 3,
                  incompressible_shell: bool = True, crease: str = "joint",
                  contact: bool = True, contact_stiffness: float | None = None,
                  self_contact: bool = True) -> GripperModel:
    """Build the discrete gripper of ``design``.

    Args:
        design: :class:`~shellgrip.design.GripperDesign`.
        resolution: :class:`GripperMesh`.
        imperfection: optional (n, 3) vertex offsets (m) added to the perfect geometry
            (stress-free: the imperfect shape is the rest state), see
            :mod:`shellgrip.shell.imperfections`.
        n_thickness: Gauss points through the thickness.
        incompressible_shell: condense a nearly incompressible shell material as
            incompressible (:func:`shell_material_for_kernels`).
        crease: ``"joint"`` (default): the equator edges measure their tilt from the rest
            fold, so each side bends as if its own rest normal were attached to the joint
            (a rigid joint, as in the axisymmetric model); ``"tan"``: the plain element,
            tan(phi) about the 45 degree rest tilt, whose d tan/d phi = 2 doubles the
            curvature per rotation on both sides of the crease (too stiff: kept for
            comparison, docs/deflation.md).
        contact: frictionless penalty contact film-shell, shell-film and (with
            ``self_contact``) shell-shell (:func:`shellgrip.shell.contact.gripper_contact`).
        contact_stiffness: penalty stiffness k (Pa/m); default the softer material's
            Young modulus over the smaller thickness.
    """
    if crease not in ("joint", "tan"):
        raise ValueError(f"crease must be 'joint' or 'tan', got {crease!r}")
    from shellgrip.jaxconfig import ensure_x64
    from shellgrip.mesh import gripper_mesh
    from shellgrip.shell.cavity import enclosed_volume

    ensure_x64()
    r = resolution
    mesh, part = gripper_mesh(design.R, design.theta, r.n_circ, r.n_merid, r.n_film,
                              design.valve_angle, r.grading, r.coarsening, r.growth)
    perfect = np.array(mesh.points)
    if imperfection is not None:
        w = np.asarray(imperfection, float)
        if w.shape != perfect.shape:
            raise ValueError(f"imperfection must have shape {perfect.shape} (one offset per "
                             f"vertex, m), got {w.shape}")
        mesh = mesh.with_points(perfect + w)
    thickness = np.where(part == 0, design.h, design.t)
    density = np.where(part == 0, design.shell.density, design.film.density)
    shell_mat = shell_material_for_kernels(design.shell, incompressible_shell)
    shell = CompositeShellModel(
        mesh, shell_mat, thickness, Supports(clamped=mesh.node_sets["valve"]),
        n_thickness=n_thickness, materials=(shell_mat, design.film), part=part,
        shifted=crease_elements(mesh),
        fold_edges=crease_edges(mesh) if crease == "joint" else None)
    mass = lumped_mass(mesh, thickness, density, shell.n_edges)
    V0 = enclosed_volume(mesh.points, mesh.triangles)
    if not (V0 > 0 and math.isfinite(V0)):
        raise ValueError(f"gripper mesh encloses a non-positive volume {V0!r} m^3: "
                         "check its orientation")
    pen = None
    if contact:
        from shellgrip.shell.contact import gripper_contact

        k = contact_stiffness
        if k is None:
            k = min(design.shell.E, design.film.E) / min(design.h, design.t)
        pen = gripper_contact(mesh, part, design.h, design.t, k, self_contact)
    return GripperModel(design, mesh, perfect, part, shell, mass, V0, r, pen)
