"""Linear buckling of a free (or base-clamped) dome: ``buckle(dome, ...)``.

The solver dispatch point: ``solver="axisym"`` runs the shell-of-revolution solver
(:mod:`shellgrip.axisym.buckling`, exact Fourier harmonics n); ``solver="shell"`` is the 3D
shell solver's branch, which returns the same :class:`BucklingResult`.

Pressures are external (compressing the dome, deflation) in Pa; P_norm = P_c / (E hbar^3)
with E = 2 G (1 + nu) of the shell material (SPEC section 2).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from shellgrip import theory
from shellgrip.jsonable import to_jsonable

SOLVERS = ("axisym", "shell")
LOADS = ("follower", "dead")


@dataclass(frozen=True)
class BucklingResult:
    """Critical pressures of a dome.

    Attributes:
        solver: ``"axisym"`` or ``"shell"``.
        load: ``"follower"`` or ``"dead"``.
        base: ``"free"`` or ``"clamped"``.
        R, h, hbar, theta, E, nu, valve_angle: the dome (m, rad, Pa).
        rows: one dict per harmonic (axisym) with ``n``, ``P_c_Pa`` (lowest critical
            pressure of that n), ``P_norm`` and ``loads_Pa`` (the lowest ``modes`` of that
            n); for the 3D solver, one per mode with ``n`` its dominant wave number.
        modes: the lowest ``modes`` eigenpairs over all harmonics: dicts with ``rank``,
            ``n``, ``k`` (index within the harmonic), ``P_c_Pa``, ``P_norm`` and
            ``multiplicity`` (2 for n >= 1: cos and sin orientations of the same mode in
            3D, 1 for n = 0).
        lowest: ``{"n", "P_c_Pa", "P_norm"}`` of the first mode.
        ring_analogy_P_c_Pa: the ring-analogy approximation (VERIFICATION.md #3).
        mesh: ``{"elements": meridian elements, "dofs_per_harmonic": ...}`` (axisym) or the
            3D solver's mesh summary.
        convergence: ``{"refined_elements", "refined_P_c_Pa", "relative_change"}`` when a
            refinement check was asked for, else None.
        elapsed_s: wall time (s).
    """

    solver: str
    load: str
    base: str
    R: float
    h: float
    hbar: float
    theta: float
    E: float
    nu: float
    valve_angle: float
    rows: tuple
    modes: tuple
    lowest: dict
    ring_analogy_P_c_Pa: float
    mesh: dict
    convergence: dict | None = None
    elapsed_s: float = 0.0
    extra: dict = field(default_factory=dict)

    @property
    def P_c_Pa(self) -> float:
        return self.lowest["P_c_Pa"]

    @property
    def P_norm(self) -> float:
        return self.lowest["P_norm"]

    def to_dict(self) -> dict:
        d = asdict(self)
        d["rows"] = [dict(r) for r in self.rows]
        d["modes"] = [dict(m) for m in self.modes]
        d["theta_deg"] = math.degrees(self.theta)
        d["P_c_Pa"] = self.P_c_Pa
        d["P_norm"] = self.P_norm
        d["ring_analogy_P_norm"] = self.ring_analogy_P_c_Pa / (self.E * self.hbar**3)
        return d


def _plain(o):
    return to_jsonable(o)


def _parse_harmonics(harmonics) -> list[int]:
    ns = sorted({int(n) for n in harmonics})
    if not ns or ns[0] < 0:
        raise ValueError(f"harmonics must be wave numbers >= 0, got {list(harmonics)!r}")
    return ns


def _axisym_rows(dome, load, harmonics, modes, n_elements):
    from shellgrip.axisym.buckling import harmonic_buckling
    from shellgrip.axisym.mesh import dome_mesh
    from shellgrip.axisym.model import AxisymModel

    mesh = dome_mesh(dome, n_elements)
    model = AxisymModel(mesh)
    res = harmonic_buckling(model, load=load, harmonics=harmonics, k=modes)
    return res, mesh


def buckle(dome, *, solver: str = "axisym", load: str = "follower", harmonics=range(0, 13),
           modes: int = 5, mesh=None, out=None, refine_check: bool = False) -> BucklingResult:
    """Critical external pressures of a dome (SPEC section 3).

    Args:
        dome: a :class:`shellgrip.design.Dome` (its ``base`` selects free or clamped).
        solver: ``"axisym"`` (shell of revolution, exact harmonics) or ``"shell"`` (3D).
        load: ``"follower"`` (on the deformed surface, SPEC section 3) or ``"dead"``.
        harmonics: wave numbers n to analyse (axisym).
        modes: number of eigenpairs (per harmonic, and overall in ``modes``).
        mesh: axisym: number of meridian elements (default
            :data:`shellgrip.axisym.mesh.DOME_ELEMENTS`, scaled with theta); shell: passed to
            the 3D solver.
        out: optional folder; the result is written there as ``buckle.json``.
        refine_check: also solve on a mesh 1.5 times finer and report the change of the
            first eigenvalue (axisym).
    """
    t0 = time.perf_counter()
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    if load not in LOADS:
        raise ValueError(f"load must be one of {LOADS}, got {load!r}")
    modes = int(modes)
    if modes < 1:
        raise ValueError(f"modes must be >= 1, got {modes}")
    if solver == "shell":
        try:
            from shellgrip.shell.buckling import buckle_shell
        except ImportError as exc:
            raise ValueError("3D shell solver not available (shellgrip.shell.buckling."
                             f"buckle_shell is missing: {exc}); use solver='axisym'") from None
        return buckle_shell(dome, load=load, modes=modes, mesh=mesh, out=out)
    from shellgrip.jaxconfig import ensure_x64

    ensure_x64()
    ns = _parse_harmonics(harmonics)
    n_el = None if mesh is None else int(mesh)
    res, m = _axisym_rows(dome, load, ns, modes, n_el)
    E, hb = dome.E, dome.hbar
    Eh3 = E * hb**3
    rows, cands = [], []
    for r in res:
        loads = [float(x) for x in r.loads]
        pc = loads[0] if loads else math.nan
        rows.append({"n": r.n, "P_c_Pa": pc, "P_norm": pc / Eh3, "loads_Pa": loads})
        cands += [(x, r.n, k) for k, x in enumerate(loads)]
    cands.sort()
    mode_rows = tuple({"rank": i + 1, "n": n, "k": k, "P_c_Pa": x, "P_norm": x / Eh3,
                       "multiplicity": 1 if n == 0 else 2}
                      for i, (x, n, k) in enumerate(cands[:modes]))
    if not mode_rows:
        raise ValueError("no positive critical pressure found in the harmonics "
                         f"{ns}: the dome does not buckle under external pressure there")
    lowest = {k: mode_rows[0][k] for k in ("n", "P_c_Pa", "P_norm")}
    conv = None
    if refine_check:
        fine_el = int(math.ceil(1.5 * m.n_elements))
        res_f, _ = _axisym_rows(dome, load, [lowest["n"]], 1, fine_el)
        pf = float(res_f[0].loads[0])
        conv = {"refined_elements": fine_el, "refined_P_c_Pa": pf,
                "relative_change": abs(pf - lowest["P_c_Pa"]) / pf}
    ring = (float(theory.dome_ring_analogy_pressure(E, dome.material.nu, hb, dome.theta))
            if dome.theta < math.pi - 1e-9 else math.inf)
    result = BucklingResult(
        solver="axisym", load=load, base=dome.base, R=dome.R, h=dome.h, hbar=hb,
        theta=dome.theta, E=E, nu=dome.material.nu, valve_angle=dome.valve_angle,
        rows=tuple(rows), modes=mode_rows, lowest=lowest, ring_analogy_P_c_Pa=ring,
        mesh={"elements": m.n_elements, "dofs_per_harmonic": {r.n: r.n_dof for r in res},
              "element": "C1 cubic Hermite (meridian), exact Fourier harmonics"},
        convergence=conv, elapsed_s=time.perf_counter() - t0,
        extra={"mode_shapes_lowest": {r.n: np.asarray(r.modes[0]).tolist()
                                      for r in res if len(r.modes)}
               if out is not None else {}},
    )
    if out is not None:
        import json
        from pathlib import Path

        folder = Path(out)
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "buckle.json").write_text(json.dumps(_plain(result.to_dict()), indent=2))
    return result
