"""`shellgrip sweep run/status/map/export` and the regime map (test case function)."""

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from shellgrip.cli import app
from shellgrip.sweep import SweepStore
from shellgrip.sweep.regime_map import boundary_summary, map_points

runner = CliRunner()


def _run(args):
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


@pytest.fixture(scope="module")
def ring_store(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    cfg = d / "sweep.toml"
    cfg.write_text('[grid]\nhbar = "0.01:0.1"\ntbar = "0.01:0.09"\nshape = "4x5"\n'
                   '[settings]\nsolver = "sweep_testcases:ring_case"\n')
    store = d / "s.sqlite"
    out = _run(["sweep", "run", "--config", str(cfg), "--store", str(store), "--workers", "2",
                "--json"])
    assert out["computed"] == 20 and out["total"] == 20 and not out["interrupted"]
    return store


def test_run_resume_and_status(ring_store):
    out = _run(["sweep", "run", "--store", str(ring_store), "--resume", "--json"])
    assert out["computed"] == 0 and out["skipped"] == 20
    st = _run(["sweep", "status", str(ring_store), "--json"])
    assert st["counts"]["status"]["done"] == 20
    t = st["timings"]["sweep_testcases:ring_case"]
    assert t["n"] == 20 and 0 <= t["min_s"] <= t["median_s"] <= t["max_s"]


def test_map_counts_and_boundaries(ring_store, tmp_path):
    png = tmp_path / "map.png"
    res = _run(["sweep", "map", str(ring_store), "--out", str(png), "--json"])
    assert png.stat().st_size > 10_000
    with SweepStore(ring_store, readonly=True) as st:
        reg = st.counts()["regime"]["sweep_testcases:ring_case"]
        pts = map_points(st)
    assert {k: v for k, v in res["regime_counts"].items() if v} == reg
    assert set(res["examples"]) == {"destructive", "constructive", "film deformation"}
    # fixture rules: tbar > 2 hbar destructive, tbar > hbar/2 constructive, else film.
    # At tbar = 0.03 over hbar = 0.01, 0.04, 0.07, 0.1: 1, 2, 3, 3 -> changes half-way,
    # at hbar = 0.025 (destructive -> constructive) and 0.055 (constructive -> film).
    row = next(r for r in boundary_summary(pts)["by_tbar"] if r["tbar"] == pytest.approx(0.03))
    assert [(c["hbar"], c["from"], c["to"]) for c in row["changes"]] == [
        (pytest.approx(0.025), "destructive", "constructive"),
        (pytest.approx(0.055), "constructive", "film deformation")]
    assert row["constructive_hbar"] == [0.04, 0.04]
    res = _run(["sweep", "map", str(ring_store), "--out", str(tmp_path / "log.png"), "--log",
                "--star", "0.05,0.05", "--json"])
    assert Path(res["map"]).exists()


def test_map_of_a_store_copied_without_its_curves(ring_store, tmp_path):
    # the store file alone (its sweep_curves folder left behind): the map is still drawn,
    # without example curves, and the unreadable files are listed
    import shutil

    lone = tmp_path / "lone.sqlite"
    shutil.copy(ring_store, lone)
    res = _run(["sweep", "map", str(lone), "--out", str(tmp_path / "m.png"), "--json"])
    assert (tmp_path / "m.png").stat().st_size > 10_000
    assert res["examples"] == {}
    assert len(res["missing_curves"]) == 20
    assert res["designs"] == 20


def test_export_csv_and_parquet_message(ring_store, tmp_path):
    out = _run(["sweep", "export", str(ring_store), "--csv", str(tmp_path / "a.csv"), "--json"])
    assert out["rows"] == 20
    assert len((tmp_path / "a.csv").read_text().splitlines()) == 21
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        res = runner.invoke(app, ["sweep", "export", str(ring_store), "--parquet",
                                  str(tmp_path / "a.parquet")])
        assert res.exit_code == 2 and "pyarrow" in res.output


def test_shell_solver_unavailable_is_recorded_not_faked(tmp_path, monkeypatch):
    # an installation without the 3D deflation: importing it fails
    import sys

    from shellgrip.sweep.cases import run_case, shell_available
    from shellgrip.sweep.definition import Case, SweepSettings, design_spec

    monkeypatch.setitem(sys.modules, "shellgrip.analysis.deflate3d", None)
    ok, reason = shell_available()
    assert not ok and "deflate3d" in reason
    case = Case(design_spec(0.05, 0.04), SweepSettings(solver="shell"))
    res = run_case(case.payload())
    assert res["status"] == "unavailable" and "not available" in res["error"]
    with SweepStore(tmp_path / "s.sqlite") as st:
        st.add_cases([case])
        st.record_result(case.key, res, attempts=1)
        row = st.rows()[0]
    assert row["status"] == "unavailable" and row["regime"] is None
    assert row["curve_path"] is None and row["M_CF"] is None


def test_bad_flags_give_clean_errors(tmp_path):
    res = runner.invoke(app, ["sweep", "run", "--grid", "4by5", "--store",
                              str(tmp_path / "x.sqlite")])
    assert res.exit_code == 2 and "NHxNT" in res.output
    res = runner.invoke(app, ["sweep", "status", str(tmp_path / "missing.sqlite")])
    assert res.exit_code == 2 and "does not exist" in res.output
    res = runner.invoke(app, ["sweep", "run", "--design", "0.05", "--store",
                              str(tmp_path / "x.sqlite")])
    assert res.exit_code == 2 and "HBAR,TBAR" in res.output
    res = runner.invoke(app, ["sweep", "run", "--design", "0.05,0.04", "--screen",
                              "--shell-mesh", "10", "--store", str(tmp_path / "x.sqlite")])
    assert res.exit_code == 2 and "multiple of 4" in res.output
    res = runner.invoke(app, ["sweep", "run", "--design", "0.05,0.04", "--cf-at", "mid",
                              "--store", str(tmp_path / "x.sqlite")])
    assert res.exit_code == 2 and "end or max" in res.output
    # the axisymmetric cases have no ovalisation to read
    res = runner.invoke(app, ["sweep", "run", "--design", "0.05,0.04", "--cf-at", "max",
                              "--store", str(tmp_path / "x.sqlite")])
    assert res.exit_code == 2 and "only for 3D cases" in res.output
    assert not (tmp_path / "x.sqlite").exists()  # refused before any case ran


def test_3d_sweeps_read_at_m_cf_max_unless_told_end(tmp_path):
    from shellgrip.cli.sweep import build_definition, stored_cf_at
    from shellgrip.sweep import SweepStore

    kw = dict(config=None, grid=None, hbar=None, tbar=None, spacing=None,
              designs=["0.05,0.04"], solver="shell", mesh=16, to=None, dv_step=None,
              dc_threshold=None, cf_threshold=None, uncertain_margin=None)
    top, end = build_definition(**kw), build_definition(**kw, cf_at="end")
    assert top.cases[0].settings.options == {"cf_at": "max"}
    # "end" adds nothing: the keys of every store made before "max" became the default
    assert end.cases[0].settings.options == {}
    assert end.cases[0].key != top.cases[0].key  # a different case, stored beside
    # a store's own 3D rows decide when no flag is given; the flag, then the file, win
    assert build_definition(**kw, cf_at_fallback="end").cases[0].key == end.cases[0].key
    assert build_definition(**kw, cf_at="max", cf_at_fallback="end").cases[0].key == \
        top.cases[0].key
    toml = tmp_path / "s.toml"
    toml.write_text('designs = [[0.05, 0.04]]\n[settings]\noptions = {cf_at = "end"}\n')
    assert build_definition(**{**kw, "designs": None, "config": toml}).cases[0].key == \
        end.cases[0].key
    assert stored_cf_at(tmp_path / "none.sqlite") is None
    with SweepStore(tmp_path / "old.sqlite") as st:
        st.add_cases(end.cases)
    assert stored_cf_at(tmp_path / "old.sqlite") == "end"
    with SweepStore(tmp_path / "old.sqlite") as st:
        st.add_cases(top.cases)
    assert stored_cf_at(tmp_path / "old.sqlite") is None  # mixed: no single reading

def test_stop_when_decided_is_a_3d_option_with_keys_of_its_own(tmp_path):
    from shellgrip.cli.sweep import build_definition, stored_shell_option
    from shellgrip.sweep import SweepStore

    kw = dict(config=None, grid=None, hbar=None, tbar=None, spacing=None,
              designs=["0.05,0.04"], solver="shell", mesh=16, to=None, dv_step=None,
              dc_threshold=None, cf_threshold=None, uncertain_margin=None)
    full, short = build_definition(**kw), build_definition(**kw, stop_when_decided=True)
    # off adds nothing: the keys of every case made before the option
    assert full.cases[0].settings.options == {"cf_at": "max"}
    assert short.cases[0].settings.options == {"cf_at": "max", "stop_when_decided": True}
    assert short.cases[0].key != full.cases[0].key
    assert build_definition(**kw, stop_when_decided=False).cases[0].key == full.cases[0].key
    toml = tmp_path / "s.toml"
    toml.write_text('designs = [[0.05, 0.04]]\n[settings]\noptions = {stop_when_decided = '
                    'true}\n')
    cfg = {**kw, "designs": None, "config": toml}
    assert build_definition(**cfg).cases[0].key == short.cases[0].key  # the file's
    assert build_definition(**cfg, stop_when_decided=False).cases[0].key == full.cases[0].key
    with pytest.raises(ValueError, match="only for 3D"):
        build_definition(**{**kw, "solver": "axisym"}, stop_when_decided=True)
    # a store's own 3D rows decide when no flag is given (cli: run_cmd)
    path = tmp_path / "s.sqlite"
    assert stored_shell_option(path, "stop_when_decided", False) is None
    with SweepStore(path) as st:
        st.add_cases(short.cases)
    assert stored_shell_option(path, "stop_when_decided", False) is True
    with SweepStore(path) as st:
        st.add_cases(full.cases)
    assert stored_shell_option(path, "stop_when_decided", False) is None  # mixed


def test_3d_cases_naming_no_cf_at_read_at_the_end(monkeypatch):
    # the rows of stores made before session 22 have no cf_at in their options and were
    # classified at the end of the stroke; the case function keeps that meaning
    import shellgrip.analysis.deflate3d as d3
    from shellgrip.sweep.cases import shell_case
    from shellgrip.sweep.definition import SweepSettings, design_from_spec, design_spec

    seen = []

    class Seen(Exception):
        pass

    def fake(design, opts, **kw):
        seen.append(opts.cf_at)
        raise Seen

    monkeypatch.setattr(d3, "deflate3d", fake)
    design = design_from_spec(design_spec(0.05, 0.04))
    for options in ({}, {"cf_at": "max"}, {"cf_at": "end"}):
        with pytest.raises(Seen):
            shell_case(design, SweepSettings(solver="shell", mesh=16, options=options))
    assert seen == ["end", "max", "end"]
    assert d3.Deflate3DOptions().cf_at == "max"  # the library's own default


def test_help_keeps_bracketed_defaults():
    # Rich markup would read "[default 16x20]" and "shellgrip[cluster]" as style tags
    # and drop them from the help (it did, until the app set rich_markup_mode=None)
    out = runner.invoke(app, ["sweep", "run", "--help"], terminal_width=200)
    assert out.exit_code == 0
    assert "[default 16x20]" in out.output
    assert "shellgrip[cluster]" in out.output
