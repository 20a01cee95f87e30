"""Evaluation of the detectors on many SYNTHETIC trials with known key points.

For each trial a fresh reference (its own noise) and a trial are generated
(:mod:`~shellgrip.sensing.synthetic`); a fraction of the trials has no object (no contact,
no release, no passages) so false alarms are measured too.  Per key point:

* detection rate: detections within ``tolerance`` samples of a true key point / true ones;
* false alarms: detections with no true key point within the tolerance (counting the
  empty-gripper trials' contacts, releases and passages);
* timing error (detected - true) in samples and seconds: mean, standard deviation, and
  largest magnitude, over the detected ones.

Passages are matched one to one to the nearest true spike; their kind accuracy and the
relative amplitude error are reported as well.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from shellgrip.sensing.detectors import DetectorSettings, detect
from shellgrip.sensing.synthetic import SyntheticConfig, synthetic_trial

KEY_POINTS = ("contact", "buckling", "release", "passage")


@dataclass(frozen=True)
class KeyPointScore:
    """Scores of one key point over the evaluated trials (sample errors: detected - true)."""

    name: str
    n_true: int
    n_detected: int
    detection_rate: float
    false_alarms: int
    error_mean_samples: float
    error_std_samples: float
    error_max_abs_samples: float
    error_mean_s: float
    error_max_abs_s: float
    kind_accuracy: float | None = None
    amplitude_rel_error_mean: float | None = None


@dataclass(frozen=True)
class Evaluation:
    n_trials: int
    n_with_object: int
    tolerance_samples: int
    sample_rate_Hz: float
    scores: tuple[KeyPointScore, ...]
    settings: DetectorSettings

    def to_dict(self) -> dict:
        return {"n_trials": self.n_trials, "n_with_object": self.n_with_object,
                "tolerance_samples": self.tolerance_samples,
                "sample_rate_Hz": self.sample_rate_Hz,
                "key_points": {s.name: asdict(s) for s in self.scores},
                "settings": asdict(self.settings), "synthetic": True}

    def table(self) -> str:
        """A Markdown table of the scores."""
        head = ("| key point | true | detected | rate | false alarms | error mean (samples) | "
                "error std | max abs error | max abs error (ms) |")
        rows = [head, "|" + "---|" * 9]
        for s in self.scores:
            rows.append(f"| {s.name} | {s.n_true} | {s.n_detected} | {s.detection_rate:.3f} | "
                        f"{s.false_alarms} | {s.error_mean_samples:+.2f} | "
                        f"{s.error_std_samples:.2f} | {s.error_max_abs_samples:.0f} | "
                        f"{1e3 * s.error_max_abs_s:.1f} |")
        extra = [s for s in self.scores if s.kind_accuracy is not None]
        for s in extra:
            rows.append(f"\npassages: kind accuracy {s.kind_accuracy:.3f}, mean relative "
                        f"amplitude error {s.amplitude_rel_error_mean:+.3f}")
        return "\n".join(rows)


def _score(name, n_true, errors, false_alarms, fs, kinds=None, amp_err=None) -> KeyPointScore:
    e = np.asarray(errors, dtype=float)
    nd = int(e.size)

    def stat(f):
        return float(f(e)) if nd else float("nan")

    return KeyPointScore(
        name, int(n_true), nd, nd / n_true if n_true else float("nan"), int(false_alarms),
        stat(np.mean), stat(np.std), stat(lambda v: np.max(np.abs(v))),
        stat(np.mean) / fs, stat(lambda v: np.max(np.abs(v))) / fs,
        None if kinds is None else (float(np.mean(kinds)) if kinds else float("nan")),
        None if amp_err is None else (float(np.mean(amp_err)) if amp_err else float("nan")))


def evaluate(n_trials: int = 50, seed: int = 0, object_fraction: float = 0.8,
             tolerance: int = 50, settings: DetectorSettings | None = None,
             config: SyntheticConfig | None = None, curve=None, progress=None) -> Evaluation:
    """Run :func:`~shellgrip.sensing.detectors.detect` over ``n_trials`` SYNTHETIC trials.

    Trial k uses seed ``seed + k`` and has an object when k < object_fraction x n_trials
    (rounded).  tolerance: matching window, samples.  progress: optional callable(k, n).
    """
    if n_trials < 1:
        raise ValueError(f"n_trials must be >= 1, got {n_trials}")
    if not (0.0 <= object_fraction <= 1.0):
        raise ValueError(f"object_fraction must be in [0, 1], got {object_fraction}")
    settings = settings or DetectorSettings()
    cfg = config or SyntheticConfig()
    n_obj = int(round(object_fraction * n_trials))
    errs = {k: [] for k in KEY_POINTS}
    n_true = dict.fromkeys(KEY_POINTS, 0)
    fa = dict.fromkeys(KEY_POINTS, 0)
    kinds, amp_err = [], []
    for k in range(n_trials):
        s = seed + k
        trial, truth = synthetic_trial(curve, cfg, s, with_object=k < n_obj)
        reference, _ = synthetic_trial(curve, cfg, s + 10_000_000, with_object=False)
        d = detect(trial, reference, settings)
        for name in ("contact", "buckling", "release"):
            t = getattr(truth, name)
            ev = getattr(d, name)
            if t is not None:
                n_true[name] += 1
            if ev is None:
                continue
            if t is not None and abs(ev.index - t) <= tolerance:
                errs[name].append(ev.index - t)
            else:
                fa[name] += 1
        # passages: greedy one-to-one nearest matching
        det = list(d.passages)
        n_true["passage"] += len(truth.passages)
        for i, amp, kind in truth.passages:
            if not det:
                break
            j = int(np.argmin([abs(e.index - i) for e in det]))
            if abs(det[j].index - i) <= tolerance:
                ev = det.pop(j)
                errs["passage"].append(ev.index - i)
                kinds.append(ev.kind == kind)
                amp_err.append((abs(ev.amplitude_Pa) - abs(amp)) / abs(amp))
        fa["passage"] += len(det)
        if progress is not None:
            progress(k + 1, n_trials)
    fs = cfg.sample_rate_Hz
    scores = tuple(
        _score(name, n_true[name], errs[name], fa[name], fs,
               kinds if name == "passage" else None, amp_err if name == "passage" else None)
        for name in KEY_POINTS)
    return Evaluation(n_trials, n_obj, int(tolerance), fs, scores, settings)
