"""Demo step: detection on a SYNTHETIC grasp trial, annotated plot and trial files."""

from __future__ import annotations

from pathlib import Path


def demo_step(out: Path) -> dict:
    """Generate a SYNTHETIC grasp trial and its reference, detect, plot; returns key numbers.

    Writes ``sensing_trial.csv`` / ``.json``, ``sensing_reference.csv`` / ``.json`` and
    ``sensing_detection.png`` into ``out``.
    """
    from shellgrip.sensing.detectors import detect
    from shellgrip.sensing.plot import plot_detection
    from shellgrip.sensing.streaming import StreamingDetector
    from shellgrip.sensing.synthetic import synthetic_grasp
    from shellgrip.sensing.trial import read_trial, write_trial

    out = Path(out)
    trial, reference, truth = synthetic_grasp(seed=0)
    tpath = write_trial(out / "sensing_trial.csv", trial)
    rpath = write_trial(out / "sensing_reference.csv", reference)
    trial, reference = read_trial(tpath), read_trial(rpath)  # what a user would load
    det = detect(trial, reference)
    online = StreamingDetector(reference)
    online.update(trial.t, trial.dV, trial.p, trial.phase)
    online.finish()
    png = out / "sensing_detection.png"
    plot_detection(trial, reference, det, png,
                   title="SYNTHETIC grasp trial: detected key points")

    def err(name):
        ev, t = getattr(det, name), getattr(truth, name)
        return None if ev is None or t is None else ev.index - t

    res = det.to_dict()
    res.pop("settings")
    res.update({
        "synthetic": True,
        "n_samples": trial.n,
        "timing_error_samples": {k: err(k) for k in ("contact", "buckling", "release")},
        "n_true_passages": len(truth.passages),
        "online_equals_offline": online.to_dict() == {
            k: v for k, v in det.to_dict().items()
            if k in ("contact", "buckling", "release", "passages")},
        "buckling_decision_latency_samples": (
            None if online.buckling is None
            else online.buckling.decided_index - online.buckling.index),
        "files": [str(tpath), str(rpath), str(png)],
    })
    return res
