"""The shell obstacle course of VERIFICATION.md (#1, #3b, #4, #5-#11), as plain functions.

Each ``*_case(n)`` builds the problem on a mesh of resolution ``n``, solves it and returns
a :class:`BenchmarkResult`.  The reference values and tolerances come from
VERIFICATION.md (sources quoted there and next to each constant below).
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from shellgrip.mesh import cylinder_patch_mesh, disk_mesh, plate_mesh, sphere_patch_mesh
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
    #: why the benchmark produced no result (the exception it raised), or None
    failure: str | None = None

    @property
    def error(self) -> float:
        return (self.result - self.reference) / self.reference

    @property
    def passed(self) -> bool:
        return self.failure is None and abs(self.error) <= self.tolerance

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


def clamped_disk_case(n_circ: int = 64, n_rad: int = 16, tolerance: float = 0.05,
                      grading: float = 1.0, nu: float = 0.3) -> BenchmarkResult:
    """Clamped circular plate under uniform load: the volume under the deflected plate
    against Kirchhoff plate theory, V = pi q a^6 / (192 D) (w = q (a^2 - r^2)^2 / (64 D),
    Timoshenko & Woinowsky-Krieger section 62), reported as V D / (q a^6).

    The gripper's film is this plate in the rigid-shell limit; the ring-zipped disk is
    the film's mesh (``n_circ`` rim nodes, ``n_rad`` rings).  The volume is that of the
    vertex deflections (piecewise linear), as the cavity volume is.  ``nu`` near 0.5 is
    the film's (incompressible) plate."""
    t0 = time.perf_counter()
    E, h, a, q = 1e6, 0.01, 1.0, 1.0
    D = E * h**3 / (12 * (1 - nu**2))
    mesh = disk_mesh(a, n_circ, n_rad, grading=grading)
    model = ShellModel(mesh, KirchhoffPlaneStress(E, nu), h,
                       Supports(clamped=mesh.node_sets["rim"]))
    d = solve_linear(model, surface_dead_load(model, [0.0, 0.0, -q]))
    w = -model.displacements(d)[:, 2]
    volume = float(np.sum(mesh.triangle_areas() * w[mesh.triangles].mean(axis=1)))
    return BenchmarkResult("clamped circular plate, volume", math.pi / 192,
                           volume * D / (q * a**6), tolerance,
                           f"{n_circ} rim nodes, {n_rad} rings", mesh.n_points,
                           len(model.free), time.perf_counter() - t0)


@functools.lru_cache(maxsize=8)
def _axisym_disk_path(a: float, t: float, material, pressures: tuple, n_elements: int = 48):
    """Volume under a clamped flat disk (radius a, thickness t) at each dead pressure of
    ``pressures`` (ascending), by the axisymmetric solver (full Newton per load; one
    ``energy_derivatives`` call gives both residual and tangent, where
    :func:`shellgrip.solvers.newton.newton` would make two).  Cached: the reference does
    not depend on the 3D mesh it is compared with."""
    from shellgrip.axisym.mesh import Branch, MeridianMesh, graded_nodes
    from shellgrip.axisym.model import AxisymModel

    disk = Branch("disk", "plate", a, graded_nodes(0.0, a, n_elements, "start", 0.75), t,
                  material, start="clamped", end="axis")
    model = AxisymModel(MeridianMesh((disk,)))
    q = np.zeros(model.n_dof)
    force = model.pressure_force(q, np.zeros(model.n_dof))  # dead: reference area vectors
    volumes = []
    for p in pressures:
        met = 0
        for _ in range(60):
            _, g, K = model.energy_derivatives(q)
            r = g + p * force
            # the gradient's round-off floor is ~1e-7 of the load here: once below 1e-6,
            # one more (quadratically converging) step reaches it
            met += np.linalg.norm(r) <= 1e-6 * p * np.linalg.norm(force)
            if met == 2:
                break
            q += np.linalg.solve(K, -r)
        else:
            raise RuntimeError(f"axisymmetric disk: no convergence at p = {p:.4g} Pa")
        volumes.append(abs(model.volume_derivatives(q)[0]))
    volumes = np.array(volumes)
    volumes.setflags(write=False)  # shared by the cache
    return volumes


