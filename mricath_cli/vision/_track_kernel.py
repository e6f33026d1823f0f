"""Compiled (numba) tube tracker: the loop of :func:`mricath_cli.vision.centerline.track`.

One step per loop iteration (predict, sample the profile across the prediction, find the
band's edges, accept or coast). numba because the loop is sequential (each step depends on
the last) and its Python version cost ~1 ms per step; the numpy reference
(:func:`mricath_cli.vision.centerline.track_numpy`) is kept, and the two are tested against
each other.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _bilinear(img, x, y):
    h, w = img.shape
    x = min(max(x, 0.0), w - 1.0)
    y = min(max(y, 0.0), h - 1.0)
    x0, y0 = int(np.floor(x)), int(np.floor(y))
    x1, y1 = min(x0 + 1, w - 1), min(y0 + 1, h - 1)
    fx, fy = x - x0, y - y0
    return ((1 - fx) * (1 - fy) * img[y0, x0] + fx * (1 - fy) * img[y0, x1]
            + (1 - fx) * fy * img[y1, x0] + fx * fy * img[y1, x1])


@njit(cache=True)
def band_edges(img, qx, qy, nx, ny, r_px):
    """Edges (t_left, t_right along the normal) and contrast of the dark band across (qx, qy):
    the profile at 0.5 px steps over ±1.8 r, Gaussian-smoothed (σ = 1 sample), its derivative's
    minimum at t < 0 and maximum at t > 0 with parabolic sub-sample peaks."""
    half = 1.8 * r_px
    n = int(np.floor(2 * half / 0.5 + 1e-9)) + 1
    ts = -half + 0.5 * np.arange(n)
    prof = np.empty(n)
    for i in range(n):
        prof[i] = _bilinear(img, qx + ts[i] * nx, qy + ts[i] * ny)
    g = np.exp(-0.5 * np.arange(-4, 5) ** 2.0)
    g /= g.sum()
    sm = np.empty(n)
    for i in range(n):
        acc = 0.0
        for k in range(-4, 5):
            j = i + k
            if j < 0:
                j = -j - 1  # scipy's 'reflect'
            elif j >= n:
                j = 2 * n - j - 1
            j = min(max(j, 0), n - 1)
            acc += g[k + 4] * prof[j]
        sm[i] = acc
    d = np.empty(n)
    d[0], d[-1] = sm[1] - sm[0], sm[-1] - sm[-2]
    for i in range(1, n - 1):
        d[i] = 0.5 * (sm[i + 1] - sm[i - 1])
    lo, hi = -1, -1
    for i in range(n):
        if ts[i] < 0 and (lo < 0 or d[i] < d[lo]):
            lo = i
        if ts[i] > 0 and (hi < 0 or d[i] > d[hi]):
            hi = i
    # the strongest pair of local extrema 2r ± 25 % apart (centerline._edge_pair: a highlight stripe's own steps
    # do not replace the walls); else the single strongest step on each side
    best, bl, bh = -1.0, -1, -1
    for i in range(n):
        if ts[i] >= 0:
            break
        if not (d[i] < 0 and d[i] <= d[max(i - 1, 0)] and d[i] <= d[min(i + 1, n - 1)]):
            continue
        for j in range(i + 1, n):
            if ts[j] <= 0 or not (d[j] > 0 and d[j] >= d[j - 1] and d[j] >= d[min(j + 1, n - 1)]):
                continue
            dw = (ts[j] - ts[i]) - 2 * r_px
            if abs(dw) < 0.25 * 2 * r_px:
                st = min(-d[i], d[j]) * np.exp(-(dw / (0.2 * 2 * r_px)) ** 2)
                if st > best:
                    best, bl, bh = st, i, j
    if bl >= 0:
        lo, hi = bl, bh
    out = np.empty(2)
    for m, idx in enumerate((lo, hi)):
        i = min(max(idx, 1), n - 2)
        a, b, c = d[i - 1], d[i], d[i + 1]
        den = a - 2 * b + c
        off = 0.5 * (a - c) / den if abs(den) > 1e-12 else 0.0
        off = min(max(off, -1.0), 1.0)
        out[m] = ts[0] + 0.5 * (i + off)
    return out[0], out[1], min(-d[lo], d[hi])


@njit(cache=True)
def track_kernel(img, sx, sy, dx, dy, r_px, step_px, max_len_px, max_miss, back):
    """The tracking loop (see ``centerline.track``); returns (K, 2) accepted centres."""
    h, w = img.shape
    nmax = int(max_len_px / step_px) + 2
    pts = np.empty((nmax, 2))
    ok = np.zeros(nmax, np.bool_)
    cons = np.empty(nmax)  # the accepted contrasts, kept sorted (their median, as np.median gives it)
    ncons = 0
    pts[0, 0], pts[0, 1] = sx, sy
    ok[0] = True
    k = 1
    px, py = sx, sy
    miss = 0
    length = 0.0
    while length < max_len_px and k < nmax:
        qx, qy = px + step_px * dx, py + step_px * dy
        if not (0 <= qx <= w - 1 and 0 <= qy <= h - 1):
            break
        nx, ny = -dy, dx
        tl, tr, con = band_edges(img, qx, qy, nx, ny, r_px)
        c = 0.5 * (tl + tr)
        min_con = 2.0
        if ncons > 0:
            half = ncons // 2
            med = cons[half] if ncons % 2 == 1 else (cons[half - 1] + cons[half]) / 2
            min_con = max(2.0, 0.35 * med)
        good = abs((tr - tl) - 2 * r_px) < 0.35 * 2 * r_px and con > min_con and abs(c) < 0.5 * r_px
        if good:
            qx += c * nx
            qy += c * ny
            miss = 0
            j = ncons  # insertion into the sorted contrasts
            while j > 0 and cons[j - 1] > con:
                cons[j] = cons[j - 1]
                j -= 1
            cons[j] = con
            ncons += 1
        else:
            miss += 1
            if miss > max_miss:
                break
        pts[k, 0], pts[k, 1] = qx, qy
        ok[k] = good
        k += 1
        length += step_px
        if good:
            first, last = -1, -1
            for i in range(max(0, k - 1 - back), k):
                if ok[i]:
                    if first < 0:
                        first = i
                    last = i
            if first >= 0 and last > first:
                ex, ey = pts[last, 0] - pts[first, 0], pts[last, 1] - pts[first, 1]
                nn = np.hypot(ex, ey)
                if nn > 1e-9:
                    dx, dy = ex / nn, ey / nn
        px, py = qx, qy
    last_ok = 0
    for i in range(k):
        if ok[i]:
            last_ok = i
    return pts[:last_ok + 1].copy()
