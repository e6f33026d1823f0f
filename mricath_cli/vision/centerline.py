"""Catheter centrelines in one image (both views at once), tracked from the base.

1. **Seeding**: the base mount's projections in the direct and in the mirror view (known
   from the rig calibration and the registration) and the projected clamp direction start
   one tracker per view — no fixed direct/mirror split and no global threshold.
2. **Tracking** (:func:`track`, width- and shape-aware): step along the tube; on each step the
   profile across the predicted centre must show a dark band of the tube's known pixel width
   (rig + catheter diameter) with the tube's own contrast, else the step coasts on the
   prediction, so clutter touching or crossing the tube neither pulls nor stops it; the tube
   ends after 5 radii without it.
3. **Sub-pixel refinement**: perpendicular intensity profiles at full resolution; the two
   tube edges are the extrema of the profile derivative (parabolic peak interpolation);
   the centre is their midpoint, the width their distance. Two passes.
4. **End point**: an intensity profile along the tangent past the last centre point: the
   first crossing of the level half-way between the tube and the background beside it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _geometry as G


@dataclass
class Centerline2D:
    """An ordered sub-pixel centreline of one view, from the base to the end (observed pixels)."""

    points: np.ndarray  # (N, 2)
    normals: np.ndarray  # (N, 2) unit normals of the 2D curve
    widths_px: np.ndarray  # (N,)
    end: np.ndarray  # (2,) visible end of the tube
    end_tangent: np.ndarray  # (2,) unit tangent at the end
    coarse: np.ndarray  # (M, 2) coarse ordered centreline
    protrusion_px: float = 0.0  # a thinner object (guide wire) seen past the tube's end, px along the tangent (0: none)
    end_width_ratio: float = 1.0  # widest dark band within 1.5 r of the end over the body's median width (a bulb: > 1)


class CenterlineError(Exception):
    """A view whose centreline cannot be extracted (with the reason)."""


def _track_limits(img_f, r_px, step_px, max_len_px):
    h, w = img_f.shape[:2]
    return (max_len_px or 2.0 * (h + w), max(2, int(np.ceil(5.0 * r_px / step_px))), max(2, int(np.ceil(3.0 * r_px / step_px))))


def track(img_f: np.ndarray, seed_px, dir0, r_px: float, step_px: float, max_len_px: float | None = None) -> np.ndarray:
    """Coarse ordered centreline tracked from the base (:func:`track_numpy`, compiled: ``_track_kernel``)."""
    from ._track_kernel import track_kernel

    max_len_px, max_miss, back = _track_limits(img_f, r_px, step_px, max_len_px)
    d = np.asarray(dir0, float) / max(np.linalg.norm(dir0), 1e-12)
    return track_kernel(np.ascontiguousarray(img_f, dtype=np.float32), float(seed_px[0]), float(seed_px[1]), float(d[0]),
                        float(d[1]), float(r_px), float(step_px), float(max_len_px), max_miss, back)


def track_numpy(img_f: np.ndarray, seed_px, dir0, r_px: float, step_px: float, max_len_px: float | None = None) -> np.ndarray:
    """Coarse ordered centreline by tracking the tube from its base (width- and shape-aware).

    From ``seed_px`` along ``dir0`` (the projected clamp direction), step ``step_px`` at a time:
    predict the next centre from the current direction, take the profile across it and accept
    the two edges only if they bound a dark band of the tube's known width 2r (± 35 %) with
    at least 0.35 × the median edge contrast of the steps accepted so far, re-centred by less
    than r/2. Otherwise the step *coasts* on the prediction — a
    clutter blob or line touching or crossing the tube does not pull the centreline — and after
    more than 5 r of coasting the tube has ended. The direction follows the accepted centres
    over the last 3 r. Returns the accepted centres (K, 2), the last one the last seen tube centre.
    """
    h, w = img_f.shape[:2]
    max_len_px, max_miss, back = _track_limits(img_f, r_px, step_px, max_len_px)
    p = np.asarray(seed_px, float)
    d = np.asarray(dir0, float) / max(np.linalg.norm(dir0), 1e-12)
    pts, ok = [p.copy()], [True]
    miss, length = 0, 0.0
    cons: list[float] = []  # edge contrasts of the accepted steps: the tube's own contrast
    while length < max_len_px:
        q = p + step_px * d
        if not (0 <= q[0] <= w - 1 and 0 <= q[1] <= h - 1):
            break
        n = np.array([-d[1], d[0]])
        tl, tr, con = _edges(img_f, q[None], n[None], r_px)
        c = 0.5 * float(tl[0] + tr[0])
        min_con = max(2.0, 0.35 * float(np.median(cons))) if cons else 2.0
        good = abs(float(tr[0] - tl[0]) - 2 * r_px) < 0.35 * 2 * r_px and float(con[0]) > min_con and abs(c) < 0.5 * r_px
        if good:
            q = q + c * n
            miss = 0
            cons.append(float(con[0]))
        else:
            miss += 1
            if miss > max_miss:
                break
        pts.append(q)
        ok.append(good)
        length += step_px
        acc = [i for i in range(max(0, len(pts) - 1 - back), len(pts)) if ok[i]]
        if len(acc) >= 2 and good:
            dn = pts[acc[-1]] - pts[acc[0]]
            if np.linalg.norm(dn) > 1e-9:
                d = dn / np.linalg.norm(dn)
        p = q
    last = max(i for i, g in enumerate(ok) if g)
    return np.array(pts[:last + 1])


def _resample(pts, step):
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.concatenate([[0], np.cumsum(seg)])
    if s[-1] < 2 * step:
        raise CenterlineError("centreline too short")
    t = np.arange(0, s[-1], step)
    return np.stack([np.interp(t, s, pts[:, 0]), np.interp(t, s, pts[:, 1])], axis=1)


def _smooth(pts, sigma):
    from scipy.ndimage import gaussian_filter1d

    return np.stack([gaussian_filter1d(pts[:, k], sigma, mode="nearest") for k in range(2)], axis=1)


def _normals(pts):
    t = np.gradient(pts, axis=0)
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-12)
    return np.stack([-t[:, 1], t[:, 0]], axis=1), t


def _profiles(img_f, pts, dirs, half, step=0.5):
    import cv2

    ts = np.arange(-half, half + 1e-9, step)
    X = (pts[:, None, 0] + ts[None] * dirs[:, None, 0]).astype(np.float32)
    Y = (pts[:, None, 1] + ts[None] * dirs[:, None, 1]).astype(np.float32)
    prof = cv2.remap(img_f, X, Y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return ts, prof


def _peak(d, idx):
    """Parabolic sub-sample position of the extremum at integer ``idx`` (vectorized)."""
    i = np.clip(idx, 1, d.shape[1] - 2)
    r = np.arange(d.shape[0])
    a, b, c = d[r, i - 1], d[r, i], d[r, i + 1]
    den = a - 2 * b + c
    off = np.where(np.abs(den) > 1e-12, 0.5 * (a - c) / np.where(np.abs(den) > 1e-12, den, 1), 0.0)
    return i + np.clip(off, -1, 1)


def _edge_pair(d, ts, r_px):
    """Sample indices (lo, hi) of each profile's two tube edges in the derivative ``d`` (N, n): the
    bright→dark step entering the tube (a local minimum at t < 0) and the dark→bright step leaving it
    (a local maximum at t > 0). First the strongest step on each side (the single-edge rule, which the
    sub-pixel refinement accepts within 2r ± 25 %); where their distance is not the width, of all pairs
    of such steps 2r ± 25 % apart (of the 4 strongest on each side) the strongest (min of the two step
    heights, × a Gaussian weight of the width's deviation, σ = 20 % of 2r). (The tracker, ``_track_kernel.band_edges``, takes the best pair
    first: following the tube past a highlight matters more there than a clutter edge beside it.) A highlight stripe inside the tube adds steps of its own,
    stronger than the walls on a glossy tube; the width prior keeps the walls (both edges, the real
    intensity profile: dark walls, a bright stripe anywhere between them). The narrower window of the
    fallback keeps a clutter edge beside the tube from pairing with a wall."""
    lo = np.argmin(np.where(ts[None] < 0, d, np.inf), axis=1)
    hi = np.argmax(np.where(ts[None] > 0, d, -np.inf), axis=1)
    rows = np.flatnonzero(~(np.abs((ts[hi] - ts[lo]) - 2 * r_px) < 0.25 * 2 * r_px))  # the single-edge pair lacks the width
    if rows.size == 0:
        return lo, hi
    dd = d[rows]
    dl, dr = np.pad(dd, ((0, 0), (1, 1)), mode="edge")[:, :-2], np.pad(dd, ((0, 0), (1, 1)), mode="edge")[:, 2:]
    cand_l = (ts[None] < 0) & (dd <= dl) & (dd <= dr) & (dd < 0)
    cand_r = (ts[None] > 0) & (dd >= dl) & (dd >= dr) & (dd > 0)
    K = 4  # the strongest candidates on each side
    il = np.argsort(np.where(cand_l, dd, np.inf), axis=1)[:, :K]
    ir = np.argsort(np.where(cand_r, -dd, np.inf), axis=1)[:, :K]
    r_ = np.arange(len(rows))[:, None]
    ok_l, ok_r = cand_l[r_, il], cand_r[r_, ir]
    dw = (ts[ir][:, None, :] - ts[il][:, :, None]) - 2 * r_px  # (R, K, K)
    strength = np.minimum(-dd[r_, il][:, :, None], dd[r_, ir][:, None, :]) * np.exp(-(dw / (0.2 * 2 * r_px)) ** 2)
    ok = ok_l[:, :, None] & ok_r[:, None, :] & (np.abs(dw) < 0.25 * 2 * r_px)
    score = np.where(ok, strength, -np.inf).reshape(len(rows), -1)
    best = np.argmax(score, axis=1)
    has = np.isfinite(score[np.arange(len(rows)), best])
    lo, hi = lo.copy(), hi.copy()
    lo[rows[has]] = il[np.flatnonzero(has), best[has] // K]
    hi[rows[has]] = ir[np.flatnonzero(has), best[has] % K]
    return lo, hi


def _edges(img_f, pts, normals, r_px, step=0.5):
    from scipy.ndimage import gaussian_filter1d

    half = 1.8 * r_px
    ts, prof = _profiles(img_f, pts, normals, half, step)
    d = np.gradient(gaussian_filter1d(prof, 1.0, axis=1), axis=1)
    lo, hi = _edge_pair(d, ts, r_px)
    tl = np.interp(_peak(d, lo), np.arange(len(ts)), ts)
    tr = np.interp(_peak(d, hi), np.arange(len(ts)), ts)
    contrast = np.minimum(-d[np.arange(len(d)), lo], d[np.arange(len(d)), hi])
    return tl, tr, contrast


def _end_crossing(ts, prof, r_px, background_dn) -> float:
    """Position along the tangent profile ``prof`` (samples at ``ts`` ≥ 0, from a centre point
    inside the tube) of the tube's visible end: the first upward crossing of the level half-way
    between the tube's inside (the profile's first 0.8 r) and the background beside the tube.
    The first crossing, not the strongest edge: a stronger edge further on (the mirror's frame,
    a bright object) is not the end; the half level of a blurred step is its unbiased position.
    Falls back to the strongest dark→bright step when the profile never crosses."""
    from scipy.ndimage import gaussian_filter1d

    sm = gaussian_filter1d(prof, 2.0)
    inner = float(np.median(sm[ts <= 0.8 * r_px]))
    mid = 0.5 * (inner + background_dn)
    up = np.flatnonzero((sm[1:] >= mid) & (sm[:-1] < mid) & (ts[1:] > 0.5 * r_px)) + 1
    if inner >= background_dn or up.size == 0:
        return float(ts[int(np.argmax(np.gradient(sm)))])
    i = int(up[0])
    w = (mid - sm[i - 1]) / max(sm[i] - sm[i - 1], 1e-12)
    return float(ts[i - 1] + w * (ts[i] - ts[i - 1]))


def extract(img: np.ndarray, seed_px, dir0, r_px: float, step_px: float = 3.0, bend: bool = False) -> Centerline2D:
    """Ordered sub-pixel centreline of the tube tracked from ``seed_px`` along ``dir0`` (module doc, steps 3–5);
    ``bend``: find the end on the bend continued past the last centre (:func:`_end_path`), not on the chord."""
    img_f = img.astype(np.float32)
    coarse = track(img_f, seed_px, dir0, r_px, step_px)
    if len(coarse) < 4:
        raise CenterlineError(f"catheter not found at the base (no tube {2 * r_px:.1f} px wide along the clamp direction)")
    return refine(img_f, coarse, r_px, step_px, bend)


def refine(img_f: np.ndarray, coarse: np.ndarray, r_px: float, step_px: float = 3.0, bend: bool = False,
           guide: np.ndarray | None = None) -> Centerline2D:
    """The sub-pixel centreline, the visible end and the tip's width profile of a coarse ordered centreline
    (module doc, steps 3–4; ``img_f`` float32). ``guide``: a predicted path of the tube (M, 2), observed px (the
    projection of a curve fitted to both views): the end is looked for along it past the last centre
    (:func:`_guide_path`) instead of along the chord or its bend."""
    pts = _smooth(_resample(coarse, step_px), 2.0)
    good = np.ones(len(pts), bool)
    for _ in range(2):
        nrm, tan = _normals(pts)
        tl, tr, con = _edges(img_f, pts, nrm, r_px)
        width = tr - tl
        good = (np.abs(width - 2 * r_px) < 0.25 * 2 * r_px) & (con > 2.0)
        pts = pts + np.where(good, 0.5 * (tl + tr), 0.0)[:, None] * nrm
        if good.sum() < 5:
            raise CenterlineError("no tube edges found along the centreline")
    # drop the ends where profiles cross the mount or the tip cap
    s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    good &= (s > 1.2 * r_px) & (s < s[-1] - 1.2 * r_px)
    idx = np.flatnonzero(good)
    if idx.size < 5:
        raise CenterlineError("too few valid centreline samples")
    last = idx[-1]
    k0 = max(idx[0], last - int(np.ceil(3 * r_px / step_px)))
    tdir = pts[last] - pts[k0]
    chord = float(np.linalg.norm(tdir))
    tdir /= max(chord, 1e-12)
    # end point: profile along the tangent from the last good centre point
    from scipy.ndimage import gaussian_filter1d

    path = _end_path(pts[idx], pts[last], tdir, chord, r_px, bend) if guide is None else _guide_path(guide, pts[last])
    ts = np.arange(0.0, 4 * r_px + 40 + 1e-9, 0.5)
    prof = _path_profile(img_f, path, ts)[None]
    nrm, _ = _normals(pts)
    tail = idx[-6:]
    side = _profiles(img_f, pts[tail], nrm[tail], 1.7 * r_px, 1.7 * r_px)[1][:, [0, -1]]  # beside the tube
    bg = float(np.median(side))
    t_end = _end_crossing(ts, prof[0], r_px, bg)
    inner = float(np.median(gaussian_filter1d(prof[0], 2.0)[ts <= 0.8 * r_px]))
    tw, widths = _width_profile(img_f, pts[last], tdir, r_px, t_end, 0.5 * (inner + bg))
    protrusion = 0.0
    if tw is not None and t_end - tw > 0.5 * r_px:  # the axis stays dark well past where the band narrowed: a wire
        protrusion, t_end = t_end - tw, tw
    body = float(np.median(width[idx]))
    near = widths[0][(widths[1] > t_end - 1.5 * r_px) & (widths[1] < t_end - 0.3 * r_px)]
    ratio = float(near.max() / max(body, 1e-9)) if near.size else 1.0
    end = path(np.array([t_end]))[0]
    t_dir = path(np.array([t_end + 0.5]))[0] - end
    return Centerline2D(pts[idx], nrm[idx], width[idx], end, t_dir / max(np.linalg.norm(t_dir), 1e-12), coarse, protrusion, ratio)


def _end_path(good_pts, p_last, tdir, chord, r_px, bend: bool = True):
    """The tube's axis continued past the last good centre ``p_last``: the circle (as a parabola) through it
    and the chord's start, b(a) = c·a(a + chord) across the chord direction ``tdir``, c fitted to the centre
    points of the last 4 r and kept where it is significant (|c| > 3σ; else the chord itself). The profile
    that finds the end then follows the bend: on the straight chord the end lies about κd²/2 + κ·chord·d/2
    beside the axis (d its distance past ``p_last``), which biased the tip sideways (issue 28).
    Returns t ↦ points (n, 2); ``bend`` False: the chord (c = 0). (Not the default: in heavy clutter near
    the tip, points pulled by a blob fake a bend — a straight tube read a 2.5 px sagitta over 4 r.)"""
    nrm = np.array([-tdir[1], tdir[0]])
    q = good_pts - p_last
    a, b = q @ tdir, q @ nrm
    m = a > -4 * r_px
    c = 0.0
    if bend and m.sum() >= 5:
        g = a[m] * (a[m] + chord)
        gg = float(g @ g)
        if gg > 0:
            c = float(g @ b[m]) / gg
            res = b[m] - c * g
            sd = np.sqrt(float(res @ res) / max(m.sum() - 1, 1) / gg)
            if abs(c) <= 3 * sd:
                c = 0.0
    return lambda t: p_last + np.asarray(t, float)[:, None] * tdir + (c * t * (t + chord))[:, None] * nrm


def _guide_path(guide, p_last):
    """t ↦ points (n, 2): the polyline ``guide`` from its point nearest ``p_last``, at arc length t along it, continued
    straight past its end."""
    g = np.asarray(guide, float)
    seg = g[1:] - g[:-1]
    L2 = np.maximum((seg * seg).sum(1), 1e-12)
    u = np.clip(((p_last - g[:-1]) * seg).sum(1) / L2, 0, 1)
    k = int(np.argmin(np.linalg.norm(g[:-1] + u[:, None] * seg - p_last, axis=1)))
    s = np.concatenate([[0], np.cumsum(np.sqrt(L2))])
    s0 = s[k] + u[k] * np.sqrt(L2[k])
    t_end = G.unit(seg[-1])

    def path(t):
        q = s0 + np.asarray(t, float)
        inside = np.stack([np.interp(q, s, g[:, 0]), np.interp(q, s, g[:, 1])], axis=1)
        past = g[-1] + np.maximum(q - s[-1], 0)[:, None] * t_end
        return np.where((q > s[-1])[:, None], past, inside) - (g[k] + u[k] * seg[k] - p_last)

    return path


def _path_profile(img_f, path, ts):
    """Intensities along ``path`` at the parameters ``ts`` (bilinear)."""
    import cv2

    P = path(ts).astype(np.float32)
    return cv2.remap(img_f, P[None, :, 0], P[None, :, 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)[0]


def _width_profile(img_f, p0, tdir, r_px, t_end, level, frac: float = 0.4):
    """The dark band's width along the tangent from ``p0`` (the last good centre) to ``t_end`` (the axis
    profile's end): at each 0.5 px, the run of samples below ``level`` across the tangent through the
    axis point. Returns (t where the width first falls below ``frac`` × 2r — the tube's own end, which a
    thin guide wire on the axis does not extend — or None, and (widths, t) arrays)."""
    from scipy.ndimage import gaussian_filter1d

    t = np.arange(0.0, max(t_end, 0.5) + 0.5, 0.5)
    nrm = np.array([-tdir[1], tdir[0]])
    ts, prof = _profiles(img_f, p0[None] + t[:, None] * tdir[None], np.repeat(nrm[None], len(t), 0), 2.0 * r_px, 0.5)
    dark = (gaussian_filter1d(prof, 1.0, axis=1) < level) & (np.abs(ts) <= 1.2 * r_px)[None]
    w = 0.5 * dark.sum(1)  # dark samples across (a highlight stripe inside the tube only lowers it a little)
    narrow = np.flatnonzero((w < frac * 2 * r_px) & (t > 0.5 * r_px))
    return (float(t[narrow[0]]) if narrow.size else None), (w, t)


def track_along(img_f: np.ndarray, path: np.ndarray, r_px: float, step_px: float, extend_px: float) -> np.ndarray:
    """Coarse centres of the tube followed along a predicted ``path`` (M, 2) (observed px, ordered: e.g. the
    projection of a curve that the other view carries) and then straight past its end for ``extend_px``: at
    each step (``step_px`` along the path) the band of width 2r is looked for across the path at the path
    point moved by the running offset (the tube's image beside the path, updated by each accepted centre),
    with the acceptance rule of :func:`track`; the tube has ended after 5 r of steps without it. The path, not
    the last direction, predicts the next centre: a bend tighter in the image than :func:`track` follows (a
    J-hook's turn seen obliquely) is followed where the path has it. Returns the accepted centres (K, 2)."""
    from ._track_kernel import band_edges

    path = np.asarray(path, float)
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-9])
    path = path[keep]
    if len(path) < 2:
        return np.zeros((0, 2))
    t_end = G.unit(path[-1] - path[-2])
    ext = path[-1] + np.arange(1, int(np.ceil(extend_px / step_px)) + 1)[:, None] * step_px * t_end
    path = np.vstack([path, ext])
    s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    sq = np.arange(0.0, s[-1], step_px)
    P = np.stack([np.interp(sq, s, path[:, 0]), np.interp(sq, s, path[:, 1])], axis=1)
    nrm, _ = _normals(P)
    h, w = img_f.shape[:2]
    img32 = np.ascontiguousarray(img_f, dtype=np.float32)
    max_miss = max(2, int(np.ceil(5.0 * r_px / step_px)))
    out, cons, off, miss = [], [], 0.0, 0
    for q0, n in zip(P, nrm):
        q = q0 + off * n
        if not (0 <= q[0] <= w - 1 and 0 <= q[1] <= h - 1):
            break
        tl, tr, con = band_edges(img32, float(q[0]), float(q[1]), float(n[0]), float(n[1]), float(r_px))
        c = 0.5 * (tl + tr)
        min_con = max(2.0, 0.35 * float(np.median(cons))) if cons else 2.0
        if abs((tr - tl) - 2 * r_px) < 0.35 * 2 * r_px and con > min_con and abs(c) < 0.5 * r_px:
            out.append(q + c * n)
            cons.append(con)
            off += c
            miss = 0
        else:
            miss += 1
            if miss > max_miss:
                break
    return np.array(out).reshape(-1, 2)
