"""Shared CLI plumbing: error reporting, output checks, exit codes, progress bars and stage summaries.

Exit codes: 0 success; 2 bad input or an OS error (one line naming the file and the
field); 3 ``--strict`` and some result is flagged (non-converged, unreachable, flagged
frames); 130 interrupted (Ctrl-C or SIGTERM). Anything else is a bug.

Every stage command ends with :func:`finish` on a :class:`StageSummary`: the same
figures are printed as text (stdout) or, with ``--json``, as one JSON object on stdout
while the human lines go to stderr. Progress bars go to stderr through :class:`Bar`.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import typer

PROGRESS_ENV = "MRICATH_PROGRESS"  # "1": progress on stderr even when it is not a terminal; "0": never
EXIT_INPUT = 2
EXIT_FLAGGED = 3

JSON_OPTION = typer.Option(False, "--json", help="Print one JSON summary on stdout (the summary's figures and the "
                           "artifact paths); human messages go to stderr.")
FIGURE_FORMAT_OPTION = typer.Option([], "--figure-format", help="Also write every figure as svg or pdf (repeatable), "
                                    "next to its PNG, in the mricath style.")
STRICT_OPTION = typer.Option(False, "--strict", help="Exit with code 3 if any result is flagged (non-converged, unreachable "
                             "or flagged cases); the artifact is still written.")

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


_RUNNING = threading.local()  # per thread (a sweep runs its points in-process): the running commands, innermost last


@contextlib.contextmanager
def json_errors(stage: str, enabled: bool) -> Iterator[None]:
    """While a ``--json`` command runs, :func:`user_errors` also prints its error as one JSON document on
    stdout: ``{"stage": …, "error": "<the line>", "exit_code": 2}`` (main.py wraps every stage command)."""
    stack = _RUNNING.__dict__.setdefault("stack", [])
    stack.append((stage, bool(enabled)))
    try:
        yield
    finally:
        stack.pop()


def _fail(line: str, code: int) -> typer.Exit:
    """Print the error line (stderr; and the JSON error document under ``--json``); the exit to raise."""
    typer.echo(line, err=True)
    stack = getattr(_RUNNING, "stack", None)
    if stack and stack[-1][1]:
        doc = {"stage": stack[-1][0], "error": json_safe(line.removeprefix("error: ")), "exit_code": code}
        typer.echo(json.dumps(doc, ensure_ascii=False))
    return typer.Exit(code=code)


@contextlib.contextmanager
def user_errors() -> Iterator[None]:
    """Turn user-facing errors into one line on stderr and an exit code (module doc)."""
    from ..errors import MricathError

    try:
        yield
    except MricathError as e:
        raise _fail(f"error: {e}", e.exit_code) from None
    except OSError as e:
        raise _fail(f"error: {_os_error_line(e)}", EXIT_INPUT) from None
    except MemoryError:
        raise _fail("error: out of memory; the work is too large for this machine (see the limits in "
                    "docs/config-reference.md)", EXIT_INPUT) from None
    except KeyboardInterrupt:
        raise _fail("interrupted; no artifact written", 130) from None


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


# ---- progress ---------------------------------------------------------------------------
def progress_enabled(flag: bool | None = None) -> bool:
    """A command's ``--progress/--no-progress`` flag, else ``MRICATH_PROGRESS``, else: is stderr a terminal."""
    if flag is not None:
        return bool(flag)
    v = os.environ.get(PROGRESS_ENV, "").strip().lower()
    if v in ("1", "true", "yes", "on"):
        return True
    if v in ("0", "false", "no", "off"):
        return False
    return sys.stderr.isatty()


