"""Catheter segmentation and sub-pixel centrelines in one image (both views at once).

1. **Segmentation of the whole image** (no fixed direct/mirror split): on a ``scale``-times
   area-downsampled copy, a morphological black-hat (closing − image) with a kernel wider
   than the tube picks out thin dark structures; a threshold and an opening remove noise
   and thin lines (mirror frame); connected components are labelled.
2. **Seeding**: the base mount's projections in the direct and in the mirror view (known
   from the rig calibration and the registration) select the component of each view. A
   missing component, or one component holding both seeds (the views touch), is a failure
   reported with its reason.
3. **Ordering**: geodesic distance from the seed inside the component (Dijkstra on the
   pixel graph); centroids of its level sets give an ordered coarse centreline from the
   base to the far end (no skeleton, so no spurs).
4. **Sub-pixel refinement**: perpendicular intensity profiles at full resolution; the two
   tube edges are the extrema of the profile derivative (parabolic peak interpolation);
   the centre is their midpoint, the width their distance. Two passes.
5. **End point**: an intensity profile along the tangent past the last centre point locates
   the visible end of the tube with sub-pixel precision.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Segmentation:
    labels: np.ndarray  # low-res component labels (0 = background)
    scale: int
    n_labels: int


@dataclass
class Centerline2D:
    """An ordered sub-pixel centreline of one view, from the base to the end (observed pixels)."""

    points: np.ndarray  # (N, 2)
    normals: np.ndarray  # (N, 2) unit normals of the 2D curve
    widths_px: np.ndarray  # (N,)
    end: np.ndarray  # (2,) visible end of the tube
    end_tangent: np.ndarray  # (2,) unit tangent at the end
    coarse: np.ndarray  # (M, 2) coarse ordered centreline


class CenterlineError(Exception):
    """A view whose centreline cannot be extracted (with the reason)."""


def segment(img: np.ndarray, tube_width_px: float, threshold_dn: float, scale: int = 4) -> Segmentation:
    """Black-hat segmentation of dark tubes, on the whole image (see module doc, step 1)."""
    import cv2

    h, w = img.shape[:2]
    small = cv2.resize(img, (w // scale, h // scale), interpolation=cv2.INTER_AREA).astype(np.float32)
    k = int(2 * round(1.5 * tube_width_px / scale) + 1)
    ker = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    bh = cv2.morphologyEx(small, cv2.MORPH_BLACKHAT, ker)
    mask = (bh > threshold_dn).astype(np.uint8)
    c = max(1, int(round(0.25 * tube_width_px / scale)))
    mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * c + 1, 2 * c + 1)))
    o = max(1, int(round(0.35 * tube_width_px / scale)))
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * o + 1, 2 * o + 1)))
    n, labels = cv2.connectedComponents(mask, connectivity=8)
    return Segmentation(labels, scale, n)


def component_at(seg: Segmentation, seed_px, radius_px: float) -> int:
    """Label of the component nearest to a full-resolution seed within ``radius_px`` (0 if none)."""
    s = seg.scale
    cx, cy = (np.asarray(seed_px, float) + 0.5) / s - 0.5
    r = radius_px / s
    h, w = seg.labels.shape
    x0, x1 = int(max(np.floor(cx - r), 0)), int(min(np.ceil(cx + r) + 1, w))
    y0, y1 = int(max(np.floor(cy - r), 0)), int(min(np.ceil(cy + r) + 1, h))
    if x1 <= x0 or y1 <= y0:
        return 0
    sub = seg.labels[y0:y1, x0:x1]
    ys, xs = np.nonzero(sub)
    if ys.size == 0:
        return 0
    d2 = (xs + x0 - cx) ** 2 + (ys + y0 - cy) ** 2
    i = int(np.argmin(d2))
    return int(sub[ys[i], xs[i]]) if d2[i] <= r * r else 0


def _geodesic_order(seg: Segmentation, label: int, seed_px, bin_px: float):
    """Coarse ordered centreline (full-res pixels) from geodesic level sets of one component."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    s = seg.scale
    ys, xs = np.nonzero(seg.labels == label)
    n = ys.size
    h, w = seg.labels.shape
    index = -np.ones((h + 2, w + 2), np.int64)
    index[ys + 1, xs + 1] = np.arange(n)
    rows, cols, wts = [], [], []
    for dy, dx, wt in ((0, 1, 1.0), (1, 0, 1.0), (1, 1, np.sqrt(2)), (1, -1, np.sqrt(2))):
        nb = index[ys + 1 + dy, xs + 1 + dx]
        ok = nb >= 0
        rows.append(np.arange(n)[ok]); cols.append(nb[ok]); wts.append(np.full(ok.sum(), wt))
    r, c, wv = np.concatenate(rows), np.concatenate(cols), np.concatenate(wts)
    g = coo_matrix((np.concatenate([wv, wv]), (np.concatenate([r, c]), np.concatenate([c, r]))), shape=(n, n)).tocsr()
    sx, sy = (np.asarray(seed_px, float) + 0.5) / s - 0.5
    start = int(np.argmin((xs - sx) ** 2 + (ys - sy) ** 2))
    dist = dijkstra(g, indices=start)
    ok = np.isfinite(dist)
    b = np.floor(dist[ok] / (bin_px / s)).astype(np.int64)
    cnt = np.bincount(b)
    mx = np.bincount(b, xs[ok]) / np.maximum(cnt, 1)
    my = np.bincount(b, ys[ok]) / np.maximum(cnt, 1)
    keep = cnt > 0
    pts = np.stack([mx[keep], my[keep]], axis=1)
    return (pts + 0.5) * s - 0.5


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


def _edges(img_f, pts, normals, r_px, step=0.5):
    from scipy.ndimage import gaussian_filter1d

    half = 1.8 * r_px
    ts, prof = _profiles(img_f, pts, normals, half, step)
    d = np.gradient(gaussian_filter1d(prof, 1.0, axis=1), axis=1)
    lo = np.argmin(np.where(ts[None] < 0, d, np.inf), axis=1)  # bright→dark entering the tube
    hi = np.argmax(np.where(ts[None] > 0, d, -np.inf), axis=1)  # dark→bright leaving it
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


def extract(img: np.ndarray, seg: Segmentation, label: int, seed_px, r_px: float, step_px: float = 3.0) -> Centerline2D:
    """Ordered sub-pixel centreline of the component ``label`` grown from ``seed_px`` (module doc, steps 3–5)."""
    img_f = img.astype(np.float32)
    coarse = _geodesic_order(seg, label, seed_px, bin_px=max(seg.scale, 0.5 * r_px))
    coarse = np.vstack([np.asarray(seed_px, float)[None], coarse[1:]])
    if len(coarse) < 4:
        raise CenterlineError("tube too short in the image")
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
    tdir /= max(np.linalg.norm(tdir), 1e-12)
    # end point: profile along the tangent from the last good centre point
    from scipy.ndimage import gaussian_filter1d

    ts, prof = _profiles(img_f, pts[last:last + 1], tdir[None], 4 * r_px + 40, 0.5)
    sel = ts >= 0
    ts, prof = ts[sel], prof[:, sel]
    nrm, _ = _normals(pts)
    tail = idx[-6:]
    side = _profiles(img_f, pts[tail], nrm[tail], 1.7 * r_px, 1.7 * r_px)[1][:, [0, -1]]  # beside the tube
    t_end = _end_crossing(ts, prof[0], r_px, float(np.median(side)))
    end = pts[last] + t_end * tdir
    return Centerline2D(pts[idx], nrm[idx], width[idx], end, tdir, coarse)
