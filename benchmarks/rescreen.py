"""Re-apply the current screen rules to a sweep store's screen rows and compare with 3D.

    python benchmarks/rescreen.py benchmarks/out/sweep320s/sweep.sqlite [--write COPY]

The screen's class is a pure function of the axisymmetric path it stored (the curve up to
the first bifurcation, the bifurcation (dVbar, P, n), the first limit point and the
stroke) and the design (its film clamp ratio), so
:func:`shellgrip.sweep.screen.screen_regime` can be re-applied to the stored rows without
rerunning the solver.  The script checks that first: where the rule changes since screen-5
cannot matter (no bifurcation within the stroke, or a drop before it) the re-applied
class and certainty must equal the stored ones.  It then writes a copy of the store whose
screen rows carry the re-applied classes (beside the store, so its curve files resolve;
``--write COPY`` names it and keeps it, else it is deleted at the end) and prints
:func:`shellgrip.sweep.screen.screen_agreement` of both stores: all compared designs,
the random check subset, and the designs whose 3D mesh represents the screen's mode;
plus which designs the current rules call uncertain and the 3D compute they would need.
``shellgrip sweep map COPY`` draws the map of the current rules.

The current rules' constants were fitted to stored 3D results (screen-9, session 22: every
design with a 3D run on 32 or more nodes in the stores of sessions 19-21, read at M_CF_max;
``benchmarks/screen_fit.py``), so their agreement on those stores is an in-sample figure,
not an independent test.
"""

from __future__ import annotations

import json
import sqlite3
import sys
from pathlib import Path

import numpy as np

from shellgrip.analysis.regimes import REGIME_NAMES
from shellgrip.sweep.definition import SweepSettings, design_from_spec
from shellgrip.sweep.screen import screen_agreement, screen_deflation
from shellgrip.sweep.store import SweepStore, latest_per_design


def reapply(store, row):
    """(ScreenResult of the current rules, first bifurcation n or None) of a screen row."""
    d = json.loads(row["details"])
    curve = store.read_curve(row)
    bif, lim = d.get("first_bifurcation"), d.get("first_limit_point")
    return screen_deflation(curve["dVbar"], curve["P_Pa"], bif, lim,
                            design_from_spec(json.loads(row["design"])),
                            SweepSettings.from_dict(json.loads(row["settings"]))), \
        (bif or {}).get("n")


def _share(g) -> str:
    if not g["compared"]:
        return "-"
    return f"{g['agree']}/{g['compared']} ({100 * g['fraction']:.0f} %)"


def main(path, write=None):
    path = Path(path)
    with SweepStore(path, readonly=True) as st:
        rows, updates, mismatch = [], [], 0
        shell = latest_per_design(st.rows(solver="shell"), ("done", "failed"))
        for (h, t, _), r in sorted(latest_per_design(st.rows(solver="axisym"),
                                                     ("done",)).items()):
            new, n = reapply(st, r)
            if (n is None or r["onset_method"] == "pressure_drop") and (
                    int(new.regime) != int(r["regime"])
                    or abs(new.certainty - r["certainty"]) > 1e-9):
                mismatch += 1
            updates.append((int(new.regime), new.regime.label, float(new.certainty),
                            int(new.uncertain), r["key"]))
            s3 = shell.get((h, t, "shell"))
            rows.append({"hbar": h, "tbar": t, "n": n, "old": int(r["regime"]),
                         "new": int(new.regime), "old_uncertain": bool(r["uncertain"]),
                         "new_uncertain": bool(new.uncertain),
                         "shell_s": (float(s3["elapsed_s"]) if s3 is not None
                                     and s3["elapsed_s"] is not None else None)})
        before = screen_agreement(st)
    print(f"self-check: {len(rows)} screen rows re-applied; {mismatch} differ where the rule "
          "change cannot matter (no bifurcation, or a drop first; must be 0)")

    out = path.parent / (Path(write).name if write else f".{path.stem}_rescreen.sqlite")
    if out.resolve() == path.resolve():
        sys.exit("--write must name a new file beside the store, not the store itself")
    # the SQLite backup API, not a file copy: a store being written (WAL mode) keeps its
    # newest rows in the -wal file, which a copy of the main file would leave behind
    src, dst = sqlite3.connect(f"file:{path}?mode=ro", uri=True), sqlite3.connect(out)
    with dst:
        src.backup(dst)
    src.close()
    dst.close()
    try:
        con = sqlite3.connect(out)
        with con:
            con.executemany("UPDATE cases SET regime=?, regime_name=?, certainty=?, "
                            "uncertain=? WHERE key=?", updates)
        con.close()
        with SweepStore(out, readonly=True) as st:
            after = screen_agreement(st)
    finally:
        if not write:
            for f in (out, Path(f"{out}-wal"), Path(f"{out}-shm")):
                f.unlink(missing_ok=True)

    print("\n| designs | 3D classified | stored screen agrees | current rules agree |")
    print("|---|---|---|---|")
    names = {None: "all with a 3D run", "random": "random subset",
             "mode_resolved": "3D mesh resolves the mode",
             "random_mode_resolved": "random and resolved"}
    for key, name in names.items():
        a = before if key is None else before["groups"].get(key)
        b = after if key is None else after["groups"].get(key)
        if a is None:
            continue
        print(f"| {name} | {a['compared']} of {a['compared'] + a['undetermined']} | "
              f"{_share(a)} | {_share(b)} |")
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
        print(f"  ({r['hbar']:.4f}, {r['tbar']:.3f}) n={r['n']}: {REGIME_NAMES[r['old']]} -> "
              f"{REGIME_NAMES[r['new']]}")
    if write:
        print(f"\nwrote {out} (screen rows re-classified by the current rules)")


if __name__ == "__main__":
    args = sys.argv[1:]
    write = None
    if "--write" in args:
        i = args.index("--write")
        if i + 1 >= len(args):
            sys.exit(__doc__)
        write = args[i + 1]
        del args[i:i + 2]
    if len(args) != 1:
        sys.exit(__doc__)
    main(args[0], write)
