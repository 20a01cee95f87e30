"""Screen rules (shellgrip.sweep.screen) on hand-made axisymmetric paths."""

import math

import numpy as np
import pytest

from shellgrip.analysis.regimes import Regime
from shellgrip.sweep.screen import screen_regime

V = -np.linspace(0, 0.84, 169)  # readings every 0.005 in dVbar
S = -V


#: hbar whose late onset (rule 2) is |dVbar| = 0.84 - 5 x 0.077 = 0.455, the value of
#: screen-7/8's fixed LATE_ONSET, so the numbers below are those of the earlier rules
H = 0.077


def test_bifurcation_n2_is_constructive_with_onset_certainty():
    # linear path, n = 2 at dVbar = -0.21: certainty min(drop 1.0, onset |0.21 - 0.455| /
    # 0.2 = 1.225) = 1.0; at -0.415 the onset term (0.04 / 0.2 = 0.2) makes it uncertain
    r = screen_regime(V, 1000 * S, bifurcation=(-0.21, 210.0, 2), hbar=H)
    assert r.regime is Regime.CONSTRUCTIVE and r.onset_method == "bifurcation n=2"
    assert r.certainty == pytest.approx(1.0) and not r.uncertain
    assert r.metrics()["M_CF"] is None and r.metrics()["regime_name"] == "constructive"
    r = screen_regime(V, 1000 * S, bifurcation=(-0.415, 415.0, 2), hbar=H)
    assert r.regime is Regime.CONSTRUCTIVE and r.certainty == pytest.approx(0.2)
    assert r.uncertain


def test_late_two_lobe_mode_is_film_and_limit_soon_after_is_uncertain():
    # n = 2 after |dVbar| = 0.455 (late_onset(0.077)): film deformation, certainty
    # (0.8 - 0.455) / 0.2
    r = screen_regime(V, 1000 * S, bifurcation=(-0.80, 800.0, 2), hbar=H)
    assert r.regime is Regime.FILM and r.onset_method == "bifurcation n=2"
    assert r.terms["onset"] == pytest.approx(1.725) and not r.uncertain
    r = screen_regime(V, 1000 * S, bifurcation=(-0.495, 495.0, 2), hbar=H)
    assert r.regime is Regime.FILM and r.certainty == pytest.approx(0.2) and r.uncertain
    # limit point at 0.33 after bifurcation at 0.30: (0.33 - 0.30)/0.30 = 0.1
    r = screen_regime(V, 1000 * S, bifurcation=(-0.30, 300.0, 2), limit=(-0.33, 330.0),
                      hbar=H)
    assert r.certainty == pytest.approx(0.1) and r.uncertain
    r = screen_regime(V, 1000 * S, bifurcation=(-0.30, 300.0, 1))
    assert r.regime is Regime.CONSTRUCTIVE and r.certainty == 0.0 and r.uncertain


def test_late_onset_leaves_thicker_shells_less_stroke():
    from shellgrip.sweep.screen import LATE_ONSET_HBAR, late_onset

    # screen-9: film when the stroke left after the n = 2 bifurcation is below 5 hbar
    assert LATE_ONSET_HBAR == 5.0
    assert late_onset(0.1) == pytest.approx(0.34) and late_onset(0.05, 0.6) == pytest.approx(
        0.35)
    # the same bifurcation at |dVbar| 0.40: film on a thick shell (0.84 - 0.40 = 0.44 < 5 x
    # 0.1), constructive on a thinner one (0.44 > 5 x 0.05), certainty |0.40 - 0.59| / 0.2
    thick = screen_regime(V, 1000 * S, bifurcation=(-0.40, 400.0, 2), hbar=0.1)
    thin = screen_regime(V, 1000 * S, bifurcation=(-0.40, 400.0, 2), hbar=0.05)
    assert thick.regime is Regime.FILM and "0.340" in thick.reason
    assert thick.terms["onset"] == pytest.approx(0.3)
    assert thin.regime is Regime.CONSTRUCTIVE and thin.terms["onset"] == pytest.approx(0.95)
    # a shorter stroke moves the boundary with it
    short = screen_regime(V[:121], 1000 * S[:121], bifurcation=(-0.40, 400.0, 2), hbar=0.05,
                          stroke=0.6)
    assert short.regime is Regime.FILM
    with pytest.raises(ValueError, match="hbar"):
        screen_regime(V, 1000 * S, bifurcation=(-0.40, 400.0, 2))


