"""Digital twin: Boyle's law, the compressibility correction, object signatures, snaps.

The cavity P-V curve here is the closed-form TEST FIXTURE
:func:`shellgrip.rig.twin.illustrative_buckling_curve` (a cubic with a limit point), not a
solver result; every check is against an independent answer (Boyle's law evaluated
directly, the fixture's own formula, the SPEC section 7 correction).
"""

import numpy as np
import pytest

from shellgrip.rig.clock import ManualClock
from shellgrip.rig.compressibility import P_ATM, cavity_volume_change
from shellgrip.rig.twin import CavityPV, DigitalTwin, GraspObject, illustrative_buckling_curve

V_CAV = 3.2725e-5  # hemisphere R = 25 mm: 2/3 pi R^3 (design.cavity_volume)
ML = 1e-6


@pytest.fixture
def pv():
    return illustrative_buckling_curve(V_CAV)


def test_fixture_curve_has_its_documented_limit_point(pv):
    xb, pb = pv.limit_point
    assert xb / V_CAV == pytest.approx(0.3, abs=0.003)
    assert pb == pytest.approx(200.0, rel=1e-3)


def test_equilibrium_satisfies_boyle(pv):
    tw = DigitalTwin(pv, V_syringe0=100 * ML, V_tubes=5 * ML)
    for s in np.linspace(0, 25 * ML, 11):
        p = tw.update(0.0, s)
        # Boyle: p_atm V0 = (p_atm - p) (V0 + s - dV_cav)
        lhs = P_ATM * tw.V0_sys
        rhs = (P_ATM - p) * (tw.V0_sys + s - tw.dV_cav)
        assert rhs == pytest.approx(lhs, rel=1e-9)
        assert p == pytest.approx(float(pv.pressure(tw.dV_cav)), abs=1e-6)


def test_corrected_curves_for_50_100_150_mL_syringes_coincide(pv):
    # SPEC section 7: after the Boyle correction, deflations with different syringe start
    # volumes coincide - and lie on the cavity's own P-V curve
    s = np.linspace(0, 25 * ML, 400)
    raw, corrected = [], []
    grid = np.linspace(1, 20, 60) * ML
    for v_syr in (50 * ML, 100 * ML, 150 * ML):
        tw = DigitalTwin(pv, V_syringe0=v_syr, V_tubes=5 * ML)
        p = np.array([tw.update(0.0, si) for si in s])
        raw.append(p)
        dvc = cavity_volume_change(s, p, tw.V0_sys)
        # every corrected sample lies on the cavity curve (exact up to the root tolerance)
        assert np.max(np.abs(p - pv.pressure(dvc))) < 1e-6
        corrected.append(np.interp(grid, dvc, p))
    # and the three corrected curves, resampled on one volume grid, coincide
    assert np.max(np.ptp(np.array(corrected), axis=0)) < 0.5  # Pa (resampling only)
    # the raw curves (against syringe stroke) do differ: the correction matters
    assert np.max(np.abs(raw[0] - raw[2])) > 2.0


def _run(pv, obj, z_of_s, V_syr=100 * ML):
    tw = DigitalTwin(pv, V_syringe0=V_syr, V_tubes=5 * ML, obj=obj)
    strokes = np.concatenate([np.linspace(0, 25 * ML, 800), np.linspace(25 * ML, 0, 800)])
    out = [(tw.update(i * 0.01, s, z_of_s(i, s)), tw.dV_cav) for i, s in enumerate(strokes)]
    return tw, np.array(out)


def test_object_signatures_contact_grasp_release(pv):
    obj = GraspObject(radius=0.015, top_z=0.0, hold_stiffness=2e7, touch_gap=1 * ML)

    def z(i, s):  # press 3 mm into the object from 5 mL on, lift it after 25 mL
        return 0.001 if s < 5 * ML else (-0.003 if i < 800 else 0.02)

    tw, rec = _run(pv, obj, z)
    kinds = [e.kind for e in tw.events]
    assert kinds == ["contact", "buckling", "release"]
    contact, buck, rel = tw.events
    # contact: at the same cavity volume the suction is f(x) with x = dV_cav - V_cap, below
    # the free curve (cap of 3 mm on a 15 mm sphere: pi 9e-6 (0.045 - 0.003) / 3 m^3)
    v_cap = np.pi * 9e-6 * 0.042 / 3
    i_mid = np.searchsorted(rec[:800, 1], 5.5 * ML)
    p_t, dvc = rec[i_mid]
    assert p_t == pytest.approx(float(pv.pressure(dvc - v_cap)), abs=1e-6)
    assert p_t < float(pv.pressure(dvc))
    assert buck.extra["grasped"] is True
    # held on inflation (lifted: no cap): suction above the free curve by k_hold (x - x_t)
    i_held = 800 + 100
    p_h, dvc_h = rec[i_held]
    xt = pv.limit_point[0] + 1 * ML
    assert p_h == pytest.approx(float(pv.pressure(dvc_h)) + 2e7 * (dvc_h - xt), abs=1e-6)
    assert p_h > float(pv.pressure(dvc_h)) + 10.0
    # released where x falls back to the touch point; then on the free curve again
    assert rel.dV == pytest.approx(xt, abs=0.05 * ML)
    p_e, dvc_e = rec[-5]
    assert p_e == pytest.approx(float(pv.pressure(dvc_e)), abs=1e-6)


