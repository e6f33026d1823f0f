"""An independent second renderer of catadioptric frames: a ray caster of a swept tube (issue 21).

It shares no rendering code with :mod:`.render` (so the truth of the vision test matrix does not come
from the code under test): every pixel's ray leaves the camera centre, is *reflected physically* at the
mirror plane where it hits the mirror's rectangle (Snell-free: r' = r − 2(r·n)n from the hit point) —
not projected through a virtual camera — and is intersected exactly with

* the tube: a chain of finite cylinders along the centreline segments, spheres of the same radius at the
  interior joints (the swept circle), flat end disks at the base and the tip;
* a guide wire (a thin cylinder out of the tip with its end disk), a spherical tip bulb, a second dark
  tube, and the base mount (an axis-aligned box, slab test) — each optional.

The nearest hit wins. Shading is Phong-like from the surface normal: a diffuse term towards the camera
and, for a glossy tube, a specular highlight from a light to one side (a stripe along the tube whose
place follows from the geometry, not from a drawn profile). Coil bands are darker by arc length.
Anti-aliasing: every pixel is cast at its centre, and the pixels whose 3 × 3 neighbourhood hits
different objects are cast again on a 3 × 3 grid. Then a Gaussian PSF (scipy), Poisson + read noise
and 8-bit quantisation. Ideal pinhole only (no lens distortion, no tank wall).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RayScene:
    """What the ray caster draws (DN of an 8-bit camera before noise; mm in the catheter frame)."""

    background_dn: float = 150.0
    mirror_dn: float = 138.0
    tube_dn: float = 40.0  # the tube's darkest (grazing) level
    diffuse_dn: float = 30.0  # + this × cos(normal, ray)
    band_dn: float = -14.0  # a coil band's offset from the tube
    specular_dn: float = 0.0  # the highlight's peak (0: a matte tube)
    shininess: float = 20.0
    light_dir: tuple = (0.6, 0.0, -0.8)  # towards the light, camera frame (to one side of the camera)
    mount_dn: float = 215.0
    mount_half_mm: tuple = (9.0, 9.0)
    mount_height_mm: float = 14.0
    wire_mm: float = 0.0
    wire_radius_mm: float = 0.35
    bulb_radius_mm: float = 0.0
    bulb_overhang_mm: float = 0.0
    distractor: tuple = ()  # ((x0, y0, z0), (x1, y1, z1), radius_mm), catheter frame
    blur_sigma_px: float = 0.9
    read_noise_dn: float = 0.8
    gain_e_per_dn: float = 40.0


# object ids of a hit (0: nothing)
_TUBE, _WIRE, _BULB, _DISTRACTOR, _MOUNT = 1, 2, 3, 4, 5


def _dot(a, b):
    """``(a * b).sum(-1)`` over a last axis of 3, term by term: the same value (the reduction adds (a₀b₀ + a₁b₁) + a₂b₂
    to 0, hence the + 0.0 for the sign of a zero) without a reduction's per-element overhead."""
    return (a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]) + a[..., 2] * b[..., 2] + 0.0


def _finite(x):
    """``x`` where finite, 0 elsewhere: ``np.nan_to_num(x, nan=0, posinf=0, neginf=0)``, the same values without its
    per-call checks (on a λ of a hit, in (0, ∞], the same as ``np.nan_to_num(λ, posinf=0.0)``)."""
    return np.where(np.isfinite(x), x, 0.0)


def _cylinders(o, d, A, B, r):
    """Nearest hits λ (P, K) of rays o + λd (P, 3) with the finite cylinders A→B (K, 3) of radius r (K,),
    and the unit normals (P, K, 3); λ = inf where missed."""
    L = B - A
    h = np.linalg.norm(L, axis=1)
    ax = L / np.maximum(h, 1e-12)[:, None]
    w = o[:, None, :] - A[None]
    dax = d @ ax.T  # (P, K)
    wax = _dot(w, ax[None])
    dp = d[:, None, :] - dax[..., None] * ax[None]
    wp = w - wax[..., None] * ax[None]
    a = _dot(dp, dp)
    b = _dot(dp, wp)
    c = _dot(wp, wp) - r[None] ** 2
    disc = b * b - a * c
    with np.errstate(invalid="ignore", divide="ignore"):
        lam = (-b - np.sqrt(np.where(disc > 0, disc, 0.0))) / np.where(a > 1e-18, a, np.nan)
    along = wax + lam * dax
    ok = (disc > 0) & (lam > 0) & (along >= 0) & (along <= h[None])
    lam = np.where(ok, lam, np.inf)
    nrm = (wp + _finite(lam)[..., None] * dp) / r[None, :, None]
    return lam, nrm