def test_drop_before_bifurcation_is_destructive():
    # snap at dVbar = -0.2 from 200 Pa to 100 Pa, then +500 Pa per unit stroke: on the
    # 0.01 resampling P(0.20) = 200, P(0.21) = 105, M_DC = 0.475, certainty 0.325/0.15
    p = np.where(S <= 0.2 + 1e-12, 1000 * S, 100 + 500 * (S - 0.2))
    r = screen_regime(V, p, bifurcation=(-0.5, 250.0, 2), limit=(-0.2, 200.0), hbar=H)
    assert r.regime is Regime.DESTRUCTIVE and r.onset_method == "pressure_drop"
    assert r.M_DC == pytest.approx(0.475)
    assert r.onset_dVbar == pytest.approx(-0.2) and r.onset_P_Pa == pytest.approx(200)
    assert r.certainty == pytest.approx(0.325 / 0.15)
    # the same drop AFTER the bifurcation is not on the physical path: constructive
    r = screen_regime(V, p, bifurcation=(-0.1, 100.0, 2), hbar=H)
    assert r.regime is Regime.CONSTRUCTIVE and r.M_DC == 0.0


def test_higher_modes_are_destructive_only_when_the_film_clamps_the_edge():
    from shellgrip.sweep.screen import CLAMP_RATIO as K

    # n = 8 at dVbar = -0.36 with the film's edge stiffness 2 K x the shell's: destructive,
    # certainty min(drop 1, clamp |2 K - K| / K = 1) = 1; with K / 2: constructive, 0.5
    r = screen_regime(V, 1000 * S, bifurcation=(-0.36, 360.0, 8), clamp_ratio=2 * K)
    assert r.regime is Regime.DESTRUCTIVE and r.onset_method == "bifurcation n=8"
    assert r.certainty == pytest.approx(1.0) and "clamp" in r.reason
    r = screen_regime(V, 1000 * S, bifurcation=(-0.36, 360.0, 8), clamp_ratio=K / 2)
    assert r.regime is Regime.CONSTRUCTIVE and r.certainty == pytest.approx(0.5)
    assert "free to take the two-lobe mode" in r.reason
    # next to the boundary: uncertain on either side
    for kappa, regime in ((1.125 * K, Regime.DESTRUCTIVE), (0.875 * K, Regime.CONSTRUCTIVE)):
        r = screen_regime(V, 1000 * S, bifurcation=(-0.36, 360.0, 5), clamp_ratio=kappa)
        assert r.regime is regime and r.certainty == pytest.approx(0.125) and r.uncertain
    # the late-onset film rule is for the two-lobe mode only; the clamp rule for n >= 3
    r = screen_regime(V, 1000 * S, bifurcation=(-0.6, 600.0, 6), clamp_ratio=1.0)
    assert r.regime is Regime.CONSTRUCTIVE and "onset" not in r.terms
    r = screen_regime(V, 1000 * S, bifurcation=(-0.3, 300.0, 2), clamp_ratio=50.0,
                      hbar=H)
    assert r.regime is Regime.CONSTRUCTIVE and "clamp" not in r.terms
    with pytest.raises(ValueError, match="clamp_ratio"):
        screen_regime(V, 1000 * S, bifurcation=(-0.36, 360.0, 3))


