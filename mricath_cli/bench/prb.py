"""PRB equilibrium (eq. 8) benchmarks (issue 13): single-solve latency, batched throughput, the crossover.

Comparators, measured in this process on the same cases:

* the **compiled yardstick**: a plain Newton written here in numba on the same kernel
  (:func:`..physics.prb._kernel.eval_case`): Cholesky step, the same step cap and Armijo
  backtracking on U, no saddle escape, no stability test, no restarts, no Python between
  iterations — the floor for this algorithm;
* the **naive baseline**: ``scipy.optimize.minimize(method="BFGS")`` with finite-difference
  gradients on the same potential U(θ), evaluated by the vectorized numpy reference
  (``evaluate_numpy``).

The solver's results are asserted to agree with the numpy batched path (the solver before
issue 13) to 1e-9 rad, with the same iterations.
"""

from __future__ import annotations

import statistics
import time

import numpy as np
from numba import njit

from . import median_time, row
from ..physics.prb._kernel import cholesky_factor, cholesky_newton, eval_case, workspace

TOL_AGREE_RAD = 1e-9


@njit(cache=True)
def _yardstick(lengths, k, s, fw, fb, tw, tb, mub, bf, tol, max_iter, max_step, th):
    """Plain compiled Newton on U (conservative loads), θ (n, 3) in place; returns the iterations (−1: failed).

    Cholesky step (eigenvalue-modified where the Hessian is indefinite), the solver's step cap and Armijo
    backtracking on U; no saddle escape, no stability test, no restarts."""
    n = th.shape[0]
    N = 3 * n
    ws = workspace(n)
    g, gt = np.empty(N), np.empty(N)
    J, Jt, H, Lm = np.empty((N, N)), np.empty((N, N)), np.empty((N, N)), np.empty((N, N))
    y, d = np.empty(N), np.empty(N)
    tt = np.empty((n, 3))
    jac = n >= 0  # a run-time boolean: the solver's compile of eval_case serves (a literal True compiles another)
    e = eval_case(lengths, k, th, s, fw, fb, tw, tb, mub, bf, jac, g, J, ws)
    for it in range(max_iter + 1):
        rn, qn = 0.0, 0.0
        for i in range(n):
            for a in range(3):
                rn = max(rn, abs(g[3 * i + a]))
                qn = max(qn, abs(k[i, a] * th[i, a] - g[3 * i + a]))
        if rn <= tol * max(1.0, qn):
            return it
        if it == max_iter:
            return -1
        for r in range(N):
            for c in range(N):
                H[r, c] = 0.5 * (J[r, c] + J[c, r])
        if cholesky_factor(H, Lm):
            cholesky_newton(Lm, g, y, d)
        else:  # indefinite: the eigenvalue-modified Newton step
            w, V = np.linalg.eigh(H)
            floor = 1e-6 * max(1.0, np.abs(w).max())
            d[:] = -(V @ ((V.T @ g) / np.maximum(np.abs(w), floor)))
        slope, dmax = 0.0, 0.0
        for r in range(N):
            slope += g[r] * d[r]
            dmax = max(dmax, abs(d[r]))
        alpha = min(1.0, max_step / max(dmax, 1e-300))
        for _ in range(40):
            for i in range(n):
                for a in range(3):
                    tt[i, a] = th[i, a] + alpha * d[3 * i + a]
            et = eval_case(lengths, k, tt, s, fw, fb, tw, tb, mub, bf, jac, gt, Jt, ws)
            if et <= e + 1e-4 * alpha * slope or (dmax * alpha < 1e-5):
                break
            alpha *= 0.5
        th[:, :] = tt
        g[:] = gt
        J[:, :] = Jt
        e = et
    return -1


def _setup():
    from ..config import CatheterConfig, load_config
    from pathlib import Path

    cfg, _ = load_config(CatheterConfig, Path(__file__).resolve().parents[2] / "configs" / "catheter.yaml")
    return cfg.to_physics()


