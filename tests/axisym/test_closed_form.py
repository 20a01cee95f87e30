"""Ring / tube (VERIFICATION.md #1), complete sphere (#2), Gent balloon (#4)."""

import math

import numpy as np
import pytest

from shellgrip import theory
from shellgrip.axisym.buckling import harmonic_buckling, ring_band_reference
from shellgrip.axisym.deflation import volume_controlled_path
from shellgrip.axisym.mesh import balloon_mesh, band_mesh, dome_mesh
from shellgrip.axisym.model import AxisymModel
from shellgrip.design import Dome
from shellgrip.materials import ELITE_DOUBLE_32, Gent
from shellgrip.solvers.continuation import ArcLengthOptions, arc_length


@pytest.mark.parametrize("load", ["follower", "dead"])
def test_tube_ring_follower_3EI_dead_4EI(load):
    # a band on symmetry planes = slice of a long tube in plane strain: p = k D / r^3,
    # k = 3 follower, 4 constant direction (Timoshenko & Gere, VERIFICATION.md #1), 1 %
    a, h = 0.025, 0.00025
    m = AxisymModel(band_mesh(a, 0.005, h, ELITE_DOUBLE_32, 6))
    (r,) = harmonic_buckling(m, load=load, harmonics=[2])
    ref = ring_band_reference(ELITE_DOUBLE_32.E, ELITE_DOUBLE_32.nu, h, a, load)
    assert abs(r.loads[0] / ref - 1) < 0.01


def test_complete_sphere_zoelly():
    # VERIFICATION.md #2: Zoelly, within 2 % (the reference code of #3b gets 0.99 x)
    hb = 0.01
    d = Dome.from_normalized(hb, math.pi)
    res = harmonic_buckling(AxisymModel(dome_mesh(d)), load="follower", harmonics=[0, 4, 8])
    pz = theory.zoelly_pressure(d.E, d.material.nu, hb)
    assert abs(min(r.loads[0] for r in res) / pz - 1) < 0.02


GENT = Gent(G=19.43e3, Jm=37.54)


def test_gent_balloon_volume_control_through_max_and_min():
    # VERIFICATION.md #4: p R0/(G t0) max 1.2804 at lambda 1.4282, min 1.0661 at 2.5839
    R0, t0 = 0.025, 2.5e-5
    m = AxisymModel(balloon_mesh(R0, t0, GENT, 8))
    lam = np.concatenate([np.linspace(1.02, 1.36, 9), np.linspace(1.38, 1.48, 6),
                          np.linspace(1.6, 2.4, 5), np.linspace(2.5, 2.7, 6)])
    V0 = 4.0 / 3.0 * math.pi * R0**3
    path = volume_controlled_path(m, V0 * (lam**3 - 1.0), V0=V0, P_scale=GENT.G * t0 / R0)
    p = -path["P_Pa"] * R0 / (GENT.G * t0)  # inflation: P < 0 in the SPEC convention
    exact = theory.gent_balloon_pressure(lam, GENT.Jm)
    assert np.max(np.abs(p / exact - 1)) < 0.005
    i = int(np.argmax(p[:15]))
    c = np.polyfit(lam[i - 1:i + 2], p[i - 1:i + 2], 2)
    assert abs(np.polyval(c, -c[1] / (2 * c[0])) / 1.2804 - 1) < 0.005
    j = 15 + int(np.argmin(p[15:]))
    c = np.polyfit(lam[j - 1:j + 2], p[j - 1:j + 2], 2)
    assert abs(np.polyval(c, -c[1] / (2 * c[0])) / 1.0661 - 1) < 0.005


def test_arc_length_passes_the_balloon_pressure_maximum():
    # pressure control cannot pass the maximum; arc-length continuation can (#4)
    R0, t0 = 0.025, 2.5e-5
    m = AxisymModel(balloon_mesh(R0, t0, GENT, 8))
    ps = GENT.G * t0 / R0
    fs = ps * R0**2

    def F(q, lam):  # lam = inflation pressure / ps
        _, g, _ = m.energy_derivatives(q)
        return (g - lam * ps * m.volume_derivatives(q)[1]) / fs

    def Fx(q, lam):
        _, _, K = m.energy_derivatives(q)
        return (K - lam * ps * m.volume_derivatives(q)[2]) / fs

    def Fl(q, lam):
        return -ps * m.volume_derivatives(q)[1] / fs

    seen = []

    def cb(q, lam, step):
        seen.append(lam)
        r = R0 + m.node_values(q)[m.mesh.n_nodes // 2, 0]
        return r / R0 > 1.9

    res = arc_length(F, Fx, Fl, np.zeros(m.n_dof), 0.0, lam_end=10.0,
                     x_scale=m.state_scale(0.2 * R0), lam_scale=1.0, callback=cb,
                     options=ArcLengthOptions(ds=0.2, ds_max=0.6, tol=1e-9, max_steps=200))
    assert res.message == "stopped by callback"
    lams = np.array(seen)
    assert abs(lams.max() / 1.2804 - 1) < 0.01  # passed through the maximum
    assert lams[-1] < lams.max() - 0.05  # and came down the other side
