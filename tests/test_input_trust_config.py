"""Generative fault tests of the config surfaces of issue 22 (tests/test_input_trust.py is the model).

- random catheters, each mutated once and given by file, inline and through ``--set``: every route
  gives the same outcome, a catheter or one line naming the same field with the same message;
- contact sections (simulate's ``contact``, actuate's ``contact_force``) mutated with junk and
  extremes: a config whose every float is finite, in its plausible range and whose directions
  can be normalized, or one InputError line;
- plausibility boundaries: a value just inside its range loads, just outside it stops the run
  naming the field (and loads under ``--allow-implausible``), for every range of the catheter.
"""

from __future__ import annotations

import copy
import math

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import CONFIGS
from mricath_cli import plausible
from mricath_cli.config import ActuateConfig, CatheterConfig, SimulateConfig, SynthConfig, load_config
from mricath_cli.errors import InputError

PROFILE = settings(max_examples=40, derandomize=True, deadline=None, suppress_health_check=list(HealthCheck))

EXTREME = st.sampled_from([1e308, -1e308, 5e-324, -5e-324, 1e-300, 0.0, -0.0, 1e30, -1.0, 1e-12])
JUNK = st.one_of(EXTREME, st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**6, 10**6), st.booleans(),
                 st.none(), st.sampled_from(["9.0", "5.05", "off", "yes", "rigid", "tip", "", "1e3"]),
                 st.lists(st.one_of(EXTREME, st.integers(-3, 3)), min_size=0, max_size=4))


# ---- generators --------------------------------------------------------------------------
@st.composite
def catheters(draw) -> dict:
    """A random catheter within the plausible ranges: a tube or 1–3 segments, 0–3 coil sets."""
    od = draw(st.floats(0.5, 10.0))
    sec = {"outer_diameter_mm": od, "inner_diameter_mm": draw(st.just(0.0) | st.floats(0.1, 0.8)) * od,
           "density_kg_per_mm3": draw(st.floats(5e-7, 5e-6))}
    E = draw(st.floats(0.1, 1e4))
    mat = {"youngs_modulus_mpa": E, "poisson_ratio": draw(st.floats(0.0, 0.49))}
    if draw(st.booleans()):
        body = {"tube": dict(sec, **mat, length_mm=draw(st.floats(20.0, 500.0)))}
        L = body["tube"]["length_mm"]
    else:
        segs = [dict(sec, **mat, length_mm=draw(st.floats(10.0, 200.0))) for _ in range(draw(st.integers(1, 3)))]
        body = {"segments": segs}
        L = sum(s["length_mm"] for s in segs)
    sets = []
    for i in range(draw(st.integers(0, 3))):
        sets.append({"name": f"set{i}", "s_mm": L * (i + 1) / 4, "length_mm": 0.0, "mass_kg": None,
                     "coils": [{"name": f"c{i}_{j}", "turns": draw(st.integers(1, 300)), "area_mm2": draw(st.floats(1.0, 100.0)),
                                "axis_body": ax} for j, ax in enumerate([[0, 0, 1], [1, 0, 0]])]})
    return {"name": "random", **body, "coil_sets": sets, "field": {"b0_t": [0.0, draw(st.floats(0.5, 7.0)), 0.0]},
            "gravity": {"enabled": draw(st.booleans()), "direction": [0, 0, 1], "fluid_density_kg_per_mm3": 1e-6}}


def _leaves(d, prefix=()):
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _leaves(v, prefix + (k,))
    elif isinstance(d, list) and d and isinstance(d[0], (dict, list)):
        for i, v in enumerate(d):
            yield from _leaves(v, prefix + (i,))
    else:
        yield prefix


def _set(d, path, value):
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value


def _outcome(fn):
    """('ok', config) or ('error', field relative to the catheter, message)."""
    try:
        return ("ok", fn())
    except InputError as e:
        assert "\n" not in str(e) and "Traceback" not in str(e)
        field = (e.field or "").removeprefix("catheter").lstrip(".")
        return ("error", field, e.expected)


