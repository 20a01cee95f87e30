"""The ``shellgrip`` command.

Each command group lives in its own module of this package with a ``register(app)``
function; :data:`COMMAND_MODULES` lists them in help order.  Commands that compute
something take ``--json`` and then print exactly one JSON object on stdout.
"""

from __future__ import annotations

import importlib

import typer

app = typer.Typer(
    name="shellgrip",
    help="Buckling-based soft grippers: design, simulate, make, run, sense, evaluate.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # help texts say "[default 16x20]" and "shellgrip[cluster]": no Rich markup, or
    # those brackets are eaten as style tags (the sub-apps inherit this)
    rich_markup_mode=None,
)

#: command modules of shellgrip.cli, registered in this order
COMMAND_MODULES = (
    "demo",
    "theory",
    "coating",
    "payload",
    "buckle",
    "deflate",
    "study",
    "verify",
    "detect",
    "sweep",
    "rig",
)


def _register_all() -> None:
    for name in COMMAND_MODULES:
        full = f"shellgrip.cli.{name}"
        try:
            module = importlib.import_module(full)
        except ModuleNotFoundError as exc:
            if exc.name == full:  # that capability has not landed yet
                continue
            raise
        module.register(app)


_register_all()


def main() -> None:  # console-script entry point
    app()
