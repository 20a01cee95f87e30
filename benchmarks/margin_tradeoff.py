"""How many designs each uncertain margin sends to 3D, and what the map gets right (session 23).

    python benchmarks/margin_tradeoff.py MAP_STORE REF_STORE [REF_STORE ...]
        [--margins 0 0.05 0.1 0.15 0.2 0.25] [--min-mesh 32]

MAP_STORE is a screened sweep store of the full grid (its screen rows are re-classified by
the current rules, ``benchmarks/rescreen.py``'s ``reapply``, so the certainty is the
current one).  The references are the finest 3D run per design on ``--min-mesh`` nodes or
more in any store given (MAP_STORE included), read at M_CF_max
(``benchmarks/refined_agreement.py``'s reading).  For each margin M the table gives the
designs whose certainty is below M (the ones ``--uncertain-margin M`` sends to 3D), the 3D
compute MAP_STORE measured for them (the sum of their 3D rows' elapsed_s, retries and
refinement reruns included; designs without a 3D row in it are counted apart), and the
map's agreement with the references: a design below M shows the class of its finest 3D
row in MAP_STORE (the run the map made; the reference class where MAP_STORE has none), the
others their screen class.

The screen's constants were fitted to these references (screen-9, docs/sweep.md), so the
agreement is an in-sample figure: it says which margins cost agreement on the designs
already known, not what a fresh draw would give.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict

from refined_agreement import _class, _key, finest_references
from rescreen import reapply

from shellgrip.sweep.store import SweepStore

LETTER = {1: "D", 2: "C", 3: "F"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("map_store")
    ap.add_argument("ref_stores", nargs="*")
    ap.add_argument("--margins", type=float, nargs="+",
                    default=[0.0, 0.05, 0.08, 0.1, 0.12, 0.15, 0.2, 0.25])
    ap.add_argument("--min-mesh", type=int, default=32)
    a = ap.parse_args()

    refs = finest_references(list(dict.fromkeys([a.map_store, *a.ref_stores])),
                             a.min_mesh, "max")

    screen, compute, own = {}, defaultdict(float), {}
    with SweepStore(a.map_store, readonly=True) as st:
        for r in st.rows():
            r = dict(r)
            k = _key(r["hbar"], r["tbar"])
            if r["solver"] == "axisym" and r["status"] == "done":
                res, n = reapply(st, r)
                screen[k] = (int(res.regime), res.certainty,
                             min(res.terms, key=res.terms.get), n)
            elif r["solver"] == "shell":
                compute[k] += r["elapsed_s"] or 0.0
                c, mesh = _class(r, "max"), json.loads(r["settings"])["mesh"]
                if c is not None and mesh >= own.get(k, (None, -1))[1]:
                    own[k] = (c, mesh)

    print(f"{len(screen)} screened designs in {a.map_store}; {len(refs)} references "
          f"(3D on >= {a.min_mesh} nodes), {sum(k in screen for k in refs)} of them screened")
    print("\nscreened designs near a boundary or wrong on the screen:")
    print("| hbar | tbar | screen | certainty | nearest term | n | reference |")
    print("|---|---|---|---|---|---|---|")
    for cert, k in sorted((v[1], k) for k, v in screen.items()):
        c, _, term, n = screen[k]
        ref = refs.get(k)
        if cert < max(a.margins) or (ref is not None and ref[0] != c):
            rtxt = "-" if ref is None else f"{LETTER[ref[0]]} (N = {ref[1]})"
            print(f"| {k[0]:.4f} | {k[1]:.4f} | {LETTER[c]} | {cert:.3f} | {term} | {n} | "
                  f"{rtxt} |")

    print("\n| margin | sent to 3D | 3D compute measured (s) | without a 3D row | "
          "map agrees with the references | screen alone |")
    print("|---|---|---|---|---|---|")
    compared = [k for k in refs if k in screen]
    alone = sum(screen[k][0] == refs[k][0] for k in compared)
    for m in a.margins:
        sent = [k for k in screen if screen[k][1] < m]
        agree = sum((own.get(k, refs[k])[0] if k in sent else screen[k][0]) == refs[k][0]
                    for k in compared)
        missing = sum(k not in compute for k in sent)
        print(f"| {m:.2f} | {len(sent)} | {sum(compute.get(k, 0.0) for k in sent):.0f} | "
              f"{missing} | {agree}/{len(compared)} ({100 * agree / len(compared):.1f} %) | "
              f"{alone}/{len(compared)} |")


if __name__ == "__main__":
    main()
