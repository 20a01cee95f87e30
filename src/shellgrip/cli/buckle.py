"""``shellgrip buckle``: linear buckling of a dome per harmonic (SPEC section 3)."""

from __future__ import annotations

import math

import typer

from shellgrip.cli.common import clean_errors, echo, emit_json, quantity


def parse_harmonics(text: str) -> list[int]:
    """'0:12' -> 0..12 (inclusive); '2' -> [2]; '2,3,5' -> [2, 3, 5]."""
    try:
        if ":" in text:
            a, b = (int(p) for p in text.split(":"))
            if b < a:
                raise ValueError
            return list(range(a, b + 1))
        return [int(p) for p in text.split(",")]
    except ValueError:
        raise typer.BadParameter(f"expected N, N1:N2 or N1,N2,... (wave numbers >= 0), got "
                                 f"{text!r}", param_hint="--harmonics") from None


def register(app: typer.Typer) -> None:
    @app.command("buckle")
    @clean_errors
    def buckle_cmd(
        hbar: float = typer.Option(0.052, help="h/R of the dome."),
        theta: float = typer.Option(90.0, help="cap angle in degrees (90 = hemisphere)."),
        R: str = typer.Option("25mm", "--R", help="mid-surface radius (default unit mm)."),
        solver: str = typer.Option("axisym", help="axisym (shell of revolution) or shell (3D)."),
        load: str = typer.Option("follower", help="follower or dead pressure."),
        base: str = typer.Option("free", help="free or clamped base edge."),
        harmonics: str = typer.Option("0:12", help="wave numbers: N1:N2 or a list."),
        modes: int = typer.Option(5, help="eigenpairs per harmonic and overall."),
        mesh: int = typer.Option(None, help="meridian elements (axisym) / 3D mesh size."),
        rings: int = typer.Option(None, help="--solver shell: rings of elements along the "
                                  "meridian (default 1.5 mesh theta / 360 deg)."),
        end_refinement: float = typer.Option(None, help="--solver shell: meridional "
                                             "refinement of both ends, in [0, 1) (default "
                                             "0: uniform)."),
        pole_rings: int = typer.Option(None, help="--solver shell: extra rings at the "
                                       "valve edge (default 2)."),
        valve: float = typer.Option(2.0, help="half-angle of the clamped pole in degrees."),
        refine_check: bool = typer.Option(False, help="also solve 1.5x finer, report change."),
        out: str = typer.Option(None, help="folder for buckle.json."),
        json_out: bool = typer.Option(False, "--json", help="print one JSON object."),
    ):
        """Critical pressure of every harmonic n, in Pa and as P_c/(E hbar^3).

        JSON fields: solver, load, base, R, h, hbar, theta, theta_deg, E, nu, valve_angle,
        rows (n, P_c_Pa, P_norm, loads_Pa), modes (rank, n, k, P_c_Pa, P_norm,
        multiplicity), lowest (n, P_c_Pa, P_norm), P_c_Pa, P_norm, ring_analogy_P_c_Pa,
        ring_analogy_P_norm, mesh, convergence, elapsed_s; with --solver shell also
        stiffness ("initial_stress": the classical K_delta) and kinematics ("shell_space"),
        docs/shell-formulation.md.
        """
        from shellgrip.analysis.buckle import buckle
        from shellgrip.design import Dome

        if not 0 < theta <= 180:
            raise ValueError(f"--theta must lie in (0, 180] degrees, got {theta}")
        dome = Dome.from_normalized(hbar, math.radians(theta),
                                    R=quantity(R, "length", "mm", "--R"),
                                    valve_angle=math.radians(valve), base=base)
        if rings is not None or end_refinement is not None or pole_rings is not None:
            if solver != "shell":
                raise ValueError("--rings, --end-refinement and --pole-rings set the 3D "
                                 "mesh: use them with --solver shell")
            from shellgrip.shell.buckling import DomeMeshSpec

            if rings is not None and rings < 1:
                raise ValueError(f"--rings must be >= 1, got {rings}")
            default = DomeMeshSpec()
            mesh = DomeMeshSpec(
                n_circ=default.n_circ if mesh is None else mesh, n_merid=rings,
                end_refinement=(default.end_refinement if end_refinement is None
                                else end_refinement),
                pole_rings=default.pole_rings if pole_rings is None else pole_rings)
        res = buckle(dome, solver=solver, load=load, harmonics=parse_harmonics(harmonics),
                     modes=modes, mesh=mesh, out=out, refine_check=refine_check)
        d = res.to_dict()
        extra = d.pop("extra", None) or {}
        for name in ("stiffness", "kinematics"):  # the 3D solver's buckling problem
            if name in extra:
                d[name] = extra[name]
        if json_out:
            emit_json(d)
            return
        echo(f"{res.solver} buckling, {load} pressure, {base} base: hbar = {hbar}, "
             f"theta = {theta} deg, E = {res.E:.6g} Pa, {res.mesh.get('elements')} elements")
        echo(f"{'n':>3} {'P_c (Pa)':>12} {'P_c/(E h^3)':>12}")
        for r in res.rows:
            echo(f"{r['n']:3d} {r['P_c_Pa']:12.5g} {r['P_norm']:12.5f}")
        lo = res.lowest
        echo(f"lowest: n = {lo['n']}, P_c = {lo['P_c_Pa']:.5g} Pa, "
             f"P_c/(E hbar^3) = {lo['P_norm']:.5f} (ring analogy "
             f"{d['ring_analogy_P_norm']:.4f})")
        if res.convergence:
            echo(f"refinement to {res.convergence['refined_elements']} elements changes it by "
                 f"{100 * res.convergence['relative_change']:.3f} %")
