"""Simulated grasp trials end to end through the real drivers and real sockets.

``shellgrip rig run --simulate`` drives the PHD Ultra simulator and reads the sensor
simulator, both coupled through the digital twin; the detected key points are compared
with the twin's ground truth.  The cavity curve is the documented illustrative fixture
(:func:`shellgrip.rig.twin.illustrative_buckling_curve`), not a solver result.
"""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from shellgrip.cli import app
from shellgrip.rig.config import load_config
from shellgrip.rig.runner import PumpTrack, run_trial
from shellgrip.sensing.trial import read_trial

runner = CliRunner()


def _run_cli(*args):
    res = runner.invoke(app, ["rig", "run", *map(str, args), "--json"])
    # stdout carries exactly one JSON object (progress goes to stderr); when it does not,
    # show what the command said (session 22 saw this fail once, not reproduced)
    assert "{" in res.stdout, f"exit {res.exit_code}: {res.output[-2000:]!r} {res.exception!r}"
    start = res.stdout.index("{")
    return res, json.loads(res.stdout[start:])


@pytest.fixture(scope="module")
def reference_and_trial(tmp_path_factory):
    d = tmp_path_factory.mktemp("grasp")
    from .conftest import trial_toml

    ref_toml = d / "ref.toml"
    # speedup 4: every ms of wall-clock jitter of the simulators is 4 ms of trial time.
    # The simulators share this process and its CPU: on an overloaded machine a reply
    # once took over the real pump's 1 s (the trial stopped with "no prompt"), so these
    # runs allow 5 s; tests/rig/test_faults.py checks that a silent pump times out.
    slow = 'timeout = "5s"'
    ref_toml.write_text(trial_toml(out="ref.csv", speedup=4.0, pump=slow))
    r1, ref = _run_cli(ref_toml, "--simulate", "--reference")
    assert r1.exit_code == 0, r1.output
    obj_toml = d / "obj.toml"
    obj_toml.write_text(trial_toml(out="obj.csv", reference_trial="ref.csv", speedup=4.0,
                                   pump=slow))
    r2, res = _run_cli(obj_toml, "--simulate")
    assert r2.exit_code == 0, r2.output
    return d, ref, res


def test_reference_run_records_the_whole_sequence(reference_and_trial):
    d, ref, _ = reference_and_trial
    assert ref["complete"] and ref["reference"]
    tr = read_trial(d / "ref.csv")
    segments = tr.segments()
    assert [s[0] for s in segments] == ["deflate", "idle", "inflate"]
    # every 5 ms sample of the 200 Hz board, from the start to the end of the sequence
    assert np.max(np.diff(tr.t)) < 0.0051
    assert len(tr) == pytest.approx(200 * (tr.t[-1] - tr.t[0]), abs=2)
    syr = tr.extra["syringe_dV_mL"]
    # the two strokes, timed by the pump itself: 16 mL at 70 mL/min = 13.71 s each
    stroke = 16 / 70 * 60
    moving = np.flatnonzero((syr > 1e-9) & (syr < 16.0 - 1e-6))
    first, second = moving[moving < segments[1][1]], moving[moving >= segments[1][2]]
    assert tr.t[first[-1]] - tr.t[first[0]] == pytest.approx(stroke, abs=0.011)
    assert tr.t[second[-1]] - tr.t[second[0]] == pytest.approx(stroke, abs=0.011)
    # the idle step lasts its 2 s plus the host's reaction to the pump's stop and to the
    # end of the step (a pump poll each, and a live-plot render if one falls due); at
    # speedup 4 each 0.1 s of wall time is 0.4 s of trial time, so under load it is
    # longer (in one full suite run the trial ended 1.2 s late); it is never shorter
    idle = tr.t[segments[1][2]] - tr.t[segments[1][1]]
    assert 2.0 <= idle < 4.0
    assert tr.t[-1] == pytest.approx(2 * stroke + idle, abs=0.1)
    assert syr.max() == pytest.approx(16.0, abs=1e-6)  # the pump's own target volume
    assert syr[-1] == pytest.approx(0.0, abs=0.05)
    assert {"adc_raw", "seq", "t_device_s"} <= set(tr.extra)
    # the compressibility-corrected curve lies on the twin's cavity curve: residual is
    # sensor noise (2 Pa) and quantisation (4.9 Pa counts) only
    from shellgrip.rig.twin import illustrative_buckling_curve

    pv = illustrative_buckling_curve(ref["ground_truth"]["V_cavity_m3"])
    res = tr.p - pv.pressure(tr.dV)
    # (robust statistics: on a loaded machine the simulators' scheduling jitter adds a few
    # outliers on the snap, where the curve falls by 77 Pa/mL)
    assert abs(np.median(res)) < 1.0
    assert np.median(np.abs(res - np.median(res))) < 2.5 and np.percentile(np.abs(res), 95) < 8
    assert tr.metadata["ground_truth"]["events"][0]["kind"] == "buckling"


