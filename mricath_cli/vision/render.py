"""Synthetic catadioptric frames and calibration-board images (for ``mricath synth``).

Each image is rendered in ideal (undistorted) pixel coordinates, layer by layer, and only
inside regions of interest, with ``ss × ss`` supersampling:

1. a textured tank background;
2. the mirror: its polygon (the projection of the mirror rectangle) shows the reflected
   scene (a second background texture, the reflected mount, the reflected tube or board)
   scaled by the reflectance — the reflected objects are rendered by projecting their
   reflected 3D geometry, i.e. through the virtual left-handed camera K[I − 2nnᵀ | 2dn];
   a thin frame line marks the mirror's edge;
3. the direct view (mount, tube or board) on top, so the tube hides the mirror behind it.

The tube is a shaded cylinder of the outer diameter around the 3D centreline, rasterised
segment by segment: each sample takes the nearest point on the projected centreline, the
projected radius f·r/Z, a Lambert-like profile √(1 − (ρ/r)²) plus an off-centre specular
stripe, and a depth; a z-buffer keeps the nearest surface (self-occlusion). The coil set
is a darker striped band; the ends are flat cuts: a sample (of a segment within 2r of that end) whose surface point lies beyond
an end plane is not tube, and the end disk is hit exactly by intersecting the sample's ray
with it (its projection is an ellipse of semi-axes r and r·|t̂·v̂|).

Then: Gaussian blur (optical PSF), lens distortion (by remapping), Poisson shot noise
plus Gaussian read noise, and 8-bit quantisation.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from . import _geometry as G
from .refraction import FlatWall  # noqa: F401  (the wall's geometry, shared with reconstruct)
from .rig import Rig


@dataclass(frozen=True)
class Scene:
    """Appearance of the scene (digital numbers, DN, of an 8-bit camera before noise)."""

    background_dn: float = 150.0
    texture_dn: float = 12.0
    texture_scale_px: float = 80.0
    mirror_background_dn: float = 140.0
    frame_dn: float = 70.0
    frame_width_px: float = 3.0
    tube_dn: float = 48.0
    tube_shade_dn: float = 30.0
    specular_dn: float = 22.0
    coil_dn: float = 28.0
    coil_stripe_dn: float = 6.0
    coil_stripe_pitch_mm: float = 0.8
    mount_dn: float = 215.0
    mount_half_mm: tuple[float, float] = (9.0, 9.0)
    mount_height_mm: float = 14.0
    board_black_dn: float = 35.0
    board_white_dn: float = 205.0
    board_plate_dn: float = 200.0
    blur_sigma_px: float = 0.9
    read_noise_dn: float = 0.8
    gain_e_per_dn: float = 40.0
    supersample: int = 3
    clutter_count: int = 0
    clutter_dn: float = 0.0
    clutter_size_px: float = 20.0
    tip_cap_mm: float = 0.0
    highlight_dn: float = 0.0  # a specular highlight stripe along the tube's axis (a wet, glossy tube), DN above the tube
    highlight_width: float = 0.22  # its half-width as a fraction of the radius
    highlight_offset: float = 0.35  # its centre's offset from the axis (fraction of the radius; the light is to one side)
    wire_mm: float = 0.0  # a guide wire protruding this far straight out of the tip (0: none)
    wire_radius_mm: float = 0.3
    bulb_radius_mm: float = 0.0  # a spherical tip bulb of this radius (0: none) ...
    bulb_overhang_mm: float = 0.0  # ... whose far side lies this far past the centreline's end (the apex)
    bubble_radius_mm: float = 0.0  # an air bubble on the tube's edge (0: none) ...
    bubble_s_mm: float = 0.0  # ... at this arc length from the tip
    distractor: tuple = ()  # a second dark tube: ((x0, y0, z0), (x1, y1, z1), radius_mm), catheter frame


@dataclass(frozen=True)
class Board:
    """A checkerboard: ``nx × ny`` inner corners, square size, white plate margin.

    Board coordinates: inner corner (i, j) at (i·square, j·square, 0); the square cell
    (0, 0) (outside corner (0, 0)) is black; cell (ci, cj) is black when ci + cj is even.
    A ChArUco board (``kind`` "charuco") has the same squares and ArUco markers of side
    ``marker_mm`` from ``dictionary`` in the white ones (OpenCV's layout: inner corner
    ID k is (i, j) = (k mod nx, k div nx), as :meth:`object_points` orders them).
    """

    nx: int = 9
    ny: int = 6
    square_mm: float = 6.0
    margin_mm: float = 4.0
    kind: str = "chessboard"  # or "charuco"
    marker_mm: float = 0.0
    dictionary: str = ""

    def charuco(self):
        """The OpenCV ``CharucoBoard`` ((nx + 1) × (ny + 1) squares)."""
        import cv2

        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard((self.nx + 1, self.ny + 1), self.square_mm, self.marker_mm, d)

    def pattern(self, square_px: int = 200) -> np.ndarray:
        """The ChArUco squares and markers as an 8-bit image, about ``square_px`` per square (top left: the
        outer corner of cell (0, 0)); the first size from there that OpenCV draws (some marker/square
        ratios trip an assertion in ``generateImage``)."""
        import cv2

        cb = self.charuco()
        for sp in range(square_px, square_px + 64):
            try:
                return cb.generateImage(((self.nx + 1) * sp, (self.ny + 1) * sp), marginSize=0, borderBits=1)
            except cv2.error:
                continue
        raise ValueError(f"OpenCV cannot draw a ChArUco board of square {self.square_mm} mm and marker {self.marker_mm} mm")

    def object_points(self) -> np.ndarray:
        j, i = np.mgrid[0:self.ny, 0:self.nx]
        return np.stack([i.ravel() * self.square_mm, j.ravel() * self.square_mm, np.zeros(i.size)], axis=1)

    def plate_corners(self) -> np.ndarray:
        lo = -self.square_mm - self.margin_mm
        hx, hy = self.nx * self.square_mm + self.margin_mm, self.ny * self.square_mm + self.margin_mm
        return np.array([[lo, lo, 0], [hx, lo, 0], [hx, hy, 0], [lo, hy, 0]], float)


@dataclass
class RenderContext:
    """Per-rig precomputation: background textures, mirror polygon coverage, distortion maps."""

    tank: np.ndarray
    mirror_bg: np.ndarray
    mirror_alpha: np.ndarray
    frame_alpha: np.ndarray
    maps: tuple[np.ndarray, np.ndarray] | None
    wall: "FlatWall | None" = None  # refraction through a flat tank wall (None: the camera is in the medium)


_TEXTURES: dict = {}  # (h, w, scale, coarse noise bytes) → texture: a wide blur is a rig's costliest step, often repeated


def _smooth_texture(h, w, scale_px, rng) -> np.ndarray:
    """A smooth unit-σ texture (h, w) from ``rng``'s coarse noise (read-only: reused for the same noise and size)."""
    import cv2

    gh, gw = max(2, int(np.ceil(h / scale_px)) + 2), max(2, int(np.ceil(w / scale_px)) + 2)
    coarse = rng.standard_normal((gh, gw)).astype(np.float32)
    key = (h, w, float(scale_px), coarse.tobytes())
    if key not in _TEXTURES:
        big = cv2.resize(coarse, (int(gw * scale_px), int(gh * scale_px)), interpolation=cv2.INTER_CUBIC)[:h, :w]
        big = cv2.GaussianBlur(big, (0, 0), scale_px / 3)
        big = big / max(float(big.std()), 1e-6)
        big.flags.writeable = False
        if len(_TEXTURES) >= 8:  # a few rigs' worth (2.9 MB each at 1000 × 720)
            _TEXTURES.pop(next(iter(_TEXTURES)))
        _TEXTURES[key] = big
    return _TEXTURES[key]


