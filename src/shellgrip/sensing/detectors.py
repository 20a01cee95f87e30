"""Offline key-point detectors (SPEC section 8): contact, buckling, release, passages.

Each detector is a small estimator in the style of ruptures: explicit keyword
hyperparameters (defaults from SPEC section 8), ``fit(reference)`` (a
:class:`~shellgrip.sensing.reference.ReferenceCurve` or a reference
:class:`~shellgrip.sensing.trial.Trial`) and ``predict(trial) -> list[Event]``, one event at
most per pumping segment of the trial (the segments are the runs of equal ``phase``).
Index convention: an event's ``index`` is a sample index into the trial.

* :class:`ContactDetector` — D_contact = (Pref - P) / mean(Pref) on deflation, Pref the
  reference deflation curve at the trial's volume and the mean over the whole reference
  deflation; centred ``window``-point moving mean (MATLAB convention); contact is the first
  sample where it exceeds ``threshold``.
* :class:`BucklingDetector` — change point in the P-V slope: exact penalised optimal
  partitioning (:mod:`~shellgrip.sensing.changepoint`) of the deflation from the volume
  ``mask_fraction`` x stroke on (the first quarter of the stroke is masked so contact
  transients are not flagged); ``cost='linear'`` fits a separate line P = a + b dV per
  segment (a change of dP/dV), ``cost='mean'`` segments the ``window``-point least-squares
  slope dP/dV by its mean.  The buckling point is the first change.  ``penalty`` (Pa^2
  for 'linear', (Pa/mL)^2 for 'mean') defaults to a calibration on the reference:
  ``calibration_fraction`` x the cost reduction that the best single change point brings
  to the reference's own (unmasked) deflation — the reference buckles too, so this is the
  scale of a buckling snap in this rig.  Decision rule (the same offline and online, so
  both agree exactly): the partition is extended sample by sample from the mask on, and
  the buckling point is decided at the first sample where every possible first change of
  the final optimal partition lies within ``certainty_tolerance`` samples (see
  :meth:`~shellgrip.sensing.changepoint.OptimalPartition.first_change_bounds`); it is then
  the first change of the optimal partition of the data so far.  The optimum over the whole
  deflation is guaranteed to be within that tolerance of it; tolerance 0 makes the answer
  exactly the whole-deflation optimum at the price of a longer wait.
* :class:`ReleaseDetector` — D_release = (P - Pref) / mean(Pref) on inflation (reference
  inflation curve and its mean), centred moving mean; release is the first sample where
  the metric is below ``threshold`` while the least-squares slope of D_release over the
  same ``window`` points is negative (and, with ``require_above_first``, after the metric
  has reached threshold + ``arm_margin`` in this segment: it must *fall* below it).
* :class:`PassageDetector` — spikes during idle phases: excursion e = P - baseline, the
  baseline a centred moving median over ``baseline_window`` samples; a spike is a run of
  |e| > threshold of one sign (runs of the same sign closer than ``min_gap`` samples
  merge); its index is the sample of largest |e| and its amplitude that signed e; only
  samples at least half a baseline window from the idle segment's ends count.  Kind:
  'insertion' (the deeper spike, SPEC section 8) if |amplitude| >= ``insertion_depth_Pa``
  when given, else if |amplitude| >= ``insertion_ratio`` x the deepest spike of the same
  idle segment; otherwise 'removal'.

:func:`detect` runs all four with one :class:`DetectorSettings`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from shellgrip.sensing.changepoint import OptimalPartition
from shellgrip.sensing.reference import ReferenceCurve
from shellgrip.sensing.signal import movmean, prefix_sum, window_slope
from shellgrip.sensing.trial import ML, Trial

#: the ADC count of the MPXV5004DP on a 10-bit Arduino ADC, Pa (RIG.md)
ADC_COUNT_PA = 5000.0 / 1024.0


@dataclass(frozen=True)
class Event:
    """A key point.  ``type`` is 'contact', 'buckling', 'release' or 'passage'.

    index: sample index in the trial; t_s (s), dV_m3 (m^3), p_Pa (Pa) at that sample.
    Passages also carry amplitude_Pa (signed excursion from the idle baseline) and kind
    ('insertion' or 'removal').  decided_index: for streaming detection, the sample index
    at which the event became certain (latency = decided_index - index), else None.
    """

    type: str
    index: int
    t_s: float
    dV_m3: float
    p_Pa: float
    amplitude_Pa: float | None = None
    kind: str | None = None
    decided_index: int | None = None

    def to_dict(self) -> dict:
        """The JSON form of the ``shellgrip detect`` output."""
        if self.type == "passage":
            return {"index": self.index, "t_s": self.t_s, "amplitude_Pa": self.amplitude_Pa,
                    "kind": self.kind}
        return {"index": self.index, "t_s": self.t_s, "dV_mL": self.dV_m3 / ML,
                "p_Pa": self.p_Pa}

    def same_as(self, other: Event) -> bool:
        """Equal apart from decided_index (offline vs streaming comparison)."""
        a, b = asdict(self), asdict(other)
        a.pop("decided_index")
        b.pop("decided_index")
        return a == b


def make_event(trial_or_arrays, type_: str, i: int, **kw) -> Event:
    t, dV, p = trial_or_arrays
    return Event(type_, int(i), float(t[i]), float(dV[i]), float(p[i]), **kw)


def _as_reference(ref) -> ReferenceCurve:
    if isinstance(ref, ReferenceCurve):
        return ref
    if isinstance(ref, Trial):
        return ReferenceCurve.from_trial(ref)
    raise TypeError(f"reference must be a ReferenceCurve or a Trial, got {type(ref).__name__}")


def _check_window(window) -> int:
    if isinstance(window, bool) or int(window) != window or window < 2:
        raise ValueError(f"window must be an integer >= 2, got {window!r}")
    return int(window)


def _check_pos(name, v, allow_none=False, allow_zero=False):
    if v is None and allow_none:
        return None
    v = float(v)
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
    return v


def _segments(trial: Trial, phase: str):
    return [(a, b) for ph, a, b in trial.segments() if ph == phase]


class _Detector:
    _fitted_attr = "reference_"

    def _require_fit(self):
        if getattr(self, self._fitted_attr, None) is None:
            raise ValueError(f"{type(self).__name__} is not fitted: call fit(reference) first")

    def get_params(self) -> dict:
        return {k: getattr(self, k) for k in self._params}


# -- contact --------------------------------------------------------------------------------
class ContactDetector(_Detector):
    """Contact during deflation from D_contact (see the module docstring).

    threshold: D_contact level (dimensionless, SPEC default 0.03); window: moving-mean
    length in samples (SPEC default 30; MATLAB even-window convention).
    """

    _params = ("threshold", "window")

    def __init__(self, threshold: float = 0.03, window: int = 30):
        self.threshold = float(threshold)
        if not math.isfinite(self.threshold):
            raise ValueError(f"threshold must be finite, got {threshold!r}")
        self.window = _check_window(window)
        self.reference_: ReferenceCurve | None = None

    def fit(self, reference) -> ContactDetector:
        ref = _as_reference(reference)
        ref.interpolator("deflate")
        self.reference_ = ref
        return self

    def raw_metric(self, trial: Trial, a: int, b: int) -> np.ndarray:
        ref = self.reference_
        pref = ref.pressure("deflate", trial.dV[a:b])
        return (pref - trial.p[a:b]) / ref.mean("deflate")

    def metric(self, trial: Trial) -> np.ndarray:
        """Smoothed D_contact, (n,), NaN outside deflation."""
        self._require_fit()
        out = np.full(trial.n, np.nan)
        for a, b in _segments(trial, "deflate"):
            out[a:b] = movmean(self.raw_metric(trial, a, b), self.window)
        return out

    def predict(self, trial: Trial) -> list[Event]:
        self._require_fit()
        m = self.metric(trial)
        events = []
        arrays = (trial.t, trial.dV, trial.p)
        for a, b in _segments(trial, "deflate"):
            hit = np.flatnonzero(m[a:b] > self.threshold)
            if hit.size:
                events.append(make_event(arrays, "contact", a + int(hit[0])))
        return events


# -- release --------------------------------------------------------------------------------
class ReleaseDetector(_Detector):
    """Release during inflation from D_release (see the module docstring).

    threshold: D_release level (dimensionless; default 0.03, the contact level: SPEC
    section 8 leaves it "preset"); window: moving-mean and slope window, samples (30);
    require_above_first: accept a crossing only after the metric has reached threshold +
    arm_margin in this inflation segment, i.e. it must *fall* below the threshold (False:
    the literal "below threshold with negative slope" rule of the original MATLAB, which can
    fire on noise at the start, or just after a slow upward crossing when arm_margin = 0).
    """

    _params = ("threshold", "window", "require_above_first", "arm_margin")

    def __init__(self, threshold: float = 0.03, window: int = 30,
                 require_above_first: bool = True, arm_margin: float = 0.01):
        self.threshold = float(threshold)
        if not math.isfinite(self.threshold):
            raise ValueError(f"threshold must be finite, got {threshold!r}")
        self.window = _check_window(window)
        self.require_above_first = bool(require_above_first)
        self.arm_margin = _check_pos("arm_margin", arm_margin, allow_zero=True)
        self.reference_: ReferenceCurve | None = None

    def fit(self, reference) -> ReleaseDetector:
        ref = _as_reference(reference)
        ref.interpolator("inflate")
        self.reference_ = ref
        return self

    def raw_metric(self, trial: Trial, a: int, b: int) -> np.ndarray:
        ref = self.reference_
        pref = ref.pressure("inflate", trial.dV[a:b])
        return (trial.p[a:b] - pref) / ref.mean("inflate")

    def metric(self, trial: Trial) -> tuple[np.ndarray, np.ndarray]:
        """Smoothed D_release and its window slope (per sample), (n,) each, NaN elsewhere."""
        self._require_fit()
        m = np.full(trial.n, np.nan)
        s = np.full(trial.n, np.nan)
        for a, b in _segments(trial, "inflate"):
            raw = self.raw_metric(trial, a, b)
            m[a:b] = movmean(raw, self.window)
            s[a:b] = window_slope(raw, self.window)
        return m, s

    def predict(self, trial: Trial) -> list[Event]:
        self._require_fit()
        m, s = self.metric(trial)
        events = []
        arrays = (trial.t, trial.dV, trial.p)
        for a, b in _segments(trial, "inflate"):
            ms, ss = m[a:b], s[a:b]
            ok = (ms < self.threshold) & (ss < 0)
            if self.require_above_first:
                above = ms >= self.threshold + self.arm_margin
                armed = np.concatenate(([False], np.cumsum(above)[:-1] > 0))
                ok &= armed
            hit = np.flatnonzero(ok)
            if hit.size:
                events.append(make_event(arrays, "release", a + int(hit[0])))
        return events


# -- buckling -------------------------------------------------------------------------------
def _buckling_signal(cost: str, window: int, dV: np.ndarray, p: np.ndarray):
    """(y, x) fed to the partition: P against dV in mL ('linear') or the window slope in
    Pa/mL ('mean')."""
    x = dV / ML
    if cost == "linear":
        return p, x
    y = window_slope(p, window, x)
    # a window whose volumes all coincide (pump stalled) has no slope: carry the last one
    if np.isnan(y).any():
        good = ~np.isnan(y)
        if not good.any():
            return np.zeros_like(p), None
        idx = np.maximum.accumulate(np.where(good, np.arange(y.size), 0))
        y = y[idx]
        y[: int(np.argmax(good))] = y[int(np.argmax(good))]
    return y, None


def local_change_gain(y, x=None, cost: str = "linear", half_window: int = 250,
                      min_size: int = 2) -> np.ndarray:
    """Cost reduction from one change at c within the local window [c - L, c + L):

        G(c) = C(c - L, c + L) - C(c - L, c) - C(c, c + L),   L = half_window,

    for every c with a full window, (n - 2L + 1,) (empty if the signal is shorter).  A kink
    gives a gain growing like L^3 (slope jump)^2, smooth curvature only like L^5 (P'')^2,
    so the largest local gain of a reference deflation is its buckling.
    """
    y = np.asarray(y, dtype=float)
    n = y.size
    L = int(half_window)
    if L < min_size or n < 2 * L:
        return np.empty(0)
    op = OptimalPartition(0.0, cost, min_size)
    xv = np.zeros(n) if x is None else np.asarray(x, dtype=float)
    xs, ys = xv - xv[0], y - y[0]
    S = np.vstack([prefix_sum(v) for v in (xs, ys, xs * xs, xs * ys, ys * ys)])
    c = np.arange(L, n - L + 1)
    kL = np.full(c.size, float(L))
    whole = op._cost_from(S[:, c - L], 2 * kL, S[:, c + L])
    left = op._cost_from(S[:, c - L], kL, S[:, c])
    right = op._cost_from(S[:, c], kL, S[:, c + L])
    return np.maximum(whole - left - right, 0.0)


class BucklingDetector(_Detector):
    """Buckling (grasp) during deflation: first change of the P-V slope (module doc).

    penalty: change penalty (Pa^2 for cost 'linear', (Pa/mL)^2 for 'mean'); None
    calibrates it at fit() as calibration_fraction x the largest local single-change gain
    (:func:`local_change_gain`, half-window calibration_window samples) of the reference's
    unmasked deflation, i.e. a fraction of the reference's own buckling snap.  cost:
    'linear' or 'mean'.  mask_fraction: the masked start of the stroke, as a fraction of
    the reference's stroke (SPEC: a quarter).
    window: slope window for cost 'mean', samples.  min_size: shortest segment, samples.
    certainty_tolerance: decision rule (module docstring), samples.
    """

    _params = ("penalty", "cost", "mask_fraction", "calibration_fraction",
               "calibration_window", "window", "min_size", "certainty_tolerance")

    def __init__(self, penalty: float | None = None, cost: str = "linear",
                 mask_fraction: float = 0.25, calibration_fraction: float = 0.01,
                 calibration_window: int = 250, window: int = 30, min_size: int = 2,
                 certainty_tolerance: int = 10):
        if cost not in ("linear", "mean"):
            raise ValueError(f"cost must be 'linear' or 'mean', got {cost!r}")
        self.penalty = _check_pos("penalty", penalty, allow_none=True)
        self.cost = cost
        self.mask_fraction = float(mask_fraction)
        if not (0.0 <= self.mask_fraction < 1.0):
            raise ValueError(f"mask_fraction must be in [0, 1), got {mask_fraction!r}")
        self.calibration_fraction = _check_pos("calibration_fraction", calibration_fraction)
        self.calibration_window = _check_window(calibration_window)
        self.window = _check_window(window)
        if isinstance(min_size, bool) or int(min_size) != min_size or min_size < 2:
            raise ValueError(f"min_size must be an integer >= 2, got {min_size!r}")
        self.min_size = int(min_size)
        if isinstance(certainty_tolerance, bool) or int(certainty_tolerance) != \
                certainty_tolerance or certainty_tolerance < 0:
            raise ValueError(f"certainty_tolerance must be an integer >= 0, got "
                             f"{certainty_tolerance!r}")
        self.certainty_tolerance = int(certainty_tolerance)
        self.reference_: ReferenceCurve | None = None
        self.penalty_: float | None = None
        self.mask_volume_: float | None = None

    def fit(self, reference) -> BucklingDetector:
        ref = _as_reference(reference)
        self.reference_ = ref
        self.mask_volume_ = self.mask_fraction * ref.stroke
        if self.penalty is not None:
            self.penalty_ = self.penalty
        else:
            self.penalty_ = self.calibrate(ref)
        return self

    def calibrate(self, reference) -> float:
        """Penalty from the reference: calibration_fraction x its largest local gain."""
        ref = _as_reference(reference)
        dV, p = ref.deflate_raw
        keep = dV >= self.mask_fraction * ref.stroke
        y, x = _buckling_signal(self.cost, self.window, dV[keep], p[keep])
        gains = local_change_gain(y, x, self.cost, self.calibration_window, self.min_size)
        gain = float(gains.max()) if gains.size else 0.0
        if not gain > 0:
            raise ValueError(f"cannot calibrate the buckling penalty: the reference's unmasked "
                             f"deflation ({y.size} samples) shows no change over windows of "
                             f"2 x {self.calibration_window} samples; give the penalty "
                             "explicitly or a lower calibration_window")
        return self.calibration_fraction * gain

    def region(self, trial: Trial, a: int, b: int) -> int | None:
        """First sample of the unmasked part of deflation segment [a, b), or None."""
        past = np.flatnonzero(trial.dV[a:b] >= self.mask_volume_)
        return a + int(past[0]) if past.size else None

    def new_partition(self) -> OptimalPartition:
        self._require_fit()
        return OptimalPartition(self.penalty_, self.cost, self.min_size)

    def decided(self, op: OptimalPartition) -> int | None:
        """The decision rule: the first change (index into the region) once decided."""
        b = op.first_change_bounds()
        if b is None or b[1] - b[0] > self.certainty_tolerance:
            return None
        if b[0] >= op.n - self.min_size + 1:  # only the newest samples: not a change yet
            return None
        return op.changes()[0]

    def locate(self, trial: Trial, a: int, b: int):
        """Buckling index in deflation segment [a, b) (None if no change) and the sample
        index at which it was decided (b - 1 if only at the end of the segment)."""
        r = self.region(trial, a, b)
        if r is None:
            return None, b - 1
        y, x = _buckling_signal(self.cost, self.window, trial.dV[r:b], trial.p[r:b])
        op = self.new_partition()
        for k in range(b - r):
            op.push(float(y[k]), 0.0 if x is None else float(x[k]))
            c = self.decided(op)
            if c is not None:
                return r + c, r + k
        ch = op.changes()
        return (r + ch[0] if ch else None), b - 1

    def predict(self, trial: Trial) -> list[Event]:
        self._require_fit()
        events = []
        arrays = (trial.t, trial.dV, trial.p)
        for a, b in _segments(trial, "deflate"):
            i, _ = self.locate(trial, a, b)
            if i is not None:
                events.append(make_event(arrays, "buckling", i))
        return events


# -- passages -------------------------------------------------------------------------------
def find_spikes(e: np.ndarray, threshold: float, min_gap: int) -> list[tuple[int, int, int]]:
    """Spikes of an excursion signal e: (start, stop_exclusive, peak) per spike, in order.

    A spike is a run of samples with |e| > threshold of one sign; consecutive runs of the
    same sign with fewer than min_gap samples between them merge.
    """
    sgn = np.where(e > threshold, 1, np.where(e < -threshold, -1, 0))
    if not sgn.any():
        return []
    change = np.flatnonzero(np.diff(sgn) != 0) + 1
    starts = np.concatenate(([0], change))
    stops = np.concatenate((change, [sgn.size]))
    runs = [(int(a), int(b), int(sgn[a])) for a, b in zip(starts, stops, strict=True)
            if sgn[a] != 0]
    merged: list[list[int]] = []
    for a, b, s in runs:
        if merged and merged[-1][2] == s and a - merged[-1][1] < min_gap:
            merged[-1][1] = b
        else:
            merged.append([a, b, s])
    out = []
    for a, b, _ in merged:
        out.append((a, b, a + int(np.argmax(np.abs(e[a:b])))))
    return out


def classify_passages(amplitudes, insertion_depth_Pa: float | None,
                      insertion_ratio: float) -> list[str]:
    """'insertion' or 'removal' per spike of one idle segment (module docstring rule)."""
    amps = np.abs(np.asarray(amplitudes, dtype=float))
    if amps.size == 0:
        return []
    cut = insertion_depth_Pa if insertion_depth_Pa is not None else \
        insertion_ratio * float(amps.max())
    return ["insertion" if a >= cut else "removal" for a in amps]


class PassageDetector(_Detector):
    """Pressure spikes during idle phases (module docstring).

    threshold_Pa: spike threshold on |P - baseline|, Pa; None calibrates it at fit() as
    max(min_threshold_Pa, k_sigma x the reference's idle noise).  baseline_window: moving
    median length, samples (odd recommended; 501 = 1 s at 500 Hz; spikes must be shorter
    than half of it).  min_gap: samples that separate two spikes of the same sign.
    insertion_depth_Pa / insertion_ratio: the kind rule.
    """

    _fitted_attr = "threshold_"
    _params = ("threshold_Pa", "k_sigma", "min_threshold_Pa", "baseline_window", "min_gap",
               "insertion_depth_Pa", "insertion_ratio")

    def __init__(self, threshold_Pa: float | None = None, k_sigma: float = 8.0,
                 min_threshold_Pa: float = 3 * ADC_COUNT_PA, baseline_window: int = 501,
                 min_gap: int = 10, insertion_depth_Pa: float | None = None,
                 insertion_ratio: float = 0.8):
        self.threshold_Pa = _check_pos("threshold_Pa", threshold_Pa, allow_none=True)
        self.k_sigma = _check_pos("k_sigma", k_sigma)
        self.min_threshold_Pa = _check_pos("min_threshold_Pa", min_threshold_Pa)
        self.baseline_window = _check_window(baseline_window)
        if isinstance(min_gap, bool) or int(min_gap) != min_gap or min_gap < 1:
            raise ValueError(f"min_gap must be an integer >= 1, got {min_gap!r}")
        self.min_gap = int(min_gap)
        self.insertion_depth_Pa = _check_pos("insertion_depth_Pa", insertion_depth_Pa,
                                             allow_none=True)
        self.insertion_ratio = float(insertion_ratio)
        if not (0 < self.insertion_ratio <= 1):
            raise ValueError(f"insertion_ratio must be in (0, 1], got {insertion_ratio!r}")
        self.reference_: ReferenceCurve | None = None
        self.threshold_: float | None = None

    def fit(self, reference=None) -> PassageDetector:
        """Calibrate the threshold on the reference's idle noise (a reference is optional
        when threshold_Pa is given)."""
        ref = None if reference is None else _as_reference(reference)
        if self.threshold_Pa is not None:
            self.threshold_ = self.threshold_Pa
        else:
            noise = ref.idle_noise_Pa if ref is not None else float("nan")
            k_noise = self.k_sigma * noise if math.isfinite(noise) else 0.0
            self.threshold_ = max(self.min_threshold_Pa, k_noise)
        self.reference_ = ref
        return self

    def excursion(self, trial: Trial) -> np.ndarray:
        """P - moving-median baseline, (n,) Pa, on idle samples whose whole baseline window
        lies in the idle segment; NaN elsewhere.

        Half a window at each end of an idle segment is left out: there a shrinking
        window is one-sided, and the relaxation right after the pump stops would bias the
        baseline by more than a small spike.
        """
        out = np.full(trial.n, np.nan)
        k = self.baseline_window
        for a, b in _segments(trial, "idle"):
            if b - a < k:
                continue
            p = trial.p[a:b]
            lo, hi = k // 2, (b - a) - (k - 1 - k // 2)
            # full windows only (row r of the view covers [r, r + k), centred on r + k // 2)
            med = np.median(sliding_window_view(p, k), axis=1)
            out[a + lo:a + hi] = p[lo:hi] - med
        return out

    def predict(self, trial: Trial) -> list[Event]:
        self._require_fit()
        e = self.excursion(trial)
        events = []
        arrays = (trial.t, trial.dV, trial.p)
        for a, b in _segments(trial, "idle"):
            seg = e[a:b]
            ok = np.flatnonzero(np.isfinite(seg))
            if ok.size == 0:
                continue
            lo = int(ok[0])
            spikes = [(s0 + lo, s1 + lo, pk + lo) for s0, s1, pk in
                      find_spikes(seg[lo:int(ok[-1]) + 1], self.threshold_, self.min_gap)]
            amps = [float(e[a + pk]) for _, _, pk in spikes]
            kinds = classify_passages(amps, self.insertion_depth_Pa, self.insertion_ratio)
            for (_, _, pk), amp, kind in zip(spikes, amps, kinds, strict=True):
                events.append(make_event(arrays, "passage", a + pk, amplitude_Pa=amp,
                                         kind=kind))
        return events


# -- all together ---------------------------------------------------------------------------
@dataclass(frozen=True)
class DetectorSettings:
    """All hyperparameters of the four detectors, with SPEC section 8 defaults."""

    contact_threshold: float = 0.03
    release_threshold: float = 0.03
    window: int = 30
    require_above_first: bool = True
    arm_margin: float = 0.01
    buckling_penalty: float | None = None
    buckling_cost: str = "linear"
    mask_fraction: float = 0.25
    calibration_fraction: float = 0.01
    calibration_window: int = 250
    min_size: int = 2
    certainty_tolerance: int = 10
    passage_threshold_Pa: float | None = None
    k_sigma: float = 8.0
    min_threshold_Pa: float = 3 * ADC_COUNT_PA
    baseline_window: int = 501
    min_gap: int = 10
    insertion_depth_Pa: float | None = None
    insertion_ratio: float = 0.8

    @classmethod
    def from_kwargs(cls, **kw) -> DetectorSettings:
        names = {f.name for f in fields(cls)}
        bad = sorted(set(kw) - names)
        if bad:
            raise ValueError(f"unknown detector setting(s) {bad}; known: {sorted(names)}")
        return cls(**kw)

    def build(self):
        """(ContactDetector, BucklingDetector, ReleaseDetector, PassageDetector), unfitted."""
        return (ContactDetector(self.contact_threshold, self.window),
                BucklingDetector(self.buckling_penalty, self.buckling_cost, self.mask_fraction,
                                 self.calibration_fraction, self.calibration_window,
                                 self.window, self.min_size, self.certainty_tolerance),
                ReleaseDetector(self.release_threshold, self.window, self.require_above_first,
                                self.arm_margin),
                PassageDetector(self.passage_threshold_Pa, self.k_sigma, self.min_threshold_Pa,
                                self.baseline_window, self.min_gap, self.insertion_depth_Pa,
                                self.insertion_ratio))


@dataclass(frozen=True)
class Detection:
    """Result of :func:`detect`: first contact/buckling/release (or None), all passages,
    every event, the metric traces (n,) for plots, and the settings used."""

    contact: Event | None
    buckling: Event | None
    release: Event | None
    passages: tuple[Event, ...]
    events: tuple[Event, ...]
    traces: dict = field(repr=False)
    settings: DetectorSettings
    buckling_penalty: float
    passage_threshold_Pa: float

    def to_dict(self) -> dict:
        """The ``shellgrip detect --json`` object."""
        def f(e):
            return None if e is None else e.to_dict()

        return {"contact": f(self.contact), "buckling": f(self.buckling),
                "release": f(self.release), "passages": [e.to_dict() for e in self.passages],
                "buckling_penalty": self.buckling_penalty,
                "passage_threshold_Pa": self.passage_threshold_Pa,
                "settings": asdict(self.settings)}


def _first(events):
    return events[0] if events else None


def detect(trial: Trial, reference, settings: DetectorSettings | None = None,
           **kw) -> Detection:
    """Run the four detectors offline on ``trial`` against ``reference``.

    reference: ReferenceCurve or a reference Trial; settings or keyword settings
    (:class:`DetectorSettings` field names).  Detection needs a reference with a deflation
    curve; release detection needs its inflation curve (skipped if it has none).
    """
    if settings is None:
        settings = DetectorSettings.from_kwargs(**kw)
    elif kw:
        raise ValueError("give settings or keyword settings, not both")
    ref = _as_reference(reference)
    contact, buckling, release, passage = settings.build()
    contact.fit(ref)
    buckling.fit(ref)
    passage.fit(ref)
    ev_c = contact.predict(trial)
    ev_b = buckling.predict(trial)
    traces = {"contact": contact.metric(trial), "excursion": passage.excursion(trial)}
    ev_r: list[Event] = []
    if ref.has("inflate"):
        release.fit(ref)
        ev_r = release.predict(trial)
        traces["release"], traces["release_slope"] = release.metric(trial)
    ev_p = passage.predict(trial)
    events = tuple(sorted(ev_c + ev_b + ev_r + ev_p, key=lambda e: (e.index, e.type)))
    return Detection(_first(ev_c), _first(ev_b), _first(ev_r), tuple(ev_p), events, traces,
                     settings, float(buckling.penalty_), float(passage.threshold_))