def _interleaved_medians(fns, cases, repeat: int) -> list[float]:
    """Per function: the median over cases of each case's median time (s), the functions timed in turn on each
    case and repetition, so that a shared machine's load changes touch all of them alike."""
    for fn, cs in zip(fns, cases):
        for c in cs:
            fn(c)
    ts = [[[] for _ in cs] for cs in cases]
    for _ in range(repeat):
        for i in range(len(cases[0])):
            for f, (fn, cs) in enumerate(zip(fns, cases)):
                t0 = time.perf_counter()
                fn(cs[i])
                ts[f][i].append(time.perf_counter() - t0)
    return [statistics.median(statistics.median(t) for t in per) for per in ts]


def _single_rows(cath, n: int, currents, quick: bool, naive: bool) -> list[str]:
    from scipy.optimize import minimize

    from ..physics.prb.equilibrium import SolverOptions, evaluate_numpy, solve_cases, solve_equilibrium
    from ..physics.loads import pack_loads
    from ..physics.prb import PRBModel

    model = PRBModel.uniform(cath.tube, n)
    m1 = model.broadcast(1)
    opts = SolverOptions()
    cases = [currents[i:i + 1] for i in range(currents.shape[0])]
    loads = [pack_loads(cath, 1, u, None, link_lengths_mm=m1.lengths_mm) for u in cases]
    sols = [solve_cases(model, cath, u) for u in cases]
    # agreement with the numpy batched path (the solver before issue 13), case by case
    ref = [solve_equilibrium(m1, L, options=SolverOptions(backend="numpy")) for L in loads]
    dth = max(np.abs(s.theta - r.theta).max() for s, r in zip(sols, ref))
    same_it = all(s.iterations[0] == r.iterations[0] for s, r in zip(sols, ref))
    assert dth <= TOL_AGREE_RAD and same_it, f"{n}R: compiled and numpy paths disagree (|Δθ| {dth:.1e}, same iterations {same_it})"
    conv = sum(int(s.converged[0]) for s in sols)
    rep = 5 if quick else 21

    args = [(m1.lengths_mm[0], m1.stiffness_nmm_per_rad[0], L.s_mm[0], L.f_world[0], L.f_body[0], L.tau_world[0],
             L.tau_body[0], L.mu_body[0], L.b_field[0]) for L in loads]
    yth, yit = [], []
    for a in args:
        th = np.zeros((n, 3))
        yit.append(_yardstick(*a, opts.tol_residual_nmm, opts.max_iter, opts.max_step_rad, th))
        yth.append(th)
    ok = [i for i, it in enumerate(yit) if it >= 0]
    ydth = max(np.abs(yth[i] - sols[i].theta[0]).max() for i in ok)
    assert ydth <= TOL_AGREE_RAD, f"{n}R: the yardstick's equilibria differ from the solver's by {ydth:.1e} rad"
    from ..physics._threads import single_threaded

    limited = single_threaded(solve_cases)
    yard, ours, lim = _interleaved_medians(  # the same cases, timed in turn
        [lambda a: _yardstick(*a, opts.tol_residual_nmm, opts.max_iter, opts.max_step_rad, np.zeros((n, 3))),
         lambda u: solve_cases(model, cath, u), lambda u: limited(model, cath, u)],
        [[args[i] for i in ok], [cases[i] for i in ok], [cases[i] for i in ok]], rep)
    lines = [row(f"{n}R single solve, public API (solve_cases: one compiled entry, packed arguments), currents only",
                 f"{1e6 * ours:.1f} µs",
                 "≤ 2× yardstick", f"{ours / yard:.2f}× yardstick ({1e6 * yard:.1f} µs)", ours <= 2 * yard)]
    lines.append(f"    a single compiled solve skips the BLAS thread limit (it makes no BLAS call worth a thread); with "
                 f"the limit around it (_threads.single_threaded, BLAS here at its own thread count) it would take "
                 f"{1e6 * lim:.1f} µs = {lim / yard:.2f}× yardstick")
    lines.append(f"    {len(cases)} random current cases ±0.1 A, converged {conv}/{len(cases)}; agrees with the numpy path "
                 f"(max |Δθ| {dth:.1e} rad, same iterations); yardstick converged {len(ok)}/{len(cases)}, max |Δθ| {ydth:.1e} rad")
    if naive:
        def energy(x, L):
            return float(evaluate_numpy(m1.lengths_mm, m1.stiffness_nmm_per_rad, x.reshape(1, n, 3), L, False).energy[0])

        base_t, base_err = [], []
        for L, s in list(zip(loads, sols))[: 3 if quick else 8]:
            t0 = time.perf_counter()
            res = minimize(energy, np.zeros(3 * n), args=(L,), method="BFGS", options={"gtol": 1e-8})
            base_t.append(time.perf_counter() - t0)
            base_err.append(np.abs(res.x - s.theta.ravel()).max())
        base = float(np.median(base_t))
        lines.append(row(f"{n}R single solve vs naive baseline (scipy BFGS + FD gradient on numpy U)",
                         f"{1e6 * ours:.1f} µs", "≥ 300× faster", f"{base / ours:.0f}× ({1e3 * base:.1f} ms)", base / ours >= 300))
        lines.append(f"    baseline max |Δθ| vs ours {max(base_err):.1e} rad")
    return lines


