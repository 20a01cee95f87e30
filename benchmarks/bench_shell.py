"""3D shell benchmarks: free-hemisphere buckling convergence and timing, Newton-step cost
against DOFs, peak memory (the CalculiX comparison is benchmarks/bench_calculix.py).

Run:  python benchmarks/bench_shell.py [--quick] [--max-dofs 100000]
      python benchmarks/bench_shell.py --kernels [--sizes 32,64]   # element Hessians only
      python benchmarks/bench_shell.py --morley    # clamped disk: the film's bending error
      python benchmarks/bench_shell.py --film-disk [--sizes 16,32,64,128]  # film, large w
      python benchmarks/bench_shell.py --film-disk --sizes 128,192 --coarsening 6  # graded
Prints tables (numbers quoted in docs/shell-formulation.md).
"""

from __future__ import annotations

import argparse
import math
import resource
import time

import numpy as np


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def buckling_convergence(hbar: float, sizes, load: str = "follower"):
    from shellgrip.design import Dome
    from shellgrip.shell.buckling import DomeMeshSpec, buckle_dome

    print(f"\nfree hemisphere hbar = {hbar}, {load} pressure: lowest n = 2 P_c/(E hbar^3)")
    print(f"{'n_circ':>6s} {'nodes':>7s} {'dofs':>7s} {'P_norm(n=2)':>12s} {'change':>8s} "
          f"{'lowest n':>8s} {'time_s':>7s}")
    prev = None
    rows = []
    for n in sizes:
        t0 = time.perf_counter()
        r = buckle_dome(Dome.from_normalized(hbar, math.pi / 2), load=load, modes=4,
                        mesh=DomeMeshSpec(n))
        dt = time.perf_counter() - t0
        v = r.lowest_by_n.get(2, math.nan)
        ch = abs(v - prev) / v if prev else math.nan
        print(f"{n:6d} {r.n_nodes:7d} {r.ndof:7d} {v:12.5f} {100 * ch:7.2f}% "
              f"{r.modes[0].n:8d} {dt:7.1f}", flush=True)
        rows.append((n, r.n_nodes, r.ndof, v, ch, dt))
        prev = v
    return rows


def newton_step_cost(sizes):
    from shellgrip.design import Dome
    from shellgrip.shell.buckling import DomeMeshSpec, dome_model
    from shellgrip.solvers.linear import factorize

    print("\nNewton step (gradient + Hessian + sparse LU + solve), free dome, neo-Hookean")
    print(f"{'n_circ':>6s} {'dofs':>8s} {'grad_s':>7s} {'hess_s':>7s} {'lu_s':>7s} "
          f"{'total_s':>7s} {'peak_rss_MB':>11s}")
    for n in sizes:
        model = dome_model(Dome.from_normalized(0.02, math.pi / 2), DomeMeshSpec(n))
        d = np.zeros(model.ndof)
        model.gradient(d)  # compile / warm the kernels for this chunk size (both: a cold
        model.hessian(d)  # gradient added 5.8 s of compilation to the first row's grad_s)
        t0 = time.perf_counter()
        g = model.gradient(d)
        t1 = time.perf_counter()
        K = model.hessian(d)
        t2 = time.perf_counter()
        lu = factorize(K)
        lu(g[model.free] + 1.0)
        t3 = time.perf_counter()
        print(f"{n:6d} {len(model.free):8d} {t1 - t0:7.2f} {t2 - t1:7.2f} {t3 - t2:7.2f} "
              f"{t3 - t0:7.2f} {peak_rss_mb():11.0f}", flush=True)


def _other_hessians(model):
    """The element Hessian of ShellModel's density and chunks two other ways: jacfwd of
    the gradient of the whole element energy (the gripper's kernel until session 16), and
    chained through the six forms like ShellModel but with the forms' contracted Hessian
    from jax.hessian (21 Hessian-vector products, no compression)."""
    import jax

    from shellgrip.shell.element import forms_vector, make_density, unit_modulus

    unit, scale = unit_modulus(model.material)
    density = make_density(unit, model.n_thickness, model.third_form, model.shifter)

    def flat(q, ref):
        return density(forms_vector(q, ref["slot"]), ref)

    w_k, w_kk, k_q = jax.grad(density), jax.hessian(density), jax.jacfwd(forms_vector)
    k_qq = jax.hessian(lambda q, lam, slot: lam @ forms_vector(q, slot))

    def chained21(q, ref):
        k, J = forms_vector(q, ref["slot"]), k_q(q, ref["slot"])
        return J.T @ w_kk(k, ref) @ J + k_qq(q, w_k(k, ref), ref["slot"])

    out = {}
    for name, f in (("jacfwd", jax.jacfwd(jax.grad(flat))), ("chained21", chained21)):
        kernel = jax.jit(jax.vmap(f))
        out[name] = (lambda kern: lambda d: scale * model._run(kern, model._element_q(d)))(
            kernel)
    return out


