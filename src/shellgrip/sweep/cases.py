"""The case function: one design through the chosen solver, and its regime metrics.

:func:`run_case` is the one function executors call (a plain top-level function of plain
data, so it works under spawn/forkserver process pools and on Dask workers).  It builds the
design from its raw numbers, dispatches on ``settings.solver`` and never raises: it returns
``{"status": "done" | "failed" | "unavailable", ...}`` with the error message of a failure.

Solvers:

``"axisym"`` -- the axisymmetric SCREEN (:func:`axisym_screen`, on the axisymmetric
volume-controlled path of :func:`shellgrip.analysis.deflate.deflate`).  The axisymmetric path
cannot follow a shell after it leaves axisymmetry, so it cannot compute M_CF nor see the
post-buckling drop of a non-axisymmetric snap.  The screen therefore classifies from what
the axisymmetric analysis does show, and says how sure it is; it is not the 3D
classification of SPEC section 5.

``"shell"`` -- the 3D deflation (issue 5), classified by M_DC and M_CF
(:mod:`shellgrip.analysis.regimes`).  If this installation has no 3D deflation the case is
recorded ``unavailable`` with the reason; nothing is made up in its place.

``"package.module:function"`` -- a custom case function ``f(design, settings) -> dict``
with keys ``metrics`` (see :data:`shellgrip.sweep.store.METRIC_COLUMNS`), ``curve``
({column: sequence}) and ``details`` (JSON-able dict).
"""

from __future__ import annotations

import importlib
import os
import socket
import time
import traceback

import numpy as np

from shellgrip.sweep.definition import SweepSettings, design_from_spec


class SolverUnavailable(RuntimeError):
    """The solver a case names does not exist in this installation."""


class CaseStopped(RuntimeError):
    """The solver stopped before it could classify the design, for a reason that a rerun
    would meet again (a deterministic solver stop, not a crash): the case is recorded as
    failed at once, without the executor's retry, with ``details`` (what the run computed
    up to the stop) kept in its row."""

    def __init__(self, message: str, details: dict | None = None):
        super().__init__(message)
        self.details = details or {}


def run_case(payload: dict) -> dict:
    """Run one case from :meth:`shellgrip.sweep.definition.Case.payload` data.

    Returns:
        {"key", "status", "metrics", "curve", "details", "error", "elapsed_s", "worker"};
        ``elapsed_s`` is the compute time in the worker (s).
    """
    t0 = time.perf_counter()
    worker = f"{socket.gethostname()}:{os.getpid()}"
    out = {"key": payload["key"], "worker": worker}
    try:
        settings = SweepSettings.from_dict(payload["settings"])
        design = design_from_spec(payload["design"])
        res = case_function(settings.solver)(design, settings)
        out.update(status="done", metrics=res.get("metrics", {}), curve=res.get("curve"),
                   details=res.get("details", {}), error=None)
    except SolverUnavailable as exc:
        out.update(status="unavailable", error=str(exc))
    except CaseStopped as exc:  # deterministic: a retry would stop at the same place
        out.update(status="failed", error=f"{type(exc).__name__}: {exc}",
                   details=exc.details, retry=False)
    except Exception as exc:  # recorded with its message; the sweep goes on
        out.update(status="failed", error=f"{type(exc).__name__}: {exc}",
                   details={"traceback": traceback.format_exc(limit=8)})
    out["elapsed_s"] = time.perf_counter() - t0
    return out


def case_function(solver: str):
    """The callable ``f(design, settings) -> dict`` for a solver name."""
    if solver == "axisym":
        return axisym_screen
    if solver == "shell":
        return shell_case
    mod, _, name = solver.partition(":")
    try:
        return getattr(importlib.import_module(mod), name)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"custom case function {solver!r} cannot be imported: {exc}") from None


