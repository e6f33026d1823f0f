"""Rod solver speed: one solve per case on the paper's Table I loads and at 0.1 A coil currents.

Baseline (same process): textbook single shooting, scipy ``solve_ivp`` (RK45, rtol 1e-8)
piecewise between the load points + ``scipy.optimize.root`` (hybr) on the base wrench,
no continuation. Target: median ≤ 20 ms per single solve (issue 3).
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import numpy as np


def _baseline_solve(catheter, currents, wr, s_c):
    """Single shooting with scipy; returns (tip position, converged)."""
    from scipy.integrate import solve_ivp
    from scipy.optimize import root

    tube = catheter.tube
    L, EI, GJ = tube.length_mm, tube.bending_rigidity_nmm2, tube.torsional_rigidity_nmm2
    kinv = np.array([1 / EI, 1 / EI, 1 / GJ])
    fg = catheter.weight_per_length_n_per_mm * catheter.gravity_unit
    b = 1e-3 * catheter.b0
    mu = catheter.coil_moments_body_amm2(np.asarray(currents)[0])[0] if catheter.coil_sets else np.zeros(3)
    wc = catheter.coil_set_net_weight_n(catheter.coil_sets[0]) * catheter.gravity_unit if catheter.coil_sets else 0
    pts = {}
    for k, s in enumerate(wr.s_mm):
        f, t = pts.get(float(s), (np.zeros(3), np.zeros(3)))
        pts[float(s)] = (f + wr.force_n[0, k], t + wr.torque_nmm[0, k])
    pts.setdefault(float(s_c), (np.zeros(3), np.zeros(3)))
    breaks = sorted(set([0.0, L] + list(pts)))

    def rhs(_, y):
        R = y[3:12].reshape(3, 3)
        n, m = y[12:15], y[15:18]
        u = kinv * (R.T @ m)
        dp = R[:, 2]
        return np.concatenate([dp, (R @ np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])).ravel(),
                               -fg, np.cross(n, dp)])

    def shoot(w0):
        y = np.concatenate([np.zeros(3), np.eye(3).ravel(), w0[:3], w0[3:]])
        for a, c in zip(breaks[:-1], breaks[1:]):
            y = solve_ivp(rhs, (a, c), y, rtol=1e-8, atol=1e-10).y[:, -1]
            f, t = pts.get(c, (np.zeros(3), np.zeros(3)))
            if c == s_c:
                f = f + wc
                t = t + np.cross(y[3:12].reshape(3, 3) @ mu, b)
            y[12:15] -= f
            y[15:18] -= t
        return y

    sol = root(lambda w: shoot(w)[12:18], np.zeros(6), method="hybr")
    return shoot(sol.x)[0:3], bool(sol.success)


def run(quick: bool) -> list[str]:
    from ..config import CatheterConfig, load_config
    from ..physics.loads import stack_load_sets
    from ..physics.rod import RodParams, solve_rod
    from ..stages.common import load_set_from_file

    root_dir = Path(__file__).resolve().parents[2] / "configs"
    cfg, _ = load_config(CatheterConfig, root_dir / "catheter.yaml")
    cat = cfg.to_physics()
    cases, *_ = load_set_from_file(root_dir / "loads" / "table1.yaml", cat)
    L = cat.length_mm
    s = np.linspace(0, L, 101)
    nc = cat.n_coils
    curr = [0.1 * np.eye(nc)[k][None] for k in range(nc)] + [np.full((1, nc), 0.1), np.array([[0.1, -0.1, 0.05]])]
    jobs = [(np.zeros((1, nc)), stack_load_sets([c]), c.name) for c in cases] + \
           [(c, None, f"currents={c[0].tolist()}") for c in curr]
    if quick:
        jobs = jobs[::3]
    p = RodParams()
    repeat = 3 if quick else 5
    times, tips, conv = [], {}, []
    for cur, w, name in jobs:
        solve_rod(cat, cur, w, s, p)  # warm-up
        ts = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            sol = solve_rod(cat, cur, w, s, p)
            ts.append(time.perf_counter() - t0)
        times.append(statistics.median(ts))
        tips[name] = sol.positions_mm[0, -1]
        conv.append(bool(sol.converged[0]))
    med = statistics.median(times)
    worst = max(times)
    lines = [f"rod (multiple shooting, RK4 {p.segments}x{p.steps_per_segment}): {len(jobs)} single solves "
             f"(Table I + 0.1 A currents), median {1e3 * med:.2f} ms, max {1e3 * worst:.1f} ms, "
             f"converged {sum(conv)}/{len(conv)}  [target ≤ 20 ms median: {'met' if med <= 0.02 else 'NOT met'}]"]
    # baseline on a subset (it is slow and fails at the large loads)
    step = 4 if not quick else 3
    sub = jobs[::step]
    bt, bconv, berr = [], 0, []
    wr0 = stack_load_sets([])
    for cur, w, name in sub:
        t0 = time.perf_counter()
        tip, ok = _baseline_solve(cat, cur, w if w is not None else wr0, cat.coil_sets[0].s_mm)
        bt.append(time.perf_counter() - t0)
        bconv += ok
        if ok:
            berr.append(np.linalg.norm(tip - tips[name]) / L)
    bmed = statistics.median(bt)
    rmed = statistics.median(times[::step])
    lines.append(f"baseline (scipy solve_ivp RK45 + root single shooting): {len(sub)} solves, median {1e3 * bmed:.1f} ms, "
                 f"converged {bconv}/{len(sub)}; rod median on the same cases {1e3 * rmed:.2f} ms; "
                 f"speed-up ×{bmed / rmed:.1f}")
    if berr:
        lines.append(f"agreement with the baseline where it converged: max tip difference {max(berr):.2e} L")
    lines.append(_thread_limit_line(cat, jobs[:3], s, p))
    return lines


def _thread_limit_line(cat, jobs, s, p) -> str:
    """The scoped BLAS limit (physics/_threads.py) against the same solves with BLAS's own thread count."""
    from threadpoolctl import threadpool_info

    from ..physics.rod import solve_rod

    raw = solve_rod.__wrapped__  # the solver without its thread limit
    n = max((i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"), default=1)
    t_lim = statistics.median([_time(lambda: [solve_rod(cat, c, w, s, p) for c, w, _ in jobs]) for _ in range(3)])
    t_raw = statistics.median([_time(lambda: [raw(cat, c, w, s, p) for c, w, _ in jobs]) for _ in range(3)])
    return (f"BLAS thread limit scoped around the solver (numpy imported first, BLAS default {n} thread(s)): {len(jobs)} rod "
            f"solves {1e3 * t_lim:.1f} ms, without the limit {1e3 * t_raw:.1f} ms (×{t_raw / t_lim:.2f})")


def _time(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0