# ---- 1. inline and --set catheters: one outcome through every route ------------------------
@PROFILE
@given(catheters(), st.data())
def test_property_catheter_routes_agree(tmp_path_factory, cat, data):
    leaves = sorted(_leaves(cat), key=str)
    path = data.draw(st.sampled_from(leaves))
    orig = cat
    for k in path:
        orig = orig[k]
    scaled = st.sampled_from([1e3, 1e-3, 10.0, 40.0, -1.0, 1e6]).map(lambda f: orig * f) \
        if isinstance(orig, float) else st.nothing()
    value = data.draw(st.one_of(scaled, scaled, JUNK))  # a unit slip or a cross-field break, or junk
    bad = copy.deepcopy(cat)
    _set(bad, path, value)
    d = tmp_path_factory.mktemp("routes")
    (d / "good.yaml").write_text(yaml.safe_dump(cat))
    (d / "bad.yaml").write_text(yaml.safe_dump(bad))
    sim = {"actuation": {"currents_a": []}, "output": {"n_samples": 11}}
    (d / "by_file.yaml").write_text(yaml.safe_dump(dict(sim, catheter="good.yaml")))
    (d / "inline_good.yaml").write_text(yaml.safe_dump(dict(sim, catheter=cat)))
    (d / "inline_bad.yaml").write_text(yaml.safe_dump(dict(sim, catheter=bad)))
    dotted = ".".join(map(str, ("catheter",) + path))
    override = f"{dotted}={yaml.safe_dump(value, default_flow_style=True).strip().removesuffix('...').strip()}"
    routes = {
        "file": lambda: load_config(CatheterConfig, d / "bad.yaml")[0],
        "inline": lambda: load_config(SimulateConfig, d / "inline_bad.yaml", [])[0].catheter,
        "--set into the file": lambda: load_config(SimulateConfig, d / "by_file.yaml", [override])[0].catheter,
        "--set inline": lambda: load_config(SimulateConfig, d / "inline_good.yaml", [override])[0].catheter,
    }
    got = {k: _outcome(fn) for k, fn in routes.items()}
    kinds = {k: v[0] for k, v in got.items()}
    assert len(set(kinds.values())) == 1, (path, value, got)
    if kinds["file"] == "ok":
        dumped = {k: v[1].model_dump() for k, v in got.items()}
        assert all(x == dumped["file"] for x in dumped.values()), (path, value)
        return
    assert len({v[1:] for v in got.values()}) == 1, (path, value, got)
    assert "valid path" not in got["file"][2]


def _break(cat: dict, how: str) -> tuple[tuple, object] | None:
    """A cross-field break that only a model validator sees: (leaf path, value), or None if it does not apply."""
    body = ("tube",) if "tube" in cat else ("segments", 0)
    sec = cat["tube"] if "tube" in cat else cat["segments"][0]
    if how == "coil_outside" and cat["coil_sets"]:
        return ("coil_sets", 0, "s_mm"), 1.5 * (sec.get("length_mm", 0) + sum(x["length_mm"] for x in cat.get("segments", [])))
    if how == "inner_not_smaller":
        return body + ("inner_diameter_mm",), sec["outer_diameter_mm"] * 1.5
    if how == "moduli_disagree":
        return body + ("shear_modulus_mpa",), sec["youngs_modulus_mpa"] * 3.0
    if how == "duplicate_coil" and cat["coil_sets"]:
        return ("coil_sets", 0, "coils", 1, "name"), cat["coil_sets"][0]["coils"][0]["name"]
    return None


