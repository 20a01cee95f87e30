"""The axisymmetric screen: a cheap regime estimate from the axisymmetric deflation.

An APPROXIMATION, not the 3D classification of SPEC section 5.  The axisymmetric path is
exact until the shell leaves axisymmetry (the first non-axisymmetric bifurcation, wave
number n >= 1); after it the axisymmetric branch is no longer the one the gripper follows,
and M_CF (an n = 2 measure) cannot be computed at all.  So the screen uses what the
axisymmetric analysis does show, plus one closed-form stiffness ratio (screen-6, session
9, with the constants refitted as screen-7 in session 10 and the clamp ratio refitted as
screen-8 in session 18, and rule 2's late onset made thickness-dependent as screen-9 in
session 22, fitted to 3D classes read at M_CF_max; the rules of screen-5 and earlier are in
docs/sweep.md):

1. **destructive candidate** -- the axisymmetric path itself drops in pressure before any
   non-axisymmetric bifurcation: M_DC of the curve up to the bifurcation (or the whole
   stroke), resampled at the uniform dVbar step, exceeds the M_DC threshold (a snap of the
   clamped-cap kind, SPEC section 5 regime 1);
2. **film deformation candidate** -- otherwise, no bifurcation within the stroke, or a
   first bifurcation in the two-lobe mode n = 2 later than |dVbar| = :func:`late_onset`
   (stroke - :data:`LATE_ONSET_HBAR` hbar): the shell stays axisymmetric (or takes the
   two-lobe mode with too little stroke left to ovalise past the M_CF threshold), the film
   takes the volume;
3. **destructive candidate** -- otherwise, a first bifurcation with n >= 3 (not the
   two-lobe mode) in a design whose film clamps the shell's edge: the film's radial edge
   stiffness is at least :data:`CLAMP_RATIO` times the shell's
   (:func:`film_clamp_ratio`; SPEC section 5: "the film acts as a clamp and the shell
   snaps like a clamped spherical cap"); the snap itself is assumed, not computed;
4. **constructive candidate** -- otherwise (a first bifurcation with n = 2, the free-dome
   two-lobe mode of SPEC section 3, or n >= 3 with an edge the film does not clamp: the
   3D runs of such designs end in the two-lobe mode).

An n = 1 first bifurcation (only if n = 1 is among the checked harmonics) goes through the
same rules with certainty 0, i.e. is always left to 3D.

The constants of rules 2 and 3 are fitted to 3D runs (in sample, docs/sweep.md); the
ratio of rule 3 is a closed-form linear estimate (Geckeler's edge stiffness of the
hemisphere, checked against the axisymmetric solver in the tests).

Certainty (>= 0; 0 on a class boundary), the smallest of the terms that apply:

* drop: (M_DC - t_DC) / t_DC for rule 1, (t_DC - M_DC) / t_DC otherwise (how far from a
  snap);
* onset (a first bifurcation with n = 2): |s_B - late_onset(hbar)| / :data:`ONSET_SCALE`;
* clamp (rules 3, 4 with n >= 3): |kappa - CLAMP_RATIO| / CLAMP_RATIO;
* limit_after (rules 3, 4): (s_L - s_B) / s_B when an axisymmetric limit point follows the
  bifurcation at s_L (only when the path was followed past the bifurcation);
* mode: 0 for n = 1;
* film (rule 2 without a bifurcation): (s_B - stroke) / stroke when the first bifurcation
  is known beyond the stroke, or the solver's stability margin at the end of the stroke
  when it gives one; when neither is known there is no such term (the margin to the
  nearest bifurcation is not available).

These terms are heuristics of the screen, not error bounds.

A design is *uncertain* when its certainty is below ``uncertain_margin``; ``--screen``
sends those to 3D.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

from shellgrip.analysis.regimes import (
    CF_THRESHOLD,
    DC_THRESHOLD,
    DV_STEP,
    REGIME_NAMES,
    Regime,
    drop_metric,
    resample_uniform,
)


@dataclass(frozen=True)
class ScreenResult:
    """Screen of one design (see the module docstring).

    Attributes:
        regime: the candidate regime.
        certainty: relative distance to the nearest class boundary (>= 0).
        uncertain: certainty < uncertain_margin.
        M_DC: drop metric of the axisymmetric curve up to the first bifurcation.
        onset_dVbar, onset_P_Pa, onset_method: the bifurcation (method "bifurcation n=N"),
            the pressure drop ("pressure_drop"), or NaN / "none".
        reason: one sentence saying which rule decided.
        terms: {name: value} of the certainty terms that applied.
    """

    regime: Regime
    certainty: float
    uncertain: bool
    M_DC: float
    onset_dVbar: float
    onset_P_Pa: float
    onset_method: str
    reason: str
    terms: dict

    def metrics(self) -> dict:
        """The store's metric columns (M_CF is None: not computable on this path)."""
        return {"regime": int(self.regime), "regime_name": REGIME_NAMES[int(self.regime)],
                "M_DC": self.M_DC, "M_CF": None, "onset_dVbar": self.onset_dVbar,
                "onset_P_Pa": self.onset_P_Pa, "onset_method": self.onset_method,
                "certainty": self.certainty, "uncertain": int(self.uncertain)}


