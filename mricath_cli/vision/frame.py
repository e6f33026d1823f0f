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
    max_rms_px: float = 3.0  # hard cap; the χ² limit (residual_floor_px, residual_alpha) decides first
    max_end_px: float = 6.0
    length_tol_mm: float = 0.35  # 0.7 × the tip target: the length's error is a lower bound of the tip's
    min_matches: int = 10
    border_px: float = 3.0
    tip_cap_mm: float = 0.0  # tip model: 0 a flat cut, the radius a hemisphere, else the cap's length
    max_tip_disagreement_mm: float = 0.5  # the two views' tips along the curve may differ by this (the tip target)
    min_tip_gain: float = 0.35  # a view sees its tip's position when sin(tangent, viewing ray) ≥ this
    residual_floor_px: float = 0.7  # model floor of the centreline residual (:func:`residual_limit_px`)
    residual_alpha: float = 1e-3  # false-flag probability per view of the χ² residual test
    min_coverage: float = 0.8  # fraction of the curve's length with image support, per view
    max_end_width_ratio: float = 1.12  # the band near the tip at most this × the tube's width (else: a bulb)
    tip_bend: bool = False  # find each view's end on the bend continued past the last centre (centerline._end_path)
    max_silhouette_px: float = 1.0  # a fold-over carried by the other view: its outline in the folded view within this (RMS)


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
    noise_dn: float = float("nan")  # the image's noise (:func:`image_noise_dn`)
    sigma_c_px: tuple[float, float] = (float("nan"), float("nan"))  # each view's centreline noise (its point scatter)
    rms_limit_px: tuple[float, float] = (float("nan"), float("nan"))  # each view's χ² residual limit
    coverage: tuple[float, float] = (float("nan"), float("nan"))  # fraction of the curve's length with support, per view
    protrusion_mm: float = 0.0  # a thinner object past the tube's end (guide wire), projected length, mm (0: none)
    centerlines: tuple = field(default=(None, None))
    tip: ST.TipEstimate | None = None
    position_cov_mm2: np.ndarray | None = None  # (n, 3, 3) per-point covariance (:func:`position_covariance`)
    folded: tuple = ()  # the views (0 direct, 1 mirror) in which the fitted curve's projection folds over itself
    rescued: int = -1  # the view followed along the other view's curve (:func:`_rescue`), -1: none
    silhouette_px: tuple = (float("nan"), float("nan"))  # RMS outline error in each view's fold-over (:func:`silhouette_error_px`)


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


def reconstruct_frame(img: np.ndarray, rig: Rig, p: FrameParams, background: np.ndarray | None = None,
                      rig_cov=None) -> FrameResult:
    """Reconstruct one frame (see module doc). ``img``: 8-bit grayscale of the rig's size;
    ``background``: optionally a catheter-free image of the same scene, subtracted first (the
    tube stays dark on a flat background; static clutter cancels); ``rig_cov``: the calibration's
    :class:`~mricath_cli.vision.rigcov.RigCovariance`, propagated into the points' covariance (None:
    an exact rig, no such term)."""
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
            cls.append(CL.extract(img, seeds[v], dirs[v], r_px[v], p.step_px, p.tip_bend))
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
    use = [_unambiguous(q, r) for q, r in zip(pts, r_px)]
    for v in range(2):
        if not use[v].all():  # the tracked centreline comes back onto the tube: its folded stretch and end are ambiguous
            ends[v] = None
    if ends[0] is None and ends[1] is None:
        return fail(_fold_reason((0, 1), "its centreline"), centerlines=tuple(cls))
    lines = None if rig.wall is None else ST.epipolar_lines(views, pts[0], np.zeros(3))
    i, pm = ST.match_epipolar(pts[0][use[0]], pts[1][use[1]], rig.epipole, p.min_sin, lines if lines is None else lines[use[0]])
    if i.size < p.min_matches:
        return fail(f"too few epipolar matches ({i.size} < {p.min_matches})", centerlines=tuple(cls))
    X = ST.triangulate(views, pts[0][use[0]][i], pm)
    X = X[X[:, 2] > 0]
    if len(X) < p.min_matches:
        return fail("triangulated points lie above the base mount", centerlines=tuple(cls))
    data = _ViewData(pts, use, ends)
    fit = _fit(views, data, X, p, cam.f_px)
    res = _evaluate(img, fit, views, data, cls, r_px, p, cam.f_px, rig_cov, rig, t0)
    if res.flag and _rescuable(res.flag):
        alt = _rescue(img.astype(np.float32), fit, views, cam, data, cls, r_px, p, _failing(res, data, p))
        if alt is not None:
            res2 = _evaluate(img, alt[0], views, alt[1], alt[2], r_px, p, cam.f_px, rig_cov, rig, t0)
            res2.rescued = alt[3]
            if not res2.flag or _rank(res2.flag) > _rank(res.flag):
                res = res2
    res.time_s = time.perf_counter() - t0
    return res