@PROFILE
@given(catheters(), st.sampled_from(["coil_outside", "inner_not_smaller", "moduli_disagree", "duplicate_coil"]))
def test_property_catheter_validator_through_every_route(tmp_path_factory, cat, how):
    """A break only a model validator sees (a coil set off the catheter, ID ≥ OD, G and ν disagreeing, a coil name
    used twice) is reported with that validator's sentence through the file, inline and both --set routes."""
    hit = _break(cat, how)
    if hit is None:
        return
    path, value = hit
    bad = copy.deepcopy(cat)
    _set(bad, path, value)
    d = tmp_path_factory.mktemp("breaks")
    sim = {"actuation": {"currents_a": []}, "output": {"n_samples": 11}}
    (d / "good.yaml").write_text(yaml.safe_dump(cat))
    (d / "bad.yaml").write_text(yaml.safe_dump(bad))
    (d / "by_file.yaml").write_text(yaml.safe_dump(dict(sim, catheter="good.yaml")))
    (d / "inline_good.yaml").write_text(yaml.safe_dump(dict(sim, catheter=cat)))
    (d / "inline_bad.yaml").write_text(yaml.safe_dump(dict(sim, catheter=bad)))
    override = ".".join(map(str, ("catheter",) + path)) + "=" + yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("...").strip()
    got = [_outcome(lambda: load_config(CatheterConfig, d / "bad.yaml")[0]),
           _outcome(lambda: load_config(SimulateConfig, d / "inline_bad.yaml", [])[0]),
           _outcome(lambda: load_config(SimulateConfig, d / "by_file.yaml", [override])[0]),
           _outcome(lambda: load_config(SimulateConfig, d / "inline_good.yaml", [override])[0])]
    assert all(g[0] == "error" for g in got), got
    assert len({g[2] for g in got}) == 1, got
    words = {"coil_outside": "outside the catheter", "inner_not_smaller": "must be smaller than outer_diameter_mm",
             "moduli_disagree": "disagree", "duplicate_coil": "is used twice"}
    assert words[how] in got[0][2] and "valid path" not in got[0][2] and "Value error" not in got[0][2], got[0]


# ---- 2. contact configs: a trustworthy config or one line ----------------------------------
CONTACT_SIM = {"catheter": str(CONFIGS / "catheter.yaml"), "model": {"type": "prb", "n": 3},
               "actuation": {"currents_a": [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]]}, "output": {"n_samples": 11},
               "contact": {"surface": {"type": "plane", "point_mm": [0, 30, 0], "normal": [0, -1, 0], "stiffness_n_per_mm": 0.05},
                           "friction_coefficient": 0.0}}
CONTACT_ACT = {"catheter": str(CONFIGS / "catheter.yaml"), "model": {"type": "prb", "n": 3},
               "path": {"csv": str(CONFIGS / "contact" / "line.csv")},
               "contact_force": {"surface": {"type": "plane", "point_mm": [0, 30, 0], "normal": [0, -1, 0],
                                             "stiffness_n_per_mm": "rigid"}, "force_n": 0.004, "free_tangent": [0, 0, 1]}}
CONTACT_FIELDS = ["surface.type", "surface.point_mm", "surface.normal", "surface.radius_mm", "surface.inside",
                  "surface.stiffness_n_per_mm"]


def _trustworthy_surface(s) -> None:
    """What every solver may assume of a loaded surface."""
    assert all(math.isfinite(x) and abs(x) <= 1e4 for x in s.point_mm)
    if s.type == "plane":
        assert 1e-9 <= math.hypot(*s.normal) <= 1e9
    else:
        assert 0.1 <= s.radius_mm <= 1e4 and isinstance(s.inside, bool)
    if s.stiffness_n_per_mm != "rigid":
        assert 1e-6 <= s.stiffness_n_per_mm <= 1e6


@PROFILE
@given(st.sampled_from(["simulate", "actuate"]), st.lists(st.tuples(st.sampled_from(CONTACT_FIELDS + ["force_n", "free_tangent",
                                                                                                   "friction_coefficient"]),
                                                                   JUNK), min_size=1, max_size=3))
