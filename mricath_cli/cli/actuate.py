"""``mricath actuate CONFIG``."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import List, Optional

import typer

from ._common import STRICT_HELP, finish, output_file, outputs, summary, user_errors


def actuate(
    config: Path = typer.Argument(..., help="Actuate config YAML (see configs/actuate_circle.yaml)."),
    out: Optional[Path] = typer.Option(None, "-o", "--out", help="Output actuate artifact (.h5); side files are named after it."),
    set_: List[str] = typer.Option([], "--set", help="Override a config field, e.g. --set path.circle.radius_mm=6 (wins over MRICATH_SET)."),
    strict: bool = typer.Option(False, "--strict", help=STRICT_HELP),
) -> None:
    """Compute the currents that drive a model's tip along a circle or CSV path (paper Figs. 2–3).

    Writes actuate.h5, a currents CSV for `mricath simulate` and the figures next to it.
    """
    with user_errors():
        import contextlib

        import numpy as np

        from ..artifacts import Provenance, write_actuate
        from ..config import ActuateConfig, load_config
        from ..stages.actuate import make_figures, run_actuate, summary_lines
        from ..stages.common import write_currents_csv

        cfg, text = load_config(ActuateConfig, config, set_)
        out_p = output_file(Path(out) if out is not None else Path("actuate.h5"), "actuate")
        n = cfg.path.circle.n_points if cfg.path.circle is not None else None
        bar_cm = (typer.progressbar(length=n, label="actuate", file=sys.stderr)
                  if sys.stderr.isatty() and n else contextlib.nullcontext())
        with bar_cm as bar:
            run = run_actuate(cfg, str(config), on_point=(lambda t: bar.update(1)) if bar is not None else None)
        a = run.result
        stem = out_p.with_suffix("")
        written = []
        with outputs():
            if cfg.output.currents_csv:
                csv_p = stem.with_name(stem.name + "_currents.csv")
                write_currents_csv(csv_p, a.currents_a, a.coil_names)
                written.append(str(csv_p))
                if a.approach_currents_a is not None and len(a.approach_currents_a):
                    # the whole history from zero currents: approach rows first, then the path
                    full_p = stem.with_name(stem.name + "_currents_from_zero.csv")
                    write_currents_csv(full_p, np.concatenate([a.approach_currents_a, a.currents_a]), a.coil_names)
                    written.append(str(full_p))
            if cfg.output.figures:
                written += [str(p) for p in make_figures(a, stem)]
            write_actuate(out_p, a, Provenance.for_inputs("actuate", text, config, run.inputs))
        written.insert(0, str(out_p))
        summary([f"wrote {', '.join(written)}: {a.n_points} point(s), {run.n_forward_solves} forward solves"]
                + summary_lines(a))
        if not a.reached.all():
            typer.echo(f"warning: {int((~a.reached).sum())} target point(s) unreachable by the {a.model} model; "
                       "they are flagged in the artifact (reached = false, flag_reason)", err=True)
        n_eval = 0 if a.eval_converged is None else int((~a.eval_converged).sum())
        finish(int((~a.reached).sum()) + n_eval, strict, "point(s) or evaluation solve(s)")
