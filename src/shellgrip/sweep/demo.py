"""The sweep's ``shellgrip demo`` step: a small axisymmetric-screen sweep and its map."""

from __future__ import annotations

import time
from pathlib import Path

#: demo grid: a coarse 4 x 4 over the SPEC design square (log spacing); small enough for the
#: demo's time budget on a 2-core laptop
DEMO_SHAPE = (4, 4)


def demo_step(out: Path, shape=DEMO_SHAPE, workers: int = 2) -> dict:
    """Run a small axisymmetric-screen sweep into ``out`` and draw its regime map.

    Returns the regime counts, timings and the files written.  Raises RuntimeError when no
    case could be computed (e.g. the axisymmetric solver is missing), with the reason the
    store recorded.
    """
    from shellgrip.sweep.definition import SweepSettings, grid_sweep
    from shellgrip.sweep.executors import run_sweep
    from shellgrip.sweep.regime_map import plot_regime_map
    from shellgrip.sweep.store import SweepStore

    out = Path(out)
    store = out / "sweep_demo.sqlite"
    defn = grid_sweep((0.005, 0.1), (0.005, 0.1), shape, "log", SweepSettings(solver="axisym"))
    t0 = time.perf_counter()
    rep = run_sweep(defn, store, workers=workers, progress=False)
    wall = time.perf_counter() - t0
    with SweepStore(store, readonly=True) as st:
        done = st.counts()["status"]["done"]
        errors = [r["error"] for r in st.rows() if r["error"]]
    if done == 0:
        raise RuntimeError(f"no sweep case could be computed: {errors[0] if errors else '?'}")
    png = out / "sweep_regime_map.png"
    m = plot_regime_map(store, png, log_axes=True)
    return {"designs": len(defn.cases), "computed": rep.computed, "failed": rep.failed,
            "wall_s": round(wall, 2), "workers": rep.workers,
            "regime_counts": m["regime_counts"], "solver": "axisym (screen)",
            "uncertain": m["uncertain"], "files": [str(png), str(store)]}
