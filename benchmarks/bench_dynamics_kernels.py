"""The two per-iteration costs of the 3D deflation's implicit dynamics, measured.

    python benchmarks/bench_dynamics_kernels.py [--levels 16 24 32 40]

1. Sparse LU of the effective stiffness Keff = M / (beta dt^2) + (1 + alpha)(K + beta_R
   gamma / (beta dt) K) - (1 + alpha) lam H_V of the default gripper (dt = 0.05 s,
   alpha = -0.05, beta_R = 0.01 s, lam = 10: a representative iterate near rest): SciPy's
   ``splu(permc_spec="MMD_AT_PLUS_A")`` with its default partial pivoting (what the
   integrator used until session 6) against :func:`shellgrip.solvers.linear.factorize`
   (symmetric mode, diagonal pivots, residual-checked; what it uses now).  Columns: fill
   (nonzeros of L + U), time per factorisation (best of 3), relative residual of one
   solve.
2. One ``GripperModel.internal`` call (best of 5) at a small random state: forces and
   tangent only; with the damping stiffness K_d assembled eagerly (``damping=True``,
   per element a 21 x 21 eigen-decomposition, the session-5 default at every Newton
   iteration); with it deferred (``damping="deferred"``, assembled once per accepted
   step); and the deferred K_d assembly alone.
3. The positive part of the element Hessians (``shellgrip.shell.model.psd_part``): its
   reconstruction V max(w, 0) V^T as the three-operand einsum it was until session 6
   against the batched matmul it is now (the eigen-decomposition itself is common to
   both and left out).
4. The element Hessians of the gripper's two material groups (``element_hessians``,
   best of 5) with the batch sizes of session 7 (``shellgrip.shell.gripper._chunk_size``:
   the power of two from 64 to 2048 with the least modelled cost, calls x (batch + 25))
   against the former next-power-of-two batch per group (352 + 260 triangles at N = 32
   ran as 512 + 512);
   columns: elements computed including the padding, time, time per computed element,
   largest difference.
5. The penalty contact's gradient and tangent (``PenaltyContact.forces_and_stiffness``,
   with the deferred positive part called too, best of 5) with the film laid on the
   shell: every film vertex moved radially to 0.7-1.0 clearances from the hemisphere's
   mid-surface, as late in a stroke (a constructed state, no solve).  Each active
   slave's kernel row cut to the smallest of ``shellgrip.shell.contact.WIDTHS`` that
   holds its candidates (session 15) against every row at the full NEAREST width (the
   code before); columns: active slaves, slaves per width, the two times, largest
   difference of the tangents.
6. The contact's candidate pairs (``PenaltyContact.pairs``, best of 5), at rest and with
   the film laid on the shell as in 5: every call building its groups' neighbour lists
   afresh (a k-d tree per group, the exclusion test: the code before session 16) against
   a call that reuses lists built at a state 0.1 clearances away (``shellgrip.shell.contact.SKIN``);
   columns: the two times and whether the pairs are identical.
7. The positive part of the element Hessians whole (eigen-decomposition included,
   ``psd_part``) on one thread against two (session 16, batches >= ``PSD_SPLIT``).

Prints seven tables; times are wall seconds on the machine it runs on.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


def best(repeat, f, *args, **kwargs):
    """Shortest of ``repeat`` wall times of f(*args, **kwargs) (s)."""
    t = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f(*args, **kwargs)
        t.append(time.perf_counter() - t0)
    return min(t)


def _by_einsum(V, w):
    return np.einsum("...ik,...k,...jk->...ij", V, w, V)


def _by_matmul(V, w):
    return (V * w[..., None, :]) @ np.swapaxes(V, -1, -2)


def _power_of_two_batch(m: int) -> int:
    """The gripper's batch size per material group until session 7."""
    return min(2048, 1 << max(int(np.ceil(np.log2(max(m, 1)))), 6))


def _computed(model) -> int:
    """Elements the kernels evaluate per call, padding included."""
    return sum(len(el) for chunks in model.shell._group_chunks for el, _, _ in chunks)


