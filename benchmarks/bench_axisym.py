"""Benchmarks of the axisymmetric solver (issue 3): prints tables of size, time, error.

    python benchmarks/bench_axisym.py [--quick]

1. JIT compile time (first call) of the pointwise kernels, separately.
2. Free-dome linear buckling, all harmonics 0..12, per design after warm-up (target 50 ms).
3. The `study dome` grid, 20 hbar x 18 theta = 360 designs (target < 1 min).
4. Gripper deflation to dVbar = -0.84 with bifurcation checks (target < 10 s), by volume
   control and by arc length (same P-V curve and first bifurcation).
5. The P_c/(E hbar^3) table at theta = 90 deg, follower and dead, vs VERIFICATION.md #3b.

6. Gripper deflation past contact (to dVbar = -0.86): penetration and contact force.
7. A thin-shell gripper's axisymmetric pressure maximum by arc length and volume control
   (alone: ``--limit-point``).
8. The thinnest gripper shells (hbar 0.005) to their first bifurcation.
9. The harmonic stability check of one converged point: a dense matrix per wave number
   against the banded combination the deflation uses (alone: ``--checks``).

Timings depend on the machine: every row gives the wall time and the CPU time of this
process (time.process_time), and the load average (os.getloadavg) is printed at the start
and the end (the development box had 2 cores shared by several users).
"""

from __future__ import annotations

import math
import os
import sys
import time

import numpy as np

#: VERIFICATION.md #3b, n = 2 column, P_c/(E hbar^3)
REF_3B_N2 = {(0.01, "dead"): 0.5324, (0.01, "follower"): 0.5591, (0.05, "dead"): 0.4945,
             (0.05, "follower"): 0.5136, (0.1, "dead"): 0.4563, (0.1, "follower"): 0.4683}


class _Clock:
    """Wall and CPU seconds of a block."""

    def __enter__(self):
        self.w, self.c = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc):
        self.wall = time.perf_counter() - self.w
        self.cpu = time.process_time() - self.c


def _load() -> str:
    return "load average " + " ".join(f"{v:.2f}" for v in os.getloadavg())


