"""The ``mricath`` command line (thin: each command loads its config, runs a stage, writes an artifact).

Heavy imports happen inside the commands so ``mricath --help`` is instant.
"""

from __future__ import annotations

import typer

from .cli import actuate as _actuate
from .cli import calibrate as _calibrate
from .cli import compare as _compare
from .cli import config as _config
from .cli import inspect as _inspect
from .cli import reconstruct as _reconstruct
from .cli import report as _report
from .cli import simulate as _simulate
from .cli import synth as _synth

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
    ("synth", _synth.synth),
    ("reconstruct", _reconstruct.reconstruct),
    ("calibrate", _calibrate.calibrate),
    ("compare", _compare.compare),
    ("actuate", _actuate.actuate),
    ("report", _report.report),
    ("inspect", _inspect.inspect),
]
for _name, _fn in COMMANDS:
    app.command(_name)(_fn)
app.add_typer(_config.app, name="config")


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
