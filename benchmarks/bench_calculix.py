"""Free-hemisphere linear buckling: shellgrip's 3D shell against CalculiX (S8R), side by
side in one run (issue 4, Performance).

CalculiX (``ccx``, Debian package calculix-ccx) gets a structured mesh of 8-node
quadratic quadrilateral shells (S8R; ccx expands them to 20-node bricks) written by the
generator below, a *BUCKLE step about the linear state under a 1 Pa external pressure
(*DLOAD P: dead load, ccx's *BUCKLE has no follower load stiffness), clamped polar hole
edge, free base.  shellgrip runs ``buckle(dome, solver="shell", load=...)`` on two of its
own triangle mesh families: the default (``DomeMeshSpec(n)``, since session 25) and the
legacy one (``DomeMeshSpec.legacy(n)``, the default of sessions 6-24).  Error columns:
against each solver's finest mesh, against VERIFICATION.md #3b (Sanders-Koiter shell of
revolution, nu = 0.4998, 2 deg clamped hole) interpolated linearly in hbar between its 0.01
and 0.05 rows (only a guide at hbar = 0.02: the 3D and finite-strain differences are
O(hbar)), and "vs ref": shellgrip against its
axisymmetric solver on the same dome (the same shell theory, exact around the axis),
CalculiX against its own limit (Richardson, order 2, from its two finest square meshes).

The summary compares the cheapest CalculiX mesh within 1 % of its limit (any of its
meshes) with each shellgrip family's converged mesh: the first from which every finer
mesh of the family is within 1 % of the axisymmetric solver.  The process pins itself
(and ccx, its child) to one core unless ``--all-cores``, so both codes run on the same
single core.

Material for ccx: linear elastic with the dome's small-strain E and nu = 0.4998 (the
S8R expansion into C3D20R bricks takes it without locking: the n = 2 factor changes by
0.3 % from 64x16 to 128x32).

Run:  python benchmarks/bench_calculix.py [--quick] [--hbar 0.02] [--repeat 3] [--all-cores]
Skips the CalculiX part with a message when ``ccx`` is not on PATH.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import resource
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np


def s8r_hemisphere(R: float, valve: float, theta: float, n_circ: int, n_merid: int):
    """Structured 8-node quad mesh of a spherical cap between colatitudes ``valve`` and
    ``theta`` (rad), pole on +z: returns (points (n, 3), elements (m, 8) 1-based node
    numbers in S8R order, valve node numbers, base node numbers).

    Nodes sit on a (2 n_merid + 1) x (2 n_circ) grid of half-cells (periodic in the
    azimuth) minus the cell centres; corners run counter-clockwise about the outward
    normal (colatitude x azimuth), then the mid-side nodes 1-2, 2-3, 3-4, 4-1.
    """
    na, nb = 2 * n_merid + 1, 2 * n_circ
    alpha = np.linspace(valve, theta, na)
    phi = np.arange(nb) * (2 * math.pi / nb)
    number = -np.ones((na, nb), np.int64)
    pts = []
    for i in range(na):
        for j in range(nb):
            if i % 2 == 1 and j % 2 == 1:
                continue  # cell centre: not a node of the serendipity element
            number[i, j] = len(pts) + 1
            a, p = alpha[i], phi[j]
            pts.append((R * math.sin(a) * math.cos(p), R * math.sin(a) * math.sin(p),
                        R * math.cos(a)))
    els = []
    for a in range(n_merid):
        for b in range(n_circ):
            i0, i1, i2 = 2 * a, 2 * a + 1, 2 * a + 2
            j0, j1, j2 = 2 * b, 2 * b + 1, (2 * b + 2) % nb
            els.append([number[i0, j0], number[i2, j0], number[i2, j2], number[i0, j2],
                        number[i1, j0], number[i2, j1], number[i1, j2], number[i0, j1]])
    return (np.array(pts), np.array(els), number[0][number[0] > 0],
            number[-1][number[-1] > 0])


def write_ccx_deck(path: Path, R, h, E, nu, valve, theta, n_circ, n_merid, modes=6,
                   pressure=-1.0) -> int:
    """Write the *BUCKLE deck; returns the number of nodes.

    ``pressure`` is ccx's *DLOAD P value on the elements, whose normals point outwards
    (node order counter-clockwise about the outward normal).  Checked by running it:
    P = -1 gives the external-pressure spectrum (the n = 2, 3, 4 pairs of VERIFICATION.md
    #3b: 0.607, 1.69, 2.59 E hbar^3 at nu = 0.3, 32x8), P = +1 a different one without
    pairs (3.46, 7.11, 7.76, ...: internal pressure); so -1 Pa is the external 1 Pa.
    """
    pts, els, valve_nodes, _ = s8r_hemisphere(R, valve, theta, n_circ, n_merid)
    lines = ["*HEADING", f"free hemisphere S8R {n_circ}x{n_merid}", "*NODE, NSET=NALL"]
    lines += [f"{k + 1}, {x:.12e}, {y:.12e}, {z:.12e}" for k, (x, y, z) in enumerate(pts)]
    lines.append("*ELEMENT, TYPE=S8R, ELSET=EALL")
    lines += [f"{k + 1}, " + ", ".join(str(int(n)) for n in e) for k, e in enumerate(els)]
    lines.append("*NSET, NSET=VALVE")
    lines += [", ".join(str(int(n)) for n in valve_nodes[i:i + 8])
              for i in range(0, len(valve_nodes), 8)]
    lines += ["*MATERIAL, NAME=RUBBER", "*ELASTIC", f"{E:.10e}, {nu}",
              "*SHELL SECTION, ELSET=EALL, MATERIAL=RUBBER", f"{h:.10e}",
              "*BOUNDARY", "VALVE, 1, 6",
              "*STEP", "*BUCKLE", f"{modes}",
              "*DLOAD", f"EALL, P, {pressure}", "*END STEP"]
    path.write_text("\n".join(lines) + "\n")
    return len(pts)


def parse_buckling_factors(dat: Path) -> list[float]:
    """Buckling factors from a ccx .dat file (the table after 'B U C K L I N G')."""
    text = dat.read_text()
    i = text.find("B U C K L I N G")
    if i < 0:
        raise ValueError(f"{dat}: no buckling factor table (did ccx fail? see its .sta)")
    vals = []
    for line in text[i:].splitlines()[1:]:
        m = re.match(r"\s*(\d+)\s+([-+0-9.Ee]+)\s*$", line)
        if m:
            vals.append(float(m.group(2)))
        elif vals and line.strip():
            break
    return vals


def run_ccx(R, h, E, nu, valve, theta, n_circ, n_merid, modes=6):
    """Run ccx on one core; returns (factors (per Pa of external pressure), n_nodes,
    n_dofs, wall_s, cpu_s)."""
    with tempfile.TemporaryDirectory() as tmp:
        deck = Path(tmp) / "dome.inp"
        n_nodes = write_ccx_deck(deck, R, h, E, nu, valve, theta, n_circ, n_merid, modes)
        env = dict(os.environ, OMP_NUM_THREADS="1", CCX_NPROC_EQUATION_SOLVER="1")
        c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        proc = subprocess.run(["ccx", "-i", "dome"], cwd=tmp, env=env, capture_output=True,
                              text=True)
        wall = time.perf_counter() - t0
        c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        if proc.returncode != 0:
            raise RuntimeError(f"ccx failed ({proc.returncode}): {proc.stdout[-2000:]}")
        factors = parse_buckling_factors(Path(tmp) / "dome.dat")
    cpu = (c1.ru_utime - c0.ru_utime) + (c1.ru_stime - c0.ru_stime)
    # S8R expanded to C3D20R: 3 nodes through the thickness x 3 translations per shell node
    return factors, n_nodes, 9 * n_nodes, wall, cpu


def run_shellgrip(dome, mesh, load):
    from shellgrip.analysis.buckle import buckle

    c0, t0 = time.process_time(), time.perf_counter()
    r = buckle(dome, solver="shell", load=load, modes=4, mesh=mesh)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    p2 = r.extra["lowest_P_norm_by_n"].get("2", math.nan)
    return p2, r.mesh["nodes"], r.mesh["dofs"], wall, cpu


def settled(rows, ref, tol=0.01):
    """The first row of a family (ascending mesh) from which every row is within ``tol``
    of ``ref``: its converged mesh, not a lucky one; None if none."""
    for i, row in enumerate(rows):
        if all(abs(r["p"] / ref - 1) < tol for r in rows[i:]):
            return row
    return None


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--hbar", type=float, default=0.02)
    ap.add_argument("--nu-ccx", type=float, default=None,
                    help="Poisson ratio for ccx (default: the dome's, 0.4998)")
    ap.add_argument("--repeat", type=int, default=1,
                    help="runs per row; the row keeps the fastest (wall) run")
    ap.add_argument("--all-cores", action="store_true",
                    help="do not pin the benchmark (and ccx, its child) to one core")
    args = ap.parse_args()
    if args.repeat < 1:
        ap.error("--repeat must be >= 1")
    if not args.all_cores and hasattr(os, "sched_setaffinity"):
        # one core for both codes (ccx inherits the affinity): wall times per core,
        # whatever threads JAX, OpenBLAS or ccx start
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})

    def best(run, *a):
        runs = [run(*a) for _ in range(args.repeat)]
        return min(runs, key=lambda r: r[3])

    from shellgrip.analysis.buckle import buckle
    from shellgrip.design import Dome
    from shellgrip.jaxconfig import ensure_x64
    from shellgrip.shell.buckling import DomeMeshSpec

    ensure_x64()
    dome = Dome.from_normalized(args.hbar, math.pi / 2)
    eh3 = dome.E * dome.hbar**3
    nu = dome.material.nu if args.nu_ccx is None else args.nu_ccx
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    families = {
        "default": (DomeMeshSpec, [24, 32, 48, 64] if args.quick else [24, 32, 48, 64, 96, 128]),
        "legacy": (DomeMeshSpec.legacy, [32, 48, 64] if args.quick else [32, 48, 64, 96, 128]),
    }
    rows = []
    # warm the compiled kernels (persistent cache) so that no row pays the compile
    for make, _ in families.values():
        for load in ("dead", "follower"):
            run_shellgrip(dome, make(32), load)
    for fam, (make, sizes) in families.items():
        for load in ("dead", "follower"):
            for n in sizes:
                spec = make(n)
                p2, nn, nd, wall, cpu = best(run_shellgrip, dome, spec, load)
                rows.append(dict(solver=f"shellgrip {fam} ({load})", load=load,
                                 mesh=f"{n}x{spec.rings(dome.theta)}", dofs=nd, p=p2,
                                 wall=wall, cpu=cpu))
                print(rows[-1], flush=True)
    ccx_rows = []
    if shutil.which("ccx") is None:
        print("\nCalculiX comparison skipped: `ccx` is not installed "
              "(apt-get install calculix-ccx)")
    else:
        square = [(32, 8), (48, 12), (64, 16)] if args.quick else \
            [(32, 8), (40, 10), (48, 12), (64, 16), (96, 24), (128, 32)]
        # meridionally refined variants, so that ccx's cheapest < 1 % mesh is its own best
        variants = [] if args.quick else [(32, 12), (32, 16), (40, 14)]
        for nc, nm in square + variants:
            f, nn, nd, wall, cpu = best(run_ccx, dome.R, dome.h, dome.E, nu,
                                        dome.valve_angle, dome.theta, nc, nm)
            pos = sorted(v for v in f if v > 0)
            ccx_rows.append(dict(solver="CalculiX S8R (dead)", load="dead", mesh=f"{nc}x{nm}",
                                 dofs=nd, p=pos[0] / eh3 if pos else math.nan, wall=wall,
                                 cpu=cpu, square=(nc, nm) in square))
            print(ccx_rows[-1], "factors/(E hbar^3):", [round(v / eh3, 5) for v in f],
                  flush=True)
    print(f"\nfree hemisphere hbar = {args.hbar}, nu = {dome.material.nu} (ccx nu = {nu}), "
          f"R = {dome.R * 1e3:g} mm, 2 deg clamped hole; lowest n = 2 P_c/(E hbar^3); "
          f"{cores} core(s), fastest of {args.repeat}")
    ref3b = {ld: _interp_3b(args.hbar, ld) for ld in ("dead", "follower")}
    print(f"#3b interpolated to hbar = {args.hbar}: dead {ref3b['dead']:.4f}, follower "
          f"{ref3b['follower']:.4f}")
    # the second method: shellgrip's axisymmetric solver on the same dome (n = 2 exact
    # around the axis; 160 meridian elements, converged to 1e-6)
    ax = {ld: buckle(dome, solver="axisym", load=ld, harmonics=[2], modes=1,
                     mesh=160).lowest["P_norm"] for ld in ("dead", "follower")}
    print(f"axisymmetric solver, same dome: dead {ax['dead']:.6f}, follower "
          f"{ax['follower']:.6f}")
    # ccx's converged value: Richardson (order 2) from its two finest square meshes
    sq = [r for r in ccx_rows if r["square"]]
    ccx_limit = math.nan
    if len(sq) >= 2:
        a, b = sq[-2:]
        ratio = int(b["mesh"].split("x")[0]) / int(a["mesh"].split("x")[0])
        ccx_limit = b["p"] + (b["p"] - a["p"]) / (ratio**2 - 1)
        print(f"CalculiX limit (Richardson, order 2, {a['mesh']} and {b['mesh']}): "
              f"{ccx_limit:.5f}")
    finest = {}
    for r in rows + ccx_rows:
        finest[r["solver"]] = r["p"]  # ascending meshes: the last one is the finest
    print(f"{'solver':28s} {'mesh':>8s} {'DOFs':>7s} {'P_c/(E hbar^3)':>15s} "
          f"{'vs finest':>9s} {'vs #3b':>8s} {'vs ref':>8s} {'wall_s':>7s} {'cpu_s':>7s}")
    for r in rows + ccx_rows:
        ref = ccx_limit if r["solver"].startswith("CalculiX") else ax[r["load"]]
        r["err"] = r["p"] / ref - 1
        print(f"{r['solver']:28s} {r['mesh']:>8s} {r['dofs']:7d} {r['p']:15.5f} "
              f"{100 * (r['p'] / finest[r['solver']] - 1):+8.2f}% "
              f"{100 * (r['p'] / ref3b[r['load']] - 1):+7.2f}% {100 * r['err']:+7.2f}% "
              f"{r['wall']:7.2f} {r['cpu']:7.2f}")
    print("(vs ref: shellgrip against the axisymmetric solver, CalculiX against its own "
          "limit)")
    if not ccx_rows:
        return
    ok = [r for r in ccx_rows if abs(r["err"]) < 0.01]
    if not ok:
        print("no CalculiX mesh within 1 % of its limit")
        return
    cx = min(ok, key=lambda r: r["wall"])
    print(f"\nCalculiX, cheapest mesh within 1 % of its limit: {cx['mesh']} "
          f"({100 * cx['err']:+.2f} %), {cx['wall']:.2f} s wall, {cx['cpu']:.2f} s CPU")
    for fam in families:
        for load in ("follower", "dead"):
            name = f"shellgrip {fam} ({load})"
            row = settled([r for r in rows if r["solver"] == name], ax[load])
            if row is None:
                print(f"{name}: no mesh from which every finer one is within 1 %")
                continue
            print(f"{name}: converged (every mesh from {row['mesh']} on within 1 % of the "
                  f"axisymmetric solver; {100 * row['err']:+.2f} %) in {row['wall']:.3f} s "
                  f"wall, {row['cpu']:.3f} s CPU: {cx['wall'] / row['wall']:.1f}x faster "
                  f"than CalculiX in wall time, {cx['cpu'] / row['cpu']:.1f}x in CPU time")


def _interp_3b(hbar: float, load: str) -> float:
    """VERIFICATION.md #3b n = 2 value, linear in hbar between 0.01 and 0.05."""
    from shellgrip.shell.benchmarks import FREE_DOME_N2_REF

    a, b = FREE_DOME_N2_REF[(0.01, load)], FREE_DOME_N2_REF[(0.05, load)]
    return a + (b - a) * (hbar - 0.01) / 0.04


if __name__ == "__main__":
    main()
