"""Benchmark of ``mricath calibrate`` (paper Sec. IV): the batched eq. (9a) objective and full calibrations.

* The swarm objective: 40 particles × the 30 Table I loads in one batched equilibrium
  call, against a baseline that solves the particles one call each (same process).
* The full Table I 3R* calibration with ``configs/calibrate_3r.yaml`` (default swarm,
  40 particles × up to 200 iterations, rod reference; target ≤ 60 s on a 2-core
  machine), printing time and the objective of uniform 3R, paper 3R* and new 3R*.
  The full run adds 6R and 9R (``configs/calibrate_6r.yaml``, ``calibrate_9r.yaml``).
``--quick`` uses ``configs/calibrate_ci.yaml`` (fine-PRB reference, small swarm).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from . import median_time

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
    from ..stages import calibrate as cal

    cfg, text = load_config(CalibrateConfig, cfg_path)
    ref_path = work / "reference.h5"
    t0 = time.perf_counter()
    out = cal.run_calibrate(cfg, str(cfg_path), ref_path, text, cfg_path)
    total = time.perf_counter() - t0
    p = out.params
    ref_note = "reused" if out.reference_reused else f"computed {out.reference.compute_time_s:.1f} s"
    lines = [f"{cfg_path.name}: {p.model_name}, {cfg.optimizer.particles} particles × {out.swarm.iterations}/"
             f"{cfg.optimizer.iterations} iterations, reference {out.reference.source} ({ref_note})",
             f"  time: total {total:.1f} s, optimization {out.optimize_s:.1f} s, "
             f"{p.meta['cases_solved']} equilibria solved"]
    for name, v, tip in zip(p.comparison_names, p.comparison_objective, p.comparison_tip_error_mean_mm):
        lines.append(f"  objective {name:<16} {v:9.5f}   mean tip error {tip:6.3f} mm")
    base = p.comparison_objective[:-1]
    if base.size:
        lines.append(f"  new / best baseline: {p.comparison_objective[-1] / base.min():.3f}"
                     f" ({'beats' if np.all(p.comparison_objective[-1] < base) else 'does NOT beat'} every baseline)")
    if target_s is not None:
        lines.append(f"  target ≤ {target_s:.0f} s: {'met' if total <= target_s else 'MISSED'} ({total:.1f} s)")
    return lines


def run(quick: bool) -> list[str]:
    lines: list[str] = []
    with tempfile.TemporaryDirectory(prefix="mricath-bench-calibrate-") as d:
        work = Path(d)
        if quick:
            lines += _objective_lines(CONFIGS / "calibrate_ci.yaml", work, True)
            lines += _calibration_lines(CONFIGS / "calibrate_ci.yaml", work, None)
            return lines
        lines += _objective_lines(CONFIGS / "calibrate_3r.yaml", work, False)
        # the rod reference is computed by the first objective set-up; time the 3R* run from a cold cache too
        (work / "reference.h5").unlink(missing_ok=True)
        lines += _calibration_lines(CONFIGS / "calibrate_3r.yaml", work, 60.0)
        for name in ("calibrate_6r.yaml", "calibrate_9r.yaml"):
            lines += _calibration_lines(CONFIGS / name, work, None)
    return lines