def test_property_contact_configs(tmp_path_factory, stage, edits):
    base, model, top = (CONTACT_SIM, SimulateConfig, "contact") if stage == "simulate" else (CONTACT_ACT, ActuateConfig, "contact_force")
    d = copy.deepcopy(base)
    for field, value in edits:
        if field == "friction_coefficient" and stage == "actuate" or field in ("force_n", "free_tangent") and stage == "simulate":
            continue
        node = d[top]
        *head, last = field.split(".")
        for k in head:
            node = node[k]
        node[last] = value
    p = tmp_path_factory.mktemp("contact") / f"{stage}.yaml"
    p.write_text(yaml.safe_dump(d))
    try:
        cfg, _ = load_config(model, p, [])
    except InputError as e:
        assert "\n" not in str(e) and str(p) in str(e) and e.field, str(e)
        return
    sec = getattr(cfg, top)
    _trustworthy_surface(sec.surface)
    if stage == "actuate":
        assert 1e-6 <= sec.force_n <= 100.0
        if sec.free_tangent is not None and sec.surface.type == "plane":
            t, n = sec.free_tangent, sec.surface.normal
            c = [t[1] * n[2] - t[2] * n[1], t[2] * n[0] - t[0] * n[2], t[0] * n[1] - t[1] * n[0]]
            assert math.hypot(*c) >= 1e-6 * math.hypot(*t) * math.hypot(*n) * 0.999
    else:
        assert sec.friction_coefficient == 0 or 1e-4 <= sec.friction_coefficient <= 5.0


# ---- 3. plausibility boundaries -----------------------------------------------------------
def _catheter_path(key: str) -> tuple | None:
    model, field = key.split(".")
    return {"TubeConfig": ("tube", field), "CoilSetConfig": ("coil_sets", 0, field),
            "CoilConfig": ("coil_sets", 0, "coils", 0, field), "FieldConfig": ("field", field),
            "GravityConfig": ("gravity", field)}.get(model)


CATHETER_RANGES = sorted(k for k in plausible.RANGES if _catheter_path(k) and k != "CoilSetConfig.s_mm"
                         and k != "CoilSetConfig.length_mm")


@PROFILE
@given(st.sampled_from(CATHETER_RANGES), st.sampled_from(["lo", "hi"]), st.sampled_from([-1, 1]),
       st.floats(1e-3, 1e3), st.booleans())
def test_property_plausibility_boundaries(tmp_path_factory, key, end, side, factor, allow):
    """Just inside a range (×(1 ± 1e-9)) loads; outside it (by a random factor) stops naming the field and the range,
    and loads under --allow-implausible unless far beyond (the hard limits)."""
    r = plausible.RANGES[key]
    edge = r.lo if end == "lo" else r.hi
    if edge is None:
        return
    inside = edge * (1 + side * 1e-9) if (end == "lo") == (side > 0) else None
    value = inside if inside is not None else (edge / (1 + factor) if end == "lo" else edge * (1 + factor))
    if key == "CoilConfig.turns":
        value = round(value)
    cat = yaml.safe_load((CONFIGS / "catheter.yaml").read_text())
    path = _catheter_path(key)
    cat["tube"]["inner_diameter_mm"] = 0.0  # let the diameters and the length move alone
    cat["tube"]["outer_diameter_mm"] = 20.0 if key == "TubeConfig.inner_diameter_mm" else cat["tube"]["outer_diameter_mm"]
    cat["coil_sets"][0]["s_mm"] = 0.0
    _set(cat, path, [0.0, value, 0.0] if r.norm else value)
    p = tmp_path_factory.mktemp("edge") / "catheter.yaml"
    p.write_text(yaml.safe_dump(cat))
    m = abs(value)
    h_lo, h_hi = r.hard_bounds()
    with plausible.allowing(allow):
        try:
            load_config(CatheterConfig, p)
            loaded = True
        except InputError as e:
            loaded = False
            msg = str(e)
    outside = (r.lo is not None and m < r.lo) or m > r.hi
    if not outside:
        assert loaded or "plausible" not in msg, msg
        return
    if allow and h_lo <= m <= h_hi:
        assert loaded or "plausible" not in msg, msg
        return
    assert not loaded and ".".join(map(str, path)) in msg and "plausible" in msg, (key, value)
    assert ("--allow-implausible" in msg) == (h_lo <= m <= h_hi), msg


