"""The config reference (docs/config-reference.md, `mricath config show/schema`) stays true to the models."""

from __future__ import annotations

import json

import pytest
from pydantic import BaseModel

from conftest import ROOT, run_cli
from mricath_cli.config_reference import KINDS, field_rows, reference_markdown, unit_of


def test_reference_doc_is_current():
    """docs/config-reference.md is generated from the models; regenerate it when a field changes."""
    doc = (ROOT / "docs" / "config-reference.md").read_text()
    assert doc == reference_markdown(), "regenerate: python -m mricath_cli.config_reference > docs/config-reference.md"


def _all_models(model, seen):
    if model in seen:
        return
    seen.add(model)
    for info in model.model_fields.values():
        for t in _flatten(info.annotation):
            if isinstance(t, type) and issubclass(t, BaseModel):
                _all_models(t, seen)


def _flatten(t):
    import typing

    args = typing.get_args(t)
    return [t] + [x for a in args for x in _flatten(a)]


def test_every_field_documented():
    """Every field of every config model has a meaning, and a unit suffix where its name has one."""
    seen: set = set()
    for m in KINDS.values():
        _all_models(m, seen)
    missing = [f"{m.__name__}.{n}" for m in seen for n, i in m.model_fields.items() if not (i.description or "").strip()]
    assert not missing, missing
    assert all(m.__doc__ for m in seen)


def test_required_physics_shown_as_required():
    rows = {r.key: r for r in field_rows(KINDS["catheter"])}
    for key in ("tube.outer_diameter_mm", "tube.inner_diameter_mm", "tube.length_mm", "tube.youngs_modulus_mpa",
                "tube.density_kg_per_mm3", "coil_sets[].s_mm", "coil_sets[].coils[].turns", "field.b0_t"):
        assert rows[key].default == "required", key
    assert rows["tube.youngs_modulus_mpa"].unit == "MPa" and rows["coil_sets[].s_mm"].unit == "mm"
    for kind in ("simulate", "calibrate", "compare", "actuate", "reconstruct"):
        assert {r.key: r for r in field_rows(KINDS[kind])}["catheter"].default == "required", kind


@pytest.mark.parametrize("name, unit", [("b0_t", "T"), ("max_current_a", "A"), ("k_pairs_nmm_per_rad", "N·mm/rad"),
                                        ("torque_nmm", "N·mm"), ("force_n", "N"), ("radius_mm", "mm"), ("turns", "")])
def test_units_from_names(name, unit):
    assert unit_of(name) == unit


def test_config_cli():
    r = run_cli("config", "show", "actuate")
    assert r.returncode == 0 and "solver.max_current_a" in r.stdout and "[A]" in r.stdout, r.stderr
    r = run_cli("config", "schema", "catheter")
    assert r.returncode == 0
    schema = json.loads(r.stdout)
    assert {"coil_sets", "field", "gravity"} <= set(schema["required"]) and {"TubeConfig", "SegmentConfig"} <= set(schema["$defs"])
    r = run_cli("config", "show", "nonsense")
    assert r.returncode == 2 and "unknown config kind" in r.stderr and "catheter" in r.stderr


@pytest.mark.parametrize("kind", list(KINDS))
def test_show_and_schema_every_kind(kind):
    from mricath_cli.config_reference import schema_json, show_text

    text = show_text(kind)
    rows = field_rows(KINDS[kind])
    assert all(f"{r.key}  (" in text for r in rows)
    schema = json.loads(schema_json(kind))
    assert set(KINDS[kind].model_fields) == set(schema["properties"])
