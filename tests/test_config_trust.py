"""Issue 22, the config's part: one message through every route, plausible ranges with unit-slip hints,
bounds on every float that reaches a solver or OpenCV, loose scalars refused, output details.

One named test per finding (each failed before its fix); the generative tests are in
tests/test_input_trust_config.py.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import yaml

from conftest import CONFIGS, run_cli
from mricath_cli import plausible
from mricath_cli.config import (ActuateConfig, CatheterConfig, IdentifyConfig, ReconstructConfig, SimulateConfig, SynthConfig,
                                load_config)
from mricath_cli.errors import InputError


def one_line_error(r, *needles: str) -> None:
    """Exit 2, exactly one line on stderr, no traceback, mentioning every needle."""
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    for n in needles:
        assert n in lines[0], (n, lines[0])


def refused(model, path, overrides=(), *needles) -> str:
    """``load_config`` raises one InputError mentioning every needle; returns its text."""
    with pytest.raises(InputError) as e:
        load_config(model, path, list(overrides))
    text = str(e.value)
    assert "\n" not in text
    for n in needles:
        assert n in text, (n, text)
    return text


@pytest.fixture
def work(tmp_path):
    shutil.copy(CONFIGS / "catheter.yaml", tmp_path / "catheter.yaml")
    (tmp_path / "sim.yaml").write_text("catheter: catheter.yaml\nactuation: {currents_a: [[0.0, 0.0, 0.0]]}\n"
                                       "output: {n_samples: 11}\n")
    cat = yaml.safe_load((CONFIGS / "catheter.yaml").read_text())
    (tmp_path / "inline.yaml").write_text(yaml.safe_dump({"catheter": cat, "actuation": {"currents_a": [[0.0, 0.0, 0.0]]},
                                                          "output": {"n_samples": 11}}))
    return tmp_path


# ---- item 4: the same message through every route -------------------------------------------
COIL_OUTSIDE = "coil_sets.0.s_mm = 999.0 lies outside the catheter [0, 101.35] mm"


def test_route_file_inline_set_env_same_message(work, monkeypatch):
    """A catheter by file, inline, through --set and through MRICATH_SET: the validator's own sentence."""
    bad = yaml.safe_load((work / "catheter.yaml").read_text())
    bad["coil_sets"][0]["s_mm"] = 999
    (work / "bad.yaml").write_text(yaml.safe_dump(bad))
    texts = [refused(CatheterConfig, work / "bad.yaml", (), COIL_OUTSIDE)]
    data = yaml.safe_load((work / "inline.yaml").read_text())
    data["catheter"] = bad
    (work / "inline_bad.yaml").write_text(yaml.safe_dump(data))
    texts.append(refused(SimulateConfig, work / "inline_bad.yaml", (), COIL_OUTSIDE))
    texts.append(refused(SimulateConfig, work / "sim.yaml", ["catheter.coil_sets.0.s_mm=999"], COIL_OUTSIDE))
    texts.append(refused(SimulateConfig, work / "inline.yaml", ["catheter.coil_sets.0.s_mm=999"], COIL_OUTSIDE))
    monkeypatch.setenv("MRICATH_SET", "catheter.coil_sets.0.s_mm=999")
    texts.append(refused(SimulateConfig, work / "sim.yaml", [], COIL_OUTSIDE))
    assert not any("valid path" in t or "Value error" in t for t in texts), texts


def test_route_set_into_catheter_cli_one_line(work):
    r = run_cli("simulate", work / "sim.yaml", "-o", work / "o.h5", "--set", "catheter.coil_sets.0.s_mm=999")
    one_line_error(r, COIL_OUTSIDE)
    assert not (work / "o.h5").exists()


