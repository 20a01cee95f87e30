"""Volume-controlled deflation of the 3D gripper: exactness, outputs, a second method and
an analytic pre-buckling stiffness."""

import csv
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from shellgrip.analysis.deflate3d import Deflate3DOptions, deflate3d
from shellgrip.design import GripperDesign
from shellgrip.shell.gripper import GripperMesh

COARSE = GripperMesh(16, 4, 3)


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """Default design, coarse mesh, no imperfection, first 8 % of the stroke at the SPEC
    rate (0.84 in 20 s)."""
    out = tmp_path_factory.mktemp("run")
    opt = Deflate3DOptions(to=0.08, period=20.0 * 0.08 / 0.84, mesh=COARSE, imperfection=0.0,
                           dt_initial=0.05, snapshot_dv=0.02)
    return deflate3d(GripperDesign(), opt, out=out, progress=False), out


def test_volume_is_met_at_every_increment(short_run):
    res, _ = short_run
    assert res.stopped is None
    assert res.increments >= 5
    # exact volume control: VERIFICATION by construction, to 1e-8 relative (issue 5)
    assert np.max(res.volume_error) < 1e-8
    assert res.dVbar[-1] == pytest.approx(-0.08, abs=1e-9)
    # SPEC sign: suction is positive in deflation and grows on the way
    assert np.all(res.P[1:] > 0)
    assert res.P[-1] > res.P[1]


def test_quasi_static_energy_ratio(short_run):
    res, _ = short_run
    # the usual quasi-static criterion for implicit/explicit dynamics runs: kinetic energy a
    # few per cent of the strain energy at most (the largest ratio is at the impulsive start
    # of the volume ramp, and it decays; with dt_max 0.05 s the HHT steps damp that start-up
    # transient less than with 0.2 s: 5.9 % here, below 5 % before)
    ratio = res.summary()["kinetic_to_strain_max"]
    assert ratio < 0.08
    late = res.kinetic[-5:] / res.strain[-5:]
    assert np.all(late < 1e-3)


def test_ovalisation_at_contact(short_run):
    # the short run never touches: NaN; with a contact history that touches at the last
    # increment it is the end-of-run M_CF, which _metrics computes on its own path
    res, _ = short_run
    assert np.isnan(res.M_CF_contact) and np.isnan(res.summary()["M_CF_contact"])
    gap = np.ones(len(res.P))
    gap[-1] = -1e-6
    touched = replace(res, contact_gap=gap)
    assert touched.contact_dVbar == res.dVbar[-1]
    assert touched.M_CF_contact == pytest.approx(res.M_CF, rel=1e-12, abs=1e-15)


def test_outputs_written(short_run):
    res, out = short_run
    rows = list(csv.DictReader(open(out / "curve.csv")))
    assert len(rows) == res.increments + 1
    assert set(rows[0]) >= {"increment", "time_s", "dVbar", "P_Pa", "P_norm", "kinetic_J",
                            "strain_J"}
    assert float(rows[-1]["P_Pa"]) == pytest.approx(res.P[-1], rel=1e-8)
    eq = np.load(out / "equator.npz")
    assert eq["positions"].shape == (res.increments + 1, COARSE.n_circ, 3)
    pvd = (out / "snapshots.pvd").read_text()
    assert pvd.count("<DataSet") >= 3
    import meshio

    first = pvd.split('file="')[1].split('"')[0]
    m = meshio.read(out / first)
    assert m.points.shape[0] == res.model.mesh.n_points
    assert m.point_data["displacement"].shape == (res.model.mesh.n_points, 3)
    summary = json.loads((out / "summary.json").read_text())
    for key in ("regime", "regime_name", "M_DC", "M_CF", "onset_dVbar", "onset_P_Pa",
                "increments", "elapsed_s", "mesh", "curve_csv"):
        assert key in summary
    assert (out / "pv_curve.png").stat().st_size > 1000
    from shellgrip.analysis.deflate3d import plot_shape

    plot_shape(res, out / "shape.png")
    assert (out / "shape.png").stat().st_size > 1000


