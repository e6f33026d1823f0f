"""``identify`` in the registry: physical rod parameters with intervals, the artifact, catheter YAML and profiles."""

from __future__ import annotations

from pathlib import Path

from .outputs import output_file, outputs
from .progress import Bar
from .spec import RunOptions
from .summary import StageSummary


def run(cfg, source: str, options: RunOptions):
    """The identification of ``cfg`` in memory (:class:`~mricath_cli.stages.identify.IdentifyResult`)."""
    from ..stages.identify import run_identify

    nf = sum(p.free for p in cfg.parameters.values())
    guess = (nf + 1) * 3 + len(cfg.profile) * cfg.profile_options.points * 3 * nf  # a typical fit; grows when passed
    with Bar("identify", guess, "model solves", options.progress) as bar:
        res = run_identify(cfg, source, on_solve=lambda n: bar.update(n, total=max(bar.total, n + nf + 1)))
        bar.update(res.n_solves, total=res.n_solves)
    return res


def execute(cfg, text: str, config: Path, out: Path | None, options: RunOptions):
    from ..artifacts import Provenance, atomic_path, write_identified
    from ..reporting.figures import export_formats, extra_formats
    from ..stages.identify import catheter_yaml_text, profile_figure

    extra_formats(options.figure_formats)
    out_p = output_file(out or Path("identified.h5"), "identified")
    stem = out_p.with_suffix("")
    yaml_p = output_file(Path(f"{stem}_catheter.yaml"), None, "catheter YAML")
    res = run(cfg, str(config), options)
    figs: dict[str, str] = {}
    with outputs():
        with export_formats(options.figure_formats):
            for p in res.profiles:
                figs[f"profile_{p.name}"] = str(profile_figure(p, res, Path(f"{stem}_profile_{p.name}.png")))
        with atomic_path(yaml_p) as tmp:
            Path(tmp).write_text(catheter_yaml_text(res, cfg.measured))
        write_identified(out_p, res, Provenance.for_inputs("identify", text, config, res.inputs),
                         {"catheter_yaml": str(yaml_p)})
    return res, summary(res, out_p, yaml_p, figs)


def summary(res, out_p: Path, yaml_p: Path, figs: dict) -> StageSummary:
    import numpy as np

    u = res.unc
    lines = [f"wrote {out_p} and {yaml_p}" + (f" and {len(figs)} profile figure(s)" if figs else "")
             + f"; {res.frames.size} frames × {res.s_mm.size} points, {len(res.free_names)} free parameters, "
             f"{res.n_solves} model solves ({'rod' if res.prb is None else 'PRB'})",
             f"fit: RMS {res.initial_rms_mm:.4g} → {res.final_rms_mm:.4g} mm, σ̂ = {u.sigma:.3g} mm, "
             f"condition number {u.condition_number:.3g}; {res.message}"]
    truth = res.truth is not None
    lines.append(f"{'parameter':22s} {'estimate':>11s} {'± std':>10s} {int(100 * res.level)} % interval"
                 + (f"{'':14s}{'truth':>11s}" if truth else ""))
    rows = []
    for i, p in enumerate(res.params):
        if not p.free:
            continue
        lo, hi = res.ci[i]
        iv = f"[{lo:.5g}, {hi:.5g}]" if np.isfinite(lo) and np.isfinite(hi) else "not identifiable"
        tv = res.truth[i] if truth else float("nan")
        lines.append(f"{p.name:22s} {res.estimate[i]:11.5g} {res.std[i]:10.3g} {iv:27s}"
                     + ((f" {tv:11.5g}" if np.isfinite(tv) else f" {'–':>11s}") if truth else "")
                     + ("" if res.identifiable[i] else "  (!)"))
        rows.append({"name": p.name, "unit": p.unit, "estimate": res.estimate[i], "std": res.std[i], "ci": [lo, hi],
                     "identifiable": bool(res.identifiable[i]), "truth": tv,
                     "covered": bool(lo <= tv <= hi) if truth and np.isfinite(tv) else None})
    if np.isfinite(u.sigma_common):
        lines.append(f"frame-common error field marginalized: σ_c = {u.sigma_common:.3g} mm (estimated from the residuals "
                     f"{u.sigma_common_estimate:.3g} mm; the larger of it and the prior), its spread added to the covariance")
    free = [p.name for p in res.params if p.free]
    ok = [n for n, i in zip(free, u.identifiable) if i]
    lines.append("identifiable: " + (", ".join(ok) or "none") + "; not identifiable or strongly correlated: "
                 + (", ".join(n for n in free if n not in ok) or "none"))
    for c in u.combinations:
        lines.append(f"non-identifiable: {c.note}" + (f"; identified: {c.text} = {c.estimate:.5g} ± {c.std:.3g}"
                                                       if c.text and np.isfinite(c.std) else ""))
    for p in res.profiles:
        lines.append(f"profile {p.name}: interval [{p.ci[0]:.5g}, {p.ci[1]:.5g}] (linearized [{p.linear_ci[0]:.5g}, "
                     f"{p.linear_ci[1]:.5g}])")
    warn = list(u.notes)
    if res.failed:
        warn.append(f"the fit failed: {res.message}" + ("" if res.converged else "; some rod solves did not converge at the estimate"))
    return StageSummary(
        "identify", lines,
        {"parameters": rows, "sigma_mm": u.sigma, "condition_number": u.condition_number, "dof": u.dof,
         "covariance": u.method, "sigma_common_mm": u.sigma_common if np.isfinite(u.sigma_common) else None,
         "identifiable": ok, "not_identifiable": [n for n in free if n not in ok],
         "initial_rms_mm": res.initial_rms_mm, "final_rms_mm": res.final_rms_mm, "n_solves": res.n_solves,
         "failed": res.failed, "nonidentifiable": [{"kind": c.kind, "parameters": c.parameters, "combination": c.text,
                                                    "estimate": c.estimate, "std": c.std, "note": c.note}
                                                   for c in u.combinations],
         "profiles": [{"name": p.name, "ci": list(p.ci), "linear_ci": list(p.linear_ci)} for p in res.profiles]},
        {"identified": str(out_p), "catheter_yaml": str(yaml_p)} | {f"figure:{k}": v for k, v in figs.items()},
        n_flagged=len(u.combinations) + int(res.failed), warnings=warn)
