"""The config reference, generated from the pydantic models of :mod:`mricath_cli.config`.

``mricath config show KIND`` prints it for one kind of YAML file, ``mricath config schema
KIND`` prints that kind's JSON Schema, and ``docs/config-reference.md`` is
:func:`reference_markdown` (a test keeps the file equal to it).
"""

from __future__ import annotations

import json
import types
import typing
from dataclasses import dataclass
from pathlib import Path

from pydantic import BaseModel
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

from .. import config as C
from ..plausible import RANGES
from ..units import unit_of

KINDS: dict[str, type[BaseModel]] = {
    "catheter": C.CatheterConfig,
    "loads": C.LoadSetConfig,
    "prb-params": C.PRBParamsFile,
    "simulate": C.SimulateConfig,
    "synth": C.SynthConfig,
    "reconstruct": C.ReconstructConfig,
    "calibrate": C.CalibrateConfig,
    "compare": C.CompareConfig,
    "actuate": C.ActuateConfig,
    "control": C.ControlConfig,
    "report": C.ReportConfig,
    "identify": C.IdentifyConfig,
    "sweep": C.SweepConfig,
    "workspace": C.WorkspaceConfig,
}
"""Every kind of YAML file mricath reads, by the name ``mricath config show`` takes."""

EXAMPLES = {
    "catheter": "configs/catheter.yaml (the paper's prototype, a uniform tube), configs/examples/catheter_two_segments.yaml "
                "(two segments, two coil sets), configs/examples/catheter_two_sets.yaml",
    "loads": "configs/loads/table1.yaml",
    "prb-params": "configs/prb_3r_star_paper.yaml",
    "simulate": "configs/simulate_demo.yaml, configs/simulate_rod.yaml",
    "synth": "configs/synth.yaml",
    "reconstruct": "configs/reconstruct.yaml",
    "calibrate": "configs/calibrate_3r.yaml, configs/examples/calibrate_3r.yaml (Table I rescaled to another catheter)",
    "compare": "configs/compare.yaml",
    "actuate": "configs/actuate_circle.yaml",
    "control": "configs/control_prototype.yaml, configs/examples/control.yaml (two segments, two coil sets)",
    "report": "configs/report.yaml",
    "identify": "configs/identify.yaml",
    "sweep": "configs/sweeps/tolerance.yaml, configs/sweeps/design_coil_position_calibrate.yaml",
    "workspace": "configs/workspace_prototype.yaml, configs/examples/workspace.yaml",
}

_REFERENCED = {C.CatheterConfig: "catheter", C.LoadSetConfig: "loads", C.SimulateConfig: "simulate"}


@dataclass
class FieldRow:
    """One documented field: dotted key, type, unit, default ('required' if none) and meaning."""

    key: str
    type: str
    unit: str
    default: str
    meaning: str
    plausible: str = ""


def _members(t) -> list:
    if typing.get_origin(t) is typing.Annotated:
        return _members(typing.get_args(t)[0])
    if typing.get_origin(t) in (typing.Union, types.UnionType):
        return [m for a in typing.get_args(t) for m in _members(a)]
    return [t]


def _constraints(meta) -> str:
    ops = {"gt": ">", "ge": "≥", "lt": "<", "le": "≤", "min_length": "len ≥", "max_length": "len ≤"}
    out = []
    flat = [x for m in meta for x in (m.metadata if isinstance(m, FieldInfo) else [m])]
    for m in flat:
        for attr, op in ops.items():
            v = getattr(m, attr, None)
            if v is not None:
                out.append(f"{op} {v:g}" if isinstance(v, float) else f"{op} {v}")
    return ", ".join(out)


def type_name(t) -> str:
    """A short readable name of an annotation (``float > 0``, ``path | catheter``, ``list[float]``)."""
    if typing.get_origin(t) is typing.Annotated:
        base, *meta = typing.get_args(t)
        c = _constraints(meta)
        return type_name(base) + (f" {c}" if c else "")
    if t is type(None):
        return "null"
    if isinstance(t, type) and issubclass(t, BaseModel):
        return _REFERENCED.get(t, "section")
    if t is Path:
        return "path"
    origin = typing.get_origin(t)
    if origin in (typing.Union, types.UnionType):
        return " | ".join(type_name(a) for a in typing.get_args(t))
    if origin is typing.Literal:
        return " | ".join(repr(a) for a in typing.get_args(t))
    if origin in (list, tuple, dict):
        args = typing.get_args(t)
        if origin is tuple and args and all(a is args[0] for a in args):
            return f"[{len(args)} × {type_name(args[0])}]"
        inner = ", ".join(type_name(a) for a in args if a is not Ellipsis)
        return f"{origin.__name__}[{inner}]"
    return getattr(t, "__name__", str(t))


def _default(info) -> str:
    if info.is_required():
        return "required"
    v = info.default_factory() if info.default_factory is not None else info.default
    if isinstance(v, BaseModel):
        return "(section defaults)"
    if isinstance(v, list) and v and isinstance(v[0], BaseModel):
        return json.dumps([x.model_dump(mode="json", exclude_defaults=True) for x in v])
    if isinstance(v, Path):
        return str(v)
    return json.dumps(v) if v is None or isinstance(v, (bool, list, tuple, dict)) else repr(v)


