"""Closed-loop control speed (issue 26): one controller step for 3R (solve + analytic dx/du) and a 10-s simulated
experiment on the prototype (10R quasi-static plant with its errors, heartbeat, 10 Hz imaging, 100 ms latency).

Comparators (same process): the numpy path of :mod:`..physics.inverse` (``PRBForward.solve`` + its implicit
derivative) for the step; real time for the experiment. Targets: issue 26 (step ≤ 0.2 ms, 10-s experiment ≤ 2 s).
Also the closing note's numbers: closed against open loop under mismatch with heartbeat at 10 Hz and 100 ms, on the
circle and in force mode.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from . import median_time, row


def _step_lines(quick: bool) -> list[str]:
    from ..models.inputs import build_catheter
    from ..physics.control import ControllerOptions, DLSController, PRBTipModel
    from ..physics.inverse import PRBForward, plane_basis
    from ..physics.prb import layout

    root = Path(__file__).resolve().parents[2]
    cat = build_catheter(root / "configs" / "catheter.yaml")[0]
    m = layout(cat, 3, "uniform")
    u = np.array([0.03, 0.02, -0.05])
    tm, fwd = PRBTipModel(m, cat), PRBForward(m, cat)
    th = tm.solve(u, None)[2]
    p0 = fwd.solve(u, None, False)
    rep = 200 if quick else 2000
    t_c = median_time(lambda: tm.solve(u, th), repeat=7, number=rep // 7 + 1)
    t_np = median_time(lambda: fwd.solve(u, p0.state, True), repeat=7, number=max(1, rep // 70))
    ctl = DLSController(tm, ControllerOptions(gain=0.4), plane_basis([0, 0, 1]))
    x = tm.solve(u, th)[0]
    ctl.u_cmd = u.copy()
    t_up = median_time(lambda: ctl.update(0.0, x + 0.1, x, u), repeat=7, number=rep // 7 + 1)
    return [f"3R controller step (warm-started compiled eq. 8 + compiled analytic dx/du): {1e6 * t_c:.1f} µs; "
            f"numpy PRBForward.solve + implicit dx/du: {1e6 * t_np:.1f} µs (×{t_np / t_c:.1f}); the whole update "
            f"(+ damped pseudo-inverse, limits): {1e6 * t_up:.1f} µs",
            row("one 3R controller step (solve + dx/du)", f"{1e3 * t_c:.3f} ms", "≤ 0.2 ms",
                f"numpy path {1e3 * t_np:.3f} ms (×{t_np / t_c:.1f})", t_c <= 2e-4)]


def _experiment(name: str, quick: bool):
    """(median wall time of the closed loop with and without the linearization, the feed-forward's time) of a config."""
    from ..config import ControlConfig, load_config
    from ..physics.control import simulate_loop
    from ..stages import control as S

    root = Path(__file__).resolve().parents[2]
    cfg, _ = load_config(ControlConfig, root / "configs" / name, ["timing.duration_s=10"])
    nominal = S.build_catheter(cfg.catheter)[0]
    _, plant = S.build_plant(cfg, nominal, "bench")
    _, tip_model, fwd = S.build_model(cfg, nominal, "bench")
    r, basis, tk, knots, _ = S.build_target(cfg)
    t0 = time.perf_counter()
    u_ff, _, _ = S.feedforward(cfg, fwd, basis, tk, knots)
    t_ff = time.perf_counter() - t0
    opts = S.controller_options(cfg)
    tim = S.timing(cfg)
    out = {}
    for lin in (True, False):
        def once(lin=lin):
            ctl = S.DLSController(tip_model, opts, basis, u_ff)
            return simulate_loop(plant, r, tim, controller=ctl, noise_mm=0.2, seed=1, linearize=lin)

        out[lin] = median_time(once, repeat=1 if quick else 3, warmup=1)
    return out, t_ff


def _experiment_lines(quick: bool) -> list[str]:
    out, t_ff = _experiment("control_prototype.yaml", quick)
    dyn, _ = _experiment("control_prototype_dynamic.yaml", quick)
    t = out[True]
    return [f"10-s experiment, 10R quasi-static plant (lag, heartbeat, tip force), 3R controller, 10 Hz, 100 ms: "
            f"{t:.3g} s with the loop linearized at every update, {out[False]:.3g} s without; the feed-forward "
            f"inverse (72 knots) {t_ff:.3g} s once before it",
            row("10-s closed-loop experiment, 10R quasi-static plant", f"{t:.3g} s", "≤ 2 s",
                f"real time 10 s (×{10.0 / t:.1f} faster)", t <= 2.0),
            f"10-s experiment, 10R dynamic plant (issue 25: SDIRK2, 2 ms steps, in water, heartbeat loads the links), "
            f"the same loop: {dyn[False]:.3g} s (no linearization for a dynamic plant)",
            row("10-s closed-loop experiment, 10R dynamic plant", f"{dyn[False]:.3g} s", "≤ 2 s",
                f"real time 10 s (×{10.0 / dyn[False]:.1f} faster)", dyn[False] <= 2.0)]


def _closing_note_lines(quick: bool) -> list[str]:
    """Issue 26's closing note: closed against open loop under mismatch with heartbeat, 10 Hz imaging, 100 ms latency,
    on the prototype: the tip on the circle (configs/control_prototype.yaml, 10 s) and, in force mode, a 4 mN contact
    force held on a wall (configs/control_contact.yaml, one target; 4 s when quick, else 10 s)."""
    from ..config import ControlConfig, load_config
    from ..stages.control import run_control

    root = Path(__file__).resolve().parents[2] / "configs"
    cfg, _ = load_config(ControlConfig, root / "control_prototype.yaml", ["timing.duration_s=10"])
    r = run_control(cfg)
    c, o = r.closed.metrics, r.open.metrics
    T = 4 if quick else 10
    f_cfg, _ = load_config(ControlConfig, root / "control_contact.yaml", [
        f"timing.duration_s={T}", f"contact.targets=[{{point_mm: [0, 30, 94], force_n: 0.004, hold_s: {T}}}]"])
    t0 = time.perf_counter()
    f = run_control(f_cfg)
    t_f = time.perf_counter() - t0
    fc, fo = f.closed.metrics, f.open.metrics
    return [f"closing note (10 Hz imaging, 100 ms latency, model mismatch, heartbeat): tip on the circle, 10 s: closed "
            f"RMS {c.rms_error_mm:.3g} mm ({c.status}) vs open {o.rms_error_mm:.3g} mm, open/closed ×{r.improvement:.2f}; "
            f"4 mN held on the wall, {T} s: closed force error RMS {1e3 * fc.rms_force_error_n:.3g} mN ({fc.status}) vs "
            f"open {1e3 * fo.rms_force_error_n:.3g} mN, ×{f.improvement:.2f}; the tip along the wall's line "
            f"{fc.rms_tangent_error_mm:.3g} mm vs {fo.rms_tangent_error_mm:.3g} mm (force mode: {t_f:.3g} s of wall time "
            f"for both loops and the feed-forward, a 10R contact plant, {T} s simulated)",
            row("closed vs open loop, circle, mismatch + heartbeat, 10 Hz / 100 ms", f"×{r.improvement:.2f}",
                "> 1 (closed better)", f"open {o.rms_error_mm:.3g} mm vs closed {c.rms_error_mm:.3g} mm RMS",
                r.improvement > 1),
            row("closed vs open loop, 4 mN contact force, mismatch + heartbeat, 10 Hz / 100 ms", f"×{f.improvement:.2f}",
                "> 1 (closed better)", f"open {1e3 * fo.rms_force_error_n:.3g} mN vs closed "
                f"{1e3 * fc.rms_force_error_n:.3g} mN RMS", f.improvement > 1)]


def run(quick: bool) -> list[str]:
    return _step_lines(quick) + _experiment_lines(quick) + _closing_note_lines(quick)