def main(quick: bool = False) -> None:
    from shellgrip.analysis.buckle import buckle
    from shellgrip.design import Dome, GripperDesign

    print(f"start: {_load()} ({os.cpu_count()} cores)")
    print("== 1. first call (JIT compile or persistent-cache load) ==")
    with _Clock() as c:
        buckle(Dome.from_normalized(0.02), harmonics=[2], modes=1)
    print(f"first buckle() call incl. compile: wall {c.wall:.2f} s, CPU {c.cpu:.2f} s")

    print("\n== 2. free dome, harmonics 0..12, after warm-up ==")
    print(f"{'hbar':>6} {'elements':>8} {'wall ms':>8} {'CPU ms':>8} {'n':>3} {'P_norm':>8}")
    for hb in (0.005, 0.02, 0.1):
        d = Dome.from_normalized(hb)
        buckle(d, modes=1)
        reps = 5
        with _Clock() as c:
            for _ in range(reps):
                r = buckle(d, modes=1)
        print(f"{hb:6.3f} {r.mesh['elements']:8d} {1e3 * c.wall / reps:8.1f} "
              f"{1e3 * c.cpu / reps:8.1f} {r.lowest['n']:3d} {r.P_norm:8.4f}")

    print("\n== 2b. eigenvalue strategy, hbar 0.005 dome: direct Arnoldi only vs with the "
          "shift-invert fallback (alternating, medians of 7 x 5 calls) ==")
    import shellgrip.axisym.buckling as bk

    d = Dome.from_normalized(0.005)
    default_restarts = bk.LR_RESTARTS
    times = {"direct only": [], "with fallback": []}
    for _ in range(7):
        for label, restarts in (("direct only", 10**6), ("with fallback", default_restarts)):
            bk.LR_RESTARTS = restarts
            with _Clock() as c:
                for _ in range(5):
                    r = buckle(d, modes=1)
            times[label].append(1e3 * c.wall / 5)
    bk.LR_RESTARTS = default_restarts
    for label, v in times.items():
        print(f"{label:>14}: median {np.median(v):6.1f} ms, min {min(v):6.1f} ms")

    print("\n== 5. P_c/(E hbar^3) at theta = 90 deg (lowest n), error vs #3b (n = 2) ==")
    print(f"{'hbar':>6} {'load':>9} {'n':>3} {'P_norm':>8} {'#3b':>8} {'error %':>8}")
    for hb in (0.01, 0.02, 0.05, 0.1):
        for load in ("follower", "dead"):
            r = buckle(Dome.from_normalized(hb), load=load, modes=1)
            ref = REF_3B_N2.get((hb, load))
            err = f"{100 * (r.P_norm / ref - 1):8.2f}" if ref else f"{'-':>8}"
            print(f"{hb:6.3f} {load:>9} {r.lowest['n']:3d} {r.P_norm:8.4f} "
                  f"{ref if ref else '-':>8} {err}")

    print("\n== 3. study dome grid ==")
    from shellgrip.axisym.study import dome_study

    nh, nt = (5, 6) if quick else (20, 18)
    hbars = np.linspace(0.005, 0.1, nh)
    thetas = np.linspace(10, 180, nt)
    with _Clock() as c:
        rows = dome_study(hbars, np.radians(thetas))
    els = [r["elements"] for r in rows]
    print(f"{len(rows)} designs ({min(els)}-{max(els)} elements) in wall {c.wall:.1f} s, "
          f"CPU {c.cpu:.1f} s ({1e3 * c.cpu / len(rows):.0f} ms CPU per design)")

    print("\n== 4. gripper deflation to dVbar = -0.84 with bifurcation checks ==")
    from shellgrip.analysis.deflate import deflate
    from shellgrip.axisym.deflation import DeflationOptions, GripperPath, gripper_deflation

    # warm-up: kernels traced / loaded from the persistent cache, the contact kernels too
    # (they first run where the film touches the shell, inside the timed run otherwise)
    deflate(GripperDesign(), to=0.02)
    GripperPath(GripperDesign(), DeflationOptions()).contact.warm_up()
    # "volume, old checks": without the joint term (what the sweep's screen runs)
    for method, joint in (("volume", True), ("arclength", True), ("volume", False)):
        with _Clock() as c:
            res = deflate(GripperDesign(), to=0.84, method=method, joint_moment=joint)
        label = method if joint else f"{method}, old checks"
        print(f"{label:>9}: {len(res.dVbar)} points, wall {c.wall:.1f} s, CPU {c.cpu:.1f} s "
              f"(checks {res.timings_s['bifurcation_checks']:.1f} s wall); first bifurcation "
              f"n = {res.first_bifurcation['n']} at dVbar = {res.first_bifurcation['dVbar']:.4f}"
              f", P_norm = {res.first_bifurcation['P_norm']:.4f}; P_norm(-0.84) = "
              f"{res.P_norm[-1]:.4f}")

    print("\n== 6. default gripper past contact (dVbar -0.86), default mesh, no checks ==")
    print(f"{'contact':>8} {'points':>6} {'wall s':>7} {'contact at':>10} {'min gap/t':>9} "
          f"{'force N':>8} {'P_norm':>8}")
    d = GripperDesign()
    for on in (True, False):
        with _Clock() as c:
            r = gripper_deflation(d, DeflationOptions(to=0.86, check_bifurcation=False,
                                                      contact=on))
        cs = r["contact_start"]["dVbar"] if r["contact_start"] else math.nan
        print(f"{str(on):>8} {len(r['dVbar']):6d} {c.wall:7.1f} {cs:10.4f} "
              f"{r['contact_gap_m'].min() / d.t:9.4f} {r['contact_force_N'][-1]:8.3f} "
              f"{r['P_norm'][-1]:8.4f}")
    limit_point_case()
    thin_gripper_case()
    checks_case()
    print(f"end: {_load()}")


def thin_gripper_case() -> None:
    """8. The thinnest gripper shells (hbar 0.005) to their first bifurcation, default
    harmonics (1..57), two meridian meshes."""
    from shellgrip.axisym.deflation import DeflationOptions, gripper_deflation
    from shellgrip.design import GripperDesign

    print("\n== 8. thin gripper shells (hbar 0.005) to the first bifurcation ==")
    print(f"{'tbar':>6} {'shell el':>8} {'wall s':>7} {'n':>3} {'dVbar':>8} {'P_norm':>8} "
          f"{'atol':>8} {'noise':>8}")
    for tbar in (0.05, 0.005):
        for ne in (40, 80):
            d = GripperDesign.from_normalized(0.005, tbar)
            with _Clock() as c:
                r = gripper_deflation(d, DeflationOptions(to=0.4, shell_elements=ne,
                                                          stop_at_bifurcation=True))
            b = r["first_bifurcation"] or {"n": -1, "dVbar": math.nan, "P_norm": math.nan}
            print(f"{tbar:6.3f} {ne:8d} {c.wall:7.1f} {b['n']:3d} {b['dVbar']:8.4f} "
                  f"{b['P_norm']:8.3f} {r['newton']['atol']:8.1e} "
                  f"{r['newton']['residual_noise']:8.1e}")