#: film / shell radial edge stiffness (:func:`film_clamp_ratio`) from which a design whose
#: first bifurcation has n >= 3 is a destructive candidate (rule 3).  Screen-8 (session
#: 18) refitted it to 3D runs on meshes finer than four nodes per wave (in sample,
#: docs/sweep.md, session 18; hbar 0.018-0.043): constructive up to kappa 1.44,
#: destructive from 2.70 on (M_DC 0.18-0.45), and all three classes between -- D at 1.93
#: and 2.56; film deformation (M_DC 0.10-0.13, no ovalisation) at 1.71, 1.99, 2.53; C
#: at 2.28.  2.1 is the middle of that zone, so the default uncertain margin 0.25
#: (kappa 1.58-2.63) sends the whole zone to 3D.  Screen-7's 5.0 was fitted to runs at
#: four nodes per wave, which in this band do not snap.  An approximation, not a derived
#: bound.
CLAMP_RATIO = 2.1

#: post-bifurcation stroke, in units of hbar, that the two-lobe mode needs to ovalise the
#: equator past the M_CF threshold (rule 2, :func:`late_onset`): a first n = 2 bifurcation
#: at s_B with stroke - s_B < ``LATE_ONSET_HBAR * hbar`` is a film-deformation candidate.
#: Screen-9 (session 22) fitted it to the 3D classes read at M_CF_max
#: (``Deflate3DOptions(cf_at="max")``) on every design with a 3D run on 32 or more equator
#: nodes (51 with a first n = 2 bifurcation; in sample, docs/sweep.md): every constant in
#: (4.89, 5.05) separates them all; the bounds are (0.0937, 0.055) (film, M_CF_max 0.073 on
#: N = 48, s_B 0.382) and (0.0683, 0.02) (constructive, M_CF_max 0.144 on N = 48, s_B
#: 0.495).  A single |dVbar| (screen-7/8's 0.455) cannot: the thick-shell film designs
#: lie at s_B 0.36-0.48 beside constructive ones of thinner shells at 0.37-0.50.  The
#: form (thicker shells need more stroke after the bifurcation) is an empirical reading
#: of those runs, not derived: an approximation.
LATE_ONSET_HBAR = 5.0


def late_onset(hbar: float, stroke: float = 0.84, per_hbar: float = LATE_ONSET_HBAR) -> float:
    """|dVbar| of a first n = 2 bifurcation beyond which rule 2 expects film deformation:
    ``stroke - per_hbar * hbar`` (0.50 at hbar 0.068, 0.34 at 0.1 for the default stroke
    0.84 and :data:`LATE_ONSET_HBAR`)."""
    return stroke - per_hbar * hbar


#: scale of the certainty term of rule 2, |s_B - late_onset| / ONSET_SCALE: with the
#: uncertain margin 0.25 a design within 0.05 of :func:`late_onset` is uncertain.  A heuristic like
#: the other terms.
ONSET_SCALE = 0.2