def test_static_path_agrees_with_dynamics_before_buckling(short_run):
    """Second method: arc-length statics traces the same pre-buckling curve (the dynamic
    run is quasi-static, so the pressures must agree to the inertia/damping level)."""
    res, _ = short_run
    opt = Deflate3DOptions(to=0.08, method="static", mesh=COARSE, imperfection=0.0,
                           ds_initial=0.02, ds_max=0.02)
    st = deflate3d(GripperDesign(), opt, progress=False)
    assert st.stopped is None
    assert np.max(st.volume_error) < 1e-8
    p_dyn = np.interp(0.06, -res.dVbar, res.P)
    p_sta = np.interp(0.06, -st.dVbar, st.P)
    assert p_sta == pytest.approx(p_dyn, rel=0.01)


def test_determinant_sign_of_a_superlu_factorisation():
    """The stability monitor of the static path: sign(det) from SuperLU's factors must
    equal numpy's (an independent LU)."""
    import scipy.sparse as sp

    from shellgrip.analysis.deflate3d import _bordered_lu, _det_sign

    rng = np.random.default_rng(4)
    for _ in range(10):
        n = 12
        K = rng.standard_normal((n, n))
        K = K + K.T
        dg = rng.standard_normal(n)
        A = np.block([[K, -dg[:, None]], [dg[None, :], np.zeros((1, 1))]])
        lu = _bordered_lu(sp.csc_matrix(K), dg)
        assert _det_sign(lu) == int(np.sign(np.linalg.det(A)))


