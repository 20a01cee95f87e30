"""Deflation of the closed gripper under volume control: ``deflate(design, ...)``.

The solver dispatch point: ``solver="axisym"`` runs the shell-of-revolution path with
bifurcation checks (:mod:`shellgrip.axisym.deflation`); ``solver="shell"`` is the 3D
solver's branch (:mod:`shellgrip.analysis.deflate3d`), added by its own issue.

Conventions (SPEC): dVbar = dV / V0 < 0 in deflation, the stroke runs to dVbar = -to;
P > 0 in deflation (suction), Pa; P_norm = P / (E hbar^3) with E the shell's Young's
modulus.  Files written to ``out`` as the run goes: ``pv_curve.csv`` (columns step, dVbar,
P_Pa, P_norm, strain_energy_J, iterations, unstable_n, equator_dr_m, film_centre_dz_m,
contact_gap_m), ``state.npz`` (for ``resume``) and, at the end, ``deflate.json``.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from shellgrip.jsonable import to_jsonable

SOLVERS = ("axisym", "shell")


@dataclass(frozen=True)
class DeflationResult:
    """The P-V curve of a deflation and its events.

    Attributes:
        solver: ``"axisym"`` or ``"shell"``.
        hbar, tbar: design ratios; E_Pa: shell Young's modulus; V0_m3: cavity volume.
        dVbar: (m,) volume change / V0 at each converged point (0 to -to).
        P_Pa: (m,) cavity suction (Pa, > 0 in deflation).
        P_norm: (m,) P / (E hbar^3).
        equator_dr_m: (m,) radial displacement of the equator (axisym).
        first_bifurcation: ``{"dVbar", "P_Pa", "P_norm", "n"}``: the first volume at which a
            harmonic n >= 1 loses stability on the axisymmetric path (None if none).
        bifurcations: the first loss of stability of every checked harmonic, in the order
            met along the path (``n``, ``dVbar``, ``P_Pa``, ``P_norm``, located to the volume
            step), e.g. to see the first n >= 2 when n = 1 goes first.
        first_limit_point: ``{"dVbar", "P_Pa", "P_norm"}``: first maximum of P along the
            axisymmetric path (None if none).
        contact_start: ``{"dVbar", "P_Pa"}`` where the film first touches the shell
            (frictionless penalty contact is enforced in both solvers), or None.
        completed: whether the stroke reached -to; message: why it stopped.
        mesh: element counts and DOFs.
        csv_path: the written curve (None without ``out``).
        timings_s: setup / bifurcation checks / total.
        harmonics: the wave numbers checked (axisym); warnings: list of str (e.g. the first
            bifurcation at the largest wave number checked).
        newton: ``{"atol", "residual_noise"}`` of the axisymmetric path (its tolerance on the
            scaled residual and the measured round-off level).
        method: path following used (``"volume"``, ``"arclength"``, or
            ``"volume+arclength"`` when volume control stalled and arc length went on).
    """

    solver: str
    hbar: float
    tbar: float
    E_Pa: float
    V0_m3: float
    dVbar: np.ndarray
    P_Pa: np.ndarray
    P_norm: np.ndarray
    equator_dr_m: np.ndarray
    first_bifurcation: dict | None
    first_limit_point: dict | None
    contact_start: dict | None
    completed: bool
    message: str
    mesh: dict
    csv_path: str | None = None
    timings_s: dict = field(default_factory=dict)
    bifurcations: tuple = ()
    harmonics: tuple = ()
    warnings: tuple = ()
    newton: dict = field(default_factory=dict)
    method: str = "volume"

    def to_dict(self, curve: bool = True) -> dict:
        d = asdict(self)
        for k in ("dVbar", "P_Pa", "P_norm", "equator_dr_m"):
            d[k] = np.asarray(d[k]).tolist() if curve else None
        return _plain(d)


def _plain(o):
    return to_jsonable(o)


def deflate(design, *, solver: str = "axisym", to: float = 0.84, out=None,
            harmonics=None, check_bifurcation: bool = True,
            stop_at_bifurcation: bool = False, mesh=None, step: float = 0.01,
            resume: bool = False, log=None, method: str = "volume",
            joint_moment: bool = True) -> DeflationResult:
    """Deflate the gripper by volume control to dVbar = -to and report its P-V curve.

    Args:
        design: a :class:`shellgrip.design.GripperDesign`.
        solver: ``"axisym"`` or ``"shell"``.
        to: the stroke |dVbar| (SPEC section 4: 0.84).
        out: folder for the CSV (written row by row), ``state.npz`` and ``deflate.json``.
        harmonics: wave numbers n >= 1 checked for bifurcation (axisym; None:
            :func:`shellgrip.axisym.deflation.default_harmonics`, 1 .. 12 and more for thin
            shells).
        check_bifurcation: run the harmonic stability checks (axisym).
        stop_at_bifurcation: stop the path at the first bifurcation.
        mesh: axisym: ``(shell_elements, film_elements)`` or None for the defaults.
        step: first volume step in dVbar (adapted between step/1000 and 2.5 step).
        resume: continue from ``out/state.npz`` of an interrupted run.
        log: callable(str) for progress lines.
        method: axisym: ``"volume"`` (volume control) or ``"arclength"`` (arc length in
            (q, P), traces limit points and snap-backs; :mod:`shellgrip.axisym.deflation`).
        joint_moment: axisym: the joint's second-order term in the harmonic checks
            (:class:`shellgrip.axisym.deflation.DeflationOptions`; False only to reproduce
            the sweep screen's fitted onsets).
    """
    t0 = time.perf_counter()
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    if not 0 < to < 1:
        raise ValueError(f"to (the stroke |dVbar|) must lie in (0, 1), got {to!r}")
    if solver == "shell":
        try:
            from shellgrip.analysis.deflate3d import deflate_shell
        except ImportError as exc:
            raise ValueError(f"3D shell deflation not available ({exc}); use solver='axisym'"
                             ) from None
        return deflate_shell(design, to=to, out=out, mesh=mesh, log=log)
    from shellgrip.axisym.deflation import DeflationOptions, gripper_deflation
    from shellgrip.jaxconfig import ensure_x64

    ensure_x64()
    ns, nf = (None, None) if mesh is None else (int(mesh[0]), int(mesh[1]))
    ns_checked = None if harmonics is None else tuple(int(n) for n in harmonics)
    opt = DeflationOptions(to=float(to), harmonics=ns_checked,
                           shell_elements=ns, film_elements=nf, step=float(step),
                           step_min=float(step) * 1e-3, step_max=2.5 * float(step),
                           check_bifurcation=check_bifurcation,
                           stop_at_bifurcation=stop_at_bifurcation, method=method,
                           joint_moment=joint_moment)
    r = gripper_deflation(design, opt, out=out, log=log, resume=resume)
    res = DeflationResult(
        solver="axisym", hbar=design.hbar, tbar=design.tbar, E_Pa=r["E_Pa"], V0_m3=r["V0_m3"],
        dVbar=r["dVbar"], P_Pa=r["P_Pa"], P_norm=r["P_norm"], equator_dr_m=r["equator_dr_m"],
        first_bifurcation=r["first_bifurcation"], first_limit_point=r["first_limit_point"],
        contact_start=r["contact_start"], completed=r["completed"], message=r["message"],
        mesh=r["mesh"], csv_path=str(Path(out) / "pv_curve.csv") if out is not None else None,
        timings_s={**r["timings_s"], "total": time.perf_counter() - t0},
        bifurcations=tuple(r["bifurcations"]), harmonics=tuple(r["harmonics"]),
        warnings=tuple(r["warnings"]), newton=r["newton"], method=r["method"],
    )
    if out is not None:
        (Path(out) / "deflate.json").write_text(json.dumps(res.to_dict(curve=False), indent=2))
    return res
