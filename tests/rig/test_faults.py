"""Fault injection: a pump that stops answering, a sensor that emits garbage, a runner
killed with SIGKILL, and the compressibility correction across syringe start volumes."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from shellgrip.rig.config import load_config
from shellgrip.rig.runner import run_trial
from shellgrip.rig.twin import illustrative_buckling_curve
from shellgrip.sensing.trial import read_trial

SHORT = """
    [[step]]
    action = "deflate"
    volume = "12mL"
    rate = "70mL/min"
"""


def quiet(_):
    pass


def test_pump_stops_answering_mid_trial(make_trial, tmp_path):
    p = make_trial(out="hung.csv", speedup=8.0, simulate_extra='pump_silent_at = "6s"')
    cfg = load_config(p)
    lines = []
    res = run_trial(cfg, simulate=True, reference=True, log=lines.append)
    assert res.aborted is not None and res.aborted.startswith("pump:")
    assert "no prompt" in res.aborted
    assert any("STOPPING" in ln for ln in lines)
    tr = read_trial(res.path)  # the data up to the fault are kept and valid
    assert tr.t[-1] > 3.0 and tr.metadata["aborted"] == res.aborted
    faults = res.ground_truth["faults_injected"]
    assert faults[0]["fault"] == "pump_silent"
    # nothing after the fault is invented: the trial ends at the last good pump poll
    # (a poll interval before the fault; under CPU load the loop may poll less often) ...
    assert faults[0]["t_s"] - 2.0 <= tr.t[-1] <= faults[0]["t_s"] + 0.05
    # ... and the pressure samples after it are kept raw, without a syringe volume
    side = tmp_path / "hung_unsynced.csv"
    assert str(side) in res.files
    rows = side.read_text().splitlines()
    assert rows[1] == "t_s,p_Pa,adc_raw,seq" and len(rows) > 100
    assert float(rows[2].split(",")[0]) >= tr.t[-1]


def test_sensor_garbage_is_counted_and_the_trial_completes(make_trial):
    p = make_trial(out="garbage.csv", speedup=8.0, steps=SHORT,
                   simulate_extra='garbage_prob = 0.03\ndrop_prob = 0.01\n'
                                  'sensor_garbage_at = "4s"')
    res = run_trial(load_config(p), simulate=True, reference=True, log=quiet)
    assert res.aborted is None
    st = res.sensor_stats
    sim = res.ground_truth["sensor_sim"]
    assert st["malformed"] >= 0.8 * sim["garbage_lines"] > 10
    assert st["dropped"] >= sim["dropped"]
    tr = read_trial(res.path)
    # despite ~4 % lost lines the recorded samples are consistent: seq increases, and the
    # trial covers the whole stroke
    assert np.all(np.diff(tr.extra["seq"]) >= 1)
    assert tr.extra["syringe_dV_mL"].max() == pytest.approx(12.0, abs=0.02)  # last sample


def test_sensor_cable_pulled_mid_trial_stops_pump_and_arm(make_trial):
    p = make_trial(out="dead.csv", speedup=8.0, steps=SHORT,
                   simulate_extra='sensor_dead_at = "3s"')
    res = run_trial(load_config(p), simulate=True, reference=True, log=quiet)
    assert res.aborted is not None and res.aborted.startswith("sensor:")
    tr = read_trial(res.path)
    fault = res.ground_truth["faults_injected"][0]
    assert fault["fault"] == "sensor_dead"
    # the trial ran until the fault (so > 1.5 s of data at the 3 s fault) and the CSV ends
    # within the sensor's 0.3 s silence timeout after it: nothing recorded past the loss
    assert 1.5 < tr.t[-1] <= fault["t_s"] + 0.3
    # the pump was stopped well before its 12 mL target
    assert tr.extra["syringe_dV_mL"][-1] < 12.0


def test_sigkill_mid_trial_leaves_a_valid_csv(make_trial, tmp_path):
    speedup = 3.0
    p = make_trial(out="killed.csv", speedup=speedup)
    # the runner in its own process (run_trial directly: the CLI's other command modules
    # only add import time; the CLI path itself is tested in test_trial_runner)
    code = ("import sys; from shellgrip.rig.config import load_config; "
            "from shellgrip.rig.runner import run_trial; "
            "run_trial(load_config(sys.argv[1]), simulate=True, reference=True)")
    cmd = [sys.executable, "-c", code, str(p)]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env)
    t_seen = None
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            if line.startswith("[rig] t=") and "phase=" in line:
                t = float(line.split("t=")[1].split("s")[0])
                if t >= 4.0:
                    t_seen = t
                    proc.send_signal(signal.SIGKILL)
                    break
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait(10)
    assert t_seen is not None, "the runner never reported progress"
    assert proc.returncode == -signal.SIGKILL
    path = tmp_path / "killed.csv"
    data = path.read_bytes()
    # a torn last line (no newline) is the sample being written at the kill: drop it
    if not data.endswith(b"\n"):
        path.write_bytes(data[: data.rfind(b"\n") + 1])
    tr = read_trial(path)
    assert np.all(np.diff(tr.t) > 0)
    # fsync every wall second + one pump poll: at most ~1 s of wall time is lost, which
    # is `speedup` seconds of trial time (plus the progress line's own lag and 0.5 s of
    # wall time for a loaded machine)
    assert tr.t[-1] >= t_seen - speedup * (1.0 + 0.5) - 0.5


@pytest.mark.parametrize("start_mL", [(50, 100, 150)])
def test_corrected_curves_coincide_for_syringe_starts(make_trial, tmp_path, start_mL):
    # a stiff cavity (1.5 kPa at buckling) makes the compressibility effect large
    from shellgrip import GripperDesign

    V0 = GripperDesign().cavity_volume
    curve = illustrative_buckling_curve(V0, p_buckle=1500.0).to_csv(tmp_path / "stiff.csv")
    raw, corr = [], []
    grid = np.linspace(1.0, 5.0, 9)
    short = SHORT.replace('"12mL"', '"8mL"')
    for v in start_mL:
        # speedup 3: at higher speedups the simulators' wall-clock jitter (a few ms) becomes
        # tenths of a second of trial time, i.e. volume errors on this stiff curve
        p = make_trial(name=f"c{v}.toml", out=f"c{v}.csv", speedup=3.0, steps=short,
                       simulate_extra=f'curve = "{curve.name}"\nstall_pressure = "10kPa"')
        text = p.read_text().replace('syringe_start = "100mL"', f'syringe_start = "{v}mL"')
        p.write_text(text.replace('syringe_volume = "150mL"', 'syringe_volume = "200mL"'))
        res = run_trial(load_config(p), simulate=True, reference=True, log=quiet)
        assert res.aborted is None, res.aborted
        tr = read_trial(res.path)
        syr = tr.extra["syringe_dV_mL"]
        # bin means on a common grid (noise ~2 Pa, counts 4.9 Pa)
        raw.append([np.mean(tr.p[np.abs(syr - g) < 0.25]) for g in grid])
        corr.append([np.mean(tr.p[np.abs(tr.dV * 1e6 - g) < 0.25]) for g in grid])
    raw, corr = np.array(raw), np.array(corr)
    spread_raw = np.ptp(raw, axis=0)
    spread_corr = np.ptp(corr, axis=0)
    print("raw spread (Pa):", np.round(spread_raw, 1))
    print("corrected spread (Pa):", np.round(spread_corr, 1))
    # against syringe volume, a bigger gas volume lags: the curves differ by > 40 Pa ...
    assert np.max(spread_raw) > 40.0
    # ... after the Boyle correction of SPEC section 7 they coincide: what is left is the
    # timing error of the samples' volumes (a few ms of jitter x 70 mL/min x 150 Pa/mL on
    # this stiff curve) plus noise, more than 10 times smaller than the raw spread
    assert np.max(spread_corr) < 10.0
    assert np.all(spread_corr < 0.1 * spread_raw + 2.0)
    # and they lie on the cavity's own curve
    from shellgrip.rig.twin import CavityPV

    truth = CavityPV.from_csv(curve, V0).pressure(grid * 1e-6)
    assert np.max(np.abs(corr.mean(axis=0) - truth)) < 6.0
