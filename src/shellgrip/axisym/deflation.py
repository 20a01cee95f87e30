"""The closed gripper under volume control: axisymmetric P-V path and bifurcation checks.

Unknowns: the axisymmetric state q (:class:`~shellgrip.axisym.model.AxisymModel` layout)
and the cavity pressure P (Pa, > 0 in deflation, SPEC convention) as the Lagrange
multiplier of the volume constraint.  Stationarity of L(q, P) = U(q) + P (V(q) - V_t):

    grad U + P grad V = 0,        (V(q) - V(0)) / V0 = dVbar_target,

solved by Newton on the bordered system [[K + P H_V, grad V], [grad V^T / V0, 0]] with a
secant predictor, adaptive volume steps and cut-back (:mod:`shellgrip.solvers`).  V is the
enclosed volume (the valve cap is fixed, so V(q) - V(0) is exact), V0 the design's cavity
volume bounded by the mid-surfaces (SPEC section 4).

At every converged point the stability of every harmonic n >= 1 is checked: the
harmonic-n second variation of L, Q_n + P H_V,n, exact in the circumferential direction,
must be positive definite (Cholesky).  The first volume at which some n loses it is the
bifurcation into a non-axisymmetric shape; it is located by bisection on the path.  (The
volume constraint does not act on n >= 1: a cos(n phi) perturbation leaves the volume
unchanged to first order.)  The first local maximum of P along the path is reported as
the first axisymmetric limit point (under pressure control the gripper would snap there).

Film-shell contact (:mod:`shellgrip.axisym.contact`): frictionless penalty contact
between the film's meridian and the inside of the shell's, mid-surfaces kept (h + t) / 2
apart, as a term of the energy (its gradient and Hessian enter the residual and Newton's
tangent, so the tangent stays consistent).  The CSV reports the smallest signed gap
(``contact_gap_m``, negative = overlap; with contact on, the residual penetration of the
penalty) and the total normal contact force (``contact_force_N``); ``contact_start`` is
the first path point with a non-positive gap.  ``DeflationOptions(contact=False)`` lets
the film pass through the shell (the gap is still monitored).

Contact in the bifurcation checks (an approximation, named): by default the harmonic
n >= 1 second variations Q_n + P H_V,n leave the penalty out.  The film's support by the
shell is unilateral, and a cos(n phi) mode pushes the film into the shell on half the
circumference and lifts it off on the other half, so its linearised (bilateral) stiffness
would overstate the support; without it, a check past contact start is the stability of
the contact pair with a free film and is conservative where contact stiffens the mode.
``DeflationOptions(contact_in_checks=True)`` adds that bilateral linearisation instead
(:meth:`~shellgrip.axisym.contact.FilmShellContact.harmonic_stiffness`), the other bound.
Checks past ``contact_start`` are reported as computed.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.linalg as sla

from shellgrip.axisym._jit import single_threaded_blas
from shellgrip.axisym.contact import FilmShellContact
from shellgrip.axisym.mesh import gripper_mesh
from shellgrip.axisym.model import AxisymModel, bandwidth, cholesky_banded
from shellgrip.solvers.continuation import bordered_matrix
from shellgrip.solvers.newton import NewtonOptions, newton, residual_noise

CSV_FIELDS = ("step", "dVbar", "P_Pa", "P_norm", "strain_energy_J", "iterations",
              "unstable_n", "equator_dr_m", "film_centre_dz_m", "contact_gap_m",
              "contact_force_N")


#: path-following methods of :func:`gripper_deflation`
METHODS = ("volume", "arclength")

#: Newton tolerance on the scaled residual (forces / (E hbar^3 R^2), volume / V0), raised
#: to NOISE_FACTOR times the measured round-off level of the residual where that is higher
#: (fine meshes, thin shells: see :func:`shellgrip.solvers.newton.residual_noise`)
NEWTON_ATOL = 2e-8
NOISE_FACTOR = 10.0


def default_harmonics(hbar: float) -> tuple:
    """Wave numbers checked for bifurcation by default: 1 .. max(12, ceil(4 / sqrt(hbar))).

    The critical wave number of a thin spherical shell grows like hbar^(-1/2) (the
    classical sphere buckling wavelength is about 2 pi sqrt(R h) / (12 (1 - nu^2))^(1/4)).
    On the gripper at hbar = 0.005 the first bifurcation is n = 17 with tbar = 0.05 and
    n = 41 with tbar = 0.005 (docs/axisym.md), i.e. up to 2.9 / sqrt(hbar): a fixed 1..12
    would miss both and report a later bifurcation.
    """
    if not hbar > 0:
        raise ValueError(f"hbar must be > 0, got {hbar!r}")
    return tuple(range(1, max(12, math.ceil(4.0 / math.sqrt(hbar))) + 1))


@dataclass(frozen=True)
class DeflationOptions:
    """Options of :func:`gripper_deflation`.

    Attributes:
        to: stroke |dVbar| at the end (SPEC section 4: 0.84).
        harmonics: wave numbers checked for bifurcation (n >= 1); None:
            :func:`default_harmonics` of the design's hbar.  The result warns when the first
            bifurcation is at the largest wave number checked (a higher one may come first).
        shell_elements, film_elements: meridian elements (None: mesh defaults).
        step, step_min, step_max: volume steps in dVbar.
        check_bifurcation: run the harmonic checks.
        bisections: bisection steps locating the first bifurcation (step_max / 2^7 ~ 2e-4).
        stop_at_bifurcation: stop the path at the first bifurcation.
        contact: enforce frictionless film-shell contact (penalty); False lets the film pass
            through the shell.
        contact_factor: the penalty stiffness as a multiple of the through-thickness
            stiffness of the two half layers in series
            (:func:`shellgrip.axisym.contact.penalty_stiffness`).
        contact_in_checks: add the linearised (bilateral) penalty stiffness of each
            harmonic to the n >= 1 checks
            (:meth:`shellgrip.axisym.contact.FilmShellContact.harmonic_stiffness`; an
            approximation that overstates the unilateral support); off by default.
        method: ``"volume"`` (volume control: Newton at prescribed strokes) or
            ``"arclength"`` (pseudo-arc-length in (q, P): traces pressure limit points and
            volume snap-backs; steps ``10 step`` .. ``10 step_max`` in its metric).
        arclength_fallback: when volume control stops converging, continue from its last
            converged point by arc length (the result's ``method`` says
            ``"volume+arclength"``).
        max_steps: most arc-length steps.
        joint_moment: the harmonic checks include the rigid joint's second-order term, the
            joint moment times the second variation of the dihedral angle
            (:meth:`shellgrip.axisym.model.AxisymModel.joint_harmonic_blocks`).  False
            gives the checks of sessions up to 24, whose onsets depend on the length of the
            film's first element at the joint (an artefact: the default mesh put n = 1 at
            dVbar -0.261 and n = 2 at -0.369 on the default design, where with the term and
            the 3D solver n = 3 comes first at -0.415 / -0.412; docs/axisym.md); the sweep's
            screen keeps False because its rules were fitted to those onsets.
    """

    to: float = 0.84
    harmonics: tuple | None = None
    shell_elements: int | None = None
    film_elements: int | None = None
    step: float = 0.01
    step_min: float = 1e-5
    step_max: float = 0.025
    check_bifurcation: bool = True
    bisections: int = 7
    stop_at_bifurcation: bool = False
    contact: bool = True
    contact_factor: float = 10.0
    contact_in_checks: bool = False
    method: str = "volume"
    arclength_fallback: bool = True
    max_steps: int = 2000
    joint_moment: bool = True

    def __post_init__(self):
        if not 0 < self.to < 1:
            raise ValueError(f"to (the stroke |dVbar|) must lie in (0, 1), got {self.to!r}")
        if self.harmonics is not None and (not len(self.harmonics)
                                           or any(int(n) < 1 for n in self.harmonics)):
            raise ValueError(f"bifurcation harmonics must be >= 1, got {self.harmonics!r}")
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if not self.contact_factor > 0:
            raise ValueError(f"contact_factor must be > 0, got {self.contact_factor!r}")
        if not 0 < self.step_min <= self.step <= self.step_max:
            raise ValueError("need 0 < step_min <= step <= step_max, got "
                             f"{self.step_min}, {self.step}, {self.step_max}")


def _add_to_band(ab, u: int, idx, C):
    """Upper banded storage ``ab`` (u + 1, n) plus the symmetric block C at rows and
    columns ``idx`` (a copy; repeated indices add up); the block must lie inside the
    band."""
    idx = np.asarray(idx)
    if idx.size and idx.max() - idx.min() > u:
        raise ValueError(f"block spans {idx.max() - idx.min()} > half-bandwidth {u}")
    ab = ab.copy()
    for a, i in enumerate(idx):
        for b, j in enumerate(idx):
            if i <= j:
                ab[u + i - j, j] += C[a, b]
    return ab


class GripperPath:
    """The gripper model with its residual, tangent and checks (used by the driver)."""

    def __init__(self, design, options: DeflationOptions):
        self.design = design
        self.opt = options
        self.mesh = gripper_mesh(design, options.shell_elements, options.film_elements)
        self.model = AxisymModel(self.mesh)
        self.contact = FilmShellContact(self.model, factor=options.contact_factor)
        self.V0 = design.cavity_volume
        self.E = design.shell.E
        self.Pscale = self.E * design.hbar**3
        self.Fscale = self.Pscale * design.R**2
        q0 = np.zeros(self.model.n_dof)
        self.Vref = self.model.volume_derivatives(q0)[0]
        self.n = self.model.n_dof
        self._cache = None
        self._band: dict[int, int] = {}
        scale = np.append(self.model.state_scale(design.R), self.Pscale)
        self.noise = residual_noise(lambda y: self.residual(y, 0.0), self.tangent,
                                    np.zeros(self.n + 1), scale)
        self.atol = max(NEWTON_ATOL, NOISE_FACTOR * self.noise)

    def split(self, y):
        return y[: self.n], float(y[self.n])

    def _eval(self, q):
        """Energy and volume derivatives at q, cached for the last state (the residual and
        the tangent of a Newton iteration share them)."""
        key = q.tobytes()
        if self._cache is None or self._cache[0] != key:
            E, gU, K = self.model.energy_derivatives(q)
            if self.opt.contact:
                Ec, gc, Kc = self.contact.derivatives(q)
                E, gU, K = E + Ec, gU + gc, K + Kc
            V, gV, HV = self.model.volume_derivatives(q)
            self._cache = (key, (E, gU, K, V, gV, HV))
        return self._cache[1]

    def residual(self, y, target):
        """Scaled residual; ``target`` is the stroke -dVbar (> 0 in deflation)."""
        q, P = self.split(y)
        _, gU, _, V, gV, _ = self._eval(q)
        return np.append((gU + P * gV) / self.Fscale, (V - self.Vref) / self.V0 + target)

    def tangent(self, y):
        q, P = self.split(y)
        _, _, K, _, gV, HV = self._eval(q)
        return bordered_matrix((K + P * HV) / self.Fscale, gV / self.Fscale, gV / self.V0, 0.0)

    def solve_at(self, y_guess, target):
        # residuals are scaled (forces by E hbar^3 R^2, volume by V0): 2e-8 is far below
        # any physical effect; self.atol raises it above the round-off level of thin
        # shells on fine meshes (5e-9 on the default mesh, 3e-7 at 120 shell elements)
        opt = NewtonOptions(rtol=0.0, atol=self.atol, max_iter=14, line_search=True,
                            max_backtracks=6)
        res = newton(lambda y: self.residual(y, target), self.tangent, y_guess, options=opt)
        if not res.converged and res.message == "line search failed":
            # the residual-decrease line search blocks steps whose first iterate overshoots
            # before converging quadratically: from the flat rest state the film has no
            # membrane tension, and the linear step's residual grows as the step squared
            # (hbar 0.011, tbar 0.05: 1e-2 -> 6.6 -> 1.3e-2 -> 7e-7 -> 3e-9 without the line
            # search, where with it the stroke was cut back nine times to 3e-4)
            plain = newton(lambda y: self.residual(y, target), self.tangent, y_guess,
                           options=dataclasses.replace(opt, line_search=False))
            if plain.converged:
                return plain
        return res

    def unstable_harmonics(self, y, harmonics):
        """Wave numbers whose second variation is not positive definite at state y."""
        q, P = self.split(y)
        forms = self.model.point_forms(q)
        per_branch = [[F["Q"] + P * F["HV"]] for F in forms]
        bad = []
        harmonics = [int(n) for n in harmonics]
        with_contact = self.opt.contact and self.opt.contact_in_checks
        # the rigid joint's second-order part (the joint moment on the dihedral angle)
        joint = (self.model.joint_harmonic_blocks(q, P, [n for n in harmonics if n >= 1])
                 if self.opt.joint_moment else {})
        if not with_contact and all(n >= 1 for n in harmonics):
            # the n >= 1 matrices combined inside their band (no dense matrix per n)
            bands = self.model.harmonic_bands_many(q, harmonics, [b[0] for b in per_branch])
            for n in harmonics:
                ab, u = bands[n]
                for idx, C in joint.get(n, ()):
                    ab = _add_to_band(ab, u, idx, C)
                try:
                    sla.cholesky_banded(ab, lower=False, check_finite=False)
                except sla.LinAlgError:
                    bad.append(n)
            return bad
        mats = self.model.harmonic_matrices_many(q, harmonics, per_branch)
        for n, (A,) in zip(harmonics, mats, strict=True):
            if n in joint:
                A = A.copy()
                for idx, C in joint[n]:
                    np.add.at(A, (idx[:, None], idx[None, :]), C)
            if with_contact:
                A = A + self.contact.harmonic_stiffness(q, n)
            if n not in self._band:  # the half-bandwidth depends on the layout only
                self._band[n] = bandwidth(A)
            try:
                cholesky_banded(A, self._band[n])
            except sla.LinAlgError:
                bad.append(int(n))
        return bad

    def observables(self, q):
        """Equator radial displacement (m), film-centre axial displacement (m), the smallest
        signed film-shell gap (m) and the total contact force (N, 0 with contact off)."""
        qn = self.model.node_values(q)
        offs = self.mesh.node_offsets()
        equator = qn[offs[1] - 1, 0]
        centre = qn[offs[2] - 1, 1]
        gaps = self.contact.gaps(q)
        force = (float(np.sum(self.contact.w * self.contact.k * np.maximum(-gaps, 0.0)))
                 if self.opt.contact else 0.0)
        return float(equator), float(centre), float(gaps.min()), force


def contact_gap(model: AxisymModel, q) -> float:
    """Smallest distance between film and shell mid-surface meridians minus (h + t) / 2 (m).

    A quick polyline estimate (kept for callers; the deflation reports the signed gap of
    :class:`shellgrip.axisym.contact.FilmShellContact`, which agrees with it to about 1e-3 t
    where the film overlaps the shell away from the joint).

    Evaluated on the meridian Gauss points of the film against the shell's Gauss-point
    polyline, excluding the region within two film thicknesses of the joint (where the two
    meet by construction).  Negative means the surfaces overlap.
    """
    jets = model.jets(q)
    shell = jets[0][..., 0, :].reshape(-1, 3)[:, [0, 2]]
    film = jets[1][..., 0, :].reshape(-1, 3)[:, [0, 2]]
    h = model.mesh.branches[0].h
    t = model.mesh.branches[1].h
    joint = shell[-1]
    keep = np.linalg.norm(film - joint, axis=1) > 2.0 * (h + t)
    if not np.any(keep):
        return math.inf
    f = film[keep]
    a, b = shell[:-1], shell[1:]
    ab = b - a
    s = np.clip(np.einsum("pk,sk->ps", f, ab) - np.einsum("sk,sk->s", a, ab)[None, :], 0, None)
    s = np.minimum(s / np.einsum("sk,sk->s", ab, ab)[None, :], 1.0)
    closest = a[None] + s[..., None] * ab[None]
    d = np.linalg.norm(f[:, None, :] - closest, axis=-1).min()
    return float(d - 0.5 * (h + t))


def gripper_deflation(design, options: DeflationOptions | None = None, *, out=None,
                      log=None, resume: bool = False) -> dict:
    """Trace the axisymmetric deflation; see the module docstring and
    :func:`_gripper_deflation` for the arguments and the result (BLAS kept to one thread:
    :func:`shellgrip.axisym._jit.single_threaded_blas`)."""
    with single_threaded_blas():
        return _gripper_deflation(design, options, out=out, log=log, resume=resume)


def _gripper_deflation(design, options: DeflationOptions | None = None, *, out=None,
                       log=None, resume: bool = False) -> dict:
    """Trace the axisymmetric deflation; see the module docstring.

    Args:
        design: a :class:`shellgrip.design.GripperDesign`.
        options: :class:`DeflationOptions`.
        out: folder; ``pv_curve.csv`` (:data:`CSV_FIELDS`) is written row by row and
            ``state.npz`` (the last converged state) after every step, so an interrupted
            run keeps its curve and ``resume=True`` continues from the saved state.
        log: callable(str) for progress lines (None: silent).

    Returns:
        dict with arrays ``dVbar``, ``P_Pa``, ``P_norm``, ``equator_dr_m``,
        ``contact_gap_m``, ``contact_force_N``; ``contact`` ({enforced,
        stiffness_Pa_per_m, points, largest_penetration_m}); events
        ``first_bifurcation`` ({dVbar, P_Pa, P_norm, n} or None), ``bifurcations`` (the
        first loss of stability of every harmonic, in the order met, located to the volume
        step), ``first_limit_point`` ({dVbar, P_Pa, P_norm} or None), ``contact_start``
        ({dVbar, P_Pa, dVbar_bracket} or None: the first point with a non-positive gap);
        ``harmonics`` (the wave numbers checked), ``warnings`` (list of str), ``method``
        (``"volume"``, ``"arclength"`` or ``"volume+arclength"``: the fallback was used),
        ``completed``, ``message``, ``mesh``, ``newton`` ({atol, residual_noise}: the
        tolerance used on the scaled residual and the round-off level it was raised
        above), ``V0_m3``,
        ``timings_s``.
    """
    opt = options or DeflationOptions()
    t_start = time.perf_counter()
    path = GripperPath(design, opt)
    t_setup = time.perf_counter()
    n = path.n
    y = np.zeros(n + 1)
    target = 0.0
    rows = []
    step_no = 0
    writer = None
    fh = None
    folder = Path(out) if out is not None else None
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
        csv_path = folder / "pv_curve.csv"
        state_path = folder / "state.npz"
        if resume and state_path.exists() and csv_path.exists():
            st = np.load(state_path)
            if st["y"].shape == y.shape:
                y, target, step_no = st["y"], float(st["target"]), int(st["step"])
                with open(csv_path, newline="") as f:
                    rows = [r for r in csv.DictReader(f) if int(r["step"]) <= step_no]
                rows = [{k: (float(v) if k not in ("unstable_n",) else v) for k, v in r.items()
                         if k in CSV_FIELDS and v not in (None, "")} for r in rows]
        fh = open(csv_path, "w", newline="")
        writer = csv.DictWriter(fh, fieldnames=CSV_FIELDS)
        writer.writeheader()
        for r in rows:
            writer.writerow(r)
        fh.flush()

    def record(y, target, iters, unstable):
        nonlocal step_no
        q, P = path.split(y)
        E = path.model.energy_derivatives(q, hessian=False)[0]
        eq, cz, gap, fc = path.observables(q)
        row = {"step": step_no, "dVbar": -target, "P_Pa": P, "P_norm": P / path.Pscale,
               "strain_energy_J": E, "iterations": iters,
               "unstable_n": " ".join(str(k) for k in unstable), "equator_dr_m": eq,
               "film_centre_dz_m": cz, "contact_gap_m": gap, "contact_force_N": fc}
        rows.append(row)
        if writer is not None:
            writer.writerow(row)
            fh.flush()
            np.savez(folder / "state.npz", y=y, target=target, step=step_no)
        step_no += 1
        return row

    bifurcation = None
    crossings: dict[int, dict] = {}
    message = "reached the end of the stroke"
    completed = False
    t_checks = 0.0
    harmonics = sorted({int(k) for k in (opt.harmonics if opt.harmonics is not None
                                         else default_harmonics(design.hbar))})

    def accept(y_old, t_old, y_new, t_new, iters):
        """Check, record and log a converged point; True when the path should stop."""
        nonlocal bifurcation, t_checks, message
        unstable = []
        pending = [k for k in harmonics if k not in crossings]
        if opt.check_bifurcation and pending:
            tc = time.perf_counter()
            unstable = path.unstable_harmonics(y_new, pending)
            if unstable and bifurcation is None:
                bifurcation = _locate_bifurcation(path, y_old, t_old, y_new, t_new,
                                                  unstable, opt.bisections)
            P_mid = 0.5 * (path.split(y_old)[1] + path.split(y_new)[1])
            for k in unstable:  # later harmonics: located to the step only
                crossings[k] = {"n": k, "dVbar": -0.5 * (t_old + t_new),
                                "P_Pa": P_mid, "P_norm": P_mid / path.Pscale,
                                "dVbar_bracket": [-t_old, -t_new]}
            if bifurcation is not None and bifurcation["n"] in unstable:
                crossings[bifurcation["n"]] = {k: bifurcation[k] for k in (
                    "n", "dVbar", "P_Pa", "P_norm", "dVbar_bracket")}
            t_checks += time.perf_counter() - tc
        row = record(y_new, t_new, iters, unstable)
        if log is not None:
            log(f"step {row['step']:4d}  dVbar = {row['dVbar']:+.4f}  P = {row['P_Pa']:9.3f} Pa"
                f"  P_norm = {row['P_norm']:.4f}  iterations {iters}"
                + (f"  unstable n = {unstable}" if unstable else ""))
        if bifurcation is not None and opt.stop_at_bifurcation:
            message = "stopped at the first bifurcation"
            return True
        return False

    method_used = opt.method
    try:
        if not rows:
            record(y, 0.0, 0, [])
        if opt.method == "arclength":
            completed, message = _trace_arclength(path, opt, y, target, accept, message)
        else:
            completed, message, y_last, t_last = _trace_volume(path, opt, y, target, accept,
                                                               message)
            if (not completed and opt.arclength_fallback
                    and message.startswith("no convergence")):
                # volume control stalls where the path turns or the tangent is nearly
                # singular (thin shells under thick films from the first step); arc length
                # in (q, P) continues from the last converged point
                if log is not None:
                    log(f"volume control: {message.split(' (')[0]}; continuing by arc length")
                method_used = "volume+arclength"
                completed, message = _trace_arclength(path, opt, y_last, t_last, accept,
                                                      "reached the end of the stroke")
    finally:
        if fh is not None:
            fh.close()
    dVbar = np.array([r["dVbar"] for r in rows])
    P = np.array([r["P_Pa"] for r in rows])
    gaps = np.array([r["contact_gap_m"] for r in rows])
    limit = _first_limit_point(dVbar, P, path.Pscale)
    contact = None
    hit = np.nonzero(gaps <= 0)[0]
    if len(hit):
        i = hit[0]
        # the first path point with a non-positive gap; the bracket says how well the path
        # steps locate it
        contact = {"dVbar": float(dVbar[i]), "P_Pa": float(P[i]),
                   "dVbar_bracket": [float(dVbar[max(i - 1, 0)]), float(dVbar[i])]}
    warnings = []
    if (opt.check_bifurcation and bifurcation is not None and len(harmonics) > 1
            and bifurcation["n"] == harmonics[-1]):
        warnings.append(f"the first bifurcation is at the largest wave number checked "
                        f"(n = {harmonics[-1]}); a higher one may come first: check more "
                        "harmonics")
    return {
        "dVbar": dVbar, "P_Pa": P, "P_norm": P / path.Pscale,
        "harmonics": harmonics if opt.check_bifurcation else [], "warnings": warnings,
        "method": method_used,
        "equator_dr_m": np.array([r["equator_dr_m"] for r in rows]),
        "film_centre_dz_m": np.array([r["film_centre_dz_m"] for r in rows]),
        "contact_gap_m": gaps,
        "contact_force_N": np.array([float(r.get("contact_force_N", 0.0)) for r in rows]),
        "contact": {"enforced": bool(opt.contact), "stiffness_Pa_per_m": path.contact.k,
                    "points": path.contact.n_points,
                    "largest_penetration_m": float(max(0.0, -np.min(gaps)))
                    if opt.contact and len(gaps) else None},
        "first_bifurcation": bifurcation, "first_limit_point": limit,
        "bifurcations": [crossings[k] for k in sorted(crossings, key=lambda k: (
            -crossings[k]["dVbar"], k))],
        "contact_start": contact, "completed": completed, "message": message,
        "mesh": {"shell_elements": path.mesh.branches[0].n_elements,
                 "film_elements": path.mesh.branches[1].n_elements,
                 "state_dofs": n, "harmonic_dofs": path.model.harmonic_dofs(2)[2]},
        "newton": {"atol": path.atol, "residual_noise": path.noise},
        "V0_m3": path.V0, "E_Pa": path.E,
        "timings_s": {"setup": t_setup - t_start, "bifurcation_checks": t_checks,
                      "total": time.perf_counter() - t_start},
    }


def _trace_volume(path, opt, y, target, accept, message):
    """Volume control: Newton at prescribed strokes, secant predictor, adaptive steps with
    cut-back.  Returns (completed, message, last converged y, its stroke)."""
    prev_y, prev_target = y.copy(), target
    dv = opt.step
    while target < opt.to - 1e-12:
        dv = min(dv, opt.to - target)
        new_target = target + dv
        # secant predictor from the last two converged points
        if target > prev_target:
            guess = y + (y - prev_y) * (dv / (target - prev_target))
        else:
            guess = y.copy()
        res = path.solve_at(guess, new_target)
        if not res.converged and target > prev_target:
            res = path.solve_at(y.copy(), new_target)  # without the secant predictor
        if not res.converged:
            dv *= 0.5
            if dv < opt.step_min:
                return False, (f"no convergence at dVbar = {-new_target:.5f} "
                               f"(residuals {' '.join(f'{r:.2e}' for r in res.residual_norms)});"
                               " smaller DeflationOptions.step_min or a finer mesh may help"
                               ), y, target
            continue
        stop = accept(y, target, res.x, new_target, res.iterations)
        prev_y, prev_target = y, target
        y, target = res.x, new_target
        if stop:
            return False, "stopped at the first bifurcation", y, target
        dv = min(opt.step_max, dv * (1.5 if res.iterations <= 3 else
                                     (0.6 if res.iterations >= 7 else 1.0)))
    return True, message, y, target


def pressure_arclength(evaluate, q0, P0: float, *, P_scale: float, F_scale: float,
                       x_scale, callback, volume_sense: float = -1.0, ds: float = 0.1,
                       ds_max: float = 0.25, ds_min: float = 1e-5, max_steps: int = 2000,
                       tol: float = 2e-8):
    """Equilibria grad U + P grad V = 0 of a closed shell traced by pseudo-arc-length
    continuation in (q, P) (:func:`shellgrip.solvers.continuation.arc_length`).

    The pressure P (Pa, external, SPEC sign convention) is the load parameter and the
    volume a result, so limit points in P (where pressure control snaps) and turning points
    in V (snap-backs of a volume-controlled path) are both traced.

    Args:
        evaluate: q -> (grad U (n,), K (n, n), V (m^3), grad V (n,), Hess V (n, n)).
        q0, P0: a converged equilibrium (the start).
        P_scale: pressure unit of the load parameter lam = P / P_scale (Pa).
        F_scale: force unit of the residual (N).
        x_scale: (n,) typical magnitudes of the state; the metric is
            ds^2 = |dq / x_scale|^2 + (dP / P_scale)^2.
        callback: f(q, P, iterations) at each converged point (iterations: residual
            evaluations since the previous point); returns True to stop.
        volume_sense: -1 to start in the direction that removes volume (deflation), +1
            to add it (inflation).
        ds, ds_max, ds_min, max_steps, tol: step control and the corrector tolerance on the
            scaled residual.

    Returns:
        the :class:`~shellgrip.solvers.continuation.ArcLengthResult`.
    """
    from shellgrip.solvers.continuation import ArcLengthOptions, arc_length

    calls = [0]

    def F(q, lam):
        calls[0] += 1
        gU, _, _, gV, _ = evaluate(q)
        return (gU + lam * P_scale * gV) / F_scale

    def F_x(q, lam):
        _, K, _, _, HV = evaluate(q)
        return (K + lam * P_scale * HV) / F_scale

    def F_lam(q, lam):
        return P_scale * evaluate(q)[3] / F_scale

    def cb(q, lam, step):
        stop = callback(q, lam * P_scale, calls[0])
        calls[0] = 0
        return stop

    with single_threaded_blas():
        q0 = np.array(q0, dtype=float)
        lam0 = float(P0) / P_scale
        dx = -np.linalg.solve(F_x(q0, lam0), F_lam(q0, lam0))
        direction = 1.0 if volume_sense * (evaluate(q0)[3] @ dx) > 0 else -1.0
        return arc_length(F, F_x, F_lam, q0, lam0, lam_end=math.copysign(1e12, direction),
                          x_scale=x_scale, lam_scale=1.0, direction=direction, callback=cb,
                          options=ArcLengthOptions(ds=ds, ds_min=ds_min, ds_max=ds_max,
                                                   tol=tol, max_steps=max_steps, max_iter=14,
                                                   target_iter=4))


def _trace_arclength(path, opt, y, target, accept, message):
    """The gripper by :func:`pressure_arclength`; the last point is corrected onto
    dVbar = -``to`` by volume control.

    Metric: x_scale = (R for displacements, 1 for stretches and rotations) * sqrt(n_dof)
    (an RMS over the DOFs) and P in units of E hbar^3, steps from 10 ``step`` up to
    10 ``step_max``.  Returns (completed, message)."""
    n = path.n

    def evaluate(q):
        _, gU, K, V, gV, HV = path._eval(q)
        return gU, K, V, gV, HV

    def stroke(q):
        return -(path._eval(q)[3] - path.Vref) / path.V0

    state = {"y": y.copy(), "t": target, "done": False, "fail": None}

    def callback(q, P, iterations):
        t_new = stroke(q)
        y_new = np.append(q, P)
        if t_new >= opt.to - 1e-12:
            # overshoot: correct onto the end of the stroke from the secant guess
            w = (opt.to - state["t"]) / (t_new - state["t"])
            res = path.solve_at(state["y"] + w * (y_new - state["y"]), opt.to)
            if not res.converged:
                state["fail"] = ("arc length: no convergence of the final volume-controlled "
                                 f"point at dVbar = {-opt.to:.5f}")
                return True
            y_new, t_new = res.x, opt.to
            state["done"] = True
        stop = accept(state["y"], state["t"], y_new, t_new, iterations)
        state["y"], state["t"] = y_new, t_new
        return stop or state["done"]

    ds = 10.0 * opt.step
    res = pressure_arclength(evaluate, y[:n], float(y[n]), P_scale=path.Pscale,
                             F_scale=path.Fscale,
                             x_scale=path.model.state_scale(path.design.R) * math.sqrt(n),
                             callback=callback, volume_sense=-1.0, ds=ds,
                             ds_max=10.0 * opt.step_max, ds_min=ds * 1e-4,
                             max_steps=opt.max_steps, tol=path.atol)
    if state["fail"]:
        return False, state["fail"]
    if state["done"]:
        return True, message
    if res.message == "stopped by callback":
        return False, "stopped at the first bifurcation"
    return False, f"arc length stopped: {res.message}"


def _locate_bifurcation(path, y_a, t_a, y_b, t_b, unstable, bisections):
    """Bisect the volume between a stable (a) and an unstable (b) point."""
    ns = sorted(unstable)
    for _ in range(bisections):
        tm = 0.5 * (t_a + t_b)
        guess = y_a + (y_b - y_a) * ((tm - t_a) / (t_b - t_a))
        res = path.solve_at(guess, tm)
        if not res.converged:
            break
        bad = path.unstable_harmonics(res.x, ns)
        if bad:
            y_b, t_b, ns = res.x, tm, bad
        else:
            y_a, t_a = res.x, tm
    Pa, Pb = path.split(y_a)[1], path.split(y_b)[1]
    P = 0.5 * (Pa + Pb)
    return {"dVbar": -0.5 * (t_a + t_b), "P_Pa": P, "P_norm": P / path.Pscale, "n": ns[0],
            "unstable_n": ns, "dVbar_bracket": [-t_a, -t_b]}


def _first_limit_point(dVbar, P, Pscale):
    """First local maximum of P along the path (parabola through three points)."""
    for i in range(1, len(P) - 1):
        if P[i] > P[i - 1] and P[i] >= P[i + 1] and P[i] > 0:
            x = -dVbar[i - 1: i + 2]
            c = np.polyfit(x, P[i - 1: i + 2], 2)
            if c[0] < 0:
                xm = -c[1] / (2 * c[0])
                pm = float(np.polyval(c, xm))
            else:
                xm, pm = x[1], float(P[i])
            return {"dVbar": float(-xm), "P_Pa": pm, "P_norm": pm / Pscale}
    return None


def closed_shell_evaluator(model: AxisymModel):
    """q -> (grad U, K, V, grad V, Hess V) of a closed shell of revolution, cached for the
    last state (a Newton iteration's residual and tangent share one evaluation); the
    ``evaluate`` of :func:`pressure_arclength` and of :func:`volume_controlled_path`."""
    cache: dict = {}

    def evaluate(q):
        key = q.tobytes()
        if cache.get("key") != key:
            _, gU, K = model.energy_derivatives(q)
            V, gV, HV = model.volume_derivatives(q)
            cache.update(key=key, val=(gU, K, V, gV, HV))
        return cache["val"]

    return evaluate


def volume_controlled_path(model: AxisymModel, dV_targets, *, V0: float, P_scale: float,
                           max_cuts: int = 8) -> dict:
    """Equilibria of a closed shell of revolution at prescribed volume changes.

    Generic volume control (used for the balloon of VERIFICATION.md #4): unknowns (q, P),
    equations grad U + P grad V = 0, V(q) - V(0) = dV, with P the external pressure (Pa,
    negative when inflating).  Targets are visited in order with a secant predictor; a
    failed step is cut in halves up to ``max_cuts`` times.

    Args:
        model: a closed shell (e.g. :func:`shellgrip.axisym.mesh.balloon_mesh`).
        dV_targets: (m,) volume changes (m^3).
        V0: volume scale (m^3) of the constraint residual.
        P_scale: pressure scale (Pa) of the force residual.

    Returns:
        dict with ``P_Pa`` (m,), ``states`` (m, n_dof) and ``iterations`` (m,).
    """
    n = model.n_dof
    Fs = P_scale * V0 ** (2.0 / 3.0)
    Vref = model.volume_derivatives(np.zeros(n))[0]
    ev = closed_shell_evaluator(model)

    def solve(guess, dV):
        def res(y):
            gU, _, V, gV, _ = ev(y[:n])
            return np.append((gU + y[n] * gV) / Fs, (V - Vref - dV) / V0)

        def tan(y):
            _, K, _, gV, HV = ev(y[:n])
            return bordered_matrix((K + y[n] * HV) / Fs, gV / Fs, gV / V0, 0.0)

        return newton(res, tan, guess, options=NewtonOptions(rtol=0.0, atol=1e-9, max_iter=16))

    y = np.zeros(n + 1)
    prev_y, prev_dv, dv_now = y.copy(), 0.0, 0.0
    P, states, iters = [], [], []
    for target in np.asarray(dV_targets, dtype=float):
        sub = [target]
        cuts = 0
        while sub:
            goal = sub[0]
            if dv_now != prev_dv:
                guess = y + (y - prev_y) * ((goal - dv_now) / (dv_now - prev_dv))
            else:
                guess = y.copy()
            r = solve(guess, goal)
            if not r.converged:
                r = solve(y.copy(), goal)
            if not r.converged:
                cuts += 1
                if cuts > max_cuts:
                    raise RuntimeError(f"volume control: no convergence at dV = {goal:.4g} m^3 "
                                       f"(residuals {r.residual_norms})")
                sub.insert(0, 0.5 * (dv_now + goal))
                continue
            prev_y, prev_dv = y, dv_now
            y, dv_now = r.x, goal
            sub.pop(0)
        P.append(y[n])
        states.append(y[:n].copy())
        iters.append(r.iterations)
    return {"P_Pa": np.array(P), "states": np.array(states), "iterations": np.array(iters)}
