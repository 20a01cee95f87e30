"""The enclosed cavity of a closed triangulated surface: volume, gradient, Hessian, gas.

Volume by the divergence theorem over outward-oriented triangles (a, b, c):

    V = (1/6) sum_T x_a . (x_b x x_c)

which is exact for the piecewise-flat surface.  Its gradient is the vector of nodal area
normals (dV/dx_a = (x_b x x_c)/6, cyclic) and its Hessian, the "load stiffness" of a
uniform cavity pressure, is (for each triangle) d2V/dx_a dx_b = -[x_c]_x / 6 and
d2V/dx_a dx_c = +[x_b]_x / 6 (cyclic), with [w]_x y = w x y.  The pressure work of a
cavity at gauge pressure p (outward positive) is p V, so a uniform follower pressure on a
closed surface is conservative and its load stiffness p d2V is symmetric.

Sign convention at the API edge: suction P > 0 in deflation (SPEC), i.e. P = -p.

DOF layout: flat vectors x = points.ravel() (node-major, 3 per node), volume in m^3.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp


def enclosed_volume(points: np.ndarray, triangles: np.ndarray) -> float:
    """Volume (m^3) enclosed by outward-oriented triangles (points (n,3), triangles (m,3))."""
    a, b, c = (points[triangles[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->", a, np.cross(b, c)) / 6.0)


def volume_gradient(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """dV/dx, flat (3n,) (m^2): the nodal area-weighted normals."""
    a, b, c = (points[triangles[:, k]] for k in range(3))
    g = np.zeros_like(points)
    np.add.at(g, triangles[:, 0], np.cross(b, c) / 6.0)
    np.add.at(g, triangles[:, 1], np.cross(c, a) / 6.0)
    np.add.at(g, triangles[:, 2], np.cross(a, b) / 6.0)
    return g.ravel()


def _skew(w: np.ndarray) -> np.ndarray:
    """(m,3) -> (m,3,3) with [w]_x y = w x y."""
    z = np.zeros(len(w))
    return np.stack([np.stack([z, -w[:, 2], w[:, 1]], -1),
                     np.stack([w[:, 2], z, -w[:, 0]], -1),
                     np.stack([-w[:, 1], w[:, 0], z], -1)], 1)


def volume_hessian(points: np.ndarray, triangles: np.ndarray) -> sp.csr_matrix:
    """d2V/dx2 as a symmetric sparse (3n, 3n) matrix (m)."""
    n = len(points)
    X = [points[triangles[:, k]] for k in range(3)]
    rows, cols, vals = [], [], []
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        # d2V / dx_i dx_j = -[x_k]_x / 6 ; d2V / dx_i dx_k = +[x_j]_x / 6
        for other, block in ((j, -_skew(X[k]) / 6.0), (k, _skew(X[j]) / 6.0)):
            r = 3 * triangles[:, i][:, None, None] + np.arange(3)[None, :, None]
            c = 3 * triangles[:, other][:, None, None] + np.arange(3)[None, None, :]
            rows.append(np.broadcast_to(r, block.shape).ravel())
            cols.append(np.broadcast_to(c, block.shape).ravel())
            vals.append(block.ravel())
    H = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(3 * n, 3 * n)).tocsr()
    return H


@dataclass(frozen=True)
class IsothermalGas:
    """Air in cavity + syringe + tubes at constant temperature (SPEC sections 4 and 7).

    The syringe withdraws ``V_syringe`` (m^3, > 0 on deflation); the gas volume is
    V_gas = V0_system + V_syringe - (V0_cavity - V_cavity) and Boyle's law gives the
    absolute pressure p_abs = p0_abs V0_system / V_gas.  The gauge suction on the shell
    is P = p_atm - p_abs (> 0 in deflation).

    The gas's potential energy as a function of the cavity volume is
    Pi(V_cav) = -p0_abs V0 ln(V_gas) + p_atm V_cav, whose derivative -p_abs + p_atm = P
    is the suction (so dPi/dV_cav = P; a shrinking cavity does work against it).
    """

    V0_system: float  # syringe + tubes + cavity gas volume at the start (m^3)
    V0_cavity: float  # cavity volume at the start (m^3)
    p_atm: float = 101325.0  # Pa
    p0_suction: float = 0.0  # gauge suction at the start (Pa)

    def __post_init__(self):
        if not (self.V0_system > self.V0_cavity > 0):
            raise ValueError("need V0_system > V0_cavity > 0 (m^3), got "
                             f"{self.V0_system}, {self.V0_cavity}")

    def gas_volume(self, V_cavity, V_syringe):
        return self.V0_system + V_syringe - (self.V0_cavity - V_cavity)

    def suction(self, V_cavity, V_syringe):
        """Gauge suction P (Pa, > 0 in deflation)."""
        p0 = self.p_atm - self.p0_suction
        return self.p_atm - p0 * self.V0_system / self.gas_volume(V_cavity, V_syringe)

    def dsuction_dV(self, V_cavity, V_syringe):
        """dP/dV_cavity (Pa/m^3), positive: a smaller cavity means less suction."""
        p0 = self.p_atm - self.p0_suction
        return p0 * self.V0_system / self.gas_volume(V_cavity, V_syringe) ** 2
