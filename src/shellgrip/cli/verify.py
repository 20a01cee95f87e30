"""``shellgrip verify``: the 3D shell solver's obstacle course (VERIFICATION.md)."""

from __future__ import annotations

from pathlib import Path

import typer

from shellgrip.cli.common import clean_errors, echo, emit_json


def register(app: typer.Typer) -> None:
    @app.command("verify")
    @clean_errors
    def verify(
        quick: bool = typer.Option(False, "--quick", help="Coarse meshes (a few minutes)."),
        results: Path = typer.Option(None, help="JSON-lines results file: each benchmark "
                                                "is written as it finishes, and a rerun "
                                                "reuses the finished ones (resume)."),
        only: str = typer.Option(None, help="run only the benchmarks whose job id "
                                            "contains this text (e.g. gent, free_dome)."),
        json_out: bool = typer.Option(False, "--json", help="Print one JSON object."),
    ) -> None:
        """Run the shell benchmarks and print benchmark, reference, result, error,
        tolerance, pass.

        JSON fields: quick, all_passed, rows (benchmark, reference, result, error,
        tolerance, passed, mesh, n_nodes, ndof, seconds, failure).
        """
        from shellgrip.jaxconfig import ensure_x64
        from shellgrip.shell.benchmarks import verification_suite

        ensure_x64()
        rows = verification_suite(quick=quick, results=results, only=only,
                                  log=lambda s: echo(s, quiet=json_out))
        ok = all(r.passed for r in rows)
        if json_out:
            emit_json({"quick": quick, "all_passed": ok, "rows": [r.to_dict() for r in rows]})
        else:
            echo(f"{'benchmark':46s} {'reference':>11s} {'result':>11s} {'error':>8s} "
                 f"{'tol':>6s}  pass  mesh")
            for r in rows:
                if r.failure:
                    echo(f"{r.benchmark:46s} FAILED: {r.failure}")
                    continue
                echo(f"{r.benchmark:46s} {r.reference:11.5g} {r.result:11.5g} "
                     f"{100 * r.error:+7.2f}% {100 * r.tolerance:5.1f}%  "
                     f"{'yes' if r.passed else 'NO':4s}  {r.mesh}")
        if not ok:
            raise typer.Exit(1)
