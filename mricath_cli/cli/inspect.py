"""``mricath inspect FILE.h5``."""

from __future__ import annotations

from pathlib import Path

import typer

from ._common import user_errors


def inspect(path: Path = typer.Argument(..., help="An mricath artifact (.h5).")) -> None:
    """Print an artifact's kind, stage, provenance and datasets (shapes and units)."""
    with user_errors():
        import json

        from ..artifacts import iter_datasets, open_artifact

        with open_artifact(path) as art:
            a = art.attrs
            typer.echo(f"{path}: {a['kind']} artifact (schema v{a['schema_version']}), written by mricath {a['mricath_version']} "
                       f"stage '{a['stage']}' at {a['created_utc']}")
            typer.echo(f"config: {a.get('config_path', '') or '(inline)'}")
            inputs = json.loads(a.get("inputs_json", "{}"))
            for p, h in inputs.items():
                typer.echo(f"  input {p}  sha256 {h[:16]}…")
            skip = {"format", "kind", "schema_version", "mricath_version", "stage", "created_utc", "config_text", "config_path", "inputs_json"}
            for k, v in a.items():
                if k not in skip:
                    typer.echo(f"  attr {k} = {v}")
            typer.echo("datasets:")
            for name, ds in iter_datasets(art.h5):
                unit = ds.attrs.get("unit", "")
                desc = ds.attrs.get("description", "")
                typer.echo(f"  {name:40s} {str(ds.shape):18s} {str(ds.dtype):8s} [{unit}] {desc}")
