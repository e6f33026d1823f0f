"""``mricath report``: one Markdown report of a pipeline run, rendered to self-contained HTML.

The report is assembled as a list of blocks (heading, paragraph, table, figure, details)
and written once, as Markdown (figures referenced relative to the report). The HTML is
that same Markdown rendered by markdown-it-py, with every figure embedded as a data URI,
so report.html stands alone (copy it anywhere). It lists every input artifact with its
provenance (stage, time, version, shortened SHA-256; the full hashes of the artifact and
of the files it was made from in a details block).
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import quote

import numpy as np

from .. import __version__
from ..artifacts import atomic_path, open_artifact, read_compare_summary, sha256_file
from ..config import ReportConfig
from ..errors import InputError
from ..physics import thermal as th

_MIME = {".png": "image/png", ".svg": "image/svg+xml", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".gif": "image/gif"}
_CSS = ("body{font-family:system-ui,sans-serif;max-width:1000px;margin:2em auto;padding:0 1em;line-height:1.45}"
        "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}"
        "th{background:#eee}td:first-child,th:first-child{text-align:left}img{max-width:100%}"
        "p>em:only-child{display:block;color:#444;margin-top:-.6em}code{font-size:90%}"
        "details{margin:1em 0}summary{cursor:pointer}pre{background:#f6f6f6;padding:.5em;overflow-x:auto}")


@dataclass
class Block:
    kind: str  # "h2" | "p" | "table" | "figure" | "code" | "details" | "end_details"
    text: str = ""
    header: list[str] = field(default_factory=list)
    rows: list[list[str]] = field(default_factory=list)
    path: str = ""


@dataclass
class Report:
    title: str
    blocks: list[Block] = field(default_factory=list)
    headline: list[str] = field(default_factory=list)  # the lines printed at the end of `make demo`
    table_text: str = ""  # the headline table (models against the measurement), as plain text

    def h2(self, t):
        self.blocks.append(Block("h2", t))

    def p(self, t):
        self.blocks.append(Block("p", t))

    def table(self, header, rows):
        self.blocks.append(Block("table", header=list(header), rows=[[str(c) for c in r] for r in rows]))

    def figure(self, path, caption):
        """A figure: ``path`` must already be checked (:func:`checked_figure`)."""
        self.blocks.append(Block("figure", caption, path=str(path)))

    def code(self, t):
        self.blocks.append(Block("code", t))

    def details(self, summary: str):
        """Open a collapsed block (closed by :meth:`end_details`)."""
        self.blocks.append(Block("details", summary))

    def end_details(self):
        self.blocks.append(Block("end_details"))

    @property
    def n_figures(self) -> int:
        return sum(b.kind == "figure" for b in self.blocks)

    # -- rendering: one Markdown source ----------------------------------------------------
    def markdown(self, base: Path) -> str:
        """The report as CommonMark (+ tables); figures referenced relative to ``base``."""
        out = [f"# {_esc(self.title)}", ""]
        for b in self.blocks:
            if b.kind == "h2":
                out += [f"## {_esc(b.text)}", ""]
            elif b.kind == "p":
                out += [_esc(b.text), ""]
            elif b.kind == "code":
                fence = "`" * max(3, 1 + max((len(m) for m in re.findall(r"`+", b.text)), default=0))
                out += [fence, b.text, fence, ""]
            elif b.kind == "table":
                out.append("| " + " | ".join(_esc(h) for h in b.header) + " |")
                out.append("|" + "|".join("---" for _ in b.header) + "|")
                out += ["| " + " | ".join(_esc(c) for c in r) + " |" for r in b.rows]
                out.append("")
            elif b.kind == "figure":
                out += [f"![{_esc(b.text)}](<{quote(_rel(b.path, base))}>)", "", f"*{_esc(b.text)}*", ""]
            elif b.kind == "details":
                out += [f"<details><summary>{html.escape(_one_line(b.text))}</summary>", ""]
            elif b.kind == "end_details":
                out += ["</details>", ""]
        return "\n".join(out)

    def html(self, base: Path) -> str:
        """The same Markdown rendered to one standalone HTML page (figures as data URIs)."""
        return render_html(self.markdown(base), self.title, [Path(b.path) for b in self.blocks if b.kind == "figure"])


def render_html(markdown: str, title: str, figures: list[Path]) -> str:
    """Render ``markdown`` with markdown-it-py; its images, in order, are ``figures`` (checked files),
    each embedded as a data URI. The Markdown's text is escaped (:func:`_esc`), so its only images
    are the figures and its only raw HTML is the report's own ``<details>`` blocks."""
    from markdown_it import MarkdownIt

    md = MarkdownIt("commonmark", {"html": True}).enable("table")
    default_image = md.renderer.rules["image"]
    seen = iter(figures)

    def image(self, tokens, idx, options, env):
        f = next(seen, None)
        if f is None:
            raise InputError("report", "figure", "the Markdown holds more images than the report's figures")
        tokens[idx].attrSet("src", _data_uri(f))
        return default_image(tokens, idx, options, env)

    md.add_render_rule("image", image)
    body = md.render(markdown)
    if next(seen, None) is not None:
        raise InputError("report", "figure", "a figure did not render as an image")
    from ..reporting.texts import REPORT_GENERATOR

    return (f"<!doctype html>\n<html lang='en'><head><meta charset='utf-8'>{REPORT_GENERATOR}<title>{html.escape(title)}</title>"
            f"<style>{_CSS}</style></head>\n<body>\n{body}</body></html>\n")


