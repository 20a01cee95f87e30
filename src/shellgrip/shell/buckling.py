"""Linear buckling of a dome (SPEC section 3) with the 3D shell.

Pre-buckling state: the linear response u1 = K0^-1 f to a unit uniform external pressure
(1 Pa, on the mid-surface, pushing inwards).  Eigenproblem:

    (K0 + lambda K_delta) phi = 0,   K_delta = K_sigma [u1] + K_p,

with K_sigma [u1] the classical initial-stress stiffness of the unit pre-buckling state
(:meth:`ShellModel.initial_stress_stiffness`; ``stiffness="tangent_derivative"`` takes
the whole derivative dK/du [u1] instead, which adds the initial-displacement and material
terms) and K_p the follower-pressure load stiffness (zero for a dead load).  lambda is
the critical pressure P_c in Pa.

The dome's through-thickness kinematics are by default the shell-space ones
(``kinematics="shell_space"``: the third fundamental form in the parallel surfaces'
metric and their volume element, :func:`shellgrip.shell.element.make_density`), those of
the axisymmetric solver; ``"koiter"`` drops both (an O(h/R) approximation, the default of
the gripper's deflation model).  Session 21 measured why both choices matter at the thick
end: against the axisymmetric solver's n = 2 value at hbar = 0.1 (follower) the 3D value
on 128 base nodes is -1.89 % with dK/du and Koiter kinematics (and drifting away with
refinement), -3.56 % with dK/du and shell-space kinematics, +1.9 % with K_sigma and
Koiter, +0.35 % with K_sigma and shell-space (converging from above); at hbar = 0.02 the
same choice moves P_c by 0.7 % (docs/shell-formulation.md).

Each mode's circumferential wave number n is the dominant harmonic of its displacement
around the base edge (free base) or around the ring that moves most (clamped base).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from shellgrip.mesh import dome_mesh, write_mesh
from shellgrip.shell.loads import follower_pressure_load, follower_pressure_stiffness
from shellgrip.shell.model import ShellModel, Supports
from shellgrip.solvers.eigen import buckling_eigenpairs
from shellgrip.solvers.linear import factorize


@dataclass(frozen=True)
class DomeMeshSpec:
    """Resolution of a dome mesh (:func:`shellgrip.mesh.dome_mesh`): ``n_circ`` nodes on
    the base ring; ``n_merid`` rings of elements along the meridian (default
    ``ring_factor`` n_circ theta / (2 pi)); ``grading`` = meridional spacing at the pole /
    at the base; ``end_refinement`` and ``pole_rings`` as in ``dome_mesh``.

    The default (since session 25): uniform meridional spacing at 2/3 of the base ring's
    node spacing (``ring_factor`` 1.5: 3 n_circ / 8 rings on a hemisphere) plus two rings
    inside the first interval at the valve.  On the free hemisphere it is closer to the
    axisymmetric solver than the old default (:meth:`legacy`: ``ring_factor`` 1.75, both
    ends refined, ``end_refinement`` 0.6) at every thickness, with fewer DOFs (96 base
    nodes, n = 2: +0.05 to +0.45 % against +0.50 to +0.62 %; hbar 0.02, follower:
    +0.52 % at 32 base nodes against +1.04 %), and the valve rings keep the n = 1 tilt
    mode about the small clamp (converging from below, slowly) above n = 2, which uniform
    spacing alone put below it under dead load at hbar >= 0.05 on coarse meshes
    (docs/shell-formulation.md, "Session 25")."""

    n_circ: int = 64
    n_merid: int | None = None
    grading: float = 1.0
    end_refinement: float = 0.0
    ring_factor: float = 1.5
    pole_rings: int = 2

    def __post_init__(self):
        if not (math.isfinite(self.ring_factor) and self.ring_factor > 0):
            raise ValueError(f"ring_factor must be a positive number, got {self.ring_factor!r}")

    @classmethod
    def legacy(cls, n_circ: int) -> DomeMeshSpec:
        """The default of sessions 6-24 (``ring_factor`` 1.75, ``end_refinement`` 0.6, no
        valve rings), which the older tables of docs/shell-formulation.md used."""
        return cls(n_circ=n_circ, end_refinement=0.6, ring_factor=1.75, pole_rings=0)

    def rings(self, theta: float) -> int:
        """Rings of elements along the meridian, the valve rings not counted."""
        if self.n_merid is not None:
            return self.n_merid
        return max(4, int(round(self.n_circ * theta / (2 * math.pi) * self.ring_factor)))


@dataclass(frozen=True)
class ShellMode:
    """One buckling mode: critical pressure (Pa), P_c / (E hbar^3), wave number n, residual."""

    pressure: float
    normalized: float
    n: int
    residual: float
    harmonic_fraction: float


@dataclass(frozen=True)
class ShellBucklingResult:
    """Linear buckling of a dome by the 3D shell solver.

    Attributes:
        modes: ascending :class:`ShellMode` list.
        lowest_by_n: {n: lowest P_c / (E hbar^3) among the modes found with that n}.
        n_circ, n_merid, n_nodes, ndof, n_triangles: mesh size.
        load: ``"follower"`` or ``"dead"``; base: ``"free"`` or ``"clamped"``.
        hbar, theta (rad), E (Pa).
        files: paths written.
        stiffness, kinematics: how K_delta and the model were built (module docstring).
    """

    modes: list
    lowest_by_n: dict
    n_circ: int
    n_merid: int
    n_nodes: int
    ndof: int
    n_triangles: int
    load: str
    base: str
    hbar: float
    theta: float
    E: float
    seconds: float
    files: list = field(default_factory=list)
    stiffness: str = "initial_stress"
    kinematics: str = "shell_space"

    def to_dict(self) -> dict:
        d = asdict(self)
        d["lowest_by_n"] = {str(k): v for k, v in self.lowest_by_n.items()}
        return d


#: the linear-buckling stiffnesses K_delta can be built from (see the module docstring)
STIFFNESSES = ("initial_stress", "tangent_derivative")
#: the dome model's through-thickness kinematics (see the module docstring)
KINEMATICS = ("shell_space", "koiter")


def dome_model(dome, mesh: DomeMeshSpec | int | None = None,
               kinematics: str = "shell_space") -> ShellModel:
    """Shell model of a :class:`~shellgrip.design.Dome`: polar hole of half-angle
    ``dome.valve_angle`` with a clamped edge, base free or clamped; ``kinematics`` one of
    :data:`KINEMATICS`."""
    if kinematics not in KINEMATICS:
        raise ValueError(f"kinematics must be one of {KINEMATICS}, got {kinematics!r}")
    spec = _spec(mesh)
    m = dome_mesh(dome.R, dome.theta, spec.n_circ, spec.rings(dome.theta), dome.valve_angle,
                  grading=spec.grading, end_refinement=spec.end_refinement,
                  pole_rings=spec.pole_rings)
    clamped = [m.node_sets["valve"]]
    if dome.base == "clamped":
        clamped.append(m.node_sets["base"])
    exact = kinematics == "shell_space"
    return ShellModel(m, dome.material, dome.h, Supports(clamped=np.concatenate(clamped)),
                      third_form=exact, shifter=exact)


def _spec(mesh) -> DomeMeshSpec:
    if mesh is None:
        return DomeMeshSpec()
    if isinstance(mesh, DomeMeshSpec):
        return mesh
    if isinstance(mesh, (int, np.integer)):
        if mesh < 16 or mesh % 4:
            raise ValueError(f"mesh (nodes on the base ring) must be a multiple of 4 >= 16, "
                             f"got {mesh}")
        return DomeMeshSpec(n_circ=int(mesh))
    raise ValueError(f"mesh must be an int (base ring nodes) or a DomeMeshSpec, got {mesh!r}")


def buckling_matrices(model: ShellModel, load: str = "follower",
                      stiffness: str = "initial_stress"):
    """(K0, K_delta, u1) of the linear buckling problem of a dome model under a unit
    external pressure (1 Pa): K0 the tangent at the reference (free DOFs, CSR), u1 the
    full (ndof,) linear pre-buckling displacement, K_delta the initial-stress stiffness
    of u1 (:meth:`ShellModel.initial_stress_stiffness`, exact) or, with ``stiffness=
    "tangent_derivative"``, dK/du[u1] (:meth:`ShellModel.hessian_derivative`, a central
    difference of exact Hessians), plus the follower load stiffness when ``load ==
    "follower"``.

    (A one-sided difference for dK/du[u1] reusing the element matrices of K0 would save
    one of its three Hessian evaluations, but changed the buckling pressures by 1.4e-5
    at its best step, so it is not used.)
    """
    K0, Kd, u1, _ = _buckling_system(model, load, stiffness)
    return K0, Kd, u1


def _buckling_system(model: ShellModel, load: str, stiffness: str = "initial_stress"):
    """:func:`buckling_matrices` and the sparse LU of K0 it made for u1, which the
    shift-invert eigen-solve at sigma = 0 reuses (one factorisation instead of two)."""
    if stiffness not in STIFFNESSES:
        raise ValueError(f"stiffness must be one of {STIFFNESSES}, got {stiffness!r}")
    zero = np.zeros(model.ndof)
    f = follower_pressure_load(model, zero, 1.0)  # 1 Pa; equals the dead load at d = 0
    K0 = model.rest_hessian()  # = model.hessian(zero), the rest state being stress free
    lu = factorize(K0)
    u1 = model.expand(lu(f[model.free]))
    if stiffness == "initial_stress":
        Kd = model.initial_stress_stiffness(zero, u1)
    else:
        Kd = model.hessian_derivative(zero, u1)
    if load == "follower":
        Kd = Kd + follower_pressure_stiffness(model, zero, 1.0)
    return K0, Kd, u1, lu


def wave_number(model: ShellModel, d, nodes=None) -> tuple[int, float]:
    """Dominant circumferential harmonic of the displacement ``d`` (ndof,) on a ring of
    nodes (default: the ring of the dome mesh that moves most).

    Returns (n, fraction of the ring's displacement power in harmonic n).
    """
    pts = model.mesh.points
    u = model.displacements(d)
    if nodes is None:
        z = np.round(pts[:, 2] / np.ptp(pts[:, 2]) * 1e6).astype(np.int64)
        best, amp = None, -1.0
        for zk in np.unique(z):
            ring = np.flatnonzero(z == zk)
            if len(ring) < 8:
                continue
            a = np.sqrt(np.mean(np.sum(u[ring] ** 2, axis=1)))
            if a > amp:
                best, amp = ring, a
        nodes = best
    nodes = np.asarray(nodes)
    alpha = np.arctan2(pts[nodes, 1], pts[nodes, 0])
    er = np.stack([np.cos(alpha), np.sin(alpha), 0 * alpha], 1)
    et = np.stack([-np.sin(alpha), np.cos(alpha), 0 * alpha], 1)
    comps = [np.sum(u[nodes] * er, 1), np.sum(u[nodes] * et, 1), u[nodes, 2]]
    nmax = len(nodes) // 2
    basis = np.exp(-1j * np.outer(np.arange(nmax + 1), alpha))  # (nmax + 1, ring)
    power = np.sum(np.abs(basis @ np.stack(comps, 1) / len(nodes)) ** 2, axis=1)
    n = int(np.argmax(power))
    return n, float(power[n] / max(power.sum(), 1e-300))


def buckle_dome(dome, load: str = "follower", modes: int = 5, mesh=None, out=None,
                log=None, stiffness: str = "initial_stress",
                kinematics: str = "shell_space") -> ShellBucklingResult:
    """Lowest buckling pressures and modes of a dome under uniform external pressure.

    Args:
        dome: :class:`~shellgrip.design.Dome` (R, h in m; material; valve_angle; base).
        load: ``"follower"`` (pressure follows the deforming surface, with its load
            stiffness) or ``"dead"`` (fixed direction and magnitude).
        modes: eigenpairs to report; at least 2 modes + 2 are computed so that the sin/cos
            pairs of n >= 1 are both seen.
        mesh: base-ring node count (int) or :class:`DomeMeshSpec`.
        out: folder for ``modes.vtu`` (point fields mode_k) and ``buckling.json``.
        stiffness: K_delta, one of :data:`STIFFNESSES`; kinematics: one of
            :data:`KINEMATICS` (module docstring).
    """
    from shellgrip.jaxconfig import ensure_x64

    ensure_x64()
    if load not in ("follower", "dead"):
        raise ValueError(f"load must be 'follower' or 'dead', got {load!r}")
    if not isinstance(modes, (int, np.integer)) or modes < 1:
        raise ValueError(f"modes must be an integer >= 1, got {modes!r}")
    t0 = time.perf_counter()
    spec = _spec(mesh)
    model = dome_model(dome, spec, kinematics)
    K0, Kd, u1, lu = _buckling_system(model, load, stiffness)
    k = 2 * modes + 2
    pairs = buckling_eigenpairs(K0, Kd.tocsr(), k=min(k, len(model.free) - 2), factor=lu)
    scale = dome.E * dome.hbar**3
    base = model.mesh.node_sets["base"] if dome.base == "free" else None
    out_modes = []
    for lam, vec, res in zip(pairs.values, pairs.vectors.T, pairs.residuals, strict=True):
        n, frac = wave_number(model, model.expand(vec), base)
        out_modes.append(ShellMode(float(lam), float(lam / scale), n, float(res), frac))
    lowest: dict[int, float] = {}
    for md in out_modes:
        lowest.setdefault(md.n, md.normalized)
    files = []
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        pdata = {}
        for i, vec in enumerate(pairs.vectors.T[:modes]):
            u = model.displacements(model.expand(vec))
            pdata[f"mode_{i + 1}"] = u / np.abs(u).max() * 0.1 * dome.R
        pdata["prebuckling_displacement_per_Pa"] = model.displacements(u1)
        files.append(str(write_mesh(out / "modes.vtu", model.mesh, pdata)))
    result = ShellBucklingResult(
        modes=out_modes[:modes], lowest_by_n=lowest, n_circ=spec.n_circ,
        n_merid=spec.rings(dome.theta), n_nodes=model.mesh.n_points, ndof=len(model.free),
        n_triangles=model.mesh.n_triangles,
        load=load, base=dome.base, hbar=dome.hbar, theta=dome.theta, E=dome.E,
        seconds=time.perf_counter() - t0, files=files, stiffness=stiffness,
        kinematics=kinematics)
    if out is not None:
        p = Path(out) / "buckling.json"
        p.write_text(json.dumps(result.to_dict(), indent=2))
        files.append(str(p))
    return result


def mode_shape(dome, mesh=None, load: str = "follower", n_wanted: int | None = 2,
               k: int = 6, stiffness: str = "initial_stress", kinematics: str = "shell_space"):
    """(mesh, displacement (n, 3) scaled to 0.1 R, P_c (Pa), n) of the lowest mode whose
    wave number is ``n_wanted`` (None: the lowest mode of any n), for plots.

    n = 2 by default: the saddle of SPEC section 3.  With ``stiffness="tangent_derivative"``
    the 3D solver also returns an n = 1 tilt mode about the small polar clamp at too low a
    pressure on coarse meshes (docs/shell-formulation.md), so the first mode of any n is
    not the one to draw.
    """
    spec = _spec(mesh)
    model = dome_model(dome, spec, kinematics)
    K0, Kd, _, lu = _buckling_system(model, load, stiffness)
    pairs = buckling_eigenpairs(K0, Kd.tocsr(), k=k, factor=lu)
    base = model.mesh.node_sets["base"] if dome.base == "free" else None
    for lam, vec in zip(pairs.values, pairs.vectors.T, strict=True):
        n, _ = wave_number(model, model.expand(vec), base)
        if n_wanted is None or n == n_wanted:
            u = model.displacements(model.expand(vec))
            return model.mesh, u / np.abs(u).max() * 0.1 * dome.R, float(lam), n
    raise ValueError(f"no mode with n = {n_wanted} among the lowest {k}; ask for more")


def buckle_shell(dome, load: str = "follower", modes: int = 5, mesh=None, out=None):
    """The ``solver="shell"`` branch of :func:`shellgrip.analysis.buckle.buckle`: the 3D
    result as a :class:`~shellgrip.analysis.buckle.BucklingResult` (rows: one per mode,
    with its dominant wave number n; ``mesh``: the 3D mesh size)."""
    from shellgrip import theory
    from shellgrip.analysis.buckle import BucklingResult

    r = buckle_dome(dome, load=load, modes=modes, mesh=mesh, out=out)
    spec = _spec(mesh)
    eh3 = dome.E * dome.hbar**3
    rows = tuple({"n": m.n, "P_c_Pa": m.pressure, "P_norm": m.normalized,
                  "residual": m.residual, "harmonic_fraction": m.harmonic_fraction}
                 for m in r.modes)
    mode_rows = tuple({"rank": i + 1, "n": m.n, "k": 0, "P_c_Pa": m.pressure,
                       "P_norm": m.normalized, "multiplicity": 1}
                      for i, m in enumerate(r.modes))
    lowest = {"n": r.modes[0].n, "P_c_Pa": r.modes[0].pressure,
              "P_norm": r.modes[0].normalized}
    ring = (float(theory.dome_ring_analogy_pressure(dome.E, dome.material.nu, dome.hbar,
                                                    dome.theta))
            if dome.theta < math.pi - 1e-9 else math.inf)
    return BucklingResult(
        solver="shell", load=load, base=dome.base, R=dome.R, h=dome.h, hbar=dome.hbar,
        theta=dome.theta, E=dome.E, nu=dome.material.nu, valve_angle=dome.valve_angle,
        rows=rows, modes=mode_rows, lowest=lowest, ring_analogy_P_c_Pa=ring,
        mesh={"elements": r.n_triangles, "n_circ": r.n_circ, "n_merid": r.n_merid,
              "end_refinement": spec.end_refinement, "pole_rings": spec.pole_rings,
              "nodes": r.n_nodes, "dofs": r.ndof,
              "element": "rotation-free Kirchhoff-Love triangle (mid-edge normals)"},
        elapsed_s=r.seconds,
        extra={"lowest_P_norm_by_n": {str(k): v / 1.0 for k, v in r.lowest_by_n.items()},
               "files": r.files, "P_norm_scale_Pa": eh3,
               "stiffness": r.stiffness, "kinematics": r.kinematics,
               "warning": ("the first mode has n = 1: a tilt mode about the small polar "
                           "clamp, unconverged (too low) on coarse 3D meshes; compare "
                           "n = 2 (lowest_P_norm_by_n)")
               if r.modes[0].n == 1 else None},
    )