def _throughput(cath, B: int, rng, quick: bool) -> list[str]:
    import numba

    from ..physics.prb.equilibrium import SolverOptions, solve_cases
    from ..physics.prb import PRBModel

    model = PRBModel.uniform(cath.tube, 3)
    cur = rng.uniform(-0.1, 0.1, size=(B, cath.n_coils))
    rep = 3 if quick else 5
    threads = numba.get_num_threads()
    t_all = median_time(lambda: solve_cases(model, cath, cur), repeat=rep)
    r = solve_cases(model, cath, cur)
    numba.set_num_threads(1)
    try:
        t_one = median_time(lambda: solve_cases(model, cath, cur), repeat=rep)
        r1 = solve_cases(model, cath, cur)
    finally:
        numba.set_num_threads(threads)
    assert np.array_equal(r.theta, r1.theta), "batched results depend on the thread count"
    sub = slice(0, min(B, 2000))
    ref = solve_cases(model, cath, cur[sub], options=SolverOptions(backend="numpy"))
    dth = np.abs(ref.theta - r.theta[sub]).max()
    assert dth <= TOL_AGREE_RAD and np.array_equal(ref.iterations, r.iterations[sub]), f"batched: |Δθ| {dth:.1e}"
    rate, rate1 = B / t_all, B / t_one
    return [row(f"3R batched, all cores ({threads} threads), random currents ±0.1 A", f"{rate:,.0f} solves/s",
                "≥ 60,000/s", f"{rate / 60000:.2f}× target", rate >= 60000),
            f"    B = {B}: one thread {rate1:,.0f} solves/s, scaling ×{rate / rate1:.2f} on {threads} threads; converged "
            f"{int(r.converged.sum())}/{B}, median iterations {int(np.median(r.iterations))}; bit-identical with 1 and "
            f"{threads} threads; first {ref.theta.shape[0]} agree with the numpy path (max |Δθ| {dth:.1e} rad, same iterations)"]


def _crossover(cath, rng, quick: bool) -> list[str]:
    """Compiled (one thread) against the numpy batched path, per batch size."""
    import numba

    from ..physics.prb.equilibrium import COMPILED_MAX_BATCH, SolverOptions, solve_cases
    from ..physics.prb import PRBModel

    out = []
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        for n in (3, 9):
            model = PRBModel.uniform(cath.tube, n)
            parts, lost = [], []
            for B in ((1, 64, 1024) if quick else (1, 16, 256, 4096)):
                cur = rng.uniform(-0.1, 0.1, size=(B, cath.n_coils))
                rep = 3 if B > 1000 else 7
                tc = median_time(lambda: solve_cases(model, cath, cur, options=SolverOptions(backend="compiled")), repeat=rep)
                tn = median_time(lambda: solve_cases(model, cath, cur, options=SolverOptions(backend="numpy")), repeat=rep)
                parts.append(f"B={B}: ×{tn / tc:.1f}")
                if tn < tc:
                    lost.append(B)
            out.append(f"    crossover {n}R, compiled (1 thread) / numpy batched speed: " + ", ".join(parts)
                       + ("; compiled faster at every size" if not lost else f"; numpy faster at B = {lost}"))
    finally:
        numba.set_num_threads(threads)
    out.append(f"    auto backend: compiled below {COMPILED_MAX_BATCH} cases" if COMPILED_MAX_BATCH else
               "    auto backend: compiled at every batch size (equilibrium.COMPILED_MAX_BATCH = None)")
    return out


