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
    return lines