def screen_harmonics(hbar: float) -> tuple:
    """Harmonics the screen checks for bifurcation: the two-lobe mode n = 2 and up to
    :func:`shellgrip.axisym.deflation.default_harmonics` (more for thin shells).  n = 1 is
    not one of SPEC's regime signatures; ``options={"harmonics": [1, ...]}`` adds it."""
    from shellgrip.axisym.deflation import default_harmonics

    return tuple(n for n in default_harmonics(hbar) if n >= 2)


def axisym_screen(design, settings: SweepSettings, joint_moment: bool = False) -> dict:
    """Screen one design with the axisymmetric deflation (an approximation of the regime).

    Runs :func:`shellgrip.analysis.deflate.deflate` with ``solver="axisym"`` (volume
    control, harmonic stability checks at every converged point) up to the first
    non-axisymmetric bifurcation or the end of the stroke, and applies
    :func:`shellgrip.sweep.screen.screen_regime`.  The stored curve ends at the bifurcation:
    beyond it the axisymmetric path is no longer the gripper's.  ``settings.mesh`` is the
    number of shell meridian elements (None: the solver's defaults); ``settings.options``
    may set ``harmonics`` (default n = 2..12), ``film_elements`` (default: the solver's)
    and ``step`` (first volume step).

    A run that fails to converge before the screen could decide (no bifurcation and no
    drop yet) raises with the solver's message; one that fails after a bifurcation was
    found still gives the screen (the path beyond is not used).

    ``joint_moment`` (False for every sweep case): the harmonic checks without the joint's
    second-order term, the onsets the screen's rules (screen-9) were fitted to
    (docs/axisym.md, session 24); True gives the corrected checks, which
    ``benchmarks/screen_joint.py`` measures the present rules on.
    """
    try:
        from shellgrip.analysis.deflate import deflate
        from shellgrip.axisym.mesh import GRIPPER_FILM_ELEMENTS
    except ImportError as exc:
        raise SolverUnavailable(f"the axisymmetric deflation is not available ({exc})") \
            from None
    from shellgrip.sweep.screen import film_clamp_ratio, screen_deflation

    opts = dict(settings.options)
    harmonics = tuple(int(n) for n in opts.pop("harmonics", screen_harmonics(design.hbar)))
    film = int(opts.pop("film_elements", GRIPPER_FILM_ELEMENTS))
    unknown = sorted(set(opts) - {"step"})
    if unknown:
        raise ValueError(f"unknown axisym screen option(s) {unknown}; known: harmonics, "
                         f"film_elements, step")
    mesh = (settings.mesh, film) if settings.mesh is not None else None
    res = deflate(design, solver="axisym", to=settings.to, harmonics=harmonics,
                  stop_at_bifurcation=True, mesh=mesh, joint_moment=joint_moment, **opts)
    bif, lim = res.first_bifurcation, res.first_limit_point
    v, p = np.asarray(res.dVbar), np.asarray(res.P_Pa)
    scr = screen_deflation(v, p, bif, lim, design, settings)
    if not res.completed and bif is None and scr.regime != 1:
        raise CaseStopped(f"axisymmetric deflation stopped at dVbar = {v[-1]:.4f} before the "
                          f"screen could decide: {res.message}",
                          {"message": res.message, "dVbar_end": float(v[-1]),
                           "mesh": res.mesh})
    details = {
        "screen": True, "reason": scr.reason, "certainty_terms": scr.terms,
        "clamp_ratio": film_clamp_ratio(design),
        "first_bifurcation": bif, "first_limit_point": lim,
        "contact_start": res.contact_start, "completed": res.completed,
        "message": res.message, "harmonics": list(harmonics), "mesh": res.mesh,
        "timings_s": res.timings_s,
        "note": "axisymmetric screen: M_CF not computed, post-buckling not followed",
    }
    return {"metrics": scr.metrics(),
            "curve": {"dVbar": v.tolist(), "P_Pa": p.tolist(),
                      "P_norm": np.asarray(res.P_norm).tolist()},
            "details": details}


