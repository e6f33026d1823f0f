"""``mricath calibrate CONFIG``."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import List, Optional

import typer

from ._common import STRICT_HELP, finish, output_file, outputs, summary, user_errors


class _SwarmBar:
    """Progress bar on stderr showing the best cost (only when stderr is a terminal, unless forced)."""

    def __init__(self, enabled: bool | None):
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.bar = None
        self.phase = None
        self.done = 0

    def __call__(self, phase: str, step: int, total: int, best: float) -> None:
        if not self.enabled:
            return
        if phase != self.phase:
            self.close()
            self.phase, self.done = phase, 0
            self.bar = typer.progressbar(length=total, label=f"{phase:<6}", file=sys.stderr, show_pos=True,
                                         item_show_func=lambda c: None if c is None else f"best {c:.6g}")
            self.bar.__enter__()
        n = max(0, min(step, total) - self.done)
        self.done += n
        self.bar.current_item = best
        self.bar.update(n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)
            self.bar = None


def calibrate(
    config: Path = typer.Argument(..., help="Calibrate config YAML (see configs/calibrate_*.yaml)."),
    out: Optional[Path] = typer.Option(None, "-o", "--out", help="Output params artifact (.h5); the YAML export goes next to it (.yaml)."),
    reference: Optional[Path] = typer.Option(None, "--reference", help="Reference cache (.h5); default: reference.cache or reference.h5 next to --out."),
    set_: List[str] = typer.Option([], "--set", help="Override a config field, e.g. --set optimizer.seed=3 (wins over MRICATH_SET)."),
    show_progress: Optional[bool] = typer.Option(None, "--progress/--no-progress", help="Progress bar with the best cost (default: when stderr is a terminal)."),
    strict: bool = typer.Option(False, "--strict", help=STRICT_HELP),
) -> None:
    """Fit PRB link lengths and joint stiffnesses to a reference by particle swarm (paper Sec. IV, eq. 9)."""
    with user_errors():
        import numpy as np

        from ..artifacts import Provenance, atomic_path, write_params
        from ..config import CalibrateConfig, load_config
        from ..stages.calibrate import comparison_table, params_yaml_text, run_calibrate

        cfg, text = load_config(CalibrateConfig, config, set_)
        out_p = output_file(Path(out) if out is not None else Path("params.h5"), "params")
        yaml_p = output_file(out_p.with_suffix(".yaml"), None, "params YAML export")
        ref_p = output_file(Path(reference) if reference is not None else (cfg.reference.cache or out_p.parent / "reference.h5"),
                            "reference", "--reference")
        bar = _SwarmBar(show_progress)
        try:
            res = run_calibrate(cfg, str(config), ref_p, text, config, bar)
        finally:
            bar.close()
        p = res.params
        yaml_text = params_yaml_text(p, res.problem.loads_label, res.reference.source)
        with outputs():
            with atomic_path(yaml_p) as tmp:
                tmp.write_text(yaml_text)
            write_params(out_p, p, Provenance.for_inputs("calibrate", text, config, res.inputs + [ref_p]))

        ref = res.reference
        nv = int(np.sum(ref.valid))
        lines = [
            f"reference {ref_p}: {ref.source}, {nv}/{ref.n_cases} usable cases, "
            + (f"reused (key {ref.key[:12]}, data checksum verified)" if res.reference_reused
               else f"computed in {ref.compute_time_s:.1f} s (key {ref.key[:12]}; {ref.cache_note})"),
            f"swarm: {cfg.optimizer.particles} particles × {res.swarm.iterations}/{cfg.optimizer.iterations} iterations"
            + (" (stopped early)" if res.swarm.stopped_early else "")
            + f", best {res.swarm.cost:.6g}; polish {res.polish.method}: {res.polish.cost:.6g}"
            + ("" if res.polish.improved or res.polish.method == "none" else " (no gain)")
            + f"; {res.optimize_s:.1f} s",
            "",
            "comparison on the same reference and loads (eq. 9a, lower is better):",
            *comparison_table(p),
            "",
            f"{p.model_name}: r = [" + ", ".join(f"{x:.3f}" for x in p.lengths_mm) + "] mm (sum "
            + f"{p.lengths_mm.sum():.6g}), k (bend x, bend y, twist) = "
            + "; ".join("(" + ", ".join(f"{v:.4g}" for v in row) + ")" for row in p.stiffness_nmm_per_rad) + " N·mm/rad",
            f"wrote {out_p} and {yaml_p} (use with simulate/compare: model: {{params: {yaml_p.name}}}); total {res.elapsed_s:.1f} s",
        ]
        summary(lines)
        others = p.comparison_objective[:-1]
        if others.size and not np.all(p.comparison_objective[-1] < others):
            worse = [n for n, v in zip(p.comparison_names[:-1], others) if v <= p.comparison_objective[-1]]
            typer.echo(f"warning: the calibrated model does not beat {', '.join(worse)} on this reference", err=True)
        nc = int(np.sum(~p.converged))
        if nc:
            typer.echo(f"warning: {nc} load case(s) did not converge for the calibrated model (penalized)", err=True)
        finish(nc + int(np.sum(~ref.valid)), strict, "load case(s)")
