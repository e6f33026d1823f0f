"""``simulate`` in the registry: the shapes of a config (eq. 8), the shape set written, the summary."""

from __future__ import annotations

from pathlib import Path

from .outputs import output_file
from .progress import Bar, counter
from .spec import RunOptions
from .summary import StageSummary


def run(cfg, source: str, options: RunOptions):
    """The shape set of ``cfg`` (in memory)."""
    from ..stages.simulate import run_simulate

    return run_simulate(cfg, source)[0]


def execute(cfg, text: str, config: Path, out: Path | None, options: RunOptions):
    from ..artifacts import Provenance, write_shape_set

    from ..stages.simulate import run_simulate

    if cfg.dynamics is not None:
        return _execute_dynamics(cfg, text, config, out, options)
    out_p = output_file(out or Path("shapes.h5"), "shape_set")
    with Bar("simulate", 0, "cases", options.progress) as bar:
        shapes, inputs = run_simulate(cfg, str(config), on_cases=counter(bar))
    write_shape_set(out_p, shapes, Provenance.for_inputs("simulate", text, config, inputs))
    from .thermal import extend_summary

    return shapes, extend_summary(summary(shapes, out_p), shapes.heating)


def summary(shapes, out_p: Path) -> StageSummary:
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


# ---- dynamics: (issue 25) -------------------------------------------------------------------
def _execute_dynamics(cfg, text: str, config: Path, out: Path | None, options: RunOptions):
    """The time series (a shape set with its dynamics extras), its three figures and the summary."""
    import numpy as np

    from ..artifacts import Provenance, write_shape_set
    from ..physics.dynamics import amplitude_spectrum
    from ..reporting.dynamics import figure_spectrum, figure_step, figure_tip
    from ..reporting.figures import export_formats, extra_formats
    from ..stages.simulate import run_dynamics
    from .outputs import outputs

    extra_formats(options.figure_formats)
    out_p = output_file(out or Path("shapes.h5"), "shape_set")
    steps = cfg.dynamics.n_steps
    with Bar("simulate (dynamics)", steps, "steps", options.progress) as bar:
        run, inputs = run_dynamics(cfg, str(config), progress=lambda f: bar.update(int(round(f * steps))))
    sh = run.shapes
    t = sh.extras["dynamics/time_s"][0]
    stem = out_p.with_suffix("")
    figs = {}
    with outputs():  # the artifact and its figures appear together
        with export_formats(options.figure_formats):
            figs["figure:tip"] = str(figure_tip(t, sh.tip_position_mm, stem.with_name(stem.name + "_tip.png")))
            axis = run.step_axis if run.step_axis is not None else _main_axis(sh.tip_position_mm)
            y = (sh.tip_position_mm - run.tip_initial_mm) @ axis
            if run.step is not None:
                u = y / np.linalg.norm(run.tip_final_mm - run.tip_initial_mm)
                figs["figure:step"] = str(figure_step(t, u, run.step.band, run.step.overshoot, run.step.settling_time_s,
                                                      stem.with_name(stem.name + "_step.png")))
            if t.size >= 4 and np.allclose(np.diff(t), t[1] - t[0], rtol=1e-6):
                f, a = amplitude_spectrum(t, y)
                figs["figure:spectrum"] = str(figure_spectrum(f, a, run.modes_final.natural_hz,
                                                              stem.with_name(stem.name + "_spectrum.png")))
        write_shape_set(out_p, sh, Provenance.for_inputs("simulate", text, config, inputs),
                        attrs={"dynamics_method": run.method, "dynamics_dt_s": run.dt_s,
                               "dynamics_converged": bool(run.converged), "dynamics_message": run.message})
    return sh, dynamics_summary(run, out_p, figs, cfg.dynamics.n_modes)


def _main_axis(tip):
    import numpy as np

    d = tip - tip.mean(0)
    w, v = np.linalg.eigh(d.T @ d)
    return v[:, -1]


