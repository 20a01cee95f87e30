"""The screen with and without the joint term of the axisymmetric checks, against 3D.

    python benchmarks/screen_joint.py STORE [STORE ...] [--margin 0.10] [--workers 2]

For every design with a 3D reference in the STOREs (``refined_agreement.finest_references``:
the finest 3D run on 32 or more equator nodes, read at M_CF_max), the axisymmetric
screen is run twice -- the harmonic checks without the joint's second-order term (what
the sweep's screen runs, ``joint_moment=False``) and with it (the corrected checks,
``DeflationOptions(joint_moment=True)``, docs/axisym.md) -- and the screen's rules
(screen-9, fitted to the first) applied to both.  Printed: per design the 3D class, both
screen classes with their certainty and first bifurcation, then the agreement of each
with 3D over all references and over those the screen calls certain at ``--margin``.
This measures what switching the screen to the corrected checks would do with the
present rules (which were fitted in sample to the old onsets); it does not refit them.
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor

from refined_agreement import finest_references

from shellgrip.analysis.regimes import REGIME_NAMES


def _screen(args):
    """(class, certainty, uncertain, first bifurcation (n, |dVbar|) or None) of the
    sweep's own screen case (:func:`shellgrip.sweep.cases.axisym_screen`)."""
    hbar, tbar, joint_moment, margin = args
    from shellgrip.design import GripperDesign
    from shellgrip.sweep.cases import axisym_screen
    from shellgrip.sweep.definition import SweepSettings

    out = axisym_screen(GripperDesign.from_normalized(hbar=hbar, tbar=tbar),
                        SweepSettings(solver="axisym", uncertain_margin=margin),
                        joint_moment=joint_moment)
    m, b = out["metrics"], out["details"]["first_bifurcation"]
    return (m["regime"], m["certainty"], bool(m["uncertain"]),
            None if b is None else (b["n"], round(-b["dVbar"], 3)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stores", nargs="+")
    ap.add_argument("--margin", type=float, default=0.10)
    ap.add_argument("--min-mesh", type=int, default=32)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    refs = finest_references(list(dict.fromkeys(a.stores)), a.min_mesh, "max")
    keys = sorted(refs)
    jobs = [(float(h), float(t), jm, a.margin) for h, t in keys for jm in (False, True)]
    with ProcessPoolExecutor(a.workers) as ex:
        out = list(ex.map(_screen, jobs, chunksize=4))
    tally = {False: [0, 0, 0, 0], True: [0, 0, 0, 0]}  # agree, n, certain agree, certain
    print("hbar | tbar | 3D (N) | screen, old checks | screen, joint term")
    for i, k in enumerate(keys):
        c3, n3, _ = refs[k]
        cells = []
        for jm in (False, True):
            reg, cert, unc, bif = out[2 * i + (1 if jm else 0)]
            t = tally[jm]
            t[0] += reg == c3
            t[1] += 1
            if not unc:
                t[2] += reg == c3
                t[3] += 1
            cells.append(f"{REGIME_NAMES[reg]} {cert:.2f}{' U' if unc else ''} {bif}")
        print(f"{k[0]:g} | {k[1]:g} | {REGIME_NAMES[c3]} ({n3}) | {cells[0]} | {cells[1]}")
    for jm, name in ((False, "old checks"), (True, "joint term")):
        agree, n, cagree, cn = tally[jm]
        print(f"{name}: screen alone {agree}/{n} ({agree / n:.1%}); certain at margin "
              f"{a.margin:g}: {cagree}/{cn}, uncertain {n - cn}")


if __name__ == "__main__":
    main()
