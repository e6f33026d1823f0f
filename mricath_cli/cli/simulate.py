"""``mricath simulate CONFIG``."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from ._common import STRICT_HELP, finish, output_file, summary, user_errors


def simulate(
    config: Path = typer.Argument(..., help="Simulate config YAML (see configs/simulate_*.yaml)."),
    out: Optional[Path] = typer.Option(None, "-o", "--out", help="Output shape-set artifact (.h5)."),
    set_: List[str] = typer.Option([], "--set", help="Override a config field, e.g. --set model.n=6 (wins over MRICATH_SET)."),
    strict: bool = typer.Option(False, "--strict", help=STRICT_HELP),
) -> None:
    """Solve the quasi-static equilibrium (eq. 8) of a PRB or rod model under currents/loads; write a shape set."""
    with user_errors():
        import numpy as np

        from ..artifacts import Provenance, write_shape_set
        from ..config import SimulateConfig, load_config
        from ..stages.simulate import run_simulate

        cfg, text = load_config(SimulateConfig, config, set_)
        out_p = output_file(out or Path("shapes.h5"), "shape_set")
        shapes, inputs = run_simulate(cfg, str(config))
        write_shape_set(out_p, shapes, Provenance.for_inputs("simulate", text, config, inputs))
        conv = shapes.valid_mask()
        tip = shapes.tip_position_mm
        defl = np.linalg.norm(tip[:, :2], axis=1)
        t = shapes.solve_time_s
        summary([
            f"wrote {out_p}: {shapes.n_cases} case(s), model {shapes.model}, {shapes.s_mm.size} frames per shape",
            f"converged {int(conv.sum())}/{conv.size}; median solve {1e3 * float(np.median(t)):.3g} ms" if t is not None else f"converged {int(conv.sum())}/{conv.size}",
            f"tip lateral deflection: max {defl.max():.3f} mm, final tip (x, y, z) = ({tip[-1, 0]:.3f}, {tip[-1, 1]:.3f}, {tip[-1, 2]:.3f}) mm",
        ])
        if not conv.all():
            bad = np.flatnonzero(~conv)
            typer.echo(f"warning: {bad.size} case(s) did not converge (first: index {bad[0]}); they are flagged invalid in the artifact", err=True)
        finish(int((~conv).sum()), strict, "case(s)")
