"""Offline detectors on SYNTHETIC trials with known key points (SPEC section 8)."""

import numpy as np
import pytest

from shellgrip.sensing.changepoint import OptimalPartition
from shellgrip.sensing.detectors import (
    BucklingDetector,
    ContactDetector,
    DetectorSettings,
    PassageDetector,
    ReleaseDetector,
    _buckling_signal,
    classify_passages,
    detect,
    find_spikes,
)
from shellgrip.sensing.reference import ReferenceCurve
from shellgrip.sensing.synthetic import (
    ParametricPV,
    SyntheticConfig,
    TabulatedPV,
    synthetic_grasp,
    synthetic_trial,
)
from shellgrip.sensing.trial import ML


@pytest.fixture(scope="module")
def grasps():
    return [synthetic_grasp(seed) for seed in (11, 12, 13)]


def test_key_points_within_a_few_samples(grasps):
    # ground truth from the generator; noise 2 Pa + 10-bit ADC quantisation (4.9 Pa)
    for trial, ref, truth in grasps:
        d = detect(trial, ref)
        assert abs(d.contact.index - truth.contact) <= 6
        assert abs(d.buckling.index - truth.buckling) <= 5
        # the centred 30-point mean of a falling metric crosses the threshold late by
        # 15 - 30 thr / hold samples plus the fall time: a lag of ~5-15 samples here
        assert -3 <= d.release.index - truth.release <= 20
        assert len(d.passages) == len(truth.passages)
        for ev, (i, amp, kind) in zip(d.passages, truth.passages, strict=True):
            assert abs(ev.index - i) <= 15
            assert ev.kind == kind
            assert ev.amplitude_Pa == pytest.approx(amp, rel=0.15, abs=6.0)


def test_json_shape(grasps):
    trial, ref, _ = grasps[0]
    out = detect(trial, ref).to_dict()
    for key in ("contact", "buckling", "release"):
        assert set(out[key]) == {"index", "t_s", "dV_mL", "p_Pa"}
        i = out[key]["index"]
        assert out[key]["dV_mL"] == pytest.approx(trial.dV[i] / ML)
    assert all(set(p) == {"index", "t_s", "amplitude_Pa", "kind"} for p in out["passages"])


def test_no_false_contact_on_the_reference_itself_or_a_second_empty_run():
    _, ref, _ = synthetic_grasp(21)
    for trial in (ref, synthetic_trial(seed=99, with_object=False)[0]):
        d = detect(trial, ref)
        assert d.contact is None
        assert d.release is None
        assert d.passages == ()
        # the empty gripper still buckles
        assert d.buckling is not None
    # on itself the metric is exactly zero (alignment by volume is exact on its own samples)
    m = ContactDetector().fit(ref).metric(ref)
    assert np.nanmax(np.abs(m)) < 1e-12


def test_buckling_decision_is_within_tolerance_of_the_whole_deflation_optimum(grasps):
    for trial, ref, truth in grasps[:2]:
        det = BucklingDetector().fit(ref)
        a, b = 0, truth.buckling + 1500  # the optimum of this shortened deflation
        i, decided = det.locate(trial, a, b)
        assert decided < b - 1  # decided well before the end of deflation
        r = det.region(trial, a, b)
        y, x = _buckling_signal("linear", 30, trial.dV[r:b], trial.p[r:b])
        op = OptimalPartition(det.penalty_, "linear")
        op.extend(y, x)
        assert abs(r + op.changes()[0] - i) <= det.certainty_tolerance


def test_buckling_mask_and_explicit_penalty():
    trial, ref, truth = synthetic_grasp(5)
    trial = trial.slice(0, truth.buckling + 2500)  # keeps the no-decision DP runs short
    det = BucklingDetector(mask_fraction=0.25).fit(ref)
    assert det.mask_volume_ == pytest.approx(0.25 * ref.dV.max(), rel=1e-3)
    # a mask past the buckling volume hides it: the next change found is later
    late = BucklingDetector(mask_fraction=0.5, penalty=det.penalty_).fit(ref)
    ev = late.predict(trial)
    assert not ev or ev[0].index > truth.buckling + 100
    # a huge penalty finds nothing
    assert BucklingDetector(penalty=1e12).fit(ref).predict(trial) == []


def test_mean_cost_variant_finds_buckling_too():
    trial, ref, truth = synthetic_grasp(7)
    d = detect(trial, ref, buckling_cost="mean")
    # the centred 30-sample slope window sees the snap ~15 samples early
    assert abs(d.buckling.index - truth.buckling) <= 20


def test_tabulated_solver_curve_reference():
    # a curve given as dVbar / P arrays, as a solver returns it (dVbar < 0 in deflation)
    par = ParametricPV()
    V0 = 32.7 * ML
    dv = np.linspace(0, 25 * ML, 4001)  # 0.006 mL spacing, finer than the 0.05 mL snap
    tab = TabulatedPV(-dv / V0, par.deflate(dv), V0, dV_buckle=par.dV_buckle)
    trial, ref, truth = synthetic_grasp(3, curve=tab)
    d = detect(trial, ref)
    assert abs(d.contact.index - truth.contact) <= 6
    assert abs(d.buckling.index - truth.buckling) <= 6


