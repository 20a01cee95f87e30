"""The rig's demo step: a simulated grasp trial through the simulators and the drivers.

A reference run (no object) and a grasp trial (a 15 mm sphere under the gripper) are run
with :func:`shellgrip.rig.runner.run_trial` against the PHD Ultra and sensor simulators on
real TCP sockets, coupled by the digital twin, with the clock accelerated 8 times.  The
cavity P-V curve is the ILLUSTRATIVE curve of
:func:`shellgrip.rig.twin.illustrative_buckling_curve` (not a solver result; the summary's
``pv_source`` says so).  The trial CSV, its sidecar and an annotated P-V plot (reference,
samples by phase, detected key points filled, ground truth open) are written to
``out/rig/``.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from shellgrip.rig.config import TEMPLATE, parse_config
from shellgrip.rig.runner import run_trial

DEMO_SPEEDUP = 8.0


def _demo_config(folder: Path, out: str, reference_trial: str | None):
    data = tomllib.loads(TEMPLATE)
    data["trial"]["out"] = out
    data["trial"]["name"] = "demo grasp trial (simulated)" if reference_trial else \
        "demo reference (simulated)"
    data["trial"]["live_plot_s"] = "0s"
    if reference_trial:
        data["trial"]["reference_trial"] = reference_trial
    data["step"][0]["volume"] = data["step"][2]["volume"] = "22mL"
    data["step"][1]["duration"] = "3s"
    data["simulate"]["speedup"] = DEMO_SPEEDUP
    data["arm"]["kind"] = "simulated"
    return parse_config(data, "shellgrip.rig.demo", folder)


def demo_step(out: Path) -> dict:
    """Run the simulated reference + grasp trial; return key numbers and the files."""
    from shellgrip.rig.liveplot import LivePlot
    from shellgrip.sensing.trial import read_trial

    folder = Path(out) / "rig"
    folder.mkdir(parents=True, exist_ok=True)

    def quiet(line: str) -> None:
        pass

    ref = run_trial(_demo_config(folder, "reference.csv", None), simulate=True,
                    reference=True, log=quiet)
    if ref.aborted:
        raise RuntimeError(f"the simulated reference run stopped: {ref.aborted}")
    res = run_trial(_demo_config(folder, "grasp_trial.csv", "reference.csv"), simulate=True,
                    log=quiet)
    if res.aborted:
        raise RuntimeError(f"the simulated grasp trial stopped: {res.aborted}")
    truth = {e["kind"]: e for e in res.ground_truth["events"]}
    found: dict = {}
    for e in res.events:
        found.setdefault(e["kind"], e)
    errors = {}
    for k in ("contact", "buckling", "release"):
        if k in truth and k in found:
            errors[k] = {"dt_s": found[k]["t_s"] - truth[k]["t_s"],
                         "ddV_mL": found[k]["dV_mL"] - truth[k]["dV_mL"]}
    # the annotated figure
    tr = read_trial(res.path)
    rt = read_trial(ref.path)
    plot = LivePlot(folder / "grasp_trial_pv.png", 0.0,
                    title="simulated grasp trial (illustrative P-V curve, digital twin)",
                    reference=(rt.dV, rt.p))
    for dv, p, ph in zip(tr.dV, tr.p, tr.phase, strict=True):
        plot.add(dv, p, str(ph))
    for e in found.values():
        plot.add_event(e)
    plot.truth = list(truth.values())
    png = plot.render()
    files = [res.path, str(Path(res.path).with_suffix(".json")), ref.path, str(png)]
    return {"n_samples": res.n_samples, "reference_samples": ref.n_samples,
            "speedup": DEMO_SPEEDUP, "trial_duration_s": res.duration_s,
            "detected": {k: {"t_s": v["t_s"], "dV_mL": v.get("dV_mL")}
                         for k, v in found.items()},
            "ground_truth": {k: {"t_s": v["t_s"], "dV_mL": v["dV_mL"]}
                             for k, v in truth.items()},
            "detection_errors": errors, "pv_source": res.ground_truth["pv_source"],
            "sensor_stats": res.sensor_stats, "files": files}
