"""PRB equilibrium (eq. 8) benchmarks: single-solve latency, batched throughput, naive baseline.

Baseline (same process, same cases): ``scipy.optimize.minimize(method="BFGS")`` with
finite-difference gradients on the same potential U(θ) of eq. (8), evaluated by the
vectorized numpy reference (``evaluate_numpy``) — the naive way to solve eq. (8).
"""

from __future__ import annotations

import time

import numpy as np

from . import median_time


def _setup():
    from ..config import CatheterConfig, load_config
    from pathlib import Path

    cfg, _ = load_config(CatheterConfig, Path(__file__).resolve().parents[2] / "configs" / "catheter.yaml")
    return cfg.to_physics()


def run(quick: bool) -> list[str]:
    from scipy.optimize import minimize

    from ..physics.equilibrium import evaluate_numpy, solve_equilibrium
    from ..physics.loads import pack_loads
    from ..physics.prb import PRBModel

    cath = _setup()
    rng = np.random.default_rng(0)
    ncase = 10 if quick else 30
    currents = rng.uniform(-0.1, 0.1, size=(ncase, 3))
    lines = []
    for n in (3, 9):
        model = PRBModel.uniform(cath.tube, n)
        m1 = model.broadcast(1)
        loads = [pack_loads(cath, 1, currents[i:i + 1], None, link_lengths_mm=m1.lengths_mm) for i in range(ncase)]
        solve_equilibrium(m1, loads[0])  # compile / warm up
        times, conv = [], 0
        for L in loads:
            t = median_time(lambda: solve_equilibrium(m1, L), repeat=5, warmup=0)
            times.append(t)
        sols = [solve_equilibrium(m1, L) for L in loads]
        conv = sum(int(s.converged[0]) for s in sols)
        ours = float(np.median(times))

        def energy(x, L):
            return float(evaluate_numpy(m1.lengths_mm, m1.stiffness_nmm_per_rad, x.reshape(1, n, 3), L, False).energy[0])

        base_t, base_err = [], []
        for L, s in zip(loads[: max(3, ncase // 3)], sols):
            t0 = time.perf_counter()
            res = minimize(energy, np.zeros(3 * n), args=(L,), method="BFGS", options={"gtol": 1e-8})
            base_t.append(time.perf_counter() - t0)
            base_err.append(np.abs(res.x - s.theta.ravel()).max())
        base = float(np.median(base_t))
        target = {3: 1.0, 9: 3.0}[n]
        lines.append(f"{n}R single solve from straight: median {1e3 * ours:.3f} ms over {ncase} current cases "
                     f"(target ≤ {target:g} ms; paper MATLAB {209 if n == 3 else 1196} ms), converged {conv}/{ncase}")
        lines.append(f"    baseline scipy BFGS + FD gradient on numpy U(θ): median {1e3 * base:.1f} ms  → speed-up ×{base / ours:.0f} "
                     f"(max |Δθ| vs ours {max(base_err):.1e} rad)")
    # batched throughput, one core
    B = 4000 if quick else 20000
    model = PRBModel.uniform(cath.tube, 3)
    cur = rng.uniform(-0.1, 0.1, size=(B, 3))
    mb = model.broadcast(B)
    L = pack_loads(cath, B, cur, None, link_lengths_mm=mb.lengths_mm)
    t = median_time(lambda: solve_equilibrium(mb, L), repeat=3, warmup=0)
    r = solve_equilibrium(mb, L)
    lines.append(f"3R batched: {B} solves in {t:.3f} s → {B / t:,.0f} solves/s (target ≥ 20,000/s), converged "
                 f"{int(r.converged.sum())}/{B}, median iterations {int(np.median(r.iterations))}; "
                 f"×{(B / t) * ours:.1f} the single-solve rate")
    return lines
