"""Air compressibility between syringe and cavity (SPEC section 7).

The gas in syringe + tubes + cavity (volume V0_sys at absolute pressure P0_sys) obeys
Boyle's law at constant temperature.  When the syringe withdraws dV_syringe (> 0) and the
cavity shrinks by dV_cavity (> 0), P0 V0 = P (V0 + dV_syringe - dV_cavity), hence exactly

    dV_cavity = dV_syringe + (P_sys - P0_sys) / P_sys * V0_sys.

Inside shellgrip pressures are gauge values with P > 0 for suction (deflation), so the
absolute pressure is P_sys = p_atm - P.  Volumes in m^3, pressures in Pa.
"""

from __future__ import annotations

import numpy as np

P_ATM = 101325.0  #: standard atmosphere, Pa


def _absolute(p_suction, p_atm):
    p_abs = p_atm - np.asarray(p_suction, dtype=float)
    if np.any(p_abs <= 0):
        raise ValueError(
            "suction pressure exceeds the atmospheric pressure: absolute pressure <= 0"
        )
    return p_abs


def cavity_volume_change(dV_syringe, p_suction, V0_system: float, p_atm: float = P_ATM,
                         p0_suction: float = 0.0):
    """Cavity volume change (m^3, > 0 when the cavity shrinks) from the syringe's.

    Args:
        dV_syringe: syringe volume withdrawn (m^3, > 0 on withdrawal), any shape.
        p_suction: gauge suction pressure of the system (Pa, > 0 in deflation), same shape.
        V0_system: initial gas volume of syringe + tubes + cavity (m^3).
        p_atm: atmospheric pressure (Pa).
        p0_suction: gauge suction at the start (Pa), 0 when the trial starts at atmosphere.
    """
    if not (V0_system > 0):
        raise ValueError(f"V0_system must be > 0 m^3, got {V0_system!r}")
    P = _absolute(p_suction, p_atm)
    P0 = p_atm - p0_suction
    return np.asarray(dV_syringe, dtype=float) + (P - P0) / P * V0_system


def syringe_volume_change(dV_cavity, p_suction, V0_system: float, p_atm: float = P_ATM,
                          p0_suction: float = 0.0):
    """Inverse of :func:`cavity_volume_change`: the syringe stroke giving ``dV_cavity``."""
    if not (V0_system > 0):
        raise ValueError(f"V0_system must be > 0 m^3, got {V0_system!r}")
    P = _absolute(p_suction, p_atm)
    P0 = p_atm - p0_suction
    return np.asarray(dV_cavity, dtype=float) - (P - P0) / P * V0_system


def system_pressure(dV_syringe: float, cavity_pressure, V0_system: float, p_atm: float = P_ATM,
                    bracket=(0.0, None)) -> tuple[float, float]:
    """Solve the coupled gas + cavity problem for one syringe stroke.

    Given the cavity's own relation P = cavity_pressure(dV_cavity) (gauge suction, Pa, a
    callable increasing in dV_cavity), find (dV_cavity, P) that satisfies Boyle's law for
    the syringe stroke ``dV_syringe``.  Used by the digital twin and the tests.
    """
    from scipy.optimize import brentq

    def mismatch(dvc):
        return syringe_volume_change(dvc, cavity_pressure(dvc), V0_system, p_atm) - dV_syringe

    lo = bracket[0]
    hi = bracket[1] if bracket[1] is not None else max(dV_syringe, 1e-12)
    if mismatch(lo) > 0:
        raise ValueError("syringe stroke is negative relative to the bracket start")
    dvc = brentq(mismatch, lo, hi, xtol=1e-16, rtol=1e-14)
    return dvc, float(cavity_pressure(dvc))