@pytest.mark.parametrize("hbar", [0.01, 0.05])
def test_film_clamp_ratio_matches_the_axisymmetric_edge_stiffnesses(hbar):
    # independent answer: the axisymmetric solver's linear stiffness of a free-edged
    # hemisphere and of a flat disk under a radial ring load at the edge (the closed forms
    # in film_clamp_ratio: Geckeler's approximation, exact plane stress)
    from shellgrip.axisym.mesh import Branch, MeridianMesh, dome_mesh, graded_nodes
    from shellgrip.axisym.model import AxisymModel
    from shellgrip.design import Dome, GripperDesign
    from shellgrip.sweep.screen import film_clamp_ratio

    g = GripperDesign.from_normalized(hbar, 0.05)

    def edge_compliance(mesh, node):
        m = AxisymModel(mesh)
        _, _, K = m.energy_derivatives(np.zeros(m.n_dof))
        K = K.toarray() if hasattr(K, "toarray") else np.asarray(K)
        f = np.zeros(m.n_dof)
        f[m.index[node, 0]] = 1.0  # unit total ring force: line load 1 / (2 pi R)
        return np.linalg.solve(K, f)[m.index[node, 0]] * m.sign[node, 0] * 2 * math.pi * g.R

    dome = Dome.from_normalized(hbar, math.pi / 2, R=g.R, material=g.shell)
    shell = dome_mesh(dome, 60)
    film = MeridianMesh((Branch("film", "plate", g.R, graded_nodes(0.0, g.R, 12, "start", 0.75),
                                g.t, g.film, start="free", end="axis"),))
    kappa = edge_compliance(shell, shell.n_nodes - 1) / edge_compliance(film, 0)
    assert abs(film_clamp_ratio(g) / kappa - 1) < 0.01


def test_no_bifurcation_is_film_deformation():
    r = screen_regime(V, 1000 * S)
    assert r.regime is Regime.FILM and math.isnan(r.onset_dVbar) and r.certainty == 1.0
    r = screen_regime(V, 1000 * S, bifurcation_beyond=0.9)
    assert r.certainty == pytest.approx(0.06 / 0.84) and r.uncertain
    # a mild drop, P(0.40) = 400 -> P(0.41) = 352, 12 % (below 15 %): film, certainty
    # (0.15 - 0.12)/0.15 = 0.2
    p = np.where(S <= 0.4 + 1e-12, 1000 * S, 342 + 1000 * (S - 0.4))
    r = screen_regime(V, p, end_margin=0.9)
    assert r.regime is Regime.FILM and r.M_DC == pytest.approx(0.12)
    assert r.certainty == pytest.approx(0.2)


def _stored(tmp_path, rows):
    """A store holding hand-made screen ('axisym') and 3D ('shell') results:
    rows = [(hbar, tbar, solver, status, regime, uncertain)]."""
    from shellgrip.sweep import SweepStore
    from shellgrip.sweep.definition import Case, SweepSettings, design_spec

    st = SweepStore(tmp_path / "s.sqlite")
    for h, t, solver, status, regime, unc in rows:
        c = Case(design_spec(h, t), SweepSettings(solver=solver))
        st.add_cases([c])
        res = {"key": c.key, "status": status, "error": None if status == "done" else "x",
               "metrics": {"regime": regime, "certainty": 0.1 if unc else 1.0,
                           "uncertain": int(bool(unc))} if status == "done" else {}}
        st.record_result(c.key, res, attempts=1)
    return st