@dataclass
class _ViewData:
    """Each view's centreline points (ideal px, ordered), which of them the fit uses (the unambiguous ones), and its
    visible end (None: ambiguous, e.g. inside a fold-over)."""

    pts: list
    use: list
    ends: list
    extra: list = field(default_factory=lambda: [None, None])  # per view (points, normals) of its outline in a fold-over

    def fit_points(self):
        return [q[u] for q, u in zip(self.pts, self.use)]

    def copy(self) -> "_ViewData":
        return _ViewData(list(self.pts), list(self.use), list(self.ends), list(self.extra))


def _unambiguous(q, r_px: float) -> np.ndarray:
    """The points of an ordered centreline outside its fold-over (:func:`fold_mask`, widened by a tube radius
    along the curve on both sides): where the tube crosses or runs along itself its edges belong to either branch."""
    return ~_widened(q, fold_mask(q, r_px), r_px)


def _widened(q, mask, r_px: float) -> np.ndarray:
    """``mask`` of an ordered curve ``q`` widened to every point within ``r_px`` of a masked one along the curve (the
    fold mask marks the decimated points of its pairs)."""
    if not mask.any():
        return mask
    s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))])
    return np.abs(s[:, None] - s[mask][None]).min(1) <= r_px


def _normals_of(q):
    t = G.unit(np.gradient(q, axis=0))
    return np.stack([-t[:, 1], t[:, 0]], axis=1)


def _fit(views, data: _ViewData, X_init, p: FrameParams, f_px, end_along: bool = False):
    pts = data.fit_points()
    nrm = [_normals_of(q) for q in pts]
    for v, e in enumerate(data.extra):
        if e is not None:
            pts[v], nrm[v] = np.vstack([pts[v], e[0]]), np.vstack([nrm[v], e[1]])
    return ST.fit_curve(views, pts, nrm, data.ends, np.array([0.0, 0.0, 1.0]), X_init, p.radius_mm,
                        f_px, p.n_ctrl, p.smooth, iterations=p.iterations, cap_mm=p.tip_cap_mm, end_along=end_along)


def _evaluate(img, fit, views, data: _ViewData, cls, r_px, p: FrameParams, f_px, rig_cov, rig, t0) -> FrameResult:
    """The frame's result from a fit: the tip and length, resampled points and frames, covariance and every check."""
    pts = data.fit_points()
    tip = ST.tip_arcs(fit, views, pts, data.ends, p.radius_mm, f_px, p.tip_cap_mm)
    length, tip_flag = _tip_length(tip, p)
    if not np.isfinite(length):
        return FrameResult(tip_flag, centerlines=tuple(cls), time_s=time.perf_counter() - t0)
    Xs, T, _ = ST.arc_length_samples(fit, p.n_samples, length)
    Rk = ST.bishop_frames(T)
    cov = position_covariance(fit, tip, length, T, p, views, f_px)
    if rig_cov is not None:
        from .rigcov import position_cov

        cov = cov + position_cov(rig, rig_cov, Xs)
    res = FrameResult("", Xs, Rk, length, fit.rms_px, fit.max_px, fit.end_residual_px, int(fit.n_matches),
                      centerlines=tuple(cls), tip=tip, position_cov_mm2=cov)
    res.noise_dn = image_noise_dn(img)
    res.sigma_c_px = tuple(centreline_noise_px(q) for q in pts)
    res.rms_limit_px = tuple(residual_limit_px(fit, v, res.sigma_c_px[v], p) for v in range(2))
    zones = [fold_zone(fit, views[v], r_px[v]) for v in range(2)]
    res.coverage = coverage_views(fit, views, pts, r_px, p.step_px, zones)
    mm_px = float(views[0].project(fit.ctrl[-1:])[1][0]) / f_px
    res.protrusion_mm = max(c.protrusion_px for c in cls) * mm_px
    res.folded = tuple(v for v in range(2) if zones[v].any())
    res.silhouette_px = tuple(silhouette_error_px(img, fit, views[v], rig.camera, zones[v], r_px[v], pts[v]) if zones[v].any()
                              else float("nan") for v in range(2))
    res.flag = _frame_flag(res, fit, cls, tip_flag, length, p, data, zones)
    return res


