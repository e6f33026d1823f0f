"""One catadioptric frame → one 3D centreline (catheter frame), or a flagged failure.

Composes :mod:`.centerline` (segmentation of the whole image, seeded at the base mount's
projections, sub-pixel centrelines) and :mod:`.stereo` (epipolar matching, triangulation,
curve fit, arc-length resampling and Bishop frames) through the rig's views — pinhole, or
refracted through a flat tank wall (:mod:`.refraction`). Every failure returns a reason
instead of a shape: the base not found in a view, the two views touching, a tube cut off
at the image border, too few epipolar matches, a poor fit, a wrong length.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from . import _geometry as G
from . import centerline as CL
from . import stereo as ST
from .rig import Rig


@dataclass(frozen=True)
class FrameParams:
    radius_mm: float
    length_mm: float
    step_px: float = 3.0
    n_ctrl: int = 14
    smooth: float = 0.02
    min_sin: float = 0.3
    iterations: int = 8
    n_samples: int = 101
    max_rms_px: float = 1.0
    max_end_px: float = 6.0
    length_tol_mm: float = 2.5
    min_matches: int = 10
    border_px: float = 3.0
    tip_cap_mm: float = 0.0  # tip model: 0 a flat cut, the radius a hemisphere, else the cap's length
    max_tip_disagreement_mm: float = 0.5  # the two views' tips along the curve may differ by this (the tip target)
    min_tip_gain: float = 0.35  # a view sees its tip's position when sin(tangent, viewing ray) ≥ this


@dataclass
class FrameResult:
    flag: str  # "" when valid
    positions_mm: np.ndarray | None = None  # (n, 3) catheter frame, at equal fractions of the length
    rotations: np.ndarray | None = None  # (n, 3, 3) Bishop frames
    length_mm: float = float("nan")
    rms_px: tuple[float, float] = (float("nan"), float("nan"))
    max_px: tuple[float, float] = (float("nan"), float("nan"))
    end_residual_px: tuple[float, float] = (float("nan"), float("nan"))
    n_matches: int = 0
    time_s: float = 0.0
    centerlines: tuple = field(default=(None, None))
    tip: ST.TipEstimate | None = None


def _r_px(view, f_px, X_cath, radius_mm):
    """The tube's radius in pixels at ``X_cath`` in a view (behind a wall: at its effective depth)."""
    return f_px * radius_mm / float(view.project(np.asarray(X_cath, float)[None])[1][0])


def _min_distance(a, b) -> float:
    from scipy.spatial import cKDTree

    return float(cKDTree(b).query(a)[0].min())


def _at_border(cl: CL.Centerline2D, w, h, border_px, r_px) -> bool:
    """The centreline itself reaches the image border: its visible end within ``border_px`` + r of
    it, or its last centre point within 2.5 r (the end profile then runs off the image). The
    segmentation component touching the border (clutter joined to it) does not count."""
    def dist(q):
        q = np.atleast_2d(q)
        return np.minimum.reduce([q[:, 0], q[:, 1], w - 1 - q[:, 0], h - 1 - q[:, 1]]).min()
    return bool(dist(cl.end) < border_px + r_px or dist(cl.points) < 2.5 * r_px)


def _mirror_edge(pts, end, outline, tube_width_px) -> str:
    """Why the mirror view's centreline is not trusted near the mirror's outline ('' if it is):
    a point outside it (the reflection crosses the edge) or the end within a tube width of it."""
    import cv2

    poly = np.asarray(outline, np.float32).reshape(-1, 1, 2)
    d_pts = np.array([cv2.pointPolygonTest(poly, (float(x), float(y)), True) for x, y in pts])
    if (d_pts < 0).any():
        return "crosses the mirror's outline"
    d_end = cv2.pointPolygonTest(poly, (float(end[0]), float(end[1])), True)
    if d_end < tube_width_px:
        return f"ends {max(d_end, 0):.1f} px from the mirror's outline (< a tube width, {tube_width_px:.1f} px)"
    return ""