def hessian_kernels(sizes, repeat: int = 3):
    """Element Hessians of one state of the free dome (hbar 0.02, neo-Hookean, the
    buckling model's shell-space kinematics): ShellModel's kernel (chained through the six
    form components, their contracted Hessian from 13 compressed Hessian-vector products)
    against the same chain with 21 products and against jacfwd of the gradient of the
    element energy; and the element initial-stress stiffnesses (the buckling K_delta,
    ``make_initial_stress_kernel``) of the same state, whose cost is set against the
    compressed Hessian's in the last column; best of ``repeat`` after a first call
    (compile + run, or a load from the persistent cache)."""
    from shellgrip.design import Dome
    from shellgrip.shell.buckling import DomeMeshSpec, dome_model
    from shellgrip.shell.element import make_initial_stress_kernel

    print("\nelement Hessians of one state, free dome hbar = 0.02 (best of "
          f"{repeat}; s per call)")
    print(f"{'n_circ':>6s} {'triangles':>9s} {'batches':>12s} {'compressed':>10s} "
          f"{'chained21':>9s} {'jacfwd':>7s} {'vs 21':>6s} {'vs jacfwd':>9s} "
          f"{'max_rel_diff':>12s} {'K_sigma':>7s} {'/ Hess':>6s}")
    for n in sizes:
        model = dome_model(Dome.from_normalized(0.02, math.pi / 2), DomeMeshSpec(n))
        d = np.random.default_rng(0).normal(scale=1e-5 * model.mesh.points.std(),
                                            size=model.ndof)
        ks = make_initial_stress_kernel(model.material, model.n_thickness,
                                        model.third_form, model.shifter)
        dd = np.random.default_rng(1).normal(size=model.ndof)
        kernels = {"compressed": model.element_hessians, **_other_hessians(model),
                   "ksigma": lambda d, m=model, k=ks, dq=dd[model.element_dofs]:
                   m._run(k, m._element_q(d), dq)}
        out = {}
        for name, f in kernels.items():
            H = f(d)
            best = math.inf
            for _ in range(repeat):
                t0 = time.perf_counter()
                H = f(d)
                best = min(best, time.perf_counter() - t0)
            out[name] = (best, H)
        ref = out["jacfwd"][1]
        diff = max(np.abs(out[k][1] - ref).max() for k in out if k != "ksigma") \
            / np.abs(ref).max()
        batches = "+".join(str(c[2].size) for c in model._chunks)
        c, c21, jf = out["compressed"][0], out["chained21"][0], out["jacfwd"][0]
        print(f"{n:6d} {model.mesh.n_triangles:9d} {batches:>12s} {c:10.3f} {c21:9.3f} "
              f"{jf:7.3f} {c21 / c:6.2f} {jf / c:9.2f} {diff:12.1e} "
              f"{out['ksigma'][0]:7.3f} {out['ksigma'][0] / c:6.2f}", flush=True)


def _skfem_morley_volume(mesh, nu: float = 0.3) -> float | None:
    """V D / (q a^6) of the clamped unit disk (E 1e6, h 0.01, q 1) on ``mesh`` from
    scikit-fem's Morley triangle (an independent implementation) with the same lumped load;
    None when scikit-fem is not installed (``pip install scikit-fem``)."""
    try:
        from skfem import Basis, BilinearForm, ElementTriMorley, MeshTri, asm, condense, solve
        from skfem.helpers import dd, ddot, trace
    except ImportError:
        return None
    E, h, q = 1e6, 0.01, 1.0
    D = E * h**3 / (12 * (1 - nu**2))

    @BilinearForm
    def plate(u, v, w):
        return D * ((1 - nu) * ddot(dd(u), dd(v)) + nu * trace(dd(u)) * trace(dd(v)))

    m = MeshTri(np.ascontiguousarray(mesh.points[:, :2].T),
                np.ascontiguousarray(mesh.triangles.T))
    basis = Basis(m, ElementTriMorley())
    t, area = mesh.triangles, mesh.triangle_areas()
    f = np.zeros(basis.N)
    np.add.at(f, basis.nodal_dofs[0][t].ravel(), np.repeat(q * area / 3, 3))
    x = solve(*condense(asm(plate, basis), f, D=basis.get_dofs()))
    w = x[basis.nodal_dofs[0]]
    return float(np.sum(area * w[t].mean(axis=1)) * D / q)