def film_clamp_ratio(design) -> float:
    """kappa = k_film / k_shell, how firmly the film holds the shell's edge (radially).

    A LINEAR, SMALL-STRAIN ESTIMATE.  k_shell = E_s h / (2 R lambda), lambda =
    (3 (1 - nu_s^2))^(1/4) sqrt(R / h): the radial line load per unit radial displacement
    at the free edge of a hemisphere, Geckeler's approximation of the edge-loaded spherical
    shell (Timoshenko & Woinowsky-Krieger, Theory of Plates and Shells, 2nd ed. 1959,
    ch. 16, with the edge at 90 degrees; the tests check it against the axisymmetric
    solver: within 1 %, 0.1 % at hbar 0.01 and 0.4 % at 0.05).  k_film = E_f t / ((1 -
    nu_f) R): the edge load per unit radial displacement of a flat disk of radius R in
    plane stress (exact in linear elasticity).  E and nu are the materials' small-strain
    values.

    Args:
        design: a :class:`shellgrip.design.GripperDesign` (R, h, t, shell, film).
    """
    E_s, nu_s = design.shell.E, design.shell.nu
    E_f, nu_f = design.film.E, design.film.nu
    lam = (3.0 * (1.0 - nu_s**2)) ** 0.25 * math.sqrt(design.R / design.h)
    k_shell = E_s * design.h / (2.0 * design.R * lam)
    k_film = E_f * design.t / ((1.0 - nu_f) * design.R)
    return float(k_film / k_shell)


def screen_regime(
    dVbar,
    P,
    *,
    bifurcation: tuple[float, float, int] | None = None,
    limit: tuple[float, float] | None = None,
    stroke: float = 0.84,
    bifurcation_beyond: float | None = None,
    end_margin: float | None = None,
    clamp_ratio: float | None = None,
    hbar: float | None = None,
    dv_step: float = DV_STEP,
    dc_threshold: float = DC_THRESHOLD,
    cf_threshold: float = CF_THRESHOLD,
    uncertain_margin: float = 0.25,
    clamp_threshold: float = CLAMP_RATIO,
    late_onset_hbar: float = LATE_ONSET_HBAR,
) -> ScreenResult:
    """Screen a design from its axisymmetric deflation.

    Args:
        dVbar: (N,) volumes along the axisymmetric path (0 down to -stroke), P: (N,) Pa.
        bifurcation: first non-axisymmetric bifurcation (dVbar, P_Pa, n) within the
            stroke, or None.
        limit: first axisymmetric limit point (pressure maximum) (dVbar, P_Pa), or None.
        stroke: |dVbar| at the end of the run.
        bifurcation_beyond: |dVbar| of the first bifurcation when it lies beyond the stroke
            (known from an extended run), else None.
        end_margin: the solver's relative stability margin at the end of the stroke (0 at a
            bifurcation), else None.
        clamp_ratio: the design's :func:`film_clamp_ratio`; needed (ValueError otherwise)
            when the first bifurcation has n >= 3.
        hbar: the design's h / R; needed (ValueError otherwise) when the first bifurcation
            has n = 2 (rule 2's :func:`late_onset`).
        dv_step, dc_threshold, cf_threshold: SPEC section 5 parameters (cf_threshold is
            recorded, not used: M_CF is not available on the axisymmetric path).
        uncertain_margin: certainty below which the design is uncertain.
        clamp_threshold, late_onset_hbar: the constants of rules 3 and 2 (module
            docstring).
    """
    del cf_threshold  # documented above: the screen cannot evaluate M_CF
    v = np.asarray(dVbar, dtype=float)
    p = np.asarray(P, dtype=float)
    s = np.abs(v - v[0])
    s_B = abs(bifurcation[0] - v[0]) if bifurcation is not None else None
    n_B = int(bifurcation[2]) if bifurcation is not None else None
    if n_B is not None and n_B >= 3 and clamp_ratio is None:
        raise ValueError(f"a first bifurcation with n = {n_B} needs the design's clamp_ratio "
                         "(shellgrip.sweep.screen.film_clamp_ratio)")
    if n_B == 2 and hbar is None:
        raise ValueError("a first bifurcation with n = 2 needs the design's hbar (rule 2: "
                         "shellgrip.sweep.screen.late_onset)")
    s_late = late_onset(hbar, stroke, late_onset_hbar) if n_B == 2 else None
    keep = s <= s_B + 1e-12 if s_B is not None else np.ones(s.size, bool)
    if keep.sum() >= 2 and np.ptp(s[keep]) >= dv_step:
        m_dc, k = drop_metric(v[keep], p[keep], dv_step)
    else:  # bifurcation within the first volume step: no readings to compare
        m_dc, k = 0.0, None
    terms: dict = {}
    if m_dc > dc_threshold:
        vr, pr = resample_uniform(v[keep], p[keep], dv_step)
        terms["drop"] = (m_dc - dc_threshold) / dc_threshold
        regime = Regime.DESTRUCTIVE
        onset = (float(vr[k]), float(pr[k]), "pressure_drop")
        reason = (f"the axisymmetric path drops by {100 * m_dc:.1f} % between volume steps "
                  f"before any non-axisymmetric bifurcation")
    elif bifurcation is None:
        terms["drop"] = (dc_threshold - m_dc) / dc_threshold
        regime = Regime.FILM
        onset = (math.nan, math.nan, "none")
        if bifurcation_beyond is not None:
            terms["bifurcation_beyond"] = (bifurcation_beyond - stroke) / stroke
        if end_margin is not None:
            terms["end_margin"] = float(end_margin)
        reason = "no bifurcation and no pressure drop over the stroke"
    else:
        terms["drop"] = (dc_threshold - m_dc) / dc_threshold
        if n_B == 2:
            terms["onset"] = abs(s_B - s_late) / ONSET_SCALE
        if n_B == 1:  # not a regime signature: always 3D
            terms["mode"] = 0.0
        onset = (float(bifurcation[0]), float(bifurcation[1]), f"bifurcation n={n_B}")
        where = f"n={n_B} at dVbar={bifurcation[0]:.3f}"
        if n_B == 2 and s_B > s_late:
            regime = Regime.FILM
            reason = (f"the two-lobe mode comes late ({where}, after |dVbar| = "
                      f"{s_late:.3f}, the stroke less {late_onset_hbar:g} hbar): the film "
                      f"takes the volume")
        else:
            if limit is not None and abs(limit[0] - v[0]) > s_B:
                terms["limit_after"] = (abs(limit[0] - v[0]) - s_B) / max(s_B, 1e-12)
            if n_B >= 3:
                terms["clamp"] = abs(clamp_ratio - clamp_threshold) / clamp_threshold
            if n_B >= 3 and clamp_ratio >= clamp_threshold:
                regime = Regime.DESTRUCTIVE
                reason = (f"first bifurcation {where} is not the two-lobe mode, and the "
                          f"film's radial edge stiffness is {clamp_ratio:.2f} x the shell's "
                          f"(>= {clamp_threshold:g}): it holds the edge like a clamp")
            else:
                regime = Regime.CONSTRUCTIVE
                if n_B == 2:
                    reason = (f"the shell leaves axisymmetry in the two-lobe {where} without "
                              f"a prior pressure drop")
                elif n_B == 1:
                    reason = f"first bifurcation is {where} (not the two-lobe mode): left to 3D"
                else:
                    reason = (f"first bifurcation {where}, but the film's radial edge "
                              f"stiffness is only {clamp_ratio:.2f} x the shell's (< "
                              f"{clamp_threshold:g}): the edge is free to take the two-lobe "
                              f"mode")
    certainty = float(max(0.0, min(terms.values())))
    return ScreenResult(regime, certainty, certainty < uncertain_margin, float(m_dc), *onset,
                        reason, terms)