def field_rows(model: type[BaseModel], prefix: str = "", top: bool = True) -> list[FieldRow]:
    """Every field of ``model``, nested sections flattened as ``a.b`` and list items as ``a[].b``.

    A section that is a kind of its own (catheter, loads, simulate) is referred to, not repeated.
    """
    rows = []
    for name, info in model.model_fields.items():
        key = prefix + name
        c = _constraints(info.metadata)
        r = RANGES.get(f"{model.__name__}.{name}")
        rows.append(FieldRow(key, type_name(info.annotation) + (f" {c}" if c else ""), unit_of(name), _default(info),
                             " ".join((info.description or "").split()), r.text() if r is not None else ""))
        for m in _members(info.annotation):
            is_list = typing.get_origin(m) in (list,)
            items = [x for a in typing.get_args(m) for x in _members(a)] if is_list else [m]
            for it in items:
                if isinstance(it, type) and issubclass(it, BaseModel) and it not in _REFERENCED:
                    rows += field_rows(it, key + ("[]." if is_list else "."), top=False)
    return rows


def _doc(model: type[BaseModel]) -> str:
    return typing.cast(str, model.__doc__ or "").strip()


def show_text(kind: str) -> str:
    """The terminal listing of one kind: every field with its type, unit, default and meaning."""
    model = KINDS[kind]
    lines = [f"{kind}: {_doc(model).splitlines()[0]}", f"  examples: {EXAMPLES[kind]}", ""]
    for r in field_rows(model):
        unit = f" [{r.unit}]" if r.unit else ""
        lines.append(f"{r.key}  ({r.type}){unit}  default: {r.default}" + (f"  plausible: {r.plausible}" if r.plausible else ""))
        lines.append(f"    {r.meaning}")
    return "\n".join(lines) + "\n"


def schema_json(kind: str) -> str:
    """The JSON Schema of one kind (pydantic's, validation mode)."""
    return json.dumps(KINDS[kind].model_json_schema(), indent=2, ensure_ascii=False) + "\n"


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def reference_markdown() -> str:
    """``docs/config-reference.md``: every kind, every field (generated; do not edit by hand)."""
    out = [
        "# Config reference",
        "",
        "<!-- Generated from the pydantic models in mricath_cli/config.py by mricath_cli/config_reference.py;",
        "     regenerate with `python -m mricath_cli.config_reference > docs/config-reference.md`"
        " (tests/test_config_reference.py checks it). -->",
        "",
        "Every YAML file mricath reads, every field with its type, unit, default and meaning.",
        "The same listing is printed by `mricath config show KIND`; `mricath config schema KIND`",
        "prints the JSON Schema. Units are in the field names (`_mm`, `_n`, `_nmm`, `_a`, `_t`, `_mpa`,",
        "`_rad`; docs/conventions.md). **required** fields have no default: nothing physical is assumed.",
        "",
        "Conventions that hold everywhere:",
        "",
        "- Unknown keys, wrong types, NaN and infinite values are errors (exit 2, naming the file and the field).",
        "  A number or a boolean in quotes (`\"9.0\"`, `\"off\"`) is text, not a number or a boolean: an error, as are",
        "  `yes`/`no`/`on`/`off` (YAML 1.2 booleans are only `true`/`false`), a boolean for a number and 0/1 for a boolean.",
        "- *plausible*: the range outside which a value is taken for a unit slip (a length in metres, E in Pa, a density",
        "  in kg/m³, B0 in gauss, currents in mA): the run stops (exit 2) with one line naming the field and the likely",
        "  slip. `--allow-implausible` (every stage; or `MRICATH_ALLOW_IMPLAUSIBLE=1`) runs it anyway, with a warning,",
        "  and records each such value in the artifact's `allow_implausible` attribute. Far beyond the range (by",
        "  default 10⁹ times; for a few fields the solvers' own limits), a value is refused even then. ‖v‖: the norm of",
        "  a vector. The table is `RANGES` in mricath_cli/plausible.py.",
        "- Relative paths are relative to the file they are written in; paths given with `--set` are relative",
        "  to the current directory.",
        "- A field typed `path | catheter` (or `| loads`) takes a file name or the section inline.",
        "- `--set key.sub=value` (and `MRICATH_SET=\"a=1;b=2\"`) override any field for one run, also inside a",
        "  file the config names: `--set catheter.tube.youngs_modulus_mpa=8`. Values are read as YAML 1.2",
        "  (`1e1` is a number, `[1, 2]` a list, `null` clears). The artifact's `config_text` records them.",
        "- Coil names are unique across all coil sets. A currents CSV has exactly one column `<coil>_a` per",
        "  coil (A), plus optionally `time_index` / `time_s`; any other column is an error.",
        "- A load's or calibration point's `at` is `tip`, `coil_set` (the first set), `coil_set:<name>` or an",
        "  arc length in mm.",
        "- Fig. 6 of `compare` (overlays on the raw frames) needs both `figures.rig` and `figures.frames_dir`.",
        "",
        "Kinds: " + ", ".join(f"[`{k}`](#{k})" for k in KINDS) + ".",
        "",
    ]
    for kind, model in KINDS.items():
        out += [f"## {kind}", "", _doc(model), "", f"Examples: {EXAMPLES[kind]}.", "",
                "| field | type | unit | default | plausible | meaning |", "|---|---|---|---|---|---|"]
        for r in field_rows(model):
            out.append(f"| `{r.key}` | {_cell(r.type)} | {r.unit} | {_cell(r.default)} | {_cell(r.plausible)} | {_cell(r.meaning)} |")
        out.append("")
    return "\n".join(out)


if __name__ == "__main__":  # pragma: no cover
    print(reference_markdown(), end="")
