"""Detect contact, buckling, release and passages on a recorded trial (offline).

The trial here is SYNTHETIC (made by shellgrip.sensing.synthetic, with known key points);
with a real rig, point read_trial at the recorded CSV files instead.

    python examples/sensing_offline.py [OUT_DIR]
"""

from __future__ import annotations

import sys
from pathlib import Path

from shellgrip.sensing import detect, read_trial, write_trial
from shellgrip.sensing.plot import plot_detection
from shellgrip.sensing.synthetic import synthetic_grasp


def main(out_dir="sensing_offline_out", seed: int = 0) -> dict:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    trial, reference, truth = synthetic_grasp(seed)
    write_trial(out / "trial.csv", trial)
    write_trial(out / "reference.csv", reference)

    trial = read_trial(out / "trial.csv")  # SI inside: t in s, dV in m^3, p in Pa
    reference = read_trial(out / "reference.csv")
    result = detect(trial, reference)
    for name in ("contact", "buckling", "release"):
        ev, true = getattr(result, name), getattr(truth, name)
        print(f"{name:9s} at sample {ev.index} (t = {ev.t_s:.3f} s, dV = {ev.dV_m3 * 1e6:.2f} mL,"
              f" P = {ev.p_Pa:.0f} Pa); true sample {true}")
    for ev in result.passages:
        print(f"passage   at t = {ev.t_s:.3f} s, amplitude {ev.amplitude_Pa:+.0f} Pa, {ev.kind}")
    plot_detection(trial, reference, result, out / "detection.png")
    return {"errors": {k: getattr(result, k).index - getattr(truth, k)
                       for k in ("contact", "buckling", "release")},
            "kinds": [e.kind for e in result.passages], "plot": str(out / "detection.png")}


if __name__ == "__main__":
    main(*sys.argv[1:2])
