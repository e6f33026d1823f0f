"""``mricath calibrate``: eq. (9) objective, constraint (9b), PSO reproducibility and recovery, CLI."""

from __future__ import annotations

import json

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import CONFIGS, run_cli
from mricath_cli.config import CalibrateConfig, PRBParamsFile, load_config, parse_config, resolve_paths
from mricath_cli.physics._so3 import matrix_to_quat
from mricath_cli.physics.prb.equilibrium import SolverOptions, solve_cases
from mricath_cli.physics.prb import PRBModel, forward_kinematics
from mricath_cli.stages import calibrate as cal
from mricath_cli.models.objective import ParamSpace

# a small, fast load set: both bending and twist excited, loads at the coil set and the tip
SMALL_LOADS = {
    "name": "small",
    "groups": [
        {"name": "coil_fx", "at": "coil_set", "direction": [1, 0, 0, 0, 0, 0], "values": [0.01, 0.05]},
        {"name": "coil_tx", "at": "coil_set", "direction": [0, 0, 0, 1, 0, 0], "values": [0.1]},
        {"name": "coil_tz", "at": "coil_set", "direction": [0, 0, 0, 0, 0, 1], "values": [0.02]},
        {"name": "tip_fy", "at": "tip", "direction": [0, 1, 0, 0, 0, 0], "values": [0.005, 0.02]},
        {"name": "tip_tz", "at": "tip", "direction": [0, 0, 0, 0, 0, 1], "values": [0.1]},
    ],
}
TRUTH_2R = PRBModel(np.array([18.0, 52.0, 31.35]), np.array([[0.7, 0.7, 0.45], [1.3, 1.3, 0.9]]), "truth-2R")


def make_cfg(tmp_path, **over) -> CalibrateConfig:
    data = {
        "catheter": str(CONFIGS / "catheter.yaml"),
        "loads": SMALL_LOADS,
        "params": {"n": 2, "bend_nmm_per_rad": [0.1, 10.0], "twist_nmm_per_rad": [0.1, 10.0]},
        "reference": {"model": {"type": "prb", "n": 12, "layout": "centered"}},
        "optimizer": {"particles": 10, "iterations": 8, "seed": 1, "polish": {"method": "none"}},
        "comparison": {"uniform_baseline": True},
    }
    for k, v in over.items():
        data[k] = v if not isinstance(v, dict) or not isinstance(data.get(k), dict) else {**data[k], **v}
    cfg = parse_config(CalibrateConfig, data, "test")
    resolve_paths(cfg, Path(tmp_path))
    return cfg


def truth_params_file(tmp_path, model=TRUTH_2R) -> Path:
    p = Path(tmp_path) / "truth.yaml"
    p.write_text(yaml.safe_dump({"name": model.name, "lengths_mm": model.lengths_mm.tolist(),
                                 "stiffness_nmm_per_rad": model.stiffness_nmm_per_rad.tolist()}))
    return p


def problem_and_objective(cfg, tmp_path):
    problem = cal.resolve_problem(cfg, "test")
    space = cal.build_space(cfg, problem.catheter, "test")
    ref, _ = cal.get_reference(problem, cfg, Path(tmp_path) / "reference.h5", cal.Provenance("test"), "test")
    obj, _ = cal.build_objective(problem, ref, space, cfg)
    return problem, space, ref, obj


# ---- eq. (9b) ---------------------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 3, 6, 9])
def test_length_constraint_9b_exact_and_minimum(n, rng):
    L, m = 101.35, 0.23
    sp = ParamSpace(n, L, m, (0.05, 20.0), (0.05, 20.0))
    X = rng.random((500, sp.dim))
    X[0, : n + 1] = 0.0  # degenerate: all proportions zero → equal links
    X[1, : n + 1] = 1.0
    X[2, : n + 1] = 0.0
    X[2, 0] = 1.0  # one link takes everything else
    X[3] = rng.random(sp.dim) * 1e-300
    r, k = sp.decode(X)
    assert r.shape == (500, n + 1) and k.shape == (500, n, 3)
    assert np.all(r >= m - 1e-12)
    for row in r:
        assert abs(math.fsum(row) - L) <= 2 * np.spacing(L)
        assert abs(row.sum() - L) <= 2 * np.spacing(L)
    np.testing.assert_allclose(r[0], L / (n + 1), rtol=1e-14)
    np.testing.assert_allclose(r[2, 1:], m, rtol=1e-14)
    assert np.all((k >= 0.05 * (1 - 1e-12)) & (k <= 20.0 * (1 + 1e-12)))
    np.testing.assert_array_equal(k[:, :, 0], k[:, :, 1])  # tied bending


