"""Boyle correction (issue 2, item 6; SPEC section 7)."""

import numpy as np
import pytest

from shellgrip.rig.compressibility import (
    P_ATM,
    cavity_volume_change,
    syringe_volume_change,
    system_pressure,
)


def test_round_trip():
    rng = np.random.default_rng(0)
    dvs = rng.uniform(0, 25e-6, 100)
    p = rng.uniform(0, 4000, 100)
    dvc = cavity_volume_change(dvs, p, 150e-6)
    assert np.allclose(syringe_volume_change(dvc, p, 150e-6), dvs, rtol=0, atol=1e-18)


def test_boyle_by_hand():
    # isothermal: P0 V0 = P (V0 + dVs - dVc)
    V0, dvs, p = 100e-6, 10e-6, 2000.0
    dvc = float(cavity_volume_change(dvs, p, V0))
    assert P_ATM * V0 == pytest.approx((P_ATM - p) * (V0 + dvs - dvc), rel=1e-14)


def test_three_syringes_collapse_after_correction():
    V_cav, V_tube = 3.27e-5, 5e-6

    def cavity(dv):  # a stiffening cavity law (synthetic), Pa
        x = dv / V_cav
        return 800 * x + 3000 * x**3

    curves = []
    for v_syr in (50e-6, 100e-6, 150e-6):
        V0 = v_syr + V_tube + V_cav
        strokes = np.linspace(0, 25e-6, 40)
        p = np.array([system_pressure(s, cavity, V0, bracket=(0, s + 1e-12))[1] for s in strokes])
        curves.append((strokes, p, cavity_volume_change(strokes, p, V0)))
    # raw curves differ visibly (a bigger syringe needs a longer stroke) ...
    p_at_raw = [np.interp(15e-6, s, p) for s, p, _ in curves]
    assert np.ptp(p_at_raw) > 0.05 * np.mean(p_at_raw)
    # ... corrected ones coincide with the cavity's own law
    for _, p, dvc in curves:
        assert np.allclose(p, cavity(dvc), rtol=1e-9, atol=1e-9)


def test_rejects_bad_input():
    with pytest.raises(ValueError, match="V0_system"):
        cavity_volume_change(1e-6, 100, 0.0)
    with pytest.raises(ValueError, match="absolute pressure"):
        cavity_volume_change(1e-6, 2e5, 1e-4)