def limit_point_case() -> None:
    """7. A thin-shell gripper (hbar 0.02, tbar 0.048, 24 + 16 el.) with an axisymmetric
    pressure maximum: arc length and volume control through it."""
    from shellgrip.axisym.deflation import DeflationOptions, gripper_deflation
    from shellgrip.design import GripperDesign

    print("\n== 7. pressure maximum of a thin-shell gripper (hbar 0.02, tbar 0.048) ==")
    print(f"{'method':>9} {'points':>6} {'wall s':>7} {'CPU s':>6} {'max at dVbar':>12} "
          f"{'P_norm max':>10} {'V monotone':>10}")
    d = GripperDesign.from_normalized(0.02, 0.048)
    for method in ("volume", "arclength"):
        with _Clock() as c:
            r = gripper_deflation(d, DeflationOptions(to=0.7, method=method,
                                                      check_bifurcation=False,
                                                      shell_elements=24, film_elements=16))
        lp = r["first_limit_point"]
        mono = bool(np.all(np.diff(-r["dVbar"]) > 0))
        print(f"{method:>9} {len(r['dVbar']):6d} {c.wall:7.1f} {c.cpu:6.1f} "
              f"{lp['dVbar']:12.4f} {lp['P_norm']:10.4f} {str(mono):>10}")


def checks_case(repeat: int = 5) -> None:
    """9. One converged deflated point (dVbar -0.2) of three designs: the time of the
    stability check of every default harmonic n >= 2, formed as a dense matrix per n
    (``harmonic_matrices_many``) or combined inside the band (``harmonic_bands_many``, what
    ``GripperPath.unstable_harmonics`` does), and whether the two find the same unstable n."""
    from shellgrip.axisym.deflation import DeflationOptions, GripperPath, default_harmonics
    from shellgrip.design import GripperDesign

    print("\n== 9. harmonic stability check of one point: dense per n vs banded ==")
    print(f"{'hbar':>6} {'tbar':>6} {'harmonics':>9} {'dofs':>5} {'dense ms':>9} "
          f"{'banded ms':>9} {'speed-up':>8} {'same':>5}")
    for hbar, tbar in ((0.052, 0.048), (0.0113, 0.035), (0.005, 0.05)):
        path = GripperPath(GripperDesign.from_normalized(hbar, tbar), DeflationOptions())
        y = np.zeros(path.n + 1)
        for target in np.linspace(0.02, 0.2, 10):
            res = path.solve_at(y, target)
            y = res.x
        ns = [n for n in default_harmonics(hbar) if n >= 2]
        q, P = path.split(y)
        forms = [[F["Q"] + P * F["HV"]] for F in path.model.point_forms(q)]

        bad_dense, bad_band = _dense_check(path.model, q, ns, forms), \
            path.unstable_harmonics(y, ns)
        with _Clock() as cd:
            for _ in range(repeat):
                _dense_check(path.model, q, ns, forms)
        with _Clock() as cb:
            for _ in range(repeat):
                path.unstable_harmonics(y, ns)
        print(f"{hbar:6.4f} {tbar:6.3f} {len(ns):9d} {path.model.harmonic_dofs(3)[2]:5d} "
              f"{1e3 * cd.wall / repeat:9.2f} {1e3 * cb.wall / repeat:9.2f} "
              f"{cd.wall / cb.wall:8.2f} {str(bad_dense == bad_band):>5}")



def _dense_check(model, q, ns, forms) -> list:
    """Unstable wave numbers from one dense harmonic matrix per n (the pre-session-12 way)."""
    import scipy.linalg as sla

    from shellgrip.axisym.model import cholesky_banded

    bad = []
    for n, (A,) in zip(ns, model.harmonic_matrices_many(q, ns, forms), strict=True):
        try:
            cholesky_banded(A)
        except sla.LinAlgError:
            bad.append(n)
    return bad


if __name__ == "__main__":
    if "--limit-point" in sys.argv:
        limit_point_case()
    elif "--checks" in sys.argv:
        checks_case()
    else:
        main(quick="--quick" in sys.argv)