def screen_deflation(dVbar, P, first_bifurcation, first_limit_point, design,
                     settings) -> ScreenResult:
    """:func:`screen_regime` of an axisymmetric deflation of ``design``: its path, its first
    bifurcation and limit point (the dicts of
    :class:`shellgrip.analysis.deflate.DeflationResult`, or None), the design's
    :func:`film_clamp_ratio`, and the stroke, dVbar step, thresholds and uncertain margin
    of ``settings`` (a :class:`shellgrip.sweep.definition.SweepSettings`).  The one place
    the sweep's screen cases and ``benchmarks/rescreen.py`` (re-applying the rules to
    stored rows) call the rules from."""
    bif, lim = first_bifurcation, first_limit_point
    return screen_regime(
        dVbar, P, bifurcation=(bif["dVbar"], bif["P_Pa"], bif["n"]) if bif else None,
        limit=(lim["dVbar"], lim["P_Pa"]) if lim else None, stroke=settings.to,
        clamp_ratio=film_clamp_ratio(design), hbar=design.h / design.R,
        dv_step=settings.dv_step,
        dc_threshold=settings.dc_threshold, cf_threshold=settings.cf_threshold,
        uncertain_margin=settings.uncertain_margin)


#: store meta entry recording the random designs a screened sweep checked in 3D
CHECK_META = "screen_check"


