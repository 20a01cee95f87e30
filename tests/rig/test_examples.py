"""The rig example runs (20 mL strokes) and finds contact and buckling.

The stroke must be long enough that the first quarter (masked for buckling, SPEC
section 8) covers the indentation: the end of the press is itself a slope change."""

import importlib.util
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "rig_simulated_trial.py"


def test_rig_simulated_trial_example(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("rig_example", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    res = mod.main(tmp_path, volume="20mL", speedup=10.0)
    assert {"contact", "buckling"} <= set(res["found"])
    # buckling is the sharp feature: found within 0.8 s of the twin's snap (speedup 10)
    assert abs(res["found"]["buckling"]["t_s"] - res["truth"]["buckling"]["t_s"]) < 0.8
    assert res["found"]["contact"]["t_s"] >= res["truth"]["contact"]["t_s"] - 0.2
    assert "key point" in capsys.readouterr().out