def shell_available() -> tuple[bool, str]:
    """Whether this installation has the 3D deflation, and why not if it has none.

    The 3D path is :func:`shellgrip.analysis.deflate3d.deflate3d` (issue 5).
    """
    try:
        from shellgrip.analysis.deflate3d import Deflate3DOptions, deflate3d  # noqa: F401
        from shellgrip.shell.gripper import GripperMesh  # noqa: F401
    except ImportError as exc:
        return False, f"shellgrip.analysis.deflate3d cannot be imported ({exc})"
    return True, ""


#: sweep method names -> deflate3d method names
_METHODS_3D = {"dynamic": "dynamic", "arclength": "static", "static": "static"}


def shell_case(design, settings: SweepSettings) -> dict:
    """3D deflation of one design, classified by M_DC and M_CF (SPEC section 5).

    Runs :func:`shellgrip.analysis.deflate3d.deflate3d` with the sweep's stroke, method,
    imperfection, dVbar step and thresholds; ``settings.mesh`` is the number of equator
    nodes (``GripperMesh.from_level``; None: the solver's default mesh) and
    ``settings.options`` are further ``Deflate3DOptions`` fields -- except that options
    naming no ``cf_at`` read M_CF at the end of the stroke (``cf_at="end"``), as every
    sweep case did before "max" became ``Deflate3DOptions``' default (session 22), so a
    stored row's key keeps its meaning; the sweep CLI writes ``cf_at = "max"`` into the
    options of the cases it makes unless told ``--cf-at end``.  A run that stops before
    the end of the stroke raises :class:`CaseStopped` (its metrics would describe a partial
    stroke; they are kept in the row's details as ``partial``) -- unless deflate3d
    classified it anyway (stopped in a snap: destructive, ``onset_method`` "snap_unresolved";
    or stopped with its cavity closed, the film on the shell: classified on the stroke up
    to there, ``details.cavity_closed``; ``details.stopped`` says where).  Raises
    SolverUnavailable when this installation has no 3D deflation: no 3D result is ever
    made up.
    """
    ok, reason = shell_available()
    if not ok:
        raise SolverUnavailable(f"3D deflation (solver='shell') is not available: {reason}")
    from shellgrip.analysis.deflate3d import Deflate3DOptions, deflate3d
    from shellgrip.analysis.regimes import classification_margin
    from shellgrip.shell.gripper import GripperMesh

    mesh = GripperMesh.from_level(settings.mesh) if settings.mesh is not None else GripperMesh()
    opts = Deflate3DOptions(to=settings.to, method=_METHODS_3D[settings.method], mesh=mesh,
                            imperfection=settings.imperfection, dv_step=settings.dv_step,
                            dc_threshold=settings.dc_threshold,
                            cf_threshold=settings.cf_threshold,
                            **{"cf_at": "end", **settings.options})
    res = deflate3d(design, opts, out=None, progress=False)
    summary = res.summary()
    summary.pop("files", None)
    summary.pop("curve_csv", None)
    # a run that stopped is classified only where deflate3d classifies it (a snap it
    # stopped in: destructive, onset method "snap_unresolved"); else it is no result
    if res.regime not in (1, 2, 3):
        raise CaseStopped(f"3D deflation stopped at dVbar = {summary['dVbar_end']:.4f} "
                          f"before the end of the stroke: {res.stopped or res.regime_name}",
                          {"partial": summary})
    margin = classification_margin(res.M_DC, res.M_CF_classifying, settings.dc_threshold,
                                   settings.cf_threshold)
    return {
        "metrics": {"regime": int(res.regime), "regime_name": res.regime_name,
                    "M_DC": float(res.M_DC), "M_CF": float(res.M_CF),
                    "onset_dVbar": float(res.onset.dVbar), "onset_P_Pa": float(res.onset.P),
                    "onset_method": res.onset.method, "certainty": float(margin),
                    "uncertain": int(margin < settings.uncertain_margin)},
        "curve": {"dVbar": res.dVbar.tolist(), "P_Pa": res.P.tolist(),
                  "P_norm": (res.P / (design.shell.E * design.hbar**3)).tolist()},
        "details": summary,
    }
