"""Figure plumbing shared by the stages: one ``mricath`` matplotlib style, headless pyplot,
atomic saving as PNG and, on request, SVG/PDF copies for papers.

Every figure goes through :func:`pyplot` (the style) and :func:`save_figure` (the PNG at
the given path plus one file per extra format next to it, same stem). The extra formats
are set for a run with :func:`export_formats` (the ``--figure-format`` option).
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import TYPE_CHECKING, Iterator

import numpy as np

if TYPE_CHECKING:
    from ..physics.contact import Surface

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
    """Save ``fig`` to ``path`` (PNG) and to every requested extra format, atomically, and close it.

    The PNG is cropped to its tight box (savefig's bbox 'tight'); the SVG/PDF copies to that same box, so every
    copy of a figure has one size in inches and the vector copies skip the tight box's layout pass (a box
    re-measured with the vector renderer's text metrics differs from the PNG's by a point or two)."""
    from ..artifacts import atomic_path

    path = Path(path)
    try:
        bbox = "tight"
        for p in [path] + [path.with_suffix(f".{f}") for f in _extra]:
            with atomic_path(p) as tmp:
                if bbox == "tight":
                    bbox = _save_tight(fig, tmp, dpi or STYLE["savefig.dpi"], p.suffix[1:])
                else:
                    fig.savefig(tmp, dpi=dpi or STYLE["savefig.dpi"], format=p.suffix[1:], bbox_inches=bbox)
    finally:
        pyplot().close(fig)
    return path


def _save_tight(fig, tmp, dpi, fmt):
    """``fig.savefig`` as before (savefig.bbox 'tight'); returns the padded box it cropped to, in inches
    (``Figure.get_tightbbox`` as savefig called it), or 'tight' where savefig did not call it exactly once."""
    seen = []
    real = fig.get_tightbbox

    def spy(*args, **kwargs):
        seen.append(real(*args, **kwargs))
        return seen[-1]

    fig.get_tightbbox = spy
    try:
        fig.savefig(tmp, dpi=dpi, format=fmt)  # savefig.bbox: tight (STYLE)
    finally:
        del fig.get_tightbbox
    import matplotlib

    pad = matplotlib.rcParams["savefig.pad_inches"]  # as savefig pads a tight box (no pad_inches given)
    return seen[0].padded(pad, pad) if len(seen) == 1 else "tight"


# ---------------------------------------------------------------------------------------
# figure: the catheter bending against the surface
# ---------------------------------------------------------------------------------------
def figure_contact_shapes(curves, surface: Surface, index: int, path):
    """(a) 3-D shapes and (b) the view in the plane of the surface normal and z, with the surface drawn.

    ``curves``: (label, positions (S, 3), style dict) of one case (``index``), e.g. the rod and each PRB.
    """
    from .figures import pyplot, save_figure

    plt = pyplot()
    fig = plt.figure(figsize=(11, 5))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    allp = np.concatenate([p for _, p, _ in curves])
    tip = curves[0][1][-1]
    nu = surface.normal_at(tip)
    e1 = -nu  # towards the surface
    ez = np.array([0.0, 0.0, 1.0]) - nu[2] * nu
    ez = ez / np.linalg.norm(ez) if np.linalg.norm(ez) > 1e-9 else np.cross(nu, [1.0, 0, 0])
    for lab, p, st in curves:
        ax3.plot(p[:, 0], p[:, 1], p[:, 2], label=lab, **st)
        ax2.plot(p @ e1, p @ ez, label=lab, **st)
        ax2.plot([p[-1] @ e1], [p[-1] @ ez], "o", color=st.get("color"), ms=4)
    c3, h3 = allp.mean(0), 0.55 * np.ptp(allp, axis=0).max()
    for setlim, k in ((ax3.set_xlim, 0), (ax3.set_ylim, 1), (ax3.set_zlim, 2)):
        setlim(c3[k] - h3, c3[k] + h3)
    ax3.set_box_aspect((1, 1, 1), zoom=0.85)
    if surface.kind == "plane":
        a = float(np.asarray(surface.point_mm) @ e1)
        ax2.axvline(a, color="0.4", lw=3, alpha=0.5, label="surface")
        if surface.tube_radius_mm > 0:
            ax2.axvline(a - surface.tube_radius_mm, color="0.4", lw=1, ls="--", label="centreline stop (tube radius)")
    else:
        t = np.linspace(0, 2 * np.pi, 400)
        c = np.asarray(surface.point_mm, float)
        ax2.plot(c @ e1 + surface.radius_mm * np.cos(t), c @ ez + surface.radius_mm * np.sin(t), color="0.4", lw=3,
                 alpha=0.5, label="surface (section)")
        if surface.tube_radius_mm > 0:
            rho = surface.radius_mm + (-1 if surface.inside else 1) * surface.tube_radius_mm
            ax2.plot(c @ e1 + rho * np.cos(t), c @ ez + rho * np.sin(t), color="0.4", lw=1, ls="--",
                     label="centreline stop (tube radius)")
    ax2.invert_yaxis()
    ax2.set_aspect("equal", adjustable="datalim")
    ax2.set_xlabel("towards the surface (mm)")
    ax2.set_ylabel("z (mm), down")
    ax2.set_title("(b) in the plane of the surface normal and z")
    ax2.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0))
    ax3.set_xlabel("x (mm)")
    ax3.set_ylabel("y (mm), along B0")
    ax3.set_zlabel("z (mm), down")
    ax3.invert_zaxis()
    ax3.set_title("(a) catheter frame")
    fig.suptitle(f"Catheter pressing on the surface, case {index}")
    return save_figure(fig, path)
