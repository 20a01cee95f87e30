"""SYNTHETIC grasp trials with known key points, for tests, examples and evaluation.

Nothing here is measured data.  A trial is made from a reference P-V curve of the empty
gripper (:class:`ParametricPV`, a documented phenomenological curve with a slope change at
buckling, or :class:`TabulatedPV`, a curve from a solver given as dVbar and P), then:

* timeline: deflate at a constant pump rate to the stroke, idle (pump stopped, pressure
  relaxing), inflate back, idle;
* object contact during deflation lowers the suction below the reference by a step plus a
  ramp, with a short rise (ground truth: the first sample past the contact volume);
* the trial buckles at a volume a little different from the reference (the object loads
  the shell) (ground truth: the first sample past that volume); inflation follows the
  nominal curve (once released the gripper is empty again);
* while the object is held during inflation the suction is higher than the reference, and
  falls back within a short volume once it is released (ground truth: the first sample
  past the release volume);
* passages through an opening during the first idle: an insertion spike (deeper) and a
  removal spike (shallower), Gaussian in time (ground truth: spike centres, amplitudes);
* sensor: run-to-run gain variation, Gaussian noise, and the MPXV5004DP on a 10-bit Arduino ADC
  (one count = 5000/1024 = 4.88 Pa, autozeroed, clipped to the ADC range); the volume is
  the Boyle-corrected cavity volume computed from the *measured* pressure, so pressure noise
  also enters the volume (SPEC section 7).

``synthetic_grasp(seed=...)`` returns (trial, reference, truth).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from shellgrip.sensing.trial import ML, Trial

P_ATM = 101325.0  #: Pa
ADC_COUNT_PA = 5000.0 / 1024.0  #: Pa per count: P[kPa] = 5 ADC / 1024 - 1 (RIG.md)
ADC_ZERO = 1024.0 / 5.0  #: ADC reading at zero gauge pressure (204.8 counts)


@dataclass(frozen=True)
class ParametricPV:
    """Phenomenological P-V curve of the empty gripper (SYNTHETIC, not a solver result).

    Deflation, with x = dV (m^3), x_b = dV_buckle and x_a = anchor (the volume scale of
    the curve; None means x_b, so a shifted buckling volume only moves the snap):

    * before buckling, P = p_buckle (x / x_a)^exponent (softening toward the instability);
    * after, P = P_pre(x_b) - drop (1 - exp(-(x - x_b) / drop_width)) + post_slope (x - x_b)
      + stiffening ((x - x_a)^3 - (x_b - x_a)^3) (the snap under volume control, the soft
      buckled shell, then the film and shell stiffening).

    The slope jumps at x_b from exponent P_pre(x_b) / x_b to about post_slope - drop /
    drop_width.  Inflation follows the buckled branch back down to dV_unbuckle =
    unbuckle_fraction x_b, then the unbuckled branch (blended over 0.05 mL), both lowered by
    the hysteresis fraction.  Units: m^3, Pa, Pa/m^3, Pa/m^9.
    """

    dV_buckle: float = 9.0 * ML
    p_buckle: float = 700.0
    exponent: float = 0.8
    drop: float = 150.0
    drop_width: float = 0.05 * ML
    post_slope: float = 20.0 / ML
    stiffening: float = 0.45 / ML**3
    unbuckle_fraction: float = 0.6
    hysteresis: float = 0.05
    anchor: float | None = None

    @property
    def _xa(self) -> float:
        return self.dV_buckle if self.anchor is None else self.anchor

    def _pre(self, x):
        return self.p_buckle * np.clip(x / self._xa, 0.0, None) ** self.exponent

    def _branch(self, x):
        xb, xa = self.dV_buckle, self._xa
        return float(self._pre(xb)) + self.post_slope * (x - xb) \
            + self.stiffening * ((x - xa) ** 3 - (xb - xa) ** 3)

    def deflate(self, dV) -> np.ndarray:
        x = np.asarray(dV, dtype=float)
        u = np.clip(x - self.dV_buckle, 0.0, None)
        post = self._branch(x) - self.drop * (1.0 - np.exp(-u / self.drop_width))
        return np.where(x < self.dV_buckle, self._pre(x), post)

    def inflate(self, dV) -> np.ndarray:
        x = np.asarray(dV, dtype=float)
        xu = self.unbuckle_fraction * self.dV_buckle
        w = 0.5 * (1.0 + np.tanh((x - xu) / (0.05 * ML)))
        post = self._branch(x) - self.drop
        return (1.0 - self.hysteresis) * (w * post + (1.0 - w) * self._pre(x))

    def with_buckle_volume(self, dV_buckle: float) -> ParametricPV:
        """The same curve buckling at another volume (the rest of the curve kept)."""
        return replace(self, dV_buckle=float(dV_buckle), anchor=self._xa)


@dataclass(frozen=True)
class TabulatedPV:
    """A reference P-V curve given as a table, e.g. the output of a deflation solver.

    dVbar: (m,) normalised volume change dV/V0 (either sign; its magnitude is used, as the
    solvers report dVbar < 0 in deflation); P: (m,) pressure, Pa, P > 0 in deflation; V0:
    cavity volume, m^3.  Inflation uses ``inflate_dVbar``/``inflate_P`` when given, else the
    deflation curve lowered by ``hysteresis``.  ``dV_buckle`` (m^3), if known, is the
    ground-truth buckling volume.
    """

    dVbar: np.ndarray
    P: np.ndarray
    V0: float
    inflate_dVbar: np.ndarray | None = None
    inflate_P: np.ndarray | None = None
    hysteresis: float = 0.05
    dV_buckle: float | None = None
    _tab: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self):
        from shellgrip.sensing.reference import monotone_table

        x = np.abs(np.asarray(self.dVbar, dtype=float)) * self.V0
        p = np.asarray(self.P, dtype=float)
        if x.shape != p.shape or x.ndim != 1 or x.size < 2:
            raise ValueError("TabulatedPV needs 1-D dVbar and P of equal length >= 2")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(p))):
            raise ValueError("TabulatedPV: dVbar and P must be finite")
        self._tab["deflate"] = monotone_table(x, p)
        if self.inflate_dVbar is not None:
            xi = np.abs(np.asarray(self.inflate_dVbar, dtype=float)) * self.V0
            self._tab["inflate"] = monotone_table(xi, np.asarray(self.inflate_P, dtype=float))

    def deflate(self, dV) -> np.ndarray:
        xp, fp = self._tab["deflate"]
        return np.interp(dV, xp, fp)

    def inflate(self, dV) -> np.ndarray:
        if "inflate" in self._tab:
            xp, fp = self._tab["inflate"]
            return np.interp(dV, xp, fp)
        return (1.0 - self.hysteresis) * self.deflate(dV)

    def with_buckle_volume(self, dV_buckle: float) -> TabulatedPV:
        return self  # a solver curve is used as it is


@dataclass(frozen=True)
class SyntheticConfig:
    """Settings of a SYNTHETIC trial.  Ranges (lo, hi) are drawn uniformly per trial.

    Volumes in m^3, pressures in Pa, times in s; contact step, hold offset in units of the
    reference's mean pressure (the contact / release metrics' units, SPEC section 8).
    """

    sample_rate_Hz: float = 500.0
    pump_rate_m3_s: float = 70.0 * ML / 60.0
    stroke: float = 25.0 * ML
    idle_hold_s: float = 6.0
    idle_end_s: float = 2.0
    noise_Pa: float = 2.0
    #: run-to-run gain variation of the sensor; its fixed calibration error (datasheet
    #: 1.5-2.5 %) is common to the reference and the trial and cancels in the metrics
    gain_error_std: float = 0.002
    adc: bool = True
    system_volume: float = (100.0 + 5.0 + 32.7) * ML  #: syringe + tubes + cavity, for Boyle
    with_object: bool = True
    contact_fraction: tuple[float, float] = (0.04, 0.18)  #: contact volume / stroke
    contact_step: tuple[float, float] = (0.045, 0.09)
    contact_ramp: tuple[float, float] = (0.0, 0.05)  #: extra per stroke volume
    contact_rise: float = 0.01 * ML
    buckle_shift: tuple[float, float] = (-0.04, 0.10)  #: relative change of dV_buckle
    release_fraction: tuple[float, float] = (0.3, 0.7)  #: release volume / stroke
    hold_offset: tuple[float, float] = (0.05, 0.09)
    hold_rise: float = 1.0 * ML
    release_fall: float = 0.01 * ML
    passages: int = 1  #: insertion + removal pairs during the first idle
    insertion_depth_Pa: tuple[float, float] = (60.0, 150.0)
    removal_ratio: tuple[float, float] = (0.35, 0.6)
    removal_sign: float = 1.0  #: insertion lowers the suction; removal raises it (assumed)
    spike_width_s: tuple[float, float] = (0.03, 0.08)
    idle_relax: float = 0.03  #: fraction the suction relaxes by during the first idle
    idle_tau_s: float = 1.0
    inflate_blend: float = 0.5 * ML


@dataclass(frozen=True)
class GroundTruth:
    """Known key points of a synthetic trial (sample indices into the trial)."""

    contact: int | None
    buckling: int | None
    release: int | None
    passages: tuple[tuple[int, float, str], ...] = ()  #: (index, amplitude_Pa, kind)

    def to_dict(self) -> dict:
        return {"contact": self.contact, "buckling": self.buckling, "release": self.release,
                "passages": [{"index": i, "amplitude_Pa": a, "kind": k}
                             for i, a, k in self.passages]}


def _u(rng, lohi) -> float:
    lo, hi = lohi
    return float(lo if lo == hi else rng.uniform(lo, hi))


def _volume_mean(f, lo, hi) -> float:
    x = np.linspace(lo, hi, 2001)
    return float(np.trapezoid(f(x), x) / (hi - lo))


def _measure(p_true, rng, cfg: SyntheticConfig):
    gain = 1.0 + cfg.gain_error_std * rng.standard_normal()
    p = gain * p_true + cfg.noise_Pa * rng.standard_normal(p_true.size)
    if not cfg.adc:
        return p, np.full(p.size, np.nan)
    adc = np.clip(np.round(ADC_ZERO + p / ADC_COUNT_PA), 0, 1023)
    # autozero: subtract the reading at atmosphere
    return (adc - round(ADC_ZERO)) * ADC_COUNT_PA, adc


def synthetic_trial(curve=None, config: SyntheticConfig | None = None, seed: int = 0,
                    with_object: bool | None = None) -> tuple[Trial, GroundTruth]:
    """One SYNTHETIC trial and its ground truth (see the module docstring).

    curve: :class:`ParametricPV` (default) or :class:`TabulatedPV`; with_object=False makes
    an empty-gripper run (a reference): no contact, no release, no passages, nominal
    buckling volume.
    """
    cfg = config or SyntheticConfig()
    curve = curve or ParametricPV()
    obj = cfg.with_object if with_object is None else with_object
    rng = np.random.default_rng(seed)
    fs, q, stroke = cfg.sample_rate_Hz, cfg.pump_rate_m3_s, cfg.stroke
    T_d = stroke / q
    bounds = np.cumsum([0.0, T_d, cfg.idle_hold_s, T_d, cfg.idle_end_s])
    t = np.arange(int(math.floor(bounds[-1] * fs))) / fs
    seg = np.searchsorted(bounds, t, side="right") - 1
    phase = np.array(["deflate", "idle", "inflate", "idle"])[np.clip(seg, 0, 3)]
    dV = np.select([seg == 0, seg == 1, seg == 2],
                   [q * t, stroke, stroke - q * (t - bounds[2])], 0.0)
    dV = np.clip(dV, 0.0, stroke)

    mref_d = _volume_mean(curve.deflate, 0.0, stroke)
    mref_i = _volume_mean(curve.inflate, 0.0, stroke)
    trial_curve = curve
    truth_b_vol = getattr(curve, "dV_buckle", None)
    if obj and isinstance(curve, ParametricPV):
        trial_curve = curve.with_buckle_volume(curve.dV_buckle * (1 + _u(rng, cfg.buckle_shift)))
        truth_b_vol = trial_curve.dV_buckle
    d, i1, f, i2 = (seg == 0), (seg == 1), (seg == 2), (seg >= 3)
    p = np.zeros_like(t)
    p[d] = trial_curve.deflate(dV[d])
    truth_c = truth_r = None
    passages: list[tuple[int, float, str]] = []
    if obj:
        dVc = _u(rng, cfg.contact_fraction) * stroke
        step, ramp = _u(rng, cfg.contact_step), _u(rng, cfg.contact_ramp)
        u = dV[d] - dVc
        onset = np.clip(u / cfg.contact_rise, 0.0, 1.0)
        p[d] -= mref_d * (step + ramp * np.clip(u, 0, None) / stroke) * onset
        truth_c = int(np.argmax(d & (dV > dVc)))
    # first idle: the pressure relaxes from the last pumped value (time constant
    # idle_tau_s, by idle_relax); the inflation then starts from where the idle ended and
    # joins its curve over inflate_blend
    idx1 = np.flatnonzero(i1)
    p_idle_end = p[np.flatnonzero(d)[-1]]
    if idx1.size:
        p0 = p[idx1[0] - 1] if idx1[0] > 0 else 0.0
        s1 = t[idx1] - t[idx1[0]]
        p[idx1] = p0 * (1.0 - cfg.idle_relax * (1.0 - np.exp(-s1 / cfg.idle_tau_s)))
        p_idle_end = p[idx1[-1]]
    x = dV[f]
    # once released the gripper is empty again, so inflation follows the nominal curve
    # (the object only adds the hold offset below)
    p_inf0 = float(curve.inflate(stroke))
    p[f] = curve.inflate(x) + (p_idle_end - p_inf0) * np.exp(-(stroke - x)
                                                                     / cfg.inflate_blend)
    if obj:
        dVr = _u(rng, cfg.release_fraction) * stroke
        hold = _u(rng, cfg.hold_offset) * mref_i
        rise = np.clip((stroke - x) / cfg.hold_rise, 0.0, 1.0)
        fall = np.exp(-np.clip(dVr - x, 0.0, None) / cfg.release_fall)
        p[f] += hold * rise * fall
        fi = np.flatnonzero(f)
        truth_r = int(fi[np.argmax(dV[fi] < dVr)])
    idx2 = np.flatnonzero(i2)
    if idx2.size:
        p0 = p[idx2[0] - 1] if idx2[0] > 0 else 0.0
        p[idx2] = p0 * np.exp(-(t[idx2] - t[idx2[0]]) / cfg.idle_tau_s)
    if obj and cfg.passages > 0 and i1.any():
        idx = np.flatnonzero(i1)
        ts, te = t[idx[0]] + 0.8, t[idx[-1]] - 0.8
        slots = np.linspace(ts, te, cfg.passages + 1)
        for k in range(cfg.passages):
            a, b = slots[k], slots[k + 1]
            t_in = a + (b - a) * rng.uniform(0.05, 0.3)
            t_out = a + (b - a) * rng.uniform(0.6, 0.9)
            depth = _u(rng, cfg.insertion_depth_Pa)
            for tc, amp, kind in ((t_in, -depth, "insertion"),
                                  (t_out, cfg.removal_sign * depth * _u(rng, cfg.removal_ratio),
                                   "removal")):
                w = _u(rng, cfg.spike_width_s)
                p[idx] += amp * np.exp(-0.5 * ((t[idx] - tc) / w) ** 2)
                passages.append((int(idx[np.argmin(np.abs(t[idx] - tc))]), float(amp), kind))
    truth_b = None
    if truth_b_vol is not None and truth_b_vol < stroke:
        truth_b = int(np.argmax(d & (dV >= truth_b_vol)))
    p_meas, adc = _measure(p, rng, cfg)
    # Boyle-corrected cavity volume from the measured pressure (SPEC section 7): the
    # syringe moved dV_syr = dV + p/(P_atm - p) V_sys; the correction uses the reading
    V_sys = cfg.system_volume
    dV_syr = dV + p / (P_ATM - p) * V_sys
    dV_meas = dV_syr - p_meas / (P_ATM - p_meas) * V_sys
    meta = {"synthetic": True, "generator": "shellgrip.sensing.synthetic", "seed": seed,
            "sample_rate_Hz": fs, "pump_rate_mL_min": q / ML * 60.0,
            "stroke_mL": stroke / ML, "with_object": bool(obj)}
    extra = {"syringe_dV_mL": dV_syr / ML}
    if cfg.adc:
        extra["adc_raw"] = adc
    truth = GroundTruth(truth_c, truth_b, truth_r, tuple(sorted(passages)))
    meta["ground_truth"] = truth.to_dict()
    return Trial(t, dV_meas, p_meas, phase, extra, meta), truth


def synthetic_grasp(seed: int = 0, curve=None, config: SyntheticConfig | None = None):
    """A SYNTHETIC grasp trial, a reference run of the empty gripper, and the truth.

    Both share the curve and the rig settings; the reference has its own noise (seeded
    from ``seed`` + 10_000_000).  Returns (trial, reference, truth).
    """
    trial, truth = synthetic_trial(curve, config, seed)
    reference, _ = synthetic_trial(curve, config, seed + 10_000_000, with_object=False)
    return trial, reference, truth
