"""``mricath inspect FILE.h5``: provenance and datasets of an artifact, as text, JSON, a tree or a table."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ._common import jsonable, user_errors

_PROVENANCE = ("format", "kind", "schema_version", "mricath_version", "stage", "created_utc", "config_text", "config_path",
               "inputs_json")


def inspect(
    path: Path = typer.Argument(..., help="An mricath artifact (.h5)."),
    json_out: bool = typer.Option(False, "--json", help="Print the provenance, attributes and dataset list (or --show values) as JSON."),
    show: Optional[str] = typer.Option(None, "--show", metavar="DATASET", help="Print one dataset's values as a table (e.g. summary/mean_tip_error_mm)."),
    tree: bool = typer.Option(False, "--tree", help="Print the groups and datasets as a tree with shapes, units and group attributes."),
    check: bool = typer.Option(False, "--check", help="Validate every dataset against the schema (docs/artifacts.md): dtype, "
                               "shape, finiteness, ranges, identities; exit 2 with one line naming the first bad field."),
) -> None:
    """Print an artifact's kind, stage, provenance and datasets (shapes and units)."""
    with user_errors():
        from ..artifacts import check_artifact, open_artifact

        checked = check_artifact(path) if check else None  # a bad file fails before anything is printed
        with open_artifact(path) as art:
            if show is not None:
                _show(art, show, json_out)
            elif tree:
                _tree(art)
            elif json_out:
                typer.echo(_dumps(describe(art)))
            else:
                _text(art)
        if checked is not None:
            kind, n = checked
            typer.echo(f"check: {path} reads as a valid '{kind}' artifact ({n} datasets; schema check passed)", err=json_out)


def describe(art) -> dict:
    """The artifact as a JSON-able dict: provenance, other root attributes, datasets (shape, dtype, unit)."""
    from ..errors import ArtifactError

    a = {k: _py(art.attr(k)) for k in art.attrs}
    try:
        return _describe(art, a)
    except ArtifactError:
        raise
    except Exception as e:  # noqa: BLE001 - a damaged object header
        raise ArtifactError(art.path, None, f"cannot be listed ({type(e).__name__}); the file is corrupt") from None


def _describe(art, a: dict) -> dict:
    from ..artifacts import iter_datasets

    return jsonable({
        "path": str(art.path), **{k: a.get(k) for k in ("kind", "schema_version", "mricath_version", "stage", "created_utc",
                                                        "config_path")},
        "inputs": art.inputs, "config_text": a.get("config_text", ""),
        "attrs": {k: _py(v) for k, v in a.items() if k not in _PROVENANCE},
        "datasets": {name: {"shape": list(ds.shape), "dtype": str(ds.dtype), "unit": _py(ds.attrs.get("unit", "")),
                            "description": _py(ds.attrs.get("description", ""))} for name, ds in iter_datasets(art.h5)},
    })


def _py(v):
    """An attribute as JSON-able Python: bytes (a binary or opaque attribute) as UTF-8 text with the
    undecodable bytes escaped (``\\xff``), arrays as lists."""
    import numpy as np

    if isinstance(v, np.void):
        v = v.tobytes()
    if isinstance(v, (bytes, bytearray)):
        return bytes(v).decode("utf-8", "backslashreplace")
    if isinstance(v, np.ndarray):
        return [_py(x) for x in v.tolist()] if v.dtype.kind in "OSVU" else v.tolist()
    if isinstance(v, np.generic):
        return _py(v.item())
    if isinstance(v, (list, tuple)):
        return [_py(x) for x in v]
    return v


def _dumps(obj) -> str:
    import json

    return json.dumps(obj, indent=2, allow_nan=False, ensure_ascii=False)


def _text(art) -> None:
    d = describe(art)
    typer.echo(f"{art.path}: {d['kind']} artifact (schema v{d['schema_version']}), written by mricath {d['mricath_version']} "
               f"stage '{d['stage']}' at {d['created_utc']}")
    typer.echo(f"config: {d['config_path'] or '(inline)'}")
    for p, h in d["inputs"].items():
        typer.echo(f"  input {p}  sha256 {h[:16]}…")
    for k, v in d["attrs"].items():
        typer.echo(f"  attr {k} = {v}")
    typer.echo("datasets:")
    for name, ds in d["datasets"].items():
        typer.echo(f"  {name:40s} {str(tuple(ds['shape'])):18s} {ds['dtype']:8s} [{ds['unit']}] {ds['description']}")


def _tree(art) -> None:
    import h5py

    typer.echo(f"{art.path} ({art.kind})")

    def walk(g, indent: str) -> None:
        keys = list(g.keys())
        for i, k in enumerate(keys):
            obj = g[k]
            last = i == len(keys) - 1
            branch, cont = ("└── ", "    ") if last else ("├── ", "│   ")
            if isinstance(obj, h5py.Group):
                attrs = ", ".join(f"{a}={_py(v)}" for a, v in obj.attrs.items())
                typer.echo(f"{indent}{branch}{k}/" + (f"  ({attrs})" if attrs else ""))
                walk(obj, indent + cont)
            else:
                unit = _py(obj.attrs.get("unit", ""))
                typer.echo(f"{indent}{branch}{k}  {tuple(obj.shape)} {obj.dtype}" + (f" [{unit}]" if unit else ""))

    walk(art.h5, "")


def _show(art, name: str, json_out: bool) -> None:
    """One dataset's values: a table (rows = first axis; columns from a ``columns`` attribute when present)."""
    import json

    import numpy as np

    from ..errors import ArtifactError

    if name not in art.h5 or not hasattr(art.h5[name], "shape"):
        raise ArtifactError(art.path, name, "no such dataset (see `mricath inspect --tree`)")
    ds = art.h5[name]
    arr = art.array(name)
    unit = _py(ds.attrs.get("unit", ""))
    cols_attr = _py(ds.attrs.get("columns", ""))
    columns = json.loads(cols_attr) if isinstance(cols_attr, str) and cols_attr.startswith("[") else None
    if json_out:
        typer.echo(_dumps(jsonable({"dataset": name, "shape": list(arr.shape), "unit": unit, "columns": columns,
                                    "values": arr.tolist()})))
        return
    typer.echo(f"{name}  shape {arr.shape}  [{unit}]")
    if arr.ndim == 0:
        typer.echo(f"  {arr.item()}")
        return
    rows = arr.reshape(arr.shape[0], -1) if arr.ndim >= 2 else arr[:, None]
    if columns is None or len(columns) != rows.shape[1]:
        columns = [str(j) for j in range(rows.shape[1])] if arr.ndim >= 2 else ["value"]
        if arr.ndim > 2:
            columns = [",".join(map(str, ix)) for ix in np.ndindex(*arr.shape[1:])]

    def fmt(v) -> str:
        return f"{v:.6g}" if isinstance(v, (float, np.floating)) else str(v)

    cells = [[str(i)] + [fmt(v) for v in r] for i, r in enumerate(rows)]
    header = ["index"] + list(columns)
    w = [max(len(header[j]), *(len(c[j]) for c in cells)) for j in range(len(header))]
    typer.echo("  ".join(h.rjust(w[j]) for j, h in enumerate(header)))
    for c in cells:
        typer.echo("  ".join(x.rjust(w[j]) for j, x in enumerate(c)))
