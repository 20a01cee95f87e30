"""The screen's random check against the finest 3D result per design (session 20).

    python benchmarks/refined_agreement.py STORE [EXTRA_STORE ...]

STORE is a screened sweep store with a recorded random draw (``--check-random``); each
EXTRA_STORE holds 3D reruns of some of its designs on other meshes, e.g.

    shellgrip sweep run --design 0.0747,0.04 --design ... --solver shell --mesh 32 \
        --store finer.sqlite

For every drawn design this prints the screen's class, the 3D class on the check mesh
(the coarsest 3D mesh found for it) and on the finest, and counts the agreement of the
screen and of the screened map (an uncertain design shows its 3D class) against each.
A 3D run that stopped before the end of the stroke is not counted.

``--cf-at max`` reads every 3D run as ``Deflate3DOptions(cf_at="max")`` would have
classified it, from the M_DC and M_CF_max it stored (the destructive class is M_DC's and
stays; constructive against film deformation is M_CF_max against the store's threshold):
no rerun is needed, because the classification is a pure function of those two numbers.

``--rescreen`` classifies the screen rows by the current rules instead of the class they
stored (``benchmarks/rescreen.py``'s ``reapply``, from the stored axisymmetric paths), so
a draw made under earlier rules tests the current ones.  ``--uncertain-margin M`` marks
uncertain the screen rows whose certainty is below M instead of the store's own flags
(the map column then shows the 3D class there, as a map screened at margin M would).
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict

from shellgrip.analysis.regimes import Regime, classify, classifying_cf
from shellgrip.sweep.screen import CHECK_META
from shellgrip.sweep.store import SweepStore

#: designs are matched on 4 decimals, so hand-typed reruns (``--design 0.0747,0.04``) find
#: the grid's 0.0746666666667 (grid spacings here are 0.005 and more)
DIGITS = 4


def _key(h: float, t: float) -> tuple[float, float]:
    return round(h, DIGITS), round(t, DIGITS)


def _rows(path: str) -> tuple[list[dict], list[tuple[float, float]] | None]:
    """The store's case rows and its recorded random draw (None if it has none)."""
    with SweepStore(path, readonly=True) as st:
        check = st.get_meta(CHECK_META)
        rows = [dict(r) for r in st.rows()]
    draw = None if check is None else [_key(h, t) for h, t in check["designs"]]
    return rows, draw


def _mf(v) -> str:
    return "" if v is None else f"{v:.3f}"


def _class(r: dict, cf_at: str = "end") -> int | None:
    """The regime number of a finished row (None: stopped or unclassified), read at
    ``cf_at`` (see the module docstring).  A row stored as stopped within one dv_step of
    the end of its stroke is read from its partial metrics, as deflate3d classifies such
    a run since session 21."""
    settings = json.loads(r["settings"])

    def read(m_dc, m_cf, m_cf_max):
        return int(classify(m_dc, classifying_cf(m_cf, m_cf_max, cf_at),
                            settings["dc_threshold"], settings["cf_threshold"]))

    part = json.loads(r["details"] or "{}").get("partial") or {}
    if r["status"] == "failed" and part.get("dVbar_end") is not None \
            and abs(part["dVbar_end"]) >= settings["to"] - settings["dv_step"]:
        return read(part["M_DC"], part["M_CF"], part["M_CF_max"])
    if r["status"] != "done" or not r["regime"]:
        return None
    if cf_at == "end" or r["regime"] == Regime.DESTRUCTIVE:
        return r["regime"]  # as stored: destructive is M_DC's, whichever reading
    top = _top(r)
    if top is None:
        raise SystemExit(f"{r['key']}: no M_CF_max stored; --cf-at max needs it")
    return read(r["M_DC"], r["M_CF"], top)


