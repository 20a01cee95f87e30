"""Sweep definitions, case keys and the SQLite store."""

import json
import sqlite3

import numpy as np
import pytest

from shellgrip.design import DesignError, GripperDesign
from shellgrip.sweep.definition import (
    Case,
    SweepSettings,
    axis_values,
    case_key,
    design_from_spec,
    design_spec,
    grid_sweep,
    list_sweep,
    load_toml,
    parse_grid,
    parse_range,
)
from shellgrip.sweep.store import StoreBusy, SweepStore


def test_case_key_is_stable_and_sensitive():
    d = design_spec(0.05, 0.04)
    s = SweepSettings()
    k = case_key(d, s)
    assert len(k) == 64 and k == case_key(dict(reversed(list(d.items()))), SweepSettings())
    assert k != case_key(d, s.replace(dc_threshold=0.2))
    assert k != case_key(design_spec(0.05, 0.0400001), s)
    # value from a linspace and the same number typed by hand give the same key
    assert case_key(design_spec(np.linspace(0.005, 0.1, 20)[3], 0.04), s) == case_key(
        design_spec(0.02, 0.04), s)


def test_design_spec_round_trip():
    d = design_from_spec(design_spec(0.052, 0.048))
    ref = GripperDesign()
    assert d.h == pytest.approx(ref.h) and d.t == pytest.approx(ref.t)
    assert d.shell == ref.shell and d.film == ref.film
    with pytest.raises(DesignError, match="hbar"):
        design_from_spec(design_spec(-0.01, 0.05))


def test_grid_and_spacing():
    g = grid_sweep(shape=(16, 20))
    assert len(g.cases) == 320 and len({c.key for c in g.cases}) == 320
    assert g.grid["hbar"][0] == 0.005 and g.grid["hbar"][-1] == 0.1
    lg = axis_values(0.005, 0.1, 3, "log")
    assert lg[1] == pytest.approx(np.sqrt(0.005 * 0.1))
    with pytest.raises(ValueError, match="spacing"):
        axis_values(0.005, 0.1, 3, "cubic")
    assert parse_grid("16x20") == (16, 20)
    assert parse_range("0.005:0.1") == (0.005, 0.1)
    with pytest.raises(ValueError, match="NHxNT"):
        parse_grid("16by20")
    with pytest.raises(ValueError, match="LO:HI"):
        parse_range("0.1")


def test_settings_validation():
    with pytest.raises(ValueError, match="solver"):
        SweepSettings(solver="fem3000")
    with pytest.raises(ValueError, match="unknown sweep setting"):
        SweepSettings.from_dict({"solvr": "axisym"})
    with pytest.raises(ValueError, match="to"):
        SweepSettings(to=1.5)


