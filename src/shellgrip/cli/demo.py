"""``shellgrip demo``: run the main job on built-in defaults."""

from __future__ import annotations

import typer

from shellgrip.cli.common import emit_json


def register(app: typer.Typer) -> None:
    @app.command("demo")
    def demo_cmd(
        out: str = typer.Option("shellgrip-demo", help="output folder."),
        only: list[str] = typer.Option(None, help="run only these steps (repeatable)."),
        json_out: bool = typer.Option(False, "--json", help="print the summary as JSON."),
    ):
        """Run every capability on built-in defaults; figures and summary.json go to --out.

        JSON: out_dir, ok, elapsed_s, steps {name: {status, elapsed_s, files, ...}}.
        """
        from shellgrip.demo import STEPS, run_demo

        names = [n for n, _ in STEPS]
        for o in only or []:
            if o not in names:
                raise typer.BadParameter(f"unknown step {o!r}; steps are {names}",
                                         param_hint="--only")
        log = (lambda s: typer.echo(s, err=True)) if json_out else typer.echo
        summary = run_demo(out, only, log=log)
        if json_out:
            emit_json(summary)
        else:
            typer.echo(f"\ndemo finished in {summary['elapsed_s']:.1f} s; results in "
                       f"{summary['out_dir']}")
            for name, s in summary["steps"].items():
                files = ", ".join(s.get("files", []))
                typer.echo(f"  {name:16s} {s['status']:6s} {files}")
        if not summary["ok"]:
            raise typer.Exit(1)
