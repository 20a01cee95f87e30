"""Rehearse a grasp trial without hardware: reference run, then a trial with an object.

Both runs go through the real PHD Ultra and sensor drivers to the simulators on local TCP
sockets; the digital twin (Boyle gas + an ILLUSTRATIVE cavity P-V curve, not a solver
result) couples them.  Prints the key points found live next to the twin's ground truth.

    python examples/rig_simulated_trial.py [OUT_DIR]
"""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

from shellgrip.rig.config import TEMPLATE, parse_config
from shellgrip.rig.runner import run_trial


def trial_config(folder: Path, out: str, reference: str | None = None, volume: str = "22mL",
                 speedup: float = 8.0):
    data = tomllib.loads(TEMPLATE)          # the same file `shellgrip rig template` prints
    data["trial"].update(out=out, live_plot_s="0s")
    if reference:
        data["trial"]["reference_trial"] = reference
    data["step"][0]["volume"] = data["step"][2]["volume"] = volume
    data["step"][1]["duration"] = "2s"
    data["simulate"]["speedup"] = speedup
    return parse_config(data, "rig_simulated_trial", folder)


def main(out_dir="rig-rehearsal", volume: str = "22mL", speedup: float = 8.0) -> dict:
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    ref = run_trial(trial_config(folder, "reference.csv", None, volume, speedup),
                    simulate=True, reference=True, log=lambda s: None)
    res = run_trial(trial_config(folder, "trial.csv", "reference.csv", volume, speedup),
                    simulate=True, log=print)
    truth = {e["kind"]: e for e in res.ground_truth["events"]}
    found: dict = {}
    for e in res.events:
        found.setdefault(e["kind"], e)
    print(f"\nreference: {ref.n_samples} samples, trial: {res.n_samples} samples")
    print(f"{'key point':<10} {'detected t (s)':>15} {'truth t (s)':>12} {'dV (mL)':>8}")
    for k, e in truth.items():
        f = found.get(k)
        print(f"{k:<10} {f['t_s'] if f else float('nan'):>15.2f} {e['t_s']:>12.2f} "
              f"{e['dV_mL']:>8.2f}")
    return {"found": found, "truth": truth, "n_samples": res.n_samples}


if __name__ == "__main__":
    main(*sys.argv[1:2])
