"""``shellgrip payload``: payload-to-weight ratio from load-cell trials (SPEC section 9)."""

from __future__ import annotations

import typer

from shellgrip.cli.common import clean_errors, echo, emit_json, quantity


def register(app: typer.Typer) -> None:
    @app.command("payload")
    @clean_errors
    def payload_cmd(
        files: list[str] = typer.Argument(..., help="force-time CSV files, one per trial."),
        mass: str = typer.Option("9.6g", help="gripper mass, e.g. 9.6g."),
        time_column: str = typer.Option("t_s"),
        force_column: str = typer.Option("force_N"),
        plot: str = typer.Option(None, help="write the normalised time responses to this PNG."),
        json_out: bool = typer.Option(False, "--json"),
    ):
        """Maximum normalised force F/(m g) per trial, mean and sample std.

        JSON fields: mass_kg, n_trials, payload_to_weight_mean, payload_to_weight_std,
        max_force_N (list), max_normalized_force (list), files.
        """
        from shellgrip.payload import payload_to_weight, plot_payload, read_force_trial

        m = quantity(mass, "mass", "g", "--mass")
        trials = [read_force_trial(f, time_column, force_column) for f in files]
        res = payload_to_weight(trials, m)
        d = res.to_dict()
        if plot:
            plot_payload(trials, m, plot)
            d["plot"] = plot
        if json_out:
            emit_json(d)
            return
        for f, v in zip(res.files, res.max_normalized_force, strict=True):
            echo(f"  {f}: max F/(m g) = {v:.3f}")
        echo(f"payload-to-weight: {res.mean:.3f} +- {res.std:.3f} (n = {len(trials)})")