def test_reference_run_has_only_buckling(pv):
    tw, _ = _run(pv, None, lambda i, s: None)
    assert [e.kind for e in tw.events] == ["buckling"]


def test_soft_cavity_with_big_gas_volume_snaps(pv):
    # a steep drop after the peak: the gas-loaded system folds and x jumps (snap-through)
    x = np.array([0.0, 0.2, 0.22, 0.6, 0.9]) * V_CAV
    p = np.array([0.0, 3000.0, 500.0, 600.0, 3000.0])
    soft = CavityPV(x, p, V_CAV, "test fixture: piecewise linear with a steep drop")
    # 500 mL of gas: the peak (3 kPa at 6.5 mL) is reached near s = 21.5 mL, and the drop's
    # slope times V0_sys / p_atm is ~19 > 1, the fold condition of the gas-loaded system
    tw = DigitalTwin(soft, V_syringe0=500 * ML, V_tubes=0.0)
    xs = []
    for s in np.linspace(0, 25 * ML, 400):
        tw.update(0.0, s)
        xs.append(tw.x)
    jumps = np.diff(xs)
    assert jumps.max() > 0.1 * V_CAV  # one big jump
    # and the state after the jump still satisfies Boyle
    assert (P_ATM - tw.p) * (tw.V0_sys + 25 * ML - tw.dV_cav) == pytest.approx(
        P_ATM * tw.V0_sys, rel=1e-9)


def test_curve_csv_round_trip_and_errors(pv, tmp_path):
    path = pv.to_csv(tmp_path / "pv.csv")
    back = CavityPV.from_csv(path, V_CAV)
    assert np.allclose(back.dV, pv.dV) and np.allclose(back.P, pv.P)
    (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="dVbar,P_Pa"):
        CavityPV.from_csv(tmp_path / "bad.csv", V_CAV)
    with pytest.raises(ValueError, match="increase"):
        CavityPV(np.array([0, 2, 1.0]), np.zeros(3), V_CAV)


def test_solver_sign_convention_and_snap_back_are_handled(tmp_path):
    # the solvers write dVbar = (V - V0)/V0 < 0 in deflation; an arc-length path may step
    # back in volume through a snap: the twin keeps the volume-controlled branch
    (tmp_path / "pv_curve.csv").write_text(
        "step,dVbar,P_Pa,P_norm\n0,0.0,0.0,0\n1,-0.1,100,0\n2,-0.2,150,0\n"
        "3,-0.18,120,0\n4,-0.25,110,0\n5,-0.3,160,0\n")
    pv = CavityPV.from_csv(tmp_path / "pv_curve.csv", V_CAV)
    assert np.allclose(pv.dV / V_CAV, [0, 0.1, 0.2, 0.25, 0.3])
    assert np.allclose(pv.P, [0, 100, 150, 110, 160])
    assert pv.limit_point[1] == 150.0


SOLVER_CURVE = __import__("pathlib").Path(__file__).parent / "data" / "axisym_default_pv.csv"


def test_twin_on_the_axisymmetric_solver_curve():
    # the stored output of shellgrip.analysis.deflate for the default design (see the
    # file's header): dVbar < 0 in the solver's convention, read as volume loss
    from shellgrip import GripperDesign

    V0 = GripperDesign().cavity_volume
    pv = CavityPV.from_csv(SOLVER_CURVE, V0)
    assert pv.dV[0] == 0.0 and pv.dV[-1] / V0 == pytest.approx(0.8)
    assert np.all(np.diff(pv.dV) > 0)
    s = np.linspace(0, 25 * ML, 120)
    for v_syr in (50 * ML, 100 * ML, 150 * ML):
        tw = DigitalTwin(pv, V_syringe0=v_syr, V_tubes=5 * ML)
        p = np.array([tw.update(0.0, si) for si in s])
        dvc = cavity_volume_change(s, p, tw.V0_sys)
        # Boyle-corrected samples lie on the solver's curve
        assert np.max(np.abs(p - pv.pressure(dvc))) < 1e-6
    # a kPa-range curve: the gas takes up a visible part of the stroke
    assert s[-1] - dvc[-1] > 1 * ML


