"""Payload-to-weight (issue 2, item 7; SPEC section 9)."""

import numpy as np
import pytest

from shellgrip.payload import (
    TrialFileError,
    payload_to_weight,
    read_force_trial,
    synthetic_pullout_trials,
    write_force_csv,
)


def test_statistics_by_hand(tmp_path):
    paths = []
    for i, peak in enumerate([1.0, 2.0, 3.0]):
        p = tmp_path / f"t{i}.csv"
        p.write_text(f"t_s,force_N\n0,0\n0.1,{peak}\n0.2,0.5\n")
        paths.append(p)
    res = payload_to_weight([read_force_trial(p) for p in paths], mass=0.01)
    fbar = np.array([1, 2, 3]) / (0.01 * 9.81)
    assert res.mean == pytest.approx(fbar.mean())
    assert res.std == pytest.approx(np.std(fbar, ddof=1))  # sample std
    assert res.to_dict()["n_trials"] == 3


def test_synthetic_trials_round_trip(tmp_path):
    data, truth = synthetic_pullout_trials(4, seed=2)
    trials = []
    for i, (t, f) in enumerate(data):
        write_force_csv(tmp_path / f"{i}.csv", t, f)
        trials.append(read_force_trial(tmp_path / f"{i}.csv"))
    res = payload_to_weight(trials, 9.6e-3)
    assert np.allclose(res.max_force_N, truth, rtol=1e-5)


@pytest.mark.parametrize("content,msg", [
    ("", ":1: empty file"),
    ("time,force\n0,1\n", "missing column 't_s'"),
    ("t_s,force_N\n0,1\n0.1,abc\n", ":3: non-numeric"),
    ("t_s,force_N\n", "no data rows"),
    ("t_s,force_N\n0,nan\n", ":2: non-finite"),
])
def test_bad_files_name_file_and_line(tmp_path, content, msg):
    p = tmp_path / "bad.csv"
    p.write_text(content)
    with pytest.raises(TrialFileError, match=msg) as exc:
        read_force_trial(p)
    assert "bad.csv" in str(exc.value)


def test_custom_columns(tmp_path):
    p = tmp_path / "c.csv"
    p.write_text("time,F\n0,0\n1,2\n")
    tr = read_force_trial(p, time_column="time", force_column="F")
    assert tr.force.max() == 2
