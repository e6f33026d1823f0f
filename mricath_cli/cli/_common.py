"""Shared CLI plumbing: error reporting, output checks, exit codes, progress and summaries.

Exit codes: 0 success; 2 bad input or an OS error (one line naming the file and the
field); 3 ``--strict`` and some result is flagged (non-converged, unreachable, flagged
frames); 130 interrupted. Anything else is a bug.
"""

from __future__ import annotations

import contextlib
import os
import re
import sys
from pathlib import Path
from typing import Iterator

import typer

EXIT_INPUT = 2
EXIT_FLAGGED = 3

STRICT_HELP = "Exit with code 3 if any result is flagged (non-converged, unreachable or flagged cases); the artifact is still written."


def _os_error_line(e: OSError) -> str:
    """One line for an OS or HDF5 error: the path, then what went wrong."""
    text = str(e).splitlines()[0] if str(e) else type(e).__name__
    name = e.filename
    why = e.strerror
    m = re.search(r"name = '([^']*)'", text)  # HDF5's own messages carry the path and errno text inside
    if name is None and m:
        name = m.group(1)
    m2 = re.search(r"error message = '([^']*)'", text)
    if why is None:
        why = m2.group(1) if m2 else text
    where = f"{name}: " if name else ""
    if e.filename2:
        where = f"{name} → {e.filename2}: "
    return f"{where}{why}"


@contextlib.contextmanager
def user_errors() -> Iterator[None]:
    """Turn user-facing errors into one line on stderr and an exit code (module doc)."""
    from ..errors import MricathError

    try:
        yield
    except MricathError as e:
        typer.echo(f"error: {e}", err=True)
        raise typer.Exit(code=e.exit_code)
    except OSError as e:
        typer.echo(f"error: {_os_error_line(e)}", err=True)
        raise typer.Exit(code=EXIT_INPUT)
    except MemoryError:
        typer.echo("error: out of memory; the work is too large for this machine (see the limits in docs/config-reference.md)", err=True)
        raise typer.Exit(code=EXIT_INPUT)
    except KeyboardInterrupt:
        typer.echo("interrupted; no artifact written", err=True)
        raise typer.Exit(code=130)


@contextlib.contextmanager
def outputs() -> Iterator[None]:
    """All files written inside appear together or not at all (:func:`artifacts.output_transaction`)."""
    from ..artifacts import output_transaction

    with output_transaction():
        yield


def output_file(path: str | os.PathLike, kind: str | None = None, what: str = "output") -> Path:
    """Check an output path before the work starts, so a bad one fails in a second, not after the solve.

    Its nearest existing ancestor must be a writable directory, the path must not be a
    directory, and an existing file there must be an artifact of ``kind`` (never another kind).
    """
    from ..artifacts import refuse_overwrite
    from ..errors import InputError

    p = Path(path)
    anc = p.parent
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    if not anc.is_dir():
        raise InputError(p, None, f"{what} cannot be created: {anc} is a file, not a directory")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise InputError(p, None, f"{what} cannot be written: directory {anc} is not writable")
    if p.is_dir():
        raise InputError(p, None, f"{what} is a directory; expected a file path")
    if kind is not None:
        refuse_overwrite(p, kind, what)
    return p


def finish(n_flagged: int, strict: bool, what: str) -> None:
    """End a stage: with ``--strict``, exit 3 when any result is flagged (after the artifact is written)."""
    if strict and n_flagged:
        typer.echo(f"strict: {n_flagged} {what} flagged; exit code {EXIT_FLAGGED}", err=True)
        raise typer.Exit(code=EXIT_FLAGGED)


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