_RESCUABLE = ("supports only", "residual RMS", "tip end disagrees", "tip not consistent", "fitted length", "fold-over",
              "tip end not observable")


def _rescuable(flag: str) -> bool:
    return any(w in flag for w in _RESCUABLE)


def _rank(flag: str) -> int:
    """How far a fit got through the checks (:func:`_frame_flag`'s order; a later failure is a better fit)."""
    order = ("supports only", "χ² limit", "poor fit", "fold-over", "tip model", "tip end", "tip not consistent", "fitted length")
    for k, w in enumerate(order):
        if w in flag:
            return k
    return len(order)


def _reach(fit, views, pts) -> list[float]:
    """Each view's reach: the curve parameter τ of its last fitted point (where its support ends)."""
    return [float(ST._nearest_tau(v, fit.ctrl, fit.knots, q[-1:])[0][0]) if len(q) else 0.0 for v, q in zip(views, pts)]


def _to_observed(cam, uv):
    """Ideal pixels → observed (distorted) pixels."""
    if not cam.has_distortion:
        return uv
    return cam.project(np.linalg.solve(cam.K, G.to_h(uv).T).T)


def _failing(res: FrameResult, data: _ViewData, p: FrameParams) -> set:
    """The views that fail their own checks in a fitted frame: too little support, a residual over its χ² limit, a
    tracked centreline folded over (not a fold of a poor fit's projection: no evidence against the view)."""
    return {v for v in range(2) if res.coverage[v] < p.min_coverage or res.rms_px[v] > res.rms_limit_px[v]
            or data.ends[v] is None}


def _rescue(img_f, fit, views, cam, data: _ViewData, cls, r_px, p: FrameParams, failing=frozenset((0, 1))):
    """Carry the curve through where one view lost the tube (a bend tighter in its image than its tracker follows,
    a fold-over; the other view passing its own checks, :func:`_failing`): the view W that reaches less far along the fitted curve is refitted without its end (the other
    view then carries the curve past W's support), the tube is followed in W along that curve's projection
    (:func:`.centerline.track_along`), W's centreline and end are refined again, its fold-over stretch left out,
    and both views are fitted again. Returns (fit, data, centrelines, W) or None."""
    reach = _reach(fit, views, data.fit_points())
    W = int(np.argmin(reach))
    if (reach[1 - W] - reach[W] < 0.02 and data.ends[W] is not None) or (W not in failing and (1 - W) in failing):
        return None  # (W passes its own checks and the view that would carry it does not: the evidence is against that one)
    d1 = data.copy()
    d1.ends[W] = None
    X0 = fit.sample(np.linspace(0, 1, 120))[1:]
    fit1 = _fit(views, d1, X0, p, cam.f_px)
    q = data.fit_points()[W]
    tau0 = float(ST._nearest_tau(views[W], fit1.ctrl, fit1.knots, q[-1:])[0][0]) if len(q) else 0.0
    path = _to_observed(cam, views[W].project(fit1.sample(np.linspace(tau0, 1, 300)))[0])
    img32 = img_f
    new = CL.track_along(img32, path, r_px[W], p.step_px, 8 * r_px[W])
    if len(new) < 2:
        return None
    old = cls[W].coarse
    last_obs = _to_observed(cam, q[-1:])[0] if len(q) else old[0]
    k = int(np.argmin(np.linalg.norm(old - last_obs, axis=1)))
    coarse = np.vstack([old[:k + 1], new])
    try:
        clw = CL.refine(img32, coarse, r_px[W], p.step_px, p.tip_bend)
    except CL.CenterlineError:
        return None
    cls2 = list(cls)
    cls2[W] = clw
    d2 = data.copy()
    d2.pts[W] = cam.undistort(clw.points)
    d2.use[W] = _unambiguous(d2.pts[W], r_px[W])
    # where the curve carried by the other view folds over in W's image, W's points and end are ambiguous
    tz = np.linspace(0, 1, 400)
    zone = fold_zone(fit1, views[W], r_px[W])
    if zone.any():
        from scipy.spatial import cKDTree

        uvz = views[W].project(fit1.sample(tz[zone]))[0]
        d2.use[W] &= cKDTree(uvz).query(d2.pts[W])[0] > r_px[W]
    ahead = bool(zone[tz >= tau0 - 0.02].any())
    d2.ends[W] = cam.undistort(clw.end[None])[0] if d2.use[W].all() and not ahead else None
    if d2.ends[0] is None and d2.ends[1] is None:
        return None
    fit2 = _fit(views, d2, fit1.sample(np.linspace(0, 1, 120))[1:], p, cam.f_px)
    d3, cls3 = _ends_along(img32, fit2, views, cam, d2, cls2, r_px, p)
    if d3.ends[0] is None and d3.ends[1] is None:
        return None
    fit3 = _fit(views, d3, fit2.sample(np.linspace(0, 1, 120))[1:], p, cam.f_px, end_along=True)
    for _ in range(3):  # through W's fold-over: W's outline (both branches' outer edges) joins the other view's points
        zone = fold_zone(fit3, views[W], r_px[W])
        if not zone.any():
            break
        d3.extra[W] = silhouette_points(img_f, fit3, views[W], cam, zone, r_px[W], d3.fit_points()[W])
        fit3 = _fit(views, d3, fit3.sample(np.linspace(0, 1, 120))[1:], p, cam.f_px, end_along=True)
    return fit3, d3, tuple(cls3), W


