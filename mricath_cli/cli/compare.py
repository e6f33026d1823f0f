"""``mricath compare CONFIG``."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from ._common import progress, summary, user_errors


def compare(
    config: Path = typer.Argument(..., help="Compare config YAML (see configs/compare.yaml)."),
    out: Optional[Path] = typer.Option(None, "-o", "--out", help="Output compare artifact (.h5); CSV and figures go next to it."),
    set_: List[str] = typer.Option([], "--set", help="Override a config field, e.g. --set figures.enabled=false."),
) -> None:
    """Compare models (3R, 6R, 9R, 3R*, rod, …) against measured shapes under the same currents (paper Figs. 4–6)."""
    with user_errors():
        from ..artifacts import Provenance, atomic_path, write_compare
        from ..config import CompareConfig, load_config
        from ..stages.compare import figure_currents, figure_shapes_3d, figure_tip_error, overlay_figures, run_compare

        cfg, text = load_config(CompareConfig, config, set_)
        out_p = out or Path("compare.h5")
        res = run_compare(cfg, str(config), progress=progress)
        figs: dict[str, str] = {}
        stem = out_p.with_suffix("")
        if cfg.figures.enabled:
            out_p.parent.mkdir(parents=True, exist_ok=True)
            figs["fig4_tip_error"] = str(figure_tip_error(res, Path(f"{stem}_fig4_tip_error.png")))
            figs["fig5_currents"] = str(figure_currents(res, Path(f"{stem}_fig5_currents.png")))
            figs["shapes_3d"] = str(figure_shapes_3d(res, cfg.figures.time_indices, Path(f"{stem}_shapes_3d.png")))
            figs.update(overlay_figures(res, cfg, stem))
        csv = cfg.csv or Path(f"{stem}.csv")
        df = res.tidy()
        with atomic_path(csv) as tmp:
            df.to_csv(tmp, index=False, float_format="%.6g")
        write_compare(out_p, res, Provenance.for_inputs("compare", text, config, res.inputs), figs)
        lines = [f"wrote {out_p}, {csv} and {len(figs)} figure(s); {res.measured.n_cases} time indices, "
                 f"{int(res.valid.sum())} valid measured frames"]
        if cfg.figures.enabled and (cfg.figures.rig is None or cfg.figures.frames_dir is None):
            lines.append("note: Fig. 6 overlays (models over the raw frames) skipped: they need figures.rig and figures.frames_dir")
        paper = bool(res.paper_solve_time_s)  # only the paper's models on its prototype
        lines.append(f"{'model':24s} {'mean tip err':>12s} {'max tip err':>12s} {'shape RMS':>10s} {'tip angle':>10s} {'solve/case':>11s}"
                     + (f" {'paper':>8s}" if paper else ""))
        for r in res.summary_rows():
            lines.append(f"{r['model']:24s} {r['mean_tip_error_mm']:9.3f} mm {r['max_tip_error_mm']:9.3f} mm "
                         f"{r['mean_shape_rms_mm']:7.3f} mm {r['mean_tip_angle_deg']:7.2f} deg {1e3 * r['solve_time_per_case_s']:8.2f} ms"
                         + ((f" {r['paper_solve_time_s']:7.3g} s" if r['paper_solve_time_s'] == r['paper_solve_time_s'] else f" {'–':>9s}")
                            if paper else ""))
        summary(lines)
