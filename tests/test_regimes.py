"""Regime metrics (SPEC section 5) against hand-computed answers."""

import math

import numpy as np
import pytest

from shellgrip.analysis.regimes import (
    Regime,
    classification_margin,
    classify,
    detect_onset,
    drop_metric,
    hinge_fit,
    ovalisation,
    resample_uniform,
)


def test_resample_linear_curve_nonuniform_readings():
    # P = 1000 |dVbar| read at irregular volumes: the resampled curve is exact.
    v = -np.sort(np.concatenate([[0.0, 0.84], np.random.default_rng(0).uniform(0, 0.84, 37)]))
    vr, pr = resample_uniform(v, 1000 * np.abs(v))
    assert vr.size == 85  # 0, -0.01, ..., -0.84
    assert vr[-1] == pytest.approx(-0.84)
    np.testing.assert_allclose(np.diff(vr), -0.01, atol=1e-12)
    np.testing.assert_allclose(pr, 1000 * np.abs(vr), atol=1e-9)


def test_resample_drops_backtracking_path():
    # A path that steps back in volume (snap-back): readings 3 is dropped, so at
    # dVbar = -0.21 we interpolate between (-0.2, 20) and (-0.25, 8): 20 - 12 * 0.2 = 17.6.
    v = np.array([0.0, -0.1, -0.2, -0.15, -0.25])
    p = np.array([0.0, 10.0, 20.0, 5.0, 8.0])
    vr, pr = resample_uniform(v, p, step=0.01)
    assert pr[np.argmin(np.abs(vr + 0.21))] == pytest.approx(17.6)
    assert vr.size == 26


def test_resample_rejects_bad_step_and_nan():
    with pytest.raises(ValueError, match="step"):
        resample_uniform([0, -0.1], [0, 1], step=0)
    with pytest.raises(ValueError, match="non-finite"):
        resample_uniform([0, -0.1, -0.2], [0, np.nan, 1])


def test_drop_metric_hand_computed():
    # readings at the uniform step already: largest drop (3 - 1.5)/3 = 0.5 after reading 3
    v = -0.01 * np.arange(6)
    p = np.array([0.0, 1.0, 2.0, 3.0, 1.5, 2.0])
    m, k = drop_metric(v, p)
    assert m == pytest.approx(0.5)
    assert k == 3


def test_drop_metric_sees_a_snap_resolved_by_many_small_steps():
    # Snap from P = 3 to 1.5 spread over 50 tiny adaptive steps between dVbar -0.03 and
    # -0.031, then P = 1.6 at -0.04.  Resampled at 0.01: P(-0.03) = 3, P(-0.04) = 1.6,
    # so M_DC = (3 - 1.6)/3 = 0.4667; the raw consecutive readings never drop by more
    # than 3 %.
    v = np.concatenate([[0, -0.01, -0.02, -0.03], np.linspace(-0.0302, -0.031, 50), [-0.04]])
    p = np.concatenate([[0, 1, 2, 3], np.linspace(3 - 1.5 / 50, 1.5, 50), [1.6]])
    raw = (p[1:-1] - p[2:]) / p[1:-1]
    assert raw.max() < 0.03
    m, _ = drop_metric(v, p)
    assert m == pytest.approx(1.4 / 3)


def test_drop_metric_of_rising_curve_is_zero():
    v = -0.01 * np.arange(20)
    m, k = drop_metric(v, 100 * np.abs(v) + 50 * v**2)
    assert m == 0.0 and k is None


