"""Mirror-stereo correspondence, triangulation and the smooth 3D curve fit (paper Sec. V-B).

* **Correspondence.** For one mirror F ∝ [e]ₓ with e = K n: the epipolar line of a direct
  point x is the line through x and e. Each direct centreline point is matched to the
  crossing of its epipolar line with the ordered mirror centreline; crossings that graze
  (|sin| of the angle between the line and either curve < ``min_sin``) are dropped, since
  triangulation is ill-conditioned where the curve runs along the epipolar lines; of
  several crossings the one nearest in relative arc length is kept (monotone order).
* **Triangulation**: linear DLT with P = K[I|0] and the improper P_v = K[I − 2nnᵀ | 2dn]; behind
  a tank wall (:mod:`.refraction`) the midpoints of the two refracted rays, matched along each
  direct point's epipolar curve (:func:`epipolar_lines`). The views are objects
  (:class:`~mricath_cli.vision.rig.PinholeView`, :class:`~mricath_cli.vision.rig.RefractedView`):
  the fit below only projects through them and asks for linearised residual rows.
* **Curve fit.** The centreline is a clamped cubic B-spline X(τ) = Σ B_j(τ) C_j in the
  catheter frame with C_0 = 0 (the base mount) and C_1 = α ẑ (the clamp direction). It is
  started from the triangulated points and refined by alternating (i) assignment of every
  2D centreline point to the nearest point of the projected curve and (ii) a linear least-
  squares solve of the point-to-tangent-line distances, which are linear in C once the
  depth is frozen: each 2D point with unit normal m constrains X(τ) to the back-projected
  plane (m_x(p₁ − u p₃) + m_y(p₂ − v p₃))·X̃ = 0, divided by the current depth p₃X̃ to be in
  pixels. Both views enter, so the parts that are degenerate for point matching are still
  fixed. The visible ends give the tip, after removing the flat end disk's apparent
  extension r·|t̂·v̂| along the projected tangent. A small second-difference penalty keeps
  the control polygon regular.
* **Frames**: arc-length resampling, then a minimal-rotation (Bishop) frame propagated from
  the base, where it equals the catheter frame; a centreline cannot observe twist.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _geometry as G


@dataclass
class CurveFit:
    """A fitted 3D centreline (catheter frame)."""

    ctrl: np.ndarray  # (M, 3) control points
    knots: np.ndarray
    length_mm: float
    rms_px: tuple[float, float]  # (direct, mirror) point-to-curve RMS
    max_px: tuple[float, float]
    end_residual_px: tuple[float, float]
    n_matches: int
    iterations: int
    cov_p: np.ndarray | None = None  # (P, P) covariance of the unknowns [α, C_2, …, C_{M−1}] (:func:`_fit_covariance`)
    base_dir: np.ndarray | None = None  # the clamp direction ẑ (C_1 = α ẑ)
    n_points: tuple[int, int] = (0, 0)  # centreline points per view
    inflation: tuple[float, float] = (1.0, 1.0)  # the residuals' correlation inflation per view (:func:`_correlation_inflation`)

    def sample(self, tau) -> np.ndarray:
        return _design(np.asarray(tau, float), self.knots, len(self.ctrl)) @ self.ctrl

    def point_covariance(self, tau) -> np.ndarray:
        """(n, 3, 3) covariance of the curve's points X(τ) from :attr:`cov_p` (C_0 = 0 is exact)."""
        L = _lin_map(_design(np.asarray(tau, float), self.knots, len(self.ctrl)), self.base_dir)
        return (L @ self.cov_p) @ np.swapaxes(L, 1, 2)


def _knots(M, k=3):
    inner = np.linspace(0, 1, M - k + 1)
    return np.concatenate([[0] * k, inner, [1] * k])