def test_from_design_reads_the_solver_result(monkeypatch):
    # the adapter only (the solver itself takes minutes): deflate() is replaced by the
    # stored result of the real solver, in its own convention (dVbar <= 0, P_Pa)
    from types import SimpleNamespace

    from shellgrip import GripperDesign
    from shellgrip.analysis import deflate as deflate_mod

    rows = [r.split(",") for r in SOLVER_CURVE.read_text().splitlines()
            if r and not r.startswith("#")][1:]
    stored = SimpleNamespace(dVbar=np.array([float(r[1]) for r in rows]),
                             P_Pa=np.array([float(r[2]) for r in rows]))
    seen = {}

    def fake_deflate(design, **kw):
        seen.update(kw)
        return stored

    monkeypatch.setattr(deflate_mod, "deflate", fake_deflate)
    d = GripperDesign()
    pv = CavityPV.from_design(d, to=0.8)
    assert seen == {"to": 0.8, "check_bifurcation": False}
    assert np.allclose(pv.dV, -stored.dVbar * d.cavity_volume)
    assert pv.source == "shellgrip.analysis.deflate"


def test_update_along_keeps_the_snap_at_its_time_across_a_long_step(pv):
    # the plunger withdraws at a constant rate; the twin is stepped to 12 s in one call
    # (a stalled simulator thread) through times 50 ms apart: its buckling event falls
    # within 50 ms of the one found with 1 ms steps, and the suction at each time is the
    # fine run's
    q = 2.5 * ML  # per s of clock time
    fine = DigitalTwin(pv, V_syringe0=100 * ML, V_tubes=5 * ML)
    t_fine = np.arange(0.0, 12.0, 0.001)
    p_fine = np.array([fine.update(t, q * t) for t in t_fine])
    (t_ref,) = [e.t for e in fine.events if e.kind == "buckling"]
    # Boyle at the limit point (x_b, p_b): p_atm V0 = (p_atm - p_b) (V0 + s_b - x_b)
    xb, pb = pv.limit_point
    s_b = P_ATM * fine.V0_sys / (P_ATM - pb) - fine.V0_sys + xb
    assert t_ref == pytest.approx(s_b / q, abs=0.002)

    clock = ManualClock()
    tw = DigitalTwin(pv, V_syringe0=100 * ML, V_tubes=5 * ML, plunger=lambda: q * clock.t,
                     clock=clock)
    tw.update_along(np.array([0.0]))
    clock.t = 12.0
    times = np.arange(1, 241) * 0.05
    p = tw.update_along(times)
    (t_along,) = [e.t for e in tw.events if e.kind == "buckling"]
    assert abs(t_along - t_ref) <= 0.05
    k = np.rint(times[:-1] / 0.001).astype(int)  # the fine run's same times
    far = np.abs(times[:-1] - t_ref) > 0.05  # away from the snap itself
    assert np.allclose(p[:-1][far], p_fine[k][far], rtol=1e-6, atol=1e-6)


def test_update_along_never_steps_the_twin_back_for_a_late_caller(pv):
    # two sensor clients (a reconnect while the old connection's thread still runs): the
    # second asks for times the first has passed; they are taken at the last time, so the
    # plunger input and the suction stay where they were, and the next call goes on from
    # there with the inputs interpolated from that time
    q = 2.5 * ML
    clock = ManualClock()
    tw = DigitalTwin(pv, V_syringe0=100 * ML, V_tubes=5 * ML, plunger=lambda: q * clock.t,
                     clock=clock)
    tw.update_along(np.array([0.0]))
    clock.t = 2.0
    p_new = tw.update_along(np.array([1.0, 2.0]))
    p_late = tw.update_along(np.array([0.5, 1.5]))  # behind the twin: clipped to 2.0
    assert np.all(p_late == p_new[-1]) and tw._inputs[0] == 2.0
    assert tw.s == pytest.approx(q * 2.0, rel=1e-12)
    clock.t = 3.0
    p_next = tw.update_along(np.array([2.5, 3.0]))
    assert tw.s == pytest.approx(q * 3.0, rel=1e-12) and p_next[1] > p_next[0] > p_new[-1]