def _film_on_shell(m, rng):
    """Deformed points (n, 3) of gripper model ``m`` with every film vertex moved onto the
    hemisphere's inside, 0.7 to 1.0 clearances from its mid-surface (overlaps 0 to 0.3 c)."""
    d = m.design
    x = np.array(m.mesh.points)
    shell_v = np.unique(m.mesh.triangles[m.part == 0])
    film_v = np.setdiff1d(np.unique(m.mesh.triangles[m.part == 1]), shell_v)
    r = np.hypot(x[film_v, 0], x[film_v, 1])
    on_sphere = np.column_stack([x[film_v, :2], np.sqrt(np.maximum(d.R ** 2 - r ** 2, 0))])
    on_sphere /= np.linalg.norm(on_sphere, axis=1, keepdims=True)
    c = 0.5 * (d.h + d.t)
    x[film_v] = on_sphere * (d.R - c * (0.7 + 0.3 * rng.random(len(film_v))))[:, None]
    return x


def _unit_rows(rng, shape):
    """Random unit vectors, one per row."""
    v = rng.standard_normal(shape)
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _contact(c, x):
    out = c.forces_and_stiffness(x, psd="deferred")
    out[3]()
    return out[1]


def main(levels):
    import shellgrip.shell.contact as contact
    import shellgrip.shell.gripper as gripper
    import shellgrip.shell.model as shell_model
    from shellgrip.design import GripperDesign
    from shellgrip.shell.gripper import GripperMesh, gripper_model
    from shellgrip.solvers.linear import factorize, single_threaded_blas

    lu_rows, int_rows, psd_rows, chunk_rows, contact_rows = [], [], [], [], []
    list_rows, split_rows = [], []
    with single_threaded_blas():
        for n in levels:
            m = gripper_model(GripperDesign(), GripperMesh.from_level(n))
            nf = m.n_free
            u = 1e-5 * np.random.default_rng(0).standard_normal(nf)
            f, K = m.internal(u)
            _, _, H = m.volume_derivatives(u)
            dt, alpha, beta_r = 0.05, -0.05, 0.01
            bn = 0.25 * (1 - alpha) ** 2
            gamma = 0.5 - alpha
            Keff = (sp.diags(m.free_mass() / (bn * dt * dt))
                    + (1 + alpha) * (K + beta_r * gamma / (bn * dt) * K)
                    - (1 + alpha) * 10.0 * H).tocsc()
            b = np.ones(nf)
            old = spla.splu(Keff, permc_spec="MMD_AT_PLUS_A")
            t_old = best(3, spla.splu, Keff, permc_spec="MMD_AT_PLUS_A")
            new = factorize(Keff)
            t_new = best(3, factorize, Keff)
            res = [float(np.linalg.norm(Keff @ s(b) - b) / np.linalg.norm(b))
                   for s in (old.solve, new)]
            lu_rows.append((n, nf, Keff.nnz, old.L.nnz + old.U.nnz, t_old, res[0],
                            new.lu.L.nnz + new.lu.U.nnz, t_new, res[1]))

            m.internal(u, damping=True)  # compile and warm every kernel first
            plain = best(5, m.internal, u)
            eager = best(5, m.internal, u, damping=True)
            deferred = best(5, m.internal, u, damping="deferred")
            kd = m.internal(u, damping="deferred")[2]
            alone = best(5, kd)
            int_rows.append((n, nf, m.mesh.n_triangles, plain, eager, deferred, alone))

            ke = m.shell.element_hessians(m.full(u))
            w, V = np.linalg.eigh(0.5 * (ke + np.swapaxes(ke, 1, 2)))
            wp = np.maximum(w, 0.0)
            t_es = best(5, _by_einsum, V, wp)
            t_mm = best(5, _by_matmul, V, wp)
            same = np.abs(_by_einsum(V, wp) - _by_matmul(V, wp)).max()
            psd_rows.append((n, len(ke), t_es, t_mm, same / np.abs(ke).max()))

            d = m.full(u)
            t_now = best(5, m.shell.element_hessians, d)
            now_size = gripper._chunk_size
            gripper._chunk_size = _power_of_two_batch
            try:
                m_old = gripper_model(GripperDesign(), GripperMesh.from_level(n))
                ke_old = m_old.shell.element_hessians(d)  # compile
                t_pow = best(5, m_old.shell.element_hessians, d)
            finally:
                gripper._chunk_size = now_size
            diff = np.abs(ke_old - ke).max() / np.abs(ke).max()
            chunk_rows.append((n, m.mesh.n_triangles, _computed(m_old), t_pow, _computed(m),
                               t_now, diff))

            x = _film_on_shell(m, np.random.default_rng(1))
            mask = m.contact.pairs(x)[2]
            count = mask.sum(axis=1)
            widths = np.asarray(contact.WIDTHS)[np.searchsorted(contact.WIDTHS, count)]
            per_width = ", ".join(f"{w}: {int(np.sum(widths == w))}" for w in contact.WIDTHS)
            K_cut = _contact(m.contact, x)
            t_cut = best(5, _contact, m.contact, x)
            now_widths = contact.WIDTHS
            contact.WIDTHS = (contact.NEAREST,)
            try:
                K_full = _contact(m.contact, x)
                t_full = best(5, _contact, m.contact, x)
            finally:
                contact.WIDTHS = now_widths
            diff = abs(K_cut - K_full).max() / abs(K_full).max()
            contact_rows.append((n, len(count), per_width, t_full, t_cut, diff))

            c = m.contact
            step = 0.1 * min(g.clearance for g in c.groups)
            for state, xs in (("rest", np.array(m.mesh.points)), ("film on shell", x)):
                moved = xs + step * _unit_rows(np.random.default_rng(2), xs.shape)

                def fresh(c=c, xs=xs):
                    c._lists[:] = [None] * len(c.groups)
                    return c.pairs(xs)

                t_fresh = best(5, fresh)
                want = fresh()
                c.pairs(moved)  # lists built 0.1 clearances away
                t_reuse = best(5, c.pairs, xs)
                same = all(np.array_equal(a, b) for a, b in zip(c.pairs(xs), want,
                                                                 strict=True))
                list_rows.append((n, state, len(want[0]), t_fresh, t_reuse, same))

            t_one = best(5, shell_model._psd_part, ke)
            t_two = best(5, shell_model.psd_part, ke)
            split_rows.append((n, len(ke), t_one, t_two))

    tables = [
        (["N", "free DOFs", "Keff nnz", "splu default pivoting: fill", "time (s)", "residual",
          "factorize: fill", "time (s)", "residual"], lu_rows,
         lambda r: [r[0], r[1], r[2], r[3], f"{r[4]:.3f}", f"{r[5]:.1e}", r[6], f"{r[7]:.3f}",
                    f"{r[8]:.1e}"]),
        (["N", "free DOFs", "triangles", "internal (s)", "+ K_d eager (s)",
          "+ K_d deferred (s)", "deferred K_d assembly (s)"], int_rows,
         lambda r: [*r[:3], *(f"{v:.4f}" for v in r[3:7])]),
        (["N", "element matrices", "einsum (s)", "matmul (s)", "largest difference / max |H|"],
         psd_rows, lambda r: [r[0], r[1], f"{r[2]:.4f}", f"{r[3]:.4f}", f"{r[4]:.1e}"]),
        (["N", "triangles", "power-of-two batches: computed", "time (s)", "ms / element",
          "least-cost batches: computed", "time (s)", "ms / element", "difference / max |H|"],
         chunk_rows,
         lambda r: [r[0], r[1], r[2], f"{r[3]:.4f}", f"{1e3 * r[3] / r[2]:.3f}", r[4],
                    f"{r[5]:.4f}", f"{1e3 * r[5] / r[4]:.3f}", f"{r[6]:.1e}"]),
        (["N", "active slaves", "slaves per width", "full width (s)", "cut rows (s)",
          "speed-up", "difference / max |K|"], contact_rows,
         lambda r: [*r[:3], f"{r[3]:.4f}", f"{r[4]:.4f}", f"{r[3] / r[4]:.1f}", f"{r[5]:.1e}"]),
        (["N", "state", "active slaves", "lists built each call (s)", "lists reused (s)",
          "speed-up", "same pairs"], list_rows,
         lambda r: [*r[:3], f"{r[3]:.4f}", f"{r[4]:.4f}", f"{r[3] / r[4]:.1f}", r[5]]),
        (["N", "element matrices", "psd_part, one thread (s)", "two threads (s)", "speed-up"],
         split_rows, lambda r: [r[0], r[1], f"{r[2]:.4f}", f"{r[3]:.4f}", f"{r[2] / r[3]:.2f}"]),
    ]
    print("\n\n".join(_markdown(cols, [cells(r) for r in rows]) for cols, rows, cells in tables))


def _markdown(columns, rows) -> str:
    """A Markdown table of ``columns`` and rows of cells (formatted already)."""
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", type=int, nargs="+", default=[16, 24, 32, 40],
                    help="equator node counts (GripperMesh.from_level)")
    main(ap.parse_args().levels)