_MAGIC = {"image/png": (b"\x89PNG\r\n\x1a\n",), "image/jpeg": (b"\xff\xd8\xff",), "image/gif": (b"GIF87a", b"GIF89a"),
          "image/svg+xml": (b"<?xml", b"<svg")}


def _data_uri(path: Path) -> str:
    if not path.is_file():
        raise InputError(path, "figure", "file not found; re-run the stage that writes it")
    mime = _MIME.get(path.suffix.lower())
    if mime is None:
        raise InputError(path, "figure", f"unsupported image type (expected {', '.join(_MIME)})")
    data = path.read_bytes()
    if not data.lstrip().startswith(_MAGIC[mime]):
        raise InputError(path, "figure", f"is not a {mime} file (its first bytes say otherwise)")
    return f"data:{mime};base64," + base64.b64encode(data).decode("ascii")


def checked_figure(ref, source, field: str, roots: list[Path], beside: Path | None = None) -> Path:
    """A figure reference as a file: ``ref`` must name an existing image file (by suffix) inside one
    of ``roots`` (after following links), never a URL or markup; with ``beside`` (a reference read
    from an artifact, which writes its figures next to itself), the file of that name in ``beside``.
    Otherwise the report stops with one line naming ``source`` and ``field``."""
    text = str(ref) if isinstance(ref, (str, os.PathLike)) else None
    if not text or re.search(r"^[a-zA-Z][a-zA-Z0-9+.-]*:|^//|[\x00-\x1f\x7f]", text.replace(os.sep, "/")):
        raise InputError(source, field, f"{_one_line(text or ref)!r} is not a figure file (a file name or path, not a URL)")
    p = Path(text) if beside is None else Path(beside) / Path(text).name
    if p.suffix.lower() not in _MIME:
        raise InputError(source, field, f"{_one_line(text)!r}: unsupported image type (expected {', '.join(_MIME)})")
    if not p.is_file():
        raise InputError(source, field, f"{_one_line(p)!r}: file not found")
    real = p.resolve()
    if not any(real.is_relative_to(Path(r).resolve()) for r in roots):
        raise InputError(source, field, f"{_one_line(p)!r} lies outside " + " and ".join(str(r) for r in roots)
                         + "; a figure must be a file inside the report's folder (or beside the artifact naming it)")
    return p


def _one_line(text) -> str:
    return re.sub(r"[\x00-\x1f\x7f\u2028\u2029]+", " ", str(text))


def _esc(text) -> str:
    """Text as literal Markdown, one line: every ASCII punctuation character that can start markup
    (emphasis, code, links, images, raw HTML, entities, table cells, headings, lists) is
    backslash-escaped, control characters and line breaks become spaces."""
    out = _one_line(text).strip().replace("\\", "\\\\")
    for ch in "*_`[]<>|#!&~":
        out = out.replace(ch, "\\" + ch)
    out = re.sub(r"^([-+])(?=[-\s]|$)", r"\\\1", out)  # a list item or a thematic break
    return re.sub(r"^(\d{1,9})([.)])(?=\s|$)", r"\1\\\2", out)  # an ordered list item


def _rel(path: str, base: Path) -> str:
    try:
        return os.path.relpath(path, base)
    except ValueError:
        return str(path)


def _f(x, fmt="{:.3f}") -> str:
    return "–" if x is None or (isinstance(x, float) and not np.isfinite(x)) else fmt.format(x)


def _provenance(r: Report, paths: list[Path]) -> None:
    """One row per artifact (hashes shortened) and the full hashes of it and its inputs in a details block."""
    rows, full = [], []
    for p in paths:
        with open_artifact(p) as art:
            kind, stage, created, ver = (art.attr(k) for k in ("kind", "stage", "created_utc", "mricath_version"))
            ins = art.inputs
        h = sha256_file(p)
        rows.append([str(p), str(kind), str(stage), str(created), f"mricath {ver}", h[:12], str(len(ins))])
        full.append([str(p), "(this artifact)", h])
        full += [[str(p), k, v] for k, v in ins.items()]
    r.table(["artifact", "kind", "stage", "created (UTC)", "version", "sha256", "inputs"], rows)
    r.details("Full SHA-256 of every artifact and of the files it was made from")
    r.table(["artifact", "file", "sha256"], full)
    r.end_details()