def film_disk_case(n_circ: int = 32, linear_deflection: float = 10.0,
                   n_rad: int | None = None, a: float = 0.025, t: float = 0.0012,
                   material=None, coarsening: float = 1.0, growth: float = 1.25) -> dict:
    """The gripper's film alone, at large deflection: a clamped flat disk of the film
    material under a dead pressure, 3D (``n_circ`` rim nodes, ``n_rad`` rings, default
    n_circ / 4 as in the gripper) against the axisymmetric solver on the same problem.

    The pressure is the one that would deflect the centre by ``linear_deflection`` film
    thicknesses in linear plate theory (w0 = p a^4 / (64 D), D = G t^3 / 3 for the
    incompressible film); the default 10 gives a centre deflection of 2.33 t (axisymmetric
    solver), a little less than the film's in the rigid-shell gripper at dVbar = -0.10
    (about 2.8 t, a paraboloid holding 0.1 V0).  Reported: the volume under the disk at that
    pressure (``volume_error``, 3D / axisym - 1), the pressure at the 3D volume
    (``pressure_error``, P / P_axisym(V_3D) - 1, interpolated on the axisymmetric path:
    the comparison of docs/deflation.md's pre-buckling table), the same two in the
    linear limit (1e-3 of the pressure) and the membrane stiffening, the axisymmetric
    volume over the linear plate's (``axisym_over_linear_plate``).  The axisymmetric path
    is checked against the linear plate, V = pi p a^6 / (192 D) (Timoshenko &
    Woinowsky-Krieger section 62), in ``axisym_linear_error``.  ``coarsening`` > 1: rings
    graded away from the rim (:func:`shellgrip.mesh.disk_mesh`; ``n_rad`` not used).
    """
    from shellgrip.materials import ECOFLEX_00_30
    from shellgrip.shell.cavity import enclosed_volume
    from shellgrip.shell.loads import dead_pressure_load
    from shellgrip.shell.static import solve_load_steps

    t0 = time.perf_counter()
    material = ECOFLEX_00_30 if material is None else material
    D = material.G * t**3 / 3.0
    p_end = linear_deflection * 64.0 * D * t / a**4
    factors = np.array([1e-3, 0.01, 0.03, 0.1, 0.2, 0.35, 0.5, 0.75, 1.0])
    ref_factors = np.geomspace(1e-3, 4.0, 50)  # past the stiffer P(V) of 3D
    v_ref = _axisym_disk_path(a, t, material, tuple(p_end * ref_factors))
    v_plate = math.pi * a**6 / (192.0 * D)  # volume per unit pressure, linear plate

    n_rad = n_rad or max(2, n_circ // 4)
    mesh = disk_mesh(a, n_circ, n_rad, coarsening=coarsening, growth=growth)
    if coarsening != 1.0:
        n_rad = len(np.unique(np.round(np.hypot(*mesh.points[:, :2].T) / a, 9))) - 1
    model = ShellModel(mesh, material, t, Supports(clamped=mesh.node_sets["rim"]))
    steps = solve_load_steps(model, dead_pressure_load(model, p_end), list(factors))
    v3 = np.array([abs(enclosed_volume(mesh.points + model.displacements(d), mesh.triangles))
                   for _, d, _ in steps])
    if not (v_ref[0] <= v3.min() and v3.max() <= v_ref[-1]):
        raise RuntimeError("film_disk_case: the 3D volumes leave the axisymmetric path's "
                           "range (a mesh far too coarse?)")
    log_v, log_p = np.log(v_ref), np.log(p_end * ref_factors)  # log-log interpolation
    v_ax = np.exp(np.interp(np.log(p_end * factors), log_p, log_v))
    p_at_v3 = np.exp(np.interp(np.log(v3), log_v, log_p))
    return {
        "n_circ": n_circ, "n_rad": n_rad, "free_dofs": len(model.free),
        "P_Pa": p_end, "linear_deflection": linear_deflection,
        "axisym_over_linear_plate": float(v_ax[-1] / (v_plate * p_end)),
        "V_3d": float(v3[-1]), "V_axisym": float(v_ax[-1]),
        "volume_error": float(v3[-1] / v_ax[-1] - 1.0),
        "pressure_error": float(p_end / p_at_v3[-1] - 1.0),
        "linear_volume_error": float(v3[0] / v_ax[0] - 1.0),
        "linear_pressure_error": float(p_end * factors[0] / p_at_v3[0] - 1.0),
        "axisym_linear_error": float(v_ref[0] / (v_plate * p_end * ref_factors[0]) - 1.0),
        "seconds": time.perf_counter() - t0,
    }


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
    ref = FREE_DOME_N2_REF[(hbar, load)]
    tol = tolerance if tolerance is not None else (0.02 if hbar <= 0.01 else 0.05)
    value, n_nodes, ndof, seconds = _free_dome_n2(hbar, load, n_circ)
    return BenchmarkResult(f"#3b free hemisphere n=2, hbar={hbar}, {load}", ref, value,
                           tol, f"{n_circ} base nodes", n_nodes, ndof, seconds)


@functools.lru_cache(maxsize=8)
def _free_dome_n2(hbar: float, load: str, n_circ: int) -> tuple[float, int, int, float]:
    """(lowest n = 2 P_c / (E hbar^3), nodes, DOFs, seconds of the solve) of the free
    hemisphere on ``n_circ`` base nodes, 4 modes.  Cached: the full suite asks for the
    same 96-node solves in :func:`free_dome_case` and :func:`free_dome_axisym_case`,
    and the second asker's row reports the time of the solve it reuses (so a sum of the
    rows' seconds counts that solve twice)."""
    from shellgrip.design import Dome
    from shellgrip.shell.buckling import DomeMeshSpec, buckle_dome

    t0 = time.perf_counter()
    r = buckle_dome(Dome.from_normalized(hbar, math.pi / 2), load=load, modes=4,
                    mesh=DomeMeshSpec(n_circ))
    return (float(r.lowest_by_n.get(2, math.nan)), r.n_nodes, r.ndof,
            time.perf_counter() - t0)


def free_dome_axisym_case(hbar: float = 0.02, load: str = "follower", n_circ: int = 96,
                          coarser: int | None = None,
                          tolerance: float = 0.02) -> list[BenchmarkResult]:
    """Issue 4's free-dome check: the lowest n = 2 buckling pressure of the free
    hemisphere against the axisymmetric solver's n = 2 value (the second method: the
    same materials, exact around the axis; 80 meridian elements, converged to 1e-6), and
    how much refining from ``coarser`` to ``n_circ`` base nodes changes it.

    Returns two rows: the 3D value at ``n_circ`` against the axisymmetric one, and the 3D
    value at ``coarser`` (default 2/3 of ``n_circ``, a multiple of 4) against the one at
    ``n_circ``; both with ``tolerance`` (the issue's 2 %).
    """
    from shellgrip.analysis.buckle import buckle
    from shellgrip.design import Dome

    if coarser is None:
        coarser = max(8, 4 * round(n_circ / 6))
    t0 = time.perf_counter()
    ref = buckle(Dome.from_normalized(hbar, math.pi / 2), solver="axisym", load=load,
                 harmonics=[2], modes=1, mesh=80).lowest["P_norm"]
    t_ref = time.perf_counter() - t0
    v_fine, nodes_fine, ndof_fine, s_fine = _free_dome_n2(hbar, load, n_circ)
    v_coarse, nodes_coarse, ndof_coarse, s_coarse = _free_dome_n2(hbar, load, coarser)
    return [
        BenchmarkResult(f"free hemisphere n=2 vs axisym solver, hbar={hbar}, {load}",
                        float(ref), v_fine, tolerance, f"{n_circ} base nodes", nodes_fine,
                        ndof_fine, t_ref + s_fine),
        BenchmarkResult(f"free hemisphere n=2 refinement {coarser} -> {n_circ}, hbar={hbar}, "
                        f"{load}", v_fine, v_coarse, tolerance, f"{coarser} base nodes",
                        nodes_coarse, ndof_coarse, s_coarse),
    ]


def _reference_at(lam_end: float, table: dict):
    """The reference values tabulated at load factor ``lam_end`` (a key of ``table``)."""
    for lam, ref in table.items():
        if abs(lam_end - lam) < 1e-12:
            return ref
    raise ValueError(f"lam_end must be one of {sorted(table)} (the load factors with "
                     f"reference values), got {lam_end}")


def suite_jobs(quick: bool = True) -> list[tuple]:
    """The obstacle course as (job id, case function, keyword arguments); ``quick`` uses
    the coarse meshes of the tests (with their coarse-mesh tolerances), otherwise the
    meshes quoted in docs/shell-formulation.md.  The id (function and arguments) names a
    job in a results file."""
    if quick:
        jobs = [
            (pinched_hemisphere_case, dict(n=16)),
            (scordelis_lo_case, dict(n=16, tolerance=0.05)),
            (pinched_cylinder_case, dict(n=16, tolerance=0.12)),
            (free_dome_case, dict(hbar=0.01, load="follower", n_circ=32)),
            (free_dome_case, dict(hbar=0.01, load="dead", n_circ=32)),
            (free_dome_axisym_case, dict(hbar=0.02, load="follower", n_circ=32, coarser=24)),
            (cantilever_case, dict(nx=16, ny=2, steps=6)),
            (pressure_cantilever_case, dict(load="follower", nx=32, ny=4, steps=5)),
            (pressure_cantilever_case, dict(load="dead", nx=32, ny=4, steps=5)),
            (pullout_cylinder_case, dict(n_circ=12, n_len=8)),
            (slit_annulus_case, dict(n_r=6, n_c=30, tolerance=0.07)),
            (tube_ring_case, dict(load="follower", n_circ=16)),
            (tube_ring_case, dict(load="dead", n_circ=16)),
            (gent_balloon_case, dict(level=2)),
            (gent_balloon_pressure_case, dict(level=1)),
        ]
    else:
        jobs = [
            (pinched_hemisphere_case, dict(n=32)),
            (scordelis_lo_case, dict(n=32)),
            (pinched_cylinder_case, dict(n=48)),
            (cantilever_case, dict(nx=32, ny=4, steps=8)),
            (pressure_cantilever_case, dict(load="follower", nx=64, ny=8)),
            (pressure_cantilever_case, dict(load="dead", nx=64, ny=8)),
            (pressure_cap_snap_case, dict(n_circ=96, n_merid=36)),
            (sze_hemisphere_case, dict(n=32, steps=10)),
            (pullout_cylinder_case, dict(n_circ=36, n_len=24)),
            (slit_annulus_case, dict(n_r=16, n_c=128)),
            (tube_ring_case, dict(load="follower", n_circ=32)),
            (tube_ring_case, dict(load="dead", n_circ=32)),
            (gent_balloon_case, dict(level=3)),
            (gent_balloon_pressure_case, dict(level=2)),
        ] + [(free_dome_case, dict(hbar=hb, load=ld, n_circ=96))
             for hb in (0.01, 0.05, 0.1) for ld in ("follower", "dead")] \
          + [(free_dome_axisym_case, dict(hbar=hb, load=ld, n_circ=96))
             for hb in (0.01, 0.02, 0.05, 0.1) for ld in ("follower", "dead")]
    return [(f"{f.__name__}({', '.join(f'{k}={v!r}' for k, v in kw.items())})"
             + (_dome_mesh_tag() if f in (free_dome_case, free_dome_axisym_case) else ""),
             f, kw) for f, kw in jobs]


def _dome_mesh_tag() -> str:
    """The default dome mesh in the free-dome jobs' ids, so that a results file written
    with another default (before session 25: the legacy mesh) is not reused for them."""
    from shellgrip.shell.buckling import DomeMeshSpec

    d = DomeMeshSpec()
    return (f" [mesh: ring_factor={d.ring_factor}, end_refinement={d.end_refinement}, "
            f"pole_rings={d.pole_rings}]")


def _read_results(path) -> dict:
    """{job id: [BenchmarkResult]} of the finished jobs in a results file (JSON lines,
    one object {"job", "rows"} per job; a job that failed is not finished).  A line that
    is not such an object (e.g. cut off by a kill) is skipped."""
    import json

    done = {}
    fields = {f for f in BenchmarkResult.__dataclass_fields__}
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            try:
                rec = json.loads(line)
                rows = [BenchmarkResult(**{k: v for k, v in r.items() if k in fields})
                        for r in rec["rows"]]
                job = rec["job"]
            except (ValueError, TypeError, KeyError):
                continue
            if rows and all(r.failure is None for r in rows):
                done[job] = rows
    return done


def verification_suite(quick: bool = True, log=None, results=None,
                       only: str | None = None) -> list[BenchmarkResult]:
    """Run the obstacle course (:func:`suite_jobs`) and return its rows in suite order.

    Args:
        quick: the coarse meshes (a few minutes) or the full ones (most of an hour).
        log: callable taking one line of progress text per row, or None.
        results: path of a JSON-lines results file: each job's rows are appended as soon
            as it finishes, and jobs already finished there are not run again (a rerun
            after a kill or a failure computes only what is missing).
        only: run only the jobs whose id contains this text (e.g. ``"gent"``).

    A benchmark that raises does not stop the suite: it gives one row with ``failure``
    set (the exception), which never passes and is run again by the next rerun.
    """
    import json

    jobs = suite_jobs(quick)
    if only is not None:
        jobs = [j for j in jobs if only in j[0]]
        if not jobs:
            raise ValueError(f"no benchmark job matches {only!r}; jobs: "
                             + ", ".join(j for j, _, _ in suite_jobs(quick)))
    done = _read_results(results) if results is not None and Path(results).exists() else {}
    out = []
    for job, func, kw in jobs:
        if job in done:
            rows, tag = done[job], " (from the results file)"
        else:
            tag = ""
            t0 = time.perf_counter()
            try:
                res = func(**kw)
                rows = res if isinstance(res, list) else [res]
            except Exception as exc:  # recorded as a failed row; the suite goes on
                rows = [BenchmarkResult(job, math.nan, math.nan, 0.0, "", 0, 0,
                                        time.perf_counter() - t0,
                                        failure=f"{type(exc).__name__}: {exc}")]
            if results is not None:
                with open(results, "a", encoding="utf-8") as fh:
                    fh.write(json.dumps({"job": job, "quick": quick,
                                         "rows": [r.to_dict() for r in rows]},
                                        allow_nan=True) + "\n")
        for r in rows:
            if log is not None:
                log(f"{r.benchmark}: FAILED, {r.failure}" if r.failure else
                    f"{r.benchmark}: {r.result:.6g} (ref {r.reference:.6g}, error "
                    f"{100 * r.error:+.2f} %, {r.seconds:.1f} s){tag}")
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


def elastica_cantilever(load_parameter: float, follower: bool = True,
                        continuation: int = 40) -> tuple[float, float, float]:
    """Tip (X / L, Z / L, rotation in rad) of an inextensible elastic cantilever (Euler
    elastica, clamped at X = Z = 0 along +X) under a uniform load per unit length
    q = ``load_parameter`` EI / L^3, normal to the deformed axis (a follower pressure,
    pushing towards -Z at the start) or fixed along -Z (dead).

    The independent reference of :func:`pressure_cantilever_case`: the planar Kirchhoff
    rod equations n' + f = 0, m' + t x n = 0, m = EI theta' (n, m the force and moment
    that the part beyond s exerts; t = (cos theta, sin theta); follower f = -q (-sin
    theta, cos theta)) with theta(0) = X(0) = Z(0) = 0 and a free tip, m = n = 0, solved as
    a boundary-value problem by ``scipy.integrate.solve_bvp`` (tolerance 1e-10) with
    continuation in the load from the straight beam.  Linear limit: tip deflection
    -q L^4 / (8 EI), rotation -q L^3 / (6 EI) (tested).
    """
    from scipy.integrate import solve_bvp

    if not (math.isfinite(load_parameter) and load_parameter > 0):
        raise ValueError(f"load_parameter must be a positive number, got {load_parameter!r}")
    s = np.linspace(0.0, 1.0, 201)

    def rhs(_, y, lam):
        th, m, nx, nz = y[0], y[1], y[2], y[3]
        fx, fz = (lam * np.sin(th), -lam * np.cos(th)) if follower else \
            (0.0 * th, -lam + 0.0 * th)
        return np.vstack([m, np.sin(th) * nx - np.cos(th) * nz, -fx, -fz, np.cos(th),
                          np.sin(th)])

    def bc(ya, yb):
        return np.array([ya[0], ya[4], ya[5], yb[1], yb[2], yb[3]])

    y = np.zeros((6, s.size))
    y[4] = s
    for lam in np.linspace(0.0, load_parameter, continuation + 1)[1:]:
        sol = solve_bvp(lambda x, yy, lam=lam: rhs(x, yy, lam), bc, s, y, tol=1e-10,
                        max_nodes=100_000)
        if not sol.success:
            raise RuntimeError(f"elastica reference: solve_bvp failed at q L^3 / EI = "
                               f"{lam:.4g} ({sol.message})")
        y = sol.sol(s)
    tip = sol.sol(1.0)
    return float(tip[4]), float(tip[5]), float(tip[0])


def pressure_cantilever_case(load: str = "follower", nx: int = 32, ny: int = 4,
                             steps: int = 10, load_parameter: float = 10.0,
                             tolerance: float = 0.01) -> list[BenchmarkResult]:
    """The strip of #8 (L = 10, b = 1, h = 0.1, E = 1.2e6, nu = 0, clamped at x = 0) under
    a uniform pressure p = ``load_parameter`` EI / (b L^3) against its normal, follower
    (:func:`~shellgrip.shell.static.solve_pressure_steps`: on the deformed surface, with
    the load stiffness, non-symmetric on this open surface) or dead, in ``steps`` equal
    load steps, against the elastica (:func:`elastica_cantilever`; nu = 0 keeps the strip
    in cylindrical bending, and its axial strain, ~1e-4, is the only difference from the
    inextensible rod).  At the default load the follower tip turns 89 deg and the dead one
    60 deg.  Two rows: tip -u / L and -w / L (averaged over the tip nodes)."""
    from shellgrip.shell.static import solve_pressure_steps

    t0 = time.perf_counter()
    L, b, h, E = 10.0, 1.0, 0.1, 1.2e6
    EI = E * h**3 / 12.0 * b
    mesh = plate_mesh(L, b, nx, ny, "alternating")
    s = mesh.node_sets
    model = ShellModel(mesh, KirchhoffPlaneStress(E, 0.0), h, Supports(clamped=s["u0"]))
    p = load_parameter * EI / (b * L**3)
    path = solve_pressure_steps(model, p * np.linspace(1.0 / steps, 1.0, steps), load=load)
    u = model.displacements(path[-1][1])[s["u1"]].mean(axis=0) / L
    X, Z, _ = elastica_cantilever(load_parameter, follower=(load == "follower"))
    dt = time.perf_counter() - t0
    txt = f"{nx}x{ny}, {steps} load steps, q L^3/EI = {load_parameter:g}"
    name = f"cantilever under {load} pressure"
    return [
        BenchmarkResult(f"{name}, tip -u/L", 1.0 - X, float(-u[0]), tolerance, txt,
                        mesh.n_points, len(model.free), dt),
        BenchmarkResult(f"{name}, tip -w/L", -Z, float(-u[2]), tolerance, txt,
                        mesh.n_points, len(model.free), dt),
    ]


def _stop_past_maximum():
    """An arc-length callback that stops once the load factor has fallen twice in a row
    (a maximum passed, with the points after it for the parabola)."""
    lams: list = []

    def stop(x, lam, step):
        lams.append(lam)
        return len(lams) > 5 and lams[-1] < lams[-2] < lams[-3]

    return stop


def _cap(hbar: float, theta_deg: float):
    from shellgrip.design import Dome

    dome = Dome(R=0.025, h=0.025 * hbar, theta=math.radians(theta_deg), base="clamped")
    nu = 0.5  # the rubber's small-strain limit, in the classical pressure's formula
    return dome, 2.0 * dome.E * hbar**2 / math.sqrt(3.0 * (1.0 - nu * nu))


@functools.lru_cache(maxsize=4)
def axisym_cap_snap(hbar: float = 0.01, theta_deg: float = 13.0, n_elements: int = 32
                    ) -> float:
    """Limit pressure / p_cl of a complete spherical cap (closed at the apex, clamped base)
    under an external follower pressure, by the axisymmetric solver: its energy gradient
    and tangent, the follower force of :meth:`AxisymModel.pressure_force` with its state
    derivative by central differences (dense; the cap has a few hundred DOFs), traced by
    :func:`shellgrip.solvers.continuation.arc_length` past the maximum, the maximum from
    the parabola through the three points around it.  p_cl = 2 E hbar^2 / sqrt(3 (1 -
    nu^2)), the classical pressure of the complete sphere.  The second method of
    :func:`pressure_cap_snap_case` (the same value to 1e-6 on 32, 60 and 120 elements)."""
    from shellgrip.axisym.mesh import Branch, MeridianMesh, graded_nodes
    from shellgrip.axisym.model import AxisymModel
    from shellgrip.solvers.continuation import ArcLengthOptions, arc_length

    dome, pcl = _cap(hbar, theta_deg)
    nodes = graded_nodes(0.0, dome.R * dome.theta, n_elements, "both", 0.8)
    model = AxisymModel(MeridianMesh((Branch("cap", "sphere", dome.R, nodes, dome.h,
                                             dome.material, start="axis", end="clamped"),)))
    n = model.n_dof
    scale = model.state_scale(dome.h)

    def F(q, lam):
        return model.energy_derivatives(q)[1] + lam * pcl * model.pressure_force(q)

    def F_x(q, lam):
        J = np.empty((n, n))
        for j in range(n):
            e = np.zeros(n)
            e[j] = 1e-7 * scale[j]
            J[:, j] = (model.pressure_force(q + e) - model.pressure_force(q - e)) / (2 * e[j])
        return model.energy_derivatives(q)[2] + lam * pcl * J

    def F_lam(q, lam):
        return pcl * model.pressure_force(q)

    # the gradient's round-off floor is ~4e-6 of the load here: the corrector stops at 2e-5
    res = arc_length(F, F_x, F_lam, np.zeros(n), 0.0, lam_end=3.0, x_scale=scale,
                     options=ArcLengthOptions(ds=0.02, ds_max=0.1, tol=2e-5,
                                              residual_scale=float(np.linalg.norm(
                                                  F_lam(np.zeros(n), 0.0)))),
                     callback=_stop_past_maximum())
    lam = np.asarray(res.lams)
    i = int(np.argmax(lam))
    if not 0 < i < len(lam) - 1:
        raise RuntimeError(f"axisymmetric cap: no pressure maximum up to {lam.max():.3g} "
                           f"p_cl ({res.message})")
    a, b, c = np.polyfit(np.arange(3.0), lam[i - 1:i + 2], 2)
    return float(c - b * b / (4 * a))


def pressure_cap_snap_case(n_circ: int = 96, n_merid: int = 36, dlam_max: float = 0.01,
                           tolerance: float = 0.02) -> list[BenchmarkResult]:
    """Snap-through of a clamped shallow spherical cap under an external follower pressure:
    R = 25 mm, h / R = 0.01, cap angle 13 deg (rise 2.56 h, shallow-cap parameter lambda
    = 2 (3 (1 - nu^2))^(1/4) (H / h)^(1/2) = 3.9, low enough for the axisymmetric limit
    point to come before asymmetric bifurcation in the classical analyses of clamped
    caps), the gripper's rubber, complete at the apex (a polar node,
    the first ring at one meridional spacing), base clamped.  3D: the shell-space
    kinematics, :func:`~shellgrip.shell.static.solve_pressure_arc_length` (follower, load
    steps of at most ``dlam_max`` p_cl) past the maximum; reference: the axisymmetric
    solver (:func:`axisym_cap_snap`).  One row: the limit pressure / p_cl.  (With every
    edge clamped the follower load stiffness is symmetric; the free-edge part is the
    strip's, :func:`pressure_cantilever_case`.)"""
    from shellgrip.mesh import dome_mesh
    from shellgrip.shell.static import ArcLengthOptions, solve_pressure_arc_length

    t0 = time.perf_counter()
    ref = axisym_cap_snap()
    dome, pcl = _cap(0.01, 13.0)
    mesh = dome_mesh(dome.R, dome.theta, n_circ, n_merid, dome.theta / n_merid, pole=True)
    model = ShellModel(mesh, dome.material, dome.h, Supports(clamped=mesh.node_sets["base"]),
                       third_form=True, shifter=True)
    path = solve_pressure_arc_length(
        model, 3.0 * pcl, "follower", callback=_stop_past_maximum(),
        options=ArcLengthOptions(dlam0=0.05 * pcl, dlam_max=dlam_max * pcl, max_steps=400))
    if not path.limit_points:
        raise RuntimeError(f"cap snap: no limit point up to {max(path.lams) / pcl:.3g} p_cl "
                           f"({path.message})")
    return [BenchmarkResult("clamped cap snap, follower p, limit p/p_cl", ref,
                            path.limit_points[0] / pcl, tolerance,
                            f"{n_circ}x{n_merid}, {len(path.lams) - 1} arc-length steps",
                            mesh.n_points, len(model.free), time.perf_counter() - t0)]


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


#: Sze, Liu & Lo 2004 (FEAD 40:1551-1569; VERIFICATION.md #10): pull-out of an open-ended
#: cylinder, P_max = 40000: radial displacements w_A (under the load), -u_B (mid-length,
#: 90 deg from the load), -u_C (free end, 90 deg from the load); a snap near P/P_max = 0.5
PULLOUT_CYLINDER_REF = {"w_A": 2.768, "-u_B": 4.551, "-u_C": 3.269}
#: their path at P/P_max = 0.5 (before the snap), for the partial-load test versions
#: (values read from the same paper's 24x36 curve as transcribed by public test suites)
PULLOUT_CYLINDER_REF_HALF = {"w_A": 2.473, "-u_B": 3.653, "-u_C": 3.718}


def pullout_cylinder_case(n_circ: int = 36, n_len: int = 24, lam_end: float = 1.0,
                          pattern: str = "alternating", tolerance: float = 0.03,
                          options=None, log=None, path_out: list | None = None,
                          ) -> list[BenchmarkResult]:
    """Open-ended cylinder pulled by two opposite radial forces P at mid-length (octant
    model): R = 4.953, L = 10.35, h = 0.094, E = 10.5e6, nu = 0.3125, P_max = 40000
    (P/4 = 10000 on the octant: the load point lies on two symmetry planes).

    Octant phi in [0, 90 deg] from the load, y in [0, L/2] (y = 0 the mid-length plane,
    y = L/2 the free end); symmetry planes x = 0, z = 0, y = 0.  Arc-length continuation
    (:func:`~shellgrip.shell.static.solve_arc_length`) to ``lam_end`` x P_max, through the
    snap near P/P_max = 0.5 (``path_out``, a list, receives (model, path, (A, B, C))).
    Returns three rows (w_A, -u_B, -u_C) against the P_max
    reference (``lam_end = 1``) or the P/P_max = 0.5 one (``lam_end = 0.5``).
    """
    from shellgrip.shell.static import ArcLengthOptions, solve_arc_length

    ref = _reference_at(lam_end, {1.0: PULLOUT_CYLINDER_REF, 0.5: PULLOUT_CYLINDER_REF_HALF})
    t0 = time.perf_counter()
    R, L, h, E, nu, P = 4.953, 10.35, 0.094, 10.5e6, 0.3125, 40000.0
    mesh = cylinder_patch_mesh(R, L / 2, 0.0, math.pi / 2, n_circ, n_len, pattern)
    s = mesh.node_sets
    sup = Supports(symmetry=((s["u0"], 0), (s["u1"], 2), (s["v0"], 1)))
    model = ShellModel(mesh, KirchhoffPlaneStress(E, nu), h, sup)
    A = int(np.intersect1d(s["u0"], s["v0"])[0])  # (0, 0, R): under the load
    B = int(np.intersect1d(s["u1"], s["v0"])[0])  # (R, 0, 0)
    C = int(np.intersect1d(s["u1"], s["v1"])[0])  # (R, L/2, 0): free end
    f = point_loads(model, [A], [[0.0, 0.0, P / 4]])
    # constant arc length (cut-backs only): with larger steps the corrector can land on
    # the far side of the snap without resolving it
    opt = options or ArcLengthOptions(dlam0=0.005, ds_max=1.0, dlam_max=0.05)
    path = solve_arc_length(model, f, lam_end, options=opt, log=log)
    if path_out is not None:
        path_out.append((model, path, (A, B, C)))
    if not path.completed:
        raise ValueError(f"pull-out cylinder {n_circ}x{n_len}: {path.message}")
    u = model.displacements(path.states[-1])
    dt = time.perf_counter() - t0
    limits = ", ".join(f"{v:.3f}" for v in path.limit_points)
    txt = (f"{n_circ}x{n_len} octant, {len(path.lams) - 1} arc-length steps, "
           + (f"load maxima at P/Pmax = {limits}" if limits else "no load maximum"))
    vals = {"w_A": u[A, 2], "-u_B": -u[B, 0], "-u_C": -u[C, 0]}
    return [BenchmarkResult(f"#10 pull-out cylinder {k} (P/Pmax={lam_end:g})", ref[k],
                            float(vals[k]), tolerance, txt, mesh.n_points, len(model.free), dt)
            for k in ("w_A", "-u_B", "-u_C")]


#: Sze, Liu & Lo 2004 (VERIFICATION.md #11): slit annular plate under a lifting line force
#: P_max = 0.8 per unit length on one slit edge: transverse displacements at P_max of the
#: inner (A) and outer (B) corners of the loaded edge
SLIT_ANNULUS_REF = {"w_A": 13.891, "w_B": 17.528}
#: their path at P/P_max = 0.2 (10x80 mesh), for the partial-load test version
SLIT_ANNULUS_REF_02 = {"w_A": 6.725, "w_B": 9.160}


def slit_annulus_case(n_r: int = 10, n_c: int = 80, lam_end: float = 1.0,
                      pattern: str = "alternating", tolerance: float = 0.02, options=None,
                      log=None) -> list[BenchmarkResult]:
    """Slit annular plate, R_i = 6, R_o = 10, h = 0.03, E = 21e6, nu = 0: the edge
    theta = 2 pi of the slit clamped, the edge theta = 0 lifted by a uniform line force
    P_max = 0.8 per unit length (normal to the plate, dead load; trapezoidal nodal
    weights).  ``n_r`` x ``n_c`` cells (radial x circumferential).  Arc-length
    continuation to ``lam_end`` x P_max (1.0 or 0.2, the reference points).  Returns two
    rows, w_A (inner corner) and w_B (outer corner) of the loaded edge."""
    from shellgrip.mesh import mapped_grid
    from shellgrip.shell.static import ArcLengthOptions, solve_arc_length

    ref = _reference_at(lam_end, {1.0: SLIT_ANNULUS_REF, 0.2: SLIT_ANNULUS_REF_02})
    t0 = time.perf_counter()
    Ri, Ro, h, E, P = 6.0, 10.0, 0.03, 21e6, 0.8

    def annulus(u, v):
        rho, th = Ri + u * (Ro - Ri), 2 * math.pi * v
        return np.stack([rho * np.cos(th), rho * np.sin(th), 0 * rho], -1)

    # the nodes of theta = 0 and theta = 2 pi are distinct: that is the slit
    mesh = mapped_grid(annulus, n_r, n_c, pattern)
    s = mesh.node_sets
    model = ShellModel(mesh, KirchhoffPlaneStress(E, 0.0), h, Supports(clamped=s["v1"]))
    edge = s["v0"]  # ordered from R_i to R_o
    wts = np.full(len(edge), 1.0)
    wts[0] = wts[-1] = 0.5
    forces = np.zeros((len(edge), 3))
    forces[:, 2] = P * (Ro - Ri) * wts / wts.sum()
    f = point_loads(model, edge, forces)
    opt = options or ArcLengthOptions(dlam0=0.02, ds_max=8.0, dlam_max=0.1, target_iter=8,
                                      max_iter=20)
    path = solve_arc_length(model, f, lam_end, options=opt, log=log)
    if not path.completed:
        raise ValueError(f"slit annulus {n_r}x{n_c}: {path.message}")
    u = model.displacements(path.states[-1])
    dt = time.perf_counter() - t0
    txt = f"{n_r}x{n_c} ({pattern}), {len(path.lams) - 1} arc-length steps"
    vals = {"w_A": u[edge[0], 2], "w_B": u[edge[-1], 2]}
    return [BenchmarkResult(f"#11 slit annular plate {k} (P/Pmax={lam_end:g})", ref[k],
                            float(vals[k]), tolerance, txt, mesh.n_points, len(model.free), dt)
            for k in ("w_A", "w_B")]


# ---------------------------------------------------------------------------------------
# Closed-form checks in 3D: ring / tube (VERIFICATION.md #1), Gent balloon (#4)

def tube_ring_case(load: str = "follower", n_circ: int = 32, n_len: int = 2,
                   h_over_r: float = 0.01, tolerance: float = 0.01) -> BenchmarkResult:
    """Lowest buckling pressure of a long tube in plane strain (VERIFICATION.md #1).

    A band of the tube, quarter of the circumference (phi in [0, 90 deg] from +z, axis
    along y), on four symmetry planes: x = 0 and z = 0 (the n = 2 mode is symmetric about
    both, so it is the lowest admissible one) and the two ends y = 0, y = L, which makes
    the axial strain and the axial curvature vanish: a slice of an infinitely long tube
    (plane strain).  r = 1 (mid-surface), h = h_over_r r, SVK plane stress E = 1e6,
    nu = 0.3; linear buckling (:func:`~shellgrip.shell.buckling.buckling_matrices`) under
    a uniform external pressure on the mid-surface, follower (with its load stiffness) or
    dead.  Reference: p_cr = k D / r^3, D = E h^3 / (12 (1 - nu^2)) (EI per unit length
    with the plane-strain modulus), k = 3 follower, 4 dead (Timoshenko & Gere).
    ``n_circ`` elements on the quarter circle, ``n_len`` along the band (square cells).
    """
    from shellgrip.shell.buckling import buckling_matrices
    from shellgrip.solvers.eigen import buckling_eigenpairs

    if load not in ("follower", "dead"):
        raise ValueError(f"load must be 'follower' or 'dead', got {load!r}")
    t0 = time.perf_counter()
    r, E, nu = 1.0, 1e6, 0.3
    h = h_over_r * r
    L = n_len * (math.pi / 2) * r / n_circ
    mesh = cylinder_patch_mesh(r, L, 0.0, math.pi / 2, n_circ, n_len, "alternating")
    s = mesh.node_sets
    sup = Supports(symmetry=((s["u0"], 0), (s["u1"], 2), (s["v0"], 1), (s["v1"], 1)))
    model = ShellModel(mesh, KirchhoffPlaneStress(E, nu), h, sup)
    K0, Kd, _ = buckling_matrices(model, load)
    pairs = buckling_eigenpairs(K0, Kd.tocsr(), k=3)
    lam = float(pairs.values[0])
    # the mode must be the n = 2 ring mode: dominant cos(n phi) of its radial displacement
    ring = s["v0"]
    pts = mesh.points[ring]
    phi = np.arctan2(pts[:, 0], pts[:, 2])
    u = model.displacements(model.expand(pairs.vectors[:, 0]))[ring]
    w = u[:, 0] * np.sin(phi) + u[:, 2] * np.cos(phi)
    ns = np.arange(0, 12, 2)
    coef = np.linalg.lstsq(np.cos(np.outer(phi, ns)), w, rcond=None)[0]
    n = int(ns[np.argmax(np.abs(coef))])
    D = E * h**3 / (12.0 * (1.0 - nu**2))
    k = 3.0 if load == "follower" else 4.0
    value = lam * r**3 / D
    return BenchmarkResult(f"#1 tube (plane strain) {load}, n={n}: p r^3/D", k, value,
                           tolerance, f"{n_circ}x{n_len} quarter band, h/r = {h_over_r:g}",
                           mesh.n_points, len(model.free), time.perf_counter() - t0)


def icosphere_mesh(R: float, level: int):
    """Sphere of radius R (m): an icosahedron with each face split into 4^level
    triangles, vertices projected onto the sphere, outward normals.

    Oriented so that the icosahedron's 2-fold axes are the coordinate axes: for
    ``level >= 1`` there are vertices at (+-R, 0, 0), (0, +-R, 0), (0, 0, +-R) and the
    mesh is mirror-symmetric about the three coordinate planes (node sets ``"x"``,
    ``"y"``, ``"z"``: the vertex on the positive axis).  10 4^level + 2 vertices.
    """
    from shellgrip.mesh import Mesh

    if not isinstance(level, (int, np.integer)) or level < 1:
        raise ValueError(f"level must be an integer >= 1, got {level!r}")
    g = (1.0 + math.sqrt(5.0)) / 2.0
    pts = [(-1, g, 0), (1, g, 0), (-1, -g, 0), (1, -g, 0), (0, -1, g), (0, 1, g),
           (0, -1, -g), (0, 1, -g), (g, 0, -1), (g, 0, 1), (-g, 0, -1), (-g, 0, 1)]
    pts = [np.array(p, float) / np.linalg.norm(p) for p in pts]
    tri = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
           (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
           (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    for _ in range(level):
        mid: dict = {}

        def midpoint(a, b, mid=mid):
            key = (min(a, b), max(a, b))
            if key not in mid:
                m = pts[a] + pts[b]
                pts.append(m / np.linalg.norm(m))
                mid[key] = len(pts) - 1
            return mid[key]

        new = []
        for a, b, c in tri:
            ab, bc, ca = midpoint(a, b), midpoint(b, c), midpoint(c, a)
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        tri = new
    P = R * np.array(pts)
    T = np.array(tri, np.int64)
    x = P[T]
    nrm = np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0])
    flip = np.einsum("ij,ij->i", nrm, x.mean(axis=1)) < 0
    T[flip] = T[flip][:, [0, 2, 1]]
    sets = {ax: [int(np.argmax(P[:, k]))] for k, ax in enumerate("xyz")}
    return Mesh(P, T, sets)


@dataclass(frozen=True)
class BalloonPath:
    """Volume-controlled inflation of a closed shell sphere.

    Attributes:
        stretch: (k,) equibiaxial stretch (V / V0)^(1/3) of the prescribed volumes.
        pressure: (k,) internal pressure (Pa), the Lagrange multiplier of the volume.
        normalized: (k,) p R_eff / (G t), R_eff = 3 V0 / A0 of the discrete sphere.
        bending: (k,) the part of ``normalized`` that comes from the bending terms of the
            energy along the homothetic path (see :func:`gent_balloon_path`).
        V0 (m^3), A0 (m^2), R (m), t (m), G (Pa), Jm; iterations: (k,) Newton iterations.
        radius_spread: (k,) (max - min) / mean of the vertex distances from the centre:
            how far the solution is from a sphere (the reference mesh has its own spread,
            the vertices lie on the sphere but the mid-surface is flat-faced: 0 there).
    """

    stretch: np.ndarray
    pressure: np.ndarray
    normalized: np.ndarray
    bending: np.ndarray
    V0: float
    A0: float
    R: float
    t: float
    G: float
    Jm: float
    iterations: np.ndarray
    radius_spread: np.ndarray
    n_nodes: int
    ndof: int


def _balloon_model(level: int, t: float, material, R: float):
    """The closed icosphere shell of the Gent balloon cases: (mesh, model, V0, A0, ps).

    Six displacement components are held (the on-axis vertices move along their axis
    only, reaction-free by the mesh's mirror symmetry); V0, A0: enclosed volume and area
    of the flat-faced surface; ps = G t / R_eff with R_eff = 3 V0 / A0, the pressure
    scale (it also keeps the bordered matrix of volume control balanced)."""
    from shellgrip.shell.cavity import enclosed_volume

    mesh = icosphere_mesh(R, level)
    s = mesh.node_sets
    sup = Supports(fixed=((s["x"], (1, 2)), (s["y"], (0, 2)), (s["z"], (0, 1))))
    model = ShellModel(mesh, material, t, sup)
    V0 = enclosed_volume(mesh.points, mesh.triangles)
    A0 = float(mesh.triangle_areas().sum())
    return mesh, model, V0, A0, float(material.G) * t / (3.0 * V0 / A0)


def gent_balloon_path(level: int = 3, t_over_R: float = 0.01, stretches=None,
                      material=None, R: float = 0.01, rtol: float = 1e-9,
                      max_iter: int = 25, log=None, states_out: list | None = None,
                      ) -> BalloonPath:
    """Inflate an icosphere of Gent shell elements under volume control.

    The enclosed volume V(x) (:mod:`shellgrip.shell.cavity`, exact for the flat-faced
    surface) is prescribed as V0 lambda^3 for each ``stretches`` value; the pressure p is
    its Lagrange multiplier: stationarity of E(d) - p (V(x) - V_target), solved by Newton
    on the bordered (symmetric indefinite) system

        [[K - p d2V, -dV], [-dV^T, 0]] [dd; dp] = -[grad E - p dV; V_target - V(x)]

    (SuperLU, :func:`shellgrip.solvers.linear.factorize`), so the path goes through the
    pressure maximum and minimum where pressure control cannot.  The predictor scales the
    previous configuration about the centre (the exact solution of the continuous
    sphere).  Six displacement components are held (the on-axis vertices move along
    their axis only, which the mesh's mirror symmetry makes reaction-free): rigid
    motions removed, nothing else.

    ``bending``: the discrete homothetic state x = lambda X (edge angles zero: the
    mid-edge normals are scale invariant) has strain energy E_h(lambda); the membrane
    part is A0 t W(2 lambda^2, lambda^4) (plane-stress Gent density), whose dE/dV is the
    closed form of VERIFICATION.md #4 with R0 = R_eff = 3 V0 / A0 exactly; the rest,
    differentiated by central differences in lambda and normalised like the pressure, is
    reported as the bending contribution.  ``states_out`` (a list) receives
    (model, stretch, d, p) of every converged state.
    """
    import jax.numpy as jnp
    import scipy.sparse as sp

    from shellgrip.materials import ECOFLEX_00_30, plane_stress_energy
    from shellgrip.shell.cavity import enclosed_volume, volume_gradient, volume_hessian
    from shellgrip.solvers.linear import factorize

    material = ECOFLEX_00_30 if material is None else material
    if stretches is None:
        stretches = np.linspace(1.0, 3.0, 41)[1:]
    stretches = np.asarray(stretches, float)
    if np.any(np.diff(stretches) <= 0) or stretches[0] <= 1.0:
        raise ValueError("stretches must increase from above 1")
    t = t_over_R * R
    mesh, model, V0, A0, ps = _balloon_model(level, t, material, R)
    tri, X = mesh.triangles, mesh.points
    nP, free = mesh.n_points, model.free
    G = float(material.G)
    zeros_e = sp.csr_matrix((model.n_edges, model.n_edges))

    def gv_free(x):
        g = np.zeros(model.ndof)
        g[: 3 * nP] = volume_gradient(x, tri)
        return g[free]

    def step(d, p, lam_from, lam_to):
        """Newton at V0 lam_to^3 from the converged state at lam_from; None if it fails."""
        d = d.copy()
        x = X + model.displacements(d)
        d[: 3 * nP] = (x * (lam_to / lam_from) - X).ravel()
        Vt = V0 * lam_to**3
        hist = []
        for it in range(max_iter + 1):
            x = X + model.displacements(d)
            gV = gv_free(x)
            r = model.gradient(d)[free] - p * gV
            c = enclosed_volume(x, tri) - Vt
            scale = max(abs(p), ps) * np.linalg.norm(gV)
            hist.append(np.linalg.norm(r) / scale)
            if not np.isfinite(hist[-1]) or hist[-1] > 1e3 * max(hist[0], 1e-3):
                break  # diverging
            if it > 0 and hist[-1] <= rtol and abs(c) <= rtol * Vt:
                return d, p, it, hist
            if it == max_iter:
                break
            HV = sp.block_diag([volume_hessian(x, tri), zeros_e]).tocsr()[free][:, free]
            K = model.hessian(d) - p * HV
            col = sp.csr_matrix(-ps * gV[:, None])
            B = sp.bmat([[K, col], [col.T, None]]).tocsc()
            sol = factorize(B)(np.concatenate([-r, [ps * c]]))
            d[free] += sol[:-1]
            p += ps * sol[-1]
        return None, p, it, hist

    d = np.zeros(model.ndof)
    p, lam_prev = 0.0, 1.0
    P, its, asph = [], [], []
    for lam in stretches:
        # automatic cut-back: a failed step is retried as 2, 4, ... 16 sub-steps
        for n_sub in (1, 2, 4, 8, 16):
            dd, pp, lp, total = d, p, lam_prev, 0
            for lam_k in np.linspace(lam_prev, lam, n_sub + 1)[1:]:
                dd, pp, it, hist = step(dd, pp, lp, lam_k)
                if dd is None:
                    break
                lp, total = lam_k, total + it
            if dd is not None:
                break
            if log is not None:
                log(f"stretch {lam:.4f}: {n_sub} sub-step(s) failed (relative residuals "
                    + ", ".join(f"{h:.1e}" for h in hist) + "); cutting back")
        else:
            raise ValueError(f"Gent balloon: Newton did not converge at stretch {lam:.4f} "
                             f"even in 16 sub-steps from {lam_prev:.4f} (last relative "
                             f"residuals {hist[-3:]}); use smaller stretch steps")
        d, p = dd, pp
        if states_out is not None:
            states_out.append((model, float(lam), d.copy(), float(p)))
        rad = np.linalg.norm(X + model.displacements(d), axis=1)
        P.append(p)
        its.append(total)
        asph.append(float(np.ptp(rad) / rad.mean()))
        lam_prev = lam
        if log is not None:
            log(f"stretch {lam:.4f}: p R/(G t) = {p / ps:.6f} ({total} iterations, "
                f"radius spread {asph[-1]:.1e})")
    P = np.array(P)

    # bending part of the homothetic energy (membrane part subtracted exactly)
    def e_bend(lmb):
        dh = np.zeros(model.ndof)
        dh[: 3 * nP] = ((lmb - 1.0) * X).ravel()
        w = float(plane_stress_energy(material, jnp.asarray(2 * lmb**2), jnp.asarray(lmb**4)))
        return model.strain_energy(dh) - A0 * t * w

    eps = 1e-4
    bend = np.array([(e_bend(lm * (1 + eps)) - e_bend(lm * (1 - eps))) / (2 * eps * lm)
                     / (3 * lm**2 * V0) / ps for lm in stretches])
    return BalloonPath(stretches, P, P / ps, bend, V0, A0, R, t, G, float(material.Jm),
                       np.array(its), np.array(asph), nP, len(free))


def _extremum(x, y, kind: str):
    """(x*, y*) of the sampled local maximum (``kind="max"``) or minimum by a parabola
    through the extreme sample and its neighbours."""
    sgn = 1.0 if kind == "max" else -1.0
    dy = np.diff(sgn * y)
    turn = np.flatnonzero((dy[:-1] > 0) & (dy[1:] <= 0)) + 1
    if not len(turn):
        raise ValueError(f"no local {kind}imum on the sampled path")
    i = int(turn[0])
    c = np.polyfit(x[i - 1:i + 2], y[i - 1:i + 2], 2)
    xs = -c[1] / (2 * c[0])
    return float(xs), float(np.polyval(c, xs))


#: VERIFICATION.md #4 (Jm = 37.54): local maximum p R0/(G t0) = 1.2804 at lambda = 1.4282,
#: local minimum 1.0661 at lambda = 2.5839
GENT_BALLOON_MAX = (1.4282, 1.2804)
GENT_BALLOON_MIN = (2.5839, 1.0661)


def gent_balloon_case(level: int = 3, t_over_R: float = 0.01, stretches=None,
                      tolerance: float = 0.005, log=None) -> list[BenchmarkResult]:
    """Gent balloon (VERIFICATION.md #4) in 3D: :func:`gent_balloon_path` with Ecoflex
    00-30 (G = 19.43 kPa, Jm = 37.54), then the pressure maximum and minimum (parabola
    through the three samples around each) against 1.2804 and 1.0661.  Two rows."""
    t0 = time.perf_counter()
    bp = gent_balloon_path(level, t_over_R, stretches, log=log)
    if abs(bp.Jm - 37.54) > 1e-9:
        raise ValueError(f"the reference extrema are for Jm = 37.54, got {bp.Jm}")
    dt = time.perf_counter() - t0
    txt = f"icosphere level {level}, t/R = {t_over_R:g}, {len(bp.stretch)} volume steps"
    return _balloon_extrema_rows("volume ctrl", bp, txt, tolerance, dt)


def _balloon_extrema_rows(kind: str, bp, txt: str, tolerance: float, dt: float
                          ) -> list[BenchmarkResult]:
    """The two #4 rows (pressure maximum and minimum, a parabola through the samples
    around each) of a balloon path ``bp`` (stretch, normalized, n_nodes, ndof)."""
    lmax, pmax = _extremum(bp.stretch, bp.normalized, "max")
    lmin, pmin = _extremum(bp.stretch, bp.normalized, "min")
    return [
        BenchmarkResult(f"#4 Gent balloon ({kind}), max pR/(Gt)", GENT_BALLOON_MAX[1], pmax,
                        tolerance, f"{txt}; extremum at lambda = {lmax:.4f} (1.4282)",
                        bp.n_nodes, bp.ndof, dt),
        BenchmarkResult(f"#4 Gent balloon ({kind}), min pR/(Gt)", GENT_BALLOON_MIN[1], pmin,
                        tolerance, f"{txt}; extremum at lambda = {lmin:.4f} (2.5839)",
                        bp.n_nodes, bp.ndof, dt),
    ]


@dataclass(frozen=True)
class BalloonPressurePath:
    """Pressure-controlled inflation of a closed shell sphere traced by arc length.

    Attributes:
        stretch: (k,) equibiaxial stretch (V / V0)^(1/3) of each converged point.
        normalized: (k,) p R_eff / (G t) (the arc length's load factor).
        radius_spread: (k,) (max - min) / mean of the vertex distances from the centre.
        limit_points: load factors at the pressure maxima along the path.
        completed: reached ``stretch_end``; message: why the run stopped.
    """

    stretch: np.ndarray
    normalized: np.ndarray
    radius_spread: np.ndarray
    limit_points: tuple
    completed: bool
    message: str
    n_nodes: int
    ndof: int
    cutbacks: int


def gent_balloon_pressure_path(level: int = 2, t_over_R: float = 0.01,
                               stretch_end: float = 3.0, material=None, R: float = 0.01,
                               options=None, log=None) -> BalloonPressurePath:
    """Inflate an icosphere of Gent shell elements by a **follower pressure** traced by
    arc length (:func:`shellgrip.shell.static.arc_length_crisfield` with ``load``).

    The pressure p = lam G t / R_eff acts on the current surface: nodal forces
    p dV/dx (V the enclosed volume, :mod:`shellgrip.shell.cavity`), load stiffness
    p d2V/dx2 (symmetric: the surface is closed).  Pressure control alone cannot pass the
    pressure maximum (a limit point); the arc length goes through it and the minimum
    after it.  Supports and material as :func:`gent_balloon_path`.  The arc length
    measures vertex displacements; the run stops at ``stretch_end``.
    """
    import scipy.sparse as sp

    from shellgrip.materials import ECOFLEX_00_30
    from shellgrip.shell.cavity import enclosed_volume, volume_gradient, volume_hessian
    from shellgrip.shell.static import ArcLengthOptions, arc_length_crisfield
    from shellgrip.solvers.linear import factorize, single_threaded_blas

    material = ECOFLEX_00_30 if material is None else material
    if not stretch_end > 1.0:
        raise ValueError(f"stretch_end must be > 1, got {stretch_end}")
    mesh, model, V0, _, ps = _balloon_model(level, t_over_R * R, material, R)
    tri, X = mesh.triangles, mesh.points
    nP, free = mesh.n_points, model.free
    zeros_e = sp.csr_matrix((model.n_edges, model.n_edges))

    def points(x):
        return X + model.displacements(model.expand(x))

    def load(x):
        g = np.zeros(model.ndof)
        g[: 3 * nP] = ps * volume_gradient(points(x), tri)
        return g[free]

    def residual(x):
        return model.gradient(model.expand(x))[free]

    def factor(x, lam):
        HV = sp.block_diag([volume_hessian(points(x), tri), zeros_e]).tocsr()[free][:, free]
        return factorize((model.hessian(model.expand(x)) - lam * ps * HV).tocsc())

    w = np.zeros(model.ndof)
    w[: 3 * nP] = 1.0
    stretch = [1.0]
    spread = [0.0]

    def callback(x, lam, step):
        xx = points(x)
        stretch.append(float((enclosed_volume(xx, tri) / V0) ** (1.0 / 3.0)))
        rad = np.linalg.norm(xx, axis=1)
        spread.append(float(np.ptp(rad) / rad.mean()))
        if log is not None:
            log(f"balloon arc length {step}: p R/(G t) = {lam:.6f}, stretch {stretch[-1]:.4f}")
        return stretch[-1] >= stretch_end

    opt = options or ArcLengthOptions(dlam0=0.05, ds_max=20.0, max_steps=400, rtol=1e-8,
                                      target_iter=4)
    with single_threaded_blas():
        path = arc_length_crisfield(residual, factor, None, np.zeros(len(free)), 10.0,
                                    weights=w[free], options=opt, callback=callback,
                                    load=load, store=lambda v: np.zeros(0))
    done = stretch[-1] >= stretch_end
    return BalloonPressurePath(np.array(stretch), np.asarray(path.lams), np.array(spread),
                               path.limit_points, done,
                               f"reached stretch {stretch[-1]:.4f}" if done else path.message,
                               nP, len(free), path.cutbacks)


def gent_balloon_pressure_case(level: int = 2, t_over_R: float = 0.01,
                               tolerance: float = 0.005) -> list[BenchmarkResult]:
    """Gent balloon (VERIFICATION.md #4) under a follower pressure traced by arc length
    (:func:`gent_balloon_pressure_path`): the pressure maximum and minimum (parabola
    through the samples around each) against 1.2804 and 1.0661.  Two rows."""
    t0 = time.perf_counter()
    bp = gent_balloon_pressure_path(level, t_over_R)
    dt = time.perf_counter() - t0
    if not bp.completed:
        raise ValueError(f"Gent balloon (pressure, arc length) stopped: {bp.message}")
    txt = (f"icosphere level {level}, t/R = {t_over_R:g}, {len(bp.stretch) - 1} arc-length "
           f"steps")
    return _balloon_extrema_rows("follower p, arc length", bp, txt, tolerance, dt)