def _spheres(o, d, C, r):
    """Nearest hits λ (P, K) of rays with spheres C (K, 3), radii r (K,), and unit normals (P, K, 3)."""
    w = o[:, None, :] - C[None]
    a = _dot(d, d)[:, None]
    b = _dot(w, d[:, None, :])
    c = _dot(w, w) - r[None] ** 2
    disc = b * b - a * c
    lam = (-b - np.sqrt(np.where(disc > 0, disc, 0.0))) / a
    lam = np.where((disc > 0) & (lam > 0), lam, np.inf)
    nrm = (w + _finite(lam)[..., None] * d[:, None, :]) / r[None, :, None]
    return lam, nrm


def _disks(o, d, C, t, r):
    """Hits λ (P, K) of rays with flat disks (centre C, normal t, radius r), normals ±t towards the ray."""
    den = d @ t.T
    with np.errstate(invalid="ignore", divide="ignore"):
        lam = ((C * t).sum(1)[None] - o @ t.T) / den
    P = o[:, None, :] + _finite(lam)[..., None] * d[:, None, :]
    Q = P - C[None]
    ok = (np.abs(den) > 1e-12) & (lam > 0) & (np.sqrt(_dot(Q, Q)) <= r[None])  # (np.linalg.norm's own sum)
    lam = np.where(ok, lam, np.inf)
    nrm = np.broadcast_to(t[None], lam.shape + (3,))
    return lam, nrm


def _box(o, d, lo, hi):
    """Hits λ (P,) of rays with the axis-aligned box [lo, hi] (slab test)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo[None] - o) / d
        t2 = (hi[None] - o) / d
    tn = np.nanmax(np.minimum(t1, t2), axis=1)
    tf = np.nanmin(np.maximum(t1, t2), axis=1)
    return np.where((tf >= tn) & (tn > 0), tn, np.inf)


@dataclass
class _Geometry:
    """The scene's surfaces in the (real) camera frame."""

    A: np.ndarray  # tube segments
    B: np.ndarray
    s0: np.ndarray  # arc length at each segment's start
    radius: float
    bands: np.ndarray  # (nb, 2)
    extra_cyl: list  # [(A, B, r, id)]
    extra_sph: list  # [(C, r, id)]
    disks: list  # [(C, t, r, id)]
    mount: tuple  # (R_cam_cath, t, lo, hi) box in the catheter frame


def _geometry(R, t, X_cath, s_mm, radius, bands, sc: RayScene) -> _Geometry:
    X = X_cath @ R.T + t
    A, B = X[:-1], X[1:]
    t_end = (X[-1] - X[-2]) / np.linalg.norm(X[-1] - X[-2])
    t_start = (X[0] - X[1]) / np.linalg.norm(X[0] - X[1])
    cyl, sph = [], []
    disks = [(X[-1], t_end, radius, _TUBE), (X[0], t_start, radius, _TUBE)]
    if sc.wire_mm > 0:
        cyl.append((X[-1] - 2 * radius * t_end, X[-1] + sc.wire_mm * t_end, sc.wire_radius_mm, _WIRE))
        disks.append((X[-1] + sc.wire_mm * t_end, t_end, sc.wire_radius_mm, _WIRE))
    if sc.bulb_radius_mm > 0:
        sph.append((X[-1] + (sc.bulb_overhang_mm - sc.bulb_radius_mm) * t_end, sc.bulb_radius_mm, _BULB))
    if sc.distractor:
        P = np.asarray(sc.distractor[:2], float) @ R.T + t
        cyl.append((P[0], P[1], float(sc.distractor[2]), _DISTRACTOR))
        for k, sgn in ((0, -1), (1, 1)):
            ax = sgn * (P[1] - P[0]) / np.linalg.norm(P[1] - P[0])
            disks.append((P[k], ax, float(sc.distractor[2]), _DISTRACTOR))
    hx, hy = sc.mount_half_mm
    return _Geometry(A, B, np.asarray(s_mm, float)[:-1], radius, np.asarray(bands, float).reshape(-1, 2), cyl, sph, disks,
                     (R, t, np.array([-hx, -hy, -sc.mount_height_mm]), np.array([hx, hy, 0.0])))