COMPILE_TARGET_S = 15.0
"""Issue 24: the kernels' compile on a machine's first run (a fresh numba cache), at most this long."""


def compile_probe(groups=("prb", "rod"), breakdown: bool = False) -> dict:
    """In this process: the first call of every compiled physics kernel a demo stage uses, per group (wall s,
    CPU s): ``prb`` (single solves, trajectories, batches of per-case models, min_eig on demand, frames) and
    ``rod`` (one solve and a batch, sampled). Run by :func:`first_run_rows` in subprocesses, and by ``make demo`` (``python -m
    mricath_cli.bench.prb --warm GROUP``) to fill the cache with the two groups side by side. ``breakdown``: also
    ``"kernels"``, the CPU seconds of each function's own compile (:class:`_CompileRecorder`)."""
    cath = _setup()

    def prb():
        from ..physics.prb.equilibrium import solve_cases
        from ..physics.prb import PRBModel, frame_quaternions

        m = PRBModel.uniform(cath.tube, 3)
        cur = np.full((2, cath.n_coils), 0.05)
        solve_cases(m, cath, cur[:1]).min_eig
        solve_cases(m, cath, cur, warm_start=True).min_eig
        r = solve_cases(m.broadcast(2), cath, cur)  # per-case parameters: the general compiled path
        frame_quaternions(m, r.theta, np.linspace(0.0, cath.length_mm, 5))

    def prb_single():  # the floor: the first PRB solve alone (one call chain, compiled in one thread)
        from ..physics.prb.equilibrium import solve_cases
        from ..physics.prb import PRBModel

        solve_cases(PRBModel.uniform(cath.tube, 3), cath, np.full((1, cath.n_coils), 0.05))

    def rod():
        from ..physics.rod import RodParams, solve_rod

        s = np.linspace(0.0, cath.length_mm, 5)
        solve_rod(cath, np.full((1, cath.n_coils), 0.05), None, s, RodParams())
        solve_rod(cath, np.full((2, cath.n_coils), 0.05), None, s, RodParams())  # a batch, as compare's (threads)

    out, rec = {}, _CompileRecorder() if breakdown else None
    for name in groups:
        w, c = time.perf_counter(), time.process_time()
        {"prb": prb, "rod": rod, "prb_single": prb_single}[name]()
        out[name] = (time.perf_counter() - w, time.process_time() - c)
    if rec is not None:
        out["kernels"] = rec.close()
    return out


class _CompileRecorder:
    """CPU seconds of each numba compile in this process, its callees' compiles excluded (numba's event API;
    a callee is compiled while its caller is typed, so the events nest). Keyed by the function's name."""

    def __init__(self):
        from numba.core import event

        class Listener(event.Listener):
            def on_start(_, ev):
                self.stack.append([time.process_time(), 0.0])

            def on_end(_, ev):
                t0, inner = self.stack.pop()
                dt = time.process_time() - t0
                name = ev.data["dispatcher"].py_func.__name__
                self.excl[name] = self.excl.get(name, 0.0) + dt - inner
                if self.stack:
                    self.stack[-1][1] += dt

        self.stack, self.excl, self.listener = [], {}, Listener()
        event.register("numba:compile", self.listener)

    def close(self) -> dict:
        from numba.core import event

        event.unregister("numba:compile", self.listener)
        return self.excl


def _probe(groups, env):
    """:func:`compile_probe` of ``groups`` in a subprocess (a Popen; its last stdout line is the JSON result)."""
    import subprocess
    import sys

    code = (f"import json; from mricath_cli.bench.prb import compile_probe; "
            f"print(json.dumps(compile_probe({groups!r}, breakdown=True)))")
    return subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, text=True)


def _probe_result(p) -> dict:
    import json

    out, _ = p.communicate()
    if p.returncode:
        raise RuntimeError(f"the compile probe failed (exit {p.returncode})")
    return json.loads(out.strip().splitlines()[-1])


