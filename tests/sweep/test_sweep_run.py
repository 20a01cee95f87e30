"""Running sweeps: local processes, Dask, failures, SIGKILL / SIGTERM and resume.

The case function is tests/sweep/sweep_testcases.py:ring_case (closed-form, cheap), so
these tests exercise the infrastructure; tests/sweep/test_sweep_axisym.py runs the real
axisymmetric solver end to end.
"""

import json
import os
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from shellgrip.sweep import SweepSettings, SweepStore, grid_sweep, list_sweep, run_sweep

HERE = Path(__file__).parent
SOLVER = "sweep_testcases:ring_case"


def _table(path):
    with SweepStore(path, readonly=True) as st:
        return {r["key"]: dict(r) for r in st.rows()}


def test_local_sweep_with_failures_and_rerun(tmp_path):
    log = tmp_path / "calls.log"
    s = SweepSettings(solver=SOLVER, options={"log": str(log), "fail_tbar": 0.03})
    designs = [(0.05, 0.01), (0.02, 0.06), (-0.01, 0.04), (0.05, 0.03), (0.08, 0.05)]
    defn = list_sweep(designs, s)
    rep = run_sweep(defn, tmp_path / "s.sqlite", workers=2)
    assert (rep.computed, rep.failed, rep.retried, rep.interrupted) == (3, 2, 2, False)
    rows = _table(tmp_path / "s.sqlite")
    bad = {(r["hbar"], r["tbar"]): r for r in rows.values() if r["status"] == "failed"}
    assert "hbar must be a finite number > 0" in bad[(-0.01, 0.04)]["error"]
    assert "deliberate failure for tbar=0.03" in bad[(0.05, 0.03)]["error"]
    assert all(r["attempts"] == 2 for r in bad.values())
    done = [r for r in rows.values() if r["status"] == "done"]
    assert all(r["curve_path"] and (tmp_path / r["curve_path"]).exists() for r in done)
    # regimes from the test fixture's rules: tbar > 2 hbar snaps, tbar > hbar/2 ovalises
    reg = {(r["hbar"], r["tbar"]): r["regime"] for r in done}
    assert reg == {(0.05, 0.01): 3, (0.02, 0.06): 1, (0.08, 0.05): 2}
    n_calls = len(log.read_text().splitlines())
    # 3 good cases once, the deliberate failure twice (one retry); the invalid design
    # fails while the design is built, before the case function runs
    assert n_calls == 3 + 2
    # a rerun computes nothing (failed cases are kept) ...
    rep2 = run_sweep(defn, tmp_path / "s.sqlite", workers=2)
    assert rep2.skipped == 5 and rep2.computed == 0
    assert len(log.read_text().splitlines()) == n_calls


def test_deterministic_stop_is_not_retried(tmp_path):
    # CaseStopped (a solver stop that a rerun meets again) is recorded at once, with what
    # the run computed so far; an ordinary exception still gets its retry
    log = tmp_path / "calls.log"
    s = SweepSettings(solver=SOLVER, options={"log": str(log), "stop_tbar": 0.03,
                                              "fail_tbar": 0.05})
    rep = run_sweep(list_sweep([(0.05, 0.01), (0.05, 0.03), (0.05, 0.05)], s),
                    tmp_path / "s.sqlite", workers=1)
    assert (rep.computed, rep.failed, rep.retried) == (1, 2, 1)
    rows = {r["tbar"]: r for r in _table(tmp_path / "s.sqlite").values()}
    assert rows[0.03]["attempts"] == 1 and rows[0.05]["attempts"] == 2
    assert "CaseStopped: stopped at dVbar = -0.5" in rows[0.03]["error"]
    assert json.loads(rows[0.03]["details"]) == {"partial": {"dVbar_end": -0.5}}
    calls = [line.split()[1] for line in log.read_text().splitlines()]
    assert sorted(calls) == ["0.01", "0.03", "0.05", "0.05"]


def test_worker_crash_is_retried_then_recorded(tmp_path):
    s = SweepSettings(solver=SOLVER, options={"crash_tbar": 0.04})
    defn = list_sweep([(0.05, 0.02), (0.05, 0.04), (0.05, 0.06)], s)
    rep = run_sweep(defn, tmp_path / "s.sqlite", workers=1)
    rows = _table(tmp_path / "s.sqlite")
    st = {r["tbar"]: r for r in rows.values()}
    assert st[0.04]["status"] == "failed" and "worker lost" in st[0.04]["error"]
    assert st[0.02]["status"] == "done" and st[0.06]["status"] == "done"
    assert rep.failed == 1 and rep.computed == 2


