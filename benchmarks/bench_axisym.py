"""Benchmarks of the axisymmetric solver (issue 3): prints tables of size, time, error.

    python benchmarks/bench_axisym.py [--quick]

1. JIT compile time (first call) of the pointwise kernels, separately.
2. Free-dome linear buckling, all harmonics 0..12, per design after warm-up (target 50 ms).
3. The `study dome` grid, 20 hbar x 18 theta = 360 designs (target < 1 min).
4. Gripper deflation to dVbar = -0.84 with bifurcation checks (target < 10 s).
5. The P_c/(E hbar^3) table at theta = 90 deg, follower and dead, vs VERIFICATION.md #3b.

Timings depend on the machine: quote them with its load (the development box had 2
cores shared by several users).
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

#: VERIFICATION.md #3b, n = 2 column, P_c/(E hbar^3)
REF_3B_N2 = {(0.01, "dead"): 0.5324, (0.01, "follower"): 0.5591, (0.05, "dead"): 0.4945,
             (0.05, "follower"): 0.5136, (0.1, "dead"): 0.4563, (0.1, "follower"): 0.4683}


def main(quick: bool = False) -> None:
    from shellgrip.analysis.buckle import buckle
    from shellgrip.design import Dome, GripperDesign

    print("== 1. first call (JIT compile or persistent-cache load) ==")
    t = time.perf_counter()
    buckle(Dome.from_normalized(0.02), harmonics=[2], modes=1)
    print(f"first buckle() call incl. compile: {time.perf_counter() - t:.2f} s")

    print("\n== 2. free dome, harmonics 0..12, after warm-up ==")
    print(f"{'hbar':>6} {'elements':>8} {'time (ms)':>10} {'n':>3} {'P_norm':>8}")
    for hb in (0.005, 0.02, 0.1):
        d = Dome.from_normalized(hb)
        buckle(d, modes=1)
        reps = 3
        t = time.perf_counter()
        for _ in range(reps):
            r = buckle(d, modes=1)
        ms = 1e3 * (time.perf_counter() - t) / reps
        print(f"{hb:6.3f} {r.mesh['elements']:8d} {ms:10.1f} {r.lowest['n']:3d} "
              f"{r.P_norm:8.4f}")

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
    t = time.perf_counter()
    rows = dome_study(hbars, np.radians(thetas))
    dt = time.perf_counter() - t
    print(f"{len(rows)} designs in {dt:.1f} s ({1e3 * dt / len(rows):.0f} ms per design)")

    print("\n== 4. gripper deflation to dVbar = -0.84 with bifurcation checks ==")
    from shellgrip.analysis.deflate import deflate

    t = time.perf_counter()
    res = deflate(GripperDesign(), to=0.84)
    dt = time.perf_counter() - t
    print(f"{len(res.dVbar)} points, {dt:.1f} s total "
          f"(setup {res.timings_s['setup']:.1f} s, checks {res.timings_s['bifurcation_checks']:.1f}"
          f" s); first bifurcation {res.first_bifurcation}")


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
    _ = math
