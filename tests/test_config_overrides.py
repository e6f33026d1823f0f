"""--set / MRICATH_SET overrides: YAML 1.2 typing, and overrides that reach into referenced files."""

from __future__ import annotations

import shutil

import h5py
import numpy as np
import pytest

from conftest import CONFIGS, run_cli
from mricath_cli.config import (CalibrateConfig, SimulateConfig, apply_override, load_config, yaml_load)
from mricath_cli.errors import InputError


@pytest.mark.parametrize("text, value", [
    ("1e1", 10.0), ("-2.5E-3", -2.5e-3), ("017", 17), ("0o17", 15), ("0x1f", 31), (".inf", float("inf")),
    ("true", True), ("False", False), ("yes", "yes"), ("on", "on"), ("~", None), ("null", None),
    ("[1e1, 2, x]", [10.0, 2, "x"]), ("{a: 1e-6}", {"a": 1e-6}), ("1_000", "1_000"), ("3.18", 3.18),
])
def test_yaml12_scalars(text, value):
    """YAML 1.2 core schema: 1e1 is a number, yes/on are strings, 017 is decimal."""
    got = yaml_load(text)
    assert got == value and type(got) is type(value)


@pytest.fixture
def work(tmp_path):
    shutil.copy(CONFIGS / "catheter.yaml", tmp_path / "catheter.yaml")
    shutil.copytree(CONFIGS / "loads", tmp_path / "loads")
    (tmp_path / "sim.yaml").write_text("catheter: catheter.yaml\nmodel: {type: prb, n: 3}\n"
                                       "actuation: {currents_a: [[0.1, 0.05, 0.0]]}\noutput: {n_samples: 11}\n")
    return tmp_path


def test_set_into_referenced_catheter(work):
    """--set catheter.tube.youngs_modulus_mpa=1e1 equals a catheter file with E = 10, leaves the file alone
    and is recorded (with the file's hash) in the artifact's config text."""
    before = (work / "catheter.yaml").read_text()
    r = run_cli("simulate", work / "sim.yaml", "-o", work / "a.h5", "--set", "catheter.tube.youngs_modulus_mpa=1e1")
    assert r.returncode == 0, r.stderr
    assert (work / "catheter.yaml").read_text() == before
    (work / "stiff.yaml").write_text(before.replace("youngs_modulus_mpa: 5.05", "youngs_modulus_mpa: 10"))
    (work / "sim2.yaml").write_text((work / "sim.yaml").read_text().replace("catheter.yaml", "stiff.yaml"))
    r = run_cli("simulate", work / "sim2.yaml", "-o", work / "b.h5")
    assert r.returncode == 0, r.stderr
    r = run_cli("simulate", work / "sim.yaml", "-o", work / "c.h5")
    with h5py.File(work / "a.h5") as a, h5py.File(work / "b.h5") as b, h5py.File(work / "c.h5") as c:
        np.testing.assert_array_equal(a["positions_mm"][()], b["positions_mm"][()])
        assert not np.allclose(a["positions_mm"][()], c["positions_mm"][()], atol=1e-3)
        text = a.attrs["config_text"]
    assert "# override: catheter.tube.youngs_modulus_mpa=1e1  (into" in text and "catheter: inlined from" in text
    assert "sha256" in text and "youngs_modulus_mpa: 10.0" in text


def test_set_into_file_keeps_the_rest(work):
    """Overriding one field inside the referenced file keeps its coil sets (unlike replacing it inline)."""
    cfg, _ = load_config(SimulateConfig, work / "sim.yaml", ["catheter.coil_sets.0.s_mm=60", "catheter.tube.poisson_ratio=0.35",
                                                             "catheter.tube.shear_modulus_mpa=null"])
    c = cfg.catheter
    assert c.coil_sets[0].s_mm == 60.0 and [x.name for x in c.coil_sets[0].coils] == ["axial", "side_x", "side_y"]
    assert abs(c.tube.shear_modulus - 5.05 / 2.7) < 1e-12


def test_set_into_load_set_and_env(work, monkeypatch):
    (work / "cal.yaml").write_text("catheter: catheter.yaml\nloads: loads/table1.yaml\n")
    monkeypatch.setenv("MRICATH_SET", "loads.groups.0.values=[1e-3, 2e-3];loads.groups.0.linspace=null")
    cfg, text = load_config(CalibrateConfig, work / "cal.yaml", ["catheter.tube.length_mm=100"])
    assert cfg.loads.groups[0].values == [1e-3, 2e-3] and cfg.catheter.tube.length_mm == 100.0
    assert len(cfg.loads.groups) > 1 and "loads: inlined from" in text


@pytest.mark.parametrize("ov, expect", [
    ("catheter.tube.youngs_modulus_mpa=-1", "catheter.tube.youngs_modulus_mpa"),
    ("catheter.tube.colour=red", "catheter.tube.colour: unknown key"),
    ("catheter.coil_sets.5.s_mm=1", "not an index"),
    ("catheter.tube.length_mm", "key.sub=value"),
])
def test_bad_override_into_file(work, ov, expect):
    r = run_cli("simulate", work / "sim.yaml", "-o", work / "o.h5", "--set", ov)
    assert r.returncode == 2 and expect in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (work / "o.h5").exists()
    if ov.startswith("catheter.tube.") and "=" in ov:
        assert "catheter.yaml" in r.stderr  # the file the override reached into


def test_override_into_missing_file(work):
    data = {"catheter": "nowhere.yaml"}
    with pytest.raises(InputError, match="nowhere.yaml"):
        apply_override(data, "catheter.tube.length_mm=1", "x", SimulateConfig, work)
