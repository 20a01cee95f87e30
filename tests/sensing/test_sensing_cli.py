"""`shellgrip detect` commands, the evaluation, the demo step and the plot."""

import json

import pytest
from typer.testing import CliRunner

from shellgrip.cli import app
from shellgrip.sensing.evaluation import evaluate
from shellgrip.sensing.synthetic import synthetic_grasp
from shellgrip.sensing.trial import write_trial

runner = CliRunner()


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("detect")
    trial, ref, truth = synthetic_grasp(41)
    return write_trial(d / "trial.csv", trial), write_trial(d / "ref.csv", ref), truth, d


def test_detect_file_json_fields_and_plot(files):
    tp, rp, truth, d = files
    png = d / "det.png"
    res = runner.invoke(app, ["detect", str(tp), "--reference", str(rp), "--plot", str(png),
                              "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    for key in ("contact", "buckling", "release"):
        assert set(out[key]) == {"index", "t_s", "dV_mL", "p_Pa"}
        assert abs(out[key]["index"] - getattr(truth, key)) <= 20
    assert [p["kind"] for p in out["passages"]] == [k for _, _, k in truth.passages]
    assert all(set(p) == {"index", "t_s", "amplitude_Pa", "kind"} for p in out["passages"])
    assert png.stat().st_size > 10_000
    # the explicit subcommand form is the same
    res2 = runner.invoke(app, ["detect", "trial", str(tp), "-r", str(rp), "--json", "--online"])
    out2 = json.loads(res2.stdout)
    assert out2["contact"] == out["contact"]
    assert out2["online"]["equal_to_offline"] is True
    assert out2["online"]["latency_samples"]["contact"] == 14


def test_detect_human_output_and_errors(files, tmp_path):
    tp, rp, _, _ = files
    res = runner.invoke(app, ["detect", str(tp), "--reference", str(rp)])
    assert res.exit_code == 0 and "buckling" in res.output and "passage" in res.output
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,dV_mL,p_Pa,phase\n0,0,0,deflate\n0.1,x,0,deflate\n")
    res = runner.invoke(app, ["detect", str(bad), "--reference", str(rp)])
    assert res.exit_code == 2
    assert f"{bad}:3:" in res.output
    res = runner.invoke(app, ["detect", str(tp), "--reference", str(rp),
                              "--passage-threshold", "abc"])
    assert res.exit_code != 0


def test_detect_evaluate_and_synth(tmp_path):
    res = runner.invoke(app, ["detect", "evaluate", "--trials", "3", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert set(out["key_points"]) == {"contact", "buckling", "release", "passage"}
    assert out["key_points"]["buckling"]["detection_rate"] == 1.0
    res = runner.invoke(app, ["detect", "synth", str(tmp_path), "--json"])
    assert res.exit_code == 0
    assert json.loads(res.stdout)["ground_truth"]["buckling"] is not None


def test_evaluation_counts_false_alarms_on_empty_trials():
    ev = evaluate(n_trials=4, seed=3, object_fraction=0.5)
    s = {x.name: x for x in ev.scores}
    assert s["contact"].n_true == 2 and s["release"].n_true == 2
    assert s["buckling"].n_true == 4  # the empty gripper buckles too
    assert s["contact"].false_alarms == 0 and s["passage"].false_alarms == 0
    assert s["contact"].detection_rate == 1.0
    assert "| contact |" in ev.table()


def test_demo_step(tmp_path):
    from shellgrip.demo import STEPS

    assert "sensing" in dict(STEPS)
    res = dict(STEPS)["sensing"](tmp_path)
    assert res["synthetic"] is True
    assert res["online_equals_offline"] is True
    assert all(abs(v) <= 20 for v in res["timing_error_samples"].values())
    assert all((tmp_path / f).exists() for f in ("sensing_trial.csv", "sensing_detection.png"))


def test_sensing_does_not_import_the_solvers():
    import subprocess
    import sys

    code = ("import sys, shellgrip.sensing, shellgrip.sensing.evaluation; "
            "bad = [m for m in sys.modules if m.startswith(('shellgrip.axisym', "
            "'shellgrip.shell', 'shellgrip.analysis', 'shellgrip.solvers'))]; "
            "print(bad); sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