def build_report(cfg: ReportConfig, out_dir: Path | None = None, config_dir: Path | None = None) -> Report:
    """The report of ``cfg``; ``extra_figures`` must lie inside ``out_dir`` (the report's folder) or
    ``config_dir`` (the config's), every other figure beside the artifact that names it."""
    r = Report(cfg.title)
    r.p(f"Generated {_dt.datetime.now(_dt.timezone.utc).isoformat(timespec='seconds')} by mricath {__version__}.")
    arts = [p for p in [cfg.measured, cfg.identify, *cfg.calibrate, cfg.compare, cfg.actuate, *cfg.workspace,
                        cfg.dynamics, cfg.control] if p is not None]
    if cfg.measured is not None:
        _section_measured(r, cfg.measured)
    if cfg.identify is not None:
        _section_identify(r, cfg.identify)
    for p in cfg.calibrate:
        _section_calibration(r, p)
    if cfg.compare is not None:
        _section_compare(r, cfg.compare)
    if cfg.actuate is not None:
        _section_actuate(r, cfg.actuate)
    for p in cfg.workspace:
        _section_workspace(r, p)
    if cfg.dynamics is not None:
        _section_dynamics(r, cfg.dynamics)
    if cfg.control is not None:
        _section_control(r, cfg.control)
    if cfg.control_study is not None:
        _section_control_study(r, cfg.control_study)
    roots = [Path(x) for x in (out_dir, config_dir) if x is not None] or [Path.cwd()]
    for i, f in enumerate(cfg.extra_figures):
        r.figure(checked_figure(f, "report config", f"extra_figures.{i}", roots), Path(f).stem)
    r.h2("Inputs and provenance")
    _provenance(r, arts)
    return r


def _section_measured(r: Report, path: Path) -> None:
    from ..artifacts import read_shape_set

    ss = read_shape_set(path)
    r.h2("Measured shapes")
    v = ss.valid_mask()
    line = f"{ss.n_cases} frames, {int(v.sum())} reconstructed"
    bad = [f"{i}: {ss.flag_reason[i]}" for i in np.flatnonzero(~v)] if ss.flag_reason is not None else []
    if bad:
        line += "; flagged: " + "; ".join(bad)
    r.p(line + f" ({path}).")
    names = {"accuracy/rms_arc_mm": "centreline RMS at equal arc length (mm)", "accuracy/rms_closest_mm": "closest-point RMS (mm)",
             "accuracy/tip_mm": "tip position error (mm)", "accuracy/tip_angle_deg": "tip direction error (deg)",
             "reconstruct/rms_px": "centreline residual RMS, direct / mirror (px)", "reconstruct/time_s": "time per frame (s)"}
    rows = []
    with open_artifact(path) as art:
        for key, label in names.items():
            if art.has(key):
                a = art.array(key)
                if a.ndim == 2:
                    rows.append([label, " / ".join(_f(float(np.nanmedian(a[:, j])), "{:.3g}") for j in range(a.shape[1])),
                                 " / ".join(_f(float(np.nanmax(a[:, j])), "{:.3g}") for j in range(a.shape[1]))])
                else:
                    rows.append([label, _f(float(np.nanmedian(a)), "{:.3g}"), _f(float(np.nanmax(a)), "{:.3g}")])
        has_truth = art.has("accuracy/tip_mm")
        if has_truth:
            rms, tip = art.array("accuracy/rms_arc_mm"), art.array("accuracy/tip_mm")
    if rows:
        r.table(["reconstruction" + (" against the ground truth" if has_truth else ""), "median", "max"], rows)
    if has_truth:
        r.headline.append(f"reconstruct: {int(v.sum())}/{ss.n_cases} frames, centreline RMS max {np.nanmax(rms):.3f} mm, "
                          f"tip error max {np.nanmax(tip):.3f} mm (targets 0.25 / 0.5 mm)")


def _section_identify(r: Report, path: Path) -> None:
    from ..artifacts import read_identified

    a = read_identified(path)
    r.h2("Identified physical parameters (rod model)")
    names, free = list(a["parameters/names"]), a["parameters/free"]
    truth = a["parameters/truth"]
    lev = int(round(100 * float(a["attrs"].get("level", 0.95))))
    r.p(f"Weighted least squares on {a['fit/frames'].size} measured frames × {a['fit/s_mm'].size} points: RMS "
        f"{float(a['fit/initial_rms_mm']):.4g} → {float(a['fit/final_rms_mm']):.4g} mm, σ̂ = {float(a['fit/sigma_mm']):.3g} mm, "
        f"condition number {float(a['fit/condition_number']):.3g}. Intervals are linearized (Gauss–Newton, Student t), "
        + _identify_error_model(a["attrs"])
        + (" (the fit failed: " + str(a["attrs"].get("message")) + ")" if a["attrs"].get("failed") else "") + ".")
    rows, n_cov, n_t = [], 0, 0
    for i in np.flatnonzero(free):
        lo, hi = a["parameters/ci_low"][i], a["parameters/ci_high"][i]
        iv = f"[{lo:.5g}, {hi:.5g}]" if np.isfinite(lo) and np.isfinite(hi) else "not identifiable"
        tv = truth[i] if truth is not None else np.nan
        cov = "" if not np.isfinite(tv) or iv == "not identifiable" else ("yes" if lo <= tv <= hi else "no")
        n_t += cov != ""
        n_cov += cov == "yes"
        rows.append([f"{names[i]} ({a['parameters/units'][i]})", f"{a['parameters/estimate'][i]:.5g}", iv]
                    + ([_f(tv, "{:.5g}"), cov] if truth is not None else []))
    r.table(["parameter", "estimate", f"{lev} % interval"] + (["truth (synth)", "covered"] if truth is not None else []), rows)
    if a["combinations/note"] is not None:
        r.p("Not identifiable: " + "; ".join(
            str(n) + (f" (identified: {t} = {e:.5g} ± {sd:.3g})" if t and np.isfinite(sd) else "")
            for n, t, e, sd in zip(a["combinations/note"], a["combinations/text"], a["combinations/estimate"],
                                   a["combinations/std"])) + ".")
    r.headline.append("identify: " + ", ".join(f"{names[i]} {a['parameters/estimate'][i]:.4g}" + (
        f" (truth {truth[i]:.4g})" if truth is not None else "") for i in np.flatnonzero(free)[:3])
        + (f"; {n_cov}/{n_t} intervals cover the truth" if n_t else ""))


