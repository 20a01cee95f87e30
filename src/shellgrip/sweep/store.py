"""The sweep store: one SQLite file (stdlib sqlite3, WAL mode), one row per case.

A row holds the case's key, design and settings (JSON), its status, the regime metrics,
timings, the error of a failed case and the path of its curve file.  Each result is
committed as its case finishes, so a killed sweep loses at most the cases in flight;
rerunning computes only the keys that are not ``done`` (or ``failed``, unless asked).

Only the process running a sweep writes (workers return results to it); readers such as
``shellgrip sweep status`` may open the file at any time (WAL allows it).  A store held by a
live sweep on this host refuses a second writer (:class:`StoreBusy`).

Statuses: ``pending`` (registered, not started), ``running`` (submitted; reset to pending
when a sweep starts or stops, because nobody is computing it then), ``done``, ``failed``
(two attempts raised; ``error`` has the message), ``unavailable`` (the solver it names does
not exist in this installation; computed again on a later run).

Curve files: ``<store stem>_curves/<key>.csv`` next to the store, written before the row
is committed (an orphan file after a kill is overwritten on rerun).
"""

from __future__ import annotations

import csv
import json
import math
import os
import socket
import sqlite3
import time
from pathlib import Path

from shellgrip.jsonable import to_jsonable

SCHEMA_VERSION = 1

STATUSES = ("pending", "running", "done", "failed", "unavailable")

#: result columns written for a finished case (see :func:`shellgrip.sweep.cases.run_case`)
METRIC_COLUMNS = (
    "regime", "regime_name", "M_DC", "M_CF", "onset_dVbar", "onset_P_Pa", "onset_method",
    "certainty", "uncertain",
)

_SCHEMA = f"""
CREATE TABLE IF NOT EXISTS meta (name TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS cases (
    key TEXT PRIMARY KEY,
    hbar REAL,
    tbar REAL,
    solver TEXT NOT NULL,
    design TEXT NOT NULL,
    settings TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ({", ".join(repr(s) for s in STATUSES)})),
    regime INTEGER,
    regime_name TEXT,
    M_DC REAL,
    M_CF REAL,
    onset_dVbar REAL,
    onset_P_Pa REAL,
    onset_method TEXT,
    certainty REAL,
    uncertain INTEGER,
    details TEXT,
    attempts INTEGER NOT NULL DEFAULT 0,
    error TEXT,
    submitted_at REAL,
    finished_at REAL,
    elapsed_s REAL,
    worker TEXT,
    curve_path TEXT,
    created_at REAL NOT NULL
);
CREATE INDEX IF NOT EXISTS cases_status ON cases (status);
CREATE INDEX IF NOT EXISTS cases_design ON cases (hbar, tbar);
"""


