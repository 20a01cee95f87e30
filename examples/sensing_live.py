"""Online detection while a trial is recorded, sample by sample (as on the rig).

Each sample is written to disk through TrialWriter (fsync'ed about once a second) and fed
to StreamingDetector, which emits events as soon as they are certain.  The samples come
from a SYNTHETIC trial here; on the rig they come from the sensor and pump.

    python examples/sensing_live.py [OUT_DIR]
"""

from __future__ import annotations

import sys
from pathlib import Path

from shellgrip.sensing import StreamingDetector, TrialWriter
from shellgrip.sensing.synthetic import synthetic_grasp


def main(out_dir="sensing_live_out", seed: int = 0) -> dict:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    trial, reference, _ = synthetic_grasp(seed)
    det = StreamingDetector(reference)
    latencies = {}
    with TrialWriter(out / "live.csv", metadata={"synthetic": True}) as rec:
        for i in range(trial.n):
            t, dV, p, ph = float(trial.t[i]), float(trial.dV[i]), float(trial.p[i]), \
                str(trial.phase[i])
            rec.write(t, dV, p, ph)
            for ev in det.update(t, dV, p, ph):
                lag = ev.decided_index - ev.index
                latencies.setdefault(ev.type, lag)
                print(f"t = {t:7.3f} s: {ev.type} at t = {ev.t_s:.3f} s "
                      f"({lag} samples ago){' ' + ev.kind if ev.kind else ''}")
        for ev in det.finish():
            print(f"end of trial: {ev.type} at t = {ev.t_s:.3f} s")
    return {"latencies": latencies, "events": [e.type for e in det.events],
            "recorded": str(out / "live.csv")}


if __name__ == "__main__":
    main(*sys.argv[1:2])