def _design(tau, knots, M, k=3):
    """Dense B-spline design matrix (n, M) at ``tau`` clipped to [0, 1] (:func:`._fit_kernel.bspline_design`,
    compiled; equal to scipy's ``BSpline.design_matrix`` to rounding)."""
    from ._fit_kernel import bspline_design

    tau = np.clip(np.ascontiguousarray(tau, dtype=float).ravel(), 0, 1)
    return bspline_design(tau, np.ascontiguousarray(knots, dtype=float), k, M)


_GRID_CACHE: dict = {}


def _grid_design(n, knots, M) -> np.ndarray:
    """:func:`_design` on the fixed grid linspace(0, 1, n), cached (the fit and its checks sample it every iteration).
    Read-only: callers must not modify it."""
    key = (n, M, np.asarray(knots, float).tobytes())
    B = _GRID_CACHE.get(key)
    if B is None:
        if len(_GRID_CACHE) > 32:
            _GRID_CACHE.clear()
        B = _design(np.linspace(0, 1, n), knots, M)
        B.setflags(write=False)
        _GRID_CACHE[key] = B
    return B


def match_epipolar(xd, xm, e_h, min_sin: float = 0.3, lines=None):
    """Indices and mirror positions of epipolar matches (see module doc). ``xd``, ``xm`` ideal pixels;
    ``lines`` (Nd, 3, a² + b² = 1): each direct point's epipolar line where it is not the line through
    ``e_h`` (behind a tank wall: :func:`epipolar_lines`)."""
    if len(xd) < 2 or len(xm) < 2:
        return np.zeros(0, int), np.zeros((0, 2))
    L = G.line_through(e_h, xd) if lines is None else lines  # (Nd, 3)
    D = L @ G.to_h(xm).T  # signed distances (Nd, Nm)
    cross = (D[:, :-1] * D[:, 1:]) <= 0
    cross &= ~((D[:, :-1] == 0) & (D[:, 1:] == 0))
    i, j = np.nonzero(cross)
    if i.size == 0:
        return np.zeros(0, int), np.zeros((0, 2))
    w = D[i, j] / (D[i, j] - D[i, j + 1])
    pm = xm[j] + w[:, None] * (xm[j + 1] - xm[j])
    # grazing tests
    tm = G.unit(xm[j + 1] - xm[j])
    td = G.unit(np.gradient(xd, axis=0))[i]
    ln = L[i, :2]  # line normal; line direction = (-b, a)
    sin_m = np.abs((tm * ln).sum(1))
    sin_d = np.abs((td * ln).sum(1))
    ok = (sin_m >= min_sin) & (sin_d >= min_sin)
    # keep the crossing nearest in relative arc length for each direct point
    fd = i / max(len(xd) - 1, 1)
    fm = (j + w) / max(len(xm) - 1, 1)
    cost = np.abs(fd - fm) + np.where(ok, 0, 10)
    order = np.lexsort((cost, i))
    first = np.ones(order.size, bool)
    first[1:] = i[order][1:] != i[order][:-1]
    sel = order[first]
    sel = sel[ok[sel]]
    return i[sel], pm[sel]


def epipolar_lines(views, xd, center, half_range_mm: float = 150.0) -> np.ndarray:
    """Each direct pixel's epipolar curve in the mirror view, as the line (N, 3, a² + b² = 1) through
    the mirror projections of two points of its (refracted) ray, ``half_range_mm`` either side of the
    ray's point nearest ``center`` (catheter frame; e.g. the base mount): behind a flat wall the
    curves are not lines through one epipole, but nearly straight over the catheter's extent."""
    o, v = views[0].rays(xd)
    lam = ((center - o) * v).sum(1)
    a = views[1].project(o + (lam - half_range_mm)[:, None] * v)[0]
    b = views[1].project(o + (lam + half_range_mm)[:, None] * v)[0]
    L = np.cross(G.to_h(a), G.to_h(b))
    return L / np.linalg.norm(L[:, :2], axis=1, keepdims=True)


