"""The shell obstacle course of VERIFICATION.md (#5-#8), as plain functions.

Each ``*_case(n)`` builds the problem on a mesh of resolution ``n``, solves it and returns
a :class:`BenchmarkResult`.  The reference values and tolerances come from
VERIFICATION.md (sources quoted there and next to each constant below).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from shellgrip.mesh import cylinder_patch_mesh, plate_mesh, sphere_patch_mesh
from shellgrip.shell.loads import point_loads, surface_dead_load
from shellgrip.shell.material import KirchhoffPlaneStress
from shellgrip.shell.model import ShellModel, Supports
from shellgrip.shell.static import solve_linear


@dataclass(frozen=True)
class BenchmarkResult:
    """One benchmark row: the computed value against its reference.

    ``error`` is (result - reference) / reference; ``passed`` is |error| <= tolerance.
    """

    benchmark: str
    reference: float
    result: float
    tolerance: float
    mesh: str
    n_nodes: int
    ndof: int
    seconds: float

    @property
    def error(self) -> float:
        return (self.result - self.reference) / self.reference

    @property
    def passed(self) -> bool:
        return abs(self.error) <= self.tolerance

    def to_dict(self) -> dict:
        d = asdict(self)
        d.update(error=self.error, passed=self.passed)
        return d


#: MacNeal & Harder 1985 (VERIFICATION.md #5): radial displacement under the load of the
#: pinched hemisphere with an 18 degree hole
PINCHED_HEMISPHERE_REF = 0.094
#: Scordelis-Lo roof (VERIFICATION.md #6): vertical midpoint displacement of the free edge
SCORDELIS_LO_REF = 0.3024
#: pinched cylinder with rigid diaphragms (VERIFICATION.md #7): displacement under the load
PINCHED_CYLINDER_REF = 1.8248e-5


def pinched_hemisphere_case(n: int = 16, pattern: str = "alternating",
                            tolerance: float = 0.02) -> BenchmarkResult:
    """MacNeal-Harder hemisphere with an 18 deg polar hole, quarter model with symmetry.

    R = 10, t = 0.04, E = 6.825e7, nu = 0.3; F = 1 on the quarter (2 on the full model),
    outward at (R, 0, 0) and inward at (0, R, 0); hole edge and equator free.  n x n
    elements (meridian x quarter circle).
    """
    t0 = time.perf_counter()
    R, t, E, nu, F = 10.0, 0.04, 6.825e7, 0.3, 1.0
    mesh = sphere_patch_mesh(R, math.radians(18.0), math.pi / 2, 0.0, math.pi / 2, n, n,
                             pattern)
    s = mesh.node_sets
    top = s["u0"][0]  # a node of the hole edge: removes the free z translation
    sup = Supports(fixed=(([top], (2,)),), symmetry=((s["v0"], 1), (s["v1"], 0)))
    model = ShellModel(mesh, KirchhoffPlaneStress(E, nu), t, sup)
    a, b = s["u1"][0], s["u1"][-1]  # (R, 0, 0) and (0, R, 0)
    f = point_loads(model, [a, b], [[F, 0, 0], [0, -F, 0]])
    d = solve_linear(model, f)
    u = model.displacements(d)
    return BenchmarkResult("#5 pinched hemisphere (18 deg hole)", PINCHED_HEMISPHERE_REF,
                           float(u[a, 0]), tolerance, f"{n}x{n} quarter", mesh.n_points,
                           len(model.free), time.perf_counter() - t0)


def scordelis_lo_case(n: int = 16, pattern: str = "alternating",
                      tolerance: float = 0.02) -> BenchmarkResult:
    """Scordelis-Lo roof, quarter model: R = 25, L = 50, 40 deg, t = 0.25, E = 4.32e8,
    nu = 0, self-weight 90 per unit area, rigid diaphragms at the curved ends."""
    t0 = time.perf_counter()
    R, L, t, E = 25.0, 50.0, 0.25, 4.32e8
    mesh = cylinder_patch_mesh(R, L / 2, 0.0, math.radians(40.0), n, n, pattern)
    s = mesh.node_sets
    sup = Supports(fixed=((s["v0"], (0, 2)),), symmetry=((s["u0"], 0), (s["v1"], 1)))
    model = ShellModel(mesh, KirchhoffPlaneStress(E, 0.0), t, sup)
    f = surface_dead_load(model, [0.0, 0.0, -90.0])
    d = solve_linear(model, f)
    target = np.intersect1d(s["u1"], s["v1"])[0]
    w = -model.displacements(d)[target, 2]
    return BenchmarkResult("#6 Scordelis-Lo roof", SCORDELIS_LO_REF, float(w), tolerance,
                           f"{n}x{n} quarter", mesh.n_points, len(model.free),
                           time.perf_counter() - t0)


def pinched_cylinder_case(n: int = 16, pattern: str = "crossed",
                          tolerance: float = 0.03) -> BenchmarkResult:
    """Pinched cylinder with rigid end diaphragms, octant model: R = 300, L = 600, t = 3,
    E = 3e6, nu = 0.3, P = 1 (P/4 on the octant) at mid-length."""
    t0 = time.perf_counter()
    R, L, t, E, nu, P = 300.0, 600.0, 3.0, 3e6, 0.3, 1.0
    mesh = cylinder_patch_mesh(R, L / 2, 0.0, math.pi / 2, n, n, pattern)
    s = mesh.node_sets
    sup = Supports(fixed=((s["v0"], (0, 2)),),
                   symmetry=((s["u0"], 0), (s["u1"], 2), (s["v1"], 1)))
    model = ShellModel(mesh, KirchhoffPlaneStress(E, nu), t, sup)
    target = np.intersect1d(s["u0"], s["v1"])[0]  # (0, L/2, R)
    f = point_loads(model, [target], [[0.0, 0.0, -P / 4]])
    d = solve_linear(model, f)
    w = -model.displacements(d)[target, 2]
    return BenchmarkResult("#7 pinched cylinder", PINCHED_CYLINDER_REF, float(w), tolerance,
                           f"{n}x{n} octant", mesh.n_points, len(model.free),
                           time.perf_counter() - t0)


def plate_case(n: int = 16, clamped: bool = False, pattern: str = "alternating",
               tolerance: float = 0.02) -> BenchmarkResult:
    """Square plate under uniform load, centre deflection against Kirchhoff plate theory
    (Timoshenko & Woinowsky-Krieger, Table 8 and Table 35, nu = 0.3):
    w = 0.00406 q a^4 / D simply supported, 0.00126 q a^4 / D clamped."""
    t0 = time.perf_counter()
    E, nu, h, a, q = 1e6, 0.3, 0.01, 1.0, 1.0
    D = E * h**3 / (12 * (1 - nu**2))
    mesh = plate_mesh(a, a, n, n, pattern)
    bnd = mesh.boundary_nodes
    sup = Supports(clamped=bnd) if clamped else Supports(pinned=bnd)
    model = ShellModel(mesh, KirchhoffPlaneStress(E, nu), h, sup)
    d = solve_linear(model, surface_dead_load(model, [0.0, 0.0, -q]))
    c = int(np.argmin(np.linalg.norm(mesh.points - [a / 2, a / 2, 0.0], axis=1)))
    w = -model.displacements(d)[c, 2] / (q * a**4 / D)
    ref = 0.00126532 if clamped else 0.00406235
    return BenchmarkResult(f"plate {'clamped' if clamped else 'simply supported'}", ref,
                           float(w), tolerance, f"{n}x{n}", mesh.n_points, len(model.free),
                           time.perf_counter() - t0)


#: Free hemisphere, pole clamped over a 2 deg hole, nu = 0.4998: P_c / (E hbar^3) of the
#: n = 2 mode from an independent Sanders-Koiter shell-of-revolution code
#: (VERIFICATION.md #3b), keyed by (hbar, load)
FREE_DOME_N2_REF = {
    (0.01, "dead"): 0.5324, (0.01, "follower"): 0.5591,
    (0.05, "dead"): 0.4945, (0.05, "follower"): 0.5136,
    (0.1, "dead"): 0.4563, (0.1, "follower"): 0.4683,
}


def free_dome_case(hbar: float = 0.01, load: str = "follower", n_circ: int = 32,
                   tolerance: float | None = None) -> BenchmarkResult:
    """Lowest n = 2 buckling pressure of the free hemisphere (VERIFICATION.md #3b).

    Tolerance: 2 % at hbar <= 0.01 and 5 % at 0.05-0.1 (the O(hbar) difference between a
    finite-strain 3D model and linear Sanders-Koiter theory that #3b anticipates).
    """
    from shellgrip.design import Dome
    from shellgrip.shell.buckling import DomeMeshSpec, buckle_dome

    t0 = time.perf_counter()
    ref = FREE_DOME_N2_REF[(hbar, load)]
    tol = tolerance if tolerance is not None else (0.02 if hbar <= 0.01 else 0.05)
    r = buckle_dome(Dome.from_normalized(hbar, math.pi / 2), load=load, modes=4,
                    mesh=DomeMeshSpec(n_circ))
    value = r.lowest_by_n.get(2, math.nan)
    return BenchmarkResult(f"#3b free hemisphere n=2, hbar={hbar}, {load}", ref, float(value),
                           tol, f"{n_circ} base nodes", r.n_nodes, r.ndof,
                           time.perf_counter() - t0)


def verification_suite(quick: bool = True, log=None) -> list[BenchmarkResult]:
    """Run the obstacle course; ``quick`` uses the coarse meshes of the tests (with their
    coarse-mesh tolerances), otherwise the meshes quoted in docs/shell-formulation.md."""
    if quick:
        jobs = [
            (pinched_hemisphere_case, dict(n=16)),
            (scordelis_lo_case, dict(n=16, tolerance=0.05)),
            (pinched_cylinder_case, dict(n=16, tolerance=0.12)),
            (free_dome_case, dict(hbar=0.01, load="follower", n_circ=32)),
            (free_dome_case, dict(hbar=0.01, load="dead", n_circ=32)),
            (cantilever_case, dict(nx=16, ny=2, steps=6)),
        ]
    else:
        jobs = [
            (pinched_hemisphere_case, dict(n=32)),
            (scordelis_lo_case, dict(n=32)),
            (pinched_cylinder_case, dict(n=48)),
            (cantilever_case, dict(nx=32, ny=4, steps=8)),
            (sze_hemisphere_case, dict(n=24, steps=10)),
        ] + [(free_dome_case, dict(hbar=hb, load=ld, n_circ=96))
             for hb in (0.01, 0.05, 0.1) for ld in ("follower", "dead")]
    out = []
    for func, kw in jobs:
        rows = func(**kw)
        for r in rows if isinstance(rows, list) else [rows]:
            if log is not None:
                log(f"{r.benchmark}: {r.result:.6g} (ref {r.reference:.6g}, error "
                    f"{100 * r.error:+.2f} %, {r.seconds:.1f} s)")
            out.append(r)
    return out


#: Sze, Liu & Lo 2004 (VERIFICATION.md #8): cantilever under end shear P_max = 4,
#: tip -u = 3.287 and w = 6.698
CANTILEVER_REF = {"-u": 3.287, "w": 6.698}


def cantilever_case(nx: int = 32, ny: int = 4, steps: int = 8,
                    tolerance: float = 0.01) -> list[BenchmarkResult]:
    """Cantilever strip L = 10, b = 1, h = 0.1, E = 1.2e6, nu = 0, clamped at x = 0,
    end shear P = 4 (z direction) spread over the tip edge; load control in ``steps``
    equal steps.  Returns two rows (tip -u and tip w, averaged over the tip nodes)."""
    from shellgrip.shell.static import solve_load_steps

    t0 = time.perf_counter()
    L, b, h, E, P = 10.0, 1.0, 0.1, 1.2e6, 4.0
    mesh = plate_mesh(L, b, nx, ny, "alternating")
    s = mesh.node_sets
    model = ShellModel(mesh, KirchhoffPlaneStress(E, 0.0), h, Supports(clamped=s["u0"]))
    tip = s["u1"]
    w = np.full(len(tip), 1.0)
    w[0] = w[-1] = 0.5  # trapezoidal weights of a uniform line load on the tip edge
    forces = np.zeros((len(tip), 3))
    forces[:, 2] = P * w / w.sum()
    f = point_loads(model, tip, forces)
    path = solve_load_steps(model, f, np.linspace(1.0 / steps, 1.0, steps))
    u = model.displacements(path[-1][1])[tip].mean(axis=0)
    dt = time.perf_counter() - t0
    mesh_txt = f"{nx}x{ny}, {steps} load steps"
    return [
        BenchmarkResult("#8 cantilever end shear, tip -u", CANTILEVER_REF["-u"], float(-u[0]),
                        tolerance, mesh_txt, mesh.n_points, len(model.free), dt),
        BenchmarkResult("#8 cantilever end shear, tip w", CANTILEVER_REF["w"], float(u[2]),
                        tolerance, mesh_txt, mesh.n_points, len(model.free), dt),
    ]


#: Sze, Liu & Lo 2004 (VERIFICATION.md #9): hemisphere of #5 under alternating radial
#: forces, radial displacements at P_max: outward-loaded point 4.067, inward-loaded 8.178
SZE_HEMISPHERE_REF = {"outward": 4.067, "inward": 8.178}


def sze_hemisphere_case(n: int = 16, steps: int = 10, p_max_full: float = 400.0,
                        tolerance: float = 0.02, pattern: str = "alternating",
                        ) -> list[BenchmarkResult]:
    """Large-deflection version of #5 (quarter model): each of the two quarter-model
    point loads is p_max_full / 2 (a load on a symmetry plane is halved; VERIFICATION.md
    marks the load convention [confirm]).  Load control in ``steps`` equal steps."""
    from shellgrip.shell.static import solve_load_steps

    t0 = time.perf_counter()
    R, t, E, nu = 10.0, 0.04, 6.825e7, 0.3
    mesh = sphere_patch_mesh(R, math.radians(18.0), math.pi / 2, 0.0, math.pi / 2, n, n,
                             pattern)
    s = mesh.node_sets
    top = s["u0"][0]
    sup = Supports(fixed=(([top], (2,)),), symmetry=((s["v0"], 1), (s["v1"], 0)))
    model = ShellModel(mesh, KirchhoffPlaneStress(E, nu), t, sup)
    a, b = s["u1"][0], s["u1"][-1]
    F = p_max_full / 2.0
    f = point_loads(model, [a, b], [[F, 0, 0], [0, -F, 0]])
    path = solve_load_steps(model, f, np.linspace(1.0 / steps, 1.0, steps))
    u = model.displacements(path[-1][1])
    dt = time.perf_counter() - t0
    txt = f"{n}x{n} quarter ({pattern}), {steps} load steps"
    return [
        BenchmarkResult("#9 Sze hemisphere, outward point", SZE_HEMISPHERE_REF["outward"],
                        float(u[a, 0]), tolerance, txt, mesh.n_points, len(model.free), dt),
        BenchmarkResult("#9 Sze hemisphere, inward point", SZE_HEMISPHERE_REF["inward"],
                        float(-u[b, 1]), tolerance, txt, mesh.n_points, len(model.free), dt),
    ]
