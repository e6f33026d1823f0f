"""``mricath simulate CONFIG``."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from ._common import JSON_OPTION, STRICT_OPTION, Bar, StageSummary, counter, finish, output_file, user_errors


def simulate(
    config: Path = typer.Argument(..., help="Simulate config YAML (see configs/simulate_*.yaml)."),
    out: Optional[Path] = typer.Option(None, "-o", "--out", help="Output shape-set artifact (.h5)."),
    set_: List[str] = typer.Option([], "--set", help="Override a config field, e.g. --set model.n=6 (wins over MRICATH_SET)."),
    json_out: bool = JSON_OPTION,
    strict: bool = STRICT_OPTION,
) -> None:
    """Solve the quasi-static equilibrium (eq. 8) of a PRB or rod model under currents/loads; write a shape set."""
    with user_errors():
        from ..artifacts import Provenance, write_shape_set
        from ..config import SimulateConfig, load_config
        from ..stages.simulate import run_simulate

        cfg, text = load_config(SimulateConfig, config, set_)
        out_p = output_file(out or Path("shapes.h5"), "shape_set")
        with Bar("simulate", 0, "cases") as bar:
            shapes, inputs = run_simulate(cfg, str(config), on_cases=counter(bar))
        write_shape_set(out_p, shapes, Provenance.for_inputs("simulate", text, config, inputs))
        finish(simulate_summary(shapes, out_p), json_out, strict)


def simulate_summary(shapes, out_p: Path) -> StageSummary:
    import numpy as np

    conv = shapes.valid_mask()
    tip = shapes.tip_position_mm
    defl = np.linalg.norm(tip[:, :2], axis=1)
    t = shapes.solve_time_s
    med = float(np.median(t)) if t is not None else None
    bad = np.flatnonzero(~conv)
    return StageSummary(
        "simulate",
        [f"wrote {out_p}: {shapes.n_cases} case(s), model {shapes.model}, {shapes.s_mm.size} frames per shape",
         f"converged {int(conv.sum())}/{conv.size}" + (f"; median solve {1e3 * med:.3g} ms" if med is not None else ""),
         f"tip lateral deflection: max {defl.max():.3f} mm, final tip (x, y, z) = ({tip[-1, 0]:.3f}, {tip[-1, 1]:.3f}, "
         f"{tip[-1, 2]:.3f}) mm"],
        {"model": shapes.model, "n_cases": shapes.n_cases, "n_samples": int(shapes.s_mm.size), "n_converged": int(conv.sum()),
         "median_solve_time_s": med, "max_tip_deflection_mm": float(defl.max()), "final_tip_position_mm": tip[-1]},
        {"shapes": str(out_p)},
        n_flagged=int(bad.size),
        warnings=[f"{bad.size} case(s) did not converge (first: index {bad[0]}); they are flagged invalid in the artifact"]
        if bad.size else [],
    )