def test_release_rule_literal_matlab_can_fire_at_the_start():
    # with the literal rule (no arming), noise right at the start of inflation can fire;
    # the armed rule never fires before the metric has risen
    trial, ref, truth = synthetic_grasp(2)
    armed = ReleaseDetector().fit(ref).predict(trial)[0]
    assert armed.index >= truth.release - 3
    literal = ReleaseDetector(require_above_first=False).fit(ref).predict(trial)[0]
    assert literal.index <= armed.index


def test_find_spikes_and_classification():
    e = np.zeros(100)
    e[10:13] = [-20, -50, -20]
    e[16:18] = [-30, -30]  # same sign, gap 3 < min_gap: merges
    e[40:42] = [25, 10]
    e[60:62] = [-40, -40]
    spikes = find_spikes(e, 15.0, min_gap=5)
    assert spikes == [(10, 18, 11), (40, 41, 40), (60, 62, 60)]
    assert classify_passages([-50, 25, -40], None, 0.8) == ["insertion", "removal", "insertion"]
    assert classify_passages([-50, 25], 30.0, 0.8) == ["insertion", "removal"]
    assert classify_passages([], None, 0.8) == []


def test_passage_threshold_calibration():
    _, ref, _ = synthetic_grasp(1)
    det = PassageDetector().fit(ref)
    assert det.threshold_ >= 3 * 5000 / 1024
    noisy_ref, _ = synthetic_trial(config=SyntheticConfig(noise_Pa=6.0), seed=4,
                                   with_object=False)
    assert PassageDetector().fit(noisy_ref).threshold_ > det.threshold_
    assert PassageDetector(threshold_Pa=50.0).fit().threshold_ == 50.0


def test_errors_are_clear():
    trial, ref, _ = synthetic_grasp(1)
    with pytest.raises(ValueError, match="not fitted"):
        ContactDetector().predict(trial)
    with pytest.raises(ValueError, match="window"):
        ContactDetector(window=1)
    with pytest.raises(ValueError, match="cost"):
        BucklingDetector(cost="clinear")
    with pytest.raises(ValueError, match="unknown detector setting"):
        DetectorSettings.from_kwargs(treshold=0.1)
    no_inflate = ReferenceCurve(ref.dV[ref.mask("deflate")], ref.p[ref.mask("deflate")])
    with pytest.raises(ValueError, match="no inflate curve"):
        ReleaseDetector().fit(no_inflate)
    d = detect(trial, no_inflate)  # release is skipped, the rest still runs
    assert d.release is None and d.contact is not None


def test_reference_idle_noise_needs_one_long_idle_stretch():
    """The idle noise comes from idle stretches of >= 10 samples: 12 idle samples whose
    steps are -5, -4, ..., 5 Pa give 1.4826 MAD(diff) / sqrt 2 = 1.4826 * 3 / sqrt 2 (by
    hand: median step 0, absolute deviations 0, 1, 1, ..., 5, 5 with median 3); idle
    samples only in short pieces (as many in all) give NaN, with no warning (hypothesis
    found the empty-median warning)."""
    import warnings

    from shellgrip.sensing.trial import Trial

    n_def = 20
    dV = np.concatenate([np.linspace(0, 2e-5, n_def), np.full(12, 2e-5)])
    p = np.concatenate([np.linspace(0, 100, n_def),
                        100 + np.cumsum(np.concatenate([[0.0], np.arange(-5.0, 6.0)]))])
    long = Trial(np.arange(32.0), dV, p, np.array(["deflate"] * n_def + ["idle"] * 12))
    assert ReferenceCurve.from_trial(long).idle_noise_Pa == pytest.approx(
        1.4826 * 3 / np.sqrt(2), rel=1e-12)
    phase = np.array(["deflate", "idle"] * 16)
    short = Trial(np.arange(32.0), np.linspace(0, 2e-5, 32), np.linspace(0, 100, 32), phase)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.isnan(ReferenceCurve.from_trial(short).idle_noise_Pa)


def test_reference_too_steep_to_interpolate_is_refused_clearly():
    """Two deflation samples 2.2e-311 m^3 apart (a subnormal step, found by hypothesis)
    would give an infinite interpolation slope: refused with a message, not an overflow
    warning and infinite pressures downstream."""
    import warnings

    from shellgrip.sensing.trial import Trial

    ref = Trial(np.array([1.0, 2.0]), np.array([0.0, 2.22507386e-311]), np.array([0.0, 1.0]),
                np.array(["deflate", "deflate"]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match="reference deflation curve: .*too steep"):
            ReferenceCurve.from_trial(ref)
