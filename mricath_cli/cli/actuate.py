"""``mricath actuate CONFIG``."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import List, Optional

import typer

from ._common import summary, user_errors


def actuate(
    config: Path = typer.Argument(..., help="Actuate config YAML (see configs/actuate_circle.yaml)."),
    out: Optional[Path] = typer.Option(None, "-o", "--out", help="Output actuate artifact (.h5); side files are named after it."),
    set_: List[str] = typer.Option([], "--set", help="Override a config field, e.g. --set path.circle.radius_mm=6 (wins over MRICATH_SET)."),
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
        out_p = Path(out) if out is not None else Path("actuate.h5")
        n = cfg.path.circle.n_points if cfg.path.circle is not None else None
        bar_cm = (typer.progressbar(length=n, label="actuate", file=sys.stderr)
                  if sys.stderr.isatty() and n else contextlib.nullcontext())
        with bar_cm as bar:
            run = run_actuate(cfg, str(config), on_point=(lambda t: bar.update(1)) if bar is not None else None)
        a = run.result
        write_actuate(out_p, a, Provenance.for_inputs("actuate", text, config, run.inputs))
        stem = out_p.with_suffix("")
        written = [str(out_p)]
        if cfg.output.currents_csv:
            csv_p = stem.with_name(stem.name + "_currents.csv")
            write_currents_csv(csv_p, a.currents_a, a.coil_names)
            written.append(str(csv_p))
            if a.trail_currents_a is not None and len(a.trail_currents_a):
                # every accepted step from zero currents, in solve order; path_index marks each point's row
                full_p = stem.with_name(stem.name + "_currents_from_zero.csv")
                write_currents_csv(full_p, a.trail_currents_a, a.coil_names, a.trail_point)
                written.append(str(full_p))
        if cfg.output.figures:
            written += [str(p) for p in make_figures(a, stem)]
        summary([f"wrote {', '.join(written)}: {a.n_points} point(s), {run.n_forward_solves} forward solves"]
                + summary_lines(a))
        if not a.reached.all():
            st = list(a.status or [])
            typer.echo(f"warning: {int((~a.reached).sum())} target point(s) not reached by the {a.model} model "
                       f"({st.count('unreachable')} unreachable, {st.count('stalled')} stalled solve(s)); "
                       "they are flagged in the artifact (reached = false, status, flag_reason)", err=True)
