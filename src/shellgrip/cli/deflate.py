"""``shellgrip deflate``: the gripper's P-V curve under volume control (SPEC section 4)."""

from __future__ import annotations

import math

import typer

from shellgrip.cli.common import clean_errors, echo, emit_json, quantity


def register(app: typer.Typer) -> None:
    @app.command("deflate")
    @clean_errors
    def deflate_cmd(
        hbar: float = typer.Option(0.052, help="shell h/R."),
        tbar: float = typer.Option(0.048, help="film t/R."),
        R: str = typer.Option("25mm", "--R", help="shell mid-surface radius (default unit mm)."),
        solver: str = typer.Option("axisym", help="axisym (shell of revolution) or shell (3D)."),
        to: float = typer.Option(0.84, help="stroke |dVbar| at the end."),
        harmonics: str = typer.Option("auto", help="wave numbers checked for bifurcation "
                                      "(N1:N2 or a list; auto: 1..max(12, 4/sqrt(hbar)))."),
        no_bifurcation: bool = typer.Option(False, help="skip the harmonic checks."),
        stop_at_bifurcation: bool = typer.Option(False, help="stop at the first bifurcation."),
        mesh: str = typer.Option(None, help="SHELL,FILM meridian elements (axisym); "
                                 "equator nodes N, a multiple of 4 (shell)."),
        method: str = typer.Option(None, help="shell: dynamic (HHT, default) or arclength; "
                                   "axisym: volume (volume control, default) or arclength."),
        imperfection: str = typer.Option("0.01", help="shell: dome-mode amplitude / h, "
                                         "'none', or a mode file (.npz)."),
        step: float = typer.Option(0.01, help="first volume step in dVbar."),
        out: str = typer.Option(None, help="folder for pv_curve.csv, state.npz, deflate.json."),
        resume: bool = typer.Option(False, help="continue an interrupted run in --out "
                                    "(axisym; shell: checkpoint.npz of either method)."),
        energy_excess: str = typer.Option(None, help="shell, dynamic: a step still gaining "
                                                     "energy at dt_min: stop (default) or "
                                                     "project (its velocity scaled down)."),
        newton: str = typer.Option(None, help="shell, dynamic: modified (default: the "
                                              "factorised tangent kept while it contracts, "
                                              "1.1-1.6x faster) or full Newton "
                                              "(docs/deflation.md)."),
        cf_at: str = typer.Option(None, help="shell: the ovalisation that decides "
                                  "constructive / film deformation: max (M_CF_max over "
                                  "the stroke, the default) or end (M_CF at the end of "
                                  "the stroke)."),
        stop_when_decided: bool = typer.Option(False, help="shell: end the run once its "
                                               "class cannot change (M_DC past its "
                                               "threshold and the snap over: destructive)."),
        quiet: bool = typer.Option(False, help="no progress lines."),
        json_out: bool = typer.Option(False, "--json", help="print one JSON object."),
    ):
        """Deflate by volume control; report the first bifurcation (dVbar, P, n) or limit point.

        JSON fields: solver, hbar, tbar, E_Pa, V0_m3, dVbar, P_Pa, P_norm (= P/(E hbar^3)),
        equator_dr_m, first_bifurcation (dVbar, P_Pa, P_norm, n), first_limit_point
        (dVbar, P_Pa, P_norm), contact_start (dVbar, P_Pa), completed, message, mesh,
        csv_path, timings_s.
        """
        from shellgrip.analysis.deflate import deflate
        from shellgrip.cli.buckle import parse_harmonics
        from shellgrip.design import GripperDesign

        design = GripperDesign.from_normalized(hbar, tbar, R=quantity(R, "length", "mm", "--R"))
        if solver != "shell" and stop_when_decided:
            raise typer.BadParameter("only with --solver shell", param_hint="--stop-when-decided")
        if solver != "shell" and cf_at is not None:
            raise typer.BadParameter("only with --solver shell (the axisymmetric path has no "
                                     "ovalisation)", param_hint="--cf-at")
        if solver == "shell":  # the 3D path and its own JSON (shellgrip.analysis.deflate3d)
            from shellgrip.analysis.deflate3d import report_cli, run_cli

            log = None if quiet else (lambda s: echo(s, quiet=json_out))
            summary = run_cli(design, to=to, method=method or "dynamic",
                              imperfection=imperfection,
                              mesh=mesh, out=out, log=log, resume=resume,
                              energy_excess=energy_excess, newton=newton, cf_at=cf_at,
                              stop_when_decided=stop_when_decided)
            if json_out:
                emit_json(summary)
            else:
                report_cli(summary, echo)
            if not summary["completed"] and not summary["decided"]:
                raise typer.Exit(1)
            return
        m = None
        if mesh:
            try:
                m = tuple(int(v) for v in mesh.split(","))
                if len(m) != 2 or min(m) < 3:
                    raise ValueError
            except ValueError:
                raise typer.BadParameter(f"expected SHELL,FILM element counts >= 3, got {mesh!r}",
                                         param_hint="--mesh") from None
        log = None if quiet else (lambda s: echo(s, quiet=json_out))
        res = deflate(design, solver=solver, to=to, out=out,
                      harmonics=None if harmonics == "auto"
                      else [n for n in parse_harmonics(harmonics) if n >= 1],
                      check_bifurcation=not no_bifurcation,
                      stop_at_bifurcation=stop_at_bifurcation, mesh=m, step=step,
                      resume=resume, log=log, method=method or "volume")
        if json_out:
            emit_json(res.to_dict())
            return
        echo(f"{solver} deflation: hbar = {hbar}, tbar = {tbar}, V0 = {res.V0_m3 * 1e6:.4g} mL, "
             f"{len(res.dVbar)} points; {res.message}")
        b = res.first_bifurcation
        if b:
            echo(f"first bifurcation: n = {b['n']} at dVbar = {b['dVbar']:.4f}, "
                 f"P = {b['P_Pa']:.4g} Pa (P/(E hbar^3) = {b['P_norm']:.4f})")
        else:
            echo("no bifurcation into a non-axisymmetric shape on the path")
        lp = res.first_limit_point
        if lp:
            echo(f"first axisymmetric limit point: dVbar = {lp['dVbar']:.4f}, "
                 f"P = {lp['P_Pa']:.4g} Pa")
        for w in res.warnings:
            echo(f"warning: {w}")
        if res.contact_start:
            echo(f"film touches the shell at dVbar = {res.contact_start['dVbar']:.4f}")
        if res.csv_path:
            echo(f"curve: {res.csv_path}")
        if not math.isfinite(float(res.P_Pa[-1])):
            echo("warning: last pressure not finite")
