"""Tables of a finished (or interrupted) sweep store, in Markdown (issue 6's report).

    python benchmarks/sweep_report.py STORE.sqlite

Prints, per solver, the case count, the compute-time distribution (sum, mean, median,
p90, max, histogram) and the wall span (first submission to last finish, which includes
any pauses and restarts of the sweep); the regime counts of the map (the best result per
design: 3D where it exists); the boundaries along each tbar row; and the screen's
agreement with 3D (``shellgrip.sweep.screen.screen_agreement``), with the designs where
they differ and the 3D runs that stopped early (their provisional class).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import warnings

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("store")
    a = ap.parse_args()
    warnings.filterwarnings("ignore", category=DeprecationWarning)  # utcfromtimestamp

    from shellgrip.sweep.regime_map import boundary_summary, map_points
    from shellgrip.sweep.screen import screen_agreement
    from shellgrip.sweep.store import SweepStore

    with SweepStore(a.store, readonly=True) as st:
        rows = st.rows()
        pts = map_points(st)
        agr = screen_agreement(st)
        counts = st.counts()

    print("| solver | cases done | failed / stopped | compute sum (s) | mean | median | p90 | "
          "max | wall span |")
    print("|---|---|---|---|---|---|---|---|---|")
    hists = []
    for solver in sorted({r["solver"] for r in rows}):
        rs = [r for r in rows if r["solver"] == solver]
        fin = [r for r in rs if r["status"] in ("done", "failed") and r["elapsed_s"]]
        if not fin:
            continue
        t = np.array([r["elapsed_s"] for r in fin])
        t0 = min(r["submitted_at"] for r in fin if r["submitted_at"])
        t1 = max(r["finished_at"] for r in fin if r["finished_at"])
        span = (f"{dt.datetime.utcfromtimestamp(t0):%H:%M}-"
                f"{dt.datetime.utcfromtimestamp(t1):%H:%M} UTC ({(t1 - t0) / 60:.0f} min)")
        n_done = sum(r["status"] == "done" for r in rs)
        n_fail = sum(r["status"] == "failed" for r in rs)
        print(f"| {solver} | {n_done} | {n_fail} | {t.sum():.0f} | {t.mean():.1f} | "
              f"{np.median(t):.1f} | {np.percentile(t, 90):.1f} | {t.max():.1f} | {span} |")
        edges = [0, 2, 5, 10, 20, 60, 120, 300, 600, 1200, 1e9]
        h = np.histogram(t, edges)[0]
        hists.append(f"{solver} per-case time histogram (s): " + ", ".join(
            f"[{lo:g}, {hi:g}): {k}" if hi < 1e9 else f">= {lo:g}: {k}"
            for lo, hi, k in zip(edges[:-1], edges[1:], h, strict=True) if k))
    print("\n" + "\n".join(hists) + "\n")

    reg = {1: "destructive", 2: "constructive", 3: "film deformation"}
    by = {name: sum(p.regime == k for p in pts) for k, name in reg.items()}
    from3d = sum(p.regime is not None and p.solver == "shell" for p in pts)
    print(f"map: {len(pts)} designs; " + ", ".join(f"{k} {v}" for k, v in by.items())
          + f"; no result {sum(p.regime is None for p in pts)}; shown from 3D: {from3d}")
    print(f"store counts: {json.dumps(counts)}\n")

    print("| tbar | regime changes along hbar (midpoints) | constructive hbar range |")
    print("|---|---|---|")
    for row in boundary_summary(pts).get("by_tbar", []):
        ch = "; ".join(f"{c['from']} -> {c['to']} at {c['hbar']:.4f}" for c in row["changes"])
        cr = row["constructive_hbar"]
        print(f"| {row['tbar']:.4f} | {ch or 'none'} | "
              f"{f'{cr[0]:.4f}-{cr[1]:.4f}' if cr else '-'} |")

    print(f"\nscreen vs 3D: compared {agr['compared']}, agree {agr['agree']}, undetermined "
          f"in 3D {agr['undetermined']}; confusion (screen -> 3D): "
          f"{json.dumps(agr['confusion'])}")
    for g, v in agr["groups"].items():
        print(f"  {g}: compared {v['compared']}, agree {v['agree']}, undetermined "
              f"{v['undetermined']}" + (f", drawn {v['drawn']}" if "drawn" in v else ""))
    pv = agr["provisional"]
    print(f"  stopped 3D runs, provisional class: {pv['n']}, agreeing with the screen "
          f"{pv['agree']}, final (drop above threshold) {pv['final']}")
    print("\n| hbar | tbar | screen | 3D | 3D status | 3D mesh resolves the screen's mode |")
    print("|---|---|---|---|---|---|")
    for d in agr["disagreements"]:
        res = {True: "yes", False: "no", None: "-"}[d.get("mode_resolved")]
        print(f"| {d['hbar']:.4f} | {d['tbar']:.4f} | {d['screen']} | {d['shell']} | done "
              f"| {res} |")
    for d in pv["by_design"]:
        print(f"| {d['hbar']:.4f} | {d['tbar']:.4f} | {d['screen']} | {d['shell']} "
              f"(provisional) | stopped at {d['dVbar_end']:.3f} | |")


if __name__ == "__main__":
    main()