def triangulate(views, xd, xm) -> np.ndarray:
    """3D points (catheter frame) of matched ideal pixels: the linear DLT for pinhole views, else the
    midpoints of the refracted rays' common perpendiculars (exact for matching rays)."""
    if all(hasattr(v, "P") for v in views):
        return G.triangulate_dlt(views[0].P, views[1].P, xd, xm)
    (o1, v1), (o2, v2) = views[0].rays(xd), views[1].rays(xm)
    return G.triangulate_rays(o1, v1, o2, v2)


def _nearest_tau(view, ctrl, knots, pts, n_dense=400):
    tau = np.linspace(0, 1, n_dense)
    Xd = _grid_design(n_dense, knots, len(ctrl)) @ ctrl
    from scipy.spatial import cKDTree

    uv, _ = view.project(Xd)
    dist, k = cKDTree(uv).query(pts)
    # refine on the adjacent segments
    k0 = np.clip(k - 1, 0, n_dense - 2)
    best_t = tau[k].copy()
    best_d = dist ** 2
    for kk in (k0, np.clip(k, 0, n_dense - 2)):
        a, b = uv[kk], uv[kk + 1]
        ab = b - a
        t = np.clip(((pts - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-12), 0, 1)
        dd = ((a + t[:, None] * ab - pts) ** 2).sum(1)
        better = dd < best_d
        best_t = np.where(better, tau[kk] + t * (tau[kk + 1] - tau[kk]), best_t)
        best_d = np.minimum(dd, best_d)
    return best_t, np.sqrt(best_d)


def tip_overhang_mm(radius_mm, cap_mm, cos_view):
    """How far the visible end of the tube reaches past the projected apex, along the projected
    tangent, in mm at the tip's depth (near-orthographic view; ``cos_view`` = |t̂·v̂|, t̂ the tip
    tangent, v̂ the viewing ray).

    The tip is modelled as a cap of length c (semi-axis along t̂) and radius r: an ellipsoid
    half, c = 0 a flat cut, c = r a hemisphere. Its silhouette's support along the projected
    tangent u is √(r²(t̂·v̂)² + c²(t̂·u)²) from the cap's base, and the apex projects
    c (t̂·u) past the base, with t̂·u = √(1 − (t̂·v̂)²). A flat cut gives r |t̂·v̂| (the end
    disk's ellipse); a hemisphere r (1 − √(1 − (t̂·v̂)²)).
    """
    if cap_mm == 0:
        return radius_mm * cos_view
    sin_view = np.sqrt(max(1.0 - cos_view ** 2, 0.0))
    return float(np.hypot(radius_mm * cos_view, cap_mm * sin_view) - cap_mm * sin_view)


def _end_target(view, C, end, radius_mm, f_px, cap_mm=0.0):
    """Where the tip's apex (the curve's end) should project, given the observed visible end:
    the visible end reaches :func:`tip_overhang_mm` beyond it along the projected tangent."""
    Xtip, ttip = C[-1], G.unit(C[-1] - C[-2])
    uv_tip, wt = view.project(Xtip[None])
    uv_ahead, _ = view.project((Xtip + ttip)[None])
    u2 = G.unit(uv_ahead[0] - uv_tip[0])
    cosv = abs(float(ttip @ view.view_dirs(Xtip[None])[0]))
    if cap_mm == 0:  # (kept in this form: bit-identical to the flat-cut model before the cap was added)
        r_px = f_px * radius_mm / abs(wt[0])
        return end - r_px * cosv * u2, float(wt[0])
    return end - f_px / abs(wt[0]) * tip_overhang_mm(radius_mm, cap_mm, cosv) * u2, float(wt[0])


def _end_dir(view, C) -> np.ndarray:
    """The unit projected tangent (2,) at the curve's end ``C[-1]`` in ``view``."""
    Xtip, ttip = C[-1], G.unit(C[-1] - C[-2])
    uv = view.project(np.stack([Xtip, Xtip + ttip]))[0]
    return G.unit(uv[1] - uv[0])


def _lin_map(Bmat, z):
    """(n, 3, P): X(τ) = A p for p = [α, C_2, …, C_{M−1}] (C_0 = 0, C_1 = α ẑ)."""
    M = Bmat.shape[1]
    A = np.empty((Bmat.shape[0], 3, 1 + 3 * (M - 2)))
    A[:, :, 0] = Bmat[:, 1:2] * z[None]
    A[:, :, 1:] = np.einsum("nj,cd->ncjd", Bmat[:, 2:], np.eye(3)).reshape(Bmat.shape[0], 3, -1)
    return A


def _row_map(g3, Bmat, z) -> np.ndarray:
    """(n, P) rows g3ᵀ X(τ) in the unknowns p = [α, C_2, …, C_{M−1}]: ``np.einsum("nc,ncp->np", g3, _lin_map(Bmat, z))``
    without the (n, 3, P) map (the fit builds these rows every iteration)."""
    n = Bmat.shape[0]
    A = np.empty((n, 1 + 3 * (Bmat.shape[1] - 2)))
    A[:, 0] = (g3 @ z) * Bmat[:, 1]
    A[:, 1:] = (Bmat[:, 2:, None] * g3[:, None, :]).reshape(n, -1)
    return A


def _correlation_inflation(r) -> float:
    """1 + 2 Σ ρ_k of residuals ``r`` ordered along the curve (ρ_k their lag-k autocorrelation, summed while
    ρ_k > 0.05): how many times fewer independent errors there are than points (≥ 1)."""
    r = np.asarray(r, float) - np.mean(r)
    v = float(r @ r)
    if len(r) < 4 or v <= 0:
        return 1.0
    tau = 1.0
    for k in range(1, len(r) // 2):
        rho = float(r[:-k] @ r[k:]) / v
        if rho <= 0.05:
            break
        tau += 2 * rho
    return tau


def _fit_covariance(blocks, H) -> np.ndarray:
    """Covariance of the regularised least-squares unknowns p = H⁻¹ Aᵀ b (H = AᵀA + λ²SᵀS): the sandwich
    H⁻¹ (Σ_v s_v² τ_v A_vᵀA_v) H⁻¹ over the views v, s_v² the mean squared residual of view v and τ_v
    its correlation inflation (:func:`_correlation_inflation`; neighbouring centreline points share
    misfit). ``blocks``: [(A_v, r_v)] of each view's rows and their residuals, in curve order (its point rows,
    then its end rows, weighted like the point rows' noise)."""
    Hi = np.linalg.pinv(H)
    meat = sum(float(np.mean(r ** 2)) * _correlation_inflation(r) * (A.T @ A) for A, r in blocks)
    C = Hi @ meat @ Hi
    return 0.5 * (C + C.T)


def _least_squares(A, b) -> np.ndarray:
    """min ‖A p − b‖₂ by the normal equations (5× faster than an SVD for these tall, smoothed
    systems, whose condition number is ~10²), falling back to the SVD solution when AᵀA is
    ill-conditioned (cond > 1e8, where squaring it would cost digits)."""
    N = A.T @ A
    ev = np.linalg.eigvalsh(N)  # N is symmetric PSD: its 2-norm condition number is max |λ| / min |λ|
    if abs(ev[-1]) < 1e8 * max(abs(ev[0]), 1e-300):
        return np.linalg.solve(N, A.T @ b)
    return np.linalg.lstsq(A, b, rcond=None)[0]


def fit_curve(views, pts_views, nrm_views, ends, base_dir, X_init, radius_mm, f_px,
              n_ctrl: int = 14, smooth: float = 0.02, end_weight: float = 3.0, iterations: int = 8,
              cap_mm: float = 0.0, end_along: bool = False) -> CurveFit:
    """Fit the clamped B-spline to both views (module doc). All geometry in the catheter frame.

    ``end_along``: each view's end constrains the tip only along the projected tangent there (one row, not two: an
    end found along a predicted path, whose position across the path is the path's, not a measurement).

    ``views``: the (direct, mirror) views (:meth:`~mricath_cli.vision.rig.Rig.views`: catheter frame →
    ideal pixels, pinhole or refracted through a tank wall); ``pts_views``/``nrm_views``: 2D
    centreline points and unit normals; ``ends``: observed visible ends (2,) per view;
    ``X_init``: (K, 3) initial 3D points (triangulated), ordered from the base.
    """
    M = n_ctrl
    knots = _knots(M)
    z = G.unit(base_dir)
    # --- initial fit to the triangulated points (positions, chord-length parameter)
    pts3 = np.vstack([np.zeros(3), X_init])
    ch = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(pts3, axis=0), axis=1))])
    tau0 = ch / ch[-1]
    Bm = _design(tau0, knots, M)
    # unknowns: alpha, C_2..C_{M-1}

    def lin_map(Bmat):
        return _lin_map(Bmat, z)

    def smooth_rows():
        rows = []
        for j in range(1, M - 1):
            for c in range(3):
                r = np.zeros(1 + 3 * (M - 2))
                for jj, cf in ((j - 1, 1.0), (j, -2.0), (j + 1, 1.0)):
                    if jj == 1:
                        r[0] += cf * z[c]
                    elif jj >= 2:
                        r[1 + 3 * (jj - 2) + c] += cf
                rows.append(r)
        return np.array(rows)

    S = smooth_rows()
    A0 = lin_map(Bm).reshape(-1, 1 + 3 * (M - 2))
    p = _least_squares(np.vstack([A0, 0.1 * S]), np.concatenate([pts3.ravel(), np.zeros(len(S))]))

    def ctrl_of(p):
        C = np.zeros((M, 3))
        C[1] = p[0] * z
        C[2:] = p[1:].reshape(M - 2, 3)
        return C

    C = ctrl_of(p)
    scale = None
    for it in range(iterations):
        rows, rhs, blocks = [], [], []
        for view, pts, nrm, end in zip(views, pts_views, nrm_views, ends):
            tau, _ = _nearest_tau(view, C, knots, pts)
            Bv = _design(tau, knots, M)
            X = Bv @ C
            g = view.rows(X, pts, nrm)  # (N, 4): the linearised point-to-tangent-line distances, px
            A = _row_map(g[:, :3], Bv, z)
            rows.append(A)
            rhs.append(-g[:, 3])
            blocks.append((A, -g[:, 3]))
            if end is None:  # this view's end is not known (ambiguous in a fold-over): no end rows
                continue
            # end constraint with the end-disk correction
            e, _ = _end_target(view, C, end, radius_mm, f_px, cap_mm)
            B1 = _design(np.array([1.0]), knots, M)
            dirs = np.eye(2) if not end_along else _end_dir(view, C)[None]
            for m in dirs:
                gk = view.rows(C[-1:], e[None], m[None])[0]
                rows.append(end_weight * _row_map(gk[None, :3], B1, z))
                rhs.append(np.array([-end_weight * gk[3]]))
            nd = len(dirs)
            blocks[-1] = (np.vstack([blocks[-1][0]] + rows[-nd:]), np.concatenate([blocks[-1][1]] + rhs[-nd:]))
        A = np.vstack(rows)
        b = np.concatenate(rhs)
        if scale is None:
            scale = np.sqrt(len(b))
        Afull = np.vstack([A, smooth * scale * S])
        p = _least_squares(Afull, np.concatenate([b, np.zeros(len(S))]))
        Cn = ctrl_of(p)
        delta = np.abs(Cn - C).max()
        C = Cn
        if delta < 1e-4:
            break
    # residuals
    rms, mx, endr = [], [], []
    Xtip = C[-1]
    for view, pts, end in zip(views, pts_views, ends):
        _, d = _nearest_tau(view, C, knots, pts)
        rms.append(float(np.sqrt(np.mean(d ** 2))))
        mx.append(float(d.max()))
        if end is None:
            endr.append(float("nan"))
            continue
        e, _ = _end_target(view, C, end, radius_mm, f_px, cap_mm)
        endr.append(float(np.linalg.norm(view.project(Xtip[None])[0][0] - e)))
    tau = np.linspace(0, 1, 2001)
    Xd = _design(tau, knots, M) @ C
    L = float(np.linalg.norm(np.diff(Xd, axis=0), axis=1).sum())
    res_v = [Ab @ p - bb for Ab, bb in blocks]  # each view's point rows, then its two end rows (if it has an end)
    cov = _fit_covariance([(Ab, r) for (Ab, _), r in zip(blocks, res_v)], Afull.T @ Afull)
    return CurveFit(C, knots, L, tuple(rms), tuple(mx), tuple(endr), len(X_init), it + 1, cov, z,
                    tuple(len(q) for q in pts_views),
                    tuple(_correlation_inflation(r if e is None else r[:-(1 if end_along else 2)]) for r, e in zip(res_v, ends)))