def _rotation(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


@pytest.mark.parametrize("alpha_deg", [0.0, 17.0, 45.0, 73.5, 128.0])
def test_ovalisation_of_rotated_ellipse(alpha_deg):
    # Reference circle R = 25 mm; deformation F = Q diag(1+e1, 1+e2) Q^T in the plane with
    # Q a rotation by alpha: diameters along the principal axes scale by 1+e1 and 1+e2, so
    # M_CF = |e1 - e2| = 0.17 exactly; u_r = R[(e1+e2)/2 + (e1-e2)/2 cos 2(phi-alpha)], so
    # the n = 2 amplitude is R (e1 - e2)/2.  The ring is then tilted by a random 3D
    # rotation, the nodes start at a random phase, and the deformed ring is translated.
    rng = np.random.default_rng(int(alpha_deg * 10))
    R, e1, e2, m = 0.025, 0.12, -0.05, 64
    a = math.radians(alpha_deg)
    phi = rng.uniform(0, 2 * np.pi) + 2 * np.pi * np.arange(m) / m
    X2 = R * np.column_stack([np.cos(phi), np.sin(phi)])
    Q = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    F = Q @ np.diag([1 + e1, 1 + e2]) @ Q.T
    Y2 = X2 @ F.T
    Rot = _rotation(rng)
    X = np.column_stack([X2, np.zeros(m)]) @ Rot.T
    Y = np.column_stack([Y2, np.zeros(m)]) @ Rot.T + np.array([1e-3, -2e-3, 5e-4])
    res = ovalisation(X, Y)
    assert res.M_CF == pytest.approx(0.17, abs=1e-6)
    assert res.ratio_13 == pytest.approx(1 + e1, abs=1e-6)
    assert res.ratio_24 == pytest.approx(1 + e2, abs=1e-6)
    assert res.n2_amplitude == pytest.approx(R * (e1 - e2) / 2, rel=1e-9)
    axis = math.cos(res.axis_angle) * np.array(res.e1) + math.sin(res.axis_angle) * np.array(
        res.e2)
    expected = Rot @ np.array([math.cos(a), math.sin(a), 0.0])
    assert abs(axis @ expected) == pytest.approx(1.0, abs=1e-9)


def test_ovalisation_fixed_nodes_would_miss_the_axes():
    # At alpha = 45 deg the diameters through the nodes at 0 and 90 deg both scale by
    # sqrt(((1+e1)^2 + (1+e2)^2)/2): a fixed-node M_CF is 0, the principal-axis one 0.17.
    R, e1, e2, m = 1.0, 0.12, -0.05, 48
    phi = 2 * np.pi * np.arange(m) / m
    X = np.column_stack([R * np.cos(phi), R * np.sin(phi), np.zeros(m)])
    c, s = math.cos(math.pi / 4), math.sin(math.pi / 4)
    Q = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    Y = X @ (Q @ np.diag([1 + e1, 1 + e2, 1]) @ Q.T).T
    fixed = abs(np.linalg.norm(Y[0] - Y[24]) / 2 - np.linalg.norm(Y[12] - Y[36]) / 2)
    assert fixed < 1e-12
    assert ovalisation(X, Y).M_CF == pytest.approx(0.17, abs=1e-6)


def test_ovalisation_nonuniform_nodes_and_axisymmetric_shrink():
    rng = np.random.default_rng(3)
    phi = np.sort(rng.uniform(0, 2 * np.pi, 90))
    X = np.column_stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)])
    # uniform shrink by 10 % plus a sag in z: no ovalisation
    Y = 0.9 * X + np.array([0, 0, -0.2])
    assert ovalisation(X, Y).M_CF < 1e-9
    # ellipse along x on non-uniform nodes: M_CF = 0.2 - (-0.1) = 0.3 (cubic spline, 90 nodes)
    Y = X * np.array([1.2, 0.9, 1.0])
    assert ovalisation(X, Y).M_CF == pytest.approx(0.3, abs=1e-5)


def test_ovalisation_input_errors():
    with pytest.raises(ValueError, match="shape"):
        ovalisation(np.zeros((10, 2)), np.zeros((10, 2)))
    with pytest.raises(ValueError, match="at least 8"):
        ovalisation(np.ones((4, 3)), np.ones((4, 3)))


def test_hinge_fit_recovers_kink():
    s = np.linspace(0, 0.84, 85)
    p = np.where(s < 0.3, 1000 * s, 300 + 200 * (s - 0.3))
    k, s1, s2, rss = hinge_fit(s, p)
    assert s[k] == pytest.approx(0.3)
    assert s1 == pytest.approx(1000) and s2 == pytest.approx(200)
    assert rss < 1e-12


def test_detect_onset_slope_change_drop_and_none():
    # kink at dVbar = -0.3 (P = 300, slope 1000 -> 200, ratio 0.2)
    v = -np.linspace(0, 0.84, 85)
    s = -v
    on = detect_onset(v, np.where(s < 0.3, 1000 * s, 300 + 200 * (s - 0.3)))
    assert on.method == "slope_change"
    assert on.dVbar == pytest.approx(-0.3) and on.P == pytest.approx(300)
    assert on.slope_ratio == pytest.approx(0.2)
    # straight line: no onset
    assert detect_onset(v, 1000 * s).method == "none"
    # snap at dVbar = -0.4: P 400 -> 200
    p = np.where(s <= 0.4 + 1e-12, 1000 * s, 200 + 100 * (s - 0.4))
    on = detect_onset(v, p)
    assert on.method == "pressure_drop"
    assert on.dVbar == pytest.approx(-0.4) and on.P == pytest.approx(400)


def test_classify_thresholds():
    assert classify(0.2, 0.5) is Regime.DESTRUCTIVE
    assert classify(0.15, 0.5) is Regime.CONSTRUCTIVE  # strictly above the threshold
    assert classify(0.1, 0.11) is Regime.CONSTRUCTIVE
    assert classify(0.1, 0.10) is Regime.FILM
    assert classify(0.1, 0.11, cf_threshold=0.2) is Regime.FILM
    assert classify(0.1, 0.0, dc_threshold=0.05) is Regime.DESTRUCTIVE
    assert Regime.CONSTRUCTIVE.label == "constructive"
    with pytest.raises(ValueError, match="M_CF"):
        classify(0.1, float("nan"))


def test_classification_margin():
    assert classification_margin(0.3, 0.0) == pytest.approx(1.0)  # (0.3-0.15)/0.15
    assert classification_margin(0.0, 0.2) == pytest.approx(1.0)  # min(1, 1)
    assert classification_margin(0.12, 0.09) == pytest.approx(0.1)  # min(0.2, 0.1)


def test_advancing_readings_keeps_first_arrivals():
    from shellgrip.analysis.regimes import advancing_readings

    # hand answer: the dip back (1.5, 1.8) and the repeated 2.5 are not new ground
    keep = advancing_readings([0, 1, 2, 1.5, 1.8, 2.5, 2.5, 3.0])
    assert keep.tolist() == [True, True, True, False, False, True, False, True]