def test_detected_key_points_match_the_twin_ground_truth(reference_and_trial):
    d, _, res = reference_and_trial
    truth = {e["kind"]: e for e in res["ground_truth"]["events"]}
    assert set(truth) == {"contact", "buckling", "release"}
    found = {}
    for e in res["events"]:
        found.setdefault(e["kind"], e)
    # found live by the streaming detector of shellgrip.sensing, with its bounded latency
    assert all(e["online"] for e in found.values())
    assert found["contact"]["latency_samples"] == 14  # the 30-point window's forward half
    # contact is declared when the smoothed metric passes 3 % of the mean reference
    # suction: after the first touch, within ~1 s of indentation at 3 mm/s
    assert 0.0 <= found["contact"]["t_s"] - truth["contact"]["t_s"] < 1.2
    # buckling: the snap of the P-V curve
    assert abs(found["buckling"]["t_s"] - truth["buckling"]["t_s"]) < 0.4
    assert abs(found["buckling"]["dV_mL"] - truth["buckling"]["dV_mL"]) < 0.4
    # release: the metric falls below 3 % shortly before the lobes leave the object
    assert -1.2 < found["release"]["t_s"] - truth["release"]["t_s"] < 0.4


def test_live_plot_and_frames_files_exist(reference_and_trial):
    d, _, res = reference_and_trial
    png = d / "obj_live.png"
    assert png.stat().st_size > 10000
    assert "obj_live.png" in (d / "obj_live.html").read_text()


def test_safety_pressure_limit_stops_pump_and_keeps_data(make_trial, tmp_path):
    p = make_trial(out="safe.csv", safety='p_max = "120Pa"', speedup=4.0)
    res, d = _run_cli(p, "--simulate", "--reference")
    assert res.exit_code == 3
    assert "pressure" in d["aborted"] and not d["complete"]
    tr = read_trial(tmp_path / "safe.csv")
    # stopped promptly: 70 mL/min on this curve raises the suction by ~24 Pa per second of
    # trial time, so 200 Pa would take > 3 s of overshoot (~1 s of wall time)
    assert 120.0 < tr.p.max() < 200.0
    assert tr.metadata["aborted"] == d["aborted"]
    # the pump stopped: the syringe volume stops growing at the end
    syr = tr.extra["syringe_dV_mL"]
    assert syr[-1] < 16.0 and np.ptp(syr[-20:]) < 0.2


def test_pump_track_pins_the_start_time_from_jittery_polls():
    # a plunger started at t0 = 1.0 s moving at q; each answer comes with a random round
    # trip, yet the intersection of the answers' constraints recovers t0 closely
    rng = np.random.default_rng(0)
    q, t0 = 70e-6 / 60, 1.0
    tr = PumpTrack(0.0, 0.0)
    tr.start_run(0.95, 1.08, 0.0, q)            # 'wrun' sent at 0.95, answered at 1.08
    for k in range(1, 40):
        tau = t0 + 0.1 * k                        # when the pump read its counter
        ta, tb = tau - rng.uniform(0, 0.05), tau + rng.uniform(0, 0.05)
        tr.poll(ta, tb, q * (tau - t0), True)
    assert abs(tr.volume_at(3.0) - 2.0 * q) < 0.005 * q   # < 5 ms of start-time error
    assert tr.volume_at(0.5) == 0.0
    # stopped at its target (3 s of running) before the next poll
    tr.poll(5.02, 5.03, 3.0 * q, False)
    assert tr.stop_time() == pytest.approx(4.0, abs=0.005)
    assert tr.volume_at(4.5) == pytest.approx(3.0 * q)
    assert tr.t_known == 5.02


def test_run_trial_api_with_cameras(make_trial, tmp_path):
    p = make_trial(out="cam.csv", speedup=8.0, steps="""
        [[step]]
        action = "deflate"
        volume = "5mL"
        rate = "70mL/min"
    """, extra="""
        [[camera]]
        name = "front"
        kind = "simulated"
        fps = "30Hz"
    """)
    cfg = load_config(p)
    res = run_trial(cfg, simulate=True, reference=True, log=lambda s: None)
    assert res.aborted is None
    tr = read_trial(res.path)
    frame = tr.extra["frame_front"]
    assert np.all(np.diff(frame) >= 0)
    # 30 frames per second of trial time
    rate = (frame[-1] - frame[0]) / (tr.t[-1] - tr.t[0])
    assert rate == pytest.approx(30.0, rel=0.05)
    assert (tmp_path / "cam_frames_front.csv").exists()