class Bar:
    """A counted progress bar on stderr: ``label: done/total unit``, elapsed and ETA.

    On a terminal it is a live rich bar; forced into a file (``MRICATH_PROGRESS=1``) it
    prints a plain line at every 10 % (and at most every 5 s), so a log shows how far
    the stage got. Disabled, every method is a no-op.
    """

    def __init__(self, label: str, total: int, unit: str, enabled: bool | None = None):
        self.label, self.total, self.unit = label, max(int(total), 0), unit
        self.enabled = progress_enabled(enabled)
        self.done, self.info = 0, ""
        self._t0 = time.perf_counter()
        self._last_t, self._last_decile = self._t0, -1
        self._rich = self._task = None
        if self.enabled and sys.stderr.isatty():
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

            self._rich = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                  TextColumn(unit), TimeElapsedColumn(), TextColumn("eta"), TimeRemainingColumn(),
                                  TextColumn("{task.fields[info]}"), console=Console(stderr=True), transient=False)
            self._rich.start()
            self._task = self._rich.add_task(label, total=self.total or None, info="")

    def update(self, done: int | None = None, advance: int = 0, info: str | None = None, total: int | None = None) -> None:
        """Set the count to ``done`` (or add ``advance``), the ``total`` and the trailing ``info`` text."""
        if not self.enabled:
            return
        if total is not None:
            self.total = max(int(total), 0)
        n = int(done) if done is not None else self.done + int(advance)
        self.done = min(self.total, n) if self.total else n
        if info is not None:
            self.info = info
        if self._rich is not None:
            self._rich.update(self._task, completed=self.done, total=self.total or None, info=self.info)
            return
        now = time.perf_counter()
        decile = (10 * self.done // self.total) if self.total else -1
        if decile > self._last_decile or now - self._last_t >= 5.0:
            self._last_decile, self._last_t = max(decile, self._last_decile), now
            self._line()

    def _line(self) -> None:
        pct = f" ({100 * self.done / self.total:.0f} %)" if self.total else ""
        tail = f", {self.info}" if self.info else ""
        print(f"{self.label}: {self.done}/{self.total} {self.unit}{pct}{tail}, {time.perf_counter() - self._t0:.1f} s",
              file=sys.stderr, flush=True)

    def close(self) -> None:
        if not self.enabled:
            return
        if self._rich is not None:
            self._rich.stop()
            self._rich = None
        elif self._last_decile < 10:  # always end a log with the final count
            self._last_decile = 10
            self._line()
        self.enabled = False

    def __enter__(self) -> "Bar":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def progress(iterable, total: int | None = None, label: str = "", unit: str = "items", enabled: bool | None = None):
    """Iterate ``iterable`` with a :class:`Bar` counting its items."""
    total = total if total is not None else (len(iterable) if hasattr(iterable, "__len__") else 0)
    with Bar(label, total, unit, enabled) as bar:
        for x in iterable:
            yield x
            bar.update(advance=1)


def counter(bar: Bar):
    """A stage's ``on_<unit>(done, total)`` callback driving ``bar``."""
    return lambda done, total: bar.update(done, total=total)


def stage_progress(unit: str, units: dict[str, str] | None = None):
    """The ``progress(iterable, total, label)`` callback the stages take, counting ``unit``
    (or ``units[label]`` for the bars whose label it names)."""
    return lambda it, n=None, label="": progress(it, n, label, (units or {}).get(label, unit))


# ---- summaries --------------------------------------------------------------------------
@dataclass
class StageSummary:
    """What a stage prints at its end: human ``lines`` and the same figures as data.

    ``figures`` holds the numbers of the human summary (JSON-able: numbers, strings,
    lists, dicts); ``artifacts`` maps a role ("shapes", "figure:fig4_tip_error", …) to
    the path written; ``n_flagged`` counts flagged results (non-converged cases, invalid
    frames, unreachable points) — the count a strict mode fails on.
    """

    stage: str
    lines: list[str]
    figures: dict[str, Any] = field(default_factory=dict)
    artifacts: dict[str, str] = field(default_factory=dict)
    n_flagged: int = 0
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        from .. import __version__

        return {"stage": self.stage, "mricath_version": __version__, "n_flagged": int(self.n_flagged),
                "artifacts": {json_safe(k): json_safe(str(v)) for k, v in self.artifacts.items()},
                "summary": jsonable(self.figures), "warnings": jsonable(list(self.warnings))}


def json_safe(s: str) -> str:
    """``s`` as valid UTF-8 text for ``--json`` (:func:`mricath_cli.errors.safe_text`: undecodable bytes as ``\\xNN``)."""
    from ..errors import safe_text

    return safe_text(s)


def jsonable(x):
    """``x`` with numpy scalars/arrays as Python numbers/lists, non-finite floats as None (strict JSON)
    and text made valid UTF-8 (:func:`json_safe`)."""
    import numpy as np

    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer, int)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(float(x)) else None
    if isinstance(x, Path):
        return json_safe(str(x))
    if isinstance(x, str):
        return json_safe(x)
    return x


def finish(s: StageSummary, json_out: bool = False, strict: bool = False) -> None:
    """Print a stage's summary: text on stdout, or (``--json``) text on stderr and one JSON object on stdout.

    With ``strict``, exit 3 when any result is flagged (after the artifact is written)."""
    for line in s.lines:
        typer.echo(line, err=json_out)
    for w in s.warnings:
        typer.echo(f"warning: {w}", err=True)
    if json_out:
        typer.echo(json.dumps(s.to_dict(), indent=2, allow_nan=False, ensure_ascii=False))
    if strict and s.n_flagged:
        typer.echo(f"strict: {s.n_flagged} flagged result(s) in {s.stage}; exit code {EXIT_FLAGGED}", err=True)
        raise typer.Exit(code=EXIT_FLAGGED)