def clamped_disk_table(meshes) -> None:
    """The film's bending on its own: the clamped disk (``clamped_disk_case``) against
    V = pi q a^6 / (192 D), and against scikit-fem's Morley triangle on the same mesh."""
    from shellgrip.mesh import disk_mesh
    from shellgrip.shell.benchmarks import clamped_disk_case

    print("\nclamped circular plate, uniform load: V D/(q a^6), reference pi/192 = "
          f"{math.pi / 192:.8f}")
    print(f"{'rim':>4s} {'rings':>5s} {'grading':>7s} {'nu':>6s} {'nodes':>6s} {'V':>12s} "
          f"{'error':>8s} {'Morley (skfem)':>15s} {'rel. diff':>9s}")
    for nc, nr, g, nu in meshes:
        r = clamped_disk_case(nc, nr, grading=g, nu=nu)
        ref = _skfem_morley_volume(disk_mesh(1.0, nc, nr, grading=g), nu)
        ref_s = "not installed" if ref is None else f"{ref:.8e}"
        diff = "" if ref is None else f"{r.result / ref - 1:9.1e}"
        print(f"{nc:4d} {nr:5d} {g:7.2f} {nu:6.4f} {r.n_nodes:6d} {r.result:12.8f} "
              f"{100 * r.error:+7.2f}% {ref_s:>15s} {diff:>9s}", flush=True)


def film_disk_table(sizes, coarsening=1.0, growth=1.25) -> None:
    """The film alone at large deflection (``film_disk_case``): 3D against the
    axisymmetric solver, by rim node count (docs/deflation.md, pre-buckling); with
    ``coarsening`` > 1 on rings graded away from the rim."""
    from shellgrip.shell.benchmarks import film_disk_case

    print("\nclamped Ecoflex disk, a 25 mm, t 1.2 mm, dead pressure of a linear 10 t "
          "deflection: 3D / axisym - 1"
          + (f"; rings graded from the rim, coarsening {coarsening:g}, growth {growth:g}"
             if coarsening != 1.0 else ""))
    print(f"{'rim':>4s} {'rings':>5s} {'DOFs':>6s} {'V (lin.)':>9s} {'P (lin.)':>9s} "
          f"{'V':>8s} {'P at V':>8s} {'time (s)':>8s}")
    for n in sizes:
        r = film_disk_case(n, coarsening=coarsening, growth=growth)
        print(f"{n:4d} {r['n_rad']:5d} {r['free_dofs']:6d} "
              f"{100 * r['linear_volume_error']:+8.2f}% {100 * r['linear_pressure_error']:+8.2f}% "
              f"{100 * r['volume_error']:+7.2f}% {100 * r['pressure_error']:+7.2f}% "
              f"{r['seconds']:8.1f}", flush=True)
    print(f"axisymmetric path: linear limit vs the clamped plate {r['axisym_linear_error']:+.1e},"
          f" V / V_linear-plate at the full pressure {r['axisym_over_linear_plate']:.3f}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--max-dofs", type=int, default=100_000)
    ap.add_argument("--kernels", action="store_true",
                    help="only the element-Hessian kernel table")
    ap.add_argument("--sizes", default="32,64,128", help="base nodes for --kernels")
    ap.add_argument("--morley", action="store_true",
                    help="only the clamped-disk table (the film's bending error)")
    ap.add_argument("--film-disk", action="store_true",
                    help="only the film-disk table (3D vs axisym at large deflection)")
    ap.add_argument("--coarsening", type=float, default=1.0,
                    help="--film-disk: grade the rings away from the rim up to this factor")
    ap.add_argument("--growth", type=float, default=1.25,
                    help="--film-disk: ring-to-ring spacing ratio of the graded rings")
    args = ap.parse_args()
    from shellgrip.jaxconfig import ensure_x64

    ensure_x64()
    if args.film_disk:
        sizes = "16,32,64,128" if args.sizes == "32,64,128" else args.sizes
        film_disk_table([int(v) for v in sizes.split(",")], args.coarsening, args.growth)
        return
    if args.kernels:
        hessian_kernels([int(v) for v in args.sizes.split(",")])
        return
    if args.morley:
        meshes = [(32, 4, 1.0), (32, 8, 1.0), (32, 16, 1.0), (32, 8, 0.5), (32, 8, 3.0),
                  (32, 16, 3.0), (64, 8, 1.0), (64, 16, 1.0), (64, 32, 1.0), (128, 32, 1.0),
                  (128, 64, 1.0), (256, 64, 1.0)]
        # nu = 0.3 as in the plate benchmarks; 0.4999 is the film (docs/deflation.md)
        clamped_disk_table([(*m, 0.3) for m in meshes]
                           + [(n, n // 4, 1.0, 0.4999) for n in (16, 32, 48, 64)])
        return
    sizes = [32, 48, 64] if args.quick else [32, 48, 64, 96, 128]
    buckling_convergence(0.02, sizes, "follower")
    print("\n(CalculiX side by side: python benchmarks/bench_calculix.py)")
    # ndof ~ 6 x nodes ~ 6 x 0.64 n^2 / 4 for the hemisphere ring mesh
    steps = [n for n in (64, 128, 192, 256, 320, 400) if 6 * 0.16 * n * n * 1.6 <= args.max_dofs]
    newton_step_cost(steps[:3] if args.quick else steps)


if __name__ == "__main__":
    main()
