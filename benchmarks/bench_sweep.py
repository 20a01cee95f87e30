"""Full design-space map timings (issue 6): the 16 x 20 = 320-design sweep on local cores.

    python benchmarks/bench_sweep.py [--grid 16x20] [--workers 2] [--subset N] [--seed 0]
                                     [--store bench_sweep.sqlite] [--map docs/img/x.png]

Runs the axisymmetric screen on the whole grid (or on a seeded random subset of N designs,
then extrapolates the full map's wall time from it -- the output says which), prints the
per-case time distribution, the regime counts and the boundary positions, and draws the
map.  The screen's accuracy against 3D is measured only when a 3D deflation exists
(``shellgrip.sweep.cases.shell_available``); otherwise the script says it is not
measurable.  A store that already holds cases is resumed (only missing cases computed):
delete it for a fresh timing.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", default="16x20")
    ap.add_argument("--hbar", default="0.005:0.1")
    ap.add_argument("--tbar", default="0.005:0.1")
    ap.add_argument("--spacing", default="lin")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--subset", type=int, default=0, help="random subset size (0: all)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--mesh", type=int, default=None)
    ap.add_argument("--store", default="bench_sweep.sqlite")
    ap.add_argument("--map", default="bench_sweep_map.png")
    ap.add_argument("--json", default=None, help="also write the results to this JSON file")
    a = ap.parse_args()

    from shellgrip.sweep.cases import shell_available
    from shellgrip.sweep.definition import (
        SweepDefinition,
        SweepSettings,
        grid_sweep,
        parse_grid,
        parse_range,
    )
    from shellgrip.sweep.executors import run_sweep
    from shellgrip.sweep.regime_map import plot_regime_map
    from shellgrip.sweep.store import SweepStore

    shape = parse_grid(a.grid)
    settings = SweepSettings(solver="axisym", mesh=a.mesh)
    full = grid_sweep(parse_range(a.hbar), parse_range(a.tbar), shape, a.spacing, settings)
    defn = full
    if a.subset and a.subset < len(full.cases):
        rng = random.Random(a.seed)
        defn = SweepDefinition(tuple(rng.sample(full.cases, a.subset)), "list")
    t0 = time.perf_counter()
    rep = run_sweep(defn, a.store, workers=a.workers, progress=None, log=print)
    wall = time.perf_counter() - t0
    with SweepStore(a.store, readonly=True) as st:
        tm = st.timings().get("axisym", {})
        counts = st.counts()
        t_cases = sorted(r["elapsed_s"] for r in st.rows(status="done", solver="axisym")
                         if r["elapsed_s"] is not None)
        failures = [(r["hbar"], r["tbar"], r["error"]) for r in st.rows(status="failed")]
    m = plot_regime_map(a.store, a.map)
    n = len(defn.cases)
    print()
    print(f"machine: {os.cpu_count()} cores, workers {rep.workers}; solver axisym screen, "
          f"mesh {a.mesh or 'solver default'}")
    print(f"{'designs':>8} {'computed':>8} {'failed':>6} {'wall (s)':>9} {'per case mean':>14} "
          f"{'median':>7} {'p90':>7} {'max':>7}")
    print(f"{n:8d} {rep.computed:8d} {rep.failed:6d} {wall:9.1f} {tm.get('mean_s', 0):14.2f} "
          f"{tm.get('median_s', 0):7.2f} {tm.get('p90_s', 0):7.2f} {tm.get('max_s', 0):7.2f}")
    if n < len(full.cases) and rep.computed:
        est = wall / rep.computed * len(full.cases)
        print(f"ESTIMATE (from a measured random subset of {n}): full {len(full.cases)}-design "
              f"map about {est:.0f} s = {est / 60:.1f} min on {rep.workers} workers")
    if t_cases:
        edges = [0, 1, 2, 5, 10, 20, 60, 1e9]
        bins = list(zip(edges[:-1], edges[1:], strict=True))
        hist = [sum(lo <= t < hi for t in t_cases) for lo, hi in bins]
        print("per-case time distribution (s): " + ", ".join(
            f"[{lo:g},{hi:g}): {h}" for (lo, hi), h in zip(bins, hist, strict=True) if h))
    print(f"regime counts (screen): {m['regime_counts']}; uncertain: {m['uncertain']}")
    for row in m["boundaries"].get("by_tbar", []):
        ch = "; ".join(f"{c['from']}->{c['to']} at hbar~{c['hbar']:.4f}" for c in row["changes"])
        print(f"  tbar={row['tbar']:.4f}: {ch or 'no change'}")
    for f in failures[:10]:
        print(f"failed: hbar={f[0]}, tbar={f[1]}: {f[2]}")
    ok, reason = shell_available()
    accuracy = None
    if not ok:
        print(f"screen accuracy against 3D: NOT MEASURABLE -- {reason}")
    else:
        print("screen accuracy against 3D: run `shellgrip sweep run --screen` on this store "
              "and compare (3D runs are not started by this benchmark)")
    print(f"map: {a.map}")
    if a.json:
        Path(a.json).write_text(json.dumps({
            "designs": n, "full_grid": len(full.cases), "subset": n < len(full.cases),
            "computed": rep.computed, "failed": rep.failed, "wall_s": wall,
            "workers": rep.workers, "timings": tm, "counts": counts,
            "regime_counts": m["regime_counts"], "uncertain": m["uncertain"],
            "boundaries": m["boundaries"], "screen_accuracy": accuracy,
            "shell_available": ok}, indent=2))


if __name__ == "__main__":
    main()