def _ends_along(img_f, fit, views, cam, data: _ViewData, cls, r_px, p: FrameParams):
    """Both views' centrelines refined again with their ends looked for along the fitted curve's projection past
    the last centre (:func:`.centerline.refine`'s ``guide``): near a tip that bends in the image the chord's
    profile leaves the tube through its side."""
    d = data.copy()
    out = list(cls)
    tau = np.linspace(0, 1, 300)
    for v in range(2):
        if data.ends[v] is None:
            continue
        guide = _to_observed(cam, views[v].project(fit.sample(tau))[0])
        try:
            c = CL.refine(img_f, cls[v].coarse, r_px[v], p.step_px, p.tip_bend, guide=guide)
        except CL.CenterlineError:
            continue
        q = cam.undistort(c.points)
        u = _unambiguous(q, r_px[v])
        out[v], d.pts[v], d.use[v] = c, q, u
        d.ends[v] = cam.undistort(c.end[None])[0] if u.all() else None
    return d, out


def _outline(img, fit, view, cam, zone, r_px: float, pts, n: int = 400):
    """The tube's outline across the fitted curve's projection in a view's fold-over (``zone``: :func:`fold_zone`, ``n``
    samples): at every other sample in it, the dark run that the curve predicts (every point within r of the projected
    curve, both branches) and the run observed in the image (below the level half-way between the tube, sampled at
    the view's points ``pts``, and the background beside it). Returns (sample points (K, 2), profile normals (K, 2),
    edge offsets observed − predicted (K, 2: left, right; NaN where either run misses the sample), observed edges
    (K, 2) along the normals, each edge's bias (2,): the median offset on the view's single-tube stretches)."""
    from scipy.ndimage import gaussian_filter1d
    from scipy.spatial import cKDTree
    import cv2

    img_f = np.asarray(img, np.float32)
    tau = np.linspace(0, 1, n)
    uv = view.project(fit.sample(tau))[0]
    tree = cKDTree(view.project(fit.sample(np.linspace(0, 1, 4 * n)))[0])
    t = G.unit(np.gradient(uv, axis=0))
    nrm = np.stack([-t[:, 1], t[:, 0]], axis=1)
    ts = np.arange(-4 * r_px, 4 * r_px + 1e-9, 0.5)
    c = len(ts) // 2
    q_obs = _to_observed(cam, pts)
    axis = CL._profiles(img_f, q_obs, np.tile([1.0, 0.0], (len(q_obs), 1)), 0.0, 1.0)[1]
    side = CL._profiles(img_f, q_obs, _normals_of(q_obs), 1.8 * r_px, 1.8 * r_px)[1][:, [0, -1]]
    level = 0.5 * (float(np.median(axis)) + float(np.median(side)))

    def runs(idx):
        P = uv[idx, None, :] + ts[None, :, None] * nrm[idx, None, :]
        pred = tree.query(P.reshape(-1, 2))[0].reshape(len(idx), -1) <= r_px
        o = _to_observed(cam, P.reshape(-1, 2)).reshape(len(idx), -1, 2).astype(np.float32)
        obs = gaussian_filter1d(cv2.remap(img_f, o[..., 0], o[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE),
                                1.0, axis=1) < level
        off, edge = np.full((len(idx), 2), np.nan), np.full((len(idx), 2), np.nan)
        for k, (a, b) in enumerate(zip(pred, obs)):
            if a[c] and b[c]:
                ra, rb = _run(a, c), _run(b, c)
                edge[k] = ts[rb[0]], ts[rb[1]]
                off[k] = edge[k] - (ts[ra[0]], ts[ra[1]])
        return off, edge

    sel = np.flatnonzero(zone)[::2]
    single = np.flatnonzero(~zone & (tau > 0.1) & (tau < 0.9))[::8]
    off, edge = runs(sel)
    b = np.nanmedian(runs(single)[0], axis=0) if len(single) else np.zeros(2)
    return uv[sel], nrm[sel], off, edge, np.where(np.isfinite(b), b, 0.0)


def silhouette_error_px(img, fit, view, cam, zone, r_px: float, pts) -> float:
    """RMS error (px) of the tube's outline in a view's fold-over (:func:`_outline`: both edges of the dark run, the
    predicted against the observed, each edge's single-tube bias removed; an edge where the curve leaves the dark
    tube altogether counts 4 r). Where the other view carries the curve through the fold, this is the folded view's
    own test of it: a branch displaced along the other view's rays (which that view cannot see) moves the outline."""
    if len(pts) < 5 or not np.any(zone):
        return float("inf")
    _, _, off, _, bias = _outline(img, fit, view, cam, zone, r_px, pts)
    e = off - bias
    e[~np.isfinite(e)] = 4 * r_px
    return float(np.sqrt(np.mean(e ** 2))) if e.size else float("inf")


def silhouette_points(img, fit, view, cam, zone, r_px: float, pts):
    """Centre points of the two outermost branches in a view's fold-over, from its observed outline (:func:`_outline`):
    r inside each observed edge (its single-tube bias removed), with the profile's normal — (points (K, 2), normals
    (K, 2)) for the curve fit, which assigns each to the nearest branch of the projection. Inside the fold the
    centreline is ambiguous; the outline is not."""
    if len(pts) < 5:
        return None
    uv, nrm, off, edge, bias = _outline(img, fit, view, cam, zone, r_px, pts)
    ok = np.isfinite(edge).all(1)
    if not ok.any():
        return None
    left = uv[ok] + (edge[ok, 0] - bias[0] + r_px)[:, None] * nrm[ok]
    right = uv[ok] + (edge[ok, 1] - bias[1] - r_px)[:, None] * nrm[ok]
    return np.vstack([left, right]), np.vstack([nrm[ok], nrm[ok]])


def _run(mask, c):
    """(first, last) index of the run of True in ``mask`` that contains index ``c``."""
    lo = c
    while lo > 0 and mask[lo - 1]:
        lo -= 1
    hi = c
    while hi < len(mask) - 1 and mask[hi + 1]:
        hi += 1
    return lo, hi


def coverage_views(fit, views, pts, r_px, step_px: float, zones, n: int = 200) -> tuple[float, float]:
    """Each view's :func:`coverage`, where a stretch inside the view's fold-over (``zones``: :func:`fold_zone` of
    the fitted curve's projection, ``n`` samples) counts as supported when the other view supports it outside its
    own fold-over: the other view carries the curve through the fold."""
    from scipy.spatial import cKDTree

    tau = np.linspace(0, 1, 200)
    X = fit.sample(tau)
    ds = np.linalg.norm(np.diff(X, axis=0), axis=1)
    Xm = 0.5 * (X[1:] + X[:-1])
    sup, fz = [], []
    for v in range(2):
        uv = views[v].project(Xm)[0]
        sup.append(cKDTree(pts[v]).query(uv)[0] <= 0.5 * r_px[v] + step_px if len(pts[v]) else np.zeros(len(Xm), bool))
        z = np.asarray(zones[v], bool)
        fz.append(np.interp(np.linspace(0, 1, len(Xm)), np.linspace(0, 1, len(z)), z.astype(float)) > 0 if z.any()
                  else np.zeros(len(Xm), bool))
    out = []
    for v in range(2):
        ok = sup[v] | (fz[v] & sup[1 - v] & ~fz[1 - v])
        out.append(float(ds[ok].sum() / max(ds.sum(), 1e-12)))
    return tuple(out)


def fold_mask(uv, r_px: float) -> np.ndarray:
    """Which points of an ordered projected curve ``uv`` (N, 2) lie where the tube overlaps itself in the image
    (a fold-over or a crossing): pairs closer than the tube's width 2r whose path along the curve exceeds their
    distance by more than (π − 2) r. A tube cannot bend tighter than its radius, and a bend of radius r has
    path − chord ≤ (π − 2) r within a chord of 2r; only a curve folded along the viewing rays (or crossing
    itself) comes back closer in the image. Monotone foreshortening (a tip towards the camera) is no fold. The path
    is measured over points at least r/2 apart (dense points' jitter would lengthen it: by ≈ 8σ²/r over 2r)."""
    from scipy.spatial import cKDTree

    from ._fit_kernel import decimate

    uv = np.ascontiguousarray(uv, dtype=float)
    mask = np.zeros(len(uv), bool)
    keep = decimate(uv, 0.5 * r_px)
    q = uv[keep]
    if len(q) < 3:
        return mask
    path = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))])
    ij = cKDTree(q).query_pairs(2.0 * r_px, output_type="ndarray")
    if len(ij) == 0:
        return mask
    i, j = ij.min(1), ij.max(1)
    f = (path[j] - path[i]) - np.linalg.norm(q[i] - q[j], axis=1) > (np.pi - 2.0) * r_px
    mask[keep[i[f]]] = True
    mask[keep[j[f]]] = True
    return mask