def test_param_space_roundtrip_and_separate_bending(rng):
    sp = ParamSpace(3, 101.35, 0.1, (0.02, 50.0), (0.02, 50.0), separate_bend_xy=True)
    assert sp.dim == 4 + 6 + 3 and len(sp.names) == sp.dim
    X = rng.random((20, sp.dim))
    r, k = sp.decode(X)
    assert not np.allclose(k[:, :, 0], k[:, :, 1])
    for i in range(20):
        x, inside = sp.encode(r[i], k[i])
        assert inside
        r2, k2 = sp.decode(x[None])
        np.testing.assert_allclose(r2[0], r[i], rtol=1e-12)
        np.testing.assert_allclose(k2[0], k[i], rtol=1e-12)
    # linear scale too
    sl = ParamSpace(2, 50.0, 1.0, (0.5, 5.0), (0.5, 5.0), log_scale=False)
    r, k = sl.decode(np.full((1, sl.dim), 0.5))
    np.testing.assert_allclose(k[0], 2.75)
    # outside the bounds: flagged and clipped
    x, inside = sl.encode([10.0, 20.0, 20.0], [[9.0, 9.0, 1.0], [1.0, 1.0, 1.0]])
    assert not inside and np.all((x >= 0) & (x <= 1))
    with pytest.raises(ValueError):
        ParamSpace(3, 10.0, 2.5, (1, 2), (1, 2))


# ---- eq. (9a) ---------------------------------------------------------------------------
def test_objective_zero_for_own_reference_and_matches_direct_formula(tmp_path, catheter):
    truth = truth_params_file(tmp_path)
    cfg = make_cfg(tmp_path, reference={"model": {"type": "prb", "params": str(truth)}},
                   points=[{"at": "coil_set", "alpha": 1.0, "beta": 2.0}, {"at": 40.0, "alpha": 0.5, "beta": 1.0},
                           {"at": "tip", "alpha": 3.0, "beta": 0.5}],
                   group_weights={"coil_fx": 0.5, "tip_tz": 2.0})
    problem, space, ref, obj = problem_and_objective(cfg, tmp_path)
    own = obj.evaluate_model(TRUTH_2R)
    assert own.converged.all()
    assert own.cost[0] < 1e-6
    # an independent evaluation of eq. (9a) for another model, case by case
    other = PRBModel.uniform(catheter.tube, 2)
    b = obj.evaluate_model(other)
    res = solve_cases(other, catheter, None, problem.wrenches, SolverOptions(), warm_start=False)
    total = 0.0
    groups = problem.case_groups
    w = {"coil_fx": 0.5, "tip_tz": 2.0}
    for c in range(len(groups)):
        x, R = forward_kinematics(other, res.theta[c], problem.point_s_mm)
        q = matrix_to_quat(R)[0]
        for i in range(problem.point_s_mm.size):
            dx = math.dist(x[0, i], ref.positions_mm[c, i])
            dot = min(1.0, abs(float(np.dot(q[i], ref.quaternions_wxyz[c, i]))))
            total += w.get(groups[c], 1.0) * (problem.alpha[i] * dx / catheter.length_mm + problem.beta[i] * math.acos(dot) / math.pi)
    assert b.cost[0] > 0.05
    assert b.cost[0] == pytest.approx(total, rel=1e-9)
    # breakdowns add up
    G = problem.group_names
    assert b.per_group(G, obj.targets.case_groups).sum() == pytest.approx(b.cost[0], rel=1e-12)
    assert b.per_point.sum() == pytest.approx(b.cost[0], rel=1e-12)
    # the swarm-facing call agrees with the model call
    x, _ = space.encode(other.lengths_mm, other.stiffness_nmm_per_rad)
    assert obj(np.stack([x, x]))[1] == pytest.approx(b.cost[0], rel=1e-9)


def test_nonconverged_cases_get_a_finite_large_penalty(tmp_path):
    cfg = make_cfg(tmp_path, solver={"max_iter": 1, "restarts": 0, "penalty": 10.0})
    _, space, _, obj = problem_and_objective(cfg, tmp_path)
    r, k = space.decode(np.full((3, space.dim), 0.3))
    b = obj.evaluate_models(r, k)
    assert np.all(np.isfinite(b.cost))
    bad = ~b.converged
    assert bad.any()
    max_term = np.sum(2 * obj.alpha + 0.5 * obj.beta)  # largest possible eq. (9a) term of one load
    np.testing.assert_allclose(b.penalty[bad], 10.0 * max_term * np.broadcast_to(obj.case_weights, bad.shape)[bad])
    assert np.all(b.position_term[bad] == 0) and np.all(b.penalty[~bad] == 0)
    assert np.all(b.cost >= b.penalty.sum(1))