def _identify_error_model(attrs) -> str:
    """What the identified artifact's intervals assume about the measurement errors, from its ``covariance``."""
    m = str(attrs.get("covariance", "points"))
    if m.startswith("frames"):
        what = ("the covariance a sandwich over frames (errors correlated along each frame's curve"
                + (", each frame's leverage removed" if m.startswith("frames_cr3") else "") + ")")
    else:
        what = ("the covariance assumes independent point errors, which a reconstruction's smooth errors along the "
                "curve are not, so they can be too narrow on measured data")
    if "common error" in m:
        what += (f", with a frame-common error field marginalized (σ_c = {float(attrs.get('sigma_common_mm', 0.0)):.3g} mm;"
                 " docs/identify.md gives the coverage over the full pipeline)")
    return what


def _section_calibration(r: Report, path: Path) -> None:
    from ..artifacts import read_params

    p = read_params(path)
    r.h2(f"Calibration: {p.model_name}")
    r.p(f"eq. (9a) objective {p.objective:.5g}; link lengths r = [{', '.join(f'{x:.3f}' for x in p.lengths_mm)}] mm (Σ = "
        f"{p.lengths_mm.sum():.4f} mm, eq. 9b); stiffness (bend x, bend y, twist) per joint = "
        + "; ".join("(" + ", ".join(f"{x:.4g}" for x in k) + ")" for k in p.stiffness_nmm_per_rad) + " N·mm/rad.")
    if p.uncertainty:
        from ..models.intervals import uncertainty_lines

        text = "; ".join(x.strip() for x in uncertainty_lines(p.uncertainty))
        r.p(text[:1].upper() + text[1:] + ".")
    rows = [[n, _f(o, "{:.5g}"), _f(t), _f(tm), str(int(c))] for n, o, t, tm, c in zip(
        p.comparison_names, p.comparison_objective, p.comparison_tip_error_mean_mm, p.comparison_tip_error_max_mm, p.comparison_n_converged)]
    r.table(["model", "objective (9a)", "mean tip error (mm)", "max tip error (mm)", "converged"], rows)
    if p.group_names:
        r.table(["load group", "weight", "objective"], [[g, _f(w, "{:g}"), _f(v, "{:.4g}")] for g, w, v in zip(p.group_names, p.group_weights, p.per_group)])
    conv = Path(path).with_name(Path(path).stem + "_convergence.png")
    if conv.is_file():
        r.figure(checked_figure(conv, path, "convergence figure", [conv.parent]), f"PSO convergence of the {p.model_name} calibration: best and mean personal-best cost per iteration")
    best = int(np.argmin(p.comparison_objective)) if len(p.comparison_objective) else None
    if best is not None:
        r.headline.append(f"calibration {p.model_name}: objective {p.objective:.4g} (" + ", ".join(
            f"{n} {o:.4g}" for n, o in zip(p.comparison_names, p.comparison_objective)) + ")")


def _section_compare(r: Report, path: Path) -> None:
    rows = read_compare_summary(path)
    r.h2("Models against the measured shapes (paper Sec. V-C)")
    paper = any(np.isfinite(x["paper_solve_time_s"]) for x in rows)  # only the paper's models on its prototype
    from ..reporting.texts import PAPER_TIME_LABEL, TIME_NOTE

    r.p("Every model is driven by the measured currents; errors are against the reconstructed shapes in the catheter frame. "
        f"Timings: {TIME_NOTE}." + (" The paper's column is their MATLAB R2015a inverse kinematics on an Intel Core i5 at "
                                    "3.10 GHz (2015, Sec. V-C): another algorithm on another machine, for reference."
                                    if paper else ""))
    ci = lambda x, k: f" [{_f(x[k][0])}, {_f(x[k][1])}]" if k in x else ""  # noqa: E731
    r.table(["model", "mean tip error (mm)", "max tip error (mm)", "mean shape RMS (mm)", "mean tip angle (deg)",
             "time / case, steady (ms)", "first call (s)"] + ([f"{PAPER_TIME_LABEL} (s)"] if paper else []),
            [[x["model"], _f(x["mean_tip_error_mm"]) + ci(x, "mean_tip_error_ci_mm"),
              _f(x["max_tip_error_mm"]) + ci(x, "max_tip_error_ci_mm"), _f(x["mean_shape_rms_mm"]) + ci(x, "mean_shape_rms_ci_mm"),
              _f(x["mean_tip_angle_deg"], "{:.2f}"), _f(1e3 * x["solve_time_per_case_s"], "{:.3f}"),
              _f(x.get("first_call_s", float("nan")), "{:.3g}")]
             + ([_f(x["paper_solve_time_s"], "{:.3g}")] if paper else []) for x in rows])
    _significance(r, path, rows)
    figs = rows[0]["figures"] if rows else {}
    captions = {"fig4_tip_error": "Tip position error against time index (paper Fig. 4)",
                "fig5_currents": "Coil currents against time index (paper Fig. 5)",
                "shapes_3d": "3D shapes at the chosen time indices"}
    for k, f in figs.items():
        f = checked_figure(f, path, f"attribute figures.{_one_line(k)}", [Path(path).parent], beside=Path(path).parent)
        r.figure(f, captions.get(k, "Models drawn over the raw image, direct and mirror view (paper Fig. 6), time index "
                                    + k.rsplit("_t", 1)[-1].lstrip("0").rjust(1, "0")))
    r.headline.append("compare: mean tip error " + ", ".join(f"{x['model']} {x['mean_tip_error_mm']:.2f} mm" for x in rows))
    w = max(len(x["model"]) for x in rows) if rows else 5
    lines = [f"{'model':{w}s}  mean tip error  max tip error  shape RMS   time/case  first call"
             + (f"  {PAPER_TIME_LABEL}" if paper else "")]
    for x in rows:
        ref = f"{x['paper_solve_time_s']:.3g} s" if np.isfinite(x["paper_solve_time_s"]) else "–"
        lines.append(f"{x['model']:{w}s}  {x['mean_tip_error_mm']:11.3f} mm {x['max_tip_error_mm']:10.3f} mm "
                     f"{x['mean_shape_rms_mm']:7.3f} mm {1e3 * x['solve_time_per_case_s']:8.3f} ms "
                     f"{x.get('first_call_s', float('nan')):8.3g} s" + (f"  {ref:>7s}" if paper else ""))
    lines.append(TIME_NOTE)
    r.table_text = "\n".join(lines)