def _block_mean(canvas: np.ndarray, ss: int) -> np.ndarray:
    """The mean of each ``ss × ss`` block of an 8-bit canvas (float64; exactly ``reshape(…).mean(axis=(1, 3))``:
    the integer block sums are exact, then divided by ss²)."""
    import cv2

    sums = cv2.boxFilter(canvas, cv2.CV_32S, (ss, ss), anchor=(0, 0), normalize=False, borderType=cv2.BORDER_CONSTANT)
    return sums[::ss, ::ss] / (ss * ss)


def polygon_coverage(poly, h, w, ss=4, thickness: float | None = None) -> np.ndarray:
    """Anti-aliased coverage (h, w) of a filled polygon (or, with ``thickness``, its outline) in ideal pixels."""
    cov = np.zeros((h, w), np.float32)
    box = _coverage_box(poly, h, w, ss, thickness)
    if box is not None:
        x0, y0, c = box
        cov[y0:y0 + c.shape[0], x0:x0 + c.shape[1]] = c
    return cov


def _coverage_box(poly, h, w, ss=4, thickness: float | None = None):
    """:func:`polygon_coverage` on the polygon's bounding box only (zero outside it): (x0, y0, coverage float32),
    or None where the box misses the image."""
    import cv2

    poly = np.asarray(poly, float)
    lo = np.floor(poly.min(0) - (thickness or 0) - 2).astype(int)
    hi = np.ceil(poly.max(0) + (thickness or 0) + 2).astype(int)
    x0, y0 = max(lo[0], 0), max(lo[1], 0)
    x1, y1 = min(hi[0], w), min(hi[1], h)
    if x1 <= x0 or y1 <= y0:
        return None
    canvas = np.zeros(((y1 - y0) * ss, (x1 - x0) * ss), np.uint8)
    pts = ((poly - [x0, y0] + 0.5) * ss - 0.5)
    pts_i = np.round(pts * 16).astype(np.int32).reshape(-1, 1, 2)
    if thickness is None:
        cv2.fillPoly(canvas, [pts_i], 255, lineType=cv2.LINE_8, shift=4)
    else:
        cv2.polylines(canvas, [pts_i], True, 255, thickness=max(1, int(round(thickness * ss))), lineType=cv2.LINE_8, shift=4)
    return x0, y0, (_block_mean(canvas, ss) / 255.0).astype(np.float32)


def clutter_layer(h, w, count, size_px, rng) -> np.ndarray:
    """Dark clutter (h, w) in [0, 1]: ``count`` blobs (ellipses 0.25–2.5 × ``size_px`` across) and
    thin curved lines (cables, scratches: 0.15–0.4 × ``size_px`` wide), anti-aliased and slightly blurred."""
    import cv2

    ss = 4
    canvas = np.zeros((h * ss, w * ss), np.uint8)
    for k in range(int(count)):
        c = rng.uniform([0, 0], [w, h])
        if k % 3 == 2:  # a curved line
            L = rng.uniform(3, 10) * size_px
            ang = rng.uniform(0, np.pi)
            bend = rng.uniform(-1, 1) / max(L, 1)
            t = np.linspace(-0.5, 0.5, 40) * L
            th = ang + bend * t
            pts = c + np.stack([np.cumsum(np.cos(th)), np.cumsum(np.sin(th))], 1) * (L / 40)
            width = max(1, int(round(rng.uniform(0.15, 0.4) * size_px * ss)))
            cv2.polylines(canvas, [np.round(pts * ss).astype(np.int32).reshape(-1, 1, 2)], False, 255, width, cv2.LINE_8)
        else:  # a blob
            ax = rng.uniform(0.125, 1.25, 2) * size_px
            cv2.ellipse(canvas, (int(c[0] * ss), int(c[1] * ss)), (max(1, int(ax[0] * ss)), max(1, int(ax[1] * ss))),
                        float(rng.uniform(0, 180)), 0, 360, 255, -1, cv2.LINE_8)
    cov = _block_mean(canvas, ss).astype(np.float32) / 255.0
    return cv2.GaussianBlur(cov, (0, 0), 0.7)


