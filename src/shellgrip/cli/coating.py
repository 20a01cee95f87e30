"""``shellgrip coating predict|plan``: pour-over shell thickness (SPEC section 6)."""

from __future__ import annotations

import numpy as np
import typer

from shellgrip.cli.common import clean_errors, echo, emit_json, quantity


def register(app: typer.Typer) -> None:
    coating_app = typer.Typer(help="Shell thickness from the coating recipe (SPEC section 6).",
                              no_args_is_help=True)
    app.add_typer(coating_app, name="coating")

    @coating_app.command("predict")
    @clean_errors
    def predict(
        layers: int = typer.Option(4, min=1, help="number of pours."),
        tau_w: str = typer.Option("300s", help="waiting time after mixing, per layer "
                                  "(e.g. 300s or 5min); comma-separate to vary by layer."),
        radius: str = typer.Option("25mm", help="mould radius R0."),
        json_out: bool = typer.Option(False, "--json"),
    ):
        """Thickness profile h(phi) from pole to equator after N layers.

        JSON fields: n_layers, tau_w_s (list), R0_m, pole_thickness_m, equator_thickness_m,
        profile {phi_deg, thickness_m}.
        """
        from shellgrip.coating import predict_thickness

        taus = [quantity(s, "time", "s", "--tau-w") for s in tau_w.split(",")]
        if len(taus) == 1:
            taus = taus * layers
        elif len(taus) != layers:
            raise typer.BadParameter(f"{len(taus)} waiting times for {layers} layers",
                                     param_hint="--tau-w")
        R0 = quantity(radius, "length", "mm", "--radius")
        phi, h = predict_thickness(R0, taus, np.radians(np.arange(0, 91, 10.0)))
        out = {"n_layers": layers, "tau_w_s": taus, "R0_m": R0,
               "pole_thickness_m": float(h[0]), "equator_thickness_m": float(h[-1]),
               "profile": {"phi_deg": np.degrees(phi).tolist(), "thickness_m": h.tolist()}}
        if json_out:
            emit_json(out)
            return
        taus_txt = ", ".join(f"{t:g}" for t in taus)
        echo(f"{layers} layers on R0 = {R0 * 1e3:g} mm, tau_w = {taus_txt} s")
        for p_, hh in zip(np.degrees(phi), h, strict=True):
            echo(f"  phi = {p_:5.1f} deg   h = {hh * 1e3:.4f} mm")

    @coating_app.command("plan")
    @clean_errors
    def plan(
        thickness: str = typer.Option(..., help="target equatorial thickness, e.g. 1.45mm."),
        radius: str = typer.Option("25mm", help="mould radius R0."),
        tau_min: str = typer.Option("240s", help="shortest admissible waiting time."),
        tau_max: str = typer.Option("360s", help="longest admissible waiting time."),
        max_layers: int = typer.Option(20, min=1),
        json_out: bool = typer.Option(False, "--json"),
    ):
        """Number of layers and waiting time that hit a target equatorial thickness.

        JSON fields: n_layers, tau_w_s, target_thickness_m, equator_thickness_m,
        pole_thickness_m, profile {phi_deg, thickness_m}.
        """
        from shellgrip.coating import plan_coating

        target = quantity(thickness, "length", "mm", "--thickness")
        p = plan_coating(target, quantity(radius, "length", "mm", "--radius"),
                         (quantity(tau_min, "time", "s"), quantity(tau_max, "time", "s")),
                         max_layers)
        d = p.to_dict()
        if json_out:
            emit_json(d)
            return
        echo(f"target {target * 1e3:.4g} mm at the equator: {p.n_layers} layers, "
             f"tau_w = {p.tau_w:.1f} s each")
        for ph, hh in zip(np.degrees(p.phi)[::9], p.thickness[::9], strict=True):
            echo(f"  phi = {ph:5.1f} deg   h = {hh * 1e3:.4f} mm")


