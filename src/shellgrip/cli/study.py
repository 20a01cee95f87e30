"""``shellgrip study dome``: the free-dome study of SPEC section 2 with the axisym solver."""

from __future__ import annotations

import math

import numpy as np
import typer

from shellgrip.cli.common import clean_errors, echo, emit_json


def register(app: typer.Typer) -> None:
    study = typer.Typer(help="Parameter studies.", no_args_is_help=True)
    app.add_typer(study, name="study")

    @study.command("dome")
    @clean_errors
    def dome_cmd(
        hbar: str = typer.Option("0.005:0.1:20", help="h/R: a value or start:stop:count."),
        theta: str = typer.Option("10:180:18", help="cap angle (deg): value or start:stop:count."),
        load: str = typer.Option("follower", help="follower or dead."),
        harmonics: str = typer.Option("0:12", help="wave numbers: N1:N2 or a list."),
        plot: str = typer.Option(None, help="write the two normalised plots to this PNG."),
        out: str = typer.Option(None, help="CSV file written row by row (resumed if present)."),
        quiet: bool = typer.Option(False, help="no progress lines."),
        json_out: bool = typer.Option(False, "--json", help="print one JSON object."),
    ):
        """Lowest P_c/(E hbar^3) of every (hbar, theta) dome, numerical and ring analogy.

        JSON fields: load, count, elapsed_s, rows (hbar, theta_deg, load, n, P_c_Pa, P_norm,
        ring_analogy_P_norm, zoelly_P_norm, theta_over_sqrt_hbar, elements, elapsed_s),
        plot, csv.
        """
        import time

        from shellgrip.axisym.study import dome_study, plot_dome_study
        from shellgrip.cli.buckle import parse_harmonics
        from shellgrip.cli.theory import parse_values

        hb = parse_values(hbar, "--hbar")
        th = parse_values(theta, "--theta")
        if np.any(hb <= 0) or np.any(th <= 0) or np.any(th > 180):
            raise ValueError(f"need hbar > 0 and 0 < theta <= 180 deg, got --hbar {hbar!r} "
                             f"--theta {theta!r}")
        t0 = time.perf_counter()
        log = None if quiet else (lambda s: echo(s, quiet=json_out))
        rows = dome_study(hb, np.radians(th), load=load, harmonics=parse_harmonics(harmonics),
                          csv_path=out, log=log)
        if plot:
            plot_dome_study(rows, plot)
        res = {"load": load, "count": len(rows), "elapsed_s": time.perf_counter() - t0,
               "rows": rows, "plot": plot, "csv": out}
        if json_out:
            emit_json(res)
            return
        echo(f"{len(rows)} designs in {res['elapsed_s']:.1f} s"
             + (f"; plot: {plot}" if plot else "") + (f"; csv: {out}" if out else ""))
        _ = math
