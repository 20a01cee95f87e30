"""Recorded trials: the trial file format, the :class:`Trial` value, readers and writers.

File format (``shellgrip-trial/1``), documented in ``docs/sensing.md``:

* a CSV file with one header line, then one sample per line, comma separated;
* required columns, in any order: ``t_s`` (time, s), ``dV_mL`` (cavity volume change in
  mL, positive when deflated, after the compressibility correction of SPEC section 7),
  ``p_Pa`` (gauge cavity pressure in Pa, positive in deflation / suction) and ``phase``
  (one of ``deflate``, ``idle``, ``inflate``);
* optional further numeric columns (e.g. ``syringe_dV_mL``, ``adc_raw``, ``frame``) kept
  as they are, in their file units (name them with a unit suffix); an empty cell in an
  optional column reads as NaN;
* lines whose first character is ``#`` are comments and skipped; blank lines are skipped;
* ``t_s`` strictly increasing; every required value finite;
* an optional JSON sidecar with the same name and suffix ``.json`` holding one object of
  metadata (design, pump rate, sample rate, sensor calibration, ...).

The CSV carries mL at the file edge; a :class:`Trial` holds SI arrays (m^3, Pa, s).

A live trial is recorded with :class:`TrialWriter`, one sample at a time, flushed and
fsync'ed to disk at most every ``fsync_interval_s`` seconds (and at close), so a crash
loses at most that much data; ``append=True`` resumes an interrupted recording.
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np

FORMAT = "shellgrip-trial/1"
#: the allowed values of the ``phase`` column
PHASES = ("deflate", "idle", "inflate")
#: the required CSV columns, in the order :func:`write_trial` writes them
REQUIRED_COLUMNS = ("t_s", "dV_mL", "p_Pa", "phase")
ML = 1e-6  #: one millilitre in m^3


class TrialFileError(ValueError):
    """A malformed trial file; the message names the file and line and what to fix."""


def sidecar_path(path) -> Path:
    """The JSON sidecar of a trial CSV: same name, suffix ``.json``."""
    return Path(path).with_suffix(".json")


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Trial:
    """One recorded (or synthetic) trial, SI units inside.

    Attributes
    ----------
    t : (n,) float array, s, strictly increasing.
    dV : (n,) float array, m^3, cavity volume change (positive when deflated).
    p : (n,) float array, Pa, gauge cavity pressure (positive in deflation / suction).
    phase : (n,) str array, each one of :data:`PHASES`.
    extra : mapping column name -> (n,) float array, optional columns in file units.
    metadata : mapping, the JSON sidecar contents (empty if none).
    source : the file it was read from, or None.

    The arrays are copied and made read-only, so a Trial is an immutable value.
    """

    t: np.ndarray
    dV: np.ndarray
    p: np.ndarray
    phase: np.ndarray
    extra: Mapping[str, np.ndarray] = field(default_factory=dict)
    metadata: Mapping = field(default_factory=dict)
    source: str | None = None

    def __post_init__(self):
        t = np.asarray(self.t, dtype=float)
        dV = np.asarray(self.dV, dtype=float)
        p = np.asarray(self.p, dtype=float)
        phase = np.asarray(self.phase, dtype=str)
        n = t.shape[0] if t.ndim == 1 else -1
        for name, a in (("t", t), ("dV", dV), ("p", p), ("phase", phase)):
            if a.ndim != 1 or a.shape[0] != n:
                raise ValueError(f"Trial.{name} must be a 1-D array of the same length as t "
                                 f"(got shape {a.shape}, t has shape {t.shape})")
        for name, a in (("t", t), ("dV", dV), ("p", p)):
            bad = ~np.isfinite(a)
            if bad.any():
                i = int(np.argmax(bad))
                raise ValueError(f"Trial.{name} has a non-finite value {a[i]!r} at sample {i}; "
                                 "remove or repair that sample")
        if n > 1:
            dt = np.diff(t)
            if (dt <= 0).any():
                i = int(np.argmax(dt <= 0)) + 1
                raise ValueError(f"Trial.t must be strictly increasing: t[{i}] = {t[i]!r} "
                                 f"<= t[{i - 1}] = {t[i - 1]!r}")
        badp = ~np.isin(phase, PHASES)
        if badp.any():
            i = int(np.argmax(badp))
            raise ValueError(f"Trial.phase[{i}] = {phase[i]!r} is not one of {PHASES}")
        extra = {}
        for k, v in dict(self.extra).items():
            a = np.asarray(v, dtype=float)
            if a.shape != (n,):
                raise ValueError(f"Trial.extra[{k!r}] has shape {a.shape}, expected ({n},)")
            if k in REQUIRED_COLUMNS:
                raise ValueError(f"extra column {k!r} clashes with a required column")
            extra[str(k)] = _readonly(a)
        set_ = object.__setattr__
        set_(self, "t", _readonly(t))
        set_(self, "dV", _readonly(dV))
        set_(self, "p", _readonly(p))
        set_(self, "phase", _readonly(phase))
        set_(self, "extra", MappingProxyType(extra))
        set_(self, "metadata", MappingProxyType(dict(self.metadata)))

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def n(self) -> int:
        """Number of samples."""
        return len(self)

    @property
    def dV_mL(self) -> np.ndarray:
        """Cavity volume change in mL, (n,)."""
        return self.dV / ML

    def mask(self, phase: str) -> np.ndarray:
        """Boolean (n,) mask of the samples in ``phase``."""
        if phase not in PHASES:
            raise ValueError(f"phase {phase!r} is not one of {PHASES}")
        return self.phase == phase

    def segments(self) -> list[tuple[str, int, int]]:
        """Runs of constant phase as (phase, start, stop) with stop exclusive, in order."""
        ph = self.phase
        if ph.size == 0:
            return []
        cuts = np.flatnonzero(ph[1:] != ph[:-1]) + 1
        starts = np.concatenate(([0], cuts))
        stops = np.concatenate((cuts, [ph.size]))
        return [(str(ph[a]), int(a), int(b)) for a, b in zip(starts, stops, strict=True)]

    def slice(self, start: int, stop: int) -> Trial:
        """Samples ``start:stop`` as a new Trial (same metadata)."""
        s = slice(start, stop)
        return Trial(self.t[s], self.dV[s], self.p[s], self.phase[s],
                     {k: v[s] for k, v in self.extra.items()}, self.metadata, self.source)


def _fmt(x: float) -> str:
    # shortest repr that round-trips; NaN (optional columns only) as an empty cell
    return "" if x != x else repr(float(x))


def _read_sidecar(path: Path) -> dict:
    side = sidecar_path(path)
    if not side.exists():
        return {}
    try:
        meta = json.loads(side.read_text())
    except json.JSONDecodeError as exc:
        raise TrialFileError(f"{side}:{exc.lineno}: invalid JSON in the trial sidecar "
                             f"({exc.msg}); fix or delete the sidecar") from None
    except OSError as exc:
        raise TrialFileError(f"{side}: cannot read ({exc.strerror})") from None
    if not isinstance(meta, dict):
        raise TrialFileError(f"{side}:1: the trial sidecar must hold one JSON object, "
                             f"got {type(meta).__name__}")
    return meta


def _parse_header(path: Path, lineno: int, row: list[str]) -> list[str]:
    header = [c.strip() for c in row]
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise TrialFileError(f"{path}:{lineno}: missing column(s) {missing} in header {header}; "
                             f"a trial file needs {list(REQUIRED_COLUMNS)}")
    seen = set()
    for c in header:
        if not c:
            raise TrialFileError(f"{path}:{lineno}: empty column name in header {header}")
        if c in seen:
            raise TrialFileError(f"{path}:{lineno}: duplicate column {c!r} in header")
        seen.add(c)
    return header


def read_trial(path, with_sidecar: bool = True) -> Trial:
    """Read a trial CSV (and its JSON sidecar, if any) into a :class:`Trial` in SI units.

    Raises :class:`TrialFileError` (a ValueError) naming ``file:line`` for a missing or
    malformed header, a short row, a non-numeric or non-finite value, an unknown phase or
    a time that does not increase.
    """
    path = Path(path)
    try:
        # utf-8-sig: a byte-order mark (spreadsheet exports) must not hide the first column
        fh = open(path, newline="", encoding="utf-8-sig")
    except OSError as exc:
        raise TrialFileError(f"{path}: cannot read ({exc.strerror})") from None
    with fh:
        reader = csv.reader(fh)
        header = None
        cols: dict[str, list] = {}
        last_t = -math.inf
        try:
            for row in reader:
                lineno = reader.line_num
                if not row or all(not c.strip() for c in row):
                    continue
                if row[0].lstrip().startswith("#"):
                    continue
                if header is None:
                    header = _parse_header(path, lineno, row)
                    cols = {c: [] for c in header}
                    idx = [(c, header.index(c)) for c in header]
                    continue
                if len(row) != len(header):
                    raise TrialFileError(f"{path}:{lineno}: {len(row)} fields, the header has "
                                         f"{len(header)} ({header})")
                for c, j in idx:
                    cell = row[j].strip()
                    if c == "phase":
                        if cell not in PHASES:
                            raise TrialFileError(f"{path}:{lineno}: phase {cell!r} is not one "
                                                 f"of {PHASES}")
                        cols[c].append(cell)
                        continue
                    if cell == "" and c not in REQUIRED_COLUMNS:
                        cols[c].append(math.nan)
                        continue
                    try:
                        v = float(cell)
                    except ValueError:
                        raise TrialFileError(f"{path}:{lineno}: column {c!r} has non-numeric "
                                             f"value {cell!r}") from None
                    if not math.isfinite(v):
                        raise TrialFileError(f"{path}:{lineno}: column {c!r} has non-finite "
                                             f"value {cell!r}; every value must be finite")
                    cols[c].append(v)
                t = cols["t_s"][-1]
                if t <= last_t:
                    raise TrialFileError(f"{path}:{lineno}: time t_s = {t!r} does not increase "
                                         f"(previous sample at {last_t!r} s)")
                last_t = t
        except csv.Error as exc:
            raise TrialFileError(f"{path}:{reader.line_num}: CSV error ({exc})") from None
        except UnicodeDecodeError:
            raise TrialFileError(f"{path}: not a text file (cannot decode as UTF-8)") from None
    if header is None:
        raise TrialFileError(f"{path}:1: empty file; expected a header with "
                             f"{list(REQUIRED_COLUMNS)}")
    if not cols["t_s"]:
        raise TrialFileError(f"{path}: no data rows after the header")
    meta = _read_sidecar(path) if with_sidecar else {}
    extra = {c: np.asarray(v, dtype=float) for c, v in cols.items() if c not in REQUIRED_COLUMNS}
    return Trial(np.asarray(cols["t_s"]), np.asarray(cols["dV_mL"]) * ML,
                 np.asarray(cols["p_Pa"]), np.asarray(cols["phase"]), extra, meta, str(path))


def _write_sidecar(path: Path, metadata: Mapping | None, columns: list[str]) -> None:
    meta = dict(metadata or {})
    # the format keys always describe this file, whatever an older sidecar said
    meta.update({"format": FORMAT, "columns": columns,
                 "units": {"t_s": "s", "dV_mL": "mL", "p_Pa": "Pa", "phase": list(PHASES)}})
    text = json.dumps(meta, indent=2, default=_json_default)
    side = sidecar_path(path)
    tmp = side.with_suffix(".json.tmp")
    tmp.write_text(text + "\n")
    os.replace(tmp, side)  # atomic: a crash never leaves half a sidecar


def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return str(obj)


def write_trial(path, trial: Trial, metadata: Mapping | None = None) -> Path:
    """Write ``trial`` as a trial CSV and its JSON sidecar; returns the CSV path.

    The sidecar gets ``trial.metadata`` updated with ``metadata``.
    """
    path = Path(path)
    meta = dict(trial.metadata)
    if metadata:
        meta.update(metadata)
    with TrialWriter(path, extra_columns=tuple(trial.extra), metadata=meta) as w:
        w.write_arrays(trial.t, trial.dV, trial.p, trial.phase, trial.extra)
    return path


class TrialWriter:
    """Record a trial sample by sample (for live rig runs); a context manager.

    ``TrialWriter(path, extra_columns=("adc_raw",), metadata={...})`` writes the header
    and the sidecar at once; each :meth:`write` appends one row (SI values in, mL in the
    file). Data are flushed and fsync'ed when ``fsync_interval_s`` has passed since the last
    sync, and at :meth:`close`. With ``append=True`` an existing file is continued (its
    header must match), so an interrupted recording can resume.

    Each sample is validated (finite values, known phase, increasing time) and a bad one
    raises ValueError before anything is written.
    """

    def __init__(self, path, extra_columns=(), metadata: Mapping | None = None,
                 fsync_interval_s: float = 1.0, append: bool = False):
        self.path = Path(path)
        self.extra_columns = tuple(str(c) for c in extra_columns)
        for c in self.extra_columns:
            if c in REQUIRED_COLUMNS or not c or "," in c:
                raise ValueError(f"bad extra column name {c!r}")
        if len(set(self.extra_columns)) != len(self.extra_columns):
            raise ValueError(f"duplicate extra column names in {self.extra_columns}")
        self.columns = list(REQUIRED_COLUMNS) + list(self.extra_columns)
        self.fsync_interval_s = float(fsync_interval_s)
        self.n_written = 0
        self._last_t = -math.inf
        resume = append and self.path.exists() and self.path.stat().st_size > 0
        if resume:
            self._drop_torn_tail()
            old = read_trial(self.path, with_sidecar=False)
            have = list(REQUIRED_COLUMNS) + list(old.extra)
            if sorted(have) != sorted(self.columns):
                raise ValueError(f"{self.path}: cannot append, its columns {have} differ from "
                                 f"{self.columns}")
            with open(self.path, newline="", encoding="utf-8-sig") as fh:
                for row in csv.reader(fh):
                    if row and not row[0].lstrip().startswith("#"):
                        self.columns = [c.strip() for c in row]
                        break
            self._last_t = float(old.t[-1])
            self.n_written = len(old)
            meta = _read_sidecar(self.path)
            if metadata:
                meta.update(metadata)
            self._fh = open(self.path, "a", newline="", encoding="utf-8")
        else:
            meta = dict(metadata or {})
            self._fh = open(self.path, "w", newline="", encoding="utf-8")
            self._fh.write(",".join(self.columns) + "\n")
        self.metadata = meta
        _write_sidecar(self.path, meta, self.columns)
        self._last_sync = time.monotonic()

    def _drop_torn_tail(self):
        # a crash mid-write can leave a partial last row (no newline): that sample was never
        # complete, so cut it off before resuming
        with open(self.path, "rb+") as fh:
            data = fh.read()
            if data.endswith(b"\n"):
                return
            fh.truncate(data.rfind(b"\n") + 1)

    def write(self, t_s: float, dV_m3: float, p_Pa: float, phase: str, **extra) -> None:
        """Append one sample: time (s), cavity volume change (m^3), pressure (Pa), phase.

        ``extra`` gives values of the optional columns (missing ones are written empty).
        """
        if self._fh is None:
            raise ValueError(f"{self.path}: TrialWriter is closed")
        t_s, dV_m3, p_Pa = float(t_s), float(dV_m3), float(p_Pa)
        n = self.n_written
        for name, v in (("t_s", t_s), ("dV", dV_m3), ("p_Pa", p_Pa)):
            if not math.isfinite(v):
                raise ValueError(f"{self.path}: sample {n}: {name} = {v!r} is not finite")
        if phase not in PHASES:
            raise ValueError(f"{self.path}: sample {n}: phase {phase!r} is not one of {PHASES}")
        if t_s <= self._last_t:
            raise ValueError(f"{self.path}: sample {n}: t_s = {t_s!r} does not increase "
                             f"(previous {self._last_t!r})")
        unknown = set(extra) - set(self.extra_columns)
        if unknown:
            raise ValueError(f"{self.path}: unknown extra column(s) {sorted(unknown)}; declare "
                             "them in extra_columns")
        vals = {"t_s": _fmt(t_s), "dV_mL": _fmt(dV_m3 / ML), "p_Pa": _fmt(p_Pa), "phase": phase}
        for c in self.extra_columns:
            v = extra.get(c, math.nan)
            vals[c] = _fmt(float(v))
        self._fh.write(",".join(vals[c] for c in self.columns) + "\n")
        self._last_t = t_s
        self.n_written += 1
        now = time.monotonic()
        if now - self._last_sync >= self.fsync_interval_s:
            self.sync()

    def write_arrays(self, t, dV, p, phase, extra: Mapping | None = None) -> None:
        """Append many samples (arrays of equal length; SI units as in :meth:`write`)."""
        extra = dict(extra or {})
        for i in range(len(t)):
            self.write(t[i], dV[i], p[i], str(phase[i]), **{k: v[i] for k, v in extra.items()})

    def sync(self) -> None:
        """Flush Python's buffer and fsync the file to disk."""
        if self._fh is None:
            return
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._last_sync = time.monotonic()

    def close(self) -> None:
        """Sync and close; updates the sidecar with the sample count. Idempotent."""
        if self._fh is None:
            return
        self.sync()
        self._fh.close()
        self._fh = None
        meta = dict(self.metadata)
        meta["n_samples"] = self.n_written
        _write_sidecar(self.path, meta, self.columns)

    @property
    def closed(self) -> bool:
        return self._fh is None

    def __enter__(self) -> TrialWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
