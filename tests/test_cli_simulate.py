"""`mricath simulate` / `inspect` from the command line, and bad input handling (exit 2, one line, no file)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from conftest import CONFIGS, run_cli
from mricath_cli.artifacts import read_shape_set


def _write(tmp: Path, name: str, text: str) -> Path:
    p = tmp / name
    p.write_text(text)
    return p


@pytest.fixture
def work(tmp_path):
    shutil.copy(CONFIGS / "catheter.yaml", tmp_path / "catheter.yaml")
    shutil.copy(CONFIGS / "prb_3r_star_paper.yaml", tmp_path / "prb.yaml")
    (tmp_path / "cur.csv").write_text("time_index,axial_a,side_x_a,side_y_a\n0,0.0,0.0,0.0\n1,0.1,0.02,0.0\n2,-0.1,0.0,0.01\n")
    return tmp_path


SIM = "catheter: catheter.yaml\nmodel: {type: prb, n: 3}\nactuation: {currents_csv: cur.csv}\n"


def test_simulate_writes_shape_set(work):
    cfg = _write(work, "sim.yaml", SIM)
    out = work / "out.h5"
    r = run_cli("simulate", cfg, "-o", out)
    assert r.returncode == 0, r.stderr
    assert "converged 3/3" in r.stdout
    ss = read_shape_set(out)
    assert ss.positions_mm.shape == (3, 101, 3) and ss.model == "3R"
    assert np.allclose(ss.positions_mm[0, :, 2], np.linspace(0, 101.35, 101), atol=1e-6)  # zero current: straight (gravity along z)
    assert ss.converged.all()
    with h5py.File(out) as f:
        a = f.attrs
        assert a["stage"] == "simulate" and a["schema_version"] == 1 and a["mricath_version"]
        assert "model: {type: prb, n: 3}" in a["config_text"]
        inputs = json.loads(a["inputs_json"])
        assert any(k.endswith("cur.csv") for k in inputs) and all(len(v) == 64 for v in inputs.values())
        assert f["positions_mm"].attrs["unit"] == "mm"
    r = run_cli("inspect", out)
    assert r.returncode == 0 and "positions_mm" in r.stdout and "(3, 101, 3)" in r.stdout


def test_simulate_params_file_and_load_set(work):
    shutil.copytree(CONFIGS / "loads", work / "loads")
    cfg = _write(work, "sim.yaml", "catheter: catheter.yaml\nmodel: {type: prb, params: prb.yaml}\nactuation: {load_set: loads/table1.yaml}\n")
    out = work / "o.h5"
    r = run_cli("simulate", cfg, "-o", out)
    assert r.returncode == 0, r.stderr
    ss = read_shape_set(out)
    assert ss.n_cases == 30 and ss.case_names[0].startswith("coil_fx")
    assert np.allclose(ss.prb_lengths_mm, [12.78, 57.55, 30.79, 0.23])


def test_set_override_and_env(work):
    cfg = _write(work, "sim.yaml", SIM)
    r = run_cli("simulate", cfg, "-o", work / "a.h5", "--set", "model.n=6")
    assert r.returncode == 0 and read_shape_set(work / "a.h5").model == "6R"
    r = run_cli("simulate", cfg, "-o", work / "b.h5", env={"MRICATH_SET": "model.n=5"})
    assert r.returncode == 0 and read_shape_set(work / "b.h5").model == "5R"
    r = run_cli("simulate", cfg, "-o", work / "c.h5", "--set", "model.n=4", env={"MRICATH_SET": "model.n=5"})
    assert read_shape_set(work / "c.h5").model == "4R"  # flags win over the environment


BAD_CONFIGS = {
    "missing-file": (None, "file not found"),
    "yaml-syntax": ("catheter: catheter.yaml\nmodel: {type: prb, n: 3\n", "YAML syntax error"),
    "unknown-key": (SIM + "colour: red\n", "colour: unknown key"),
    "wrong-type": ("catheter: catheter.yaml\nmodel: {type: prb, n: three}\nactuation: {currents_csv: cur.csv}\n", "model.n"),
    "bad-model": ("catheter: catheter.yaml\nmodel: {type: fem}\n", "model.type"),
    "nan-value": ("catheter: catheter.yaml\nmodel: {type: prb, n: 3}\nactuation: {currents_a: [[.nan, 0, 0]]}\n", "actuation.currents_a"),
}


@pytest.mark.parametrize("case", list(BAD_CONFIGS))
def test_bad_simulate_config(work, case):
    text, expect = BAD_CONFIGS[case]
    cfg = work / "sim.yaml" if text is None else _write(work, "sim.yaml", text)
    if text is None:
        cfg = work / "nope.yaml"
    out = work / "out.h5"
    r = run_cli("simulate", cfg, "-o", out)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert expect in r.stderr and str(cfg.name) in r.stderr
    assert not out.exists() and not list(work.glob(".out.h5*"))


BAD_CATHETERS = {
    "negative-length": ("length_mm: 101.35", "length_mm: -5", "tube.length_mm"),
    "inner-ge-outer": ("inner_diameter_mm: 1.98", "inner_diameter_mm: 3.5", "inner_diameter_mm"),
    "coil-outside": ("s_mm: 72.9", "s_mm: 150.0", "outside the catheter"),
    "nan-modulus": ("youngs_modulus_mpa: 5.05", "youngs_modulus_mpa: .nan", "youngs_modulus_mpa"),
    # no silent defaults: every physical field of the tube and the coil sets is required
    "missing-E": ("  youngs_modulus_mpa: 5.05\n", "", "tube.youngs_modulus_mpa: required field is missing"),
    "missing-length": ("  length_mm: 101.35\n", "", "tube.length_mm: required field is missing"),
    "missing-G-and-nu": ("  shear_modulus_mpa: 1.87      # the paper prints \"Unit\"; it is MPa\n", "", "poisson_ratio"),
    "G-nu-disagree": ("  shear_modulus_mpa: 1.87", "  poisson_ratio: 0.45\n  shear_modulus_mpa: 1.87", "disagree"),
    "missing-coil-s": ("    s_mm: 72.9                 # distance of the coil set from the base\n", "", "coil_sets.0.s_mm: required field"),
    "missing-b0": ("field:\n  b0_t: [0.0, 3.0, 0.0]        # 3 T along +y\n", "field: {}\n", "field.b0_t: required field"),
}


@pytest.mark.parametrize("case", list(BAD_CATHETERS))
def test_bad_catheter(work, case):
    old, new, expect = BAD_CATHETERS[case]
    p = work / "catheter.yaml"
    assert old in p.read_text()
    p.write_text(p.read_text().replace(old, new))
    cfg = _write(work, "sim.yaml", SIM)
    r = run_cli("simulate", cfg, "-o", work / "out.h5")
    assert r.returncode == 2 and expect in r.stderr and "catheter.yaml" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and not (work / "out.h5").exists()


@pytest.mark.parametrize("csv,expect", [
    ("time_index,axial_a,side_x_a,side_y_a\n0,nan,0,0\n", "axial_a: row 1"),
    ("time_index,axial_a,side_x_a,side_y_a\n0,0,0,0\n1,0,inf,0\n", "side_x_a: row 2"),
    ("time_index,axial_a,side_x_a\n0,0,0\n", "side_y_a: column missing"),
    ("time_index,axial_a,side_x_a,side_y_a,tip_a\n0,0,0,0,0.1\n", "tip_a: unexpected column"),
    ("axial_a,side_x_a,side_y_a,coil2_axial_a,note\n0,0,0,0.1,x\n", "coil2_axial_a, note: unexpected columns"),
    ("time_index,axial_a,side_x_a,side_y_a\n0,0,abc,0\n", "side_x_a: row 1"),
])
def test_bad_currents_csv(work, csv, expect):
    (work / "cur.csv").write_text(csv)
    cfg = _write(work, "sim.yaml", SIM)
    r = run_cli("simulate", cfg, "-o", work / "out.h5")
    assert r.returncode == 2 and expect in r.stderr and "cur.csv" in r.stderr, r.stderr
    assert not (work / "out.h5").exists()


def test_poisson_ratio_gives_g(work):
    """G from ν: E / (2 (1 + ν)); G and ν together must agree."""
    from mricath_cli.config import CatheterConfig, load_config

    p = work / "catheter.yaml"
    nu = 5.05 / (2 * 1.87) - 1
    p.write_text(p.read_text().replace("  shear_modulus_mpa: 1.87", f"  poisson_ratio: {nu!r}"))
    cfg, _ = load_config(CatheterConfig, p)
    assert abs(cfg.to_physics().tube.shear_modulus_mpa - 1.87) < 1e-12


def test_no_coils_with_currents(work):
    p = work / "catheter.yaml"
    text = p.read_text()
    p.write_text(text[:text.index("coil_sets:")] + "coil_sets: []\n" + text[text.index("field:"):])
    for act, field in (("{currents_csv: cur.csv}", "cur.csv"), ("{currents_a: [[0.1]]}", "actuation.currents_a")):
        cfg = _write(work, "sim.yaml", f"catheter: catheter.yaml\nmodel: {{type: prb, n: 3}}\nactuation: {act}\n")
        r = run_cli("simulate", cfg, "-o", work / "out.h5")
        assert r.returncode == 2 and field in r.stderr and "no coil sets" in r.stderr, r.stderr
        assert not (work / "out.h5").exists()


def test_stage_config_names_its_catheter(work):
    cfg = _write(work, "sim.yaml", "model: {type: prb, n: 3}\nactuation: {currents_csv: cur.csv}\n")
    r = run_cli("simulate", cfg, "-o", work / "out.h5")
    assert r.returncode == 2 and "catheter: required field is missing" in r.stderr, r.stderr


def test_params_length_mismatch(work):
    p = work / "prb.yaml"
    p.write_text(p.read_text().replace("0.23]", "5.23]"))
    cfg = _write(work, "sim.yaml", "catheter: catheter.yaml\nmodel: {type: prb, params: prb.yaml}\n")
    r = run_cli("simulate", cfg, "-o", work / "out.h5")
    assert r.returncode == 2 and "eq. 9b" in r.stderr and "prb.yaml" in r.stderr


def test_inspect_rejects_foreign_and_corrupt(work):
    foreign = work / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = np.arange(3)
    corrupt = work / "corrupt.h5"
    corrupt.write_bytes(b"\x89HDF\r\n\x1a\n" + b"garbage" * 10)
    old = work / "old.h5"
    with h5py.File(old, "w") as f:
        f.attrs["format"] = "mricath"
        f.attrs["schema_version"] = 0
        f.attrs["kind"] = "shape_set"
    for p, expect in [(foreign, "foreign"), (corrupt, "HDF5"), (old, "schema_version"), (work / "none.h5", "file not found")]:
        r = run_cli("inspect", p)
        assert r.returncode == 2 and expect in r.stderr and p.name in r.stderr, r.stderr
        assert "Traceback" not in r.stderr


def test_help_lists_commands():
    r = run_cli("--help")
    assert r.returncode == 0 and "simulate" in r.stdout and "inspect" in r.stdout


def test_set_paths_are_relative_to_cwd_and_lists_index(work, tmp_path_factory):
    """A path in a file is relative to the file; a path on the command line to the current directory."""
    sub = work / "sub"
    sub.mkdir()
    (sub / "sim.yaml").write_text("catheter: ../catheter.yaml\nmodel: {type: prb, n: 3}\nactuation:\n  currents_csv: nowhere.csv\n"
                                  "  wrenches: [{s_mm: tip, force_n: [0.001, 0, 0]}]\n")
    r = run_cli("simulate", sub / "sim.yaml", "-o", work / "o.h5", "--set", "actuation.currents_csv=cur.csv",
                "--set", "actuation.wrenches.0.force_n=[0, 0.002, 0]", cwd=work)
    assert r.returncode == 0, r.stderr
    ss = read_shape_set(work / "o.h5")
    assert ss.n_cases == 3 and ss.tip_position_mm[0, 1] > 0.1  # wrench override applied along +y
    r = run_cli("simulate", sub / "sim.yaml", "-o", work / "o.h5", "--set", "actuation.wrenches.3.s_mm=1", cwd=work)
    assert r.returncode == 2 and "actuation.wrenches.3.s_mm" in r.stderr