def test_screen_agreement_counts_and_groups(tmp_path):
    from shellgrip.sweep.screen import screen_agreement

    st = _stored(tmp_path, [
        (0.02, 0.05, "axisym", "done", 1, False), (0.02, 0.05, "shell", "done", 1, None),
        (0.05, 0.05, "axisym", "done", 2, True), (0.05, 0.05, "shell", "done", 1, None),
        (0.08, 0.01, "axisym", "done", 3, False), (0.08, 0.01, "shell", "failed", None, None),
        (0.09, 0.02, "axisym", "done", 3, False),  # screened only: not compared
    ])
    a = screen_agreement(st, keys_random=[(0.02, 0.05), (0.08, 0.01)])
    st.close()
    assert (a["compared"], a["agree"], a["undetermined"]) == (2, 1, 1)
    assert a["fraction"] == 0.5
    assert a["confusion"] == {"destructive": {"destructive": 1},
                              "constructive": {"destructive": 1}}
    assert [(d["hbar"], d["screen"], d["shell"]) for d in a["disagreements"]] == \
        [(0.05, "constructive", "destructive")]
    g = a["groups"]
    assert (g["uncertain"]["compared"], g["uncertain"]["agree"]) == (1, 0)
    assert (g["certain"]["compared"], g["certain"]["agree"], g["certain"]["undetermined"]) \
        == (1, 1, 1)
    assert (g["random"]["compared"], g["random"]["agree"], g["random"]["drawn"]) == (1, 1, 2)
    # the map shows 3D's class for the uncertain (0.05, 0.05), so with it drawn the map
    # agrees on two of the three though the screen does on one
    (tmp_path / "again").mkdir()
    st = _stored(tmp_path / "again", [
        (0.02, 0.05, "axisym", "done", 1, False), (0.02, 0.05, "shell", "done", 2, None),
        (0.05, 0.05, "axisym", "done", 2, True), (0.05, 0.05, "shell", "done", 1, None),
        (0.08, 0.01, "axisym", "done", 3, False), (0.08, 0.01, "shell", "done", 3, None),
        (0.09, 0.02, "axisym", "done", 3, True), (0.09, 0.02, "shell", "failed", None, None),
    ])
    g = screen_agreement(st, keys_random=[(0.02, 0.05), (0.05, 0.05), (0.08, 0.01),
                                          (0.09, 0.02)])["groups"]
    st.close()
    assert (g["random"]["compared"], g["random"]["agree"]) == (3, 1)
    assert (g["random_map"]["compared"], g["random_map"]["agree"]) == (3, 2)
    # an uncertain design whose 3D run stopped has no class on the map either
    assert g["random"]["undetermined"] == g["random_map"]["undetermined"] == 1
    assert g["random_map"]["fraction"] == 2 / 3


def test_screen_check_cases_draw_is_seeded_and_includes_uncertain(tmp_path):
    from shellgrip.sweep.definition import SweepSettings, grid_sweep
    from shellgrip.sweep.screen import screen_check_cases

    defn = grid_sweep((0.01, 0.1), (0.01, 0.1), (4, 5), "lin", SweepSettings())
    rows = [{"key": c.key, "uncertain": int(i % 7 == 0)} for i, c in enumerate(defn.cases)]
    unc, drawn = screen_check_cases(defn, rows, 6, seed=3)
    assert [c.key for c in unc] == [r["key"] for r in rows if r["uncertain"]]
    assert len(drawn) == 6 and len({c.key for c in drawn}) == 6
    again = screen_check_cases(defn, list(reversed(rows)), 6, seed=3)[1]
    assert [c.key for c in again] == [c.key for c in drawn]  # order of rows irrelevant
    assert [c.key for c in screen_check_cases(defn, rows, 6, seed=4)[1]] != \
        [c.key for c in drawn]
    assert len(screen_check_cases(defn, rows, 99)[1]) == 20  # at most every design


def test_provisional_regime_of_a_stopped_3d_run():
    import json

    from shellgrip.sweep.screen import provisional_regime

    thr = {"dc": 0.15, "cf": 0.10, "dv_step": 0.01}
    part = {"M_DC": 0.3, "M_CF": 0.05, "dVbar_end": -0.5, "thresholds": thr}
    assert provisional_regime({"partial": part}) == (1, True, -0.5)  # a drop is final
    part.update(M_DC=0.05, M_CF=1.26)
    assert provisional_regime(json.dumps({"partial": part})) == (2, False, -0.5)
    part.update(M_CF=0.02)
    assert provisional_regime({"partial": part}) == (3, False, -0.5)
    # a run read at M_CF_max (the default since session 22) is read so when it stopped too
    part.update(M_CF_max=0.4, thresholds={**thr, "cf_at": "max"})
    assert provisional_regime({"partial": part}) == (2, False, -0.5)
    part.update(thresholds={**thr, "cf_at": "end"})
    assert provisional_regime({"partial": part}) == (3, False, -0.5)
    part.pop("M_CF_max")
    part.update(M_CF=float("nan"))
    assert provisional_regime({"partial": part}) is None
    assert provisional_regime({"traceback": "..."}) is None
    assert provisional_regime("not json") is None
    assert provisional_regime("null") is None and provisional_regime(None) is None