# ---- item 5: plausibility ranges and unit slips ---------------------------------------------
@pytest.mark.parametrize("override, needles", [
    ("catheter.tube.youngs_modulus_mpa=5.05e6", ["catheter.tube.youngs_modulus_mpa", "E = 5.05e+06 MPa: did you give Pa?"]),
    ("catheter.tube.length_mm=0.10135", ["catheter.tube.length_mm", "did you give metres?"]),
    ("catheter.tube.outer_diameter_mm=0.00318", ["outer_diameter_mm", "did you give metres?"]),
    ("catheter.tube.density_kg_per_mm3=1120", ["density_kg_per_mm3", "did you give kg/m³?"]),
    ("catheter.tube.density_kg_per_mm3=1.12", ["density_kg_per_mm3", "did you give g/cm³?"]),
    ("catheter.field.b0_t=[0, 1299, 0]", ["catheter.field.b0_t", "|B0| = 1299 T", "mT"]),
    ("catheter.field.b0_t=[0, 30000, 0]", ["catheter.field.b0_t", "gauss"]),
    ("actuation.currents_a=[[150, 0, 0]]", ["actuation.currents_a", "current = 150 A: did you give mA?"]),
    ("catheter.gravity.fluid_density_kg_per_mm3=1000", ["fluid_density_kg_per_mm3", "kg/m³"]),
    ("catheter.coil_sets.0.coils.0.area_mm2=1.555e-05", ["area_mm2", "m²"]),
])
def test_plausible_unit_slip_named(work, override, needles):
    text = refused(SimulateConfig, work / "sim.yaml", [override], *needles)
    assert "--allow-implausible" in text


def test_plausible_defaults_and_examples_pass():
    """Every shipped config loads within its plausible ranges (the ranges fit real catheters and rigs)."""
    from mricath_cli.config_reference import KINDS

    shipped = {"catheter": ["catheter.yaml", "examples/catheter_two_segments.yaml", "examples/catheter_two_sets.yaml"],
               "simulate": ["simulate_demo.yaml", "simulate_rod.yaml", "contact/simulate_rod.yaml"],
               "synth": ["synth.yaml"], "actuate": ["actuate_circle.yaml", "contact/actuate_line.yaml"],
               "calibrate": ["calibrate_3r.yaml"], "compare": ["compare.yaml"], "reconstruct": ["reconstruct.yaml"],
               "identify": ["identify.yaml"], "report": ["report.yaml"], "prb-params": ["prb_3r_star_paper.yaml"],
               "loads": ["loads/table1.yaml"],
               "sweep": ["sweeps/tolerance.yaml", "sweeps/design_coil_position_calibrate.yaml",
                         "sweeps/design_coil_position_actuate.yaml"]}
    for kind, files in shipped.items():
        for f in files:
            load_config(KINDS[kind], CONFIGS / f, [])


def test_plausible_boundaries_inclusive():
    """A value at either end of its range passes; just beyond it is caught (each range, generated from the table)."""
    for key, r in plausible.RANGES.items():
        lo = r.lo if r.lo is not None else 0.0
        for v in (lo, r.hi):
            x = [v, 0.0, 0.0] if r.norm else v
            assert plausible.problem(r, x) is None, (key, v)
        beyond = [r.hi * 1.001, 0.0, 0.0] if r.norm else r.hi * 1.001
        assert plausible.problem(r, beyond) is not None, key
        if r.lo is not None and not r.norm:
            assert plausible.problem(r, r.lo * 0.999) is not None, key


def test_allow_implausible_runs_and_is_recorded(work):
    r = run_cli("simulate", work / "sim.yaml", "-o", work / "o.h5", "--set", "catheter.tube.youngs_modulus_mpa=2e5",
                "--allow-implausible")
    assert r.returncode == 0, r.stderr
    assert "warning:" in r.stderr and "youngs_modulus_mpa" in r.stderr
    import h5py

    with h5py.File(work / "o.h5") as f:
        notes = json.loads(f.attrs["allow_implausible"])
    assert len(notes) == 1 and notes[0].startswith("catheter.tube.youngs_modulus_mpa: E = 200000 MPa")


def test_allow_implausible_on_every_stage():
    from typer.testing import CliRunner

    from mricath_cli.main import COMMANDS, app

    for name, _, _ in COMMANDS:
        if name == "inspect":
            continue
        r = CliRunner().invoke(app, [name, "--help"], env={"COLUMNS": "200"})
        assert r.exit_code == 0 and "--allow-implausible" in r.output, name


