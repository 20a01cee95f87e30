"""The low-level commands against the simulators over real sockets."""

import json

import pytest
from typer.testing import CliRunner

from shellgrip.cli import app
from shellgrip.rig.clock import SimClock
from shellgrip.rig.pump_sim import PumpSimulator, SyringePumpModel
from shellgrip.rig.sensor_sim import SensorSimulator

runner = CliRunner()


@pytest.fixture
def pump_sim():
    s = PumpSimulator(SyringePumpModel(SimClock(30.0), address=2)).start()
    yield s
    s.stop()


def _json(res):
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


def test_pump_withdraw_wait_status_stop(pump_sim):
    base = ["rig", "pump", "--port", pump_sim.url, "--address", "2"]
    d = _json(runner.invoke(app, base + ["withdraw", "--rate", "70mL/min", "--volume", "2mL",
                                         "--diameter", "26.7mm", "--wait", "--json"]))
    assert d["state"] == "target_reached"
    assert d["withdrawn_mL"] == pytest.approx(2.0, rel=1e-4)
    assert pump_sim.model.diameter == pytest.approx(26.7e-3)
    d = _json(runner.invoke(app, base + ["status", "--json"]))
    assert d["direction"] == "withdraw" and d["delivered_mL"] == pytest.approx(2.0, rel=1e-4)
    assert d["rate_mL_min"] == pytest.approx(70.0, rel=1e-6)
    d = _json(runner.invoke(app, base + ["infuse", "--rate", "1mL/min", "--volume", "1mL",
                                         "--json"]))
    assert d["state"] == "infusing"
    d = _json(runner.invoke(app, base + ["stop", "--json"]))
    assert d["state"] == "idle" and pump_sim.model.state == "idle"


def test_status_reports_a_stall(pump_sim):
    pump_sim.model.state = "stalled"
    d = _json(runner.invoke(app, ["rig", "pump", "--port", pump_sim.url, "--address", "2",
                                  "status", "--json"]))
    assert d["state"] == "stalled" and d["stalled"]


def test_pump_errors_are_one_line(pump_sim):
    res = runner.invoke(app, ["rig", "pump", "--port", pump_sim.url, "--address", "5",
                              "--timeout", "0.2", "status"])
    assert res.exit_code == 2 and "no prompt" in res.output
    res = runner.invoke(app, ["rig", "pump", "--port", "socket://127.0.0.1:1", "status"])
    assert res.exit_code == 2 and "cannot open port" in res.output
    res = runner.invoke(app, ["rig", "pump", "--port", pump_sim.url, "--address", "2",
                              "withdraw", "--rate", "fast", "--volume", "2mL"])
    assert res.exit_code != 0 and "rate" in res.output


def test_sensor_command_records_csv(tmp_path):
    sim = SensorSimulator(lambda: 500.0, SimClock(1.0), rate_hz=200, offset_Pa=0.0,
                          noise_Pa=2.0, garbage_prob=0.02, seed=2).start()
    try:
        out = tmp_path / "s.csv"
        d = _json(runner.invoke(app, ["rig", "sensor", "--port", sim.url, "--seconds", "1.0",
                                      "--reset-wait", "0", "--out", str(out), "--json"]))
    finally:
        sim.stop()
    assert d["n_samples"] > 150
    assert d["rate_Hz"] == pytest.approx(200, rel=0.02)
    assert d["p_mean_Pa"] == pytest.approx(500 - 2.4, abs=3.0)  # truncation: half a count
    assert d["malformed"] >= 1 and d["dropped"] >= d["malformed"] - 2
    lines = out.read_text().splitlines()
    assert lines[0] == "t_s,seq,adc_raw,p_Pa" and len(lines) == d["n_samples"] + 1


def test_template_is_a_valid_trial(tmp_path):
    res = runner.invoke(app, ["rig", "template"])
    p = tmp_path / "t.toml"
    p.write_text(res.stdout)
    from shellgrip.rig.config import load_config

    assert len(load_config(p).steps) == 3
