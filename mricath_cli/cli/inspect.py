"""``mricath inspect FILE.h5``."""

from __future__ import annotations

from pathlib import Path

import typer

from ._common import user_errors


def inspect(
    path: Path = typer.Argument(..., help="An mricath artifact (.h5)."),
    check: bool = typer.Option(False, "--check", help="Validate every dataset against the schema (docs/artifacts.md): "
                               "dtype, shape, finiteness, ranges; exit 2 with one line on the first problem."),
) -> None:
    """Print an artifact's kind, stage, provenance and datasets (shapes and units)."""
    with user_errors():
        from ..artifacts import check_artifact, iter_datasets, open_artifact
        from ..errors import ArtifactError

        if check:
            kind, n = check_artifact(path)
            typer.echo(f"{path}: {kind} artifact, {n} datasets: schema check passed")
            return
        with open_artifact(path) as art:
            a = art.attrs
            typer.echo(f"{path}: {a['kind']} artifact (schema v{a['schema_version']}), written by mricath {a['mricath_version']} "
                       f"stage '{a['stage']}' at {a['created_utc']}")
            typer.echo(f"config: {a.get('config_path', '') or '(inline)'}")
            for p, h in art.inputs.items():
                typer.echo(f"  input {p}  sha256 {h[:16]}…")
            skip = {"format", "kind", "schema_version", "mricath_version", "stage", "created_utc", "config_text", "config_path", "inputs_json"}
            for k, v in a.items():
                if k not in skip:
                    typer.echo(f"  attr {k} = {v}")
            typer.echo("datasets:")
            try:
                rows = [(name, str(ds.shape), str(ds.dtype), ds.attrs.get("unit", ""), ds.attrs.get("description", ""))
                        for name, ds in iter_datasets(art.h5)]
            except Exception as e:  # noqa: BLE001 - a damaged object header
                raise ArtifactError(path, None, f"cannot be listed ({type(e).__name__}); the file is corrupt") from None
            for name, shape, dtype, unit, desc in rows:
                typer.echo(f"  {name:40s} {shape:18s} {dtype:8s} [{unit}] {desc}")