def _significance(r: Report, path: Path, rows: list[dict]) -> None:
    """Which rankings are real: each model against the next one by mean tip error (paired sign-flip tests)."""
    from ..artifacts import read_compare_differences

    diffs = {frozenset((d["model_a"], d["model_b"])): d for d in read_compare_differences(path)}
    if not diffs:
        return
    margin = max(float(d.get("margin_mm", 0.0)) for d in diffs.values())
    r.p("Intervals are bootstraps over the frames (the unit of the experiment), with their coverage as measured in "
        "docs/identify.md. Is each model really better than the next one in the ranking? The paired difference of tip "
        "errors over the common frames, its bootstrap interval and a sign-flip permutation test (exact for ≤ 16 "
        f"frames); a ranking is significant only when p < 0.05 and the interval clears ±{margin:.3g} mm, the "
        "measurement's practical margin:")
    ranked = sorted(rows, key=lambda x: x["mean_tip_error_mm"])
    out = []
    for a, b in zip(ranked, ranked[1:]):
        d = diffs.get(frozenset((a["model"], b["model"])))
        if d is None or not np.isfinite(d["mean_tip_error_mm"]):
            continue
        sgn = 1 if d["model_a"] == a["model"] else -1
        lo, hi = sorted((sgn * d["ci_mm"][0], sgn * d["ci_mm"][1]))
        out.append([f"{a['model']} < {b['model']}", f"{sgn * d['mean_tip_error_mm']:+.3f}", f"[{lo:+.3f}, {hi:+.3f}]",
                    f"{d['p_value']:.3g}", "yes" if d["significant"] else "no (within the noise)"])
    r.table(["ranking", "Δ mean tip error (mm)", "95 % interval", "p (sign flip)", "significant"], out)
    sig = [x[0] for x in out if x[-1] == "yes"]
    r.headline.append("compare: significant rankings: " + (", ".join(sig) if sig else "none"))


def _section_actuate(r: Report, path: Path) -> None:
    from ..artifacts import read_actuate

    a = read_actuate(path)
    r.h2(f"Inverse problem: currents for a tip path ({a.model})")
    reached = int(np.sum(a.reached))
    r.p(f"{a.n_points} path points ({a.path_kind}), {reached} reached to {a.reach_tol_mm:g} mm "
        f"(max residual {np.nanmax(a.residual_mm):.3g} mm); currents within ±{a.max_current_a:g} A.")
    if a.eval_labels:
        r.table(["model under these currents", "mean tip distance (mm)", "max (mm)"],
                [[lab, _f(float(np.nanmean(e))), _f(float(np.nanmax(e)))] for lab, e in zip(a.eval_labels, a.eval_error_mm)])
    from ..reporting.texts import timing_lines

    times = [x.strip().removeprefix("timing: ") for x in timing_lines(a)]
    if times:
        r.p("Timings (this machine): " + "; ".join(times) + ".")
    _figures_beside(r, path, (("fig2", "Tip paths under the computed currents (paper Fig. 2)"),
                     ("fig3_currents", "Coil currents along the path (paper Fig. 3, currents)"),
                     ("fig3", "Tip errors against the inverted model (paper Fig. 3)")))
    with open_artifact(path, "actuate") as art:
        t = _thermal(art)
    if t is not None:  # issue 27: the heating along the path (thermal: in the actuate config)
        n_over = int(np.sum(t["flagged"]))
        ss = t["steady_rise_k"]
        r.p(f"Coil heating along the path: max I²R {float(np.max(t['power_w'])):.3g} W, max steady rise "
            + (f"{float(np.nanmax(ss)):.3g} K" if np.isfinite(ss).any() else "runaway")
            + f"; {n_over} of {t['flagged'].size} points over a thermal limit (docs/thermal.md).")
    r.headline.append(f"actuate: {reached}/{a.n_points} path points reached" + ("; " + ", ".join(
        f"{lab} mean {np.nanmean(e):.2f} mm" for lab, e in zip(a.eval_labels, a.eval_error_mm)) if a.eval_labels else ""))


