"""Benchmark of the sensing detectors (SPEC section 8, issue 7), on SYNTHETIC trials.

Prints Markdown tables:

1. offline processing of a 30k-sample trial (500 Hz for 60 s), all detectors, and per
   detector (target < 1 s in total);
2. scaling with trial length (the sample rate varied at a fixed 60 s protocol);
3. online throughput, one sample per update() call and in 50-sample chunks, per detector
   (target >= 100k samples/s for contact, release, passage);
4. the online buckling detector: worst and mean time per sample while it is deciding
   (target: keeps up with 1 kHz, i.e. < 1 ms per sample) and its decision latency.

Times are CPU seconds of this process (time.process_time), best of the repeats.

Usage: python benchmarks/bench_sensing.py [--quick]
"""

from __future__ import annotations

import argparse
import gc
import statistics
import time

import numpy as np

from shellgrip.sensing.detectors import (
    BucklingDetector,
    ContactDetector,
    PassageDetector,
    ReleaseDetector,
    detect,
)
from shellgrip.sensing.reference import ReferenceCurve
from shellgrip.sensing.streaming import StreamingDetector
from shellgrip.sensing.synthetic import SyntheticConfig, synthetic_trial


def protocol(rate_hz: float, total_s: float = 60.0) -> SyntheticConfig:
    """Deflate 25 mL at 70 mL/min, hold, inflate, idle: total_s seconds at rate_hz."""
    base = SyntheticConfig(sample_rate_Hz=rate_hz)
    pumped = 2 * base.stroke / base.pump_rate_m3_s
    rest = total_s - pumped
    return SyntheticConfig(sample_rate_Hz=rate_hz, idle_hold_s=0.75 * rest,
                           idle_end_s=0.25 * rest + 0.5 / rate_hz)


#: CPU time of this process: the benchmark machine is shared, and wall-clock times there
#: mostly measure the other jobs; CPU time is what the code costs
clock = time.process_time


