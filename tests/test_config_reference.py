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


@pytest.mark.parametrize("name, unit", [("stiffness_n_per_mm", "N/mm"), ("damping_s_per_mm", "s/mm"),
                                        ("friction_velocity_mm_per_s", "mm/s"), ("drag_ns_per_mm2", "N·s/mm²"),
                                        ("h_w_per_m2k", "W/(m²·K)"), ("curvature_per_mm", "1/mm"),
                                        ("modes/final/natural_hz", "Hz"), ("n_per_link", ""), ("pairs_per_x", "")])
def test_compound_units_from_names(name, unit):
    """A ``_per_`` name reads numerator/denominator (the config reference showed N/mm as '1/mm', mm/s as 's')."""
    assert unit_of(name) == unit


def test_every_plausible_range_states_the_unit_its_field_name_carries():
    """The unit column (from the name) and the plausible column (plausible.RANGES) of one field agree; a name that
    carries no unit is allowed only for a dimensionless or angle-valued range."""
    from mricath_cli.plausible import RANGES

    same = {("1/mm", "rad/mm")}  # a curvature: rad is dimensionless
    bad = [(k, unit_of(k.rsplit(".", 1)[1]), r.unit) for k, r in RANGES.items()
           if unit_of(k.rsplit(".", 1)[1]) not in ("", r.unit) and (unit_of(k.rsplit(".", 1)[1]), r.unit) not in same]
    assert not bad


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
