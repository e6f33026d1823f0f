"""``mricath compare CONFIG``."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from ._common import STRICT_HELP, finish, output_file, outputs, progress, summary, user_errors


def compare(
    config: Path = typer.Argument(..., help="Compare config YAML (see configs/compare.yaml)."),
    out: Optional[Path] = typer.Option(None, "-o", "--out", help="Output compare artifact (.h5); CSV and figures go next to it."),
    set_: List[str] = typer.Option([], "--set", help="Override a config field, e.g. --set figures.enabled=false."),
    strict: bool = typer.Option(False, "--strict", help=STRICT_HELP),
) -> None:
    """Compare models (3R, 6R, 9R, 3R*, rod, …) against measured shapes under the same currents (paper Figs. 4–6)."""
    with user_errors():
        from ..config import CompareConfig, load_config
        from ..stages.compare import run_compare

        cfg, text = load_config(CompareConfig, config, set_)
        out_p = output_file(out or Path("compare.h5"), "compare")
        csv = output_file(cfg.csv or Path(f"{out_p.with_suffix('')}.csv"), None, "csv")
        res = run_compare(cfg, str(config), progress=progress)
        figs: dict[str, str] = {}
        stem = out_p.with_suffix("")
        with outputs():
            _write_outputs(cfg, res, out_p, csv, stem, figs, text, config)
        lines = [f"wrote {out_p}, {csv} and {len(figs)} figure(s); {res.measured.n_cases} time indices, "
                 f"{int(res.valid.sum())} valid measured frames"]
        lines.append(f"{'model':24s} {'mean tip err':>12s} {'max tip err':>12s} {'shape RMS':>10s} {'tip angle':>10s} {'solve/case':>11s} {'paper':>8s}")
        for r in res.summary_rows():
            lines.append(f"{r['model']:24s} {r['mean_tip_error_mm']:9.3f} mm {r['max_tip_error_mm']:9.3f} mm "
                         f"{r['mean_shape_rms_mm']:7.3f} mm {r['mean_tip_angle_deg']:7.2f} deg {1e3 * r['solve_time_per_case_s']:8.2f} ms "
                         + (f"{r['paper_solve_time_s']:7.3g} s" if r['paper_solve_time_s'] == r['paper_solve_time_s'] else f"{'–':>9s}"))
        summary(lines)
        failed = sum(int(((~mc.shapes.valid_mask()) & res.valid).sum()) for mc in res.models)
        if failed:
            typer.echo(f"warning: {failed} model solve(s) on valid frames did not converge; they are excluded from the metrics", err=True)
        finish(failed, strict, "model case(s)")


def _write_outputs(cfg, res, out_p: Path, csv: Path, stem: Path, figs: dict, text: str, config: Path) -> None:
    """Figures, the tidy CSV and compare.h5 (the artifact last)."""
    from ..artifacts import Provenance, atomic_path, write_compare
    from ..stages.compare import figure_currents, figure_shapes_3d, figure_tip_error, overlay_figures

    if cfg.figures.enabled:
        out_p.parent.mkdir(parents=True, exist_ok=True)
        figs["fig4_tip_error"] = str(figure_tip_error(res, Path(f"{stem}_fig4_tip_error.png")))
        figs["fig5_currents"] = str(figure_currents(res, Path(f"{stem}_fig5_currents.png")))
        figs["shapes_3d"] = str(figure_shapes_3d(res, cfg.figures.time_indices, Path(f"{stem}_shapes_3d.png")))
        figs.update(overlay_figures(res, cfg, stem))
    df = res.tidy()
    with atomic_path(csv) as tmp:
        df.to_csv(tmp, index=False, float_format="%.6g")
    write_compare(out_p, res, Provenance.for_inputs("compare", text, config, res.inputs), figs)