def test_screen_agreement_tallies_stopped_runs_provisionally(tmp_path):
    from shellgrip.sweep import SweepStore
    from shellgrip.sweep.definition import Case, SweepSettings, design_spec
    from shellgrip.sweep.screen import screen_agreement

    thr = {"dc": 0.15, "cf": 0.10, "dv_step": 0.01}
    with SweepStore(tmp_path / "s.sqlite") as st:
        for h, reg, part in ((0.05, 2, {"M_DC": 0.05, "M_CF": 1.2}),
                             (0.02, 2, {"M_DC": 0.4, "M_CF": 0.2})):
            a = Case(design_spec(h, 0.05), SweepSettings(solver="axisym"))
            b = Case(design_spec(h, 0.05), SweepSettings(solver="shell"))
            st.add_cases([a, b])
            st.record_result(a.key, {"key": a.key, "status": "done", "metrics": {
                "regime": reg, "certainty": 1.0, "uncertain": 0}}, attempts=1)
            st.record_result(b.key, {"key": b.key, "status": "failed", "error": "stopped",
                                     "details": {"partial": {**part, "dVbar_end": -0.7,
                                                             "thresholds": thr}}}, attempts=1)
        agr = screen_agreement(st)
    assert (agr["compared"], agr["undetermined"]) == (0, 2)
    p = agr["provisional"]
    assert (p["n"], p["agree"], p["final"]) == (2, 1, 1)
    by = {d["hbar"]: d for d in p["by_design"]}
    assert by[0.02]["shell"] == "destructive" and by[0.02]["final"]
    assert by[0.05]["shell"] == "constructive" and by[0.05]["agree"]


def test_map_marks_3d_results_and_stopped_3d_runs(tmp_path):
    from shellgrip.sweep.regime_map import plot_regime_map

    st = _stored(tmp_path, [
        (0.02, 0.05, "axisym", "done", 1, False), (0.02, 0.05, "shell", "done", 2, None),
        (0.05, 0.05, "axisym", "done", 2, True), (0.05, 0.05, "shell", "failed", None, None),
        (0.08, 0.01, "axisym", "done", 3, False),
    ])
    st.close()
    m = plot_regime_map(tmp_path / "s.sqlite", tmp_path / "map.png")
    assert (tmp_path / "map.png").stat().st_size > 10_000
    assert (m["shell_results"], m["shell_stopped"], m["designs"]) == (1, 1, 3)
    # the 3D result replaces the screen's class; the stopped run leaves the screen's
    assert m["regime_counts"] == {"destructive": 0, "constructive": 2, "film deformation": 1,
                                  "no result": 0}
    assert m["screen_agreement"]["compared"] == 1 and m["screen_agreement"]["agree"] == 0


def test_latest_3d_result_of_a_design_supersedes(tmp_path):
    # a design recomputed in 3D under newer case rules (another key): the map and the
    # agreement use the row that finished last
    import time

    from shellgrip.sweep import SweepStore
    from shellgrip.sweep.definition import Case, SweepSettings, design_spec
    from shellgrip.sweep.regime_map import map_points
    from shellgrip.sweep.screen import screen_agreement

    with SweepStore(tmp_path / "s.sqlite") as st:
        for settings, reg in ((SweepSettings(solver="axisym"), 3),
                              (SweepSettings(solver="shell", mesh=16), 1),
                              (SweepSettings(solver="shell", mesh=20), 3)):
            c = Case(design_spec(0.1, 0.025), settings)
            st.add_cases([c])
            st.record_result(c.key, {"key": c.key, "status": "done", "metrics": {
                "regime": reg, "certainty": 1.0, "uncertain": 0}}, attempts=1)
            time.sleep(0.01)
        (p,) = map_points(st)
        agr = screen_agreement(st)
    assert (p.solver, p.regime) == ("shell", 3)
    assert (agr["compared"], agr["agree"]) == (1, 1)
    # a later 3D rerun that stopped unclassified leaves the screen's class on the map
    with SweepStore(tmp_path / "s.sqlite") as st:
        c = Case(design_spec(0.1, 0.025), SweepSettings(solver="shell", mesh=24))
        st.add_cases([c])
        st.record_result(c.key, {"key": c.key, "status": "failed", "error": "stopped"},
                         attempts=1)
        (p,) = map_points(st)
        agr = screen_agreement(st)
    assert (p.solver, p.regime) == ("axisym", 3)
    assert (agr["compared"], agr["undetermined"]) == (0, 1)


