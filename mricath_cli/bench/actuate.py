"""Benchmarks of ``actuate``: the implicit-function derivative against finite differences.

Baselines run in the same process: dx/du by central differences of the equilibrium
solver (6 extra solves) against the analytic implicit derivative, and the whole
inverse along a circle with either derivative.
"""

from __future__ import annotations

import numpy as np

from . import median_time


def run(quick: bool) -> list[str]:
    from ..config import CatheterConfig, load_config
    from ..physics.equilibrium import SolverOptions, solve_cases
    from ..physics.inverse import (FiniteDifferenceForward, InverseOptions, PRBForward, circle_path, plane_basis,
                                   prb_sensitivity, solve_tip_path)
    from ..physics.prb import PRBModel, forward_kinematics
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    cat = load_config(CatheterConfig, root / "configs" / "catheter.yaml")[0].to_physics()
    lines = []
    for n in (3, 9):
        m = PRBModel.uniform(cat.tube, n)
        u = np.array([[0.03, 0.02, -0.05]])
        th = solve_cases(m, cat, u).theta

        def fd_tips(U, m=m, th=th):
            r = solve_cases(m, cat, U, None, SolverOptions(), theta0=np.broadcast_to(th, (len(U),) + th.shape[1:]))
            x, _ = forward_kinematics(m.broadcast(len(U)), r.theta, [cat.length_mm])
            return x[:, 0], r.converged

        fd = FiniteDifferenceForward(fd_tips, 3, "fd", 1e-6, central=True)
        t_an = median_time(lambda: prb_sensitivity(m, cat, th, u), repeat=5 if quick else 15)
        t_fd = median_time(lambda: fd.solve(u[0], None, True), repeat=3 if quick else 9)
        lines.append(f"dx/du at one equilibrium, {n}R: implicit {1e3 * t_an:.3g} ms, central FD of the solver "
                     f"{1e3 * t_fd:.3g} ms (×{t_fd / t_an:.1f})")
    m = PRBModel.uniform(cat.tube, 3)
    N = 6 if quick else 24
    X = circle_path([0.0, 25.0, 97.4], 6.0, n_points=N)
    P = plane_basis([0, 0, 1])
    opts = InverseOptions(max_current_a=0.3)

    def fd_fwd():
        def tips(U):
            r = solve_cases(m, cat, U)
            x, _ = forward_kinematics(m.broadcast(len(U)), r.theta, [cat.length_mm])
            return x[:, 0], r.converged
        return FiniteDifferenceForward(tips, 3, "3R-fd", 1e-6)

    holder = {}

    def analytic():
        holder["a"] = solve_tip_path(PRBForward(m, cat), X, P, options=opts)

    def finite():
        holder["f"] = solve_tip_path(fd_fwd(), X, P, options=opts)

    ta = median_time(analytic, repeat=1 if quick else 3, warmup=0)
    tf = median_time(finite, repeat=1 if quick else 3, warmup=0)
    a, f = holder["a"], holder["f"]
    lines.append(f"inverse along a {N}-point circle, 3R: implicit derivative {ta:.3g} s "
                 f"({a.reached.sum()}/{N} reached, max residual {np.nanmax(a.residual_mm):.2g} mm, "
                 f"{a.n_forward_solves} solves); forward-FD baseline {tf:.3g} s ({f.reached.sum()}/{N} reached, "
                 f"{f.n_forward_solves} solves) (×{tf / ta:.1f})")
    return lines + _rod_circle_lines(root, quick)


def _rod_circle_lines(root, quick: bool) -> list[str]:
    """``configs/actuate_circle.yaml`` (the rod inverted, then 3R/3R* evaluated), in process without
    figures, against the same inverse with cold finite-difference columns (the previous method)."""
    from ..config import ActuateConfig, load_config
    from ..physics.inverse import FiniteDifferenceForward, solve_tip_path
    from ..stages.actuate import build_path, inverse_options, make_forward, rod_tips, run_actuate
    from ..stages.common import build_catheter
    from ..stages.rod_shapes import rod_params
    from ..stages.simulate import solver_options
    from . import row

    cfg, src = load_config(ActuateConfig, root / "configs" / "actuate_circle.yaml")
    held = {}

    def stage():
        held["run"] = run_actuate(cfg, str(src))

    t_stage = median_time(stage, repeat=1 if quick else 3, warmup=1)
    res, n_solves = held["run"].result, held["run"].n_forward_solves
    cat = build_catheter(cfg.catheter)[0]
    X, P, *_ = build_path(cfg.path, cfg.limits, str(src))
    cold = FiniteDifferenceForward(rod_tips(cat, rod_params(cfg.model.rod, solver_options(cfg.equilibrium)), None), cat.n_coils, "rod",
                                   cfg.solver.fd_step_a, cat.coil_names)
    n = 4 if quick else 8
    t_cold = median_time(lambda: solve_tip_path(cold, X[:n], P, options=inverse_options(cfg), u_guess=res.currents_a[:n]),
                         repeat=1, warmup=0)
    warm = make_forward(cfg.model, cat, None, solver_options(cfg.equilibrium), cfg.solver.fd_step_a, str(src))
    t_warm = median_time(lambda: solve_tip_path(warm, X[:n], P, options=inverse_options(cfg), u_guess=res.currents_a[:n]),
                         repeat=1 if quick else 3, warmup=0)
    return [f"actuate_circle.yaml with the rod (whole stage, no figures): {t_stage:.2f} s, {int(res.reached.sum())}/"
            f"{res.reached.size} reached, {n_solves} forward solves; inverse on the first {n} points from the "
            f"found currents: warm-started columns {t_warm:.3f} s, cold columns {t_cold:.3f} s (×{t_cold / t_warm:.1f})",
            row("`actuate_circle.yaml` with the rod model", f"{t_stage:.2f} s", "≤ 2 s",
                f"inverse ×{t_cold / t_warm:.1f} faster than cold FD columns", t_stage <= 2.0)]