# ---- issue 27: the workspace and the coil heating, each coil's winding as the worked example ----------------
def _thermal(art) -> dict | None:
    if "thermal/power_w" not in art.h5:
        return None
    names = ("set_names", "resistance_ohm", "power_w", "steady_rise_k", "time_constant_s", "flagged", "turns", "area_mm2",
             "turn_length_mm", "wire_length_mm", "wire_diameter_mm", "set_length_mm", "set_conductance_w_per_k")
    out = {n: art.read(f"thermal/{n}", optional=True) for n in names}
    out["attrs"] = dict(art.h5["thermal"].attrs)
    return out


def winding_table(t: dict, coil_names: list[str]) -> tuple[list[str], list[list[str]]]:
    """Each coil's winding and resistance, the worked example of docs/thermal.md: ℓ = N × turn length,
    A = π d²/4, R = ρ₂₀ ℓ / A · (1 + α (T − 20 °C))."""
    amb = float(t["attrs"].get("ambient_c", th.T_REF_C))
    rows = []
    for i, n in enumerate(coil_names):
        d = float(t["wire_diameter_mm"][i])
        rows.append([n, str(int(t["turns"][i])), f"{float(t['area_mm2'][i]):.2f}", f"{float(t['turn_length_mm'][i]):.2f}",
                     f"{float(t['wire_length_mm'][i]) / 1e3:.3f}", f"{d:.4f}",
                     f"{th.resistance_per_length_ohm_per_mm(d, amb) * 1e6:.0f}", f"{float(t['resistance_ohm'][i]):.3f}",
                     f"{1e3 * 0.01 * float(t['resistance_ohm'][i]):.2f}"])
    return (["coil", "turns", "turn area (mm²)", "mean turn (mm)", "wire (m)", "wire Ø (mm)", f"Ω/km at {amb:g} °C",
             "R (Ω)", "I²R at 0.1 A (mW)"], rows)


def _section_workspace(r: Report, path: Path) -> None:
    """The reachable set of a design (issue 27): statuses, extent, volume, manipulability, figures, heating."""
    from ..artifacts import open_artifact

    with open_artifact(path, "workspace") as art:
        g = lambda n: art.read(n)  # noqa: E731
        model, rank = str(art.attr("model", "")), int(art.attr("structural_rank", 0))
        coils = art.json_attr("coil_names", list)
        umax = art.attr("max_current_a", [])
        n, reached, snapped = g("reached").size, int(g("reached").sum()), int(g("snapped").sum())
        lo, hi = g("summary/extent_min_mm"), g("summary/extent_max_mm")
        vol, fp = float(g("summary/volume_mm3")), float(g("summary/footprint_area_mm2"))
        w_mean, f_sing = float(g("summary/mean_manipulability")), float(g("summary/fraction_singular"))
        w = g("manipulability")
        thr = float(art.attr("singular_measure", 0.05))
        n_sing = int(g("singular").sum())
        t = _thermal(art)
        v_lim = art.read("summary/volume_within_thermal_limits_mm3", optional=True)
    r.h2(f"Workspace of {model}: reachable tips over the current box")
    r.p(f"{n} samples of |u| ≤ {', '.join(f'{float(x):g}' for x in np.atleast_1d(umax))} A (scrambled Sobol' and the "
        f"box's corners), each reached by a warm-started ramp from zero currents: {reached} reached "
        f"({snapped} through a snap), {n - reached} not reached. Boundary: convex hull per slab; volume "
        f"{vol:.4g} mm³, footprint {fp:.4g} mm².")
    r.table(["axis", "min (mm)", "max (mm)", "extent (mm)"],
            [[a, f"{lo[i]:.2f}", f"{hi[i]:.2f}", f"{hi[i] - lo[i]:.2f}"] for i, a in enumerate("xyz")])
    ok = np.isfinite(w)
    r.p(f"Manipulability w = σ_{rank}/σ_1 of dx/du (structural rank {rank}; Greigarn & Çavuşoğlu, ICRA 2015, "
        f"docs/workspace.md): mean {w_mean:.3f}, median {float(np.median(w[ok])) if ok.any() else float('nan'):.3f}; "
        f"{100 * f_sing:.1f} % of the samples below {thr:g} (the singular locus drawn in red), {n_sing} numerically singular.")
    _figures_beside(r, path, (("workspace3d", "Reachable tips coloured by manipulability, singular locus in red"),
                     ("slices", "Workspace slices: convex hull per slab, coloured by manipulability")))
    if t is not None:
        _section_heating(r, t, coils, v_lim)
    r.headline.append(f"workspace ({model}): volume {vol:.4g} mm³, mean manipulability {w_mean:.3f}")