def test_bordered_tangent_of_the_gripper_factorises_with_diagonal_pivots():
    """The static path's volume-bordered tangent: symmetric ordering and diagonal pivots
    (the dense border ordered last gets a nonzero pivot), no threshold-pivoting fallback,
    the solve equal to an independent dense one, and less fill than SuperLU's partial
    pivoting (N = 32: 2.8e6 -> 5.1e5 entries, docs/deflation.md)."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    from shellgrip.analysis.deflate3d import _bordered_lu, _det_sign, build_model

    model, _ = build_model(GripperDesign(), Deflate3DOptions(mesh=COARSE, imperfection=0.0))
    u = np.zeros(model.n_free)
    _, K = model.internal(u)
    _, dV, _ = model.volume_derivatives(u)
    dg = dV / model.V0
    lu = _bordered_lu(K.tocsc(), dg)
    A = np.block([[K.toarray(), -dg[:, None]], [dg[None, :], np.zeros((1, 1))]])
    b = np.random.default_rng(1).standard_normal(A.shape[0])
    x = lu.solve(b)
    assert not lu.pivoting
    assert np.allclose(x, np.linalg.solve(A, b), rtol=1e-8, atol=1e-12 * np.abs(x).max())
    assert _det_sign(lu) == int(np.sign(np.linalg.slogdet(A)[0]))
    partial = spla.splu(sp.csc_matrix(A), permc_spec="MMD_AT_PLUS_A")
    assert lu.lu.L.nnz + lu.lu.U.nnz < partial.L.nnz + partial.U.nnz


def test_classification_of_runs_that_stop():
    """A run that stops inside a snap (P falls > 15 % after its maximum at constant
    volume) is destructive; one that stops otherwise is undetermined (regime 0)."""
    from shellgrip.analysis.deflate3d import _metrics

    opt = Deflate3DOptions()
    ang = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    ring = np.stack([0.025 * np.cos(ang), 0.025 * np.sin(ang), 0 * ang], 1)
    dv = np.concatenate([np.linspace(0, -0.2, 21), [-0.2, -0.2, -0.2]])
    P = np.concatenate([1000 * dv[:21] ** 2, [30.0, 10.0, -50.0]])
    eq = np.repeat(ring[None], dv.size, axis=0)
    m = _metrics(dv, P, eq, ring, opt, stopped=True)
    assert m["regime"] == 1 and m["onset"].method == "snap_unresolved"
    assert m["onset"].dVbar == pytest.approx(-0.2)
    assert m["M_DC"] > 1.0
    m = _metrics(dv[:21], P[:21], eq[:21], ring, opt, stopped=True)
    assert m["regime"] == 0
    m = _metrics(dv[:21], P[:21], eq[:21], ring, opt, stopped=False)
    assert m["regime"] == 3
    # the same readings, but the integrator stopped because a step gained energy from
    # nothing: a numerical instability, not a snap (session 3, the (0.04, 0.06) design)
    from shellgrip.analysis.deflate3d import final_metrics

    newton_stop = "no convergence at t = 16.2 s with dt = dt_min"
    m = final_metrics(dv, P, eq, ring, opt, newton_stop)
    assert m["regime"] == 1 and m["onset"].method == "snap_unresolved"
    energy_stop = "energy grows by 0.00182 J in one step at t = 16.2325 s"
    m = final_metrics(dv, P, eq, ring, opt, energy_stop)
    assert m["regime"] == 0 and "gained energy" in m["regime_name"]
    # the same Newton stop, but with the film against the shell at the pressure maximum:
    # contact chatter, not read as a snap (session 4, thick shells at the stroke's end)
    gap = np.where(np.arange(dv.size) >= 20, -1e-5, 1e-3)
    m = final_metrics(dv, P, eq, ring, opt, newton_stop, gap=gap)
    assert m["regime"] == 0 and "in contact" in m["regime_name"]
    m = final_metrics(dv, P, eq, ring, opt, newton_stop, gap=np.full(dv.size, 1e-3))
    assert m["regime"] == 1  # no contact: still the unresolved snap


def test_a_run_that_stopped_with_its_cavity_closed_is_classified_on_its_stroke():
    """Thick designs stop where the film lies on the whole shell (session 7: (0.1, 0.025)
    at dVbar -0.815 with every film vertex within 5 % of contact): that is the end of
    their stroke, classified from M_DC and M_CF up to there; a stop with part of the film
    still off the shell stays undetermined, and so does a drop that came in contact."""
    from shellgrip.analysis.deflate3d import CLOSED_FRACTION, final_metrics

    opt = Deflate3DOptions()
    ang = np.linspace(0, 2 * np.pi, 32, endpoint=False)
    ring = np.stack([0.025 * np.cos(ang), 0.025 * np.sin(ang), 0 * ang], 1)
    dv = np.linspace(0, -0.81, 82)
    P = 1000 * dv ** 2
    # the equator ovalises linearly to r1/r2 = 1.5 (M_CF about 0.2) or not at all
    scale = 1 + 0.2 * dv[:, None] / dv[-1] * np.cos(2 * ang)[None]
    oval = ring[None] * np.stack([scale, scale, np.ones_like(scale)], -1)
    round_ = np.repeat(ring[None], dv.size, axis=0)
    stop = "no convergence at t = 19.4 s with dt = dt_min"
    gap = np.where(dv < -0.6, -1e-6, 1e-3)
    closed = np.where(dv < -0.6, np.linspace(0, 1, dv.size), 0.0)
    assert closed[-1] >= CLOSED_FRACTION
    m = final_metrics(dv, P, round_, ring, opt, stop, gap=gap, on_shell=closed)
    assert m["regime"] == 3 and "cavity closed at dVbar -0.810" in m["regime_name"]
    m = final_metrics(dv, P, oval, ring, opt, stop, gap=gap, on_shell=closed)
    assert m["regime"] == 2 and m["M_CF"] > 0.1
    half = closed * 0.5
    m = final_metrics(dv, P, oval, ring, opt, stop, gap=gap, on_shell=half)
    assert m["regime"] == 0  # half the film still off the shell: not the end
    # an energy stop at the end: the readings are accepted steps, the gaining one is not
    m = final_metrics(dv, P, oval, ring, opt, "energy grows by 1 J in one step", gap=gap,
                      on_shell=closed)
    assert m["regime"] == 2 and "gained energy" in m["regime_name"]
    m = final_metrics(dv, P, oval, ring, opt, "energy grows by 1 J in one step", gap=gap,
                      on_shell=half)
    assert m["regime"] == 0 and "undetermined" in m["regime_name"]
    # a 30 % drop at dVbar -0.7, while in contact: contact chatter, not a snap
    Pd = np.where(dv < -0.7, 0.7 * P, P)
    m = final_metrics(dv, Pd, round_, ring, opt, stop, gap=gap, on_shell=closed)
    assert m["regime"] == 0 and m["M_DC"] > 0.15
    # the same drop before contact is a snap, whatever the end
    m = final_metrics(dv, Pd, round_, ring, opt, stop, gap=np.full(dv.size, 1e-3),
                      on_shell=closed)
    assert m["regime"] == 1


def test_a_run_that_stopped_within_one_step_of_the_end_is_classified():
    """A stop within one dv_step (0.01) of the stroke's end is read as a completed run
    (the resampled curve and the equator are all there); one 0.02 short is not."""
    from shellgrip.analysis.deflate3d import final_metrics

    opt = Deflate3DOptions()
    ang = np.linspace(0, 2 * np.pi, 32, endpoint=False)
    ring = np.stack([0.025 * np.cos(ang), 0.025 * np.sin(ang), 0 * ang], 1)
    stop = "energy grows by 0.00235 J in one step at t = 19.9836 s"
    for end, regime in ((-0.8393, 3), (-0.82, 0)):
        dv = np.linspace(0, end, 85)
        P = 1000 * dv ** 2
        eq = np.repeat(ring[None], dv.size, axis=0)
        m = final_metrics(dv, P, eq, ring, opt, stop)
        assert m["regime"] == regime, m["regime_name"]
    assert "within one dv_step" in final_metrics(
        np.linspace(0, -0.8393, 85), 1000 * np.linspace(0, -0.8393, 85) ** 2,
        np.repeat(ring[None], 85, axis=0), ring, opt, stop)["regime_name"]


def test_cf_at_max_classifies_on_the_largest_ovalisation():
    """A thick shell that ovalises mid-stroke and is pressed round again by the film late
    in the stroke (session 21: M_CF_max 0.68-0.78 at N = 16-48, M_CF at the end 0.276 /
    0.044 / 0.022 for (0.0747, 0.04)): film deformation read at the end, constructive read
    at the maximum; both values are reported either way, and so is which one decided."""
    from shellgrip.analysis.deflate3d import _metrics, final_metrics
    from shellgrip.analysis.regimes import classifying_cf

    ang = np.linspace(0, 2 * np.pi, 32, endpoint=False)
    ring = np.stack([0.025 * np.cos(ang), 0.025 * np.sin(ang), 0 * ang], 1)
    dv = np.linspace(0, -0.84, 85)
    P = 1000 * dv ** 2
    # r1/r2 up to 1.6 at mid-stroke (M_CF about 0.46), round again at the end
    amp = 0.3 * np.sin(np.pi * dv / dv[-1])
    scale = 1 + amp[:, None] * np.cos(2 * ang)[None]
    eq = ring[None] * np.stack([scale, scale, np.ones_like(scale)], -1)
    end = _metrics(dv, P, eq, ring, Deflate3DOptions(cf_at="end"))
    top = _metrics(dv, P, eq, ring, Deflate3DOptions())  # "max", the default since session 22
    assert Deflate3DOptions().cf_at == "max"
    assert end["M_CF"] < 1e-9 and end["M_CF_max"] > 0.4
    assert (end["M_CF"], end["M_CF_max"]) == (top["M_CF"], top["M_CF_max"])
    assert end["regime"] == 3 and top["regime"] == 2
    assert classifying_cf(end["M_CF"], end["M_CF_max"], "end") == end["M_CF"]
    assert classifying_cf(end["M_CF"], end["M_CF_max"], "max") == end["M_CF_max"]
    with pytest.raises(ValueError, match="cf_at"):
        classifying_cf(0.1, 0.2, "contact")
    # a run stopped with its cavity closed is read on its stroke by the same choice
    closed = np.where(dv < -0.6, 1.0, 0.0)
    gap = np.where(dv < -0.6, -1e-6, 1e-3)
    stop = "no convergence at t = 19.9 s with dt = dt_min"
    assert final_metrics(dv, P, eq, ring, Deflate3DOptions(cf_at="end"), stop, gap=gap,
                         on_shell=closed)["regime"] == 3
    assert final_metrics(dv, P, eq, ring, Deflate3DOptions(cf_at="max"), stop, gap=gap,
                         on_shell=closed)["regime"] == 2
    with pytest.raises(ValueError, match="cf_at"):
        Deflate3DOptions(cf_at="contact")
    # the choice does not change the path, so a checkpoint resumes whatever it is
    from shellgrip.analysis.deflate3d import _Checkpoint

    tags = {_Checkpoint(Path("."), GripperDesign(), Deflate3DOptions(cf_at=c)).tag
            for c in ("end", "max")}
    assert len(tags) == 1


def test_decided_drop_needs_the_drop_past_the_threshold_and_the_snap_over():
    """The early end of a run (stop_when_decided): only a resampled drop above the M_DC
    threshold whose snap is over (the last resampled step drops by less) decides."""
    from shellgrip.analysis.deflate3d import decided_drop

    opt = Deflate3DOptions(stop_when_decided=True)
    dv = -np.linspace(0.0, 0.5, 251)  # readings every 0.002, resampled every 0.01
    rise = 100.0 * np.abs(dv)
    assert decided_drop(dv, rise, opt) is None  # no drop
    snap = np.where(np.abs(dv) < 0.3, rise, 0.5 * rise)  # -50 % over one resampling step
    k = int(np.searchsorted(np.abs(dv), 0.3))
    # the drop is read once the readings have passed the next resampled point ...
    assert decided_drop(dv[:k], snap[:k], opt) is None
    # ... and the step after it is no drop
    assert decided_drop(dv[:k + 5], snap[:k + 5], opt) is None
    why = decided_drop(dv[:k + 10], snap[:k + 10], opt)
    assert why is not None and "M_DC 0.483" in why and "-0.29" in why  # (29 - 15) / 29
    small = np.where(np.abs(dv) < 0.3, rise, 0.9 * rise)  # -10 %: below the threshold
    assert decided_drop(dv, small, opt) is None
    assert decided_drop(dv[:3], snap[:3], opt) is None  # too short a curve
    with pytest.raises(ValueError, match="stop_when_decided"):
        Deflate3DOptions(stop_when_decided="yes")
    # it does not change the path: a checkpoint resumes either way
    from shellgrip.analysis.deflate3d import _Checkpoint

    tags = {_Checkpoint(Path("."), GripperDesign(), Deflate3DOptions(stop_when_decided=b)).tag
            for b in (True, False)}
    assert len(tags) == 1


def test_a_run_ended_once_decided_is_the_full_runs_prefix():
    """A thin shell with a thick film snaps (destructive, SPEC section 5); with
    stop_when_decided the run ends after the snap, and its readings are the full run's
    first ones, with the same class, M_DC and onset (a very coarse mesh: the class is
    this mesh's, the identity is what is tested)."""
    design = GripperDesign.from_normalized(0.01, 0.05)
    # the SPEC rate (0.84 in 20 s) over the first 0.65 of the stroke
    opt = Deflate3DOptions(mesh=GripperMesh(8, 2, 2), to=0.65, period=20.0 * 0.65 / 0.84)
    full = deflate3d(design, opt, progress=False)
    short = deflate3d(design, replace(opt, stop_when_decided=True), progress=False)
    assert full.regime == short.regime == 1 and full.decided is None
    k = len(short.dVbar)
    assert k < 0.9 * len(full.dVbar) and abs(short.dVbar[-1]) < 0.6
    np.testing.assert_array_equal(short.dVbar, full.dVbar[:k])
    np.testing.assert_array_equal(short.P, full.P[:k])
    assert short.M_DC == full.M_DC and short.onset == full.onset
    s = short.summary()
    assert s["completed"] is False and s["stopped"] is None and "M_DC" in s["decided"]
    assert "class decided" in s["regime_name"]


def test_a_run_interrupted_in_contact_resumes_with_its_contact_sides(tmp_path):
    """The same as the resume test above, but killed after the film has touched the shell
    (a very coarse mesh and dt_max 0.2 s, so the stroke to -0.5 takes 64 increments and
    contact starts at the 57th): the checkpoint holds committed sides, and the resumed
    curve is the uninterrupted one through the contact.  (Here every committed side is
    also the geometric one -- with the restore disabled the curve is the same -- so this
    shows the resume through contact, not that restoring the sides changes a curve.)"""
    opt = Deflate3DOptions(to=0.5, period=20.0 * 0.5 / 0.84, dt_max=0.2,
                           mesh=GripperMesh(8, 2, 2), imperfection=0.01, snapshot_dv=0.25)
    ref = deflate3d(GripperDesign(), opt, progress=False)
    touched = np.flatnonzero(ref.contact_gap <= 0)
    assert ref.stopped is None and touched.size and touched[0] < ref.increments - 4

    class Kill(Exception):
        pass

    seen = []

    def killer(line):
        seen.append(line)
        if len(seen) == touched[0] + 2:
            raise Kill

    out = tmp_path / "run"
    with pytest.raises(Kill):
        deflate3d(GripperDesign(), opt, out=out, progress=killer, checkpoint_every=0.0)
    with np.load(out / "checkpoint.npz") as z:
        sides = z["state_contact_sides"]
        assert int(z["state_step"]) >= touched[0]  # a state in contact
    assert np.count_nonzero(sides) > 0  # slaves within 3 c keep their sides
    res = deflate3d(GripperDesign(), opt, out=out, progress=False, resume=True)
    assert res.stopped is None and res.increments == ref.increments
    np.testing.assert_allclose(res.P, ref.P, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(res.contact_gap, ref.contact_gap, rtol=0, atol=1e-12)


def test_cli_entry_rejects_bad_options_before_computing():
    from shellgrip.analysis.deflate3d import run_cli

    d = GripperDesign()
    with pytest.raises(ValueError, match="imperfection"):
        run_cli(d, to=0.1, method="dynamic", imperfection="bogus", mesh=None, out=None,
                log=None)
    with pytest.raises(ValueError, match="multiple of 4"):
        run_cli(d, to=0.1, method="dynamic", imperfection="none", mesh=10, out=None, log=None)
    with pytest.raises(ValueError, match="equator nodes"):
        run_cli(d, to=0.1, method="dynamic", imperfection="none", mesh="fine", out=None,
                log=None)
    with pytest.raises(ValueError, match="method"):
        Deflate3DOptions(method="explicit")
    assert Deflate3DOptions(method="arclength").method == "static"
    assert Deflate3DOptions().stall_check == 0  # off: it moved a snap (docs/deflation.md)
    with pytest.raises(ValueError, match="stall_check"):
        Deflate3DOptions(stall_check=2)
    with pytest.raises(ValueError, match="energy-excess"):
        run_cli(d, to=0.1, method="dynamic", imperfection="none", mesh=None, out=None,
                log=None, energy_excess="ignore")
    with pytest.raises(ValueError, match="energy_excess"):
        Deflate3DOptions(energy_excess="ignore")
    with pytest.raises(ValueError, match="--newton"):
        run_cli(d, to=0.1, method="dynamic", imperfection="none", mesh=None, out=None,
                log=None, newton="quasi")
    with pytest.raises(ValueError, match="newton"):
        Deflate3DOptions(newton="quasi")
    with pytest.raises(ValueError, match="--cf-at"):
        run_cli(d, to=0.1, method="dynamic", imperfection="none", mesh=None, out=None,
                log=None, cf_at="min")


def test_interrupted_dynamic_run_resumes_to_the_same_curve(tmp_path):
    """Kill a run (an exception from its progress callback, as Ctrl-C would) after 6
    increments, resume it from its checkpoint: the curve equals an uninterrupted run's."""
    opt = Deflate3DOptions(to=0.05, period=20.0 * 0.05 / 0.84, mesh=COARSE, imperfection=0.0,
                           dt_initial=0.05, snapshot_dv=0.02)
    ref = deflate3d(GripperDesign(), opt, progress=False)

    class Kill(Exception):
        pass

    seen = []

    def killer(line):
        seen.append(line)
        if len(seen) == 6:
            raise Kill

    out = tmp_path / "run"
    with pytest.raises(Kill):
        deflate3d(GripperDesign(), opt, out=out, progress=killer, checkpoint_every=0.0)
    assert (out / "checkpoint.npz").exists()
    # the contact's committed sides travel with the integrator state (format 3)
    with np.load(out / "checkpoint.npz") as z:
        sides = z["state_contact_sides"]
    assert sides.shape[0] == 3 and sides.dtype == np.int8  # three contact groups
    assert set(np.unique(sides)) <= {-1, 0, 1}
    lines = []
    res = deflate3d(GripperDesign(), opt, out=out, progress=lines.append, resume=True)
    assert any("resuming at increment" in s for s in lines)
    assert res.stopped is None and res.increments == ref.increments
    assert np.allclose(res.P, ref.P, rtol=1e-9, atol=1e-9)
    assert np.allclose(res.dVbar, ref.dVbar, rtol=0, atol=1e-12)
    with open(out / "curve.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["increment"]) for r in rows] == list(range(len(ref.P)))
    # a checkpoint of other options is not resumed: the run starts again and says so
    other = replace(opt, to=0.04)
    lines = []
    deflate3d(GripperDesign(), other, out=out, progress=lines.append, resume=True)
    assert any("starting from the beginning" in s for s in lines)


def test_interrupted_static_run_resumes_to_the_same_curve(tmp_path):
    """The arc-length path checkpoints too: killed after 4 of its steps and resumed, it
    gives the uninterrupted curve (the continuation's step length and orientation travel
    with the point); the dynamic method does not take the static run's checkpoint."""
    opt = Deflate3DOptions(to=0.06, method="static", mesh=COARSE, imperfection=0.0,
                           ds_initial=0.01, ds_max=0.01, snapshot_dv=0.02)
    ref = deflate3d(GripperDesign(), opt, progress=False)
    assert ref.stopped is None and ref.increments >= 6

    class Kill(Exception):
        pass

    seen = []

    def killer(line):
        seen.append(line)
        if len(seen) == 5:  # increments 0-4 logged
            raise Kill

    out = tmp_path / "run"
    with pytest.raises(Kill):
        deflate3d(GripperDesign(), opt, out=out, progress=killer, checkpoint_every=0.0)
    with np.load(out / "checkpoint.npz") as z:
        assert int(z["state_step"]) == 3  # the state of the last step both logged and saved
        assert z["state_contact_sides"].shape[0] == 3
        assert float(z["state_tau"]) < 0
    lines = []
    res = deflate3d(GripperDesign(), opt, out=out, progress=lines.append, resume=True)
    assert any("resuming at increment 3, dVbar" in s for s in lines)
    assert res.stopped is None and res.increments == ref.increments
    np.testing.assert_allclose(res.P, ref.P, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(res.dVbar, ref.dVbar, rtol=0, atol=1e-12)
    with open(out / "curve.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["increment"]) for r in rows] == list(range(len(ref.P)))
    lines = []
    deflate3d(GripperDesign(), replace(opt, method="dynamic", to=0.02), out=out,
              progress=lines.append, resume=True)
    assert any("starting from the beginning" in s for s in lines)
