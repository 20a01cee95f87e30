"""The sweep's ``shellgrip demo`` step: a small axisymmetric-screen sweep and its map."""

from __future__ import annotations

import time
from pathlib import Path

#: demo grid: 2 x 2 designs spanning the design square (log spacing), on a coarse meridian
#: mesh (10 shell elements) checking harmonics n = 2..8: small enough for the demo's time
#: budget; `shellgrip sweep run` uses the solver's default mesh and n = 2 ..
#: max(12, ceil(4 / sqrt(hbar))) (``shellgrip.sweep.cases.screen_harmonics``).  At the
#: demo's thinnest shells (hbar 0.02) the first bifurcation can have n > 8 (n = 4..13 at
#: hbar 0.024 in the 16 x 20 sweep), so the demo's onset there can be late; its class is
#: the same while some n in 3..8 still goes unstable within the stroke
DEMO_SHAPE = (2, 2)
DEMO_HBAR = (0.02, 0.08)
DEMO_TBAR = (0.01, 0.08)
DEMO_SETTINGS = dict(solver="axisym", mesh=10, options={"harmonics": list(range(2, 9))})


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
    defn = grid_sweep(DEMO_HBAR, DEMO_TBAR, shape, "log", SweepSettings(**DEMO_SETTINGS))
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
            "regime_counts": m["regime_counts"], "solver": "axisym screen, coarse mesh 10",
            "uncertain": m["uncertain"], "files": [str(png), str(store)]}