def test_currents_csv_in_milliamps(work):
    (work / "cur.csv").write_text("axial_a,side_x_a,side_y_a\n0,0,0\n120,0,0\n")
    (work / "s.yaml").write_text("catheter: catheter.yaml\nactuation: {currents_csv: cur.csv}\n")
    r = run_cli("simulate", work / "s.yaml", "-o", work / "o.h5")
    one_line_error(r, "cur.csv", "axial_a", "did you give mA?")


# ---- strings refused where numbers or booleans are expected ---------------------------------
@pytest.mark.parametrize("override, needle", [
    ('catheter.tube.youngs_modulus_mpa="9.0"', "expected a number, got '9.0'"),
    ('catheter.tube.youngs_modulus_mpa="5.05"', "expected a number, got '5.05'"),
    ("catheter.gravity.enabled=off", "expected true or false, got 'off'"),
    ('catheter.gravity.enabled="yes"', "expected true or false, got 'yes'"),
    ("catheter.gravity.enabled=1", "expected true or false, got 1"),
    ("catheter.tube.youngs_modulus_mpa=true", "expected a number, got True"),
    ('catheter.field.b0_t=[0, "3", 0]', "catheter.field.b0_t.1"),
    ('actuation.currents_a=[[0, "0.1", 0]]', "actuation.currents_a.0.1"),
    ('solver.max_iter="60"', "solver.max_iter"),
])
def test_loose_scalars_refused(work, override, needle):
    refused(SimulateConfig, work / "sim.yaml", [override], needle)


def test_loose_scalars_any_typed_fields_take_every_scalar():
    """A field typed Any (a sweep's grid levels) takes numbers, strings and booleans as written."""
    from mricath_cli.config import SweepConfig, parse_config

    cfg = parse_config(SweepConfig, {"stage": "simulate", "base": "sim.yaml", "design": {"kind": "grid"},
                                     "parameters": [{"path": "model.n", "values": [3, "6", True, 2.5]}],
                                     "collect": [{"name": "x", "dataset": "tip/position_mm"}]}, "t")
    assert cfg.parameters[0].values == [3, "6", True, 2.5]


def test_loose_scalars_in_the_file(work):
    text = (work / "catheter.yaml").read_text().replace("youngs_modulus_mpa: 5.05", 'youngs_modulus_mpa: "5.05"')
    (work / "catheter.yaml").write_text(text)
    refused(CatheterConfig, work / "catheter.yaml", (), "tube.youngs_modulus_mpa", "quotes make it text")


# ---- extremes: every float that reaches a solver or OpenCV ----------------------------------
def _actuate(tmp_path) -> Path:
    d = tmp_path / "contact"
    shutil.copytree(CONFIGS / "contact", d)
    for f in ("catheter.yaml", "prb_3r_star_paper.yaml"):
        shutil.copy(CONFIGS / f, tmp_path / f)
    return d / "actuate_line.yaml"


@pytest.mark.parametrize("override, needle", [
    ("model.rod.youngs_scale=1e308", "rod.youngs_scale"),
    ("model.rod.youngs_scale=1e-300", "rod.youngs_scale"),
    ("model.rod.shear_scale=1e-300", "rod.shear_scale"),
    ("contact_force.surface.stiffness_n_per_mm=1e308", "contact stiffness"),
    ("contact_force.surface.normal=[0, -5e-324, 0]", "cannot be normalized"),
    ("contact_force.surface.normal=[0, -1e308, 1e308]", "cannot be normalized"),
    ("contact_force.force_n=1e308", "contact force"),
    ("contact_force.free_tangent=[0, 2, 0]", "lies along the surface normal"),
    ("contact_force.free_tangent=[0, 1, 1e-9]", "lies along the surface normal"),
])
def test_extremes_actuate_contact(tmp_path, override, needle):
    text = refused(ActuateConfig, _actuate(tmp_path), [override], needle)
    assert "beyond what the solvers take" in text or "plausible" not in text