def fold_zone(fit, view, r_px: float, n: int = 400) -> np.ndarray:
    """:func:`fold_mask` of the fitted curve's projection in ``view`` (``n`` samples over τ ∈ [0, 1])."""
    uv = view.project(fit.sample(np.linspace(0, 1, n)))[0]
    return _widened(uv, fold_mask(uv, r_px), r_px)


def _fold_reason(views, what: str) -> str:
    names = ("direct", "mirror")
    where = " and ".join(f"the {names[v]} view" for v in views)
    return (f"fold-over in {where}: the tube crosses or runs along itself ({what} comes back within a tube width; "
            "the centreline is ambiguous there)")


def _frame_flag(res: FrameResult, fit, cls, tip_flag: str, length: float, p: FrameParams, data: _ViewData, zones) -> str:
    """The first failed check of a fitted frame ('' when it passes), in order: image support (coverage),
    the χ² residual test, the hard residual cap (a poor fit says so, and whether the fitted curve folds over itself
    in a view), a fold-over of a good fit (:func:`fold_mask`: the view is ambiguous there), the tip model (a bulb),
    the views' tips, the end, the length."""
    names = ("direct", "mirror")
    also = "".join(f"; the fitted curve folds over itself in the {names[v]} view" for v in res.folded)
    for v in range(2):
        if res.coverage[v] < p.min_coverage:
            return (f"poor fit: the {names[v]} view supports only {100 * res.coverage[v]:.0f} % of the catheter's length "
                    f"(< {100 * p.min_coverage:.0f} %): the tube is lost along part of it (too faint, crossed or hidden by "
                    f"another dark object, or bent more tightly in the image than the tracker follows{also})")
    for v in range(2):
        if fit.rms_px[v] > res.rms_limit_px[v]:
            return (f"poor fit: {names[v]} centreline residual RMS {fit.rms_px[v]:.2f} px > its χ² limit {res.rms_limit_px[v]:.2f} px "
                    f"(centreline noise {res.sigma_c_px[v]:.2f} px, floor {p.residual_floor_px} px{also})")
    if max(fit.rms_px) > p.max_rms_px:
        return f"poor fit: centreline residual RMS {max(fit.rms_px):.2f} px > {p.max_rms_px} px"
    for v in res.folded:
        if not res.silhouette_px[v] <= p.max_silhouette_px:
            return (f"poor fit: where the fitted curve's projection folds over itself in the {names[v]} view, it misses that "
                    f"view's outline of the tube by {res.silhouette_px[v]:.2f} px RMS (> {p.max_silhouette_px} px): the curve "
                    "that the other view carries through the fold-over is not the tube there")
    both = np.flatnonzero(zones[0] & zones[1]) if len(res.folded) == 2 else []
    if len(both):  # folded in both views at the same stretch: neither view carries the curve through it
        return _fold_reason((0, 1), "the fitted curve's projection, at the same stretch of the curve in both")
    wr = min(c.end_width_ratio for c in cls) if all(e is not None for e in data.ends) else 0.0  # (a bulb: in both views)
    if wr > p.max_end_width_ratio:
        return (f"tip disagrees with the declared tip model: the tube is {wr:.2f}× its width near the end in both views "
                f"(> {p.max_end_width_ratio}): a bulb")
    if tip_flag:
        return tip_flag
    if np.nanmax(fit.end_residual_px) > p.max_end_px:
        return f"tip not consistent between the views ({np.nanmax(fit.end_residual_px):.1f} px from the observed end)"
    if abs(length - p.length_mm) > p.length_tol_mm:
        return (f"fitted length {length:.2f} mm differs from the catheter's {p.length_mm:.2f} mm by more than the tip target "
                f"{p.length_tol_mm} mm (end lost or cut off, or something past the tip)")
    return ""