def _reflect(n, dd):
    """Reflection of points (…, 3) about the plane n·X = dd."""
    def f(P):
        return P - 2.0 * ((P @ n) - dd)[..., None] * n
    return f


def _cast(o, d, g: _Geometry, sc: RayScene, ks):
    """(value, object id) of rays o + λd (P, 3) against the scene ``g`` with only the tube segments ``ks``
    (those whose image can contain these pixels); (nan, 0) where nothing is hit."""
    best = np.full(len(o), np.inf)
    obj = np.zeros(len(o), int)
    nrm = np.zeros((len(o), 3))
    sval = np.full(len(o), np.nan)  # arc length on the tube (coil bands)
    rows = np.arange(len(o))

    def take(lam, n, oid, s=None):
        k = np.argmin(lam, axis=1)
        lk = lam[rows, k]
        better = lk < best
        best[better] = lk[better]
        obj[better] = oid
        if n is not None:
            nrm[better] = n[rows, k][better]
        if s is not None:
            sval[better] = s(k, lk)[better]

    A, B = g.A[ks], g.B[ks]
    seg_len = np.linalg.norm(B - A, axis=1)
    if len(ks):
        lam, n = _cylinders(o, d, A, B, np.full(len(ks), g.radius))
        take(lam, n, _TUBE, lambda k, lk: g.s0[ks][k] + _dot(o + _finite(lk)[:, None] * d - A[k],
                                                              B[k] - A[k]) / np.maximum(seg_len[k], 1e-12))
        j = ks[ks > 0]
        if len(j):  # the joints' spheres, cut by the end planes (past the flat ends there is no tube)
            lam, n = _spheres(o, d, g.A[j], np.full(len(j), g.radius))
            P = o[:, None, :] + _finite(lam)[..., None] * d[:, None, :]
            s_tip = g.s0[-1] + float(np.linalg.norm(g.B[-1] - g.A[-1]))
            near = (g.s0[j] >= s_tip - 2 * g.radius, g.s0[j] <= g.s0[0] + 2 * g.radius)  # a J-hook's shaft lies
            for (C, t, _, oid), m in zip(g.disks[:2], near):  # beyond its tip's plane: cut only near that end
                lam = np.where((((P - C) @ t) > 0) & m[None], np.inf, lam)
            take(lam, n, _TUBE, lambda k, lk: g.s0[j][k])
    for A1, B1, r, oid in g.extra_cyl:
        lam, n = _cylinders(o, d, A1[None], B1[None], np.array([r]))
        take(lam, n, oid)
    for C, r, oid in g.extra_sph:
        lam, n = _spheres(o, d, C[None], np.array([r]))
        take(lam, n, oid)
    s_end = g.s0[-1] + float(np.linalg.norm(g.B[-1] - g.A[-1]))
    for C, t, r, oid in g.disks:
        lam, n = _disks(o, d, C[None], t[None], np.array([r]))
        take(lam, n, oid, (lambda k, lk: np.full(len(o), s_end)) if oid == _TUBE else None)
    R, t, lo, hi = g.mount
    lam_m = _box((o - t) @ R, d @ R, lo, hi)  # the box is axis-aligned in the catheter frame
    take(lam_m[:, None], None, _MOUNT)
    val = np.full(len(o), sc.tube_dn + sc.diffuse_dn * 0.0)  # a miss (as the shading gives it: no normal; unused)
    hit = np.flatnonzero(obj)
    if hit.size:  # shaded where something is hit only (elementwise: the same values)
        val[hit] = _shade(d[hit], nrm[hit], obj[hit], sval[hit], g, sc)
    return val, obj


