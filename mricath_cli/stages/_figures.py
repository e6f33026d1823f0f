"""Figure plumbing shared by the stages: one ``mricath`` matplotlib style, headless pyplot,
atomic saving as PNG and, on request, SVG/PDF copies for papers.

Every figure goes through :func:`pyplot` (the style) and :func:`save_figure` (the PNG at
the given path plus one file per extra format next to it, same stem). The extra formats
are set for a run with :func:`export_formats` (the ``--figure-format`` option).
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Iterator

# The mricath style: readable at a paper's column width, text kept as text in SVG/PDF
# (searchable, editable), no chart junk.
STYLE = {
    "figure.dpi": 100, "savefig.dpi": 150, "savefig.bbox": "tight", "savefig.pad_inches": 0.05,
    "font.size": 9, "axes.titlesize": 10, "axes.labelsize": 9, "legend.fontsize": 8, "xtick.labelsize": 8,
    "ytick.labelsize": 8, "figure.titlesize": 11, "axes.grid": True, "grid.alpha": 0.3, "grid.linewidth": 0.6,
    "axes.spines.top": False, "axes.spines.right": False, "lines.linewidth": 1.4, "lines.markersize": 3,
    "legend.frameon": False, "svg.fonttype": "none", "pdf.fonttype": 42, "image.cmap": "gray",
}
FORMATS = ("png", "svg", "pdf")
_extra: list[str] = []  # formats exported besides PNG during this run


def pyplot():
    """matplotlib.pyplot on the non-interactive Agg backend with the mricath style (imported lazily)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    matplotlib.rcParams.update(STYLE)
    return plt


def extra_formats(formats) -> list[str]:
    """The checked extra formats (besides PNG) of ``--figure-format`` values; exit 2 on an unknown one."""
    extra = [f.lower().lstrip(".") for f in formats if f.lower().lstrip(".") != "png"]
    bad = [f for f in extra if f not in FORMATS]
    if bad:
        from ..errors import InputError

        raise InputError("command line", "--figure-format", f"one of {', '.join(FORMATS)}; got {', '.join(bad)}")
    return extra


@contextlib.contextmanager
def export_formats(formats) -> Iterator[None]:
    """Within the block, :func:`save_figure` also writes each of ``formats`` (``svg``, ``pdf``)."""
    extra = extra_formats(formats)
    old = list(_extra)
    _extra[:] = extra
    try:
        yield
    finally:
        _extra[:] = old


def save_figure(fig, path: Path, dpi: int | None = None) -> Path:
    """Save ``fig`` to ``path`` (PNG) and to every requested extra format, atomically, and close it."""
    from ..artifacts import atomic_path

    path = Path(path)
    try:
        for p in [path] + [path.with_suffix(f".{f}") for f in _extra]:
            with atomic_path(p) as tmp:
                fig.savefig(tmp, dpi=dpi or STYLE["savefig.dpi"], format=p.suffix[1:])
    finally:
        pyplot().close(fig)
    return path