def test_dask_local_cluster_agrees_with_process_pool(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    s = SweepSettings(solver=SOLVER)
    defn = grid_sweep((0.01, 0.09), (0.01, 0.09), (3, 3), "lin", s)
    run_sweep(defn, tmp_path / "local.sqlite", workers=2)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        rep = run_sweep(defn, tmp_path / "dask.sqlite", client=client)
    assert rep.executor == "dask" and rep.computed == 9
    a, b = _table(tmp_path / "local.sqlite"), _table(tmp_path / "dask.sqlite")
    assert a.keys() == b.keys()
    for k in a:
        for col in ("status", "regime", "M_DC", "M_CF", "onset_dVbar", "onset_method"):
            assert a[k][col] == b[k][col], (k, col)


_SCRIPT = """
import sys
sys.path.insert(0, {here!r})
from shellgrip.sweep import SweepSettings, grid_sweep, run_sweep
s = SweepSettings(solver={solver!r}, options={{"log": {log!r}, "sleep": 0.3}})
rep = run_sweep(grid_sweep((0.01, 0.09), (0.01, 0.09), (3, 4), "lin", s), {store!r},
                workers=1)
print("INTERRUPTED" if rep.interrupted else "FINISHED", rep.computed, flush=True)
"""


def _start(tmp_path, log):
    code = _SCRIPT.format(here=str(HERE), solver=SOLVER, log=str(log),
                          store=str(tmp_path / "s.sqlite"))
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def _n_done(path):
    try:
        con = sqlite3.connect(path, timeout=5)
        k = con.execute("SELECT COUNT(*) FROM cases WHERE status='done'").fetchone()[0]
        con.close()
        return k
    except sqlite3.OperationalError:  # not created yet
        return 0


def _wait_done(path, n, proc, timeout=90):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if path.exists() and _n_done(path) >= n:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError("sweep did not progress")


def _done_designs(path):
    with SweepStore(path, readonly=True) as st:
        return {(r["hbar"], r["tbar"]) for r in st.rows(status="done")}


def _calls(log, start=0):
    lines = log.read_text().splitlines()[start:]
    return [(float(a), float(b)) for a, b, _ in (line.split() for line in lines)]


def _grid(log):
    s = SweepSettings(solver=SOLVER, options={"log": str(log), "sleep": 0.3})
    return grid_sweep((0.01, 0.09), (0.01, 0.09), (3, 4), "lin", s)


def test_sigkill_then_resume(tmp_path):
    """SIGKILL of the sweep process and its workers mid-run: at most the cases in flight
    are lost; the rerun computes each missing case once and nothing committed again."""
    log, store = tmp_path / "calls.log", tmp_path / "s.sqlite"
    proc = _start(tmp_path, log)
    _wait_done(store, 3, proc)
    os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its workers, at once
    proc.communicate(timeout=30)
    before = _done_designs(store)
    assert 3 <= len(before) < 12
    with SweepStore(store, readonly=True) as st:  # the store is readable and consistent
        assert st.counts()["status"]["done"] == len(before)
    n_log = len(log.read_text().splitlines())
    # rerun (here, in-process: the same sweep definition and store)
    rep = run_sweep(_grid(log), store, workers=1)
    assert rep.skipped == len(before) and rep.computed == 12 - len(before)
    rows = _table(store)
    assert len(rows) == 12 and all(r["status"] == "done" for r in rows.values())
    rerun = _calls(log, n_log)
    assert not set(rerun) & before  # nothing committed before the kill was computed again
    assert len(rerun) == len(set(rerun)) == 12 - len(before)
    assert set(rerun) | before == {(r["hbar"], r["tbar"]) for r in rows.values()}


def test_sigterm_stops_cleanly_then_resume(tmp_path):
    log, store = tmp_path / "calls.log", tmp_path / "s.sqlite"

    def stop_after_two():
        t0 = time.time()
        while time.time() - t0 < 60 and not (store.exists() and _n_done(store) >= 2):
            time.sleep(0.05)
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=stop_after_two, daemon=True).start()
    rep = run_sweep(_grid(log), store, workers=1)
    assert rep.interrupted and 2 <= rep.computed < 12
    with SweepStore(store, readonly=True) as st:
        assert st.counts()["status"]["running"] == 0  # in-flight rows went back to pending
        assert st.counts()["status"]["done"] == rep.computed
        assert st.get_meta("owner") is None
    before = _done_designs(store)
    n_log = len(log.read_text().splitlines())
    rep = run_sweep(_grid(log), store, workers=1)
    assert not rep.interrupted and rep.computed == 12 - len(before)
    assert not set(_calls(log, n_log)) & before
