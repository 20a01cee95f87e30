"""Property tests: arbitrary finite input never crashes the detectors, online == offline,
and NaN / inf are rejected with a clear message."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shellgrip.sensing.detectors import DetectorSettings, detect
from shellgrip.sensing.streaming import StreamingDetector
from shellgrip.sensing.trial import PHASES, Trial

finite_p = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
finite_dv = st.floats(-1e-2, 1e-2, allow_nan=False, allow_infinity=False)


@st.composite
def trials(draw, min_n=1, max_n=160):
    n = draw(st.integers(min_n, max_n))
    dt = draw(st.lists(st.floats(1e-4, 1.0), min_size=n, max_size=n))
    t = np.cumsum(dt)
    # phases as a few runs, so segments of every kind and length occur
    runs = draw(st.lists(st.tuples(st.sampled_from(PHASES), st.integers(1, 60)),
                         min_size=1, max_size=6))
    phase = [ph for ph, k in runs for _ in range(k)]
    phase = (phase * (n // len(phase) + 1))[:n]
    smooth = draw(st.booleans())
    if smooth:  # a plausible stroke, to reach the deeper code paths
        dV = np.linspace(0, draw(st.floats(1e-7, 1e-4)), n)
        p = draw(st.floats(1.0, 3000.0)) * np.sqrt(np.linspace(0, 1, n)) + np.asarray(
            draw(st.lists(st.floats(-10, 10), min_size=n, max_size=n)))
    else:
        dV = np.asarray(draw(st.lists(finite_dv, min_size=n, max_size=n)))
        p = np.asarray(draw(st.lists(finite_p, min_size=n, max_size=n)))
    return Trial(t, dV, p, np.array(phase))


small_settings = st.builds(
    DetectorSettings,
    window=st.integers(2, 40),
    buckling_penalty=st.one_of(st.none(), st.floats(1e-3, 1e8)),
    buckling_cost=st.sampled_from(["linear", "mean"]),
    mask_fraction=st.floats(0.0, 0.9),
    calibration_window=st.integers(2, 20),
    baseline_window=st.integers(2, 41),
    min_gap=st.integers(1, 20),
    insertion_depth_Pa=st.one_of(st.none(), st.floats(1.0, 1e3)),
    require_above_first=st.booleans(),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(trial=trials(), ref=trials(min_n=2), s=small_settings)
def test_detectors_never_crash_and_online_equals_offline(trial, ref, s):
    try:
        off = detect(trial, ref, s)
    except ValueError as exc:
        # only the documented refusals: no deflation / inflation curve or nothing to
        # calibrate the penalty on, or a zero mean reference pressure
        assert any(w in str(exc) for w in ("reference", "calibrate")), str(exc)
        return
    det = StreamingDetector(ref, s)
    det.update(trial.t, trial.dV, trial.p, trial.phase)
    det.finish()
    key = lambda e: (e.type, e.index)  # noqa: E731
    on, of = sorted(det.events, key=key), sorted(off.events, key=key)
    assert len(on) == len(of)
    assert all(a.same_as(b) for a, b in zip(on, of, strict=True))
    for e in of:
        assert 0 <= e.index < trial.n and math.isfinite(e.t_s)


@settings(max_examples=40, deadline=None)
@given(trial=trials(min_n=3, max_n=40), where=st.integers(0, 39),
       bad=st.sampled_from([math.nan, math.inf, -math.inf]),
       field=st.sampled_from(["t", "dV", "p"]))
def test_nan_and_inf_are_rejected_clearly(trial, where, bad, field):
    i = where % trial.n
    arrays = {"t": trial.t.copy(), "dV": trial.dV.copy(), "p": trial.p.copy()}
    arrays[field][i] = bad
    with pytest.raises(ValueError, match="non-finite"):
        Trial(arrays["t"], arrays["dV"], arrays["p"], trial.phase)
    ref = Trial(np.arange(4.0), np.linspace(0, 1e-5, 4), np.array([0.0, 50, 100, 150]),
                np.array(["deflate"] * 4))
    det = StreamingDetector(ref, buckling_penalty=1.0)
    sample = [trial.t[0], trial.dV[0], trial.p[0]]
    sample[["t", "dV", "p"].index(field)] = bad
    with pytest.raises(ValueError, match="non-finite"):
        det.update(*sample, "deflate")
    assert det.n == 0 and det.events == []  # nothing half-applied