def test_3d_mesh_too_coarse_for_the_screens_mode(tmp_path):
    # the screen's first bifurcation is n = 6 at hbar 0.03 and n = 2 at 0.04; N = 16 3D
    # meshes resolve waves up to n = 16 / 6, so the first 3D result is no check of the
    # screen (the map keeps the screen there, marked) and the second one is
    from shellgrip.sweep import SweepStore
    from shellgrip.sweep.definition import Case, SweepSettings, design_spec
    from shellgrip.sweep.regime_map import map_points, plot_regime_map
    from shellgrip.sweep.screen import resolves_screen_mode, screen_agreement

    with SweepStore(tmp_path / "s.sqlite") as st:
        for h, n in ((0.03, 6), (0.04, 2)):
            a = Case(design_spec(h, 0.05), SweepSettings(solver="axisym"))
            b = Case(design_spec(h, 0.05), SweepSettings(solver="shell"))
            st.add_cases([a, b])
            st.record_result(a.key, {"key": a.key, "status": "done", "metrics": {
                "regime": 1, "certainty": 0.5, "uncertain": 0},
                "details": {"first_bifurcation": {"n": n, "dVbar": -0.3}}}, attempts=1)
            st.record_result(b.key, {"key": b.key, "status": "done", "metrics": {
                "regime": 2}, "details": {"mesh": {"n_circ": 16}}}, attempts=1)
        rows = {(r["hbar"], r["solver"]): r for r in st.rows()}
        assert resolves_screen_mode(rows[(0.03, "axisym")], rows[(0.03, "shell")]) is False
        assert resolves_screen_mode(rows[(0.04, "axisym")], rows[(0.04, "shell")]) is True
        agr = screen_agreement(st)
        shown = {(p.hbar, p.solver) for p in map_points(st)}
    g = agr["groups"]
    assert (g["mode_resolved"]["compared"], g["mode_resolved"]["agree"]) == (1, 0)
    assert (g["mode_under_resolved"]["compared"], g["mode_under_resolved"]["agree"]) == (1, 0)
    assert {d["hbar"]: d["mode_resolved"] for d in agr["disagreements"]} == \
        {0.03: False, 0.04: True}
    assert shown == {(0.03, "axisym"), (0.04, "shell")}
    m = plot_regime_map(tmp_path / "s.sqlite", tmp_path / "map.png")
    assert m["shell_under_resolved"] == 1 and m["shell_results"] == 1
    assert m["regime_counts"]["destructive"] == 1 and m["regime_counts"]["constructive"] == 1


def test_resolving_mesh_gives_six_nodes_per_screened_wave():
    import inspect

    from shellgrip.cli.sweep import run_cmd
    from shellgrip.shell.gripper import GripperMesh
    from shellgrip.sweep.screen import DEFAULT_SHELL_MESH, MAX_RESOLVING_MESH, resolving_mesh

    assert DEFAULT_SHELL_MESH == GripperMesh().n_circ
    cli_default = inspect.signature(run_cmd).parameters["max_shell_mesh"].default.default
    assert cli_default == MAX_RESOLVING_MESH

    def row(n):
        return {"details": {"first_bifurcation": None if n is None else {"n": n}}}

    assert resolving_mesh(row(2), 16) == 16          # n = 2 needs 12 nodes
    assert resolving_mesh(row(2), None) is None      # the default mesh resolves it
    assert resolving_mesh(row(None), 16) == 16       # no bifurcation: nothing to resolve
    # n >= 3: at least 44 nodes (the mixed zone's snaps, MIN_HIGHER_MODE_MESH), else 6 n
    # rounded up to a multiple of 4
    for n in (3, 5, 6, 7):
        assert resolving_mesh(row(n), 16) == 44 and resolving_mesh(row(n), None) == 44
    assert resolving_mesh(row(8), 16) == 48
    assert resolving_mesh(row(5), 44) == 44 and resolving_mesh(row(3), 16, max_mesh=40) == 40
    assert resolving_mesh(row(9), 16) == 48          # capped: stays under-resolved
    assert resolving_mesh(row(17), 16, max_mesh=64) == 64
    assert resolving_mesh(row(17), 64) == 64         # never coarser than asked for
    with pytest.raises(ValueError, match="multiple of 4"):
        resolving_mesh(row(6), 16, max_mesh=42)


