"""Rig benchmarks: driver latency, sensor-stream throughput, trial accuracy vs speedup.

Run: ``python benchmarks/bench_rig.py``.  Prints three tables:

1. PHD Ultra command round trip through ``socket://`` to the simulator (ms);
2. sensor stream: samples parsed vs expected at 200-500 Hz and clock speedups 1-8;
3. a simulated reference deflation (5 mL at 70 mL/min, illustrative curve) at clock
   speedups 1-8: residual of the compressibility-corrected samples against the twin's
   cavity curve (Pa) and the equivalent volume error (mL).  The residual's noise floor is
   the simulated sensor noise (2 Pa) and 10-bit quantisation (4.9 Pa counts, sd 1.4 Pa).
"""

from __future__ import annotations

import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

from shellgrip.rig.clock import SimClock
from shellgrip.rig.config import TEMPLATE, parse_config
from shellgrip.rig.pump import PHDUltra
from shellgrip.rig.pump_sim import PumpSimulator, SyringePumpModel
from shellgrip.rig.runner import run_trial
from shellgrip.rig.sensor import PressureSensor
from shellgrip.rig.sensor_sim import SensorSimulator
from shellgrip.rig.twin import illustrative_buckling_curve
from shellgrip.sensing.trial import read_trial


def bench_pump(n: int = 300) -> None:
    print("\n1. PHD Ultra 'status' round trip over socket:// (simulator)")
    print(f"{'commands':>9} {'mean ms':>9} {'p50 ms':>8} {'p99 ms':>8}")
    with PumpSimulator(SyringePumpModel(SimClock(1.0))) as sim:
        with PHDUltra.open(sim.url) as p:
            dt = []
            for _ in range(n):
                t = time.perf_counter()
                p.status()
                dt.append((time.perf_counter() - t) * 1e3)
    dt = np.array(dt)
    print(f"{n:>9} {dt.mean():>9.2f} {np.median(dt):>8.2f} {np.percentile(dt, 99):>8.2f}")


def bench_sensor(seconds: float = 2.0) -> None:
    print("\n2. sensor stream through the reader (simulator, socket://)")
    print(f"{'rate Hz':>8} {'speedup':>8} {'expected':>9} {'parsed':>7} {'dropped':>8} "
          f"{'malformed':>9}")
    for rate in (200, 500):
        for sp in (1.0, 4.0, 8.0):
            clock = SimClock(sp)
            with SensorSimulator(None, clock, rate_hz=rate) as sim:
                with PressureSensor.open(sim.url, reset_wait_s=0, clock=clock,
                                         rate_hz=rate) as s:
                    s.start()
                    got = 0
                    s.read()
                    t0 = clock.now()
                    end = time.monotonic() + seconds
                    while time.monotonic() < end:
                        got += len(s.read())
                    span = clock.now() - t0
            st = s.stats
            print(f"{rate:>8} {sp:>8g} {int(span * rate):>9} {got:>7} {st.dropped:>8} "
                  f"{st.malformed:>9}")


def bench_accuracy() -> None:
    print("\n3. simulated reference deflation (5 mL at 70 mL/min): corrected samples vs "
          "the twin's curve")
    print(f"{'speedup':>8} {'wall s':>7} {'samples':>8} {'mean Pa':>8} {'sd Pa':>6} "
          f"{'rms dV mL':>10}")
    with tempfile.TemporaryDirectory() as d:
        for sp in (1.0, 2.0, 4.0, 8.0):
            data = tomllib.loads(TEMPLATE)
            data["trial"]["out"] = f"b{sp:g}.csv"
            data["trial"]["live_plot_s"] = "0s"
            data["step"] = [{"action": "deflate", "volume": "5mL", "rate": "70mL/min"}]
            data["simulate"]["speedup"] = sp
            data["simulate"]["garbage_prob"] = 0.0
            cfg = parse_config(data, "bench", Path(d))
            t = time.perf_counter()
            res = run_trial(cfg, simulate=True, reference=True, log=lambda s: None)
            wall = time.perf_counter() - t
            tr = read_trial(res.path)
            pv = illustrative_buckling_curve(res.ground_truth["V_cavity_m3"])
            r = tr.p - pv.pressure(tr.dV)
            slope = 200.0 / (0.3 * res.ground_truth["V_cavity_m3"] * 1e6)  # Pa/mL
            # volume error beyond the noise floor (2 Pa noise, 1.4 Pa quantisation)
            excess = max(np.std(r) ** 2 - 2.0**2 - 1.41**2, 0.0) ** 0.5
            print(f"{sp:>8g} {wall:>7.2f} {len(tr):>8} {np.mean(r):>8.2f} {np.std(r):>6.2f} "
                  f"{excess / slope:>10.3f}")


if __name__ == "__main__":
    which = sys.argv[1:] or ["pump", "sensor", "accuracy"]
    if "pump" in which:
        bench_pump()
    if "sensor" in which:
        bench_sensor()
    if "accuracy" in which:
        bench_accuracy()
