"""Payload-to-weight analysis from load-cell pull-out trials (SPEC section 9).

Each trial is a CSV of force against time (default columns ``t_s,force_N``).  The force is
normalised by the gripper weight, Fbar = F / (m g); each trial's maximum is taken; the
payload-to-weight ratio is reported as mean and sample standard deviation (ddof = 1).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

G_ACCEL = 9.81  #: m/s^2


class TrialFileError(ValueError):
    """A malformed trial file; the message names the file and line."""


@dataclass(frozen=True)
class ForceTrial:
    path: str
    t: np.ndarray  # s, shape (n,)
    force: np.ndarray  # N, shape (n,)


def read_force_trial(path, time_column: str = "t_s", force_column: str = "force_N") -> ForceTrial:
    """Read one force-time CSV; errors name the file and line."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise TrialFileError(f"{path}: cannot read ({exc.strerror})") from None
    rows = list(csv.reader(text.splitlines()))
    if not rows or not any(cell.strip() for cell in rows[0]):
        raise TrialFileError(f"{path}:1: empty file (expected a header with "
                             f"{time_column!r} and {force_column!r})")
    header = [c.strip() for c in rows[0]]
    for col in (time_column, force_column):
        if col not in header:
            raise TrialFileError(f"{path}:1: missing column {col!r} (header has {header})")
    it, iforce = header.index(time_column), header.index(force_column)
    t, f = [], []
    for lineno, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        try:
            tv, fv = float(row[it]), float(row[iforce])
        except (ValueError, IndexError):
            raise TrialFileError(f"{path}:{lineno}: non-numeric or missing value in "
                                 f"{row!r}") from None
        if not (math.isfinite(tv) and math.isfinite(fv)):
            raise TrialFileError(f"{path}:{lineno}: non-finite value in {row!r}")
        t.append(tv)
        f.append(fv)
    if not t:
        raise TrialFileError(f"{path}: no data rows after the header")
    return ForceTrial(str(path), np.asarray(t), np.asarray(f))


@dataclass(frozen=True)
class PayloadResult:
    mass_kg: float
    max_normalized_force: np.ndarray  # (n_trials,)
    max_force_N: np.ndarray  # (n_trials,)
    files: tuple[str, ...]

    @property
    def mean(self) -> float:
        return float(np.mean(self.max_normalized_force))

    @property
    def std(self) -> float:
        """Sample standard deviation (ddof = 1); NaN for a single trial."""
        n = self.max_normalized_force.size
        return float(np.std(self.max_normalized_force, ddof=1)) if n > 1 else float("nan")

    def to_dict(self) -> dict:
        return {
            "mass_kg": self.mass_kg,
            "n_trials": int(self.max_normalized_force.size),
            "payload_to_weight_mean": self.mean,
            "payload_to_weight_std": None if math.isnan(self.std) else self.std,
            "max_force_N": self.max_force_N.tolist(),
            "max_normalized_force": self.max_normalized_force.tolist(),
            "files": list(self.files),
        }


def payload_to_weight(trials, mass: float, g: float = G_ACCEL) -> PayloadResult:
    """Maximum normalised force per trial and their statistics (mass in kg)."""
    if not (math.isfinite(mass) and mass > 0):
        raise ValueError(f"gripper mass must be > 0 kg, got {mass!r}")
    trials = list(trials)
    if not trials:
        raise ValueError("no trials given")
    fmax = np.array([float(np.max(tr.force)) for tr in trials])
    return PayloadResult(mass, fmax / (mass * g), fmax, tuple(tr.path for tr in trials))


def synthetic_pullout_trials(n_trials: int = 10, mass: float = 9.6e-3, peak_ratio: float = 12.0,
                             spread: float = 0.08, rate_hz: float = 1000.0, seed: int = 0):
    """SYNTHETIC load-cell pull-out trials for examples and tests (not measured data).

    Each trial: a quiet baseline, a rise as the linear stage (8 cm/s) loads the grasp, a peak
    of ``peak_ratio`` x weight (scattered by ``spread``), a slip-off drop, plus noise.
    Returns a list of (t, force) arrays and the true maxima (N).
    """
    rng = np.random.default_rng(seed)
    out, truths = [], []
    for _ in range(n_trials):
        peak = peak_ratio * mass * G_ACCEL * (1.0 + spread * rng.standard_normal())
        t = np.arange(0.0, 1.5, 1.0 / rate_hz)
        t_peak = 0.6 + 0.1 * rng.random()
        rise = np.clip((t - 0.2) / (t_peak - 0.2), 0.0, 1.0) ** 1.5
        after = np.exp(-np.clip(t - t_peak, 0.0, None) / 0.02)
        force = peak * np.where(t <= t_peak, rise, after)
        force += 0.002 * rng.standard_normal(t.size)
        out.append((t, force))
        truths.append(float(force.max()))
    return out, np.array(truths)


def write_force_csv(path, t, force) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s", "force_N"])
        for a, b in zip(t, force, strict=True):
            w.writerow([f"{a:.6f}", f"{b:.6g}"])


def plot_payload(trials, mass: float, path, g: float = G_ACCEL) -> None:
    """Normalised force against time for every trial, maxima marked."""
    from shellgrip.plots import new_figure, save

    fig, ax = new_figure()
    for tr in trials:
        fbar = tr.force / (mass * g)
        ax.plot(tr.t, fbar, lw=1)
        k = int(np.argmax(fbar))
        ax.plot(tr.t[k], fbar[k], "k*", ms=8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(r"$\bar F = F / (m g)$")
    ax.set_title(f"Pull-out trials (m = {mass * 1e3:.3g} g), maxima starred")
    ax.grid(alpha=0.3)
    save(fig, path)
