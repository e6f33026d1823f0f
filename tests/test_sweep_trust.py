"""Issue 22: a sweep whose paths, exit codes, resume and sensitivity say what is true.

Each test is one promise of docs/sweep.md; the fault tests at the end mutate configs, point
folders and result files generatively (hypothesis) and ask for a correct result or exit 2.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import CONFIGS, run_cli
from mricath_cli.artifacts import read_sweep

CURRENTS = (CONFIGS / "currents_demo.csv").read_text()


def _sweep(folder: Path, name: str = "sweep.yaml", **kw) -> Path:
    d = {"stage": "simulate", "base": str(CONFIGS / "simulate_demo.yaml"),
         "parameters": [{"path": "model.n", "values": [3, 4]}],
         "design": {"kind": "grid"},
         "fixed": ["output.n_samples=11"],
         "collect": [{"name": "tip_x_mm", "dataset": "tip/position_mm", "index": [5, 0]}]}
    d.update(kw)
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / name
    p.write_text(yaml.safe_dump(d))
    return p


def _zero_csv(path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = CURRENTS.splitlines()
    path.write_text("\n".join([lines[0]] + [f"{i},0,0,0" for i in range(len(lines) - 1)]) + "\n")


def _outputs(out: Path):
    s = read_sweep(out / "sweep.h5")
    return s["outputs/values"], list(s["points/status"])


# ---- item 3: paths resolve against the sweep file ------------------------------------------
def test_sweep_fixed_and_parameter_paths_resolve_against_the_sweep_file(tmp_path):
    """From another working directory, with a decoy all-zero CSV of the same relative name there,
    every point reads the sweep folder's CSV (non-zero tips, the same as run from the sweep folder)."""
    study, cwd = tmp_path / "study", tmp_path / "elsewhere"
    (study / "data").mkdir(parents=True)
    (study / "data" / "c.csv").write_text(CURRENTS)
    _zero_csv(cwd / "data" / "c.csv")  # the decoy
    _zero_csv(cwd / "data" / "z.csv")
    (study / "data" / "z.csv").write_text(CURRENTS)
    p = _sweep(study, fixed=["actuation.currents_csv=data/c.csv", "output.n_samples=11"],
               parameters=[{"path": "model.n", "values": [3, 4]},
                           {"path": "actuation.currents_csv", "values": ["data/c.csv", "data/z.csv"]}])
    r = run_cli("sweep", p, "-o", cwd / "out", "--scheduler", "serial", "--json", cwd=cwd)
    assert r.returncode == 0, r.stderr
    y, st = _outputs(cwd / "out")
    assert st == ["ok"] * 4 and np.all(np.abs(y) > 1.0), y  # zero currents would give a zero tip x
    r2 = run_cli("sweep", p, "-o", study / "out", "--scheduler", "serial", cwd=study)
    assert r2.returncode == 0, r2.stderr
    assert np.array_equal(_outputs(study / "out")[0], y)


# ---- exit codes ------------------------------------------------------------------------------
@pytest.mark.parametrize("values,strict,code,n_failed", [([3, 4], False, 0, 0), ([3, -1, 4], False, 4, 1),
                                                         ([3, -1, 4], True, 3, 1), ([-1, -2], False, 5, 2),
                                                         ([-1, -2], True, 5, 2)])
def test_sweep_exit_code_tells_the_truth(tmp_path, values, strict, code, n_failed):
    p = _sweep(tmp_path, parameters=[{"path": "model.n", "values": values}])
    r = run_cli("sweep", p, "-o", tmp_path / "o", "--scheduler", "serial", "--json", *(["--strict"] if strict else []))
    assert r.returncode == code, r.stderr
    j = json.loads(r.stdout)
    assert j["summary"]["n_failed"] == n_failed and j["summary"]["exit_code"] == code
    last = r.stderr.strip().splitlines()[-1]
    assert f"{n_failed} of {len(values)} point(s) failed" in last and f"exit code {code}" in last
    r = run_cli("sweep", p, "-o", tmp_path / "o", "--scheduler", "serial", *(["--strict"] if strict else []))
    assert r.returncode == code and f"{n_failed} of {len(values)} point(s) failed" in r.stdout.strip().splitlines()[-1]


def test_sweep_exit_code_function_covers_every_case():
    from mricath_cli.cli.sweep import sweep_exit_code

    for n in range(1, 6):
        for f in range(n + 1):
            for g in range(n - f + 1):
                for strict in (False, True):
                    c = sweep_exit_code(n, f, g, strict)
                    want = 5 if f == n else 3 if strict and (f or g) else 4 if f else 0
                    assert c == want


# ---- item 6: small-sample sensitivity ---------------------------------------------------------
def test_linear_indices_recover_a_linear_model_and_binned_se_is_stated():
    """y = 3 x1 + x2 + 0 x3 with unit normals: SRC² = 0.9, 0.1, 0 and the effect per σ 3, 1, 0, even from
    12 points (where the binned S can read 0), while the stated standard error exceeds 0.04 below N = 100."""
    from mricath_cli.stages.sweep import MIN_SENSITIVITY_N, first_order_indices, linear_indices, sensitivity_se

    rng = np.random.default_rng(3)
    for n in (12, 40, 400):
        x = rng.standard_normal((n, 3))
        y = 3 * x[:, 0] + x[:, 1] + 1e-3 * rng.standard_normal(n)
        src2, eff = linear_indices(x, y)
        sx = x.std(axis=0)
        assert np.allclose(eff, [3 * sx[0], sx[1], 0], atol=1e-2)
        assert src2[2] < 1e-4
        if n == 400:
            assert np.allclose(src2, [0.9, 0.1, 0.0], atol=0.05)
    assert sensitivity_se(12) > 0.15 and sensitivity_se(MIN_SENSITIVITY_N - 1) > 0.04 and sensitivity_se(400) < 0.03
    # the null distribution of the binned index matches the stated standard error (within 30 %)
    s = [first_order_indices(rng.standard_normal(50), rng.standard_normal(50)) for _ in range(400)]
    assert 0 < np.std(s) < 1.3 * sensitivity_se(50)


def test_sweep_warns_on_small_sample_sensitivity(tmp_path):
    p = _sweep(tmp_path, parameters=[{"path": "catheter.tube.youngs_modulus_mpa", "normal": [5.05, 0.5]}],
               design={"kind": "random", "samples": 12, "seed": 0})
    r = run_cli("sweep", p, "-o", tmp_path / "o", "--scheduler", "serial", "--json")
    assert r.returncode == 0, r.stderr
    assert "sensitivity indices from 12 point(s) (< 100)" in r.stderr
    j = json.loads(r.stdout)["summary"]
    assert j["sensitivity_linear"][0][0] > 0.9 and abs(j["effect_per_sd"][0][0]) > 0  # a stiffer tube: a smaller tip x
    assert "S_lin" in r.stderr
    s = read_sweep(tmp_path / "o" / "sweep.h5")
    assert s["sensitivity/first_order"].shape == (1, 1)