class StoreBusy(RuntimeError):
    """Another live process on this host is running a sweep on this store."""


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _clean(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


class SweepStore:
    """A sweep's SQLite store (open with :meth:`open`; a context manager).

    Args:
        path: the .sqlite file (created with its parent folder if missing).
        readonly: open without creating or writing (for status/map/export).
    """

    def __init__(self, path, readonly: bool = False):
        self.path = Path(path)
        self.readonly = readonly
        if readonly:
            if not self.path.exists():
                raise FileNotFoundError(f"sweep store {self.path} does not exist "
                                        f"(run `shellgrip sweep run --store {self.path}` first)")
            self.con = sqlite3.connect(f"file:{self.path}?mode=ro", uri=True, timeout=30)
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.con = sqlite3.connect(self.path, timeout=30)
            try:
                self.con.execute("PRAGMA journal_mode=WAL")
                self.con.execute("PRAGMA synchronous=FULL")
                self.con.executescript(_SCHEMA)
                self.con.execute("INSERT OR IGNORE INTO meta VALUES ('schema_version', ?)",
                                 (str(SCHEMA_VERSION),))
                self.con.commit()
            except sqlite3.DatabaseError as exc:
                self.con.close()
                raise ValueError(f"{self.path} is not a shellgrip sweep store: {exc}") from None
        self.con.row_factory = sqlite3.Row
        try:
            v = self.con.execute("SELECT value FROM meta WHERE name='schema_version'").fetchone()
        except sqlite3.DatabaseError as exc:
            raise ValueError(f"{self.path} is not a shellgrip sweep store: {exc}") from None
        if v is None or int(v[0]) != SCHEMA_VERSION:
            raise ValueError(f"{self.path}: unsupported sweep store schema {v and v[0]!r} "
                             f"(this shellgrip writes version {SCHEMA_VERSION})")
        self._locked = False

    @classmethod
    def open(cls, path, readonly: bool = False) -> SweepStore:
        return cls(path, readonly)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        if self._locked:
            self.release()
        self.con.close()

    # -- ownership ------------------------------------------------------------------------
    def acquire(self) -> None:
        """Become the one writer running a sweep on this store (see :class:`StoreBusy`)."""
        row = self.con.execute("SELECT value FROM meta WHERE name='owner'").fetchone()
        host = socket.gethostname()
        if row is not None:
            owner = json.loads(row[0])
            if (owner.get("host") == host and owner.get("pid") != os.getpid()
                    and _pid_alive(int(owner["pid"]))):
                raise StoreBusy(
                    f"sweep store {self.path} is in use by process {owner['pid']} on {host} "
                    f"(since {time.ctime(owner.get('since', 0))}); wait for it or stop it")
        self.con.execute("INSERT OR REPLACE INTO meta VALUES ('owner', ?)",
                         (json.dumps({"pid": os.getpid(), "host": host, "since": time.time()}),))
        # nobody computes a 'running' case once we own the store
        self.con.execute("UPDATE cases SET status='pending' WHERE status='running'")
        self.con.commit()
        self._locked = True

    def release(self) -> None:
        self.con.execute("UPDATE cases SET status='pending' WHERE status='running'")
        self.con.execute("DELETE FROM meta WHERE name='owner'")
        self.con.commit()
        self._locked = False

    # -- metadata -------------------------------------------------------------------------
    def set_meta(self, name: str, value) -> None:
        self.con.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (name, json.dumps(value)))
        self.con.commit()

    def get_meta(self, name: str, default=None):
        row = self.con.execute("SELECT value FROM meta WHERE name=?", (name,)).fetchone()
        return default if row is None else json.loads(row[0])

    @property
    def curve_dir(self) -> Path:
        return self.path.with_name(self.path.stem + "_curves")

    # -- cases ----------------------------------------------------------------------------
    def add_cases(self, cases) -> int:
        """Register cases as pending (existing keys untouched); returns how many were new."""
        now = time.time()
        before = self.con.total_changes
        self.con.executemany(
            "INSERT OR IGNORE INTO cases (key, hbar, tbar, solver, design, settings, status, "
            "created_at) VALUES (?, ?, ?, ?, ?, ?, 'pending', ?)",
            [(c.key, _as_float(c.design.get("hbar")), _as_float(c.design.get("tbar")),
              c.settings.solver, json.dumps(c.design), json.dumps(c.settings.to_dict()), now)
             for c in cases])
        self.con.commit()
        return self.con.total_changes - before

    def status_of(self, keys) -> dict:
        """{key: status} for the given keys that are in the store."""
        out = {}
        keys = list(keys)
        for i in range(0, len(keys), 500):
            chunk = keys[i:i + 500]
            q = f"SELECT key, status FROM cases WHERE key IN ({','.join('?' * len(chunk))})"
            out.update({r[0]: r[1] for r in self.con.execute(q, chunk)})
        return out

    def mark_running(self, key: str, attempt: int) -> None:
        self.con.execute("UPDATE cases SET status='running', attempts=?, submitted_at=? "
                         "WHERE key=?", (attempt, time.time(), key))
        self.con.commit()

    def mark_pending(self, keys) -> None:
        self.con.executemany("UPDATE cases SET status='pending' WHERE key=? AND "
                             "status='running'", [(k,) for k in keys])
        self.con.commit()

    def record_result(self, key: str, result: dict, attempts: int) -> None:
        """Commit a finished case (``result`` from :func:`shellgrip.sweep.cases.run_case`).

        The curve (``result['curve']``: columns of equal length) is written to its CSV
        file first, then the row is committed in one transaction.
        """
        status = result["status"]
        if status not in ("done", "failed", "unavailable"):
            raise ValueError(f"cannot record a case with status {status!r}")
        curve_path = None
        curve = result.get("curve")
        if status == "done" and curve:
            curve_path = self.write_curve(key, curve)
        metrics = result.get("metrics") or {}
        vals = [_clean(metrics.get(c)) for c in METRIC_COLUMNS]
        with self.con:
            self.con.execute(
                f"UPDATE cases SET status=?, {', '.join(f'{c}=?' for c in METRIC_COLUMNS)}, "
                "details=?, attempts=?, error=?, finished_at=?, elapsed_s=?, worker=?, "
                "curve_path=? WHERE key=?",
                [status, *vals, json.dumps(to_jsonable(result.get("details") or {}),
                                           default=_json_default, allow_nan=False),
                 attempts, result.get("error"), time.time(), result.get("elapsed_s"),
                 result.get("worker"), curve_path, key])

    def write_curve(self, key: str, curve: dict) -> str:
        cols = list(curve)
        n = {len(curve[c]) for c in cols}
        if len(n) != 1:
            raise ValueError(f"curve columns of case {key[:12]} differ in length: {n}")
        self.curve_dir.mkdir(parents=True, exist_ok=True)
        path = self.curve_dir / f"{key}.csv"
        tmp = path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(cols)
            for row in zip(*(curve[c] for c in cols), strict=True):
                w.writerow([repr(float(x)) for x in row])
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        # relative to the store's folder, so a store can be moved with its curves
        return str(path.relative_to(self.path.parent))

    def read_curve(self, row) -> dict:
        """The stored curve of a row as {column: float array}."""
        import numpy as np

        if not row["curve_path"]:
            raise ValueError(f"case {row['key'][:12]} has no curve file")
        path = self.path.parent / row["curve_path"]
        with open(path, newline="") as fh:
            r = csv.reader(fh)
            header = next(r)
            data = np.array([[float(x) for x in line] for line in r])
        return {c: data[:, i] for i, c in enumerate(header)}

    def rows(self, status: str | None = None, solver: str | None = None) -> list[sqlite3.Row]:
        q = "SELECT * FROM cases"
        cond, args = [], []
        if status:
            cond.append("status=?")
            args.append(status)
        if solver:
            cond.append("solver=?")
            args.append(solver)
        if cond:
            q += " WHERE " + " AND ".join(cond)
        return self.con.execute(q + " ORDER BY hbar, tbar, solver", args).fetchall()

    def counts(self) -> dict:
        """{"status": {...}, "regime": {...} (done cases, per solver, by regime name:
        "destructive", "constructive", "film deformation"; a row's own ``regime_name``
        says more -- where a run was classified, why it ended -- and is counted under
        the regime's name, so that the table has one line per regime)}."""
        from shellgrip.analysis.regimes import REGIME_NAMES

        st = {s: 0 for s in STATUSES}
        for s, n in self.con.execute("SELECT status, COUNT(*) FROM cases GROUP BY status"):
            st[s] = n
        reg: dict = {}
        for solver, regime, name, n in self.con.execute(
                "SELECT solver, regime, regime_name, COUNT(*) FROM cases WHERE status='done' "
                "GROUP BY solver, regime, regime_name"):
            per = reg.setdefault(solver, {})
            key = REGIME_NAMES.get(regime, name)
            per[key] = per.get(key, 0) + n
        return {"status": st, "regime": reg}

    def timings(self) -> dict:
        """Distribution of per-case compute times of done cases (s), per solver."""
        import numpy as np

        out = {}
        for (solver,) in self.con.execute("SELECT DISTINCT solver FROM cases"):
            t = np.array([r[0] for r in self.con.execute(
                "SELECT elapsed_s FROM cases WHERE status='done' AND solver=? AND "
                "elapsed_s IS NOT NULL", (solver,))], dtype=float)
            if t.size:
                out[solver] = {"n": int(t.size), "total_s": float(t.sum()),
                               "mean_s": float(t.mean()), "median_s": float(np.median(t)),
                               "p90_s": float(np.percentile(t, 90)), "min_s": float(t.min()),
                               "max_s": float(t.max())}
        return out

    # -- export ---------------------------------------------------------------------------
    EXPORT_COLUMNS = ("key", "hbar", "tbar", "solver", "status", *METRIC_COLUMNS, "attempts",
                      "error", "elapsed_s", "worker", "curve_path", "settings")

    def export_csv(self, path) -> int:
        rows = self.rows()
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(self.EXPORT_COLUMNS)
            for r in rows:
                w.writerow([r[c] for c in self.EXPORT_COLUMNS])
        return len(rows)

    def export_parquet(self, path) -> int:
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise ValueError("Parquet export needs the pyarrow package "
                             "(pip install pyarrow); use --csv instead") from None
        rows = self.rows()
        table = pa.table({c: [r[c] for r in rows] for c in self.EXPORT_COLUMNS})
        pq.write_table(table, path)
        return len(rows)


def latest_per_design(rows, statuses=None) -> dict:
    """{(hbar, tbar, solver): row}: per design (coordinates rounded to 12 digits) and
    solver the row that finished last -- a case rerun under newer case rules supersedes
    the older one.  ``statuses``: only rows with one of these statuses (None: all; rows
    not finished count as finished at time 0)."""
    out: dict = {}
    for r in rows:
        if r["hbar"] is None or r["tbar"] is None:
            continue
        if statuses is not None and r["status"] not in statuses:
            continue
        k = (round(r["hbar"], 12), round(r["tbar"], 12), r["solver"])
        if k not in out or (r["finished_at"] or 0.0) >= (out[k]["finished_at"] or 0.0):
            out[k] = r
    return out


def _as_float(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return None


def _json_default(o):
    try:
        import numpy as np

        if isinstance(o, np.ndarray):
            return o.tolist()
        if isinstance(o, np.generic):
            return o.item()
    except ImportError:  # pragma: no cover
        pass
    return str(o)
