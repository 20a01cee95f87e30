"""The sensing examples run and give the numbers they claim (STYLE.md #10)."""

import importlib.util
from pathlib import Path

from shellgrip.sensing import read_trial

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_offline_example(tmp_path):
    res = _load("sensing_offline").main(tmp_path, seed=5)
    assert all(abs(e) <= 20 for e in res["errors"].values())
    assert res["kinds"] == ["insertion", "removal"]
    assert Path(res["plot"]).exists()


def test_live_example(tmp_path):
    res = _load("sensing_live").main(tmp_path, seed=6)
    assert res["latencies"]["contact"] == 14 and res["latencies"]["release"] == 14
    assert sorted(set(res["events"])) == ["buckling", "contact", "passage", "release"]
    assert read_trial(res["recorded"]).n > 20000