def _extended(fit: CurveFit, extend_mm: float, n: int = 2001, step_mm: float = 0.05, tau_cut: float = 1.0):
    """Dense samples of the fitted curve up to ``tau_cut``, continued straight along its tangent there
    for ``extend_mm``: (X, s, n_curve)."""
    X = fit.sample(np.linspace(0, tau_cut, n))
    s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(X, axis=0), axis=1))])
    if extend_mm <= 0:
        return X, s, n
    t_end = G.unit(fit.ctrl[-1] - fit.ctrl[-2]) if tau_cut >= 1.0 else G.unit(X[-1] - X[-2])
    dl = np.arange(1, int(np.ceil(extend_mm / step_mm)) + 1) * step_mm
    return np.vstack([X, X[-1] + dl[:, None] * t_end]), np.concatenate([s, s[-1] + dl]), n


@dataclass
class TipEstimate:
    """Where each view puts the tip along the fitted curve (module doc of :func:`tip_arcs`)."""

    arc_mm: tuple[float, float]  # arc length from the base of each view's tip, mm
    gain: tuple[float, float]  # |d(projection)/ds| at the tip over f/Z: sin of the tangent–ray angle
    lateral_px: tuple[float, float]  # distance of each view's tip target from the projected curve


def tip_arcs(fit: CurveFit, views, pts_views, ends, radius_mm, f_px, cap_mm=0.0,
             extend_mm=10.0) -> TipEstimate:
    """The tip seen by each view, as an arc length along the fitted 3D curve.

    The curve is kept up to the last centreline point seen in both views (``pts_views``: where
    the data end; beyond, the fit only follows the end points themselves) and continued straight
    along its tangent there. Each view's visible end, corrected by the tip model
    (:func:`tip_overhang_mm`), is moved onto that curve's projection; the arc length of that
    point is where this view alone puts the tip. The two views are independent measurements of
    the same number: their difference is the end-point consistency check (a wrong end along the
    epipolar line, which the fit would follow, shows here), and ``gain`` (the projected tangent's
    length per mm, over f/Z) says how well each view sees it — a tip pointing along a viewing ray
    (gain → 0) cannot fix its own end.
    """
    tau_cut = min(float(_nearest_tau(view, fit.ctrl, fit.knots, pts[-1:])[0][0])
                  for view, pts, end in zip(views, pts_views, ends) if end is not None)  # (a view without an end: not its support)
    X, s, _ = _extended(fit, extend_mm + fit.length_mm * (1 - tau_cut), tau_cut=max(tau_cut, 0.5))
    arcs, gains, lats = [], [], []
    for view, end in zip(views, ends):
        if end is None:  # a view without an end (ambiguous): it does not see the tip
            arcs.append(float("nan"))
            gains.append(0.0)
            lats.append(float("nan"))
            continue
        e, w = _end_target(view, fit.ctrl, end, radius_mm, f_px, cap_mm)
        uv, _ = view.project(X)
        a, b = uv[:-1], uv[1:]
        ab = b - a
        t = np.clip(((e - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-18), 0, 1)
        d2 = ((a + t[:, None] * ab - e) ** 2).sum(1)
        k = int(np.argmin(d2))
        arcs.append(float(s[k] + t[k] * (s[k + 1] - s[k])))
        lats.append(float(np.sqrt(d2[k])))
        ds = max(s[k + 1] - s[k], 1e-12)
        gains.append(float(np.linalg.norm(ab[k]) / ds / (f_px / abs(w))))
    return TipEstimate(tuple(arcs), tuple(gains), tuple(lats))


def arc_length_samples(fit: CurveFit, n: int, length_mm: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions and unit tangents at n equal fractions of the fitted length (or of ``length_mm``:
    the curve trimmed, or continued straight past its end), and the arc lengths."""
    if length_mm is not None and length_mm > fit.length_mm:
        X, s, _ = _extended(fit, length_mm - fit.length_mm + 0.1, n=4001)
        sq = np.linspace(0, length_mm, n)
        Xq = np.stack([np.interp(sq, s, X[:, k]) for k in range(3)], axis=1)
        T = G.unit(np.gradient(Xq, sq, axis=0))
        tau = np.interp(np.minimum(sq, s[4000]), s[:4001], np.linspace(0, 1, 4001))
        inside = sq <= s[4000]
        h = 1e-4
        T[inside] = G.unit(fit.sample(np.clip(tau[inside] + h, 0, 1)) - fit.sample(np.clip(tau[inside] - h, 0, 1)))
        return Xq, T, sq
    tau = np.linspace(0, 1, 4001)
    X = fit.sample(tau)
    s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(X, axis=0), axis=1))])
    sq = np.linspace(0, s[-1] if length_mm is None else length_mm, n)
    tq = np.interp(sq, s, tau)
    Xq = fit.sample(tq)
    h = 1e-4
    T = G.unit(fit.sample(np.clip(tq + h, 0, 1)) - fit.sample(np.clip(tq - h, 0, 1)))
    return Xq, T, sq


def bishop_frames(T: np.ndarray, R0: np.ndarray | None = None) -> np.ndarray:
    """Minimal-rotation frames (S, 3, 3) along unit tangents T (S, 3): body z = tangent,
    each frame the previous one rotated by the smallest rotation taking t_k to t_{k+1};
    the first is ``R0`` (default: the rotation taking ẑ to t_0 minimally, i.e. the catheter frame)."""
    S = len(T)
    R = np.empty((S, 3, 3))
    z = np.array([[0.0, 0.0, 1.0]])
    R[0] = _min_rots(z, T[:1])[0] if R0 is None else R0
    steps = _min_rots(T[:-1], T[1:])  # all the step rotations at once, then their running product
    for k in range(1, S):
        R[k] = steps[k - 1] @ R[k - 1]
    return R


def _min_rots(a, b) -> np.ndarray:
    """The smallest rotations (K, 3, 3) taking unit vectors a (K, 3) to b (K, 3): about a × b, by
    the angle between them (identity where they are parallel)."""
    from ..physics._so3 import cross

    v = cross(a, b)
    c = (a * b).sum(-1)
    s = np.linalg.norm(v, axis=-1)
    par = s < 1e-15
    ang = np.arctan2(s, c)
    rv = v / np.where(par, 1.0, s)[:, None] * ang[:, None]
    out = G.rotvec_to_matrix(rv)
    out[par] = np.eye(3)
    return out