def first_run_rows(quick: bool) -> list[str]:
    """The kernels' compile on a machine's first run: :func:`compile_probe` in subprocesses with a fresh
    NUMBA_CACHE_DIR, the PRB and the rod groups side by side (as ``make demo`` fills the cache), then one process
    on the filled cache (the per-process cache load: the stages' "first call")."""
    import os
    import shutil
    import tempfile

    cache = tempfile.mkdtemp(prefix="mricath-numba-")
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    try:
        t0 = time.perf_counter()
        procs = [_probe((g,), env) for g in ("prb", "rod")]
        fresh, kernels = {}, {}
        for p in procs:
            r = _probe_result(p)
            kernels.update(r.pop("kernels"))
            fresh.update(r)
        pair_wall = time.perf_counter() - t0
        warm = _probe_result(_probe(("prb", "rod"), env))
        warm.pop("kernels")
        floor_cache = tempfile.mkdtemp(prefix="mricath-numba-", dir=cache)
        floor = _probe_result(_probe(("prb_single",), dict(env, NUMBA_CACHE_DIR=floor_cache)))
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    fk = sorted(floor.pop("kernels").items(), key=lambda kv: -kv[1])
    cpu = sum(v[1] for v in fresh.values())
    side = max(v[1] for v in fresh.values())
    parts = ", ".join(f"{k} {v[1]:.1f} s CPU ({v[0]:.1f} s wall)" for k, v in fresh.items())
    return [row("first run: compile of the physics kernels, one after the other (fresh NUMBA_CACHE_DIR, subprocesses)",
                f"{cpu:.1f} s CPU", f"≤ {COMPILE_TARGET_S:g} s", f"{parts}", cpu <= COMPILE_TARGET_S),
            row("first run as make demo fills the cache: the PRB and rod groups side by side (2 cores)",
                f"{side:.1f} s CPU (longest)", f"≤ {COMPILE_TARGET_S:g} s",
                f"{pair_wall:.1f} s wall on this shared machine", side <= COMPILE_TARGET_S),
            "    CPU time: the compile is single-threaded, so on an idle core its wall time; later processes load the "
            "cache: " + ", ".join(f"{k} {v[0]:.2f} s" for k, v in warm.items()) + " (the stages' 'first call')",
            _breakdown_line(kernels),
            f"    the floor: the first PRB solve alone (fresh cache, one process) compiles {floor['prb_single'][1]:.1f} s "
            f"CPU, its call chain {', '.join(f'{k} {v:.1f}' for k, v in fk[:4])}, ...; numba compiles a chain in one "
            f"thread and no stage solves without it, so no split of the groups brings the first run's wall under it"]


def _breakdown_line(kernels: dict) -> str:
    """The compile's largest parts, by function (CPU s, callees excluded), and what the rest adds up to."""
    top = sorted(kernels.items(), key=lambda kv: -kv[1])
    head = ", ".join(f"{k} {v:.1f}" for k, v in top[:8])
    rest = sum(v for _, v in top[8:])
    return (f"    compile by function (CPU s, its callees excluded; numba re-optimizes and re-emits every callee linked "
            f"into each compiled function that calls it): {head}; {len(top) - 8} others {rest:.1f}")


def run(quick: bool) -> list[str]:
    from ..physics.prb.equilibrium import warmup

    warmup()
    cath = _setup()
    rng = np.random.default_rng(0)
    ncase = 10 if quick else 30
    currents = rng.uniform(-0.1, 0.1, size=(ncase, cath.n_coils))
    lines = ["name | measured | target | ratio | met?"]
    lines += _single_rows(cath, 3, currents, quick, naive=True)
    lines += _single_rows(cath, 9, currents, quick, naive=False)
    lines += _throughput(cath, 4000 if quick else 40000, rng, quick)
    lines += _crossover(cath, rng, quick)
    lines += first_run_rows(quick)
    return lines


if __name__ == "__main__":  # python -m mricath_cli.bench.prb --warm prb|rod: fill numba's cache (make demo)
    import sys

    if sys.argv[1:2] == ["--warm"]:
        compile_probe(tuple(sys.argv[2:]) or ("prb", "rod"))