def _section_heating(r, t: dict, coils: list[str], v_lim) -> None:
    a = t["attrs"]
    r.h2("Coil heating")
    r.p(f"Each coil's resistance from its wire (copper, ρ₂₀ = {th.RHO_CU_20_OHM_M:.4g} Ω·m, α = {th.ALPHA_CU_20_PER_K} /K) "
        f"and its winding; a lumped thermal model per coil set in its surroundings (h = {float(a.get('convection_w_per_m2k', 0)):g} "
        f"W/(m²·K), ambient {float(a.get('ambient_c', 0)):g} °C; docs/thermal.md). Worked example, coil by coil:")
    r.table(*winding_table(t, coils))
    rows = []
    for j, s in enumerate(t["set_names"]):
        ss = t["steady_rise_k"][:, j]
        rows.append([str(s), f"{float(t['set_length_mm'][j]):.2f}", f"{float(t['set_conductance_w_per_k'][j]) * 1e3:.3g}",
                     f"{float(t['time_constant_s'][j]):.3g}", f"{float(np.max(t['power_w'][:, j])):.3g}",
                     f"{float(np.nanmax(ss)):.3g}" if np.isfinite(ss).any() else "runaway"])
    r.table(["coil set", "wetted length (mm)", "G (mW/K)", "τ (s)", "max I²R (W)", "max steady rise (K)"], rows)
    n_over = int(np.sum(t["flagged"]))
    lim = [f"{k} {float(a[k]):g}" for k in ("max_power_w", "max_rise_k") if float(a.get(k, -1)) > 0]
    if lim:
        r.p(f"Limits {', '.join(lim)}: {n_over} of {t['flagged'].size} samples over"
            + (f"; the slab-hull volume of those within them is {float(v_lim):.4g} mm³." if v_lim is not None else "."))


def _section_dynamics(r: Report, path: Path, n_modes: int = 6) -> None:
    """Modes (first ``n_modes`` about the last currents' equilibrium), the tip's step metrics, the figures."""
    from ..artifacts import open_artifact, read_dynamics

    d = read_dynamics(path)
    with open_artifact(path, "shape_set") as art:
        method, dt, conv = art.attr("dynamics_method", ""), art.attr("dynamics_dt_s", None), art.attr("dynamics_converged", True)
        force = art.read("contact/normal_force_n", optional=True)
        pen = art.read("contact/penetration_mm", optional=True)
    t = d.time_s
    r.h2(f"Dynamics in water ({d.shapes.model})")
    r.p(f"{t[-1]:g} s simulated, {t.size} instants kept ({method}, h = {_f(dt, '{:g}')} s)"
        + ("" if conv else "; **the integration stopped early** (see the artifact's dynamics_message)") + ".")
    md = d.modes("final")
    rows = [[str(k + 1), _f(float(md["natural_hz"][k]), "{:.4g}"), _f(float(md["damping_ratio"][k]), "{:.3g}"),
             str(md["kind"][k]), _f(100 * float(md["frequency_error"][k]), "{:.2g}")]
            for k in range(min(n_modes, md["natural_hz"].size))]
    r.p("Modes of the linearization about the equilibrium of the last currents (eq. 8; docs/dynamics.md):")
    r.table(["mode", "natural frequency (Hz)", "damping ratio", "kind", "integrator frequency error (%)"], rows)
    if "step_response/overshoot" in d.data:
        g = lambda k: float(d.data[f"step_response/{k}"])  # noqa: E731
        settle = g("settling_time_s")
        r.p(f"Tip response toward the last currents' equilibrium: overshoot {100 * g('overshoot'):.2f} %, peak at "
            f"{g('peak_time_s'):.4g} s, settling time ({100 * g('band'):g} % band) "
            + (f"{settle:.4g} s" if np.isfinite(settle) else "not reached within the simulated time")
            + f", damped frequency {_f(g('damped_frequency_hz'), '{:.4g}')} Hz.")
        r.headline.append(f"dynamics: first mode {md['natural_hz'][0]:.3g} Hz, settling "
                          + (f"{settle:.3g} s" if np.isfinite(settle) else "not reached"))
    if force is not None:  # issue 25: tip contact as a load in the time domain (docs/dynamics.md, "Contact")
        W = d.data.get("dynamics/contact_dissipated_nmm")
        r.p(f"Tip contact: in contact at {int(np.sum(force > 0))} of {force.size} kept instants, max normal force "
            f"{float(np.max(force)):.4g} N"
            + (f", max indentation {float(np.max(pen)):.3g} mm" if pen is not None else "")
            + (f", work dissipated by the contact {float(W[-1]):.3g} N·mm" if W is not None and W.size else "") + ".")
    _figures_beside(r, path, (("tip", "Tip against time"), ("step", "Step response (tip along the step)"),
                     ("spectrum", "Spectrum of the tip motion, with the modal frequencies")))


