"""Shared CLI helpers: unit parsing at the edge, JSON output, clean errors."""

from __future__ import annotations

import functools
import json
import sys

import typer

from shellgrip.jsonable import to_jsonable
from shellgrip.units import UnitError, parse_quantity


def quantity(text: str, kind: str, default_unit: str | None = None, option: str = "") -> float:
    """Parse a CLI quantity into SI, turning errors into a clean usage error."""
    try:
        return parse_quantity(text, kind, default_unit)
    except UnitError as exc:
        raise typer.BadParameter(str(exc), param_hint=option or None) from None


def emit_json(obj: dict) -> None:
    """Print exactly one JSON object on stdout (NaN/inf become null)."""
    sys.stdout.write(json.dumps(to_jsonable(obj), indent=2) + "\n")
    sys.stdout.flush()


def clean_errors(func):
    """Turn ValueError/OSError from the library into a one-line error and exit code 2."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        try:
            return func(*args, **kwargs)
        except (ValueError, OSError) as exc:
            typer.secho(f"error: {exc}", err=True, fg="red")
            raise typer.Exit(2) from None

    return wrapper


def echo(text: str = "", quiet: bool = False) -> None:
    """Human output goes to stderr when --json is on, so stdout stays one JSON object."""
    if not quiet:
        typer.echo(text)
    else:
        typer.echo(text, err=True)
