"""Re-apply the current screen rules to a sweep store's screen rows and compare with 3D.

    python benchmarks/rescreen.py benchmarks/out/sweep320s/sweep.sqlite [--write COPY]

(``--write COPY``: also write a copy of the store, in the same folder so its curve files
resolve, whose screen rows carry the re-applied classes -- for drawing the map of the
current rules with ``shellgrip sweep map COPY``.)

The screen's class is a pure function of the axisymmetric path it stored (the curve up to
the first bifurcation, the bifurcation (dVbar, P, n), the first limit point and the
stroke), so :func:`shellgrip.sweep.screen.screen_regime` can be re-applied to the stored
rows without rerunning the solver.  The script checks that first: where the rule change
cannot matter (first bifurcation n outside 3..5) the re-applied class and certainty
must equal the stored ones.  Then it prints the agreement with the stored 3D results
for the stored rows (their own case version) and for the re-applied current rules: all
compared designs, the random check subset, and the designs whose 3D mesh represents
the screen's mode (:func:`shellgrip.sweep.screen.resolves_screen_mode`), plus which
designs the current rules call uncertain and the 3D compute they would need.

The current rules were revised after seeing these 3D results, so their agreement here
is an in-sample figure, not an independent test.
"""

from __future__ import annotations

import json
import sys

import numpy as np

from shellgrip.analysis.regimes import REGIME_NAMES
from shellgrip.sweep.screen import CHECK_META, resolves_screen_mode, screen_regime
from shellgrip.sweep.store import SweepStore, latest_per_design


def reapply(store, row):
    d = json.loads(row["details"])
    s = json.loads(row["settings"])
    curve = store.read_curve(row)
    bif, lim = d.get("first_bifurcation"), d.get("first_limit_point")
    return screen_regime(
        curve["dVbar"], curve["P_Pa"],
        bifurcation=(bif["dVbar"], bif["P_Pa"], bif["n"]) if bif else None,
        limit=(lim["dVbar"], lim["P_Pa"]) if lim else None, stroke=s["to"],
        dv_step=s["dv_step"], dc_threshold=s["dc_threshold"], cf_threshold=s["cf_threshold"],
        uncertain_margin=s["uncertain_margin"]), (bif or {}).get("n")


def tally(pairs):
    comp = [p for p in pairs if p[1] is not None]
    agree = sum(int(a == b) for a, b in comp)
    return f"{agree}/{len(comp)}" + (f" ({100 * agree / len(comp):.0f} %)" if comp else "")


def main(path, write=None):
    updates = []
    with SweepStore(path, readonly=True) as st:
        screens = latest_per_design(st.rows(solver="axisym"), ("done",))
        shells = latest_per_design(st.rows(solver="shell"), ("done", "failed"))
        meta = st.get_meta(CHECK_META) or {}
        rand = {(round(h, 12), round(t, 12)) for h, t in meta.get("designs", [])}
        rows = []
        mismatch = 0
        for (h, t, _), r in sorted(screens.items()):
            new, n = reapply(st, r)
            updates.append((int(new.regime), new.regime.label, float(new.certainty),
                            int(new.uncertain), r["key"]))
            if (n is None or not 3 <= n <= 5) and (
                    int(new.regime) != int(r["regime"])
                    or abs(new.certainty - r["certainty"]) > 1e-9):
                mismatch += 1
            s3 = shells.get((h, t, "shell"))
            r3 = (int(s3["regime"]) if s3 is not None and s3["status"] == "done"
                  and s3["regime"] is not None else None)
            rows.append({"hbar": h, "tbar": t, "n": n, "old": int(r["regime"]),
                         "old_uncertain": bool(r["uncertain"]), "new": int(new.regime),
                         "new_uncertain": bool(new.uncertain), "shell": r3,
                         "has_shell": s3 is not None,
                         "resolved": (resolves_screen_mode(r, s3) if s3 is not None
                                      else None),
                         "random": (round(h, 12), round(t, 12)) in rand,
                         "shell_s": float(s3["elapsed_s"]) if s3 is not None
                         and s3["elapsed_s"] is not None else None})
    print(f"self-check: {len(rows)} screen rows re-applied; {mismatch} differ where the rule "
          "change cannot matter (n outside 3..5; must be 0)")
    with3d = [r for r in rows if r["has_shell"]]
    groups = {
        "all with a 3D class": with3d,
        "random subset": [r for r in with3d if r["random"]],
        "3D mesh resolves the mode": [r for r in with3d if r["resolved"] is not False],
        "random and resolved": [r for r in with3d if r["random"] and r["resolved"] is not False],
    }
    print("\n| designs | 3D classified | stored screen agrees | current rules agree |")
    print("|---|---|---|---|")
    for name, g in groups.items():
        n3 = sum(r["shell"] is not None for r in g)
        print(f"| {name} | {n3} of {len(g)} | {tally([(r['old'], r['shell']) for r in g])} "
              f"| {tally([(r['new'], r['shell']) for r in g])} |")
    for key in ("old", "new"):
        counts = {REGIME_NAMES[k]: sum(r[key] == k for r in rows) for k in (1, 2, 3)}
        unc = [r for r in rows if r[f"{key}_uncertain"]]
        print(f"\n{'stored' if key == 'old' else 'current'} rules: {counts}; uncertain "
              f"{len(unc)}: " + ", ".join(f"({r['hbar']:.4f}, {r['tbar']:.3f}, n={r['n']})"
                                         for r in unc))
    unc = [r for r in rows if r["new_uncertain"]]
    times = [r["shell_s"] for r in rows if r["shell_s"] is not None]
    med = float(np.median(times)) if times else float("nan")
    need = sum(r["shell_s"] if r["shell_s"] is not None else med for r in unc)
    print(f"3D compute for the current rules' uncertain designs: {need:.0f} s "
          f"(measured per design where the store has a 3D run, else the median {med:.0f} s)")
    changed = [r for r in rows if r["old"] != r["new"]]
    print(f"\nclass changed by the current rules: {len(changed)} designs")
    for r in changed:
        s3 = REGIME_NAMES[r["shell"]] if r["shell"] is not None else "-"
        print(f"  ({r['hbar']:.4f}, {r['tbar']:.3f}) n={r['n']}: {REGIME_NAMES[r['old']]} -> "
              f"{REGIME_NAMES[r['new']]}; 3D {s3}")


    if write is not None:
        import shutil
        import sqlite3
        from pathlib import Path

        out = Path(path).parent / Path(write).name
        if out.resolve() == Path(path).resolve():
            sys.exit("--write must name a new file beside the store, not the store itself")
        with SweepStore(path, readonly=True):
            pass
        shutil.copy(path, out)
        con = sqlite3.connect(out)
        with con:
            con.executemany("UPDATE cases SET regime=?, regime_name=?, certainty=?, "
                            "uncertain=? WHERE key=?", updates)
        con.close()
        print(f"\nwrote {out} (screen rows re-classified by the current rules)")


if __name__ == "__main__":
    args = sys.argv[1:]
    write = None
    if "--write" in args:
        i = args.index("--write")
        write = args[i + 1] if i + 1 < len(args) else sys.exit(__doc__)
        del args[i:i + 2]
    if len(args) != 1:
        sys.exit(__doc__)
    main(args[0], write)
