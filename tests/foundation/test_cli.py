"""The foundation CLI commands and their JSON contracts (issue 2, items 8-9)."""

import json

import pytest
from typer.testing import CliRunner

from shellgrip.cli import app

runner = CliRunner()


def run_json(*args):
    res = runner.invoke(app, [*args, "--json"])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


def test_theory_json():
    d = run_json("theory", "--hbar", "0.052", "--theta", "90")
    assert d["P_norm"] == pytest.approx(0.33324, abs=1e-5)
    assert d["P_c_Pa"] == pytest.approx(0.33324449 * 1.12485e6 * 0.052**3, rel=1e-6)


def test_theory_table_and_plot(tmp_path):
    png = tmp_path / "t.png"
    d = run_json("theory", "--hbar", "0.01:0.1:4", "--theta", "30:180:6", "--plot", str(png))
    assert len(d["rows"]) == 24 and png.stat().st_size > 1000


def test_coating_plan_json():
    d = run_json("coating", "plan", "--thickness", "1.45mm")
    assert d["equator_thickness_m"] == pytest.approx(1.45e-3, rel=1e-8)
    assert d["n_layers"] >= 1 and 240 <= d["tau_w_s"] <= 360


def test_coating_plan_impossible_is_clean_error():
    res = runner.invoke(app, ["coating", "plan", "--thickness", "80mm", "--max-layers", "2"])
    assert res.exit_code == 2 and "nearest achievable" in res.output


def test_coating_predict_json():
    d = run_json("coating", "predict", "--layers", "2", "--tau-w", "5min")
    assert d["tau_w_s"] == [300.0, 300.0] and d["equator_thickness_m"] > d["pole_thickness_m"]


def test_payload_cli(tmp_path):
    for i, peak in enumerate([0.5, 0.7]):
        (tmp_path / f"{i}.csv").write_text(f"t_s,force_N\n0,0\n1,{peak}\n")
    d = run_json("payload", str(tmp_path / "0.csv"), str(tmp_path / "1.csv"), "--mass", "10g")
    assert d["payload_to_weight_mean"] == pytest.approx(0.6 / (0.01 * 9.81))


def test_bad_unit_is_usage_error():
    res = runner.invoke(app, ["payload", "x.csv", "--mass", "ten grams"])
    assert res.exit_code == 2


def test_demo_foundation_steps(tmp_path):
    d = run_json("demo", "--out", str(tmp_path), "--only", "theory", "--only", "coating",
                 "--only", "compressibility", "--only", "payload")
    assert d["ok"], d
    assert (tmp_path / "summary.json").exists()
    assert d["steps"]["compressibility"]["max_deviation_after_correction_Pa"] < 1e-6


def test_python_dash_m_runs_the_same_cli():
    import json
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "shellgrip", "theory", "--json"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["rows"][0]["hbar"] == 0.052
