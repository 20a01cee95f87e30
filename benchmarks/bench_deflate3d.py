"""Benchmarks of the 3D gripper deflation (issue 5).  Prints tables; quoted in
docs/deflation.md.  Heavy: run by hand, e.g.

    python benchmarks/bench_deflate3d.py timing --levels 16 24 32
    python benchmarks/bench_deflate3d.py newton --levels 16 32 [--designs 0.052,0.048 ...]
    python benchmarks/bench_deflate3d.py timestep --level 16 --designs 0.0113,0.015 --to 0.6
    python benchmarks/bench_deflate3d.py stall --levels 28 --designs 0.024,0.075 --to 0.4
    python benchmarks/bench_deflate3d.py bordered --levels 16 32 40
    python benchmarks/bench_deflate3d.py mesh --levels 16 24 32
    python benchmarks/bench_deflate3d.py imperfection --level 24
    python benchmarks/bench_deflate3d.py map --level 16
    python benchmarks/bench_deflate3d.py axisym --levels 16 24 32
    python benchmarks/bench_deflate3d.py prebuckling --meshes 16,4,4 32,8,8 48,12,12
    python benchmarks/bench_deflate3d.py prebuckling --meshes 16,4,8 --crease tan --rigid
    python benchmarks/bench_deflate3d.py prebuckling --meshes 32,8,8,3   # shell grading 3
    python benchmarks/bench_deflate3d.py prebuckling --meshes 128,1,1,1,4,1.25  # graded
    python benchmarks/bench_deflate3d.py startup --level 32   # kernels traced vs loaded

``--level N`` is the equator node count (GripperMesh.from_level).  Each run writes its
outputs under benchmarks/out/deflate3d/<case>/ so the curves can be inspected.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parent / "out" / "deflate3d"


def _run(hbar=0.052, tbar=0.048, level=16, amp=0.01, method="dynamic", to=0.84, tag=None,
         newton=None, dt_max=None, stall_check=0):
    """One deflation; every option not given is the CLI's default (``newton`` included:
    modified Newton since session 12; until session 16 this helper ran full Newton)."""
    from shellgrip.analysis.deflate3d import Deflate3DOptions, deflate3d
    from shellgrip.design import GripperDesign
    from shellgrip.shell.gripper import GripperMesh

    d = GripperDesign.from_normalized(hbar, tbar)
    default_newton = Deflate3DOptions().newton
    newton = newton or default_newton
    extra = ({} if dt_max is None else {"dt_max": dt_max}) | {"stall_check": stall_check}
    opt = Deflate3DOptions(to=to, method=method, mesh=GripperMesh.from_level(level),
                           imperfection=amp, newton=newton, **extra)
    tag = tag or (f"h{hbar:.3f}_t{tbar:.3f}_N{level}_a{amp:g}_{method}"
                  + ("" if newton == default_newton else f"_{newton}")
                  + ("" if dt_max is None else f"_dt{dt_max:g}")
                  + ("" if not stall_check else f"_stall{stall_check}"))
    return deflate3d(d, opt, out=OUT / tag, progress=False)


def _row(res) -> dict:
    s = res.summary()
    return {"hbar": s["hbar"], "tbar": s["tbar"], "free_dofs": s["mesh"]["n_free_dofs"],
            "n_circ": s["mesh"]["n_circ"], "regime": s["regime"], "M_DC": s["M_DC"],
            "M_CF": s["M_CF"], "onset_dVbar": s["onset_dVbar"], "onset_P_Pa": s["onset_P_Pa"],
            "onset_method": s["onset_method"], "nonaxisym_dVbar": s["onset_nonaxisym_dVbar"],
            "increments": s["increments"], "completed": s["completed"],
            "iterations": int(np.sum(res.iterations)), "M_CF_max": s["M_CF_max"],
            "KE/SE_max": s["kinetic_to_strain_max"], "elapsed_s": s["elapsed_s"],
            **{k: v for k, v in s["timings_s"].items()}}


def _print(rows, keys):
    print(" | ".join(keys))
    for r in rows:
        out = []
        for k in keys:
            v = r.get(k)
            out.append(f"{v:.4g}" if isinstance(v, float) else str(v))
        print(" | ".join(out))


def timing(levels):
    rows = [_row(_run(level=n)) for n in levels]
    _print(rows, ["n_circ", "free_dofs", "increments", "regime", "M_DC", "M_CF", "elapsed_s",
                  "assembly_s", "force_s", "volume_s", "energy_s", "linear_solve_and_other_s",
                  "imperfection_setup_s", "output_s"])
    if len(rows) >= 2:
        x = np.log([r["free_dofs"] for r in rows])
        y = np.log([r["elapsed_s"] for r in rows])
        print(f"time ~ DOFs^{np.polyfit(x, y, 1)[0]:.2f}")
    return rows


def newton(levels, designs):
    """Full against modified Newton in the dynamic path (DynamicsOptions.newton): the same
    designs and meshes run both ways, one after the other in this process."""
    rows = []
    for hbar, tbar in designs:
        for n in levels:
            for mode in ("full", "modified"):
                r = _row(_run(hbar=hbar, tbar=tbar, level=n, newton=mode))
                r["newton"] = mode
                rows.append(r)
                print(f"[newton] {hbar} {tbar} N={n} {mode}: {r['elapsed_s']:.1f} s, "
                      f"regime {r['regime']}", flush=True)
    _print(rows, ["hbar", "tbar", "n_circ", "free_dofs", "newton", "regime", "M_DC", "M_CF",
                  "M_CF_max", "onset_dVbar", "increments", "iterations", "completed",
                  "elapsed_s", "assembly_s", "force_s"])
    return rows


def timestep(level, designs, to, dt_maxes=(0.2, 0.1, 0.05, 0.025)):
    """The dynamic path's snap against dt_max (docs/deflation.md, "The time step and the
    snap"), with the static arc length on the same mesh and imperfection as the
    independent answer (its pressure maximum and volume limit point)."""
    rows = []
    for hbar, tbar in designs:
        st = _run(hbar=hbar, tbar=tbar, level=level, method="static", to=to)
        P, dv = np.asarray(st.P), np.asarray(st.dVbar)
        k = int(np.argmax(P))
        print(f"[timestep] {hbar} {tbar} N={level} static: P max {P[k]:.3f} Pa at "
              f"{dv[k]:.4f}, furthest volume {dv.min():.4f}, stability lost at "
              f"{st.stability_lost_dVbar:.4f}; {st.stopped or 'completed'}", flush=True)
        for dt in dt_maxes:
            r = _row(_run(hbar=hbar, tbar=tbar, level=level, to=to, dt_max=dt))
            r["dt_max"] = dt
            rows.append(r)
            print(f"[timestep] {hbar} {tbar} N={level} dt_max={dt}: onset "
                  f"{r['onset_dVbar']:.3f}, M_DC {r['M_DC']:.3f}, {r['elapsed_s']:.1f} s",
                  flush=True)
    _print(rows, ["hbar", "tbar", "n_circ", "dt_max", "regime", "onset_dVbar", "onset_method",
                  "M_DC", "M_CF", "increments", "iterations", "completed", "elapsed_s"])
    return rows


def stall(levels, designs, to):
    """The dynamic path with the stall check off and on (Deflate3DOptions.stall_check):
    rejected steps and what they cost, the path's metrics, the time."""
    rows = []
    for hbar, tbar in designs:
        for n in levels:
            for check in (0, 6):
                res = _run(hbar=hbar, tbar=tbar, level=n, to=to, stall_check=check)
                r = _row(res) | {"stall_check": check} | res.rejections
                rows.append(r)
                print(f"[stall] {hbar} {tbar} N={n} stall_check={check}: "
                      f"{r['elapsed_s']:.1f} s", flush=True)
    _print(rows, ["hbar", "tbar", "n_circ", "stall_check", "regime", "M_DC", "M_CF",
                  "onset_dVbar", "increments", "iterations", "newton_rejections",
                  "rejected_iterations", "rejected_tangents", "completed", "elapsed_s"])
    return rows


