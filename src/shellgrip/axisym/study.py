"""The free-dome study of SPEC section 2: P_c/(E hbar^3) over a grid of hbar and theta.

:func:`dome_study` maps :func:`shellgrip.analysis.buckle.buckle` (axisymmetric solver) over
the grid; rows are written to a CSV as they come, and an existing CSV is resumed (designs
already in it are skipped).  :func:`plot_dome_study` draws the two normalised plots --
against hbar and against theta/sqrt(hbar) -- with the ring analogy (an approximation,
VERIFICATION.md #3) beside the numerical curves and Zoelly's value at theta = 180 deg.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from shellgrip import theory

FIELDS = ("hbar", "theta_deg", "load", "n", "P_c_Pa", "P_norm", "ring_analogy_P_norm",
          "zoelly_P_norm", "theta_over_sqrt_hbar", "elements", "elapsed_s")


def dome_study(hbars, thetas, *, load: str = "follower", harmonics=range(0, 13), csv_path=None,
               R: float = 0.025, log=None) -> list[dict]:
    """Lowest critical pressure of every (hbar, theta) dome.

    Args:
        hbars: (a,) h/R values.  thetas: (b,) cap angles (rad).
        load: ``"follower"`` or ``"dead"``.
        csv_path: optional CSV written row by row (:data:`FIELDS`); resumed if it exists.
        log: callable(str) for one progress line per design.

    Returns:
        one dict per design (:data:`FIELDS`), hbar-major order.
    """
    from shellgrip.analysis.buckle import buckle
    from shellgrip.design import Dome

    done: dict[tuple, dict] = {}
    fh = writer = None
    if csv_path is not None:
        p = Path(csv_path)
        p.parent.mkdir(parents=True, exist_ok=True)
        if p.exists() and p.stat().st_size > 0:
            with open(p, newline="") as f:
                for r in csv.DictReader(f):
                    if r.get("load") == load:
                        done[(round(float(r["hbar"]), 10), round(float(r["theta_deg"]), 8))] = r
        new = not p.exists() or p.stat().st_size == 0
        fh = open(p, "a", newline="")
        writer = csv.DictWriter(fh, fieldnames=FIELDS)
        if new:
            writer.writeheader()
    rows = []
    try:
        for hb in np.asarray(hbars, dtype=float):
            for th in np.asarray(thetas, dtype=float):
                key = (round(float(hb), 10), round(math.degrees(th), 8))
                if key in done:
                    r = done[key]
                    rows.append({k: (r[k] if k == "load" else float(r[k])) for k in FIELDS})
                    continue
                d = Dome.from_normalized(float(hb), float(th), R=R)
                res = buckle(d, load=load, harmonics=harmonics, modes=1)
                E, nu = d.E, d.material.nu
                row = {"hbar": float(hb), "theta_deg": math.degrees(th), "load": load,
                       "n": res.lowest["n"], "P_c_Pa": res.P_c_Pa, "P_norm": res.P_norm,
                       "ring_analogy_P_norm": (res.ring_analogy_P_c_Pa / (E * hb**3)),
                       "zoelly_P_norm": float(theory.zoelly_pressure(E, nu, hb)) / (E * hb**3),
                       "theta_over_sqrt_hbar": th / math.sqrt(hb),
                       "elements": res.mesh["elements"], "elapsed_s": res.elapsed_s}
                rows.append(row)
                if writer is not None:
                    writer.writerow(row)
                    fh.flush()
                if log is not None:
                    log(f"hbar = {hb:.4f}  theta = {math.degrees(th):6.1f} deg  n = {row['n']:2d}"
                        f"  P_c/(E hbar^3) = {row['P_norm']:.4f}")
    finally:
        if fh is not None:
            fh.close()
    return rows


def plot_dome_study(rows: list[dict], path) -> None:
    """Two panels: P_norm vs hbar (log-log) per theta, and vs theta/sqrt(hbar) per hbar."""
    from shellgrip.plots import new_figure, save

    fig, (a1, a2) = new_figure(1, 2, figsize=(12, 4.6))
    hb = np.array([r["hbar"] for r in rows])
    th = np.array([r["theta_deg"] for r in rows])
    pn = np.array([r["P_norm"] for r in rows])
    ring = np.array([r["ring_analogy_P_norm"] for r in rows])
    thetas = np.unique(th)
    pick = thetas[np.linspace(0, len(thetas) - 1, min(6, len(thetas))).astype(int)]
    for i, t in enumerate(pick):
        s = th == t
        c = f"C{i}"
        a1.plot(hb[s], pn[s], "o-", color=c, ms=3, label=f"theta = {t:.0f} deg")
        if t < 179.999:
            a1.plot(hb[s], ring[s], "--", color=c, lw=1)
        else:
            a1.plot(hb[s], [r["zoelly_P_norm"] for r, k in zip(rows, s, strict=True) if k],
                    ":", color=c, lw=1.5, label="Zoelly")
    a1.set_xscale("log")
    a1.set_yscale("log")
    a1.set_xlabel(r"$\bar h = h/R$")
    a1.set_ylabel(r"$P_c / (E \bar h^3)$")
    a1.set_title("axisymmetric solver (solid) vs ring analogy (dashed)")
    a1.legend(fontsize=7)
    hbs = np.unique(hb)
    pickh = hbs[np.linspace(0, len(hbs) - 1, min(5, len(hbs))).astype(int)]
    for i, h in enumerate(pickh):
        s = hb == h
        c = f"C{i}"
        order = np.argsort(th[s])
        x = np.radians(th[s][order]) / math.sqrt(h)
        a2.plot(x, pn[s][order], "o-", color=c, ms=3, label=f"hbar = {h:.3g}")
        ok = th[s][order] < 179.999
        a2.plot(x[ok], ring[s][order][ok], "--", color=c, lw=1)
        zo = [r["zoelly_P_norm"] for r in rows if r["hbar"] == h][0]
        a2.plot(math.pi / math.sqrt(h), zo, "k*", ms=9)
    a2.set_yscale("log")
    a2.set_xlabel(r"$\theta / \sqrt{\bar h}$")
    a2.set_ylabel(r"$P_c / (E \bar h^3)$")
    a2.set_title("stars: Zoelly (complete sphere)")
    a2.legend(fontsize=7)
    save(fig, path)
