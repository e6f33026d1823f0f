"""Errors that the CLI reports as one line with exit code 2 (never a traceback)."""

from __future__ import annotations


class MricathError(Exception):
    """Base class of errors reported to the user without a traceback."""

    exit_code = 2


class InputError(MricathError):
    """Bad user input: names the file, the field and what was expected."""

    def __init__(self, source: str, field: str | None, expected: str):
        self.source, self.field, self.expected = str(source), field, expected
        where = f"{self.source}: {field}: " if field else f"{self.source}: "
        super().__init__(where + expected)


class ArtifactError(InputError):
    """A missing, corrupt, foreign or incompatible HDF5 artifact."""


class ConvergenceError(MricathError):
    """A solver could not produce a trustworthy answer."""