# ---- reference cache --------------------------------------------------------------------
def test_reference_cached_by_hash(tmp_path):
    cfg = make_cfg(tmp_path)
    problem = cal.resolve_problem(cfg, "test")
    cache = tmp_path / "reference.h5"
    prov = cal.Provenance("test")
    r1, reused1 = cal.get_reference(problem, cfg, cache, prov, "test")
    r2, reused2 = cal.get_reference(problem, cfg, cache, prov, "test")
    assert not reused1 and reused2 and r1.key == r2.key
    np.testing.assert_array_equal(r1.positions_mm, r2.positions_mm)
    # weights do not change the reference; points and the reference model do
    cfg_w = make_cfg(tmp_path, points=[{"at": "coil_set", "alpha": 5.0}, {"at": "tip"}])
    assert cal.get_reference(cal.resolve_problem(cfg_w, "t"), cfg_w, cache, prov, "t")[1]
    cfg_p = make_cfg(tmp_path, points=[{"at": 50.0}, {"at": "tip"}])
    r3, reused3 = cal.get_reference(cal.resolve_problem(cfg_p, "t"), cfg_p, cache, prov, "t")
    assert not reused3 and r3.key != r1.key
    cfg_m = make_cfg(tmp_path, reference={"model": {"type": "prb", "n": 10, "layout": "centered"}})
    assert not cal.get_reference(cal.resolve_problem(cfg_m, "t"), cfg_m, cache, prov, "t")[1]
    assert cal.get_reference(cal.resolve_problem(cfg_m, "t"), cfg_m, cache, prov, "t")[1]


# ---- swarm --------------------------------------------------------------------------------
def test_swarm_is_bit_reproducible_and_keeps_global_rng(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cfg = make_cfg(tmp_path)
    _, space, _, obj = problem_and_objective(cfg, tmp_path)
    np.random.seed(123)
    before = np.random.random()
    np.random.seed(123)
    a = cal.run_swarm(obj, space, cfg.optimizer, [])
    assert np.random.random() == before  # the global generator is restored
    b = cal.run_swarm(obj, space, cfg.optimizer, [])
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.history_best, b.history_best)
    np.testing.assert_array_equal(a.history_mean_pbest, b.history_mean_pbest)
    assert a.cost == b.cost
    c = cal.run_swarm(obj, space, cfg.optimizer.model_copy(update={"seed": 2}), [])
    assert not np.array_equal(a.history_best, c.history_best)
    assert np.all(np.diff(a.history_best) <= 0)  # the global best never gets worse
    assert not (tmp_path / "report.log").exists()


@pytest.mark.parametrize("seed", [3, 4])
def test_calibration_recovers_prb_parameters_from_random_starts(tmp_path, seed):
    truth = truth_params_file(tmp_path)
    # a point between the two joints makes their twist stiffnesses separately identifiable
    # (the coil set and the tip both lie distal of joint 2 and see only the series compliance)
    cfg = make_cfg(tmp_path, reference={"model": {"type": "prb", "params": str(truth)}},
                   points=[{"at": 40.0}, {"at": "coil_set"}, {"at": "tip"}], params={"min_link_mm": 0.5},
                   optimizer={"particles": 30, "iterations": 100, "seed": seed, "seed_layouts": [],
                              "early_stop": {"ftol": 0.0, "patience": 1},
                              "polish": {"method": "nelder-mead", "max_iter": 100}})
    problem, space, ref, obj = problem_and_objective(cfg, tmp_path)
    sw = cal.run_swarm(obj, space, cfg.optimizer, [])
    assert sw.iterations == 100 and not sw.stopped_early
    po = cal.polish(obj, sw.x, sw.cost, cfg.optimizer.polish)
    assert po.cost <= sw.cost
    r, k = space.decode(po.x[None])
    assert po.cost < 3e-3
    np.testing.assert_allclose(r[0], TRUTH_2R.lengths_mm, atol=0.2)
    np.testing.assert_allclose(k[0], TRUTH_2R.stiffness_nmm_per_rad, rtol=0.01)


# ---- stage end to end: measured reference ---------------------------------------------------
def test_measured_reference_from_a_shape_set(tmp_path, catheter):
    from mricath_cli.artifacts import Provenance, write_shape_set
    from mricath_cli.models.shapes import shapes_from_prb

    cur = np.array([[0.05, 0.0, 0.0], [0.0, 0.05, 0.02], [0.1, -0.03, 0.0], [0.0, 0.0, 0.08]])
    s = np.linspace(0.0, catheter.length_mm, 41)
    shapes = shapes_from_prb(TRUTH_2R, catheter, cur, None, s, SolverOptions(), False)
    shapes.model = "measured"
    shapes.valid = np.array([True, True, False, True])  # one frame not reconstructed
    write_shape_set(tmp_path / "shapes.h5", shapes, Provenance("test"))
    cfg = make_cfg(tmp_path, loads=None, reference={"measured": str(tmp_path / "shapes.h5")},
                   optimizer={"particles": 8, "iterations": 4})
    out = cal.run_calibrate(cfg, "test", tmp_path / "reference.h5")
    assert out.reference.source.startswith("measured") and out.reference.valid.tolist() == [True, True, False, True]
    assert out.params.meta["n_cases_used"] == 3
    obj, _ = cal.build_objective(out.problem, out.reference, None, cfg)
    assert obj.evaluate_model(TRUTH_2R).cost[0] < 1e-6  # interpolation along a rigid link is exact
    # loads and a measured reference together are refused
    with pytest.raises(cal.InputError, match="loads"):
        cal.resolve_problem(make_cfg(tmp_path, reference={"measured": str(tmp_path / "shapes.h5")}), "test")


# ---- CLI --------------------------------------------------------------------------------------
def test_cli_smoke_with_ci_config(tmp_path):
    out = tmp_path / "out" / "params.h5"
    r = run_cli("calibrate", CONFIGS / "calibrate_ci.yaml", "-o", out, cwd=tmp_path, env={"MRICATH_PROGRESS": "1"})
    assert r.returncode == 0, r.stderr
    assert "comparison" in r.stdout and "3R* (paper)" in r.stdout and "computed" in r.stdout
    # forced progress into a file: the rod reference in cases, the swarm in particles × iterations
    log = r.stderr.splitlines()
    assert any(x.startswith("reference: ") and " cases (100 %)" in x for x in log), r.stderr
    assert any(x.startswith("swarm (") and "particle evaluations" in x and "best " in x for x in log), r.stderr
    assert (out.parent / "params_convergence.png").stat().st_size > 1000
    assert not (tmp_path / "report.log").exists() and not Path("report.log").exists()
    from mricath_cli.artifacts import read_params
    from mricath_cli.config import ModelConfig
    from mricath_cli.models.inputs import build_catheter, build_prb, load_prb_params

    p = read_params(out)
    assert abs(p.lengths_mm.sum() - 101.35) <= 1e-12
    assert p.comparison_names[-1].startswith("3R*-ci")
    assert p.per_group.sum() == pytest.approx(p.objective, rel=1e-9)
    assert p.history_best_cost.size >= 1 and np.all(np.diff(p.history_best_cost) <= 0)
    # the calibrated model beats the uniform baseline even in this short run
    assert p.comparison_objective[-1] < p.comparison_objective[0]
    # the YAML export is accepted by PRBParamsFile / simulate and reproduces the parameters exactly
    ypath = out.with_suffix(".params.yaml")
    cfg_y, _ = load_config(PRBParamsFile, ypath)
    cath, _, _ = build_catheter(CONFIGS / "catheter.yaml")
    m = build_prb(ModelConfig(params=ypath), cath)
    np.testing.assert_array_equal(m.lengths_mm, p.lengths_mm)
    np.testing.assert_array_equal(m.stiffness_nmm_per_rad, p.stiffness_nmm_per_rad)
    m2 = load_prb_params(out)
    np.testing.assert_array_equal(m2.lengths_mm, p.lengths_mm)
    # a second run reuses the cached reference and gives the same result, bit for bit (with --json: the summary's
    # lines on stderr, the JSON on stdout)
    out2 = tmp_path / "out" / "params2.h5"
    r2 = run_cli("calibrate", CONFIGS / "calibrate_ci.yaml", "-o", out2, "--json", cwd=tmp_path,
                 env={"MRICATH_PROGRESS": "0"})
    assert r2.returncode == 0, r2.stderr
    assert any(x.startswith("reference ") and "reused" in x for x in r2.stderr.splitlines()), r2.stderr
    p2 = read_params(out2)
    d = json.loads(r2.stdout)
    assert d["summary"]["reference"]["reused"] is True and d["artifacts"]["params"] == str(out2)
    assert d["summary"]["objective"] == pytest.approx(p2.objective, rel=1e-12)
    assert [c["objective"] for c in d["summary"]["comparison"]] == pytest.approx(list(p2.comparison_objective), rel=1e-12)
    assert "comparison on the same reference" in r2.stderr
    np.testing.assert_array_equal(p2.lengths_mm, p.lengths_mm)
    np.testing.assert_array_equal(p2.history_best_cost, p.history_best_cost)
    # simulate accepts the export
    sim = tmp_path / "sim.yaml"
    sim.write_text(yaml.safe_dump({"catheter": str(CONFIGS / "catheter.yaml"), "model": {"params": str(ypath)},
                                   "actuation": {"currents_a": [[0.05, 0.0, 0.0]]}}))
    r3 = run_cli("simulate", sim, "-o", tmp_path / "shapes.h5", cwd=tmp_path)
    assert r3.returncode == 0, r3.stderr


BAD = [
    ({"optimizer": {"particles": 1}}, "optimizer.particles"),
    ({"optimizer": {"partcles": 10}}, "optimizer.partcles"),
    ({"optimizer": {"boundary": "periodic"}}, "optimizer.boundary"),
    ({"params": {"n": 3, "bend_nmm_per_rad": [5.0, 1.0]}}, "bend_nmm_per_rad"),
    ({"params": {"n": 3, "min_link_mm": 30.0}}, "params.min_link_mm"),
    ({"group_weights": {"nope": 1.0}}, "group_weights.nope"),
    ({"points": [{"at": "elbow"}]}, "points.0.at"),
    ({"points": [{"at": "tip", "alpha": -1}]}, "points.0.alpha"),
]


def test_bad_configs_exit_2_naming_the_field(tmp_path):
    from typer.testing import CliRunner

    from mricath_cli.main import app

    base = yaml.safe_load((CONFIGS / "calibrate_ci.yaml").read_text())
    base["catheter"] = str(CONFIGS / "catheter.yaml")
    base["loads"] = str(CONFIGS / "loads" / "table1.yaml")
    base["comparison"] = {"uniform_baseline": True}
    runner = CliRunner()
    for i, (patch, fld) in enumerate(BAD):
        data = {**base, **patch}
        p = tmp_path / f"bad{i}.yaml"
        p.write_text(yaml.safe_dump(data))
        res = runner.invoke(app, ["calibrate", str(p), "-o", str(tmp_path / f"p{i}.h5")])
        assert res.exit_code == 2, (fld, res.output)
        text = res.output.strip()
        assert fld in text and "Traceback" not in text, (fld, text)
        assert len(text.splitlines()) == 1, text
        assert not (tmp_path / f"p{i}.h5").exists()
    # the subprocess path prints the same single line on stderr
    r = run_cli("calibrate", tmp_path / "bad0.yaml", "-o", tmp_path / "x.h5", cwd=tmp_path)
    assert r.returncode == 2 and "optimizer.particles" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_rod_reference_agrees_with_a_fine_prb_reference(tmp_path):
    """The rod path of the reference (points sorted/unsorted, frames, quaternions) against a
    second method: a fine centred PRB, which converges to the rod as n grows."""
    pts = [{"at": "tip"}, {"at": 30.0}, {"at": "coil_set"}]  # deliberately unsorted
    cfg_r = make_cfg(tmp_path, points=pts, reference={"model": {"type": "rod"}})
    cfg_p = make_cfg(tmp_path, points=pts, reference={"model": {"type": "prb", "n": 48, "layout": "centered"}})
    pr = cal.resolve_problem(cfg_r, "t")
    rod, _ = cal.get_reference(pr, cfg_r, tmp_path / "rod.h5", cal.Provenance("t"), "t")
    prb, _ = cal.get_reference(cal.resolve_problem(cfg_p, "t"), cfg_p, tmp_path / "prb.h5", cal.Provenance("t"), "t")
    assert rod.source == "rod" and rod.valid.all()
    np.testing.assert_allclose(rod.s_mm, [101.35, 30.0, 72.9])
    defl = np.linalg.norm(rod.positions_mm[..., :2], axis=-1)
    assert defl[:, 0].max() > 5.0  # the loads bend the catheter visibly
    err = np.linalg.norm(rod.positions_mm - prb.positions_mm, axis=-1)
    assert err.max() < 0.005 * 101.35
    ang = 2 * np.arccos(np.clip(np.abs(np.einsum("cpi,cpi->cp", rod.quaternions_wxyz, prb.quaternions_wxyz)), 0, 1))
    assert ang.max() < 0.02
    # a rod-referenced objective is small for the fine PRB and large for a uniform 2R
    obj, _ = cal.build_objective(pr, rod, None, cfg_r)
    cath = pr.catheter
    assert obj.evaluate_model(PRBModel.centered(cath.tube, 48)).cost[0] < 0.02 * obj.evaluate_model(PRBModel.uniform(cath.tube, 2)).cost[0]