def reconstruct_frame(img: np.ndarray, rig: Rig, p: FrameParams, background: np.ndarray | None = None) -> FrameResult:
    """Reconstruct one frame (see module doc). ``img``: 8-bit grayscale of the rig's size;
    ``background``: optionally a catheter-free image of the same scene, subtracted first (the
    tube stays dark on a flat background; static clutter cancels)."""
    t0 = time.perf_counter()
    cam = rig.camera
    if background is not None:
        bg = np.asarray(background, np.float32)
        img = np.clip(img.astype(np.float32) - bg + float(np.median(bg)), 0, 255)

    def fail(msg, **kw):
        return FrameResult(msg, time_s=time.perf_counter() - t0, **kw)

    seed_c = rig.to_cam(np.array([0.0, 0.0, p.radius_mm]))
    seeds = (rig.project_direct(seed_c[None])[0], rig.project_mirror(seed_c[None])[0])
    ahead_c = rig.to_cam(np.array([0.0, 0.0, p.radius_mm + 5.0]))  # the clamp direction, projected
    dirs = (rig.project_direct(ahead_c[None])[0] - seeds[0], rig.project_mirror(ahead_c[None])[0] - seeds[1])
    views = rig.views()
    r_px = tuple(_r_px(v, cam.f_px, np.zeros(3), p.radius_mm) for v in views)
    names = ("direct", "mirror")
    cls = []
    for v in range(2):
        try:
            cls.append(CL.extract(img, seeds[v], dirs[v], r_px[v], p.step_px))
        except CL.CenterlineError as e:
            return fail(f"{names[v]} view: {e}")
    gap = _min_distance(np.vstack([cls[0].coarse, cls[0].points]), np.vstack([cls[1].coarse, cls[1].points]))
    if gap < 1.25 * (r_px[0] + r_px[1]):
        return fail(f"direct and mirror images of the catheter touch (centrelines {gap:.1f} px apart: ambiguous correspondence)",
                    centerlines=tuple(cls))
    h, w = img.shape[:2]
    for v in range(2):
        if _at_border(cls[v], w, h, p.border_px, r_px[v]):
            return fail(f"catheter cut off at the image border in the {names[v]} view", centerlines=tuple(cls))
    outline = rig.mirror_outline_ideal()
    if outline is not None:
        why = _mirror_edge(cam.undistort(cls[1].points), cam.undistort(cls[1].end[None])[0], outline, 2 * r_px[1])
        if why:
            return fail(f"the catheter's reflection {why} (cut off by the mirror's edge)", centerlines=tuple(cls))
    pts = [cam.undistort(c.points) for c in cls]
    ends = [cam.undistort(c.end[None])[0] for c in cls]
    nrms = []
    for q in pts:
        t = G.unit(np.gradient(q, axis=0))
        nrms.append(np.stack([-t[:, 1], t[:, 0]], axis=1))
    lines = None if rig.wall is None else ST.epipolar_lines(views, pts[0], np.zeros(3))
    i, pm = ST.match_epipolar(pts[0], pts[1], rig.epipole, p.min_sin, lines)
    if i.size < p.min_matches:
        return fail(f"too few epipolar matches ({i.size} < {p.min_matches})", centerlines=tuple(cls))
    X = ST.triangulate(views, pts[0][i], pm)
    ok = X[:, 2] > 0
    X = X[ok]
    if len(X) < p.min_matches:
        return fail("triangulated points lie above the base mount", centerlines=tuple(cls))
    fit = ST.fit_curve(views, pts, nrms, ends, np.array([0.0, 0.0, 1.0]), X, p.radius_mm, cam.f_px,
                       p.n_ctrl, p.smooth, iterations=p.iterations, cap_mm=p.tip_cap_mm)
    tip = ST.tip_arcs(fit, views, pts, ends, p.radius_mm, cam.f_px, p.tip_cap_mm)
    length, tip_flag = _tip_length(tip, p)
    Xs, T, _ = ST.arc_length_samples(fit, p.n_samples, length)
    Rk = ST.bishop_frames(T)
    res = FrameResult("", Xs, Rk, length, fit.rms_px, fit.max_px, fit.end_residual_px, int(len(X)),
                      time.perf_counter() - t0, tuple(cls), tip)
    if max(fit.rms_px) > p.max_rms_px:
        res.flag = f"poor fit: centreline residual RMS {max(fit.rms_px):.2f} px > {p.max_rms_px} px"
    elif tip_flag:
        res.flag = tip_flag
    elif max(fit.end_residual_px) > p.max_end_px:
        res.flag = f"tip not consistent between the views ({max(fit.end_residual_px):.1f} px from the observed end)"
    elif abs(length - p.length_mm) > p.length_tol_mm:
        res.flag = f"fitted length {length:.1f} mm differs from the catheter's {p.length_mm:.1f} mm (end lost or cut off)"
    return res


def _tip_length(tip: ST.TipEstimate, p: FrameParams) -> tuple[float, str]:
    """The catheter's length from the views that see their tip (weights gain²), and a flag when
    two such views disagree by more than ``max_tip_disagreement_mm`` or none sees it."""
    g = np.array(tip.gain)
    a = np.array(tip.arc_mm)
    ok = g >= p.min_tip_gain
    if not ok.any():
        return float(a @ g ** 2 / max(g @ g, 1e-12)), "tip end not observable: it points along the viewing rays of both views"
    length = float(a[ok] @ g[ok] ** 2 / (g[ok] @ g[ok]))
    if ok.all() and abs(a[0] - a[1]) > p.max_tip_disagreement_mm:
        return length, (f"tip end disagrees between the views by {abs(a[0] - a[1]):.2f} mm along the catheter "
                        f"(> {p.max_tip_disagreement_mm} mm): the direct view ends at {a[0]:.2f} mm, the mirror view at "
                        f"{a[1]:.2f} mm (one end is occluded, cut off or merged with something dark)")
    return length, ""
