"""``shellgrip demo``: the main job on built-in defaults.

Each step takes the output folder and returns a JSON-able summary (with the files it
wrote).  Steps run in order; a step that fails is reported and the others still run, so a
partial demo still leaves its figures on disk.
"""

from __future__ import annotations

import json
import time
import traceback
from collections.abc import Callable
from pathlib import Path

import numpy as np


def step_theory(out: Path) -> dict:
    """Closed-form buckling table and figure for the default design (SPEC section 2)."""
    from shellgrip import GripperDesign, theory
    from shellgrip.cli.theory import plot_theory, theory_table

    d = GripperDesign()
    E, nu = d.shell.E, d.shell.nu
    rows = theory_table(np.array([0.01, 0.02, 0.052, 0.1]), np.array([45.0, 90.0, 135.0]), E, nu)
    png = out / "theory_ring_analogy.png"
    plot_theory(rows, png, E, nu)
    pc = float(theory.dome_ring_analogy_pressure(E, nu, d.hbar, d.theta))
    return {"P_c_ring_analogy_Pa": pc, "P_norm": pc / (E * d.hbar**3), "files": [str(png)]}


def step_coating(out: Path) -> dict:
    """Coating plan for the default shell thickness (SPEC section 6)."""
    from shellgrip import GripperDesign
    from shellgrip.coating import CoatingPlanError, plan_coating
    from shellgrip.plots import new_figure, save

    d = GripperDesign()
    note = None
    try:
        plan = plan_coating(d.h, d.R)
    except CoatingPlanError as exc:  # the nominal 300 +- 60 s window cannot reach h exactly
        note = str(exc)
        plan = plan_coating(d.h, d.R, tau_window=(120.0, 480.0))
    fig, ax = new_figure()
    ax.plot(np.degrees(plan.phi), plan.thickness * 1e3)
    ax.axhline(d.h * 1e3, color="k", ls=":", label="target (equator)")
    ax.set_xlabel("zenith angle phi (deg)")
    ax.set_ylabel("thickness (mm)")
    ax.set_title(f"{plan.n_layers} layers, tau_w = {plan.tau_w:.0f} s")
    ax.legend()
    png = out / "coating_plan.png"
    save(fig, png)
    return {"n_layers": plan.n_layers, "tau_w_s": plan.tau_w, "nominal_window_note": note,
            "equator_thickness_m": plan.equator_thickness, "files": [str(png)]}


def step_compressibility(out: Path) -> dict:
    """Boyle correction: deflations from 50/100/150 mL syringes collapse (SPEC section 7).

    The cavity's pressure-volume law here is a smooth illustrative curve, not a solver
    result.
    """
    from shellgrip.plots import new_figure, save
    from shellgrip.rig.compressibility import cavity_volume_change, system_pressure

    V_cav, V_tube = 3.27e-5, 5e-6

    def cavity_law(dv):  # illustrative P(dV) with a stiffening film: Pa
        x = dv / V_cav
        return 600.0 * x + 2500.0 * x**3

    fig, (a1, a2) = new_figure(1, 2, figsize=(10, 4))
    spread = []
    for v_syr in (50e-6, 100e-6, 150e-6):
        V0 = v_syr + V_tube + V_cav
        strokes = np.linspace(0, 25e-6, 60)
        sol = [system_pressure(s, cavity_law, V0, bracket=(0.0, s + 1e-12)) for s in strokes]
        p = np.array([q for _, q in sol])
        dvc = cavity_volume_change(strokes, p, V0)
        a1.plot(strokes * 1e6, p, label=f"syringe {v_syr * 1e6:.0f} mL")
        a2.plot(dvc * 1e6, p, label=f"syringe {v_syr * 1e6:.0f} mL")
        spread.append(float(np.max(np.abs(p - cavity_law(dvc)))))
    for a, x in ((a1, "syringe volume withdrawn (mL)"), (a2, "cavity volume change (mL)")):
        a.set_xlabel(x)
        a.set_ylabel("suction (Pa)")
        a.legend(fontsize=8)
    a1.set_title("raw")
    a2.set_title("after the Boyle correction")
    png = out / "compressibility.png"
    save(fig, png)
    # after correction every curve lies on the cavity's own law, whatever the syringe
    return {"max_deviation_after_correction_Pa": max(spread), "files": [str(png)]}