def screen_check_cases(definition, screened_rows, check_random: int = 0, seed: int = 0):
    """The screened designs of ``definition`` to run in 3D: (uncertain, drawn).

    ``uncertain``: the cases whose screen row (in ``screened_rows``, finished ``axisym``
    rows of the store) is marked uncertain; ``drawn``: ``check_random`` cases drawn at
    random (``random.Random(seed)``, from the screened cases sorted by key, so the draw
    is reproducible) for measuring the screen's accuracy; the two may overlap.
    """
    import random

    keys = {c.key: c for c in definition.cases if c.settings.solver == "axisym"}
    rows = [r for r in screened_rows if r["key"] in keys]
    unc = [keys[r["key"]] for r in rows if r["uncertain"]]
    pool = sorted(r["key"] for r in rows)
    drawn = [keys[k] for k in random.Random(seed).sample(pool, min(check_random, len(pool)))]
    return unc, drawn


def _design_key(row) -> tuple[float, float]:
    return (round(row["hbar"], 12), round(row["tbar"], 12))


#: equator nodes per circumferential wave a 3D mesh needs for the regime of a design whose
#: first mode has n waves (a rule of thumb for linear triangles, an approximation).  Four
#: carry the mode but stiffen it: thin designs (n = 5-9) checked at 4 n ended constructive
#: and snapped one mesh step finer (docs/sweep.md, sessions 17-18); from 5.1 to 7.3 nodes
#: per wave every such pair gave the class of its finest mesh.  Their M_DC still grows with
#: the mesh (0.26, 0.37, 0.44 at N = 40, 48, 56 for (0.0177, 0.06)): the class, not M_DC,
#: is what this resolves.
NODES_PER_WAVE = 6


#: the finest 3D mesh (equator nodes) :func:`resolving_mesh` chooses on its own: N = 48 is
#: about 4000 DOFs, 5-15 minutes for a thin design's whole stroke on one core of the
#: development box (docs/sweep.md, session 17); n > 8 stays under-resolved at this cap
#: (also the default of ``shellgrip sweep run --max-shell-mesh``)
MAX_RESOLVING_MESH = 48

#: equator nodes of the 3D default mesh (``shellgrip.shell.gripper.GripperMesh()``)
DEFAULT_SHELL_MESH = 32

#: the least 3D mesh (equator nodes) :func:`resolving_mesh` gives a design whose first
#: bifurcation has n >= 3 (rule 3's designs): in the mixed zone (hbar 0.030-0.043, n =
#: 3-6) every near-snap refined by session 22 -- nine designs with M_DC 0.09-0.15 on 32-36
#: nodes, constructive or film there -- was a snap (M_DC 0.16-0.31) on 44-48
#: (docs/sweep.md, session 22), so 6 n nodes are not enough there.  Measured, not derived.
MIN_HIGHER_MODE_MESH = 44


def resolving_mesh(screen_row, base: int | None = None,
                   max_mesh: int = MAX_RESOLVING_MESH) -> int | None:
    """The 3D mesh (equator nodes) to check a screened design with: ``base`` (None: the
    3D default mesh, :data:`DEFAULT_SHELL_MESH` nodes) unless the screen's first
    bifurcation mode n needs more (:data:`NODES_PER_WAVE` nodes per wave, see
    :func:`resolves_screen_mode`), then ``NODES_PER_WAVE * n`` rounded up to a multiple
    of 4 and capped at ``max_mesh`` (a design whose mode needs more stays under-resolved,
    and the agreement tally says so); a first bifurcation with n >= 3 gets at least
    :data:`MIN_HIGHER_MODE_MESH` nodes (capped at ``max_mesh`` too).  Returns ``base``
    itself where it already resolves the mode and is fine enough, or the screen found no
    bifurcation."""
    if max_mesh < 8 or max_mesh % 4:
        raise ValueError(f"max_mesh must be a multiple of 4 and >= 8, got {max_mesh}")
    n = (_json(screen_row["details"]).get("first_bifurcation") or {}).get("n")
    have = DEFAULT_SHELL_MESH if base is None else int(base)
    if n is None:
        return base
    need = 4 * math.ceil(int(n) * NODES_PER_WAVE / 4)
    if int(n) >= 3:
        need = max(need, MIN_HIGHER_MODE_MESH)
    if need <= have:
        return base
    return max(have, min(need, max_mesh))