def test_screen_stage_sends_each_design_to_a_mesh_that_resolves_its_mode(tmp_path,
                                                                       monkeypatch):
    # four screened designs, first bifurcation n = 5 and n = 9 (uncertain), n = 8 and
    # n = 2 (drawn at random): the 3D stage asks for 44, 48 (capped), 48 and 16 equator
    # nodes (--shell-mesh 16) and runs the uncertain ones first, finest mesh first (longest
    # first: the map's wall time), then the random ones coarsest mesh first (most designs
    # done when stopped part way); with resolve_mode off all get 16
    import shellgrip.sweep.executors as ex
    from shellgrip.cli.sweep import run_screen_stage
    from shellgrip.sweep import SweepStore
    from shellgrip.sweep.definition import Case, SweepDefinition, SweepSettings, design_spec

    cases = [Case(design_spec(h, 0.05), SweepSettings(solver="axisym"))
             for h in (0.02, 0.03, 0.06, 0.04)]
    with SweepStore(tmp_path / "s.sqlite") as st:
        st.add_cases(cases)
        for c, n, unc in zip(cases, (8, 5, 2, 9), (0, 1, 0, 1), strict=True):
            st.record_result(c.key, {"key": c.key, "status": "done", "metrics": {
                "regime": 2, "certainty": 0.1 if unc else 0.9, "uncertain": unc},
                "details": {"first_bifurcation": {"n": n, "dVbar": -0.3}}}, attempts=1)
    sent = []

    class Rep:
        computed, failed, unavailable = 0, 0, 0

    sent_cases = []

    def fake_run_sweep(defn, store, **kw):
        sent.append([(c.hbar, c.settings.mesh) for c in defn.cases])
        sent_cases.append(defn.cases)
        assert all(c.settings.solver == "shell" for c in defn.cases)
        return Rep()

    monkeypatch.setattr(ex, "run_sweep", fake_run_sweep)
    defn = SweepDefinition(tuple(cases), "list")
    info = run_screen_stage(defn, tmp_path / "s.sqlite", shell_mesh=16, check_random=4)
    assert sent[-1] == [(0.04, 48), (0.03, 44), (0.06, 16), (0.02, 48)]
    assert info["meshes"] == {"16": 1, "44": 1, "48": 2}
    assert info["sent_to_3d"] == 4
    # nothing recorded in 3D (the run is faked): 0 of 0
    assert "random check the screen agrees on 0 of 0, the map on 0 of 0" in info["message"]
    run_screen_stage(defn, tmp_path / "s.sqlite", shell_mesh=16, check_random=4,
                     resolve_mode=False)
    assert sorted(sent[-1][:2]) == [(0.03, 16), (0.04, 16)]
    assert sorted(sent[-1][2:]) == [(0.02, 16), (0.06, 16)]
    with pytest.raises(ValueError, match="max_shell_mesh"):
        run_screen_stage(defn, tmp_path / "s.sqlite", max_shell_mesh=30)
    # the 3D cases read at M_CF_max by default and say so in their options; "end" adds
    # nothing, so its keys are those of stores made before session 22
    assert all(c.settings.options == {"cf_at": "max"} for c in sent_cases[-1])
    run_screen_stage(defn, tmp_path / "s.sqlite", shell_mesh=16, check_random=4,
                     cf_at="end")
    assert all(c.settings.options == {} for c in sent_cases[-1])
