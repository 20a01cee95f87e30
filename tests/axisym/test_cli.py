"""CLI: shellgrip buckle / deflate / study dome print one JSON object with the issue's fields."""

import json

from typer.testing import CliRunner

from shellgrip.cli import app

runner = CliRunner()


def test_buckle_json_fields():
    r = runner.invoke(app, ["buckle", "--hbar", "0.01", "--harmonics", "2:3", "--modes", "2",
                            "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["solver"] == "axisym" and d["lowest"]["n"] == 2
    assert [row["n"] for row in d["rows"]] == [2, 3]
    # VERIFICATION.md #3b: 0.5591 (follower, hbar = 0.01, n = 2), within 2 %
    assert abs(d["P_norm"] / 0.5591 - 1) < 0.02
    assert {"P_c_Pa", "P_norm", "modes", "mesh", "ring_analogy_P_norm"} <= set(d)


def test_buckle_rejects_bad_input_cleanly():
    r = runner.invoke(app, ["buckle", "--load", "sideways"])
    assert r.exit_code == 2 and "load must be one of" in r.output
    r = runner.invoke(app, ["buckle", "--solver", "shell", "--harmonics", "x"])
    assert r.exit_code != 0


def test_deflate_json_and_csv(tmp_path):
    r = runner.invoke(app, ["deflate", "--to", "0.04", "--step", "0.02", "--out", str(tmp_path),
                            "--quiet", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["completed"] and abs(d["dVbar"][-1] + 0.04) < 1e-12
    assert all(p >= 0 for p in d["P_Pa"])  # suction in deflation (SPEC sign convention)
    head = (tmp_path / "pv_curve.csv").read_text().splitlines()[0].split(",")
    assert {"dVbar", "P_Pa", "P_norm"} <= set(head)
    assert (tmp_path / "deflate.json").exists()


def test_study_dome_writes_csv_and_plot(tmp_path):
    png, csv = tmp_path / "s.png", tmp_path / "s.csv"
    r = runner.invoke(app, ["study", "dome", "--hbar", "0.02", "--theta", "60:90:2",
                            "--harmonics", "2:4", "--plot", str(png), "--out", str(csv),
                            "--quiet", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["count"] == 2 and png.exists() and len(csv.read_text().splitlines()) == 3


def test_deflate_arclength_method(tmp_path):
    r = runner.invoke(app, ["deflate", "--to", "0.05", "--step", "0.02", "--method", "arclength",
                            "--no-bifurcation", "--mesh", "12,8", "--out", str(tmp_path),
                            "--quiet", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["completed"] and abs(d["dVbar"][-1] + 0.05) < 1e-12 and len(d["dVbar"]) >= 2
    head = (tmp_path / "pv_curve.csv").read_text().splitlines()[0].split(",")
    assert {"contact_gap_m", "contact_force_N"} <= set(head)
    r = runner.invoke(app, ["deflate", "--to", "0.05", "--method", "sideways", "--quiet"])
    assert r.exit_code == 2 and "method must be one of" in r.output
    r = runner.invoke(app, ["deflate", "--to", "0.05", "--cf-at", "max", "--quiet"])
    assert r.exit_code == 2 and "only with --solver shell" in r.output
    r = runner.invoke(app, ["deflate", "--to", "0.05", "--stop-when-decided", "--quiet"])
    assert r.exit_code == 2 and "only with --solver shell" in r.output
