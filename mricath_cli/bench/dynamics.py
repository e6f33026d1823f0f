"""Dynamic PRB speed (issue 25): a 10R simulation of the prototype in water against real time, and PyElastica's
time for the same step response, both in this process.

Cases (the prototype, gravity off, a 0.03 A step of the axial coil at t = 0):

* **the validation response** (tests/test_dynamics_elastica.py): added mass C_a = 1, Morison C_d = 1.2 and a
  linear drag for ζ₁ ≈ 0.3; PRB coil-aware 10R, SDIRK2, h = 2 ms; PyElastica (position Verlet,
  32 elements, h = 25 µs; quick: 16 elements, 50 µs, 0.45 s) on the same horizon;
* **in water with material damping**: C_a = 1, C_d = 1.2, Kelvin–Voigt τ = 2 ms, SDIRK2 h = 2 ms, 2 s.
* **stepped into a wall** (configs/dynamics/prototype_contact_water.yaml; gravity on, 0.05 A axial step): the
  same fluid, a compliant plane (0.1 N/mm) at y = 20 mm with Hunt–Crossley d = 0.05 s/mm and Coulomb μ = 0.3
  regularized over 0.5 mm/s; SDIRK2 h = 0.25 ms (13 steps per contact period), 1 s (quick 0.3 s); the ratio
  against the same run without the wall in this process.

Real-time factor = simulated time / wall time (median of repeats; PyElastica once). The step-response metrics of
both are printed from the same runs.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from . import row


def _prototype():
    from pathlib import Path

    from ..config import CatheterConfig, load_config

    cfg, _ = load_config(CatheterConfig, Path(__file__).resolve().parents[2] / "configs" / "catheter.yaml")
    return cfg.to_physics()


def _prb_time(system, current, t_end, dt, method, repeat):
    from ..physics.dynamics import CurrentsStep, simulate

    step = CurrentsStep(0.0, np.zeros(3), current)
    simulate(system, step, 10 * dt, dt, method)  # compile / load
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        r = simulate(system, step, t_end, dt, method)
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), r


def run(quick: bool) -> list[str]:
    from dataclasses import replace

    from ..physics.dynamics import DynamicPRB, Hydrodynamics
    from ..physics.prb import layout

    lines = []
    cat = replace(_prototype(), gravity_on=False)
    m = layout(cat, 10, "coil_aware")
    I = np.array([0.03, 0.0, 0.0])
    repeat = 3 if quick else 5
    t_end, ne, dt_rod = (0.45, 16, 5e-5) if quick else (1.6, 32, 2.5e-5)
    try:
        import elastica  # noqa: F401

        from ._elastica_ref import run_step, validation_case

        from ..physics.dynamics import step_metrics
        from ..physics.prb import solve_cases
        from ..physics.rod import solve_rod

        cat2, hyd, I, rc = validation_case(_prototype(), 0.03)
        sy = DynamicPRB(m, cat2, hyd)
        w_prb, r = _prb_time(sy, I, t_end, 2e-3, "sdirk2", repeat)
        t_r, x_r, w_rod = run_step(rc, t_end, ne, dt_rod, int(round(1e-3 / dt_rod)))
        L = cat2.length_mm
        y_p = sy.frames(r.theta, r.base, [L])[0][:, 0, 1]
        eq = solve_cases(m, cat2, currents_a=I[None])
        mp = step_metrics(r.time_s, y_p, sy.frames(eq.theta, r.base[:1], [L])[0][0, 0, 1])
        mr = step_metrics(t_r, x_r[:, 1], solve_rod(cat2, I[None], None, np.array([L])).positions_mm[0, 0, 1])
        lines.append(f"dynamic PRB 10R (SDIRK2, h = 2 ms) vs PyElastica ({ne} elements, position Verlet, h = "
                     f"{1e6 * dt_rod:.0f} µs), the validation step response over {t_end} s: PRB {w_prb:.3f} s "
                     f"({t_end / w_prb:.1f}× real time, {r.newton_iterations.mean():.1f} Newton iterations/step), "
                     f"PyElastica {w_rod:.2f} s ({t_end / w_rod:.2f}× real time)")
        for name, mt in (("PRB", mp), ("PyElastica", mr)):
            lines.append(f"  {name}: damped frequency {mt.damped_frequency_hz:.4f} Hz, overshoot {100 * mt.overshoot:.2f} %, "
                         f"peak {mt.peak_time_s:.3f} s, settling (2 %) {mt.settling_time_s:.3f} s")
        lines.append(row(f"Dynamic PRB 10R step response in water ({t_end} s), vs real time", f"{t_end / w_prb:.1f}×",
                         "≥ 10×", f"PyElastica ×{w_rod / w_prb:.0f} slower ({w_rod:.2f} s)", t_end / w_prb >= 10))
    except ImportError as e:  # pyelastica is a test-only dependency
        lines.append(f"dynamic PRB vs PyElastica: skipped ({e})")
    hyd = Hydrodynamics(1.0, 1.2, 0.0, 2e-3)
    w, r = _prb_time(DynamicPRB(m, cat, hyd), np.array([0.03, 0.0, 0.0]), 2.0, 2e-3, "sdirk2", repeat)
    lines.append(f"dynamic PRB 10R in water (C_a 1, C_d 1.2, Kelvin–Voigt 2 ms; SDIRK2 h = 2 ms), 2 s: median {w:.3f} s "
                 f"({2.0 / w:.1f}× real time), {r.newton_iterations.mean():.1f} Newton iterations/step, "
                 f"{int(r.matrices.sum())} Newton matrices")
    lines.append(row("Dynamic PRB 10R in water with material damping (2 s), vs real time", f"{2.0 / w:.1f}×", "≥ 10×",
                     "—", 2.0 / w >= 10))
    lines += _contact_rows(m, hyd, 0.3 if quick else 1.0, repeat)
    return lines


def _contact_rows(m, hyd, t_end: float, repeat: int) -> list[str]:
    """The prototype stepped into a compliant wall with friction, against the same run without the wall."""
    from ..physics.contact import Surface
    from ..physics.dynamics import DynamicPRB, TipContact

    cat = _prototype()
    wall = TipContact(Surface("plane", (0.0, 20.0, 0.0), (0.0, -1.0, 0.0), stiffness_n_per_mm=0.1,
                              tube_radius_mm=0.5 * cat.tube.outer_diameter_mm), 0.1, 0.05, 0.3, 0.5)
    I, dt = np.array([0.05, 0.0, 0.0]), 2.5e-4
    w0, _ = _prb_time(DynamicPRB(m, cat, hyd), I, t_end, dt, "sdirk2", repeat)
    w, r = _prb_time(DynamicPRB(m, cat, hyd, contact=wall), I, t_end, dt, "sdirk2", repeat)
    touch = r.contact[:, 0] > 0
    return [f"dynamic PRB 10R stepped into a wall (0.1 N/mm, d 0.05 s/mm, μ 0.3, ε 0.5 mm/s; SDIRK2 h = 0.25 ms), "
            f"{t_end} s: median {w:.3f} s ({t_end / w:.1f}× real time), without the wall {w0:.3f} s (×{w / w0:.2f}); "
            f"in contact {100 * touch.mean():.0f} % of the steps, max λ {r.contact[:, 0].max():.4f} N, "
            f"{r.newton_iterations.mean():.1f} Newton iterations/step, {int(r.matrices.sum())} Newton matrices",
            row(f"Dynamic PRB 10R with tip contact ({t_end} s, h = 0.25 ms), vs real time", f"{t_end / w:.1f}×", "converges",
                f"×{w / w0:.2f} the same run without contact", bool(r.converged))]


def figure_prb_vs_elastica(path, t_end: float = 1.6, n_elem: int = 32, dt_rod: float = 2.5e-5) -> dict:
    """The validation step response of PRB 10R (midpoint 1 ms and SDIRK2 2 ms) and PyElastica, normalized by each
    model's static deflection, as a PNG at ``path``; returns the step metrics of each."""
    from ..physics.dynamics import CurrentsStep, DynamicPRB, simulate, step_metrics
    from ..physics.prb import layout, solve_cases
    from ..physics.rod import solve_rod
    from ..reporting.figures import pyplot, save_figure
    from ._elastica_ref import run_step, validation_case

    cat, hyd, I, rc = validation_case(_prototype(), 0.03)
    m = layout(cat, 10, "coil_aware")
    sy = DynamicPRB(m, cat, hyd)
    L = cat.length_mm
    eq = solve_cases(m, cat, currents_a=I[None])
    t_r, x_r, _ = run_step(rc, t_end, n_elem, dt_rod, int(round(1e-3 / dt_rod)))
    s_r = solve_rod(cat, I[None], None, np.array([L])).positions_mm[0, 0, 1]
    plt = pyplot()
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(6.4, 5.6), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    ax.plot(t_r, x_r[:, 1] / s_r, "k", lw=2.2, label=f"PyElastica Cosserat rod ({n_elem} elements)")
    out = {"PyElastica": step_metrics(t_r, x_r[:, 1], s_r)}
    for meth, dt, st in (("midpoint", 1e-3, "C0--"), ("sdirk2", 2e-3, "C1:")):
        r = simulate(sy, CurrentsStep(0.0, np.zeros(3), I), t_end, dt, meth)
        y = sy.frames(r.theta, r.base, [L])[0][:, 0, 1]
        s_p = sy.frames(eq.theta, r.base[:1], [L])[0][0, 0, 1]
        ax.plot(r.time_s, y / s_p, st, label=f"PRB coil-aware 10R, {meth} h = {1e3 * dt:g} ms")
        out[f"PRB {meth}"] = step_metrics(r.time_s, y, s_p)
        if meth == "midpoint":
            k = min(len(t_r), len(r.time_s))
            ax2.plot(t_r[:k], 100 * (y[:k] / s_p - x_r[:k, 1] / s_r), "C0")
    ax.axhline(1.0, color="0.5", lw=0.8)
    ax.set_ylabel("tip y / static deflection")
    ax.set_title("Prototype in water, 0.03 A axial step: PRB vs PyElastica")
    ax.legend(loc="lower right")
    ax2.set_ylabel("PRB − rod (%)")
    ax2.set_xlabel("time (s)")
    save_figure(fig, path)
    return out


if __name__ == "__main__":
    import sys

    for k, v in figure_prb_vs_elastica(sys.argv[1]).items():
        print(k, v)
