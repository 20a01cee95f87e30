"""The screen's rules against every converged 3D reference in some stores (session 22).

    python benchmarks/screen_fit.py STORE [STORE ...] [--cf-at max|end] [--min-mesh 32]
        [--exclude-draw STORE]

For every design with a 3D run on ``--min-mesh`` equator nodes or more in any STORE, the
finest such run is the reference (a design whose finest runs all stopped is left out),
read at ``--cf-at`` (``benchmarks/refined_agreement.py``'s reading of stored runs).  The
design's screen row (any STORE's) is re-classified by the current rules
(``benchmarks/rescreen.py``'s ``reapply``: the class is a pure function of the stored
axisymmetric path).  Printed: one line per design (3D class, screen class, the first
bifurcation's n and |dVbar| s_B, the clamp ratio, the 3D metrics), the agreement, and for
rule 2 the interval of ``LATE_ONSET_HBAR`` that separates the designs with a first n = 2
bifurcation: a film-deformation reference needs (stroke - s_B) / hbar below the
constant, a constructive one above it (a destructive reference constrains nothing).

``--exclude-draw STORE`` leaves out the designs of that store's recorded random draw, so
a fit can be made blind to a draw that is kept for testing.  This is where the rules'
constants come from: an in-sample figure, not an independent test.
"""

from __future__ import annotations

import argparse
import json

from refined_agreement import _key, _rows, _top, finest_references
from rescreen import reapply

from shellgrip.analysis.regimes import Regime
from shellgrip.sweep.definition import design_from_spec
from shellgrip.sweep.screen import film_clamp_ratio
from shellgrip.sweep.store import SweepStore

LETTER = {None: "-", int(Regime.DESTRUCTIVE): "D", int(Regime.CONSTRUCTIVE): "C",
          int(Regime.FILM): "F"}


def _f(v) -> str:
    return "-" if v is None else f"{v:.3f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stores", nargs="+")
    ap.add_argument("--cf-at", choices=("end", "max"), default="max")
    ap.add_argument("--min-mesh", type=int, default=32)
    ap.add_argument("--exclude-draw", action="append", default=[])
    a = ap.parse_args()

    excluded = set()
    for p in a.exclude_draw:
        excluded |= set(_rows(p)[1] or [])
    screen = {}
    for p in a.stores:
        for r in _rows(p)[0]:
            k = _key(r["hbar"], r["tbar"])
            if k not in excluded and r["solver"] == "axisym" and r["status"] == "done":
                screen.setdefault(k, (p, r))
    refs = finest_references(a.stores, a.min_mesh, a.cf_at, excluded)

    table, open_stores = [], {}
    for k in sorted(refs):
        if k not in screen:
            continue
        c3, finest, ref = refs[k]
        path, row = screen[k]
        if path not in open_stores:
            open_stores[path] = SweepStore(path, readonly=True)
        res, n = reapply(open_stores[path], row)
        stroke = json.loads(row["settings"])["to"]
        bif = json.loads(row["details"]).get("first_bifurcation")
        s_B = None if bif is None else abs(bif["dVbar"])
        table.append({"key": k, "N": finest, "c3": c3, "screen": int(res.regime),
                      "certainty": res.certainty, "n": n, "s_B": s_B,
                      "room": None if s_B is None else (stroke - s_B) / row["hbar"],
                      "kappa": film_clamp_ratio(design_from_spec(json.loads(row["design"]))),
                      "M_DC": ref["M_DC"], "M_CF": ref["M_CF"], "M_CF_max": _top(ref)})
    for st in open_stores.values():
        st.close()

    print(f"3D references: finest run on >= {a.min_mesh} nodes, read at cf_at = {a.cf_at}; "
          f"screen: the current rules")
    print("| hbar | tbar | N | 3D | screen (certainty) | n | s_B | (stroke - s_B) / hbar | "
          "M_DC | M_CF | M_CF_max |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for t in sorted(table, key=lambda t: (t["n"] or 0, t["room"] or 0)):
        mark = "" if t["c3"] == t["screen"] else " **x**"
        print(f"| {t['key'][0]} | {t['key'][1]} | {t['N']} | {LETTER[t['c3']]} | "
              f"{LETTER[t['screen']]} ({t['certainty']:.2f}){mark} | {t['n'] or '-'} | "
              f"{_f(t['s_B'])} | {_f(t['room'])} | {t['kappa']:.2f} | {_f(t['M_DC'])} | "
              f"{_f(t['M_CF'])} | {_f(t['M_CF_max'])} |")
    agree = sum(t["c3"] == t["screen"] for t in table)
    print(f"\nscreen agrees on {agree} of {len(table)} "
          f"({100 * agree / max(len(table), 1):.1f} %)")
    two = [t for t in table if t["n"] == 2]
    film = [t["room"] for t in two if t["c3"] == Regime.FILM]
    cons = [t["room"] for t in two if t["c3"] == Regime.CONSTRUCTIVE]
    lo, hi = max(film, default=float("-inf")), min(cons, default=float("inf"))
    print(f"rule 2 ({len(two)} designs with a first n = 2 bifurcation; {len(film)} film, "
          f"{len(cons)} constructive): LATE_ONSET_HBAR separates them all for any value in "
          f"({lo:.3f}, {hi:.3f})" if lo < hi else
          f"rule 2: no LATE_ONSET_HBAR separates them (film up to {lo:.3f}, constructive "
          f"from {hi:.3f})")


if __name__ == "__main__":
    main()
