"""``mricath reconstruct CONFIG``."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from ._common import progress, summary, user_errors


def reconstruct(
    config: Path = typer.Argument(..., help="Reconstruct config YAML (see configs/reconstruct.yaml)."),
    out: Optional[Path] = typer.Option(None, "-o", "--out", help="Output shape-set artifact (.h5)."),
    rig_out: Optional[Path] = typer.Option(None, "--rig-out", help="Where to write the calibrated rig (default: rig.h5 next to --out)."),
    set_: List[str] = typer.Option([], "--set", help="Override a config field, e.g. --set fit.n_ctrl=16."),
) -> None:
    """Calibrate the catadioptric rig, reconstruct 3D catheter shapes from the frames; write a shape set."""
    with user_errors():
        from ..artifacts import Provenance, write_rig, write_shape_set
        from ..config import ReconstructConfig, load_config
        from ..stages.reconstruct import run_reconstruct, summary_lines

        cfg, text = load_config(ReconstructConfig, config, set_)
        out_p = out or Path("shapes_measured.h5")
        rig_p = rig_out or out_p.with_name("rig.h5")
        res = run_reconstruct(cfg, str(config), progress=lambda it, n, label: progress(it, n, label), rig_cache=rig_p)
        if res.calibrated:
            write_rig(rig_p, res.rig, Provenance.for_inputs("reconstruct", text, config, res.calib_inputs))
        write_shape_set(out_p, res.shapes, Provenance.for_inputs("reconstruct", text, config, res.inputs),
                        {"rig": str(rig_p) if (res.calibrated or res.reused) else str(cfg.rig)})
        summary(summary_lines(res, out_p, rig_p if (res.calibrated or res.reused) else None))
        if res.n_flagged:
            typer.echo(f"warning: {res.n_flagged} frame(s) flagged invalid (first: {res.first_flag})", err=True)
