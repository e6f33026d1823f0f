"""One catadioptric frame → one 3D centreline (catheter frame), or a flagged failure.

Composes :mod:`.centerline` (segmentation of the whole image, seeded at the base mount's
projections, sub-pixel centrelines) and :mod:`.stereo` (epipolar matching, triangulation,
curve fit, arc-length resampling and Bishop frames). Every failure returns a reason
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
    threshold_dn: float = 15.0
    scale: int = 4
    seed_radius_mm: float = 4.0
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


def _r_px(rig: Rig, X_cam, radius_mm):
    return rig.camera.f_px * radius_mm / float(X_cam[2])


def reconstruct_frame(img: np.ndarray, rig: Rig, p: FrameParams) -> FrameResult:
    """Reconstruct one frame (see module doc). ``img``: 8-bit grayscale of the rig's size."""
    t0 = time.perf_counter()
    cam = rig.camera

    def fail(msg, **kw):
        return FrameResult(msg, time_s=time.perf_counter() - t0, **kw)

    seed_c = rig.to_cam(np.array([0.0, 0.0, p.radius_mm]))
    base_c = rig.to_cam(np.zeros(3))
    seeds = (cam.project(seed_c[None])[0], rig.project_mirror(seed_c[None])[0])
    r_px = (_r_px(rig, base_c, p.radius_mm), _r_px(rig, rig.mirror.reflect(base_c), p.radius_mm))
    seg = CL.segment(img, 2 * r_px[0], p.threshold_dn, p.scale)
    names = ("direct", "mirror")
    labels = []
    for v in range(2):
        lab = CL.component_at(seg, seeds[v], p.seed_radius_mm * cam.f_px / base_c[2])
        if lab == 0:
            return fail(f"catheter not found at the base in the {names[v]} view")
        labels.append(lab)
    if labels[0] == labels[1]:
        return fail("direct and mirror images of the catheter touch (ambiguous correspondence)")
    cls = []
    h, w = img.shape[:2]
    for v in range(2):
        try:
            cl = CL.extract(img, seg, labels[v], seeds[v], r_px[v], p.step_px)
        except CL.CenterlineError as e:
            return fail(f"{names[v]} view: {e}")
        ys, xs = np.nonzero(seg.labels == labels[v])
        if (xs.min() == 0 or ys.min() == 0 or xs.max() == seg.labels.shape[1] - 1 or ys.max() == seg.labels.shape[0] - 1
                or cl.end[0] < p.border_px or cl.end[1] < p.border_px or cl.end[0] > w - 1 - p.border_px
                or cl.end[1] > h - 1 - p.border_px):
            return fail(f"catheter cut off at the image border in the {names[v]} view")
        cls.append(cl)
    pts = [cam.undistort(c.points) for c in cls]
    ends = [cam.undistort(c.end[None])[0] for c in cls]
    nrms = []
    for q in pts:
        t = G.unit(np.gradient(q, axis=0))
        nrms.append(np.stack([-t[:, 1], t[:, 0]], axis=1))
    i, pm = ST.match_epipolar(pts[0], pts[1], rig.epipole, p.min_sin)
    if i.size < p.min_matches:
        return fail(f"too few epipolar matches ({i.size} < {p.min_matches})", centerlines=tuple(cls))
    Pd, Pm = rig.P_direct_cath(), rig.P_mirror_cath()
    X = G.triangulate_dlt(Pd, Pm, pts[0][i], pm)
    ok = X[:, 2] > 0
    X = X[ok]
    if len(X) < p.min_matches:
        return fail("triangulated points lie above the base mount", centerlines=tuple(cls))
    C = rig.to_cath(np.zeros(3))
    Cv = rig.to_cath(rig.virtual_center())
    fit = ST.fit_curve([Pd, Pm], pts, nrms, ends, np.array([0.0, 0.0, 1.0]), X, p.radius_mm, cam.f_px, [C, Cv],
                       p.n_ctrl, p.smooth, iterations=p.iterations)
    Xs, T, _ = ST.arc_length_samples(fit, p.n_samples)
    Rk = ST.bishop_frames(T)
    res = FrameResult("", Xs, Rk, fit.length_mm, fit.rms_px, fit.max_px, fit.end_residual_px, int(len(X)),
                      time.perf_counter() - t0, tuple(cls))
    if max(fit.rms_px) > p.max_rms_px:
        res.flag = f"poor fit: centreline residual RMS {max(fit.rms_px):.2f} px > {p.max_rms_px} px"
    elif max(fit.end_residual_px) > p.max_end_px:
        res.flag = f"tip not consistent between the views ({max(fit.end_residual_px):.1f} px from the observed end)"
    elif abs(fit.length_mm - p.length_mm) > p.length_tol_mm:
        res.flag = f"fitted length {fit.length_mm:.1f} mm differs from the catheter's {p.length_mm:.1f} mm (end lost or cut off)"
    return res
