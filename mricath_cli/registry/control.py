"""``control`` in the registry: the closed-loop simulation (issue 26), control.h5 + figures."""

from __future__ import annotations

from pathlib import Path

from .outputs import output_file, outputs
from .progress import Bar
from .spec import RunOptions
from .summary import StageSummary


def run(cfg, source: str, options: RunOptions):
    """The closed (and open) loop of ``cfg`` in memory (:class:`~mricath_cli.stages.control.ControlResult`)."""
    from ..stages.control import run_control

    n = 2 if cfg.output.open_loop else 1
    with Bar("control", n, "runs", options.progress) as bar:
        return run_control(cfg, source, on_phase=lambda p: bar.update(advance=0 if p == "closed loop" else 1))


def execute(cfg, text: str, config: Path, out: Path | None, options: RunOptions):
    import math

    from ..artifacts import Provenance, write_control
    from ..reporting.figures import export_formats, extra_formats
    from ..stages.control import make_figures, summary_lines

    extra_formats(options.figure_formats)
    out_p = output_file(Path(out) if out is not None else Path("control.h5"), "control")
    res = run(cfg, str(config), options)
    if cfg.contact is not None:
        return res, _force_summary(res, text, config, out_p, options, cfg.output.figures)
    stem = out_p.with_suffix("")
    arts = {"control": str(out_p)}
    with outputs():
        if cfg.output.figures:
            with export_formats(options.figure_formats):
                arts |= {f"figure:{Path(p).stem[len(stem.name) + 1:]}": str(p) for p in make_figures(res, stem)}
        write_control(out_p, res, Provenance.for_inputs("control", text, config, res.inputs))
    c = res.closed.metrics
    flagged = c.status in ("unstable", "plant failed") or (res.open is not None and res.open.metrics.status == "plant failed")
    warn = [f"closed loop {c.status}: {c.reason}"] if flagged else []
    data = {"closed_" + k: getattr(c, k) for k in ("rms_error_mm", "max_error_mm", "final_error_mm", "settling_time_s",
                                                      "overshoot_pct", "current_rms_a", "current_peak_a",
                                                      "saturated_fraction", "spectral_radius_max")}
    data["closed_status"] = c.status
    if res.open is not None:
        data |= {"open_rms_error_mm": res.open.metrics.rms_error_mm, "open_max_error_mm": res.open.metrics.max_error_mm,
                 "open_status": res.open.metrics.status, "improvement": res.improvement}
    data["stable"] = 0.0 if c.status == "unstable" else 1.0
    data["median_step_time_s"] = float(sorted(res.closed.loop.step_time_s)[len(res.closed.loop.step_time_s) // 2]) \
        if res.closed.loop.step_time_s.size else math.nan
    from .thermal import extend_summary

    return res, extend_summary(StageSummary("control", [f"wrote {', '.join(arts.values())}"] + summary_lines(res), data,
                                            arts, n_flagged=int(flagged), warnings=warn), res.heating, "time step")


def _force_summary(res, text: str, config: Path, out_p: Path, options: RunOptions, figures: bool) -> StageSummary:
    """Force mode: control.h5 (mode = force) + figures; every flag of the closed loop (and a failed open-loop plant)
    counts for --strict."""
    from ..artifacts import Provenance
    from ..artifacts.control import write_force_control
    from ..reporting.figures import export_formats
    from ..stages.control import force_summary_lines, make_force_figures
    from .thermal import extend_summary

    stem = out_p.with_suffix("")
    arts = {"control": str(out_p)}
    with outputs():
        if figures:
            with export_formats(options.figure_formats):
                arts |= {f"figure:{Path(p).stem[len(stem.name) + 1:]}": str(p) for p in make_force_figures(res, stem)}
        write_force_control(out_p, res, Provenance.for_inputs("control", text, config, res.inputs))
    c = res.closed.metrics
    flagged = bool(c.flags) or (res.open is not None and "plant failed" in res.open.metrics.flags)
    warn = [f"closed loop {c.status}: {c.reason}"] if c.flags else []
    data = {"closed_" + k: float(getattr(c, k)) for k in ("rms_force_error_n", "max_force_error_n", "final_force_error_n",
                                                           "settling_time_s", "overshoot_pct", "rms_tangent_error_mm",
                                                           "max_force_n", "over_limit_steps", "lost_contact_fraction",
                                                           "unstable_contact_fraction", "current_rms_a", "current_peak_a")}
    data["closed_status"] = c.status
    if res.open is not None:
        data |= {"open_rms_force_error_n": res.open.metrics.rms_force_error_n, "open_status": res.open.metrics.status,
                 "improvement": res.improvement}
    data["stable"] = 0.0 if c.status in ("unstable", "unstable contact") else 1.0
    return extend_summary(StageSummary("control", [f"wrote {', '.join(arts.values())}"] + force_summary_lines(res), data,
                                       arts, n_flagged=int(flagged), warnings=warn), res.heating, "time step")