def test_load_toml(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('[grid]\nhbar = [0.01, 0.1]\ntbar = "0.02:0.08"\nshape = [3, 4]\n'
                 'spacing = "log"\n[settings]\nsolver = "axisym"\ncf_threshold = 0.12\n')
    d = load_toml(p)
    assert d["grid"] == {"hbar": "0.01:0.1", "tbar": "0.02:0.08", "shape": "3x4",
                         "spacing": "log"}
    assert d["settings"]["cf_threshold"] == 0.12
    p.write_text("designs = [[0.05, 0.04], {hbar = 0.02, tbar = 0.06}]\n")
    defn = list_sweep(load_toml(p)["designs"])
    assert [(c.hbar, c.tbar) for c in defn.cases] == [(0.05, 0.04), (0.02, 0.06)]
    p.write_text("[gird]\n")
    with pytest.raises(ValueError, match="unknown section"):
        load_toml(p)
    p.write_text("[grid\n")
    with pytest.raises(ValueError, match="s.toml"):
        load_toml(p)


def _done(key):
    return {"key": key, "status": "done", "elapsed_s": 0.5, "worker": "w:1",
            "metrics": {"regime": 2, "regime_name": "constructive", "M_DC": 0.01,
                        "M_CF": 0.2, "onset_dVbar": -0.3, "onset_P_Pa": float("nan"),
                        "onset_method": "slope_change", "certainty": 0.5, "uncertain": 0},
            "curve": {"dVbar": [0.0, -0.01], "P_Pa": [0.0, 12.5], "P_norm": [0, 0.1]},
            "details": {"stability_lost_dVbar": float("nan"), "n": np.int64(2),
                        "partial": {"P_max_Pa": float("inf")}}}


def test_store_counts_regimes_by_name(tmp_path):
    # a 3D row's regime_name says where it was classified or why it ended; the counts
    # have one entry per regime all the same
    cases = list_sweep([(0.05, 0.04), (0.02, 0.06), (0.03, 0.03)]).cases
    names = ("constructive", "constructive (cavity closed at dVbar -0.821: ...)",
             "film deformation")
    with SweepStore(tmp_path / "s.sqlite") as st:
        st.add_cases(cases)
        for c, name, regime in zip(cases, names, (2, 2, 3), strict=True):
            res = _done(c.key)
            res["metrics"] = {**res["metrics"], "regime": regime, "regime_name": name}
            st.record_result(c.key, res, attempts=1)
        assert st.counts()["regime"] == {"axisym": {"constructive": 2, "film deformation": 1}}


def test_store_rows_curves_export(tmp_path):
    cases = list_sweep([(0.05, 0.04), (0.02, 0.06), (0.05, 0.04)]).cases
    with SweepStore(tmp_path / "s.sqlite") as st:
        assert st.add_cases(cases) == 2  # the duplicate design is one case
        assert st.add_cases(cases) == 0
        st.record_result(cases[0].key, _done(cases[0].key), attempts=1)
        st.record_result(cases[1].key, {"key": cases[1].key, "status": "failed",
                                        "error": "DesignError: bad"}, attempts=2)
        assert st.counts()["status"]["done"] == 1 and st.counts()["status"]["failed"] == 1
        row = st.rows(status="done")[0]
        assert row["onset_P_Pa"] is None  # NaN stored as NULL
        # details are strict JSON (SQLite's json_extract, jq): NaN / inf become null
        con = sqlite3.connect(tmp_path / "s.sqlite")
        assert con.execute("SELECT json_extract(details, '$.n') FROM cases WHERE "
                           "status = 'done'").fetchone()[0] == 2
        con.close()
        d = json.loads(row["details"], parse_constant=lambda c: pytest.fail(c))
        assert d == {"stability_lost_dVbar": None, "n": 2, "partial": {"P_max_Pa": None}}
        np.testing.assert_array_equal(st.read_curve(row)["P_Pa"], [0.0, 12.5])
        assert st.rows(status="failed")[0]["error"] == "DesignError: bad"
        n = st.export_csv(tmp_path / "out.csv")
        assert n == 2
        assert (tmp_path / "out.csv").read_text().splitlines()[0].startswith("key,hbar,tbar")
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            with pytest.raises(ValueError, match="pyarrow"):
                st.export_parquet(tmp_path / "out.parquet")
    # journal mode is WAL, and a reader sees the committed rows
    con = sqlite3.connect(tmp_path / "s.sqlite")
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert con.execute("SELECT COUNT(*) FROM cases").fetchone()[0] == 2
    with SweepStore(tmp_path / "s.sqlite", readonly=True) as ro:
        assert json.loads(ro.rows(status="done")[0]["design"])["hbar"] == 0.05


def test_store_owner_lock_and_running_reset(tmp_path):
    import subprocess
    import sys

    cases = list_sweep([(0.05, 0.04)]).cases
    path = tmp_path / "s.sqlite"
    with SweepStore(path) as st:
        st.add_cases(cases)
        st.mark_running(cases[0].key, 1)
    # a live other process owns the store -> busy; a dead owner is taken over
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        with SweepStore(path) as st:
            st.set_meta("owner", {"pid": child.pid, "host": __import__("socket").gethostname()})
        with SweepStore(path) as st, pytest.raises(StoreBusy, match=str(child.pid)):
            st.acquire()
    finally:
        child.kill()
        child.wait()
    with SweepStore(path) as st:
        st.acquire()
        assert st.status_of([cases[0].key]) == {cases[0].key: "pending"}


def test_store_rejects_foreign_file(tmp_path):
    p = tmp_path / "x.sqlite"
    p.write_text("not a database at all" * 20)
    with pytest.raises(ValueError, match="not a shellgrip sweep store"):
        SweepStore(p)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        SweepStore(tmp_path / "missing.sqlite", readonly=True)


def test_case_payload_is_plain_data():
    c = Case(design_spec(0.05, 0.04), SweepSettings())
    assert json.loads(json.dumps(c.payload()))["key"] == c.key