def modal_lines(md, n_modes: int, label: str) -> list[str]:
    """One line per mode: frequency, damping ratio, kind."""
    rows = [f"  {k + 1}: {md.natural_hz[k]:.4g} Hz, ζ = {md.damping_ratio[k]:.3g} ({md.kind[k]})"
            for k in range(min(n_modes, md.natural_hz.size))]
    return [f"modes about the equilibrium of the {label} currents (linearized):"] + rows


def dynamics_summary(run, out_p: Path, figs: dict, n_modes: int) -> StageSummary:
    import numpy as np

    sh = run.shapes
    rt = run.t_end_s / run.wall_s if run.wall_s > 0 else float("inf")
    lines = [f"wrote {out_p}: {sh.n_cases} time steps kept of {run.t_end_s:g} s ({run.method}, h = {run.dt_s:g} s), "
             f"model {sh.model}, {sh.s_mm.size} frames per shape; {run.wall_s:.3g} s wall ({rt:.3g}× real time)"]
    lines += modal_lines(run.modes_final, n_modes, "last")
    st = run.step
    if st is not None:
        what = "step response of the tip" if run.step_input else "tip response toward the last currents' equilibrium"
        lines.append(f"{what}: overshoot {100 * st.overshoot:.2f} %, peak at {st.peak_time_s:.4g} s, "
                     f"settling ({100 * st.band:g} %) " + (f"{st.settling_time_s:.4g} s" if st.settling_time_s == st.settling_time_s
                                                          else "not reached within the run") +
                     f", damped frequency {st.damped_frequency_hz:.4g} Hz")
    warn = [] if run.converged else [f"the integration stopped: {run.message}; the series ends there"]
    if st is not None and st.settling_time_s != st.settling_time_s:
        warn.append("the tip did not settle within the simulated time (settling time reported as NaN)")
    cs = run.contact
    if cs is not None and cs.max_normal_force_n == 0:
        lines.append("tip contact: the tip never pressed on the surface")
    elif cs is not None:
        lines.append(f"tip contact: in contact at {cs.n_in_contact} kept step(s), max normal force {cs.max_normal_force_n:.4g} N, "
                     f"max indentation {cs.max_penetration_mm:.3g} mm, dissipated {cs.dissipated_nmm:.3g} N·mm; contact "
                     f"frequency {cs.frequency_hz:.4g} Hz ({cs.steps_per_period:.3g} steps per period)")
    if cs is not None:
        warn += [f"contact: {w}; {cs.n_flagged} step(s) flagged invalid in the artifact" for w in cs.reasons]
    md = run.modes_final
    data = {"model": sh.model, "n_steps_kept": sh.n_cases, "method": run.method, "dt_s": run.dt_s,
            "t_end_s": run.t_end_s, "wall_s": run.wall_s, "converged": bool(run.converged),
            "modes_hz": md.natural_hz[:n_modes].tolist(), "damping_ratios": md.damping_ratio[:n_modes].tolist(),
            "mode_kinds": list(md.kind[:n_modes]),
            "step": None if st is None else {"overshoot": st.overshoot, "peak_time_s": st.peak_time_s,
                                             "settling_time_s": st.settling_time_s,
                                             "damped_frequency_hz": st.damped_frequency_hz}}
    if cs is not None:
        fin = lambda v: v if np.isfinite(v) else None  # noqa: E731  (no contact: no frequency)
        data["contact"] = {"max_normal_force_n": cs.max_normal_force_n, "max_penetration_mm": cs.max_penetration_mm,
                           "dissipated_nmm": cs.dissipated_nmm, "frequency_hz": fin(cs.frequency_hz),
                           "steps_per_period": fin(cs.steps_per_period), "n_flagged": cs.n_flagged}
    n_flag = (0 if run.converged else 1) + (cs.n_flagged if cs is not None else 0)
    return StageSummary("simulate", lines, data, {"shapes": str(out_p), **figs}, n_flagged=n_flag,
                        warnings=warn)