def image_noise_dn(img) -> float:
    """The image's noise σ, DN: 1.4826 × MAD of the horizontal neighbouring-pixel differences / √2 (a
    high-pass image; robust to the edges, which are few: the scene is smooth at one pixel after the optics)."""
    img = np.asarray(img)
    if img.dtype == np.uint8:  # integer differences: the same medians exactly, by counting (O(N), no sort)
        d = np.diff(img[::16].astype(np.int16), axis=1).ravel()
        med2 = _median2_int(d + 255)  # 2 × (median + 255)
        return float(1.4826 * 0.5 * _median2_int(np.abs(2 * (d.astype(np.int32) + 255) - med2)) / 2 / np.sqrt(2.0))
    d = np.diff(img[::16].astype(np.float32), axis=1).ravel()  # every 16th row: ample samples
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / np.sqrt(2.0))


def _median2_int(v) -> int:
    """2 × the median of non-negative integers ``v`` (the mean of the two middle order statistics for an even count),
    by counting."""
    c = np.cumsum(np.bincount(v))
    n = int(c[-1])
    lo = int(np.searchsorted(c, (n - 1) // 2, side="right"))
    hi = int(np.searchsorted(c, n // 2, side="right"))
    return lo + hi


def centreline_noise_px(pts) -> float:
    """A view's centreline noise σ_c, px: the scatter of its points' second differences across the curve,
    1.4826 MAD / √6 (independent point errors; the curve itself is straight at the 3 px step)."""
    q = np.asarray(pts, float)
    if len(q) < 5:
        return float("nan")
    t = G.unit(q[2:] - q[:-2])
    d2 = q[:-2] - 2 * q[1:-1] + q[2:]
    lat = -d2[:, 0] * t[:, 1] + d2[:, 1] * t[:, 0]
    return float(1.4826 * np.median(np.abs(lat - np.median(lat))) / np.sqrt(6.0))


def residual_limit_px(fit, v: int, sigma_c: float, p: FrameParams) -> float:
    """The χ² limit of view ``v``'s residual RMS: √((floor² + σ_c²) · χ²_{N_eff}(1 − α) / N_eff), N_eff the
    view's point count over the residuals' correlation inflation (neighbouring points share misfit)."""
    from scipy.stats import chi2

    n_eff = max(fit.n_points[v] / max(fit.inflation[v], 1.0), 2.0)
    s2 = p.residual_floor_px ** 2 + (0.0 if not np.isfinite(sigma_c) else sigma_c ** 2)
    return float(np.sqrt(s2 * chi2.ppf(1 - p.residual_alpha, n_eff) / n_eff))


def coverage(fit, view, pts, r_px: float, step_px: float) -> float:
    """Fraction of the fitted curve's length (catheter frame, 200 samples) whose projection has a centreline
    point of the view within r/2 + the step: the length with image support."""
    from scipy.spatial import cKDTree

    tau = np.linspace(0, 1, 200)
    X = fit.sample(tau)
    ds = np.linalg.norm(np.diff(X, axis=0), axis=1)
    uv = view.project(0.5 * (X[1:] + X[:-1]))[0]
    d = cKDTree(pts).query(uv)[0]
    return float(ds[d <= 0.5 * r_px + step_px].sum() / max(ds.sum(), 1e-12))


def length_sigma_mm(tip: ST.TipEstimate, rms_px, p: FrameParams, views, X_tip, f_px) -> float:
    """1σ of the catheter's length (where the tip lies along the curve): the larger of the views' scatter
    (half their disagreement, when both see the tip) and each view's end noise (its centreline residual,
    in mm at the tip's depth, over its gain sin(t̂, v̂)), combined with the gain² weights of :func:`_tip_length`."""
    g = np.array(tip.gain)
    a = np.array(tip.arc_mm)
    ok = g >= p.min_tip_gain
    if not ok.any():
        ok = np.isfinite(a)  # (a view without an end has none)
    w = np.where(ok, g ** 2, 0.0)
    w = w / max(w.sum(), 1e-12)
    mm_px = np.array([float(v.project(X_tip[None])[1][0]) / f_px for v in views])
    s_end = np.asarray(rms_px, float) * mm_px / np.maximum(g, 0.05)
    s2 = float((w ** 2 * s_end ** 2).sum())
    if ok.all():
        s2 = max(s2, 0.25 * float(a[0] - a[1]) ** 2)
    return float(np.sqrt(s2))


def position_covariance(fit: ST.CurveFit, tip: ST.TipEstimate, length: float, T, p: FrameParams, views, f_px) -> np.ndarray:
    """(n, 3, 3) covariance of the n resampled points: the curve fit's (:meth:`~.stereo.CurveFit.point_covariance`,
    from the reprojection residuals) at each point's place on the curve (the tip's for the straight
    continuation past its end) across the tangent, plus along it the length's 1σ (:func:`length_sigma_mm`)
    scaled by the point's fraction of the length (points sit at equal fractions of it)."""
    n = len(T)
    tau = np.linspace(0, 1, 401)
    X = fit.sample(tau)
    s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(X, axis=0), axis=1))])
    sq = np.linspace(0, length, n)
    tq = np.interp(np.minimum(sq, s[-1]), s, tau)
    C = fit.point_covariance(tq)
    # a point at fixed τ may slide along the curve without changing a residual (only the smoothing holds it):
    # the resampled points sit at arc-length fractions instead, so the along-tangent part is the length's
    Pn = np.eye(3)[None] - np.einsum("ni,nj->nij", T, T)
    C = Pn @ C @ Pn
    sL = length_sigma_mm(tip, fit.rms_px, p, views, X[-1], f_px)
    frac = sq / max(length, 1e-12)
    C = C + (sL * frac)[:, None, None] ** 2 * np.einsum("ni,nj->nij", T, T)
    return 0.5 * (C + np.swapaxes(C, 1, 2))