def test_extremes_refused_even_when_allowed(tmp_path):
    with plausible.allowing(True):
        refused(ActuateConfig, _actuate(tmp_path), ["model.rod.youngs_scale=1e-300"], "beyond what the solvers take")


_WALL = "tank_wall={distance_mm: %s, thickness_mm: %s, n_glass: 1.5, n_water: 1.333}"


@pytest.mark.parametrize("sets, needle", [
    (["calibration.board.type=charuco", "calibration.board.marker_mm=1e-300"], "marker_mm"),
    (["calibration.board.type=charuco", "calibration.board.marker_mm=3", "calibration.board.square_mm=1e308"], "square_mm"),
    ([_WALL % ("1e308", "6")], "tank-wall distance"),
    ([_WALL % ("5000", "1e308")], "tank-wall thickness"),
])
def test_extremes_synth_board_and_wall(sets, needle):
    refused(SynthConfig, CONFIGS / "synth.yaml", sets, needle, "beyond what the solvers take")


def test_extremes_reconstruct_tank_wall():
    refused(ReconstructConfig, CONFIGS / "reconstruct.yaml",
            ["tank_wall={distance_mm: 5000, thickness_mm: 1e308, n_glass: 1.5, n_water: 1.333}"], "tank_wall.thickness_mm")


def test_identify_negative_modulus_bounds_one_line():
    refused(IdentifyConfig, CONFIGS / "identify.yaml", ["parameters.E_mpa.bounds=[-1, 10]"],
            "E_mpa.bounds", "must be > 0")
    refused(IdentifyConfig, CONFIGS / "identify.yaml", ["parameters.G_mpa.initial=-2"], "G_mpa.initial")


def test_identify_empty_frames_blamed_on_the_config():
    text = refused(IdentifyConfig, CONFIGS / "identify.yaml", ["fit.frames=[]"], "fit.frames", "is empty")
    assert "shapes_measured.h5" not in text


# ---- output details -------------------------------------------------------------------------
def test_json_error_document_on_failure(work):
    r = run_cli("simulate", work / "sim.yaml", "-o", work / "o.h5", "--json", "--set", "catheter.tube.length_mm=-1")
    assert r.returncode == 2
    doc = json.loads(r.stdout)
    assert doc["exit_code"] == 2 and doc["stage"] == "simulate" and "catheter.tube.length_mm" in doc["error"]
    assert len([x for x in r.stderr.splitlines() if x.strip()]) == 1


def test_json_error_document_every_stage(tmp_path):
    """Every stage command with --json prints one JSON error document when its config is missing."""
    from typer.testing import CliRunner

    from mricath_cli.main import COMMANDS, app

    for name, _, _ in COMMANDS:
        args = [name, str(tmp_path / "missing.yaml"), "--json"]
        if name != "inspect":
            args += ["-o", str(tmp_path / f"{name}.out")]
        r = CliRunner().invoke(app, args)
        assert r.exit_code == 2, (name, r.output)
        doc = json.loads(r.stdout)
        assert doc["exit_code"] == 2 and "missing.yaml" in doc["error"], name


def test_json_safe_non_utf8_names(tmp_path):
    """A file name that is not UTF-8 reaches --json as the escape \\xff, never as a raw byte."""
    import os

    d = os.fsencode(tmp_path) + b"/caf\xff"
    os.mkdir(d)
    shutil.copy(CONFIGS / "catheter.yaml", os.fsdecode(d + b"/catheter.yaml"))
    Path(os.fsdecode(d + b"/sim.yaml")).write_text("catheter: catheter.yaml\nactuation: {currents_a: [[0, 0, 0]]}\n"
                                                   "output: {n_samples: 11}\n")
    import subprocess
    import sys

    for extra in ([], ["--set", "catheter.tube.length_mm=-1"]):
        r = subprocess.run([sys.executable, "-m", "mricath_cli", "simulate", d + b"/sim.yaml", "-o", d + b"/o.h5", "--json",
                            *extra], capture_output=True)
        assert b"\xff" not in r.stdout
        doc = json.loads(r.stdout.decode("utf-8"))
        text = json.dumps(doc)
        assert "caf\\\\xff" in text, text


