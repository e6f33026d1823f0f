"""Rod solver speed: one solve per case on the paper's Table I loads and at 0.1 A coil currents.

Comparators (same process): the RK4-only floor (the solve's segment maps, each timed alone in
the compiled RK4), cold solves for the warm-started trajectory, and textbook single shooting with
scipy ``solve_ivp`` (RK45, rtol 1e-8) piecewise between the load points + ``scipy.optimize.root``
(hybr) on the base wrench, no continuation. Targets: issue 13's table.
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


def _jobs(quick: bool):
    from ..config import CatheterConfig, load_config
    from ..physics.loads import stack_load_sets
    from ..models.inputs import load_set_from_file

    root_dir = Path(__file__).resolve().parents[2] / "configs"
    cat = load_config(CatheterConfig, root_dir / "catheter.yaml")[0].to_physics()
    cases, *_ = load_set_from_file(root_dir / "loads" / "table1.yaml", cat)
    nc = cat.n_coils
    curr = [0.1 * np.eye(nc)[k][None] for k in range(nc)] + [np.full((1, nc), 0.1), np.array([[0.1, -0.1, 0.05]])]
    jobs = [(np.zeros((1, nc)), stack_load_sets([c]), c.name) for c in cases] + \
           [(c, None, f"currents={c[0].tolist()}") for c in curr]
    return cat, (jobs[::3] if quick else jobs), root_dir


def _rk4_map_time(cat, p) -> float:
    """Seconds per segment map: the compiled RK4 alone over one segment (the algorithm's floor)."""
    from ..physics.rod import shooting as R
    from ..physics.rod._kernel import rk4_kernel
    from . import median_time

    rod, _ = R._setup(cat, np.zeros((1, cat.n_coils)), None, p, 1)
    K = 2000
    Y = np.tile(R._unloaded(rod, 1)[0], (K // rod.M + 1, 1))[:K]
    Y[:, 15:18] = 0.5
    H = np.resize(rod.h, K)
    z = np.zeros((K, 3))
    C = np.ascontiguousarray(np.broadcast_to(rod.c, (K, 3)))
    out = np.empty_like(Y)
    return median_time(lambda: rk4_kernel(Y, H, z, z, C, np.zeros(3), np.zeros(3), False, rod.bt, rod.steps, out),
                       repeat=9) / K


def run(quick: bool) -> list[str]:
    from ..physics.rod import RodParams, solve_rod
    from . import row

    cat, jobs, root_dir = _jobs(quick)
    L = cat.length_mm
    s = np.linspace(0, L, 101)
    p = RodParams()
    repeat = 3 if quick else 5
    times, tips, conv, work = [], {}, [], []
    for cur, w, name in jobs:
        solve_rod(cat, cur, w, s, p)  # warm-up
        ts = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            sol = solve_rod(cat, cur, w, s, p)
            ts.append(time.perf_counter() - t0)
        times.append(statistics.median(ts))
        tips[name] = sol.positions_mm[0]
        conv.append(bool(sol.converged[0]))
        work.append(int(sol.segment_maps[0]))
    t_map = _rk4_map_time(cat, p)
    floors = [n * t_map for n in work]
    med, worst, fmed = statistics.median(times), max(times), statistics.median(floors)
    lines = [f"rod (multiple shooting, RK4 {p.segments}x{p.steps_per_segment}, compiled Newton, condensed block solve): "
             f"{len(jobs)} cold single solves (Table I + 0.1 A currents), median {1e3 * med:.2f} ms, max {1e3 * worst:.1f} ms, "
             f"converged {sum(conv)}/{len(conv)}; RK4-only floor (segment maps × {1e6 * t_map:.2f} µs each) median "
             f"{1e3 * fmed:.2f} ms",
             row("Rod cold single solve, median over Table I and 0.1 A currents", f"{1e3 * med:.2f} ms", "≤ 3 ms",
                 f"×{med / fmed:.2f} the RK4-only floor ({1e3 * fmed:.2f} ms)", med <= 3e-3)]
    lines += _accuracy_lines(cat, jobs, s, tips, L)
    lines += _trajectory_lines(cat, root_dir, s, p, quick)
    lines += _segment_lines(cat, jobs[-1], quick)
    lines += _batch_lines(cat, s, quick)
    lines += _baseline_lines(cat, jobs, tips, times, quick)
    lines.append(_thread_limit_line(cat, jobs[:3], s, p))
    return lines


def _accuracy_lines(cat, jobs, s, tips, L) -> list[str]:
    """The default tolerance against a 1e-14 solve of the same discretization: asserted ≤ 1e-9 L."""
    from ..physics.rod import RodParams, solve_rod

    tight = RodParams(tol=1e-14)
    dev = max(np.abs(solve_rod(cat, c, w, s, tight).positions_mm[0] - tips[n]).max() for c, w, n in jobs) / L
    assert dev <= 1e-9, f"rod shapes moved by {dev:.2e} L against a 1e-14-tolerance solve"
    return [f"accuracy: max shape difference against a 1e-14-tolerance solve {dev:.1e} L (asserted ≤ 1e-9 L; the previous dense-inverse solver was 1.6e-9 L off, its own convergence error)"]


def _trajectory_lines(cat, root_dir, s, p, quick) -> list[str]:
    """Warm-started along the demo currents trajectory (configs/simulate_rod.yaml), per case.

    Judged on the process's CPU time (all its threads), which is the wall time of this single-threaded solve on
    an idle core; the wall time and the load average are printed beside it. The full ``make bench`` once read
    2.6 ms/case where the rod bench alone read 1.3 ms. Measured: run after each earlier bench module in one
    process, the solving thread's CPU time stayed at 1.5–1.6 ms/case while the wall time followed the machine's
    load (2.8–10 ms/case at load averages 8–11 on 2 cores); and the trajectory's parity check ran on numba's
    threads, whose spin after the parallel region cost 0.6 ms CPU per case and, on a busy machine, a core
    (now serial below ``shooting.PARITY_PARALLEL_MIN`` cases: 2.06 → 1.49 ms CPU per case)."""
    import os

    from ..physics.rod import solve_rod
    from ..models.inputs import read_currents_csv
    from . import row

    U = read_currents_csv(root_dir / "currents_demo.csv", cat.coil_names)
    r = 2 if quick else 5
    load0 = os.getloadavg()[0]
    tw, cw = (t / len(U) for t in _wall_and_cpu(lambda: solve_rod(cat, U, None, s, p, warm_start=True), r))
    tc, cc = (t / len(U) for t in _wall_and_cpu(lambda: [solve_rod(cat, U[b:b + 1], None, s, p) for b in range(len(U))], r))
    load = 0.5 * (load0 + os.getloadavg()[0])
    return [f"rod along the demo trajectory ({len(U)} cases, warm-started, one after the other): {1e3 * cw:.2f} ms "
            f"per case CPU ({1e3 * tw:.2f} ms wall, load average {load:.1f} on {os.cpu_count()} cores); cold single "
            f"solves of the same cases {1e3 * cc:.2f} ms CPU ({1e3 * tc:.2f} ms wall)",
            row("Rod along the demo trajectory (CPU time: the wall time on an idle core)",
                f"{1e3 * cw:.2f} ms/case", "≤ 2 ms/case",
                f"×{cc / cw:.2f} the speed of cold single solves ({1e3 * cc:.2f} ms); wall {1e3 * tw:.2f} ms at load "
                f"{load:.1f}", cw <= 2e-3)]


def _wall_and_cpu(fn, repeat: int) -> tuple[float, float]:
    """Medians of the wall time and of the process's CPU time of ``fn`` (s), after one warm-up call."""
    fn()
    w, c = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        w.append(time.perf_counter() - t0)
        c.append(time.process_time() - c0)
    return statistics.median(w), statistics.median(c)


def _segment_lines(cat, job, quick) -> list[str]:
    """Cost against the number of shooting segments: linear when the block solve is linear."""
    from ..physics.rod import RodParams, solve_rod
    from . import median_time, row

    cur, w, name = job
    s = np.array([cat.length_mm])
    out = []
    for m in (8, 16, 32, 64):
        p = RodParams(segments=m)
        sol = solve_rod(cat, cur, w, s, p)
        t = median_time(lambda p=p: solve_rod(cat, cur, w, s, p), repeat=3 if quick else 7)
        out.append((m, t, int(sol.segment_maps[0])))
    per = [t / n for _, t, n in out]
    growth = out[-1][1] / out[0][1]
    txt = ", ".join(f"{m}: {1e3 * t:.2f} ms" for m, t, _ in out)
    return [f"rod cost against segments ({name}): {txt}; time per segment map {1e6 * per[0]:.2f} → {1e6 * per[-1]:.2f} µs",
            row("Rod cost in the number of segments, 8 → 64", f"×{growth:.1f} for ×8 segments", "linear (≈ ×8)",
                f"per segment map ×{per[-1] / per[0]:.2f}", per[-1] <= 1.5 * per[0])]


def _batch_lines(cat, s, quick) -> list[str]:
    """A batch of cold solves with random currents ±0.1 A: one thread against all of numba's."""
    import numba

    from ..physics.rod import solve_rod
    from . import median_time

    U = np.random.default_rng(0).uniform(-0.1, 0.1, size=(8 if quick else 32, cat.n_coils))
    n0, nmax = numba.get_num_threads(), numba.config.NUMBA_NUM_THREADS
    out = {}
    try:
        for n in sorted({1, nmax}):
            numba.set_num_threads(n)
            out[n] = median_time(lambda: solve_rod(cat, U, None, s), repeat=2 if quick else 3) / len(U)
    finally:
        numba.set_num_threads(n0)
    return [f"rod batch of {len(U)} cold solves (random currents ±0.1 A): {1e3 * out[1]:.2f} ms/case on 1 thread, "
            f"{1e3 * out[nmax]:.2f} ms/case on {nmax} (×{out[1] / out[nmax]:.2f}); results identical for any thread count "
            f"(tests/test_rod_kernel.py)"]


def _baseline_lines(cat, jobs, tips, times, quick) -> list[str]:
    """Textbook single shooting with scipy on a subset (slow, and it fails at the large loads)."""
    from ..physics.loads import stack_load_sets

    L = cat.length_mm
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
            berr.append(np.linalg.norm(tip - tips[name][-1]) / L)
    bmed = statistics.median(bt)
    rmed = statistics.median(times[::step])
    lines = [f"baseline (scipy solve_ivp RK45 + root single shooting): {len(sub)} solves, median {1e3 * bmed:.1f} ms, "
             f"converged {bconv}/{len(sub)}; rod median on the same cases {1e3 * rmed:.2f} ms; speed-up ×{bmed / rmed:.1f}"]
    if berr:
        lines.append(f"agreement with the baseline where it converged: max tip difference {max(berr):.2e} L")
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
