"""``shellgrip detect``: key points of a recorded trial, evaluation, synthetic trials.

* ``shellgrip detect TRIAL.csv --reference REF.csv [--plot FILE.png] [--json]``
  (the same as ``shellgrip detect trial TRIAL.csv ...``);
* ``shellgrip detect evaluate [--trials N] [--json]``: scores on SYNTHETIC trials;
* ``shellgrip detect synth OUT_DIR``: write a SYNTHETIC trial and reference to try it on.
"""

from __future__ import annotations

import typer
from typer.core import TyperGroup

from shellgrip.cli.common import clean_errors, echo, emit_json, quantity


class _DetectGroup(TyperGroup):
    """A group whose first argument may be a trial file instead of a subcommand."""

    def parse_args(self, ctx, args):
        if args and not args[0].startswith("-") and args[0] not in self.commands:
            args = ["trial", *args]
        return super().parse_args(ctx, args)


def _fmt_event(name, ev) -> str:
    if ev is None:
        return f"  {name:9s} not found"
    return (f"  {name:9s} sample {ev['index']:6d}  t = {ev['t_s']:8.3f} s  "
            f"dV = {ev['dV_mL']:7.3f} mL  P = {ev['p_Pa']:8.1f} Pa")


def register(app: typer.Typer) -> None:
    detect_app = typer.Typer(
        cls=_DetectGroup, no_args_is_help=True,
        help="Contact, buckling, release and passages from the P-V stream (SPEC section 8). "
             "Usage: shellgrip detect TRIAL.csv --reference REF.csv [--plot F.png] [--json]; "
             "shellgrip detect evaluate; shellgrip detect synth OUT_DIR.")
    app.add_typer(detect_app, name="detect")

    @detect_app.command("trial")
    @clean_errors
    def detect_trial(
        trial: str = typer.Argument(..., help="trial CSV (t_s, dV_mL, p_Pa, phase)."),
        reference: str = typer.Option(..., "--reference", "-r",
                                      help="reference trial CSV of the empty gripper."),
        plot: str = typer.Option(None, help="write the annotated figure to this PNG."),
        contact_threshold: float = typer.Option(0.03, help="D_contact threshold."),
        release_threshold: float = typer.Option(0.03, help="D_release threshold."),
        window: int = typer.Option(30, help="centred window, samples."),
        penalty: float = typer.Option(None, help="buckling change penalty (Pa^2 for the "
                                      "linear cost); default: calibrated on the reference."),
        cost: str = typer.Option("linear", help="buckling cost: linear or mean."),
        mask_fraction: float = typer.Option(0.25, help="masked start of the stroke."),
        passage_threshold: str = typer.Option(None, help="spike threshold, e.g. 20Pa; "
                                              "default: calibrated on the reference."),
        insertion_depth: str = typer.Option(None, help="spikes at least this deep are "
                                            "insertions (e.g. 50Pa); default: relative rule."),
        online: bool = typer.Option(False, help="also replay the trial through the "
                                    "streaming detector and report its decision latencies."),
        json_out: bool = typer.Option(False, "--json"),
    ):
        """Detect the key points of TRIAL against REF.

        JSON fields: contact, buckling, release (each null or {index, t_s, dV_mL, p_Pa}),
        passages (list of {index, t_s, amplitude_Pa, kind}), buckling_penalty,
        passage_threshold_Pa, settings, trial, reference, plot; with --online also online
        {equal_to_offline, latency_samples {contact, buckling, release, passages (list)}}.
        """
        from shellgrip.sensing.detectors import DetectorSettings, detect
        from shellgrip.sensing.trial import read_trial

        kw = {}
        if passage_threshold is not None:
            kw["passage_threshold_Pa"] = quantity(passage_threshold, "pressure", "Pa",
                                                  "--passage-threshold")
        if insertion_depth is not None:
            kw["insertion_depth_Pa"] = quantity(insertion_depth, "pressure", "Pa",
                                                "--insertion-depth")
        settings = DetectorSettings(contact_threshold=contact_threshold,
                                    release_threshold=release_threshold, window=window,
                                    buckling_penalty=penalty, buckling_cost=cost,
                                    mask_fraction=mask_fraction, **kw)
        tr = read_trial(trial)
        ref = read_trial(reference)
        d = detect(tr, ref, settings)
        out = d.to_dict()
        out.update({"trial": trial, "reference": reference, "plot": plot})
        if online:
            from shellgrip.sensing.streaming import StreamingDetector

            sd = StreamingDetector(ref, settings)
            sd.update(tr.t, tr.dV, tr.p, tr.phase)
            sd.finish()

            def lat(e):
                return None if e is None else e.decided_index - e.index

            out["online"] = {
                "equal_to_offline": all(sd.to_dict()[k] == out[k] for k in
                                        ("contact", "buckling", "release", "passages")),
                "latency_samples": {"contact": lat(sd.contact), "buckling": lat(sd.buckling),
                                    "release": lat(sd.release),
                                    "passages": [lat(e) for e in sd.passages]}}
        if plot:
            from shellgrip.sensing.plot import plot_detection

            plot_detection(tr, ref, d, plot, title=trial)
        if json_out:
            emit_json(out)
            return
        echo(f"{trial}: {tr.n} samples, reference {reference}")
        for name in ("contact", "buckling", "release"):
            echo(_fmt_event(name, out[name]))
        for p in out["passages"]:
            echo(f"  passage   sample {p['index']:6d}  t = {p['t_s']:8.3f} s  "
                 f"amplitude = {p['amplitude_Pa']:+7.1f} Pa  {p['kind']}")
        if not out["passages"]:
            echo("  passages  none")
        if online:
            o = out["online"]
            echo(f"online replay: {'same events' if o['equal_to_offline'] else 'DIFFERENT'}"
                 f", decision latency (samples) {o['latency_samples']}")
        if plot:
            echo(f"figure: {plot}")

    @detect_app.command("evaluate")
    @clean_errors
    def detect_evaluate(
        trials: int = typer.Option(50, min=1, help="number of SYNTHETIC trials."),
        seed: int = typer.Option(0),
        object_fraction: float = typer.Option(0.8, help="share of trials with an object "
                                              "(the rest measure false alarms)."),
        tolerance: int = typer.Option(50, min=0, help="matching window, samples."),
        noise: str = typer.Option("2Pa", help="sensor noise (standard deviation)."),
        gain_error: float = typer.Option(0.002, help="run-to-run sensor gain variation "
                                         "(standard deviation, fraction)."),
        json_out: bool = typer.Option(False, "--json"),
    ):
        """Detection rate, false alarms and timing error on SYNTHETIC trials.

        JSON fields: n_trials, n_with_object, tolerance_samples, sample_rate_Hz, key_points
        {contact, buckling, release, passage: {n_true, n_detected, detection_rate,
        false_alarms, error_mean_samples, error_std_samples, error_max_abs_samples,
        error_mean_s, error_max_abs_s, kind_accuracy, amplitude_rel_error_mean}},
        settings, synthetic, noise_Pa, gain_error_std.
        """
        from shellgrip.sensing.evaluation import evaluate
        from shellgrip.sensing.synthetic import SyntheticConfig

        cfg = SyntheticConfig(noise_Pa=quantity(noise, "pressure", "Pa", "--noise"),
                              gain_error_std=gain_error)

        def progress(k, n):
            if not json_out and (k % 10 == 0 or k == n):
                echo(f"  {k}/{n} trials", quiet=True)

        res = evaluate(trials, seed, object_fraction, tolerance, config=cfg, progress=progress)
        if json_out:
            emit_json({**res.to_dict(), "noise_Pa": cfg.noise_Pa,
                       "gain_error_std": cfg.gain_error_std})
            return
        echo(f"SYNTHETIC evaluation: {res.n_trials} trials ({res.n_with_object} with an "
             f"object), tolerance {res.tolerance_samples} samples at {res.sample_rate_Hz:g} Hz, "
             f"noise {cfg.noise_Pa:g} Pa, gain variation {cfg.gain_error_std:g}")
        echo(res.table())

    @detect_app.command("synth")
    @clean_errors
    def detect_synth(
        out_dir: str = typer.Argument(..., help="folder for trial.csv and reference.csv."),
        seed: int = typer.Option(0),
        no_object: bool = typer.Option(False, "--no-object", help="an empty-gripper trial."),
        json_out: bool = typer.Option(False, "--json"),
    ):
        """Write a SYNTHETIC trial (with ground truth in its sidecar) and a reference.

        JSON fields: trial, reference, n_samples, ground_truth.
        """
        from pathlib import Path

        from shellgrip.sensing.synthetic import synthetic_trial
        from shellgrip.sensing.trial import write_trial

        folder = Path(out_dir)
        folder.mkdir(parents=True, exist_ok=True)
        tr, truth = synthetic_trial(seed=seed, with_object=not no_object)
        ref, _ = synthetic_trial(seed=seed + 10_000_000, with_object=False)
        tp = write_trial(folder / "trial.csv", tr)
        rp = write_trial(folder / "reference.csv", ref)
        out = {"trial": str(tp), "reference": str(rp), "n_samples": tr.n,
               "ground_truth": truth.to_dict()}
        if json_out:
            emit_json(out)
            return
        echo(f"SYNTHETIC trial {tp} ({tr.n} samples) and reference {rp}")
        echo(f"try: shellgrip detect {tp} --reference {rp} --plot detection.png")