def test_inspect_json_binary_attribute(work):
    import h5py
    import numpy as np

    from mricath_cli.artifacts import Provenance, write_shape_set
    from test_input_trust import shape_set

    write_shape_set(work / "m.h5", shape_set(), Provenance("test"))
    with h5py.File(work / "m.h5", "r+") as f:
        f.attrs["blob"] = np.void(b"\xff\x00\x01")
        f.attrs["raw"] = np.bytes_(b"\xff\xfe")
        f.attrs["names"] = np.array([b"\xff", b"a"])
    for args in (["--json"], [], ["--tree"]):
        r = run_cli("inspect", work / "m.h5", *args)
        assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    doc = json.loads(run_cli("inspect", work / "m.h5", "--json").stdout)
    assert doc["attrs"]["blob"].startswith("\\xff") and doc["attrs"]["names"] == ["\\xff", "a"]


# ---- item 8: labels and messages ------------------------------------------------------------
def test_config_show_help_lists_every_kind():
    from typer.testing import CliRunner

    from mricath_cli.config_reference import KINDS
    from mricath_cli.main import app

    r = CliRunner().invoke(app, ["config", "show", "--help"], env={"COLUMNS": "300"})
    assert r.exit_code == 0
    for kind in KINDS:
        assert kind in r.output, kind
    assert {"identify", "sweep"} <= set(KINDS)


def test_sweep_config_in_reference():
    from conftest import ROOT

    doc = (ROOT / "docs" / "config-reference.md").read_text()
    assert "## sweep" in doc and "`design.kind`" in doc


def test_short_csv_row_message(work):
    (work / "cur.csv").write_text("time_index,axial_a,side_x_a,side_y_a\n0,0,0,0\n1,0.1,0,0\n2,0.1\n")
    (work / "s.yaml").write_text("catheter: catheter.yaml\nactuation: {currents_csv: cur.csv}\n")
    r = run_cli("simulate", work / "s.yaml", "-o", work / "o.h5")
    one_line_error(r, "row 3: column side_x_a is empty")
    assert "np.float64" not in r.stderr