def _json(text) -> dict:
    """A store row's JSON text (or an already parsed dict) as a dict; {} if it is not one."""
    if isinstance(text, dict):
        return text
    try:
        out = json.loads(text) if text else {}
    except (TypeError, ValueError):
        return {}
    return out if isinstance(out, dict) else {}


def resolves_screen_mode(screen_row, shell_row) -> bool | None:
    """Whether a 3D run's mesh can represent the screen's first bifurcation mode.

    The axisymmetric screen finds the wave number n of the first non-axisymmetric
    bifurcation; a 3D mesh with N equator nodes represents waves up to about
    N / :data:`NODES_PER_WAVE`.  A thinner shell's n = 5-40 wrinkling cannot form on an
    N = 16 mesh, which then follows a mode it can represent (session 6: all N = 16 runs
    of designs with n = 3-6 came out constructive), so its 3D class is no check of the
    screen there.  None when either number is unknown (no bifurcation in the stroke,
    or no mesh recorded)."""
    bif = _json(screen_row["details"]).get("first_bifurcation") or {}
    n = bif.get("n")
    d3 = _json(shell_row["details"])
    mesh = d3.get("mesh") or (d3.get("partial") or {}).get("mesh") or {}
    n_circ = mesh.get("n_circ")
    if n is None or n_circ is None:
        return None
    return int(n) * NODES_PER_WAVE <= int(n_circ)