def _shade(d, nrm, obj, sval, g: _Geometry, sc: RayScene):
    """Values of the rays ``d`` that hit ``obj`` with unit normals ``nrm``: the tube's diffuse level, its coil bands
    (``sval`` the arc length at the hit) or its Phong highlight; the mount's level."""
    dn = d / np.sqrt(_dot(d, d))[:, None]
    nd = _dot(nrm, dn)
    cosn = np.abs(nd)
    light = np.asarray(sc.light_dir, float) / np.linalg.norm(sc.light_dir)
    half = light[None] - dn
    half /= np.sqrt(_dot(half, half))[:, None]
    nn = nrm * np.where(nd > 0, -1.0, 1.0)[:, None]  # the normal facing the ray
    spec = sc.specular_dn * np.clip(_dot(nn, half), 0, 1) ** sc.shininess
    val = sc.tube_dn + sc.diffuse_dn * cosn
    inband = np.zeros(len(d), bool)
    for b0, b1 in g.bands:
        inband |= (sval >= b0) & (sval <= b1)
    val = np.where((obj == _TUBE) & inband, val + sc.band_dn, val)
    val = np.where((obj == _TUBE) & ~inband, val + spec, val)
    return np.where(obj == _MOUNT, sc.mount_dn, val)


def _rays(K, uv):
    x = np.linalg.solve(K, np.column_stack([uv, np.ones(len(uv))]).T).T
    return np.zeros_like(x), x


def _mirror_hit(o, d, mirror):
    """λ of each ray at the mirror plane and whether it lands on the mirror's rectangle."""
    n, dd, centre, ax_u, ax_v, hu, hv, _ = mirror
    lam = (dd - o @ n) / (d @ n)
    q = o + lam[:, None] * d - centre
    return lam, (lam > 0) & (np.abs(q @ ax_u) <= hu) & (np.abs(q @ ax_v) <= hv)


class _Tiles:
    """Which tube segments can be seen in each 16 px tile, directly and in the mirror (their projected
    boxes, widened by the radius)."""

    size = 16

    def __init__(self, K, g: _Geometry, reflect, w, h):
        self.nx, self.ny = w // self.size + 1, h // self.size + 1
        self.lists = []
        for f in (lambda X: X, reflect):
            A, B = f(g.A), f(g.B)
            pa = A[:, :2] / A[:, 2:3] * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
            pb = B[:, :2] / B[:, 2:3] * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
            r = K[0, 0] * g.radius / np.minimum(A[:, 2], B[:, 2]) + 3.0
            lo = np.floor((np.minimum(pa, pb) - r[:, None]) / self.size).astype(int)
            hi = np.floor((np.maximum(pa, pb) + r[:, None]) / self.size).astype(int)
            cell: dict = {}
            for k in range(len(A)):
                for ty in range(max(lo[k, 1], 0), min(hi[k, 1], self.ny - 1) + 1):
                    for tx in range(max(lo[k, 0], 0), min(hi[k, 0], self.nx - 1) + 1):
                        cell.setdefault(ty * self.nx + tx, []).append(k)
            self.lists.append(cell)

    def groups(self, uv, view):
        """(pixel indices, segment indices) per tile of the pixels ``uv``."""
        tid = (np.floor(uv[:, 1] / self.size) * self.nx + np.floor(uv[:, 0] / self.size)).astype(int)
        cells = self.lists[view]
        has = np.isin(tid, np.fromiter(cells.keys(), int, len(cells)))
        empty = np.flatnonzero(~has)
        if empty.size:  # no segment can be seen there: one batch against the other objects
            yield empty, np.zeros(0, int)
        idx = np.flatnonzero(has)
        order = idx[np.argsort(tid[idx], kind="stable")]
        cuts = np.flatnonzero(np.diff(tid[order])) + 1
        for grp in (np.split(order, cuts) if order.size else []):
            yield grp, np.array(cells[int(tid[grp[0]])], int)