def bordered(levels):
    """Fill and time of the static path's volume-bordered tangent (default design, no
    imperfection, reference state): SuperLU's partial pivoting against the symmetric,
    diagonal-pivot factorisation the path uses (deflate3d._bordered_lu)."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    from shellgrip.analysis.deflate3d import Deflate3DOptions, _bordered_lu, build_model
    from shellgrip.design import GripperDesign
    from shellgrip.shell.gripper import GripperMesh

    rows = []
    for n in levels:
        model, _ = build_model(GripperDesign(), Deflate3DOptions(
            mesh=GripperMesh.from_level(n), imperfection=0.0))
        u = np.zeros(model.n_free)
        _, K = model.internal(u)
        dg = model.volume_derivatives(u)[1] / model.V0
        A = sp.bmat([[K, sp.csc_matrix(-dg[:, None])], [sp.csr_matrix(dg[None, :]), None]],
                    format="csc")
        t0 = time.perf_counter()
        partial = spla.splu(A, permc_spec="MMD_AT_PLUS_A")
        t1 = time.perf_counter()
        lu = _bordered_lu(K.tocsc(), dg)
        lu.solve(np.ones(A.shape[0]))
        t2 = time.perf_counter()
        rows.append({"n_circ": n, "size": A.shape[0],
                     "partial_nnz": partial.L.nnz + partial.U.nnz, "partial_s": t1 - t0,
                     "diagonal_nnz": lu.lu.L.nnz + lu.lu.U.nnz, "diagonal_s": t2 - t1,
                     "fallback": lu.pivoting})
    _print(rows, ["n_circ", "size", "partial_nnz", "partial_s", "diagonal_nnz", "diagonal_s",
                  "fallback"])
    return rows


def mesh(levels):
    rows = [_row(_run(level=n)) for n in levels]
    _print(rows, ["n_circ", "free_dofs", "regime", "onset_dVbar", "onset_P_Pa", "M_CF",
                  "M_DC", "nonaxisym_dVbar", "elapsed_s"])
    if len(rows) >= 2:
        a, b = rows[-2], rows[-1]
        for k in ("onset_dVbar", "M_CF"):
            if all(math.isfinite(r[k]) for r in (a, b)) and b[k] != 0:
                print(f"{k}: change between the two finest meshes "
                      f"{abs(a[k] - b[k]) / abs(b[k]) * 100:.2f} %")
    return rows


def imperfection(level):
    rows = [_row(_run(level=level, amp=a)) | {"amp_h": a} for a in (0.001, 0.01, 0.05)]
    _print(rows, ["amp_h", "regime", "onset_dVbar", "onset_P_Pa", "onset_method", "M_DC",
                  "M_CF", "M_CF_max", "nonaxisym_dVbar", "completed", "elapsed_s"])
    return rows


#: designs across the (hbar, tbar) square: thin shell / thick film, comparable,
#: thick shell / thin film, and between
MAP_DESIGNS = [(0.02, 0.09), (0.1, 0.01), (0.03, 0.08), (0.08, 0.02), (0.04, 0.06),
               (0.06, 0.03), (0.09, 0.06), (0.052, 0.048)]


def design_map(level, method="dynamic", only=None):
    rows = []
    for i, (h, t) in enumerate(MAP_DESIGNS):
        if only and i not in only:
            continue
        rows.append(_row(_run(h, t, level=level, method=method)))
        r = rows[-1]
        print(f"  done hbar={h} tbar={t}: regime {r['regime']} M_DC={r['M_DC']:.3g} "
              f"M_CF={r['M_CF']:.3g} onset {r['onset_dVbar']:.3g} completed {r['completed']}",
              flush=True)
    _print(rows, ["hbar", "tbar", "regime", "onset_dVbar", "onset_P_Pa", "onset_method",
                  "M_DC", "M_CF", "completed", "elapsed_s"])
    return rows


def _axisym_reference(design, to, **options):
    """The axisymmetric path of ``design`` to -dVbar = ``to`` in steps of 0.0025 and a
    cubic spline P(-dVbar) through it: (result, spline).  ``np.interp`` on the default
    adaptive path (steps up to 0.025) lies above the convex P(V) -- by 4.4 % at dVbar
    -0.05 and 2.0 % at -0.10 on the default design -- and was the reference of the
    pre-buckling tables up to session 23 (docs/deflation.md)."""
    from scipy.interpolate import CubicSpline

    from shellgrip.axisym.deflation import DeflationOptions, gripper_deflation

    ax = gripper_deflation(design, DeflationOptions(to=to, step=0.0025, step_max=0.0025,
                                                    **options))
    return ax, CubicSpline(-np.asarray(ax["dVbar"]), np.asarray(ax["P_Pa"]))


def axisym(levels, to=0.2):
    """Pre-buckling P-V of the 3D model (no imperfection, arc-length statics) against the
    axisymmetric solver (shellgrip.axisym.deflation), same design, same dVbar = dV/V0 (each
    model's own V0)."""
    from shellgrip.design import GripperDesign

    t0 = time.perf_counter()
    ax, ref = _axisym_reference(GripperDesign(), to + 0.01)
    t_ax = time.perf_counter() - t0
    print(f"axisym: {ax['mesh']}, {t_ax:.1f} s, first bifurcation {ax['first_bifurcation']}")
    rows = []
    for n in levels:
        res = _run(level=n, amp=0.0, to=to, method="static", tag=f"axisym_cmp_N{n}")
        for dv in np.arange(0.025, to + 1e-9, 0.025):
            p3 = float(np.interp(dv, -res.dVbar, res.P))
            pa = float(ref(dv))
            rows.append({"n_circ": n, "free_dofs": res.mesh["n_free_dofs"], "dVbar": -dv,
                         "P_3d": p3, "P_axisym": pa, "rel_diff": p3 / pa - 1})
        print(f"N = {n}: 3D departure from axisymmetry (M_CF > 0.01) at dVbar = "
              f"{res.onset_nonaxisym_dVbar}, {res.elapsed_s:.1f} s")
    _print(rows, ["n_circ", "free_dofs", "dVbar", "P_3d", "P_axisym", "rel_diff"])
    return rows


PRE_DV = (0.005, 0.01, 0.02, 0.05, 0.10, 0.15)


def _equator_harmonic(m, v) -> tuple[int, float]:
    """Dominant circumferential harmonic of a free-DOF vector ``v`` of the gripper ``m``
    on its equator (:func:`shellgrip.shell.buckling.wave_number`)."""
    from shellgrip.shell.buckling import wave_number

    return wave_number(m.shell, m.full(v), m.equator)


def _asymmetry(m, u) -> float:
    """Largest n >= 1 harmonic of the equator's radial displacement over its mean (n = 0):
    how far a state has left axisymmetry."""
    w = (m._vertex_selector.T @ u).reshape(-1, 3)[m.equator]
    p = m.perfect_points[m.equator]
    a = np.arctan2(p[:, 1], p[:, 0])
    ur = w[:, 0] * np.cos(a) + w[:, 1] * np.sin(a)
    c = np.abs(np.exp(-1j * np.outer(np.arange(len(a) // 2 + 1), a)) @ ur) / len(a)
    return float(c[1:].max() / max(c[0], 1e-300))


def _lowest_modes(m, Keff, lu, mass, k: int = 10):
    """The ``k`` eigenvalues of K_eff v = mu M v nearest zero, M the lumped mass
    (``mass``: positive on the edge-angle DOFs too, 1e-9 of the largest), each with its
    equator harmonic: [(mu, n, fraction of the power in n)]."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    from shellgrip.solvers.linear import trusted_solve

    n = Keff.shape[0]  # lu was checked by inertia(): no per-solve check inside ARPACK
    op = spla.LinearOperator((n, n), matvec=trusted_solve(lu, n), dtype=float)
    vals, vecs = spla.eigsh(Keff, k=k, M=sp.diags(mass), sigma=0.0, which="LM", OPinv=op,
                            tol=1e-9)
    return [(float(vals[i]), *_equator_harmonic(m, vecs[:, i])) for i in np.argsort(vals)]


def _zero_estimates(records, harmonics=(1, 2, 3, 4), asymmetric: float = 0.01):
    """Per harmonic n, the volume (-dVbar) where its lowest eigenvalue reaches zero:
    interpolated where it changes sign, else extrapolated linearly from the last two
    volumes at which the state is still axisymmetric (asymmetry < ``asymmetric``) when
    that zero lies within 0.05 of the last of them: the mesh's own asymmetry is an
    imperfection that takes the path off the fundamental branch near the bifurcation (an
    estimate, named so)."""
    out = {}
    for n in harmonics:
        pts = [(r["dV"], r["lowest_by_n"][str(n)]) for r in records
               if str(n) in r["lowest_by_n"] and r["asymmetry"] < asymmetric]
        for (v0, e0), (v1, e1) in zip(pts, pts[1:], strict=False):
            if e0 > 0 >= e1:
                out[n] = {"dVbar": -(v0 + (v1 - v0) * e0 / (e0 - e1)), "how": "interpolated"}
                break
        else:
            if len(pts) >= 2 and pts[-1][1] < pts[-2][1]:
                (v0, e0), (v1, e1) = pts[-2:]
                zero = v1 + (v1 - v0) * e1 / (e0 - e1)
                if zero - v1 <= 0.05:  # farther is no estimate (a flat eigenvalue)
                    out[n] = {"dVbar": -zero,
                              "how": f"extrapolated from dVbar {-v0:g}, {-v1:g}"}
    return out


def _stability(m, u, lam):
    from shellgrip.solvers.linear import inertia

    _, K = m.internal(u)
    _, _, HV = m.volume_derivatives(u)
    Keff = (K + lam * HV).tocsc()
    return Keff, *inertia(Keff)


def prebuckling(meshes, crease="joint", rigid=False, volumes=PRE_DV, stability=False,
                out=None):
    """Pre-buckling pressure at fixed volumes, 3D (bordered Newton at each prescribed
    volume, no imperfection, no dynamics) against the axisymmetric solver; the table of
    docs/deflation.md.  ``rigid``: shell modulus x 1000, so the film is a clamped plate
    whose linear stiffness is p/dV = 192 D / (pi a^6) (reported as dP/dVbar).

    The path is :meth:`GripperModel.volume_path` (secant predictor, step halving,
    bordered Newton with :func:`shellgrip.solvers.linear.factorize`: diagonal pivots,
    backward-error check; SuperLU's default partial pivoting, used up to session 23,
    filled the N = 64 system several times more).  ``stability``: at each
    volume also the number of negative eigenvalues of K + P d2V/du2 (its inertia), its
    eigenvalues nearest zero in the lumped-mass metric with their equator harmonics, and
    per harmonic the volume where the lowest one reaches zero (:func:`_zero_estimates`):
    the 3D bifurcations from the fundamental path, against the axisymmetric solver's
    harmonic checks.  ``out``: a JSON-lines file, one line per
    solved volume (written as it goes)."""
    import dataclasses

    from shellgrip.design import GripperDesign
    from shellgrip.materials import CompressibleNeoHookean
    from shellgrip.shell.gripper import GripperMesh, gripper_model
    from shellgrip.solvers.linear import factorize, single_threaded_blas

    d = GripperDesign()
    if rigid:
        s0 = d.shell
        d = dataclasses.replace(d, shell=CompressibleNeoHookean(
            G=1000 * s0.G, poisson=s0.nu, density=s0.density, name="rigid shell"))
    plate = 192 * (d.film.G * d.t ** 3 / 3) / (math.pi * d.R ** 6) * d.cavity_volume
    ax, ref = _axisym_reference(d, max(volumes) + 0.01, check_bifurcation=stability,
                                harmonics=(1, 2, 3, 4) if stability else None)
    rows = [{"model": "axisym", "mesh": str(ax["mesh"]), "free_dofs": ax["mesh"]["state_dofs"],
             **{f"P@{-v:g}": float(ref(v)) for v in volumes}}]
    if stability:
        rows[0]["bifurcations"] = {b["n"]: -b["dVbar"] for b in ax["bifurcations"]}
        print(f"axisymmetric bifurcations (-dVbar by n): {rows[0]['bifurcations']}")
    print(f"clamped-plate dP/dVbar (rigid-shell limit) = {plate:.3f} Pa")
    sink = open(out, "a") if out else None
    for spec in meshes:
        nc, nm, nf, *g = spec.split(",")  # [grading[,coarsening[,growth]]]
        res = GripperMesh(int(nc), int(nm), int(nf), *(float(v) for v in g))
        m = gripper_model(d, res, crease=crease, contact=False)
        n = m.n_free
        u, lam = np.zeros(n), 0.0
        t0 = time.perf_counter()
        f, K = m.internal(u)
        _, gV, _ = m.volume_derivatives(u)
        lin = m.V0 / (gV @ factorize(K)(gV))
        row = {"model": f"3D {crease}", "mesh": spec, "free_dofs": n, "dP/dVbar_lin": lin}
        print(f"  {spec}: {n} free DOFs, dP/dVbar (linear) {lin:.4g} Pa, "
              f"{time.perf_counter() - t0:.0f} s", flush=True)
        per_volume, iters = [], 0
        mass = m.free_mass().copy()
        mass[mass == 0] = 1e-9 * mass.max()

        path = m.volume_path(volumes)
        for tgt in volumes:
            with single_threaded_blas():
                point = next(path, None)
                if point is None:
                    print(f"  {spec}: no convergence towards dVbar {-tgt:g}; stopping this "
                          f"mesh")
                    row["stopped_at"] = -tgt
                    break
                _, u, lam, newton_iters = point
                iters += newton_iters
                row[f"P@{-tgt:g}"] = lam
                rec = {"mesh": spec, "free_dofs": n, "dV": tgt, "P_Pa": lam,
                       "P_axisym": float(ref(tgt)), "newton": newton_iters,
                       "asymmetry": _asymmetry(m, u), "s": time.perf_counter() - t0}
                if stability:
                    Keff, rec["negative"], lu = _stability(m, u, lam)
                    modes = _lowest_modes(m, Keff, lu, mass)
                    rec["lowest_by_n"] = {}
                    for mu, k, _ in modes:
                        rec["lowest_by_n"].setdefault(str(k), mu)
            per_volume.append(rec)
            if sink:
                sink.write(json.dumps(rec) + "\n")
                sink.flush()
            neg = ""
            if stability:
                low = ", ".join(f"n={k} {v:.4g}" for k, v in sorted(rec["lowest_by_n"].items())
                                if int(k) <= 4)
                neg = f", {rec['negative']} negative eigenvalues; lowest mu: {low}"
            print(f"  {spec}: dVbar {-tgt:g}, P {lam:.5g} Pa "
                  f"({lam / rec['P_axisym'] - 1:+.2%} vs axisym), {newton_iters} Newton, "
                  f"{rec['s']:.0f} s, asymmetry {rec['asymmetry']:.1e}{neg}", flush=True)
        if stability:
            row["bifurcations"] = _zero_estimates(per_volume)
            print(f"  {spec}: zero of the lowest eigenvalue per harmonic: "
                  f"{row['bifurcations']}", flush=True)
        row["newton_iterations"] = iters
        row["seconds"] = time.perf_counter() - t0
        rows.append(row)
        print(row, flush=True)
    if sink:
        sink.close()
    keys = ["model", "mesh", "free_dofs"] + [f"P@{-v:g}" for v in volumes]
    _print(rows, keys)
    return rows


def _startup_child(level: int, exported: bool) -> dict:
    """One process's first evaluations of the gripper at mesh ``level``: the model, its
    tangent with the deferred damping part at rest, and the contact's gradient and
    tangent with the film laid on the shell (so every contact width is used); with
    ``exported`` False the kernels are traced in this process (``shellgrip.kernelcache``
    as without flatbuffers), with True they are loaded from the export cache."""
    import collections
    import sys

    import jax.monitoring

    import shellgrip.kernelcache as kernelcache
    from shellgrip.design import GripperDesign
    from shellgrip.shell.gripper import GripperMesh, gripper_model

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_dynamics_kernels import _film_on_shell

    if not exported:
        kernelcache._serializer_available = lambda: False
    spent = collections.Counter()
    jax.monitoring.register_event_duration_secs_listener(
        lambda event, duration, **kw: spent.update({event: duration}))
    t0 = time.perf_counter()
    m = gripper_model(GripperDesign(), GripperMesh.from_level(level))
    u = np.zeros(m.n_free)
    m.internal(u, damping="deferred")[2]()
    m.internal_force(u)
    x = _film_on_shell(m, np.random.default_rng(1))
    m.contact.forces_and_stiffness(x, psd="deferred")[3]()
    m.contact.energy(x)
    return {"exported": exported, "first_calls_s": time.perf_counter() - t0,
            "tracing_s": spent["/jax/core/compile/jaxpr_trace_duration"],
            "lowering_s": spent["/jax/core/compile/jaxpr_to_mlir_module_duration"],
            "compiling_s": spent["/jax/core/compile/backend_compile_duration"]}


def startup(level: int, repeat: int = 2):
    """The kernels' start-up cost per process, traced (the code before session 16) against
    loaded from the export cache; each in fresh processes, ``repeat`` times, after one
    process that writes the exports (XLA's persistent compilation cache serves both)."""
    import subprocess
    import sys

    def child(exported):
        out = subprocess.run([sys.executable, __file__, "startup-child", "--level",
                              str(level), "--exported", str(int(exported))],
                             capture_output=True, text=True, check=True)
        return json.loads(out.stdout.strip().splitlines()[-1])

    child(True)  # writes the exports of this source, if missing
    rows = [child(exported) for _ in range(repeat) for exported in (False, True)]
    _print(rows, ["exported", "first_calls_s", "tracing_s", "lowering_s", "compiling_s"])
    return rows


def main():
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("what", choices=["timing", "newton", "timestep", "stall", "bordered",
                                    "mesh", "imperfection", "map", "axisym", "prebuckling",
                                    "startup", "startup-child"])
    p.add_argument("--designs", nargs="*", default=["0.052,0.048"],
                   help="newton, timestep: HBAR,TBAR per design")
    p.add_argument("--meshes", nargs="*", default=["16,4,4", "32,8,8"],
                   help="prebuckling: n_circ,n_merid,n_film[,grading[,coarsening[,growth]]] "
                        "per 3D mesh")
    p.add_argument("--crease", default="joint", choices=["joint", "tan"])
    p.add_argument("--rigid", action="store_true", help="prebuckling: shell G x 1000")
    p.add_argument("--stability", action="store_true",
                   help="prebuckling: eigenvalues of the tangent at each volume and the "
                        "3D bifurcation volumes")
    p.add_argument("--out", default=None, help="prebuckling: JSON-lines file, one line "
                   "per solved volume")
    p.add_argument("--volumes", type=float, nargs="*", default=list(PRE_DV),
                   help="prebuckling: the -dVbar at which to compare (increasing)")
    p.add_argument("--only", type=int, nargs="*", default=None,
                   help="map: indices into MAP_DESIGNS (to split the map over processes)")
    p.add_argument("--levels", type=int, nargs="*", default=[16, 24, 32])
    p.add_argument("--level", type=int, default=16)
    p.add_argument("--method", default="dynamic", choices=["dynamic", "static"])
    p.add_argument("--to", type=float, default=0.2)
    p.add_argument("--exported", type=int, default=1, help="startup-child: 1 or 0")
    a = p.parse_args()
    if a.what == "startup-child":  # one process of `startup`: a JSON line, no files
        print(json.dumps(_startup_child(a.level, bool(a.exported))))
        return
    t0 = time.perf_counter()
    designs = [tuple(float(v) for v in d.split(",")) for d in a.designs]
    rows = {"timing": lambda: timing(a.levels), "mesh": lambda: mesh(a.levels),
            "newton": lambda: newton(a.levels, designs),
            "timestep": lambda: timestep(a.level, designs, a.to),
            "stall": lambda: stall(a.levels, designs, a.to),
            "bordered": lambda: bordered(a.levels),
            "imperfection": lambda: imperfection(a.level),
            "map": lambda: design_map(a.level, a.method, a.only),
            "axisym": lambda: axisym(a.levels, a.to),
            "prebuckling": lambda: prebuckling(a.meshes, a.crease, a.rigid, a.volumes,
                                               a.stability, a.out),
            "startup": lambda: startup(a.level)}[a.what]()
    OUT.mkdir(parents=True, exist_ok=True)
    tag = "" if a.only is None else "_" + "_".join(str(i) for i in a.only)
    (OUT / f"bench_{a.what}{tag}.json").write_text(json.dumps(rows, indent=2, default=str))
    print(f"total {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
