"""Arc-length continuation of closed shells: Gent balloon under pressure control (#4) and
the gripper, arc length against volume control."""

import math

import numpy as np
from scipy.interpolate import CubicSpline

from shellgrip import theory
from shellgrip.axisym.deflation import (
    DeflationOptions,
    closed_shell_evaluator,
    gripper_deflation,
    pressure_arclength,
)
from shellgrip.axisym.mesh import balloon_mesh
from shellgrip.axisym.model import AxisymModel
from shellgrip.design import GripperDesign
from shellgrip.materials import Gent

GENT = Gent(G=19.43e3, Jm=37.54)


def test_gent_balloon_pressure_control_through_maximum_and_minimum():
    # VERIFICATION.md #4: p R0/(G t0) has a maximum 1.2804 at lambda 1.4282 and a minimum
    # 1.0661 at lambda 2.5839 (theory.gent_balloon_pressure is the closed form); under
    # pressure control only arc length passes them
    R0, t0 = 0.025, 2.5e-5
    m = AxisymModel(balloon_mesh(R0, t0, GENT, 8))
    ps = GENT.G * t0 / R0
    V_ref = m.volume_derivatives(np.zeros(m.n_dof))[0]
    evaluate = closed_shell_evaluator(m)

    lams, ps_num = [], []

    def cb(q, P, iterations):
        lam = (evaluate(q)[2] / V_ref) ** (1.0 / 3.0)
        lams.append(lam)
        ps_num.append(-P / ps)  # inflation: P < 0 in the SPEC convention
        return lam > 2.85

    res = pressure_arclength(evaluate, np.zeros(m.n_dof), 0.0, P_scale=ps, F_scale=ps * R0**2,
                             x_scale=m.state_scale(0.2 * R0), callback=cb, volume_sense=1.0,
                             ds=0.2, ds_max=0.3, tol=1e-9)
    assert res.message == "stopped by callback"
    lam, p = np.array(lams), np.array(ps_num)
    assert np.all(np.diff(lam) > 0)  # the volume grows all along; P goes up, down, up
    exact = theory.gent_balloon_pressure(lam, GENT.Jm)
    assert np.max(np.abs(p / exact - 1)) < 0.005
    i = int(np.argmax(np.where(lam < 2.0, p, -np.inf)))
    j = int(np.argmin(np.where(lam > 1.5, p, np.inf)))
    assert 0 < i < j < len(p) - 1  # both extremes are interior points of the traced path
    for k, ref in ((i, 1.2804), (j, 1.0661)):
        c = np.polyfit(lam[k - 1:k + 2], p[k - 1:k + 2], 2)
        assert abs(np.polyval(c, -c[1] / (2 * c[0])) / ref - 1) < 0.005


def test_gripper_arclength_matches_volume_control():
    # second method: the same equilibrium branch, traced by two different path followers
    d = GripperDesign()
    kw = dict(to=0.3, check_bifurcation=False, shell_elements=24, film_elements=16, step=0.02,
              step_max=0.05)
    vol = gripper_deflation(d, DeflationOptions(method="volume", **kw))
    arc = gripper_deflation(d, DeflationOptions(method="arclength", **kw))
    assert vol["completed"] and arc["completed"]
    assert arc["dVbar"][-1] == -0.3 and math.isclose(arc["P_Pa"][-1], vol["P_Pa"][-1],
                                                     rel_tol=1e-8)
    # arc-length points on a cubic spline through the volume-controlled curve
    x, order = -vol["dVbar"], np.argsort(-vol["dVbar"])
    spline = CubicSpline(x[order], vol["P_norm"][order])
    xa = -arc["dVbar"]
    inner = (xa > 0.05) & (xa < 0.29)
    assert inner.sum() > 8
    assert np.max(np.abs(spline(xa[inner]) / arc["P_norm"][inner] - 1)) < 5e-3
