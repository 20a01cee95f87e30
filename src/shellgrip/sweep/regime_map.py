"""The regime map of a sweep store (SPEC section 5's deliverable).

For each design the map uses its best available result: a 3D (``shell``) result if the
store has one, else the axisymmetric screen, else a custom solver's; among results of
the same kind, the latest finished (a case rerun under newer case rules supersedes).  It draws

* the regime of each design in colour (1 destructive red, 2 constructive green, 3 film
  deformation blue; failed or missing designs as grey crosses),
* the boundaries between regimes: on a grid, the contour of the nearest-design class
  field -- cell edges half-way between neighbouring designs of different regimes
  (:func:`cell_boundaries`); for scattered designs, the 0.5 contour of each regime's
  indicator field on their triangulation,
* the constructive region outlined in a thick line,
* designs shown from a 3D result (open squares), designs whose 3D run stopped before it
  could classify them (open triangles; the screen's class is shown there), designs whose
  3D mesh is too coarse for the screen's bifurcation mode (open diamonds; the screen is
  shown: :func:`shellgrip.sweep.screen.resolves_screen_mode`),
* designs the screen marked uncertain (open circles) and chosen designs (stars; the
  default design hbar = 0.052, tbar = 0.048 unless told otherwise),
* beside the map, three example P-V curves from the stored curve files, one per regime
  (the design with the largest certainty in each regime).

Axes: hbar horizontal, tbar vertical, linear or logarithmic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shellgrip.analysis.regimes import REGIME_NAMES
from shellgrip.sweep.screen import resolves_screen_mode
from shellgrip.sweep.store import SweepStore, latest_per_design

REGIME_COLOURS = {1: "#d62728", 2: "#2ca02c", 3: "#1f77b4"}

#: solver preference when a design has several results
SOLVER_RANK = {"shell": 0, "axisym": 1}


@dataclass(frozen=True)
class MapPoint:
    """One design on the map: its coordinates, regime (None if it has no result) and row."""

    hbar: float
    tbar: float
    regime: int | None
    solver: str | None
    certainty: float | None
    uncertain: bool
    row: object


def under_resolved_3d(latest: dict) -> set:
    """{(hbar, tbar)} of the designs whose finished 3D result comes from a mesh that cannot
    represent the finished screen's first bifurcation mode
    (:func:`shellgrip.sweep.screen.resolves_screen_mode`); ``latest``: the
    :func:`shellgrip.sweep.store.latest_per_design` rows of a store."""
    out = set()
    for (h, t, solver), r in latest.items():
        scr = latest.get((h, t, "axisym"))
        if (solver == "shell" and r["status"] == "done" and scr is not None
                and scr["status"] == "done" and resolves_screen_mode(scr, r) is False):
            out.add((h, t))
    return out


def map_points(store: SweepStore) -> list[MapPoint]:
    """The best available result per design (see the module docstring): per design and
    solver the row that finished last (a rerun under newer case rules supersedes, also
    when it stopped where the older one classified), then a finished result before none,
    3D before the screen -- unless the 3D mesh cannot represent the screen's bifurcation
    mode (:func:`shellgrip.sweep.screen.resolves_screen_mode`), where the screen is shown."""
    latest = latest_per_design(store.rows())
    coarse = under_resolved_3d(latest)
    best: dict = {}
    for (h, t, solver), r in latest.items():
        rank = (0 if r["status"] == "done" else 1, SOLVER_RANK.get(solver, 2))
        if solver == "shell" and (h, t) in coarse:
            rank = (1, rank[1])  # behind the finished screen
        if (h, t) not in best or rank < best[(h, t)][0]:
            best[(h, t)] = (rank, r)
    pts = []
    for (h, t), (_, r) in sorted(best.items()):
        done = r["status"] == "done" and r["regime"] is not None
        pts.append(MapPoint(h, t, int(r["regime"]) if done else None, r["solver"],
                            r["certainty"], bool(r["uncertain"]) if done else False, r))
    return pts


def _edges(v: np.ndarray, log: bool) -> np.ndarray:
    if v.size == 1:
        return np.array([v[0] * 0.9, v[0] * 1.1]) if log else np.array([v[0] - 0.5, v[0] + 0.5])
    x = np.log(v) if log else v
    mid = 0.5 * (x[1:] + x[:-1])
    e = np.concatenate([[x[0] - (mid[0] - x[0])], mid, [x[-1] + (x[-1] - mid[-1])]])
    return np.exp(e) if log else e


def cell_boundaries(field: np.ndarray, xe: np.ndarray, ye: np.ndarray):
    """Boundary segments of a categorical grid field (nearest-design regions).

    Args:
        field: (ny, nx) regimes (NaN: no result); xe (nx+1,), ye (ny+1,) cell edges.

    Returns:
        (between, constructive): lists of ((x0, y0), (x1, y1)) segments -- every edge
        between two cells of different regimes, and the outline of the constructive cells
        (the edges between a constructive cell and any other cell or the map border).
    """
    ny, nx = field.shape
    pad = np.full((ny + 2, nx + 2), np.nan)
    pad[1:-1, 1:-1] = field
    between, cons = [], []
    for j in range(ny + 1):  # horizontal edges y = ye[j], between rows j-1 and j
        for i in range(nx):
            a, b = pad[j, i + 1], pad[j + 1, i + 1]
            seg = ((xe[i], ye[j]), (xe[i + 1], ye[j]))
            if np.isfinite(a) and np.isfinite(b) and a != b:
                between.append(seg)
            if (a == 2) != (b == 2):
                cons.append(seg)
    for i in range(nx + 1):  # vertical edges x = xe[i]
        for j in range(ny):
            a, b = pad[j + 1, i], pad[j + 1, i + 1]
            seg = ((xe[i], ye[j]), (xe[i], ye[j + 1]))
            if np.isfinite(a) and np.isfinite(b) and a != b:
                between.append(seg)
            if (a == 2) != (b == 2):
                cons.append(seg)
    return between, cons


def boundary_summary(points: list[MapPoint]) -> dict:
    """Where the regime boundaries lie on a grid: for each tbar, the hbar values at which
    the regime changes (midpoints between neighbouring designs), and the hbar extent of the
    constructive region.  Returns {} when the designs are not on a grid."""
    hb = sorted({p.hbar for p in points})
    tb = sorted({p.tbar for p in points})
    reg = {(p.hbar, p.tbar): p.regime for p in points}
    out = []
    for t in tb:
        seq = [(h, reg.get((h, t))) for h in hb]
        changes = []
        for (h0, r0), (h1, r1) in zip(seq[:-1], seq[1:], strict=True):
            if r0 is not None and r1 is not None and r0 != r1:
                changes.append({"hbar": 0.5 * (h0 + h1), "from": REGIME_NAMES[r0],
                                "to": REGIME_NAMES[r1]})
        cons = [h for h, r in seq if r == 2]
        out.append({"tbar": t, "changes": changes,
                    "constructive_hbar": [min(cons), max(cons)] if cons else None})
    return {"by_tbar": out}


def plot_regime_map(store_path, out, *, log_axes: bool = False, stars=None,
                    title: str | None = None) -> dict:
    """Draw the map and the three example curves of the store at ``store_path`` into ``out``.

    Args:
        store_path: sweep store (.sqlite).
        out: PNG path.
        log_axes: logarithmic hbar and tbar axes.
        stars: (hbar, tbar) pairs to star; None stars the default design (0.052, 0.048).
        title: figure title (default says which solvers the map shows).

    Returns:
        {"map": out, "designs": n, "regime_counts": {...}, "examples": {...},
         "solvers": [...], "uncertain": n, "shell_results": designs shown from 3D,
         "shell_stopped": designs whose 3D run stopped unclassified (the screen shown),
         "missing_curves": curve files of example candidates that could not be read,
         "screen_agreement": screen_agreement(...) or None, "boundaries": ...}
    """
    from matplotlib.colors import BoundaryNorm, ListedColormap

    from shellgrip.plots import new_figure, save
    from shellgrip.sweep.screen import screen_agreement

    with SweepStore(store_path, readonly=True) as store:
        pts = map_points(store)
        if not pts:
            raise ValueError(f"sweep store {store_path} has no cases to map")
        # 3D runs that stopped unclassified: the map shows the screen's class there
        last3d = latest_per_design(store.rows(solver="shell"), ("done", "failed"))
        stopped3d = sorted((h, t) for (h, t, _), r in last3d.items()
                           if r["status"] == "failed")
        unresolved3d = sorted(under_resolved_3d(latest_per_design(store.rows())))
        agreement = screen_agreement(store)
        examples, missing_curves = {}, []
        for reg in (1, 2, 3):
            cand = [p for p in pts if p.regime == reg and p.row["curve_path"]]
            # the most certain design whose curve file can be read (a store copied without
            # its sweep_curves folder still maps; the missing files are reported)
            cand.sort(key=lambda q: q.certainty if q.certainty is not None else -1,
                      reverse=True)
            for p in cand:
                try:
                    examples[reg] = (p, store.read_curve(p.row))
                    break
                except (OSError, ValueError, StopIteration):
                    missing_curves.append(p.row["curve_path"])

    stars = [(0.052, 0.048)] if stars is None else list(stars)
    fig, (ax, axc) = new_figure(1, 2, figsize=(13, 5.4))
    hb = np.array(sorted({p.hbar for p in pts}))
    tb = np.array(sorted({p.tbar for p in pts}))
    on_grid = hb.size * tb.size <= 2 * len(pts)
    cmap = ListedColormap([REGIME_COLOURS[1], REGIME_COLOURS[2], REGIME_COLOURS[3]])
    norm = BoundaryNorm([0.5, 1.5, 2.5, 3.5], 3)
    if on_grid:
        field = np.full((tb.size, hb.size), np.nan)
        ih = {v: i for i, v in enumerate(hb)}
        it = {v: i for i, v in enumerate(tb)}
        for p in pts:
            if p.regime is not None:
                field[it[p.tbar], ih[p.hbar]] = p.regime
        ax.pcolormesh(_edges(hb, log_axes), _edges(tb, log_axes), np.ma.masked_invalid(field),
                      cmap=cmap, norm=norm, alpha=0.75, shading="flat")
        from matplotlib.collections import LineCollection

        thin, thick = cell_boundaries(field, _edges(hb, log_axes), _edges(tb, log_axes))
        ax.add_collection(LineCollection(thin, colors="k", linewidths=1.0))
        ax.add_collection(LineCollection(thick, colors="k", linewidths=3.0))
    else:
        done = [p for p in pts if p.regime is not None]
        ax.scatter([p.hbar for p in done], [p.tbar for p in done],
                   c=[REGIME_COLOURS[p.regime] for p in done], s=80, edgecolors="k")
        if len(done) >= 3:
            try:
                for reg in (1, 2, 3):
                    ind = np.array([float(p.regime == reg) for p in done])
                    if 0 < ind.sum() < ind.size:
                        ax.tricontour([p.hbar for p in done], [p.tbar for p in done], ind,
                                      levels=[0.5], colors="k",
                                      linewidths=3.0 if reg == 2 else 1.0)
            except (ValueError, RuntimeError):  # collinear designs: no triangulation
                pass
    missing = [p for p in pts if p.regime is None]
    if missing:
        ax.plot([p.hbar for p in missing], [p.tbar for p in missing], "x", color="0.4", ms=7,
                label="no result (failed / unavailable / pending)")
    by3d = [p for p in pts if p.regime is not None and p.solver == "shell"]
    if by3d:
        ax.plot([p.hbar for p in by3d], [p.tbar for p in by3d], "s", mfc="none", mec="k",
                ms=9, mew=1.4, label="3D result")
    shown = {(p.hbar, p.tbar): p for p in pts}
    st3 = [k for k in stopped3d if k in shown and shown[k].solver != "shell"]
    if st3:
        ax.plot([k[0] for k in st3], [k[1] for k in st3], "^", mfc="none", mec="k", ms=7,
                label="3D stopped early (screen shown)")
    ur3 = [k for k in unresolved3d if k in shown and shown[k].solver != "shell"]
    if ur3:
        ax.plot([k[0] for k in ur3], [k[1] for k in ur3], "D", mfc="none", mec="k", ms=6,
                label="3D mesh too coarse for the mode (screen shown)")
    unc = [p for p in pts if p.uncertain]
    if unc:
        ax.plot([p.hbar for p in unc], [p.tbar for p in unc], "o", mfc="none", mec="k", ms=6,
                label="screen uncertain")
    if stars:
        ax.plot([s[0] for s in stars], [s[1] for s in stars], "*", color="gold", mec="k",
                ms=16, label="chosen design", zorder=5)
    for reg in (1, 2, 3):
        ax.plot([], [], "s", color=REGIME_COLOURS[reg], ms=10, label=f"{reg} {REGIME_NAMES[reg]}")
    if log_axes:
        from matplotlib.ticker import NullFormatter

        ax.set_xscale("log")
        ax.set_yscale("log")
        for axis in (ax.xaxis, ax.yaxis):  # minor labels collide on a decade-wide axis
            axis.set_minor_formatter(NullFormatter())
    ax.set_xlabel(r"$\bar h = h/R$ (shell)")
    ax.set_ylabel(r"$\bar t = t/R$ (film)")
    solvers = sorted({p.solver for p in pts if p.regime is not None and p.solver})
    kind = ("axisymmetric screen (not the 3D classification)" if solvers == ["axisym"]
            else " + ".join(solvers))
    ax.set_title(title or f"Regime map: {kind}", fontsize=10)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3,
              framealpha=0.9)

    for reg, (p, curve) in sorted(examples.items()):
        x = -np.asarray(curve["dVbar"])
        y = np.asarray(curve["P_norm"]) if "P_norm" in curve else np.asarray(curve["P_Pa"])
        axc.plot(x, y, color=REGIME_COLOURS[reg],
                 label=f"{REGIME_NAMES[reg]}: hbar={p.hbar:.3g}, tbar={p.tbar:.3g}")
        od = p.row["onset_dVbar"]
        if od is not None and math.isfinite(od):
            axc.plot(-od, np.interp(-od, x, y), "o", color=REGIME_COLOURS[reg], mec="k")
    peaks = [float(np.nanmax(c["P_norm"] if "P_norm" in c else c["P_Pa"]))
             for _, c in examples.values()]
    if peaks and min(peaks) > 0 and max(peaks) / min(peaks) > 30:
        axc.set_yscale("log")  # thin shells' P / (E hbar^3) dwarfs the others
    axc.set_xlabel(r"$-\Delta V / V_0$")
    axc.set_ylabel(r"$P / (E \bar h^3)$")
    axc.set_title("example P-V curves (dots: onset)", fontsize=10)
    if examples:
        axc.legend(fontsize=8)
    save(fig, out)
    counts = {REGIME_NAMES[r]: sum(p.regime == r for p in pts) for r in (1, 2, 3)}
    counts["no result"] = len(missing)
    return {"map": str(out), "designs": len(pts), "regime_counts": counts,
            "examples": {REGIME_NAMES[r]: {"hbar": p.hbar, "tbar": p.tbar}
                         for r, (p, _) in examples.items()},
            "solvers": solvers, "uncertain": len(unc), "shell_results": len(by3d),
            "shell_stopped": len(st3), "shell_under_resolved": len(ur3),
            "missing_curves": missing_curves,
            "screen_agreement": agreement if agreement["compared"] or agreement["undetermined"]
            else None,
            "boundaries": boundary_summary(pts) if on_grid else {}}
