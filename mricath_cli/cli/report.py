"""``mricath report CONFIG``."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from ._common import JSON_OPTION, StageSummary, finish, output_file, outputs, user_errors
from ._side_files import FORCE_OPTION, is_report_html, side_file


def report(
    config: Path = typer.Argument(..., help="Report config YAML (see configs/report.yaml)."),
    out: Optional[Path] = typer.Option(None, "-o", "--out", help="Output Markdown file; the HTML goes next to it."),
    set_: List[str] = typer.Option([], "--set", help="Override a config field."),
    json_out: bool = JSON_OPTION,
    force: bool = FORCE_OPTION,
) -> None:
    """Write one Markdown report and its self-contained HTML (figures embedded) with the tables, figures and provenance of a run."""
    with user_errors():
        from ..config import ReportConfig, load_config
        from ..stages.report import build_report, write_report

        cfg, _ = load_config(ReportConfig, config, set_)
        md_p = output_file(out or Path("report.md"))
        side_file(md_p.with_suffix(".html"), "report HTML page", is_report_html, force)
        rep = build_report(cfg, md_p.parent, Path(config).parent)
        with outputs():  # report.md and report.html appear together
            md, html = write_report(rep, md_p)
        lines = [f"report: {md} (and {html}, self-contained)"] + [f"  {h}" for h in rep.headline]
        if rep.table_text:
            lines += ["", rep.table_text]
        finish(StageSummary("report", lines, {"title": rep.title, "headline": rep.headline, "n_figures": rep.n_figures},
                            {"markdown": str(md), "html": str(html)}), json_out)
