"""Coating model (issue 2, item 5; SPEC section 6, Lee et al. 2016)."""

import math

import numpy as np
import pytest

from shellgrip.coating import (
    CoatingParameters,
    CoatingPlanError,
    curing_factor,
    equator_thickness,
    layer_thickness,
    plan_coating,
    predict_thickness,
)


def test_single_layer_by_hand():
    # hand evaluation of SPEC section 6 at tau_w = 300 s, R = 25 mm, pole
    p = CoatingParameters()
    k = math.exp(-2.06e-3 * 300)
    e = math.exp(-2.06e-3 * 574)
    K = (k - e) / 2.06e-3 + 574 * e / 4.3
    h = math.sqrt(3 * 7.1 * 0.025 / (4 * 1070 * 9.81 * K))
    assert curing_factor(300, p) == pytest.approx(K, rel=1e-14)
    assert layer_thickness(0.025, 300) == pytest.approx(h, rel=1e-14)
    assert h == pytest.approx(2.87e-4, rel=2e-3)
    assert layer_thickness(0.025, 300, math.pi / 2) == pytest.approx(h * (1 + math.pi**2 / 40))


def test_layers_compound_with_growing_radius():
    phi, h2 = predict_thickness(0.025, [300, 250], [0.0])
    h1 = layer_thickness(0.025, 300)
    expected = h1 + layer_thickness(0.025 + h1, 250)
    assert h2[0] == pytest.approx(expected, rel=1e-13)


def test_longer_wait_gives_thicker_layers():
    hs = [equator_thickness(0.025, 3, tw) for tw in (240, 300, 360)]
    assert hs[0] < hs[1] < hs[2]


def test_plan_hits_target():
    plan = plan_coating(1.45e-3)
    assert plan.equator_thickness == pytest.approx(1.45e-3, rel=1e-9)
    assert 240 <= plan.tau_w <= 360
    assert equator_thickness(0.025, plan.n_layers, plan.tau_w) == pytest.approx(1.45e-3, rel=1e-9)
    # profile from pole (thinner) to equator
    assert plan.thickness[0] < plan.thickness[-1]
    assert np.all(np.diff(plan.thickness) > 0)


def test_impossible_target_names_nearest():
    with pytest.raises(CoatingPlanError, match="nearest achievable"):
        plan_coating(50e-3, max_layers=3)
    with pytest.raises(ValueError, match="target thickness"):
        plan_coating(-1.0)
