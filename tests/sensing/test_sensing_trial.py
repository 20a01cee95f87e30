"""Trial file format: round trip, SI inside / mL at the edge, validation with file:line."""

import json
import os

import numpy as np
import pytest

from shellgrip.sensing.trial import (
    ML,
    Trial,
    TrialFileError,
    TrialWriter,
    read_trial,
    sidecar_path,
    write_trial,
)


def small_trial(n=20):
    t = np.arange(n) * 0.002
    dV = np.linspace(0.0, 5e-6, n)  # up to 5 mL
    p = np.linspace(0.0, 900.0, n) + 0.5
    phase = np.array(["deflate"] * (n // 2) + ["idle"] * 3 + ["inflate"] * (n - n // 2 - 3))
    return Trial(t, dV, p, phase, extra={"adc_raw": np.arange(n) + 200.0},
                 metadata={"sample_rate_Hz": 500.0})


def test_round_trip_si_inside_ml_in_file(tmp_path):
    tr = small_trial()
    path = write_trial(tmp_path / "a.csv", tr, metadata={"note": "x"})
    text = path.read_text().splitlines()
    assert text[0] == "t_s,dV_mL,p_Pa,phase,adc_raw"
    # the last sample is 5 mL in the file (mL at the edge)
    assert float(text[-1].split(",")[1]) == pytest.approx(5.0, rel=1e-12)
    back = read_trial(path)
    np.testing.assert_allclose(back.t, tr.t, rtol=0, atol=0)
    np.testing.assert_allclose(back.dV, tr.dV, rtol=1e-15)
    np.testing.assert_array_equal(back.p, tr.p)
    np.testing.assert_array_equal(back.phase, tr.phase)
    np.testing.assert_array_equal(back.extra["adc_raw"], tr.extra["adc_raw"])
    assert back.metadata["sample_rate_Hz"] == 500.0
    assert back.metadata["note"] == "x"
    assert back.metadata["format"] == "shellgrip-trial/1"
    assert back.metadata["n_samples"] == tr.n
    assert back.source == str(path)
    assert back.dV_mL[-1] == pytest.approx(5.0)


def test_trial_is_immutable_and_segments():
    tr = small_trial()
    with pytest.raises(ValueError):
        tr.p[0] = 3.0
    with pytest.raises(AttributeError):
        tr.p = np.zeros(3)
    assert tr.segments() == [("deflate", 0, 10), ("idle", 10, 13), ("inflate", 13, 20)]
    assert tr.mask("idle").sum() == 3
    sub = tr.slice(2, 12)
    assert sub.n == 10 and sub.phase[-1] == "idle"


@pytest.mark.parametrize(
    "kwargs, msg",
    [
        ({"p": [0.0, np.nan, 1.0]}, "non-finite"),
        ({"t": [0.0, 0.0, 1.0]}, "strictly increasing"),
        ({"phase": ["deflate", "hold", "idle"]}, "not one of"),
        ({"dV": [0.0, 1.0]}, "same length"),
    ],
)
def test_trial_validation(kwargs, msg):
    base = {"t": [0.0, 1.0, 2.0], "dV": [0.0, 1e-6, 2e-6], "p": [0.0, 1.0, 2.0],
            "phase": ["deflate"] * 3}
    base.update(kwargs)
    with pytest.raises(ValueError, match=msg):
        Trial(**base)


HEADER = "t_s,dV_mL,p_Pa,phase\n"


@pytest.mark.parametrize(
    "body, line, msg",
    [
        ("", 1, "empty file"),
        ("t_s,dV_mL,phase\n0,0,deflate\n", 1, "missing column"),
        ("t_s,dV_mL,p_Pa,phase,t_s\n", 1, "duplicate column"),
        (HEADER + "0,0,1,deflate\n0.1,abc,2,deflate\n", 3, "non-numeric"),
        (HEADER + "0,0,1,deflate\n0.1,0.1,inf,deflate\n", 3, "non-finite"),
        (HEADER + "0,0,1,deflate\n0.1,0.1,nan,deflate\n", 3, "non-finite"),
        (HEADER + "0,0,1,deflate\n0.1,0.1,2,suck\n", 3, "phase 'suck'"),
        (HEADER + "0,0,1,deflate\n0.2,0.1,2,deflate\n0.1,0.1,2,deflate\n", 4, "does not increase"),
        (HEADER + "0,0,1,deflate\n0.1,0.1,2\n", 3, "3 fields"),
        (HEADER + "0,0,1,deflate\n0.1,,2,deflate\n", 3, "non-numeric"),
    ],
)
def test_malformed_files_name_file_and_line(tmp_path, body, line, msg):
    path = tmp_path / "bad.csv"
    path.write_text(body)
    with pytest.raises(TrialFileError, match=msg) as ei:
        read_trial(path)
    assert f"{path}:{line}:" in str(ei.value)


def test_no_data_rows_and_missing_file(tmp_path):
    path = tmp_path / "h.csv"
    path.write_text(HEADER)
    with pytest.raises(TrialFileError, match="no data rows"):
        read_trial(path)
    with pytest.raises(TrialFileError, match="cannot read"):
        read_trial(tmp_path / "nope.csv")


def test_comments_blank_lines_and_empty_optional_cells(tmp_path):
    path = tmp_path / "c.csv"
    path.write_text("# recorded by hand\n" + "t_s,dV_mL,p_Pa,phase,frame\n"
                    "0,0,1,deflate,1\n\n0.1,0.5,2,idle,\n")
    tr = read_trial(path)
    assert tr.n == 2
    assert tr.dV[1] == pytest.approx(0.5 * ML)
    assert np.isnan(tr.extra["frame"][1])


def test_bad_sidecar_names_file_and_line(tmp_path):
    path = tmp_path / "s.csv"
    path.write_text(HEADER + "0,0,1,deflate\n")
    sidecar_path(path).write_text('{\n "a": 1,\n oops\n}')
    with pytest.raises(TrialFileError, match=r"s\.json:3: invalid JSON"):
        read_trial(path)
    sidecar_path(path).write_text("[1, 2]")
    with pytest.raises(TrialFileError, match="one JSON object"):
        read_trial(path)


def test_writer_incremental_sync_and_resume(tmp_path, monkeypatch):
    path = tmp_path / "live.csv"
    syncs = []
    real_fsync = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (syncs.append(fd), real_fsync(fd)))
    with TrialWriter(path, extra_columns=("adc_raw",), metadata={"rig": "test"},
                     fsync_interval_s=3600.0) as w:
        for i in range(5):
            w.write(i * 0.01, i * 1e-7, 10.0 * i, "deflate", adc_raw=205 + i)
        assert syncs == []  # interval not reached: no fsync per sample
        w.sync()
        # after a sync the rows are on disk and readable while the writer is open
        assert read_trial(path).n == 5
    assert len(syncs) == 2  # the explicit one and close()
    meta = json.loads(sidecar_path(path).read_text())
    assert meta["n_samples"] == 5 and meta["rig"] == "test"
    # an interrupted recording (partial last line) is resumed with append=True
    with open(path, "a") as fh:
        fh.write("0.05,0.5")  # a torn row, as a crash mid-write leaves it
    with TrialWriter(path, extra_columns=("adc_raw",), append=True) as w:
        with pytest.raises(ValueError, match="does not increase"):
            w.write(0.04, 0.0, 0.0, "idle")
        w.write(0.05, 5e-7, 50.0, "idle")
    tr = read_trial(path)
    assert tr.n == 6 and tr.phase[-1] == "idle"
    assert tr.metadata["rig"] == "test" and tr.metadata["n_samples"] == 6


def test_writer_time_based_fsync(tmp_path, monkeypatch):
    path = tmp_path / "t.csv"
    clock = [100.0]
    import shellgrip.sensing.trial as mod

    monkeypatch.setattr(mod.time, "monotonic", lambda: clock[0])
    calls = []
    monkeypatch.setattr(os, "fsync", lambda fd: calls.append(clock[0]))
    w = TrialWriter(path, fsync_interval_s=1.0)
    for i in range(30):  # 30 samples over 3 s at 0.1 s per sample
        clock[0] += 0.1
        w.write(i * 0.1, 0.0, 0.0, "idle")
    # at most one fsync per second of wall time
    assert 2 <= len(calls) <= 3
    assert np.all(np.diff(calls) >= 1.0 - 1e-9)
    w.close()
    w.close()  # idempotent


def test_writer_rejects_bad_samples(tmp_path):
    with TrialWriter(tmp_path / "w.csv") as w:
        with pytest.raises(ValueError, match="not finite"):
            w.write(0.0, float("nan"), 1.0, "deflate")
        with pytest.raises(ValueError, match="phase"):
            w.write(0.0, 0.0, 1.0, "push")
        with pytest.raises(ValueError, match="unknown extra"):
            w.write(0.0, 0.0, 1.0, "idle", frame=3)
        w.write(0.0, 0.0, 1.0, "idle")
    with pytest.raises(ValueError, match="closed"):
        w.write(1.0, 0.0, 1.0, "idle")
    assert read_trial(tmp_path / "w.csv").n == 1


def test_crlf_and_byte_order_mark(tmp_path):
    # a spreadsheet export: BOM + CRLF line ends
    path = tmp_path / "x.csv"
    path.write_bytes(b"\xef\xbb\xbft_s,dV_mL,p_Pa,phase\r\n0,0,1,deflate\r\n0.1,0.2,2,idle\r\n")
    tr = read_trial(path)
    assert tr.n == 2 and tr.phase[1] == "idle"
