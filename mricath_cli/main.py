"""The ``mricath`` command line (thin: each command loads its config, runs a stage, writes an artifact).

Heavy imports happen inside the commands so ``mricath --help`` is instant.
"""

from __future__ import annotations

import typer

from .cli import inspect as _inspect
from .cli import simulate as _simulate

app = typer.Typer(
    name="mricath",
    help="Model, calibrate and validate MRI-actuated robotic catheters (PRB and Cosserat rod models).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

# (name, function) — every subcommand of the pipeline, in pipeline order.
COMMANDS = [
    ("simulate", _simulate.simulate),
    ("inspect", _inspect.inspect),
]
for _name, _fn in COMMANDS:
    app.command(_name)(_fn)


@app.callback()
def _main(version: bool = typer.Option(False, "--version", help="Print the version and exit.", is_eager=True)) -> None:
    if version:
        from . import __version__

        typer.echo(f"mricath {__version__}")
        raise typer.Exit()


def main() -> None:  # pragma: no cover
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
