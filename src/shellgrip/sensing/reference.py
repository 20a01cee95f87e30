"""The reference curve of the empty gripper, aligned to a trial by cavity volume.

SPEC section 8 compares a trial with the reference *at the same cavity volume*.  The
original MATLAB compared sample i with sample i, which is the same thing when both runs
sample identically; aligning by volume is the robust form.  A :class:`ReferenceCurve`
keeps one P(dV) table per pumping phase (deflation and inflation) on a strictly increasing
volume axis and interpolates it at the trial's volumes.

Pressure normalisation P_norm = P / (E hbar^3) cancels in the contact and release metrics
(both are ratios of pressure differences to a mean reference pressure), so the curve is
kept in Pa and needs no design.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from shellgrip.sensing.signal import LinearInterpolator
from shellgrip.sensing.trial import Trial


def monotone_table(dV, p, rel_tol: float = 1e-12) -> tuple[np.ndarray, np.ndarray]:
    """Sort (dV, p) by volume and average the pressures of (nearly) equal volumes.

    Returns (xp, fp), strictly increasing xp.  Noise on the compressibility-corrected
    volume makes a recorded volume axis slightly non-monotone; sorting keeps every sample
    (the interpolation then averages neighbours locally) and loses nothing.  Volumes closer
    than rel_tol x the volume span are merged (their mean volume and pressure), so the
    interpolation slopes stay finite.
    """
    dV = np.asarray(dV, dtype=float)
    p = np.asarray(p, dtype=float)
    order = np.argsort(dV, kind="stable")
    x, y = dV[order], p[order]
    if x.size < 2:
        return x, y
    tol = rel_tol * (x[-1] - x[0])
    new_group = np.concatenate(([True], np.diff(x) > tol))
    if new_group.all():
        return x, y
    g = np.cumsum(new_group) - 1
    counts = np.bincount(g)
    return np.bincount(g, weights=x) / counts, np.bincount(g, weights=y) / counts


def _interpolator(name: str, xp, fp) -> LinearInterpolator:
    try:
        return LinearInterpolator(xp, fp)
    except ValueError as exc:
        raise ValueError(f"reference {name} curve: {exc} (volumes {xp[0]:.3g} to "
                         f"{xp[-1]:.3g} m^3)") from None


def _volume_mean(xp: np.ndarray, fp: np.ndarray) -> float:
    if xp.size < 2 or xp[-1] == xp[0]:
        return float(np.mean(fp))
    return float(np.trapezoid(fp, xp) / (xp[-1] - xp[0]))


def robust_noise(p: np.ndarray) -> float:
    """Noise standard deviation of a slowly varying signal, Pa: 1.4826 MAD of first
    differences / sqrt(2) (insensitive to drift and to a few spikes)."""
    p = np.asarray(p, dtype=float)
    if p.size < 3:
        return 0.0
    d = np.diff(p)
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / np.sqrt(2.0))


@dataclass(frozen=True)
class ReferenceCurve:
    """Reference P-V curves of the empty gripper, SI units.

    deflate_dV, deflate_p: (m,) strictly increasing volumes (m^3) and pressures (Pa) of
    the deflation curve; inflate_dV, inflate_p: the same for inflation (None if not
    recorded).  mean_deflate / mean_inflate (Pa) are the means that normalise the contact /
    release metrics: the sample mean of the recorded curve (SPEC section 8) when built
    :meth:`from_trial`, the volume-average of the table otherwise.  idle_noise_Pa is the
    noise level of the reference's idle phases (NaN if none), used to calibrate the
    passage threshold.  deflate_raw keeps the recorded deflation (dV, p) in time order for
    calibrating the buckling penalty.
    """

    deflate_dV: np.ndarray
    deflate_p: np.ndarray
    inflate_dV: np.ndarray | None = None
    inflate_p: np.ndarray | None = None
    mean_deflate: float | None = None
    mean_inflate: float | None = None
    idle_noise_Pa: float = float("nan")
    deflate_raw: tuple[np.ndarray, np.ndarray] | None = None
    _interp: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self):
        set_ = object.__setattr__
        xp, fp = monotone_table(self.deflate_dV, self.deflate_p)
        if xp.size < 2:
            raise ValueError("the reference needs at least 2 deflation samples")
        set_(self, "deflate_dV", xp)
        set_(self, "deflate_p", fp)
        self._interp["deflate"] = _interpolator("deflation", xp, fp)
        if self.mean_deflate is None:
            set_(self, "mean_deflate", _volume_mean(xp, fp))
        if self.inflate_dV is not None:
            xi, fi = monotone_table(self.inflate_dV, self.inflate_p)
            set_(self, "inflate_dV", xi)
            set_(self, "inflate_p", fi)
            self._interp["inflate"] = _interpolator("inflation", xi, fi)
            if self.mean_inflate is None:
                set_(self, "mean_inflate", _volume_mean(xi, fi))
        if self.deflate_raw is None:
            set_(self, "deflate_raw", (xp, fp))
        for name in ("mean_deflate", "mean_inflate"):
            v = getattr(self, name)
            if v is not None and not (np.isfinite(v) and v != 0.0):
                raise ValueError(f"reference {name} = {v!r} Pa: the metrics divide by it, so "
                                 "the reference curve must have a nonzero mean pressure")

    @classmethod
    def from_trial(cls, trial: Trial) -> ReferenceCurve:
        """Reference from a recorded (or synthetic) empty-gripper trial."""
        d = trial.mask("deflate")
        if d.sum() < 2:
            raise ValueError(f"reference {trial.source or ''}: needs at least 2 deflation "
                             f"samples, has {int(d.sum())}")
        i = trial.mask("inflate")
        # the idle noise from idle stretches of at least 10 samples (NaN when there is
        # none: many short idle pieces give no estimate)
        levels = [robust_noise(trial.p[a:b]) for ph, a, b in trial.segments()
                  if ph == "idle" and b - a >= 10]
        noise = float(np.median(levels)) if levels else float("nan")
        kw = {}
        if i.sum() >= 2:
            kw = {"inflate_dV": trial.dV[i], "inflate_p": trial.p[i],
                  "mean_inflate": float(np.mean(trial.p[i]))}
        return cls(trial.dV[d], trial.p[d], mean_deflate=float(np.mean(trial.p[d])),
                   idle_noise_Pa=noise, deflate_raw=(trial.dV[d].copy(), trial.p[d].copy()),
                   **kw)

    @property
    def stroke(self) -> float:
        """Largest deflation volume of the reference, m^3 (sets the buckling mask)."""
        return float(self.deflate_dV[-1])

    def has(self, phase: str) -> bool:
        return phase in self._interp

    def interpolator(self, phase: str) -> LinearInterpolator:
        if phase not in self._interp:
            raise ValueError(f"the reference has no {phase} curve; record the reference "
                             f"with a {phase} phase")
        return self._interp[phase]

    def pressure(self, phase: str, dV) -> np.ndarray:
        """Reference pressure (Pa) at cavity volumes dV (m^3) on the ``phase`` curve."""
        return self.interpolator(phase)(dV)

    def mean(self, phase: str) -> float:
        v = self.mean_deflate if phase == "deflate" else self.mean_inflate
        if v is None:
            raise ValueError(f"the reference has no {phase} curve")
        return float(v)