def step_payload(out: Path) -> dict:
    """Payload-to-weight from SYNTHETIC load-cell trials the package generates."""
    from shellgrip.payload import (
        payload_to_weight,
        plot_payload,
        read_force_trial,
        synthetic_pullout_trials,
        write_force_csv,
    )

    folder = out / "payload_trials"
    folder.mkdir(exist_ok=True)
    mass = 9.6e-3
    data, _ = synthetic_pullout_trials(10, mass=mass, seed=1)
    paths = []
    for i, (t, f) in enumerate(data):
        p = folder / f"trial_{i:02d}.csv"
        write_force_csv(p, t, f)
        paths.append(p)
    trials = [read_force_trial(p) for p in paths]
    res = payload_to_weight(trials, mass)
    png = out / "payload.png"
    plot_payload(trials, mass, png)
    return {"payload_to_weight_mean": res.mean, "payload_to_weight_std": res.std,
            "synthetic": True, "files": [str(png), str(folder)]}


def step_sensing(out: Path) -> dict:
    """Key-point detection on a SYNTHETIC grasp trial, annotated plot (SPEC section 8)."""
    from shellgrip.sensing.demo import demo_step

    return demo_step(out)


def step_rig(out: Path) -> dict:
    """Simulated grasp trial through the device simulators and drivers (real sockets)."""
    from shellgrip.rig.demo import demo_step

    return demo_step(out)


def step_shell_mode(out: Path) -> dict:
    """First free-dome buckling mode in 3D (SPEC section 3), coarse shell mesh."""
    from shellgrip.shell.demo import demo_step

    return demo_step(out)


def step_deflate3d(out: Path) -> dict:
    """Default gripper deflated in 3D on a coarse (stated) mesh: P-V curve, deformed shape."""
    from shellgrip.analysis.deflate3d import demo_step

    return demo_step(out)


def step_axisym_dome(out: Path) -> dict:
    """Free-dome curves from the axisymmetric solver (SPEC section 2, small grid)."""
    from shellgrip.axisym.demo import demo_step

    return demo_step(out)


def step_sweep(out: Path) -> dict:
    """A small design-space sweep (axisymmetric screen) and its regime map (SPEC section 5)."""
    from shellgrip.sweep.demo import demo_step

    return demo_step(out)


#: (name, function) in run order; later capabilities append their steps here
STEPS: list[tuple[str, Callable[[Path], dict]]] = [
    ("theory", step_theory),
    ("coating", step_coating),
    ("compressibility", step_compressibility),
    ("payload", step_payload),
    ("rig", step_rig),
    ("sensing", step_sensing),
    ("shell_mode", step_shell_mode),
    ("axisym_dome", step_axisym_dome),
    ("deflate3d", step_deflate3d),
    ("sweep", step_sweep),
]


def run_demo(out_dir="shellgrip-demo", only: list[str] | None = None, log=print) -> dict:
    """Run every demo step, write ``summary.json`` into ``out_dir`` and return it."""
    from shellgrip.jsonable import to_jsonable

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary: dict = {"out_dir": str(out.resolve()), "steps": {}}
    t_all = time.perf_counter()
    for name, func in STEPS:
        if only and name not in only:
            continue
        t0 = time.perf_counter()
        log(f"[demo] {name} ...")
        try:
            res = func(out)
            res["status"] = "ok"
        except Exception as exc:  # keep going: the other steps' results still matter
            res = {"status": "failed", "error": f"{type(exc).__name__}: {exc}",
                   "traceback": traceback.format_exc(limit=5)}
            log(f"[demo] {name} FAILED: {exc}")
        res["elapsed_s"] = round(time.perf_counter() - t0, 3)
        summary["steps"][name] = res
        log(f"[demo] {name} done in {res['elapsed_s']:.1f} s")
    summary["elapsed_s"] = round(time.perf_counter() - t_all, 3)
    summary["ok"] = all(s["status"] == "ok" for s in summary["steps"].values())

    summary = to_jsonable(summary)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary
