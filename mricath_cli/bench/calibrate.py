"""Benchmark of ``mricath calibrate`` (paper Sec. IV): the batched eq. (9a) objective and full calibrations.

* The swarm objective: 40 particles × the 30 Table I loads in one batched equilibrium
  call, against a baseline that solves the particles one call each (same process).
* The full Table I calibrations with ``configs/calibrate_3r.yaml`` (default swarm,
  40 particles × up to 200 iterations, rod reference), 6R and 9R (``calibrate_6r.yaml``,
  ``calibrate_9r.yaml``), the rod reference computed once and cached (its time is printed
  apart): rows ``name | measured | target | ratio | met?`` (issue 13: 3R* ≤ 3 s, 9R* ≤ 15 s),
  the time of the Nelder–Mead polish, and the objective of uniform 3R, paper 3R* and the new
  model. The new model's objective is recomputed on the numpy solver path and asserted to
  agree to 1e-9.
``--quick`` uses ``configs/calibrate_ci.yaml`` (fine-PRB reference, small swarm).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from . import median_time, row

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def _objective_lines(cfg_path: Path, work: Path, quick: bool) -> list[str]:
    from ..artifacts import Provenance
    from ..config import CalibrateConfig, load_config
    from ..stages import calibrate as cal

    cfg, _ = load_config(CalibrateConfig, cfg_path)
    problem = cal.resolve_problem(cfg, str(cfg_path))
    space = cal.build_space(cfg, problem.catheter, "bench")
    ref, _ = cal.get_reference(problem, cfg, work / "reference.h5", Provenance("bench"), "bench")
    obj, use = cal.build_objective(problem, ref, space, cfg)
    P = 40
    X = np.random.default_rng(0).random((P, space.dim))
    batched = median_time(lambda: obj(X), repeat=3 if quick else 7)
    looped = median_time(lambda: [obj(X[i:i + 1]) for i in range(P)], repeat=1 if quick else 3)
    return [f"objective eq. (9a), {P} particles × {use.size} loads ({P * use.size} equilibria), {cfg.params.n}R:",
            f"  batched (one solver call): {1e3 * batched:8.1f} ms   per particle: {1e3 * batched / P:.2f} ms",
            f"  baseline, one call per particle: {1e3 * looped:8.1f} ms   ratio baseline/batched: {looped / batched:.1f}x"]


def _calibration_lines(cfg_path: Path, work: Path, target_s: float | None) -> list[str]:
    from ..config import CalibrateConfig, load_config
    from ..physics.equilibrium import SolverOptions
    from ..stages import calibrate as cal

    cfg, text = load_config(CalibrateConfig, cfg_path)
    ref_path = work / "reference.h5"
    marks: dict[str, float] = {}

    def progress(phase, step, total, best):
        marks.setdefault(phase, time.perf_counter())

    t0 = time.perf_counter()
    out = cal.run_calibrate(cfg, str(cfg_path), ref_path, text, cfg_path, progress)
    total = time.perf_counter() - t0
    polish_s = total - (marks["polish"] - t0) if "polish" in marks else 0.0
    p = out.params
    ref_note = "reused" if out.reference_reused else f"computed {out.reference.compute_time_s:.1f} s"
    lines = []
    if target_s is not None:
        lines.append(row(f"{p.model_name} calibration ({cfg_path.name}), reference cached", f"{total:.2f} s",
                         f"≤ {target_s:g} s", f"{total / target_s:.2f}× target", total <= target_s))
    lines += [f"    {cfg_path.name}: {p.model_name}, {cfg.optimizer.particles} particles × {out.swarm.iterations}/"
              f"{cfg.optimizer.iterations} iterations, reference {out.reference.source} ({ref_note})",
              f"    time: total {total:.2f} s, optimization {out.optimize_s:.2f} s (Nelder–Mead polish {polish_s:.2f} s, "
              f"{p.meta['polish_evaluations']} evaluations), {p.meta['cases_solved']} equilibria solved"]
    for name, v, tip in zip(p.comparison_names, p.comparison_objective, p.comparison_tip_error_mean_mm):
        lines.append(f"    objective {name:<16} {v:9.5f}   mean tip error {tip:6.3f} mm")
    base = p.comparison_objective[:-1]
    if base.size:
        lines.append(f"    new / best baseline: {p.comparison_objective[-1] / base.min():.3f}"
                     f" ({'beats' if np.all(p.comparison_objective[-1] < base) else 'does NOT beat'} every baseline)")
    # the objective of the new model on the numpy solver path (the solver before issue 13)
    obj, _ = cal.build_objective(out.problem, out.reference, cal.build_space(cfg, out.problem.catheter, "bench"), cfg)
    c_new = obj.evaluate_model(out.model).cost[0]
    obj.options = SolverOptions(**{**obj.options.__dict__, "backend": "numpy"})
    c_np = obj.evaluate_model(out.model).cost[0]
    assert abs(c_new - c_np) <= 1e-9, f"{cfg_path.name}: objective {c_new} (compiled) against {c_np} (numpy)"
    lines.append(f"    objective of the new model on the numpy solver path: |Δ| = {abs(c_new - c_np):.1e}")
    return lines


def run(quick: bool) -> list[str]:
    lines: list[str] = []
    with tempfile.TemporaryDirectory(prefix="mricath-bench-calibrate-") as d:
        work = Path(d)
        if quick:
            lines += _objective_lines(CONFIGS / "calibrate_ci.yaml", work, True)
            lines += _calibration_lines(CONFIGS / "calibrate_ci.yaml", work, None)
            return lines
        t0 = time.perf_counter()
        lines += _objective_lines(CONFIGS / "calibrate_3r.yaml", work, False)  # computes the rod reference
        lines.append(f"(rod reference and objective set-up: {time.perf_counter() - t0:.1f} s)")
        lines.append("name | measured | target | ratio | met?")
        for name, target in (("calibrate_3r.yaml", 3.0), ("calibrate_6r.yaml", None), ("calibrate_9r.yaml", 15.0)):
            lines += _calibration_lines(CONFIGS / name, work, target)
    return lines
