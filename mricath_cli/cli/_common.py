"""Shared CLI plumbing: error reporting, progress and summaries."""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path
from typing import Iterator

import typer


@contextlib.contextmanager
def user_errors() -> Iterator[None]:
    """Turn mricath's user-facing errors into one line on stderr and exit code 2."""
    from ..errors import MricathError

    try:
        yield
    except MricathError as e:
        typer.echo(f"error: {e}", err=True)
        raise typer.Exit(code=e.exit_code)
    except KeyboardInterrupt:
        typer.echo("interrupted; no artifact written", err=True)
        raise typer.Exit(code=130)


def progress(iterable, total: int | None = None, label: str = "", enabled: bool | None = None):
    """A light progress bar on stderr (only when stderr is a terminal, unless forced)."""
    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled:
        yield from iterable
        return
    total = total if total is not None else (len(iterable) if hasattr(iterable, "__len__") else None)
    with typer.progressbar(iterable, length=total, label=label, file=sys.stderr) as bar:
        yield from bar


def summary(lines: list[str]) -> None:
    """Print the closing summary of a stage."""
    for line in lines:
        typer.echo(line)


def out_path(out: Path | None, default: str) -> Path:
    return Path(out) if out is not None else Path(default)