def _section_control(r: Report, path: Path) -> None:
    """Closed against open loop on the same plant (control.h5, docs/control.md)."""
    from ..artifacts import read_control

    d = read_control(path)
    at = d["attrs"]
    if d.get("mode") == "force":
        return _section_force_control(r, path, d)
    r.h2(f"Closed-loop control: plant {at.get('plant', '')}, model {at.get('model', '')}")
    names = ("rms_error_mm", "max_error_mm", "current_rms_a", "current_peak_a", "spectral_radius_max")
    r.table(["loop", "status", *names], [[k, d["status"][k], *[_f(m[n]) for n in names]] for k, m in d["metrics"].items()])
    if "open" in d["metrics"]:
        r.p(f"Open-loop RMS / closed-loop RMS = {_f(float(at.get('improvement', float('nan'))), '{:.3g}')} on the same "
            "plant, disturbances and imaging (the true tip against the target, matched components).")
        r.headline.append(f"control: closed {d['metrics']['closed']['rms_error_mm']:.2f} mm vs open "
                          f"{d['metrics']['open']['rms_error_mm']:.2f} mm RMS ({d['status']['closed']})")
    with open_artifact(path, "control") as art:
        t = _thermal(art)
    if t is not None:  # issue 27: the heating of the closed loop's currents (thermal: in the control config)
        tr = t.get("transient_rise_k")
        r.p(f"Coil heating of the closed loop: max I²R {float(np.max(t['power_w'])):.3g} W"
            + (f", max rise along the run {float(np.nanmax(tr)):.3g} K" if tr is not None and np.size(tr) else "")
            + f"; {int(np.sum(t['flagged']))} of {t['flagged'].size} steps over a thermal limit (docs/thermal.md).")
    _figures_beside(r, path, (("tracking", "True tip, closed and open loop"), ("error", "True tracking error in time"),
                     ("currents", "Applied currents")))


def _section_force_control(r: Report, path: Path, d: dict) -> None:
    """Force regulation at tip contact (control.h5 with mode = force, docs/control.md "Force mode")."""
    at = d["attrs"]
    r.h2(f"Force regulation at tip contact: plant {at.get('plant', '')}, model {at.get('model', '')}")
    names = ("rms_force_error_n", "max_force_error_n", "max_force_n", "over_limit_steps", "lost_contact_fraction",
             "rms_tangent_error_mm", "current_rms_a")
    r.table(["loop", "status", *names], [[k, d["status"][k], *[_f(m[n], "{:.3g}") for n in names]]
                                         for k, m in d["metrics"].items()])
    if "open" in d["metrics"]:
        r.p(f"Open-loop / closed-loop RMS force error = {_f(float(at.get('improvement', float('nan'))), '{:.3g}')} on the "
            f"same contact plant, disturbances and sensing (the true force against the target; limit "
            f"{_f(float(at.get('max_force_n', float('nan'))), '{:.3g}')} N).")
    _figures_beside(r, path, (("force", "True contact force, closed and open loop"), ("currents", "Applied currents")))


def _section_control_study(r: Report, path: Path) -> None:
    """The gain × latency × model-error map of ``make control-study`` (its CSV checked, the map beside it)."""
    import csv

    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        need = ("error_level", "latency_s", "gain", "loop", "rms_error_mm", "status")
        if not rows or any(k not in rows[0] for k in need):
            raise InputError(path, "columns", f"a control_study.csv with columns {', '.join(need)}")
        for x in rows:
            for k in ("error_level", "latency_s", "gain", "rms_error_mm"):
                x[k] = float(x[k])
    except (OSError, ValueError) as e:
        raise InputError(path, "control_study", f"a readable control_study.csv ({type(e).__name__})") from None
    r.h2("Closed-loop control study (gain × latency × model error)")
    best = []
    for e in sorted({x["error_level"] for x in rows}):
        op = [x["rms_error_mm"] for x in rows if x["loop"] == "open" and x["error_level"] == e]
        for lat in sorted({x["latency_s"] for x in rows if x["loop"] == "closed"}):
            ok = [x for x in rows if x["loop"] == "closed" and x["error_level"] == e and x["latency_s"] == lat
                  and x["status"] != "unstable"]
            b = min(ok, key=lambda x: x["rms_error_mm"]) if ok else None
            best.append([f"×{e:g}", f"{1e3 * lat:.0f}", "–" if b is None else f"{b['gain']:g}",
                         "–" if b is None else _f(b["rms_error_mm"]), _f(op[0]) if op else "–"])
    r.table(["model error", "latency (ms)", "best stable gain", "closed RMS (mm)", "open RMS (mm)"], best)
    f = Path(path).with_name("control_study.png")
    if f.exists():
        r.figure(checked_figure(f, path, "control_study.png", [f.parent]), "Stability and tracking error over gain × latency × model error")


def write_report(rep: Report, out_md: Path) -> tuple[Path, Path]:
    """Write report.md and report.html (atomically)."""
    out_md = Path(out_md)
    out_md.parent.mkdir(parents=True, exist_ok=True)
    out_html = out_md.with_suffix(".html")
    for path, text in ((out_md, rep.markdown(out_md.parent)), (out_html, rep.html(out_md.parent))):
        with atomic_path(path) as tmp:
            tmp.write_text(text)
    return out_md, out_html


def _figures_beside(r: Report, path: Path, pairs) -> None:
    """The figures ``STEM_TAG.png`` a stage wrote beside its artifact ``path``, each checked, with its caption."""
    stem = Path(path).with_suffix("")
    for tag, cap in pairs:
        f = Path(f"{stem}_{tag}.png")
        if f.exists():
            r.figure(checked_figure(f, path, f"{tag} figure", [f.parent]), cap)