def _shade_pixels(uv, K, g: _Geometry, mirror, sc: RayScene, tiles: _Tiles):
    """Values (P,) and hit ids (P,) of pixels ``uv`` (ideal px): the direct ray, and where it meets the
    mirror's rectangle before any object, its reflection from the hit point (r' = r − 2(r·n)n)."""
    n, refl = mirror[0], mirror[7]
    o, d = _rays(K, uv)
    val = np.full(len(uv), sc.background_dn, float)
    oid = np.zeros(len(uv), int)
    for grp, ks in tiles.groups(uv, 0):
        v, ob = _cast(o[grp], d[grp], g, sc, ks)
        val[grp] = np.where(ob > 0, v, val[grp])
        oid[grp] = ob
    lam, on = _mirror_hit(o, d, mirror)
    m = np.flatnonzero(on & (oid == 0))
    if m.size:
        P = o[m] + lam[m, None] * d[m]
        dr = d[m] - 2.0 * (d[m] @ n)[:, None] * n
        for grp, ks in tiles.groups(uv[m], 1):
            v, ob = _cast(P[grp] + 1e-6 * dr[grp], dr[grp], g, sc, ks)
            val[m[grp]] = refl * np.where(ob > 0, v, sc.mirror_dn)
            oid[m[grp]] = np.where(ob > 0, ob + 10, 10)
    return val, oid


def render_frame(rig, X_cath, s_mm, radius_mm, bands, sc: RayScene, rng) -> np.ndarray:
    """One 8-bit frame (the rig's size) of the catheter ``X_cath`` (S, 3, catheter frame) by ray casting.

    Only the rig's geometry is used (K, the mirror plane and rectangle, the catheter-frame registration)."""
    cam, mir = rig.camera, rig.mirror
    K = cam.K
    g = _geometry(rig.R_cam_cath, rig.t_cam_cath, np.asarray(X_cath, float), s_mm, radius_mm, bands, sc)
    mirror = (mir.normal, mir.d, mir.center, mir.axis_u, mir.axis_v, mir.half_u, mir.half_v, mir.reflectance)
    h, w = cam.height, cam.width
    tiles = _Tiles(K, g, _reflect(mir.normal, mir.d), w, h)
    vv, uu = np.mgrid[0:h, 0:w]
    uv = np.column_stack([uu.ravel(), vv.ravel()]).astype(float)
    val, oid = np.empty(len(uv)), np.empty(len(uv), int)
    for a in range(0, len(uv), 50000):
        val[a:a + 50000], oid[a:a + 50000] = _shade_pixels(uv[a:a + 50000], K, g, mirror, sc, tiles)
    img, ids = val.reshape(h, w), oid.reshape(h, w)
    _antialias(img, ids, K, g, mirror, sc, tiles)
    return _finish(img, sc, rng)


def _antialias(img, ids, K, g, mirror, sc, tiles, n: int = 3) -> None:
    """Re-cast the pixels whose 3 × 3 neighbourhood hits different objects (an object's edge, not only
    the mirror's) on an n × n grid (box filter)."""
    from scipy.ndimage import maximum_filter, minimum_filter

    obj = ids % 10
    edge = (maximum_filter(ids, 3) != minimum_filter(ids, 3)) & (maximum_filter(obj, 3) > 0)
    ys, xs = np.nonzero(edge)
    if ys.size == 0:
        return
    off = (np.arange(n) + 0.5) / n - 0.5
    ox, oy = np.meshgrid(off, off)
    uv = (np.column_stack([xs, ys]).astype(float)[:, None, :] + np.stack([ox.ravel(), oy.ravel()], 1)[None]).reshape(-1, 2)
    out = np.empty(len(uv))
    for a in range(0, len(uv), 20000):
        out[a:a + 20000] = _shade_pixels(uv[a:a + 20000], K, g, mirror, sc, tiles)[0]
    img[ys, xs] = out.reshape(len(ys), n * n).mean(1)


def _finish(img, sc: RayScene, rng) -> np.ndarray:
    from scipy.ndimage import gaussian_filter

    x = gaussian_filter(img, sc.blur_sigma_px, mode="nearest") if sc.blur_sigma_px > 0 else img
    if sc.gain_e_per_dn > 0:
        x = rng.poisson(np.clip(x, 0, None) * sc.gain_e_per_dn) / sc.gain_e_per_dn
    x = x + rng.normal(0.0, sc.read_noise_dn, x.shape)
    return np.clip(np.rint(x), 0, 255).astype(np.uint8)