def best_of(f, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = clock()
        f()
        times.append(clock() - t0)
    return min(times)


def offline_rows(cfg, seed, repeat):
    trial, _ = synthetic_trial(config=cfg, seed=seed)
    reference, _ = synthetic_trial(config=cfg, seed=seed + 10_000_000, with_object=False)
    ref = ReferenceCurve.from_trial(reference)
    dets = {"contact": ContactDetector().fit(ref), "buckling": BucklingDetector().fit(ref),
            "release": ReleaseDetector().fit(ref), "passage": PassageDetector().fit(ref)}
    row = {"n": trial.n}
    row["total"] = best_of(lambda: detect(trial, reference), repeat)
    for k, d in dets.items():
        row[k] = best_of(lambda d=d: d.predict(trial), repeat)
    row["fit"] = best_of(lambda: BucklingDetector().fit(ref), repeat)
    return row


def online_rate(trial, reference, only, chunk, repeat) -> float:
    def run():
        det = StreamingDetector(reference, only=only)
        if chunk == 1:
            t, dv, p, ph = (trial.t.tolist(), trial.dV.tolist(), trial.p.tolist(),
                            trial.phase.tolist())
            up = det.update
            for i in range(trial.n):
                up(t[i], dv[i], p[i], ph[i])
        else:
            for a in range(0, trial.n, chunk):
                s = slice(a, a + chunk)
                det.update(trial.t[s], trial.dV[s], trial.p[s], trial.phase[s])
        det.finish()
    return trial.n / best_of(run, repeat)


def buckling_online(trial, reference):
    """Per-sample update() times of the buckling stream while deciding, and its latency."""
    det = StreamingDetector(reference, only=("buckling",))
    t, dv, p, ph = trial.t.tolist(), trial.dV.tolist(), trial.p.tolist(), trial.phase.tolist()
    per = []
    for i in range(trial.n):
        t0 = clock()
        det.update(t[i], dv[i], p[i], ph[i])
        dt = clock() - t0
        if ph[i] == "deflate" and det.buckling is None:
            per.append(dt)
        elif det.buckling is not None and not per:
            per.append(dt)
        if det.buckling is not None and ph[i] != "deflate":
            break
    det.finish()
    ev = det.buckling
    return per, (ev.decided_index - ev.index) if ev else None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer repeats and sizes")
    args = ap.parse_args()
    repeat = 1 if args.quick else 3

    print("## 1-2. Offline processing, 60 s protocol (SYNTHETIC), best of", repeat, "\n")
    print("| rate (Hz) | samples | all detectors (s) | contact | buckling | release | passage "
          "| buckling fit (calibration) |")
    print("|---|---|---|---|---|---|---|---|")
    rates = (250, 500, 1000) if args.quick else (250, 500, 1000, 2000)
    for rate in rates:
        r = offline_rows(protocol(rate), 1, repeat)
        print(f"| {rate} | {r['n']} | {r['total']:.3f} | {r['contact']:.3f} | "
              f"{r['buckling']:.3f} | {r['release']:.3f} | {r['passage']:.3f} | "
              f"{r['fit']:.3f} |")

    cfg = protocol(500)
    trial, _ = synthetic_trial(config=cfg, seed=2)
    reference, _ = synthetic_trial(config=cfg, seed=2 + 10_000_000, with_object=False)
    print(f"\n## 3. Online throughput (samples/s), {trial.n}-sample trial, best of {repeat}\n")
    print("| detector | 1 sample per update() | 50-sample chunks |")
    print("|---|---|---|")
    for only in (("contact",), ("release",), ("passage",), ("buckling",),
                 ("contact", "buckling", "release", "passage")):
        a = online_rate(trial, reference, only, 1, repeat)
        b = online_rate(trial, reference, only, 50, repeat)
        name = "+".join(only) if len(only) < 4 else "all four"
        print(f"| {name} | {a:,.0f} | {b:,.0f} |")

    # busy case: each detector fed only the phase it works on, with nothing to find, so it
    # computes its metric on every sample (no early stop)
    empty, _ = synthetic_trial(config=cfg, seed=3, with_object=False)
    seg = {}
    for ph, a, b in empty.segments():
        seg.setdefault(ph, (a, b))  # the first of each phase
    print("\nbusy case (only its own phase, empty gripper: nothing found, no early stop):\n")
    print("| detector | samples | 1 sample per update() | 50-sample chunks |")
    print("|---|---|---|---|")
    for name, ph in (("contact", "deflate"), ("release", "inflate"), ("passage", "idle")):
        a, b = seg[ph]
        part = empty.slice(a, b)
        r1 = online_rate(part, reference, (name,), 1, repeat)
        r50 = online_rate(part, reference, (name,), 50, repeat)
        print(f"| {name} | {part.n} | {r1:,.0f} | {r50:,.0f} |")

    print("\n## 4. Online buckling: time per sample while deciding, decision latency\n")
    # a live loop would freeze the startup heap so that Python's full garbage collections
    # (tens of ms with jax imported by shellgrip) do not land in the sample loop
    gc.collect()
    gc.freeze()
    print("| seed | deflation samples until decided | mean per sample (ms) | p99.9 (ms) | "
          "worst (ms) | latency (samples) | latency (ms at 500 Hz) |")
    print("|---|---|---|---|---|---|---|")
    lat = []
    for seed in range(3 if args.quick else 8):
        tr, _ = synthetic_trial(config=cfg, seed=100 + seed)
        rf, _ = synthetic_trial(config=cfg, seed=100 + seed + 10_000_000, with_object=False)
        per, latency = buckling_online(tr, rf)
        lat.append(latency)
        print(f"| {100 + seed} | {len(per)} | {1e3 * statistics.mean(per):.3f} | "
              f"{1e3 * np.percentile(per, 99.9):.3f} | {1e3 * max(per):.3f} | {latency} | "
              f"{2 * latency} |")
    print(f"\nbuckling decision latency: mean {np.mean(lat):.0f}, max {max(lat)} samples")
    # the distribution over more trials, from the offline form (the same decision rule)
    n = 10 if args.quick else 40
    lats = []
    for seed in range(n):
        tr, _ = synthetic_trial(config=cfg, seed=200 + seed)
        rf, _ = synthetic_trial(config=cfg, seed=200 + seed + 10_000_000, with_object=False)
        det = BucklingDetector().fit(rf)
        b = tr.segments()[0][2]
        i, decided = det.locate(tr, 0, b)
        lats.append(decided - i)
    q = np.percentile(lats, [50, 90, 100])
    print(f"over {n} more trials: median {q[0]:.0f}, 90th percentile {q[1]:.0f}, "
          f"max {q[2]:.0f} samples")


if __name__ == "__main__":
    main()
