"""``mricath sweep``: designs, the sensitivity estimator, Dask execution (local and remote) bit-identical
to serial, resume after a kill, failure isolation (issue 14)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import CONFIGS, run_cli
from mricath_cli.artifacts import read_sweep
from mricath_cli.config import SweepConfig, parse_config
from mricath_cli.sweep import build_design, first_order_indices, unit_samples

BIN = Path(sys.executable).parent


def _cfg(tmp_path, **kw) -> Path:
    d = {"stage": "simulate", "base": str(CONFIGS / "simulate_demo.yaml"),
         "parameters": [{"path": "model.n", "values": [3, 4]}, {"path": "solver.seed", "values": [0, 1, 2]}],
         "design": {"kind": "grid"},
         "fixed": ["output.n_samples=11"],
         "collect": [{"name": "tip_x_mm", "dataset": "tip/position_mm", "index": [5, 0]},
                     {"name": "max_residual", "dataset": "convergence/residual", "reduce": "max"}]}
    d.update(kw)
    p = tmp_path / "sweep.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def _design(**kw):
    base = {"stage": "simulate", "base": "x.yaml", "collect": [{"name": "y", "dataset": "d"}]}
    base.update(kw)
    return build_design(parse_config(SweepConfig, base, "t"), "t")


# ---- designs ------------------------------------------------------------------------------
def test_grid_is_the_cartesian_product_in_order():
    d = _design(parameters=[{"path": "a", "values": [1, 2]}, {"path": "b", "linspace": [0.0, 1.0, 3]},
                            {"path": "c", "values": ["uniform", "centered"]}], design={"kind": "grid"})
    assert d.n_points == 12 and d.text[0] == ["1", "0.0", "uniform"] and d.text[-1] == ["2", "1.0", "centered"]
    assert np.isnan(d.values[:, 2]).all() and d.values[:, 1].tolist()[:3] == [0.0, 0.0, 0.5]


@pytest.mark.parametrize("kind", ["random", "sobol", "lhs"])
def test_distribution_designs_match_their_moments(kind):
    d = _design(parameters=[{"path": "e", "normal": [5.05, 0.25]}, {"path": "u", "uniform": [50.0, 95.0]},
                            {"path": "l", "lognormal": [2.0, 0.1]}], design={"kind": kind, "samples": 1024, "seed": 3})
    e, u, lg = d.values.T
    assert abs(e.mean() - 5.05) < 0.03 and abs(e.std() - 0.25) < 0.03
    assert u.min() >= 50 and u.max() <= 95 and abs(u.mean() - 72.5) < 1.5
    assert abs(np.median(lg) - 2.0) < 0.03 and abs(np.log(lg).std() - 0.1) < 0.01
    assert [float(t) for t in d.text[7]] == d.values[7].tolist()  # the text round-trips exactly
    again = _design(parameters=[{"path": "e", "normal": [5.05, 0.25]}, {"path": "u", "uniform": [50.0, 95.0]},
                                {"path": "l", "lognormal": [2.0, 0.1]}], design={"kind": kind, "samples": 1024, "seed": 3})
    assert np.array_equal(again.values, d.values)


def test_lhs_stratifies_every_dimension():
    u = unit_samples("lhs", 50, 3, 0)
    for j in range(3):
        assert sorted(np.floor(u[:, j] * 50).astype(int).tolist()) == list(range(50))


def test_table_design(tmp_path):
    t = tmp_path / "t.csv"
    t.write_text("model.n,solver.seed\n3,0\n6,5\n")
    d = _design(parameters=[{"path": "model.n", "values": [0]}, {"path": "solver.seed", "values": [0]}],
                design={"kind": "table", "table": str(t)})
    assert d.values.tolist() == [[3.0, 0.0], [6.0, 5.0]]


def test_collect_names_a_dataset_of_the_stage_artifact(tmp_path):
    p = _cfg(tmp_path, collect=[{"name": "obj", "dataset": "objective/total"}])
    r = run_cli("sweep", p, "-o", tmp_path / "o")
    assert r.returncode == 2 and "collect.0.dataset" in r.stderr and "'shape_set' artifact" in r.stderr
    assert not (tmp_path / "o").exists()


def test_design_errors_are_one_line(tmp_path):
    p = _cfg(tmp_path, parameters=[{"path": "model.n", "normal": [3, 1]}], design={"kind": "grid"})
    r = run_cli("sweep", p, "-o", tmp_path / "o")
    assert r.returncode == 2 and "design grid needs values or linspace" in r.stderr and "Traceback" not in r.stderr
    p = _cfg(tmp_path, parameters=[{"path": "model.n", "linspace": [1, 9, 100000]}, {"path": "solver.seed", "linspace": [0, 1, 1000]}])
    r = run_cli("sweep", p, "-o", tmp_path / "o")
    assert r.returncode == 2 and "max_points" in r.stderr and len(r.stderr.strip().splitlines()) == 1


# ---- the sensitivity estimator ------------------------------------------------------------
def test_first_order_indices_of_a_linear_model():
    """y = 3 x1 + 1 x2 (+ 0 x3), independent unit normals: S = 9/10, 1/10, 0."""
    rng = np.random.default_rng(0)
    x = rng.standard_normal((4000, 3))
    y = 3 * x[:, 0] + x[:, 1]
    s = [first_order_indices(x[:, j], y) for j in range(3)]
    assert abs(s[0] - 0.9) < 0.03 and abs(s[1] - 0.1) < 0.03 and s[2] < 0.02


def test_first_order_indices_exact_on_a_grid():
    a, b = np.meshgrid([0.0, 1.0, 2.0], [0.0, 1.0], indexing="ij")
    y = (2 * a + b).ravel()  # Var: (8/3 from a) + (1/4 from b) = total for an additive model
    sa, sb = first_order_indices(a.ravel(), y, grid=True), first_order_indices(b.ravel(), y, grid=True)
    assert abs(sa - (8 / 3) / (8 / 3 + 1 / 4)) < 1e-12 and abs(sb - (1 / 4) / (8 / 3 + 1 / 4)) < 1e-12


# ---- execution ----------------------------------------------------------------------------
def _values(d: Path):
    s = read_sweep(d / "sweep.h5")
    return s["outputs/values"], list(s["points/status"])


def test_local_cluster_is_bit_identical_to_serial(tmp_path):
    p = _cfg(tmp_path)
    r1 = run_cli("sweep", p, "-o", tmp_path / "serial", "--scheduler", "serial", "--json")
    assert r1.returncode == 0, r1.stderr
    r2 = run_cli("sweep", p, "-o", tmp_path / "dask", "--workers", "2", "--json")
    assert r2.returncode == 0, r2.stderr
    assert "local cluster, 2 worker process(es)" in r2.stderr
    (y1, st1), (y2, st2) = _values(tmp_path / "serial"), _values(tmp_path / "dask")
    assert st1 == ["ok"] * 6 and np.array_equal(y1, y2)
    j = json.loads(r1.stdout)
    assert j["summary"]["counts"]["ok"] == 6 and j["artifacts"]["csv"].endswith("sweep.csv")
    assert y1[:, 0].std() > 0  # n = 3 vs 4 moves the tip


def test_failing_point_is_recorded_and_the_sweep_goes_on(tmp_path):
    p = _cfg(tmp_path, parameters=[{"path": "model.n", "values": [3, -1, 4]}])
    r = run_cli("sweep", p, "-o", tmp_path / "o", "--scheduler", "serial")
    assert r.returncode == 4 and "1 failed" in r.stdout and "point 1" in r.stderr
    y, st = _values(tmp_path / "o")
    assert st == ["ok", "failed", "ok"] and np.isnan(y[1]).all() and np.isfinite(y[[0, 2]]).all()
    reason = read_sweep(tmp_path / "o" / "sweep.h5")["points/reason"][1]
    assert "model.n" in reason and "\n" not in reason
    r = run_cli("sweep", p, "-o", tmp_path / "o", "--scheduler", "serial", "--strict")
    assert r.returncode == 3


def test_resume_after_kill_runs_only_the_missing_points(tmp_path):
    p = _cfg(tmp_path, parameters=[{"path": "solver.seed", "linspace": [0, 29, 30]}])
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "mricath_cli", "sweep", str(p), "-o", str(out), "--scheduler", "serial"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and len(list(out.glob("points/*/result.json"))) < 3:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)
    n_before = len(list(out.glob("points/*/result.json")))
    assert 3 <= n_before < 30 and not (out / "sweep.h5").exists()
    r = run_cli("sweep", p, "-o", out, "--scheduler", "serial", "--json")
    assert r.returncode == 0, r.stderr
    counts = json.loads(r.stdout)["summary"]["counts"]
    assert counts["resumed"] == n_before and counts["ok"] == 30
    assert not list(out.rglob(".*")), list(out.rglob(".*"))  # no temporary of the killed run survives
    r = run_cli("sweep", p, "-o", out, "--scheduler", "serial", "--json")
    assert json.loads(r.stdout)["summary"]["counts"]["resumed"] == 30


def test_remote_scheduler(tmp_path):
    sf = tmp_path / "scheduler.json"
    env = dict(os.environ, DASK_DISTRIBUTED__WORKER__DAEMON="False")
    sched = subprocess.Popen([str(BIN / "dask"), "scheduler", "--scheduler-file", str(sf), "--port", "0", "--no-dashboard",
                              "--host", "127.0.0.1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    worker = None
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not sf.exists():
            time.sleep(0.1)
        addr = json.loads(sf.read_text())["address"]
        worker = subprocess.Popen([str(BIN / "dask"), "worker", addr, "--no-nanny", "--nthreads", "1", "--no-dashboard"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
        p = _cfg(tmp_path, parameters=[{"path": "model.n", "values": [3, 4]}])
        r = run_cli("sweep", p, "-o", tmp_path / "remote", "--scheduler", addr)
        assert r.returncode == 0, r.stderr
        assert f"scheduler {addr}" in r.stderr
        r = run_cli("sweep", p, "-o", tmp_path / "serial", "--scheduler", "serial")
        assert np.array_equal(_values(tmp_path / "remote")[0], _values(tmp_path / "serial")[0])
    finally:
        for proc in (worker, sched):
            if proc is not None:
                proc.terminate()
                proc.wait(30)


def test_unreachable_scheduler_is_one_line(tmp_path):
    r = run_cli("sweep", _cfg(tmp_path), "-o", tmp_path / "o", "--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", "2")
    assert r.returncode == 2 and "cannot connect" in r.stderr and "Traceback" not in r.stderr


def test_parameters_reach_into_the_referenced_catheter(tmp_path):
    """A sweep over catheter.tube.youngs_modulus_mpa (a field of the file the base config names):
    a stiffer tube deflects less, and each point's artifact records its override."""
    import h5py

    p = _cfg(tmp_path, parameters=[{"path": "catheter.tube.youngs_modulus_mpa", "values": [5.05, 10.1]}],
             collect=[{"name": "tip_y_mm", "dataset": "tip/position_mm", "index": [5, 1]}])
    r = run_cli("sweep", p, "-o", tmp_path / "o", "--scheduler", "serial")
    assert r.returncode == 0, r.stderr
    y, st = _values(tmp_path / "o")
    assert st == ["ok", "ok"] and abs(y[1, 0]) < abs(y[0, 0])
    ids = read_sweep(tmp_path / "o" / "sweep.h5")["points/id"]
    with h5py.File(tmp_path / "o" / "points" / ids[1] / "simulate.h5") as f:
        assert "catheter.tube.youngs_modulus_mpa=10.1" in f.attrs["config_text"]