# (range, stage model, shipped config, dotted path, extra overrides that let the value move alone)
STAGE_RANGES = [
    ("RodOptions.youngs_scale", SimulateConfig, "simulate_rod.yaml", "model.rod.youngs_scale", []),
    ("RodOptions.shear_scale", SimulateConfig, "simulate_rod.yaml", "model.rod.shear_scale", []),
    ("SurfaceConfig.stiffness_n_per_mm", SimulateConfig, "contact/simulate_rod.yaml", "contact.surface.stiffness_n_per_mm", []),
    ("ContactForceTargetConfig.force_n", ActuateConfig, "contact/actuate_line.yaml", "contact_force.force_n", []),
    ("ActuateSolverConfig.max_current_a", ActuateConfig, "actuate_circle.yaml", "solver.max_current_a", []),
    ("ContactConfig.friction_coefficient", SimulateConfig, "contact/simulate_rod.yaml", "contact.friction_coefficient", []),
    ("BoardConfig.square_mm", SynthConfig, "synth.yaml", "calibration.board.square_mm", []),
    ("BoardConfig.marker_mm", SynthConfig, "synth.yaml", "calibration.board.marker_mm",
     ["calibration.board.type=charuco", "calibration.board.square_mm=500"]),
    ("TankWallConfig.distance_mm", SynthConfig, "synth.yaml", "tank_wall.distance_mm",
     ["tank_wall={distance_mm: 5000, thickness_mm: 6, n_glass: 1.5, n_water: 1.333}"]),
    ("TankWallConfig.thickness_mm", SynthConfig, "synth.yaml", "tank_wall.thickness_mm",
     ["tank_wall={distance_mm: 5000, thickness_mm: 6, n_glass: 1.5, n_water: 1.333}"]),
]


@PROFILE
@given(st.sampled_from(STAGE_RANGES), st.sampled_from(["lo", "hi"]), st.booleans(),
       st.sampled_from([1e-9, 1e-3, 0.5, 10.0, 1e3, 1e6, 1e12, 1e300]), st.booleans())
def test_property_plausibility_boundaries_stage_configs(case, end, inside, factor, allow):
    """The same boundaries on the ranges that guard the solvers and OpenCV, set through --set into each stage's
    shipped config: inside loads, outside names the field (one line), far outside is refused even when allowed."""
    key, model, config, dotted, extra = case
    r = plausible.RANGES[key]
    edge = r.lo if end == "lo" else r.hi
    if edge is None:
        return
    up = (end == "lo") == inside
    value = edge * (1 + factor) if up and not inside else edge * (1 + 1e-9) if up else \
        edge * (1 - 1e-9) if inside else edge / (1 + factor)
    if key == "BoardConfig.marker_mm" and value >= 500:
        return  # a marker must stay smaller than its square
    with plausible.allowing(allow):
        try:
            load_config(model, CONFIGS / config, extra + [f"{dotted}={value!r}"])
            loaded, msg = True, ""
        except InputError as e:
            loaded, msg = False, str(e)
    assert "\n" not in msg
    h_lo, h_hi = r.hard_bounds()
    if inside or (allow and h_lo <= value <= h_hi):
        assert loaded or "plausible" not in msg, (key, value, msg)
    else:
        assert not loaded and dotted in msg and "plausible" in msg, (key, value, msg)


@pytest.mark.parametrize("key", sorted(plausible.RANGES))
def test_every_range_documented(key):
    """Each range names a unit or is dimensionless, has an ordered interval, and its text is in the reference."""
    from conftest import ROOT

    import mricath_cli.config as C

    model, field = key.split(".")
    assert field in getattr(C, model).model_fields, key
    r = plausible.RANGES[key]
    assert r.lo is None or 0 < r.lo < r.hi
    assert r.text() in (ROOT / "docs" / "config-reference.md").read_text(), key