def _tip_length(tip: ST.TipEstimate, p: FrameParams) -> tuple[float, str]:
    """The catheter's length from the views that see their tip (weights gain²), and a flag when
    two such views disagree by more than ``max_tip_disagreement_mm`` or none sees it."""
    g = np.array(tip.gain)
    a = np.array(tip.arc_mm)
    ok = g >= p.min_tip_gain
    if not ok.any():
        fin = np.isfinite(a)
        why = ("it points along the viewing rays of both views" if fin.all() else
               "the view that has an end sees it along its viewing rays, the other's end is ambiguous (in a fold-over)")
        return (float(a[fin] @ g[fin] ** 2 / max(g[fin] @ g[fin], 1e-12)) if fin.any() else float("nan")), f"tip end not observable: {why}"
    length = float(a[ok] @ g[ok] ** 2 / (g[ok] @ g[ok]))
    if ok.all() and abs(a[0] - a[1]) > p.max_tip_disagreement_mm:
        return length, (f"tip end disagrees between the views by {abs(a[0] - a[1]):.2f} mm along the catheter "
                        f"(> {p.max_tip_disagreement_mm} mm): the direct view ends at {a[0]:.2f} mm, the mirror view at "
                        f"{a[1]:.2f} mm (one end is occluded, cut off, merged with something dark, or lost where the tube bends "
                        "more tightly than the tracker follows)")
    return length, ""