def _mount_corners_cath(scene: Scene) -> np.ndarray:
    hx, hy = scene.mount_half_mm
    zz = [-scene.mount_height_mm, 0.0]
    return np.array([[sx * hx, sy * hy, z] for sx in (-1, 1) for sy in (-1, 1) for z in zz], float)


def _hull(pts) -> np.ndarray:
    import cv2

    return cv2.convexHull(np.asarray(pts, np.float32).reshape(-1, 1, 2)).reshape(-1, 2).astype(float)


def prepare(rig: Rig, scene: Scene, seed: int, wall: "FlatWall | None" = None) -> RenderContext:
    """Textures, mirror polygon and distortion maps shared by all images of one rig."""
    cam = rig.camera
    h, w = cam.height, cam.width
    rng = np.random.default_rng(seed)
    tank = scene.background_dn + scene.texture_dn * _smooth_texture(h, w, scene.texture_scale_px, rng)
    yy = np.linspace(-1, 1, h, dtype=np.float32)[:, None]
    tank = tank + 0.5 * scene.texture_dn * yy  # a faint vertical light gradient
    mbg = scene.mirror_background_dn + scene.texture_dn * _smooth_texture(h, w, scene.texture_scale_px * 1.5, rng)
    if scene.clutter_count > 0 and scene.clutter_dn > 0:  # drawn last: without clutter the textures are unchanged
        tank = tank - scene.clutter_dn * clutter_layer(h, w, scene.clutter_count, scene.clutter_size_px, rng)
        mbg = mbg - scene.clutter_dn * clutter_layer(h, w, scene.clutter_count, scene.clutter_size_px, rng)
    poly = cam.project_ideal(rig.mirror.corners() if wall is None else wall.apparent(rig.mirror.corners()))
    ma = polygon_coverage(poly, h, w)
    fa = polygon_coverage(poly, h, w, thickness=scene.frame_width_px)
    maps = None
    if cam.has_distortion:
        ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
        ideal = cam.undistort(np.stack([xs.ravel(), ys.ravel()], axis=1))
        maps = (ideal[:, 0].reshape(h, w).astype(np.float32), ideal[:, 1].reshape(h, w).astype(np.float32))
    return RenderContext(tank.astype(np.float32), mbg.astype(np.float32), ma, fa, maps, wall)


def _grid_pairs(lo, hi, ss, w, h):
    """All (box, sample) pairs of per-box ss-grids: ``lo``, ``hi`` (B, 2) boxes in ideal pixels."""
    k0 = np.ceil((lo + 0.5) * ss - 0.5).astype(np.int64)
    k1 = np.floor((hi + 0.5) * ss - 0.5).astype(np.int64)
    k0 = np.maximum(k0, 0)
    k1 = np.minimum(k1, np.array([w * ss - 1, h * ss - 1]))
    nx = np.maximum(k1[:, 0] - k0[:, 0] + 1, 0)
    ny = np.maximum(k1[:, 1] - k0[:, 1] + 1, 0)
    cnt = nx * ny
    idx = np.repeat(np.arange(len(lo)), cnt)
    off = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    oy, ox = np.divmod(off, np.maximum(nx, 1)[idx])
    kx = k0[:, 0][idx] + ox
    ky = k0[:, 1][idx] + oy
    return idx, kx, ky


