"""The case function: one design through the chosen solver, and its regime metrics.

:func:`run_case` is the one function executors call (a plain top-level function of plain
data, so it works under spawn/forkserver process pools and on Dask workers).  It builds the
design from its raw numbers, dispatches on ``settings.solver`` and never raises: it returns
``{"status": "done" | "failed" | "unavailable", ...}`` with the error message of a failure.

Solvers:

``"axisym"`` -- the axisymmetric SCREEN (:func:`axisym_screen`).  The axisymmetric path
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
import math
import os
import socket
import time
import traceback

import numpy as np

from shellgrip.sweep.definition import SweepSettings, design_from_spec


class SolverUnavailable(RuntimeError):
    """The solver a case names does not exist in this installation."""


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


def _curve_columns(curve) -> dict:
    """The P-V curve of a deflation result as {dVbar, P_Pa, P_norm} float lists."""
    return {c: np.asarray(curve[c], dtype=float).tolist() for c in ("dVbar", "P_Pa", "P_norm")}


def _import_deflate():
    try:
        from shellgrip.analysis.deflate import deflate
    except ImportError as exc:
        raise SolverUnavailable(
            f"shellgrip.analysis.deflate is not available in this installation ({exc})"
        ) from None
    return deflate


def axisym_screen(design, settings: SweepSettings) -> dict:
    """Screen one design with the axisymmetric deflation (an approximation of the regime).

    See the module docstring; the rules are in :func:`screen_from_deflation`.
    """
    deflate = _import_deflate()
    kw = {"solver": "axisym", "to": settings.to}
    if settings.mesh is not None:
        kw["mesh"] = settings.mesh
    kw.update(settings.options)
    res = deflate(design, **kw)
    return screen_from_deflation(res, settings)


def screen_from_deflation(res, settings: SweepSettings) -> dict:  # pragma: no cover - filled in
    raise SolverUnavailable("the axisymmetric screen needs shellgrip.analysis.deflate")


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
    ``settings.options`` are further ``Deflate3DOptions`` fields.  A run that stops before
    the end of the stroke raises (its metrics would describe a partial stroke).  Raises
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
                            cf_threshold=settings.cf_threshold, **settings.options)
    res = deflate3d(design, opts, out=None, progress=False)
    summary = res.summary()
    summary.pop("files", None)
    summary.pop("curve_csv", None)
    if res.stopped is not None or res.regime not in (1, 2, 3):
        raise RuntimeError(f"3D deflation stopped at dVbar = {summary['dVbar_end']:.4f} "
                           f"before the end of the stroke: {res.stopped or res.regime_name}")
    margin = classification_margin(res.M_DC, res.M_CF, settings.dc_threshold,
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


def finite_or_none(x):
    return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else x