@pytest.mark.parametrize("n", [250, 253, 255])
def test_long_output_names_fit_the_temporary_name(tmp_path, n):
    """A legal 250–255-byte output name works: the temporary name beside it is cut to fit the limit."""
    from mricath_cli.artifacts import Provenance, atomic_dir, atomic_path, write_shape_set
    from test_input_trust import shape_set

    name = "é" * ((n - 3) // 2) + "a" * ((n - 3) % 2) + ".h5"  # multi-byte characters: cut at a character boundary
    assert len(name.encode()) == n
    write_shape_set(tmp_path / name, shape_set(), Provenance("t"))
    assert (tmp_path / name).is_file()
    with atomic_path(tmp_path / ("b" * (n - 4) + ".csv")) as tmp:
        tmp.write_text("x\n")
    with atomic_dir(tmp_path / ("d" * n)) as d:
        (d / "f.txt").write_text("x")
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []
    assert (tmp_path / ("d" * n) / "f.txt").is_file()


def test_synth_folder_with_a_directory_symlink_refused_up_front(tmp_path):
    """A symlink inside the synth output folder: one line before any rendering (no frames rendered, nothing changed)."""
    out = tmp_path / "exp"
    (tmp_path / "elsewhere").mkdir()
    out.mkdir()
    (out / "frames_link").symlink_to(tmp_path / "elsewhere", target_is_directory=True)
    r = run_cli("synth", CONFIGS / "synth.yaml", "-o", out)
    one_line_error(r, "frames_link", "symbolic link")
    assert "frames" not in r.stderr.replace("frames_link", "")  # no progress of a rendering
    assert sorted(p.name for p in out.iterdir()) == ["frames_link"] and not list((tmp_path / "elsewhere").iterdir())


def test_allow_implausible_from_the_environment(work, monkeypatch):
    monkeypatch.setenv("MRICATH_ALLOW_IMPLAUSIBLE", "1")
    cfg, _ = load_config(SimulateConfig, work / "sim.yaml", ["catheter.tube.length_mm=3000", "catheter.coil_sets.0.s_mm=10"])
    assert cfg.catheter is not None
    monkeypatch.delenv("MRICATH_ALLOW_IMPLAUSIBLE")
    with plausible.allowing(True):
        import os

        assert os.environ.get("MRICATH_ALLOW_IMPLAUSIBLE") == "1"  # inherited by a sweep's worker processes
    assert "MRICATH_ALLOW_IMPLAUSIBLE" not in os.environ


@pytest.mark.parametrize("stage, config, sets, needle", [
    ("simulate", "simulate_rod.yaml", ["model.rod.youngs_scale=1e-300"], "model.rod.youngs_scale"),
    ("simulate", "contact/simulate_rod.yaml", ["contact.surface.stiffness_n_per_mm=1e308"], "stiffness_n_per_mm"),
    ("actuate", "contact/actuate_line.yaml", ["contact_force.force_n=1e308"], "contact_force.force_n"),
    ("synth", "synth.yaml", ["calibration.board.type=charuco", "calibration.board.marker_mm=1e-300"], "marker_mm"),
    ("identify", "identify.yaml", ["parameters.E_mpa.bounds=[-5, 10]"], "E_mpa.bounds"),
])
def test_extremes_cli_one_line_no_hang(tmp_path, stage, config, sets, needle):
    args = [a for s in sets for a in ("--set", s)]
    r = run_cli(stage, CONFIGS / config, "-o", tmp_path / "out", *args, "--json")
    one_line_error(r, needle)
    assert json.loads(r.stdout)["exit_code"] == 2 and "warning" not in r.stderr
    assert not (tmp_path / "out").exists()


def test_identify_initial_and_bounds_plausible():
    """identify's start and bounds of E are in E's range: Pa given for MPa is named like everywhere else."""
    refused(IdentifyConfig, CONFIGS / "identify.yaml", ["parameters.E_mpa.initial=5.05e6"],
            "parameters.E_mpa.initial", "did you give Pa?")
    refused(IdentifyConfig, CONFIGS / "identify.yaml", ["parameters.E_mpa.bounds=[1, 1e308]"],
            "parameters.E_mpa.bounds", "beyond what the solvers take")
    cfg, _ = load_config(IdentifyConfig, CONFIGS / "identify.yaml", ["parameters.E_mpa.bounds=[1, 20]"])
    assert cfg.parameters["E_mpa"].bounds == (1.0, 20.0)


@pytest.mark.parametrize("model, config, override", [
    (SynthConfig, "synth.yaml", "mirror.normal=[1e308, 1e308, 0]"),
    (SynthConfig, "synth.yaml", "mirror.normal=[0, 0, 0]"),
    (SynthConfig, "synth.yaml", "camera.up=[0, 0, 5e-324]"),
    (SynthConfig, "synth.yaml", "calibration.registration.x_axis=[0, 0, 0]"),
    (ActuateConfig, "actuate_circle.yaml", "path.normal=[1e308, 1e308, 0]"),
])
def test_extremes_directions_of_vision_and_paths(model, config, override):
    """Every direction that is normalized downstream (mirror normal, camera up, board axes, a path's plane normal)
    must have a norm that normalizes reliably."""
    refused(model, CONFIGS / config, [override], override.split("=")[0])


@pytest.mark.parametrize("args", [("simulate", "--json", "--bogus"), ("simulate", "--json"),
                                  ("compare", "--json", "--strict", "--figure-format", "gif", "x.yaml")])
def test_usage_errors_with_json_print_one_json_error_document(args, tmp_path):
    """Issue 22: on exit 2 `--json` printed nothing for click's own usage errors (unknown option, missing argument)."""
    import json as _json

    r = run_cli(*args, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    doc = _json.loads(r.stdout)
    assert doc["exit_code"] == 2 and doc["stage"] == args[0] and doc["error"]
    assert "Traceback" not in r.stderr