def _splat(kx, ky, val, depth, ss, w, h, distinct: bool = False):
    """Z-buffer the samples (nearest wins) and block-average to pixels; returns (x0, y0, alpha, value).
    ``distinct``: the samples are in distinct cells (one grid), each its cell's own."""
    if kx.size == 0:
        return None
    X0, Y0 = int(kx.min() // ss), int(ky.min() // ss)
    X1, Y1 = int(kx.max() // ss) + 1, int(ky.max() // ss) + 1
    Ws, Hs = (X1 - X0) * ss, (Y1 - Y0) * ss
    lin = (ky - Y0 * ss) * Ws + (kx - X0 * ss)
    sel = slice(None) if distinct else _nearest(lin, depth, Hs * Ws)
    cov = np.zeros(Hs * Ws, np.float32)
    vc = np.zeros(Hs * Ws, np.float32)
    cov[lin[sel]] = 1.0
    vc[lin[sel]] = val[sel]
    cov = cov.reshape(Y1 - Y0, ss, X1 - X0, ss).sum(axis=(1, 3))
    vsum = vc.reshape(Y1 - Y0, ss, X1 - X0, ss).sum(axis=(1, 3))
    alpha = cov / (ss * ss)
    value = np.where(cov > 0, vsum / np.maximum(cov, 1), 0).astype(np.float32)
    return X0, Y0, alpha.astype(np.float32), value


def _nearest(lin, depth, n):
    """Per supersample cell ``lin`` (0 … n − 1) the sample of least ``depth``, the first of equals: the first of
    each cell in ``np.lexsort((depth, lin))`` order (the same samples, in cell order; without a sort)."""
    if np.isnan(depth).any():  # (NaN sorts last: the sort's own order)
        order = np.lexsort((depth, lin))
        first = np.ones(order.size, bool)
        first[1:] = lin[order][1:] != lin[order][:-1]
        return order[first]
    best = np.full(n, np.inf)
    np.minimum.at(best, lin, depth)
    cand = np.flatnonzero(depth == best[lin])
    first = np.full(n, lin.size)
    np.minimum.at(first, lin[cand], cand)
    return first[first < lin.size]


def tube_layer(K, X, s_mm, radius_mm, band_mm, scene: Scene, w, h, ss=None):
    """Rasterise a shaded tube around the camera-frame centreline ``X`` (S, 3) (or its reflection).

    Returns (x0, y0, alpha, value) for the ROI, or None when nothing is visible.
    """
    ss = ss or scene.supersample
    smp = tube_samples(K, X, s_mm, radius_mm, band_mm, scene, w, h, ss)
    return None if smp is None else _splat(*smp, ss, w, h)


def tube_samples(K, X, s_mm, radius_mm, band_mm, scene: Scene, w, h, ss=None, highlight: bool = True):
    """The supersamples (kx, ky, value, depth) that hit the tube around ``X`` (see :func:`tube_layer`): in each
    supersample cell the nearest (:func:`_front`), the only one a z-buffer can show."""
    ss = ss or scene.supersample
    X = np.asarray(X, float)
    s_mm = np.asarray(s_mm, float)
    f = float(K[0, 0])
    z = X[:, 2]
    p = X[:, :2] / z[:, None] * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
    r = f * radius_mm / z
    a, b = p[:-1], p[1:]
    rmax = np.maximum(r[:-1], r[1:])[:, None] + 1.0
    lo, hi = np.minimum(a, b) - rmax, np.maximum(a, b) + rmax
    idx, kx, ky = _grid_pairs(lo, hi, ss, w, h)
    if idx.size == 0:
        return None
    # per component (x, y) and per segment where the terms are (the same values as the (N, 2) forms)
    qx, qy = (kx + 0.5) / ss - 0.5, (ky + 0.5) / ss - 0.5
    d = b - a
    L2 = np.maximum(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1], 1e-12)[idx]
    Ax, Ay, Dx, Dy = a[:, 0][idx], a[:, 1][idx], d[:, 0][idx], d[:, 1][idx]
    traw = ((qx - Ax) * Dx + (qy - Ay) * Dy) / L2
    t = np.clip(traw, 0.0, 1.0)
    dvx, dvy = qx - (Ax + t * Dx), qy - (Ay + t * Dy)
    rho = np.hypot(dvx, dvy)
    ri = r[:-1][idx] + t * (r[1:] - r[:-1])[idx]
    # only samples within the tube's outline, or of the segments whose end caps they may hit, can be inside:
    # drop the rest of each segment's box before the surface, cap and shading terms (the same samples result)
    cap_mm = float(scene.tip_cap_mm)
    caps = np.zeros(len(X) - 1, bool)  # the segments whose samples may hit an end cap
    caps[[0, -1]] = True
    if cap_mm > 0:
        caps |= s_mm[1:] >= s_mm[-1] - cap_mm - radius_mm
    inner = rho < ri
    keep = inner | caps[idx]
    keep &= ~_outranked(kx, ky, 1e3 * np.abs(traw - t), inner & ~_near_ends(s_mm, cap_mm, radius_mm, caps)[idx], z, radius_mm) | caps[idx]
    keep = np.flatnonzero(keep)
    idx, kx, ky, qx, qy, Dx, Dy, traw, t, dvx, dvy, rho, ri = (
        v[keep] for v in (idx, kx, ky, qx, qy, Dx, Dy, traw, t, dvx, dvy, rho, ri))
    u = np.clip(rho / ri, 0, 1)
    cosn = np.sqrt(1.0 - u * u)
    # the 3D surface point of each sample (axis foot + in-plane offset + depth towards the camera)
    X3 = X[idx] + t[:, None] * (X[idx + 1] - X[idx])
    zf = X3[:, 2] / f
    P3 = X3 + np.stack([dvx * zf, dvy * zf, -radius_mm * cosn], axis=1)
    t3 = G.unit(np.diff(X, axis=0))
    t_end, t_start = t3[-1], -t3[0]
    X_end = X[-1]
    if cap_mm > 0:  # a rounded tip: the body ends cap_mm before the apex X[-1]
        X_end, t_end = _cap_base(X, s_mm, cap_mm)
    # past the flat ends there is no tube: only the segments within 2r of an end can reach past its plane
    # (a J-hook's shaft lies beyond its tip's plane, a tube cannot bend tighter than its radius)
    s_seg = s_mm[idx]
    near_end = s_mm[idx + 1] >= s_mm[-1] - float(scene.tip_cap_mm) - 2.0 * radius_mm
    near_base = s_seg <= s_mm[0] + 2.0 * radius_mm
    beyond = (near_end & ((P3 - X_end) @ t_end > 0)) | (near_base & ((P3 - X[0]) @ t_start > 0))
    body = (rho < ri) & ~beyond
    # flat end caps: exact ray / end-disk intersection, for the samples of the end segments
    ray = np.stack([(qx - K[0, 2]) / K[0, 0], (qy - K[1, 2]) / K[1, 1], np.ones(len(qx))], axis=1)
    cap = np.zeros(len(qx), bool)
    cap_depth = np.full(len(qx), np.inf)
    cap_shade = None
    ends = ((0, X[0], t_start),) if cap_mm > 0 else ((0, X[0], t_start), (len(X) - 2, X[-1], t_end))
    if cap_mm > 0:
        m = s_mm[idx + 1] >= s_mm[-1] - cap_mm - radius_mm
        lam, cosn_cap = _ellipsoid_hit(ray[m], X_end, t_end, radius_mm, cap_mm)
        cm = np.flatnonzero(m)[np.isfinite(lam)]
        cap[cm] = True
        cap_depth[cm] = lam[np.isfinite(lam)]
        cap_shade = np.zeros(len(qx))
        cap_shade[cm] = cosn_cap[np.isfinite(lam)]
    for seg_i, Xe, te in ends:
        m = idx == seg_i
        den = ray[m] @ te
        lam = (Xe @ te) / np.where(np.abs(den) > 1e-12, den, np.nan)
        hit = np.linalg.norm(lam[:, None] * ray[m] - Xe, axis=1) < radius_mm
        hit &= np.isfinite(lam) & (lam > 0)
        cm = np.flatnonzero(m)[hit]
        cap[cm] = True
        cap_depth[cm] = np.minimum(cap_depth[cm], lam[hit])
    body_depth = np.where(body, P3[:, 2], np.inf)
    use_cap = cap & (cap_depth < body_depth)
    inside = body | cap
    depth = np.where(use_cap, cap_depth, body_depth)
    # a sample's own segment is the one it projects onto (unclipped foot): rank the clipped pairs of the
    # neighbouring segments behind it, else a tube heading towards the camera shows their shading
    depth = depth + np.where(use_cap, 0.0, 1e3 * np.abs(traw - t))
    w_ = _front(kx, ky, depth, np.flatnonzero(inside))
    idx, kx, ky, t, u, cosn, Dx, Dy, dvx, dvy, use_cap, depth = (
        v[w_] for v in (idx, kx, ky, t, u, cosn, Dx, Dy, dvx, dvy, use_cap, depth))
    side = np.sign(Dx * dvy - Dy * dvx)
    val = scene.tube_dn + scene.tube_shade_dn * cosn + scene.specular_dn * np.exp(-((side * u - 0.4) / 0.15) ** 2)
    if highlight and scene.highlight_dn > 0:
        val = val + scene.highlight_dn * np.exp(-((side * u - scene.highlight_offset) / scene.highlight_width) ** 2)
    s_pair = s_mm[idx] + t * (s_mm[idx + 1] - s_mm[idx])
    bands = _bands(band_mm)
    if bands.size:
        inb = ((s_pair[:, None] >= bands[None, :, 0]) & (s_pair[:, None] <= bands[None, :, 1])).any(1)
        coil = scene.coil_dn + 0.6 * scene.tube_shade_dn * cosn + scene.coil_stripe_dn * np.cos(
            2 * np.pi * s_pair / scene.coil_stripe_pitch_mm)
        val = np.where(inb, coil, val)
    cap_val = scene.tube_dn + (0.5 * scene.tube_shade_dn if cap_shade is None else scene.tube_shade_dn * cap_shade[w_])
    val = np.where(use_cap, cap_val, val)
    return kx, ky, val.astype(np.float32), depth


def _near_ends(s_mm, cap_mm, radius_mm, caps) -> np.ndarray:
    """The segments whose samples an end plane may cut, or that may hit a cap (those of :func:`tube_samples`)."""
    return caps | (s_mm[1:] >= s_mm[-1] - cap_mm - 2.0 * radius_mm) | (s_mm[:-1] <= s_mm[0] + 2.0 * radius_mm)


def _outranked(kx, ky, pen, sure, z, radius_mm) -> np.ndarray:
    """Samples that cannot be their cell's nearest: every tube body sample's depth is its surface point's z (within
    [min z − r, max z] of the centreline ``z``) plus its rank penalty ``pen`` (:func:`tube_samples`), so a sample whose
    least possible depth exceeds the greatest possible depth of a ``sure`` sample (one surely inside, of a segment
    no end cuts) in its cell loses to it (1 mm margins: far beyond rounding)."""
    if not sure.any():
        return np.zeros(kx.size, bool)
    x0, y0 = int(kx.min()), int(ky.min())
    wc = int(kx.max()) - x0 + 1
    cell = (ky - y0) * wc + (kx - x0)
    least = np.full((int(ky.max()) - y0 + 1) * wc, np.inf)
    np.minimum.at(least, cell[sure], pen[sure])
    lo, hi = float(z.min()) - radius_mm - 1.0, float(z.max()) + 1.0
    return pen + lo > least[cell] + hi


def _front(kx, ky, depth, m):
    """The samples ``m`` (sorted indices) that are the z-buffer's choice in their supersample cell (least depth, the
    first of equals: :func:`_nearest`), sorted: the others can never show, whatever else is drawn in the layer
    (a later part's sample wins a cell only by a smaller depth), so they are not shaded. All ``m`` if a depth is NaN."""
    if m.size == 0 or np.isnan(depth[m]).any():
        return m
    kxm, kym = kx[m], ky[m]
    x0, y0 = int(kxm.min()), int(kym.min())
    wc = int(kxm.max()) - x0 + 1
    lin = (kym - y0) * wc + (kxm - x0)
    return m[np.sort(_nearest(lin, depth[m], (int(kym.max()) - y0 + 1) * wc))]


def sphere_samples(K, C, radius_mm, w, h, ss, shade):
    """The supersamples (kx, ky, value, depth) of a sphere (camera frame centre ``C``): exact ray hits;
    ``shade(cosn)`` the value from |cos| of the incidence."""
    C = np.asarray(C, float)
    f = float(K[0, 0])
    c = C[:2] / C[2] * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
    rp = f * radius_mm / C[2] + 2.0
    _, kx, ky = _grid_pairs((c - rp)[None], (c + rp)[None], ss, w, h)
    if kx.size == 0:
        return None
    ray = np.stack([((kx + 0.5) / ss - 0.5 - K[0, 2]) / K[0, 0], ((ky + 0.5) / ss - 0.5 - K[1, 2]) / K[1, 1], np.ones(kx.size)], 1)
    a = (ray * ray).sum(1)
    b = ray @ C
    disc = b * b - a * (C @ C - radius_mm ** 2)
    hit = disc > 0
    lam = (b[hit] - np.sqrt(disc[hit])) / a[hit]
    nrm = G.unit(lam[:, None] * ray[hit] - C)
    cosn = np.abs((nrm * G.unit(ray[hit])).sum(1))
    return kx[hit], ky[hit], shade(cosn).astype(np.float32), lam


def scene_objects(rig: Rig, Xc, s_mm, radius_mm, scene: Scene) -> dict:
    """Camera-frame points of the extra objects that are not tied to the tube's own frame: the bubble's
    centre (beside the tube as the real camera sees it) and the second tube's ends; reflect them for the mirror."""
    out = {}
    if scene.bubble_radius_mm > 0:
        sb = s_mm[-1] - scene.bubble_s_mm
        Xb = np.array([np.interp(sb, s_mm, Xc[:, k]) for k in range(3)])
        side = G.unit(np.cross(G.unit(Xc[-1] - Xc[-2]), Xb))
        out["bubble"] = (Xb + (radius_mm + 0.6 * scene.bubble_radius_mm) * side)[None]
    if scene.distractor:
        out["distractor"] = rig.to_cam(np.asarray(scene.distractor[:2], float))
    return out


def _extras_samples(K, Xc, s_mm, radius_mm, scene: Scene, w, h, ss, objs):
    """Samples of the scene's extra objects around the (camera-frame) tube ``Xc``: a guide wire out of the
    tip, a tip bulb, and the ``objs`` of :func:`scene_objects` (a bubble, a second dark tube) in this view's frame."""
    out = []
    t_end = G.unit(Xc[-1] - Xc[-2])
    if scene.wire_mm > 0:
        dl = np.linspace(-2 * radius_mm, scene.wire_mm, 40)
        out.append(tube_samples(K, Xc[-1] + dl[:, None] * t_end, dl - dl[0], scene.wire_radius_mm, None,
                                replace(scene, tip_cap_mm=0.0), w, h, ss, highlight=False))
    if scene.bulb_radius_mm > 0:
        C = Xc[-1] + (scene.bulb_overhang_mm - scene.bulb_radius_mm) * t_end
        out.append(sphere_samples(K, C, scene.bulb_radius_mm, w, h, ss, lambda c: scene.tube_dn + scene.tube_shade_dn * c))
    if "bubble" in objs:
        out.append(sphere_samples(K, objs["bubble"][0], scene.bubble_radius_mm, w, h, ss, lambda c: 55.0 + 160.0 * c ** 4))
    if "distractor" in objs:
        P = np.linspace(objs["distractor"][0], objs["distractor"][1], 60)
        sd = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
        out.append(tube_samples(K, P, sd, float(scene.distractor[2]), None, replace(scene, tip_cap_mm=0.0), w, h, ss,
                                highlight=False))
    return [o for o in out if o is not None]


def scene_layer(K, Xc, s_mm, radius_mm, band_mm, scene: Scene, w, h, objs=None, ss=None):
    """The tube and the scene's extra objects (:func:`_extras_samples`) in one z-buffered layer."""
    ss = ss or scene.supersample
    parts = [tube_samples(K, Xc, s_mm, radius_mm, band_mm, scene, w, h, ss)]
    parts += _extras_samples(K, Xc, s_mm, radius_mm, scene, w, h, ss, objs or {})
    parts = [p for p in parts if p is not None]
    if not parts:
        return None
    return _splat(*(np.concatenate([p[k] for p in parts]) for k in range(4)), ss, w, h)


def _bands(band_mm) -> np.ndarray:
    """Coil bands as a (B, 2) array of arc-length ranges, mm: ``None`` (none), one (start, end) pair
    or a sequence of pairs (one per coil set)."""
    if band_mm is None:
        return np.zeros((0, 2))
    b = np.asarray(band_mm, float)
    return b.reshape(-1, 2)


def _cap_base(X, s_mm, cap_mm):
    """Centre and unit tangent of the base of a rounded tip ``cap_mm`` long (at arc length s_end − cap_mm)."""
    sb = s_mm[-1] - cap_mm
    Xb = np.array([np.interp(sb, s_mm, X[:, k]) for k in range(3)])
    j = int(np.clip(np.searchsorted(s_mm, sb), 1, len(s_mm) - 1))
    return Xb, G.unit(X[j] - X[j - 1])


def _ellipsoid_hit(ray, Xb, tb, radius_mm, cap_mm):
    """First hit (depth λ along rays λ·ray with ray_z = 1, and |cos| of the incidence) of rays with the
    front half (beyond the base plane) of the tip cap: an ellipsoid centred at ``Xb`` with semi-axis
    ``cap_mm`` along ``tb`` and ``radius_mm`` across (a hemisphere when they are equal). NaN: no hit."""
    M = np.eye(3) / radius_mm ** 2 + (1.0 / cap_mm ** 2 - 1.0 / radius_mm ** 2) * np.outer(tb, tb)
    a = np.einsum("ni,ij,nj->n", ray, M, ray)
    b = ray @ (M @ Xb)
    c = Xb @ M @ Xb - 1.0
    disc = b * b - a * c
    lam = np.where(disc >= 0, (b - np.sqrt(np.maximum(disc, 0))) / a, np.nan)
    P = lam[:, None] * ray
    front = ((P - Xb) @ tb >= 0) & (lam > 0)
    lam = np.where(front, lam, np.nan)
    nrm = G.unit(np.nan_to_num(P - Xb) @ M)
    cosn = np.abs((nrm * G.unit(ray)).sum(1))
    return lam, cosn


def board_layer(K, Hmat, board: Board, scene: Scene, w, h, wall: "FlatWall | None" = None, pose=None, ss=None):
    """Rasterise a checkerboard plate through the homography ``Hmat`` (board mm → ideal pixels), or,
    behind a ``wall``, by tracing each sample's refracted ray onto the board plane ``pose`` (R, t)."""
    ss = ss or scene.supersample
    pc = board.plate_corners()[:, :2]
    if wall is None:
        ph = G.to_h(pc) @ Hmat.T
        pp = ph[:, :2] / ph[:, 2:3]
    else:
        Rb, tb = pose
        pp = G.project(K, None, wall.apparent(board.plate_corners() @ Rb.T + tb))
    lo, hi = pp.min(0)[None] - 1, pp.max(0)[None] + 1
    _, kx, ky = _grid_pairs(lo, hi, ss, w, h)
    if kx.size == 0:
        return None
    q = np.stack([(kx + 0.5) / ss - 0.5, (ky + 0.5) / ss - 0.5, np.ones(kx.size)], axis=1)
    if wall is None:
        bq = q @ np.linalg.inv(Hmat).T
        bu, bv = bq[:, 0] / bq[:, 2], bq[:, 1] / bq[:, 2]
    else:
        o, v = wall.trace(q @ np.linalg.inv(K).T)
        nb = Rb[:, 2]
        lam = ((tb - o) @ nb) / (v @ nb)
        Xb = (o + lam[:, None] * v - tb) @ Rb
        bu, bv = Xb[:, 0], Xb[:, 1]
    sq, mg = board.square_mm, board.margin_mm
    on_plate = (bu >= -sq - mg) & (bu <= board.nx * sq + mg) & (bv >= -sq - mg) & (bv <= board.ny * sq + mg)
    in_sq = (bu >= -sq) & (bu <= board.nx * sq) & (bv >= -sq) & (bv <= board.ny * sq)
    if board.kind == "charuco":  # squares and markers from OpenCV's own drawing (edges on its pixel grid)
        pat = _charuco_pattern(board)
        ppm = (pat.shape[1] / (board.nx + 1)) / sq
        px = np.clip(np.floor((bu + sq) * ppm).astype(np.int64), 0, pat.shape[1] - 1)
        py = np.clip(np.floor((bv + sq) * ppm).astype(np.int64), 0, pat.shape[0] - 1)
        black = (pat[py, px] < 128) & in_sq
    else:
        ci = np.floor(bu / sq).astype(np.int64) + 1
        cj = np.floor(bv / sq).astype(np.int64) + 1
        black = ((ci + cj) % 2 == 0) & in_sq
    val = np.where(black, scene.board_black_dn, np.where(in_sq, scene.board_white_dn, scene.board_plate_dn)).astype(np.float32)
    m = on_plate
    return _splat(kx[m], ky[m], val[m], np.zeros(int(m.sum())), ss, w, h, distinct=True)  # (one box's grid)


_PATTERNS: dict = {}


def _charuco_pattern(board: Board) -> np.ndarray:
    key = (board.nx, board.ny, board.square_mm, board.marker_mm, board.dictionary)
    if key not in _PATTERNS:
        _PATTERNS[key] = board.pattern()
    return _PATTERNS[key]


def _app(ctx: RenderContext, X):
    """Camera-frame points as a pinhole sees them behind the context's wall (unchanged without one)."""
    return X if ctx.wall is None else ctx.wall.apparent(X)


def _composite(img, layer, gain=1.0, clip_alpha=None):
    if layer is None:
        return
    x0, y0, alpha, value = layer
    hh, ww = alpha.shape
    y1, x1 = min(y0 + hh, img.shape[0]), min(x0 + ww, img.shape[1])
    alpha, value = alpha[: y1 - y0, : x1 - x0], value[: y1 - y0, : x1 - x0]
    if clip_alpha is not None:
        alpha = alpha * clip_alpha[y0:y1, x0:x1]
    sub = img[y0:y1, x0:x1]
    img[y0:y1, x0:x1] = sub * (1 - alpha) + gain * value * alpha


def _poly_layer(poly, value, w, h):
    """A filled polygon's layer on its bounding box (compositing leaves the pixels of zero coverage unchanged)."""
    box = _coverage_box(poly, h, w)
    if box is None:
        return None
    x0, y0, cov = box
    return x0, y0, cov, np.full(cov.shape, value, np.float32)


def board_homographies(rig: Rig, board: Board, R_board, t_board):
    """Homographies (direct, mirror) from board (mm) to ideal pixels, for a board pose in the camera frame."""
    K = rig.camera.K
    Hd = K @ np.column_stack([R_board[:, 0], R_board[:, 1], t_board])
    M = rig.mirror.matrix
    Rm, tm = M[:3, :3] @ R_board, M[:3, :3] @ t_board + M[:3, 3]
    Hm = K @ np.column_stack([Rm[:, 0], Rm[:, 1], tm])
    return Hd, Hm


def compose(rig: Rig, scene: Scene, ctx: RenderContext, direct_layers, mirror_layers, mount: bool = True) -> np.ndarray:
    """Background + mirror (with reflected layers) + direct layers, in ideal pixels (float32)."""
    cam = rig.camera
    w, h = cam.width, cam.height
    img = ctx.tank.copy()
    mimg = ctx.mirror_bg.copy()
    K = cam.K
    if mount:
        mc = rig.to_cam(_mount_corners_cath(scene))
        _composite(mimg, _poly_layer(_hull(G.project(K, None, _app(ctx, rig.mirror.reflect(mc)))), scene.mount_dn, w, h))
    for lay in mirror_layers:
        _composite(mimg, lay)
    a = ctx.mirror_alpha
    img = img * (1 - a) + rig.mirror.reflectance * mimg * a
    img = img * (1 - ctx.frame_alpha) + scene.frame_dn * ctx.frame_alpha
    if mount:
        _composite(img, _poly_layer(_hull(G.project(K, None, _app(ctx, mc))), scene.mount_dn, w, h))
    for lay in direct_layers:
        _composite(img, lay)
    return img


def finish(rig: Rig, scene: Scene, ctx: RenderContext, ideal: np.ndarray, rng) -> np.ndarray:
    """Optical blur, lens distortion, shot + read noise, 8-bit quantisation."""
    import cv2

    img = cv2.GaussianBlur(ideal.astype(np.float32), (0, 0), scene.blur_sigma_px) if scene.blur_sigma_px > 0 else ideal
    if ctx.maps is not None:
        img = cv2.remap(img, ctx.maps[0], ctx.maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    g = scene.gain_e_per_dn
    e = rng.poisson(np.clip(img, 0, None).astype(np.float64) * g) / g if g > 0 else img
    e = e + rng.normal(0.0, scene.read_noise_dn, img.shape) if scene.read_noise_dn > 0 else e
    return np.clip(np.rint(e), 0, 255).astype(np.uint8)


def render_frame(rig: Rig, scene: Scene, ctx: RenderContext, X_cath, s_mm, radius_mm, band_mm, rng) -> np.ndarray:
    """One 8-bit catadioptric frame of the catheter whose centreline (catheter frame) is ``X_cath`` (S, 3)."""
    cam = rig.camera
    Xc = rig.to_cam(X_cath)
    objs = scene_objects(rig, Xc, np.asarray(s_mm, float), radius_mm, scene)
    direct = scene_layer(cam.K, _app(ctx, Xc), s_mm, radius_mm, band_mm, scene, cam.width, cam.height,
                         {k: _app(ctx, v) for k, v in objs.items()})
    mirror = scene_layer(cam.K, _app(ctx, rig.mirror.reflect(Xc)), s_mm, radius_mm, band_mm, scene, cam.width, cam.height,
                         {k: _app(ctx, rig.mirror.reflect(v)) for k, v in objs.items()})
    return finish(rig, scene, ctx, compose(rig, scene, ctx, [direct], [mirror]), rng)


def render_board(rig: Rig, scene: Scene, ctx: RenderContext, board: Board, R_board, t_board, rng) -> np.ndarray:
    """One 8-bit image of a checkerboard at pose (R, t) in the camera frame, seen directly and in the mirror."""
    cam = rig.camera
    Hd, Hm = board_homographies(rig, board, R_board, t_board)
    if ctx.wall is None:
        d = board_layer(cam.K, Hd, board, scene, cam.width, cam.height)
        m = board_layer(cam.K, Hm, board, scene, cam.width, cam.height)
    else:  # exact backward ray tracing through the wall onto the (real or virtual) board plane
        M = rig.mirror.matrix
        d = board_layer(cam.K, Hd, board, scene, cam.width, cam.height, ctx.wall, (R_board, t_board))
        m = board_layer(cam.K, Hm, board, scene, cam.width, cam.height, ctx.wall,
                        (M[:3, :3] @ R_board, M[:3, :3] @ t_board + M[:3, 3]))
    return finish(rig, scene, ctx, compose(rig, scene, ctx, [d], [m]), rng)


def board_faces(rig: Rig, R_board, t_board) -> tuple[bool, bool]:
    """Whether the printed face (board −z side) faces the camera, and the virtual camera (mirror view)."""
    nz = R_board[:, 2]
    to_cam = -t_board
    to_virt = rig.virtual_center() - t_board
    return bool(nz @ to_cam < 0), bool(nz @ to_virt < 0)


def illumination(h, w, gradient: float, vignetting: float, angle_rad: float) -> np.ndarray:
    """A smooth lighting field (h, w): a linear ramp of ±``gradient`` across the image along
    ``angle_rad`` times a radial fall-off 1 − ``vignetting``·(r / r_corner)² (uneven light of a photo)."""
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    u = ((xx - (w - 1) / 2) * np.cos(angle_rad) + (yy - (h - 1) / 2) * np.sin(angle_rad)) / (0.5 * np.hypot(w, h))
    r2 = ((xx - (w - 1) / 2) ** 2 + (yy - (h - 1) / 2) ** 2) / (0.25 * (w * w + h * h))
    return ((1 + gradient * u) * (1 - vignetting * r2)).astype(np.float32)


def render_photo(rig: Rig, scene: Scene, ctx: RenderContext, board: Board, R_board, t_board, rng,
                 gradient: float = 0.0, vignetting: float = 0.0) -> np.ndarray:
    """A photo of a hand-held board seen directly only (no mirror: intrinsics calibration), under
    uneven light (:func:`illumination`, at a random angle), then blur, distortion and noise."""
    cam = rig.camera
    Hd, _ = board_homographies(rig, board, R_board, t_board)
    img = ctx.tank.copy()
    _composite(img, board_layer(cam.K, Hd, board, scene, cam.width, cam.height))
    img = img * illumination(cam.height, cam.width, gradient, vignetting, float(rng.uniform(0, 2 * np.pi)))
    return finish(rig, scene, ctx, img, rng)