def screen_agreement(store, keys_random=None) -> dict:
    """How often the axisymmetric screen agrees with 3D, from the rows of a store.

    A design counts when it has a finished screen row (solver ``axisym``) and a 3D row
    (solver ``shell``).  A 3D run that stopped before the end of the stroke (status
    ``failed``) has no regime: it is counted as ``undetermined``, never as agreement or
    disagreement.  Where its row keeps the metrics up to the stop (``details.partial``),
    it also gets a *provisional* regime from them (:func:`provisional_regime`), tallied
    apart (``provisional``): a drop already above the M_DC threshold is final (M_DC only
    grows), the other two classes could still change in the stroke not computed.

    Args:
        store: an open :class:`shellgrip.sweep.store.SweepStore`.
        keys_random: design coordinates (hbar, tbar) of the random check subset, or None
            to read them from the store's ``screen_check`` meta entry.

    Returns:
        {"compared", "agree", "fraction", "undetermined", "confusion"
        {screen regime name: {3D regime name: count}}, "disagreements" [{hbar, tbar,
        screen, shell, certainty, mode_resolved}], "groups" {"uncertain" | "certain" |
        "mode_resolved" | "mode_under_resolved" | "random" | "random_mode_resolved" |
        "random_map": {compared, agree, fraction, undetermined}} (``mode_resolved``: the
        3D mesh can represent the screen's first bifurcation mode,
        :func:`resolves_screen_mode`, or there is none; ``random_map``: the screened
        map's accuracy on the random subset -- a design the screen calls uncertain shows
        its 3D class on the map, so it agrees there by construction), "provisional" {n,
        agree, final (provisional destructive calls, which cannot change), by_design
        [{hbar, tbar, screen, shell, dVbar_end, final}]}} -- ``fraction`` is None with
        nothing compared;
        "random" only when a random subset is known.
    """
    screen, shell = {}, {}
    for r in store.rows(solver="axisym"):
        if r["status"] == "done" and r["regime"] is not None and r["hbar"] is not None:
            screen[_design_key(r)] = r
    # the latest finished 3D row of a design counts (a rerun under newer case rules)
    from shellgrip.sweep.store import latest_per_design

    for (h, t, _), r in latest_per_design(store.rows(solver="shell"),
                                          ("done", "failed")).items():
        shell[(h, t)] = r
    if keys_random is None:
        meta = store.get_meta(CHECK_META) or {}
        keys_random = meta.get("designs")
    rand = ({(round(h, 12), round(t, 12)) for h, t in keys_random}
            if keys_random is not None else None)

    def tally(keys):
        comp = agree = und = 0
        for k in keys:
            s3 = shell[k]
            if s3["status"] != "done" or s3["regime"] is None:
                und += 1
                continue
            comp += 1
            agree += int(int(s3["regime"]) == int(screen[k]["regime"]))
        return {"compared": comp, "agree": agree, "fraction": agree / comp if comp else None,
                "undetermined": und}

    both = sorted(set(screen) & set(shell))
    out = tally(both)
    confusion: dict = {}
    disagreements = []
    for k in both:
        s3 = shell[k]
        if s3["status"] != "done" or s3["regime"] is None:
            continue
        a, b = REGIME_NAMES[int(screen[k]["regime"])], REGIME_NAMES[int(s3["regime"])]
        confusion.setdefault(a, {}).setdefault(b, 0)
        confusion[a][b] += 1
        if a != b:
            disagreements.append({"hbar": k[0], "tbar": k[1], "screen": a, "shell": b,
                                  "certainty": screen[k]["certainty"]})
    resolved = {k: resolves_screen_mode(screen[k], shell[k]) for k in both}
    for d in disagreements:
        d["mode_resolved"] = resolved[(d["hbar"], d["tbar"])]
    groups = {"uncertain": tally([k for k in both if screen[k]["uncertain"]]),
              "certain": tally([k for k in both if not screen[k]["uncertain"]]),
              # the 3D mesh can represent the screen's bifurcation mode (or there is none)
              "mode_resolved": tally([k for k in both if resolved[k] is not False]),
              "mode_under_resolved": tally([k for k in both if resolved[k] is False])}
    if rand is not None:
        groups["random"] = tally([k for k in both if k in rand])
        groups["random"]["drawn"] = len(rand)
        groups["random_mode_resolved"] = tally([k for k in both if k in rand
                                                and resolved[k] is not False])
        # the map's accuracy on the random subset: the map shows the 3D class where the
        # screen is uncertain (so those agree by construction) and the screen's elsewhere
        rm = tally([k for k in both if k in rand and not screen[k]["uncertain"]])
        unc3 = tally([k for k in both if k in rand and screen[k]["uncertain"]])
        rm["compared"] += unc3["compared"]
        rm["agree"] += unc3["compared"]
        rm["undetermined"] += unc3["undetermined"]
        rm["fraction"] = rm["agree"] / rm["compared"] if rm["compared"] else None
        groups["random_map"] = rm
    prov = []
    for k in both:
        s3 = shell[k]
        if s3["status"] == "done" and s3["regime"] is not None:
            continue
        pr = provisional_regime(s3["details"])
        if pr is None:
            continue
        reg, final, end = pr
        prov.append({"hbar": k[0], "tbar": k[1], "screen": REGIME_NAMES[int(screen[k]["regime"])],
                     "shell": REGIME_NAMES[reg], "dVbar_end": end, "final": final,
                     "agree": reg == int(screen[k]["regime"])})
    out.update(confusion=confusion, disagreements=disagreements, groups=groups,
               provisional={"n": len(prov), "agree": sum(p["agree"] for p in prov),
                            "final": sum(p["final"] for p in prov), "by_design": prov})
    return out


def provisional_regime(details) -> tuple[int, bool, float] | None:
    """(regime, final, dVbar_end) of a 3D run that stopped early, from the metrics up to
    its stop (``details`` of its store row, JSON text or dict, with ``partial`` = the
    deflation summary); None without them.  ``final``: M_DC already exceeds its threshold,
    so the run is destructive whatever the rest of the stroke does; otherwise the class
    (constructive if the classifying M_CF exceeds its threshold, else film deformation) is
    provisional.  The classifying M_CF is the run's own reading (``thresholds.cf_at``:
    M_CF_max for "max", where it is stored; M_CF at the stop otherwise)."""
    part = _json(details).get("partial") or {}
    thr = part.get("thresholds") or {}
    m_dc, m_cf = part.get("M_DC"), part.get("M_CF")
    if thr.get("cf_at") == "max" and part.get("M_CF_max") is not None:
        m_cf = part["M_CF_max"]
    if m_dc is None or m_cf is None or not thr:
        return None
    m_dc, m_cf = float(m_dc), float(m_cf)
    if not (math.isfinite(m_dc) and math.isfinite(m_cf)):
        return None
    end = part.get("dVbar_end")
    end = math.nan if end is None else float(end)
    if m_dc > thr["dc"]:
        return int(Regime.DESTRUCTIVE), True, end
    return int(Regime.CONSTRUCTIVE if m_cf > thr["cf"] else Regime.FILM), False, end