def finest_references(paths, min_mesh: int, cf_at: str, excluded=()) -> dict:
    """{design key: (class, N, row)} of the finest 3D run on ``min_mesh`` or more equator
    nodes per design over the stores ``paths`` (the first classified row among those on
    the finest mesh; a design whose finest runs all stopped has none), read at ``cf_at``
    (:func:`_class`); designs in ``excluded`` are left out.  The references of
    ``screen_fit.py`` and ``margin_tradeoff.py``."""
    shell = defaultdict(list)
    for p in paths:
        for r in _rows(p)[0]:
            k = _key(r["hbar"], r["tbar"])
            if k in excluded or r["solver"] != "shell" or r["status"] not in ("done",
                                                                               "failed"):
                continue
            r["N"] = json.loads(r["settings"])["mesh"]
            if r["N"] >= min_mesh:
                shell[k].append(r)
    refs = {}
    for k, rs in shell.items():
        finest = max(r["N"] for r in rs)
        ref = next(((c, finest, r) for r in rs if r["N"] == finest
                    and (c := _class(r, cf_at)) is not None), None)
        if ref is not None:
            refs[k] = ref
    return refs


def _top(r: dict) -> float | None:
    """M_CF_max of a 3D row (from its details; None if it has none)."""
    return json.loads(r["details"] or "{}").get("M_CF_max")


def _label(regime: int | None) -> str:
    return "stopped" if regime is None else Regime(regime).label


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("store")
    ap.add_argument("extra", nargs="*")
    ap.add_argument("--rescreen", action="store_true",
                    help="classify the screen rows by the current rules, not as stored")
    ap.add_argument("--uncertain-margin", type=float, default=None,
                    help="uncertain: certainty below this (default: as stored)")
    ap.add_argument("--cf-at", choices=("end", "max"), default="end",
                    help="read the 3D runs' class on M_CF at the end (as stored) or on "
                         "M_CF_max")
    a = ap.parse_args()

    main_rows, draw = _rows(a.store)
    if draw is None:
        raise SystemExit(f"{a.store} records no random draw (run the sweep with "
                         f"--check-random)")
    screen = {_key(r["hbar"], r["tbar"]): r
              for r in main_rows if r["solver"] == "axisym" and _class(r) is not None}
    if a.rescreen:
        from rescreen import reapply

        with SweepStore(a.store, readonly=True) as st:
            for r in screen.values():
                res = reapply(st, r)[0]
                r.update(regime=int(res.regime), certainty=res.certainty,
                         uncertain=int(res.uncertain))
    if a.uncertain_margin is not None:
        for r in screen.values():
            r["uncertain"] = int(r["certainty"] < a.uncertain_margin)
    shell = defaultdict(list)
    for rows in [main_rows] + [_rows(p)[0] for p in a.extra]:
        for r in rows:
            if r["solver"] == "shell" and r["status"] in ("done", "failed"):
                r["N"] = json.loads(r["settings"])["mesh"]
                shell[_key(r["hbar"], r["tbar"])].append(r)

    print(f"3D classes read at cf_at = {a.cf_at}; screen classes "
          + ("by the current rules" if a.rescreen else "as stored")
          + ("" if a.uncertain_margin is None
             else f"; uncertain: certainty < {a.uncertain_margin:g}"))
    print("| hbar | tbar | screen (certainty) | check N | 3D | finest N | 3D | M_DC | M_CF | "
          "M_CF_max |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    counts = {k: [0, 0] for k in ("screen, check", "map, check", "screen, finest",
                                  "map, finest")}
    for key in sorted(draw):
        s, runs = screen.get(key), shell.get(key)
        if s is None or not runs:
            continue
        coarse, fine = min(runs, key=lambda r: r["N"]), max(runs, key=lambda r: r["N"])
        scr, unc = s["regime"], bool(s["uncertain"])
        for which, r in (("check", coarse), ("finest", fine)):
            c = _class(r, a.cf_at)
            if c is not None:
                for who, shown in (("screen", scr), ("map", c if unc else scr)):
                    counts[f"{who}, {which}"][0] += shown == c
                    counts[f"{who}, {which}"][1] += 1
        note = ", uncertain" if unc else ""
        print(f"| {key[0]} | {key[1]} | {_label(scr)} ({s['certainty']:.3f}{note}) | "
              f"{coarse['N']} | {_label(_class(coarse, a.cf_at))} | {fine['N']} | "
              f"{_label(_class(fine, a.cf_at))} | "
              f"{_mf(fine['M_DC'])} | {_mf(fine['M_CF'])} | {_mf(_top(fine))} |")
    print()
    for k, (agree, n) in counts.items():
        print(f"{k}: {agree} of {n} ({100 * agree / max(n, 1):.1f} %)")


if __name__ == "__main__":
    main()
