"""Rig calibration from checkerboard images seen directly and in the mirror (paper Sec. V-B).

Recipe (Gluckman & Nayar 2001; Takahashi et al. CVPR 2012; Hesch et al. ECCV 2010):

1. Find both boards in each image (``findChessboardCornersSB`` twice, masking the first).
2. Give the corners physical IDs. The square cell outside corner (0, 0) is black, which
   fixes the board's i axis; the handedness of the grid in the image fixes the j axis:
   seen directly the grid is right-handed (cross(∂i, ∂j) > 0 in image coordinates), seen
   in the mirror it is left-handed — mirrored corner order comes out reversed.
3. Planar PnP (IPPE, both solutions) on each view with the long-lens intrinsics guess.
   The mirrored board is fitted as a proper pose of the reflected board, R_v = (I − 2nnᵀ)R
   diag(1, 1, −1). **Pairing check**: for each of the 4 row/column reversals of the mirror
   corners (and each IPPE solution) the differences X_i − X'_i of each corner and its
   reflection must all be parallel (to n); the most consistent one is kept and compared
   with the colour/handedness IDs. Which detection is direct is decided by requiring the
   real board and the camera on the same side of the mirror.
4. Initial mirror: n is the eigenvector of R_v R_dᵀ ≈ I − 2nnᵀ with eigenvalue −1,
   d = mean nᵀ(X + X')/2.
5. Joint refinement (``scipy.optimize.least_squares``) of every board pose, the mirror
   (n as two angles, d) and, optionally, the focal length and k1, on the direct + mirrored
   reprojection errors. With a long lens the principal point, aspect ratio, tangential and
   higher radial terms are unobservable and stay fixed.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from . import _geometry as G
from .render import Board


class BoardNotFound(Exception):
    """Raised when an image does not show the board both directly and in the mirror."""


@dataclass
class ViewPair:
    """The corners of one board image, with physical IDs, for the direct and the mirror view."""

    direct_px: np.ndarray  # (N, 2)
    mirror_px: np.ndarray  # (N, 2)
    consistency: float  # scatter of the reflection directions (0 for perfect)
    ids_verified: bool  # the consistency test picked the colour/handedness IDs
    R0: np.ndarray = field(default=None)  # initial board pose (camera frame)
    t0: np.ndarray = field(default=None)
    n0: np.ndarray = field(default=None)  # initial mirror normal from this image
    d0: float = 0.0


@dataclass
class Calibration:
    """Result of :func:`calibrate_rig`."""

    K: np.ndarray
    dist: np.ndarray
    normal: np.ndarray
    d: float
    R_boards: np.ndarray  # (B, 3, 3)
    t_boards: np.ndarray  # (B, 3)
    rms_direct_px: float
    rms_mirror_px: float
    rms_per_image_px: np.ndarray  # (B, 2) direct, mirror
    consistency: np.ndarray  # (B,)
    ids_verified: np.ndarray  # (B,)
    n_iterations: int
    success: bool
    sigma: dict = field(default_factory=dict)  # 1σ of the estimated intrinsics ('f_px', 'k1', 'k2') from the Jacobian
    notes: list = field(default_factory=list)  # e.g. distortion terms fixed again because the boards did not determine them
    mirror_corners_px: list = field(default_factory=list)  # (N, 2) mirror-view corners of each image used (observed px)
    rig_cov: np.ndarray | None = None  # (q, q) covariance of the rig parameters ``rig_names`` (:func:`calibrate_rig`)
    rig_names: tuple = ()  # log_f?, k1?, k2?, mirror_theta, mirror_phi, mirror_d, reg_rv0..2, reg_t0..2 (the last board)
    rig_x: np.ndarray | None = None  # (q,) their values at the solution


_REUSE: dict | None = None  # within :func:`reuse_detections`: (image bytes digest, arguments) → corners


@contextmanager
def reuse_detections():
    """Within this block :func:`find_boards` on an image of the same bytes, board and arguments returns (copies of)
    the corners it found before instead of detecting again: for studies and tests that calibrate the same
    rendered images under several models. Nested blocks share the outermost one's store."""
    global _REUSE
    outer = _REUSE
    _REUSE = {} if outer is None else outer
    try:
        yield
    finally:
        _REUSE = outer


def find_boards(img: np.ndarray, board: Board, max_boards: int = 2, work_px: int = 500) -> list[np.ndarray]:
    """Up to ``max_boards`` checkerboards (corners (N, 2), detector order): the direct and the mirrored one (see
    :func:`_find_boards`; inside :func:`reuse_detections` an identical image's earlier result)."""
    if _REUSE is None:
        return _find_boards(img, board, max_boards, work_px)
    import hashlib

    a = np.ascontiguousarray(img)
    key = (hashlib.blake2b(a.tobytes(), digest_size=20).hexdigest(), a.shape, a.dtype.str, board, max_boards, work_px)
    if key not in _REUSE:
        _REUSE[key] = _find_boards(a, board, max_boards, work_px)
    return [c.copy() for c in _REUSE[key]]


def _find_boards(img: np.ndarray, board: Board, max_boards: int = 2, work_px: int = 500) -> list[np.ndarray]:
    """Up to ``max_boards`` checkerboards (corners (N, 2), detector order): the direct and the mirrored one.

    Each board is detected on the image area-downscaled to about ``work_px`` on its long side,
    then re-detected on the full-resolution crop around it (falling back to the full image); a
    ``cornerSubPix`` refinement is kept where it makes the corners fit a plane better. No ``CALIB_CB_NORMALIZE_IMAGE``: its histogram equalisation loses boards
    on unevenly lit photos. The first board found is masked out before looking for the second.
    """
    import cv2

    work = np.array(img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), copy=True)
    if board.kind == "charuco":
        return find_charuco(work, board, max_boards)
    fill = int(np.median(work))
    found = []
    for _ in range(max_boards):
        c = _detect_board(work, board, max(1, int(max(work.shape) // work_px)))
        if c is None:
            break
        found.append(c)
        g = c.reshape(board.ny, board.nx, 2)
        di, dj = g[0, -1] - g[0, 0], g[-1, 0] - g[0, 0]
        ext = [g[0, 0] - (di / (board.nx - 1) + dj / (board.ny - 1)) * 2.5, g[0, -1] + (di / (board.nx - 1) - dj / (board.ny - 1)) * 2.5,
               g[-1, -1] + (di / (board.nx - 1) + dj / (board.ny - 1)) * 2.5, g[-1, 0] - (di / (board.nx - 1) - dj / (board.ny - 1)) * 2.5]
        cv2.fillConvexPoly(work, np.round(np.array(ext)).astype(np.int32), fill)
    return found



def _sb(img, board: Board, exhaustive: bool = True):
    import cv2

    flags = cv2.CALIB_CB_ACCURACY | (cv2.CALIB_CB_EXHAUSTIVE if exhaustive else 0)
    ok, c = cv2.findChessboardCornersSB(img, (board.nx, board.ny), flags=flags)
    return c.reshape(-1, 2).astype(float) if ok else None


def _detect_board(work: np.ndarray, board: Board, scale: int) -> np.ndarray | None:
    """One board: coarse detection at 1/``scale``, detection on the full-resolution crop around it,
    then ``cornerSubPix`` (half-window 0.3 square) on the full image."""
    import cv2

    h, w = work.shape
    c = None
    if scale > 1:
        small = cv2.resize(work, (w // scale, h // scale), interpolation=cv2.INTER_AREA)
        c = _sb(small, board)
        if c is not None:
            c = (c + 0.5) * scale - 0.5
            sq = _square_px(c, board)
            x0, y0 = np.maximum(np.floor(c.min(0) - 1.5 * sq).astype(int), 0)
            x1, y1 = np.minimum(np.ceil(c.max(0) + 1.5 * sq).astype(int) + 1, [w, h])
            crop = np.ascontiguousarray(work[y0:y1, x0:x1])
            fine = _sb(crop, board, exhaustive=False)
            fine = fine if fine is not None else _sb(crop, board)
            c = fine + [x0, y0] if fine is not None else c
    if c is None:
        c = _sb(work, board)
    if c is None:
        return None
    return _refine(work, c, board)


def _win_frac(board: Board) -> float:
    """``cornerSubPix`` half-window in squares: 0.3, or on a ChArUco board up to 0.9 of the white gap
    between a corner and the nearest marker (a marker's edges inside the window bias the corner)."""
    if board.kind != "charuco":
        return 0.3
    return min(0.3, 0.9 * (board.square_mm - board.marker_mm) / (2 * board.square_mm))


def _refine(work: np.ndarray, c: np.ndarray, board: Board) -> np.ndarray:
    """``cornerSubPix`` (half-window 0.3 square) on the full image, kept where it makes the corners fit a plane better."""
    import cv2

    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 40, 1e-3)
    win = max(2, int(round(_win_frac(board) * _square_px(c, board))))
    sub = cv2.cornerSubPix(work, c.astype(np.float32).reshape(-1, 1, 2), (win, win), (-1, -1), crit).reshape(-1, 2).astype(float)
    return sub if _planarity_px(sub, board) < _planarity_px(c, board) else c


def find_charuco(img: np.ndarray, board: Board, max_boards: int = 2) -> list[np.ndarray]:
    """A ChArUco board's corners in ID order (N, 2), seen directly and — with ``max_boards`` 2 — in the
    mirror: ArUco markers seen in a mirror are mirrored (they decode as nothing), so the mirror view is
    detected in the horizontally flipped image and its corners flipped back; the IDs are physical in
    both views, no colour rule needed. A view counts with at least half of its corners found; the
    others (a marker not decoded leaves its corners out) are predicted by the homography of the
    found ones and refined on the image (:func:`_complete_charuco`); the list holds the views found,
    direct first. ``cv2.aruco.CharucoDetector`` (OpenCV ≥ 4.7)."""
    import cv2

    cb = board.charuco()
    det = cv2.aruco.CharucoDetector(cb)
    markers = cv2.aruco.ArucoDetector(cb.getDictionary(), cv2.aruco.DetectorParameters())
    w = img.shape[1]
    found = []
    for flip in (False, True)[:max_boards]:
        work = np.ascontiguousarray(img[:, ::-1]) if flip else img
        mc, mids, _ = markers.detectMarkers(work)
        mc, mids = _one_board_markers(mc, mids, board)
        corners, ids, _, _ = det.detectBoard(work, markerCorners=mc, markerIds=mids)
        c = _complete_charuco(work, corners, ids, board)
        if c is None:
            if not flip:
                return found  # (no direct view: no view; a lone mirror view is not a pair)
            continue
        if flip:
            c[:, 0] = (w - 1) - c[:, 0]
        found.append(c)
    return found


def _complete_charuco(work, corners, ids, board: Board) -> np.ndarray | None:
    """All nx·ny corners (ID order) from the ones the detector interpolated: with at least half of
    them, the missing ones are predicted by the board's homography (board mm → px) and refined by
    ``cornerSubPix``; then all are refined as a chessboard's (:func:`_refine`). None with fewer."""
    import cv2

    N = board.nx * board.ny
    if ids is None or len(ids) < max(N // 2, 4):
        return None
    c = np.full((N, 2), np.nan)
    c[ids.ravel()] = np.asarray(corners, float).reshape(-1, 2)
    miss = np.isnan(c[:, 0])
    if miss.any():
        obj = board.object_points()[:, :2]
        H, _ = cv2.findHomography(obj[~miss], c[~miss], 0)
        if H is None:
            return None
        pred = cv2.perspectiveTransform(obj[miss].reshape(-1, 1, 2), H).reshape(-1, 2)
        win = max(2, int(round(_win_frac(board) * _square_px(np.where(miss[:, None], cv2.perspectiveTransform(obj.reshape(-1, 1, 2), H).reshape(-1, 2), c), board))))
        crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 40, 1e-3)
        c[miss] = cv2.cornerSubPix(work, pred.astype(np.float32).reshape(-1, 1, 2), (win, win), (-1, -1), crit).reshape(-1, 2)
    return _refine(work, c, board)


def _one_board_markers(mc, mids, board: Board):
    """The markers of the board this view shows: a few markers of the other (mirrored) view can decode
    by their symmetry — far from the board's other markers, or duplicating an ID — and are dropped
    (kept: within 0.75 board diagonals of the markers' median centre, the nearest of each ID)."""
    if mids is None or len(mids) == 0:
        return mc, mids
    quads = np.stack([np.asarray(m, float).reshape(4, 2) for m in mc])
    ctr = quads.mean(1)
    side_px = float(np.median(np.linalg.norm(np.diff(np.concatenate([quads, quads[:, :1]], 1), axis=1), axis=-1)))
    diag_px = side_px / board.marker_mm * board.square_mm * np.hypot(board.nx + 1, board.ny + 1)
    dist = np.linalg.norm(ctr - np.median(ctr, axis=0), axis=1)
    keep = {}
    for k in np.flatnonzero(dist < 0.75 * diag_px):
        i = int(mids.ravel()[k])
        if i not in keep or dist[k] < dist[keep[i]]:
            keep[i] = k
    sel = sorted(keep.values())
    return tuple(mc[k] for k in sel), mids[sel]


def _planarity_px(c, board: Board) -> float:
    """RMS distance of the corners from the best homography of the flat board: the self-check that
    picks the better of two corner estimates (no ground truth needed)."""
    import cv2

    obj = board.object_points()[:, :2]
    H, _ = cv2.findHomography(obj, c, 0)
    if H is None:
        return float("inf")
    p = cv2.perspectiveTransform(obj.reshape(-1, 1, 2), H).reshape(-1, 2)
    return float(np.sqrt(((p - c) ** 2).sum(1).mean()))


def _square_px(c, board: Board) -> float:
    g = c.reshape(board.ny, board.nx, 2)
    return float(np.median(np.linalg.norm(np.diff(g, axis=1), axis=-1)))


def _variants(c, board: Board) -> list[np.ndarray]:
    g = c.reshape(board.ny, board.nx, 2)
    return [g, g[:, ::-1], g[::-1], g[::-1, ::-1]]


def _sample(img, p) -> float:
    x, y = int(round(float(p[0]))), int(round(float(p[1])))
    h, w = img.shape[:2]
    if not (2 <= x < w - 2 and 2 <= y < h - 2):
        return float("nan")
    return float(img[y - 2:y + 3, x - 2:x + 3].mean())


def _colour_ids(img, c, board: Board, handed: int) -> np.ndarray:
    """Corners reordered to physical IDs for a view of given handedness (+1 direct, −1 mirror)."""
    for g in _variants(c, board):
        di, dj = g[0, 1] - g[0, 0], g[1, 0] - g[0, 0]
        orient = np.sign(di[0] * dj[1] - di[1] * dj[0])
        black = _sample(img, g[0, 0] - 0.5 * di - 0.5 * dj) < _sample(img, g[0, 0] + 0.5 * di - 0.5 * dj)
        if orient == handed and black:
            return g.reshape(-1, 2)
    return None


def _pnp_all(K, obj, px):
    import cv2

    n, rvecs, tvecs, errs = cv2.solvePnPGeneric(obj.astype(np.float64), px.reshape(-1, 1, 2).astype(np.float64), K, None,
                                                flags=cv2.SOLVEPNP_IPPE)
    out = [(G.rotvec_to_matrix(np.asarray(r).ravel()), np.asarray(t).ravel()) for r, t in zip(rvecs, tvecs)
           if np.all(np.isfinite(r)) and np.all(np.isfinite(t))]
    if not out:  # IPPE can fail on exact data; SQPnP gives one solution
        ok, r, t = cv2.solvePnP(obj.astype(np.float64), px.reshape(-1, 1, 2).astype(np.float64), K, None, flags=cv2.SOLVEPNP_SQPNP)
        if ok and np.all(np.isfinite(r)) and np.all(np.isfinite(t)):
            out = [(G.rotvec_to_matrix(r.ravel()), t.ravel())]
    return out


def pair_corners(direct_px, mirror_px, board: Board, K, dist, mirror_ids: np.ndarray | None = None) -> ViewPair | None:
    """Pair the direct corners (physical IDs) with the mirror detection (detector order).

    Every one of the 4 row/column reversals of the mirror corners, and every IPPE solution of
    both views, is scored by the scatter of the directions X_i − X'_i (all parallel to n for
    the right pairing); the real board must lie on the camera's side of the plane. With
    ``mirror_ids`` (the colour/handedness IDs) that order is used and ``ids_verified`` tells
    whether it was also the most consistent; without, the most consistent order is used.
    Returns None when no pairing puts the camera and the board on the same side.
    """
    obj = board.object_points()
    dpx = G.undistort_pixels(K, dist, np.asarray(direct_px, float))
    per_variant = []
    for mv in _variants(np.asarray(mirror_px, float), board):
        mv = mv.reshape(-1, 2)
        mpx = G.undistort_pixels(K, dist, mv)
        best_v = None
        for Rd, td in _pnp_all(K, obj, dpx):
            Xd = obj @ Rd.T + td
            for Rm, tm in _pnp_all(K, obj, mpx):
                Xm = obj @ Rm.T + tm
                diff = Xd - Xm
                score = float(np.linalg.norm(G.unit(diff).std(0)))
                n = G.unit(diff.mean(0))
                if float(np.mean(((Xd + Xm) / 2) @ n)) >= 0:  # camera behind the mirror: wrong roles
                    continue
                if best_v is None or score < best_v[0]:
                    best_v = (score, Rd, td, Rm, tm, n, Xd, Xm, mv)
        per_variant.append(best_v)
    cands = [v for v in per_variant if v is not None]
    if not cands:
        return None
    best = min(cands, key=lambda v: v[0])
    verified = True
    if mirror_ids is not None:
        chosen = [v for v in cands if np.allclose(v[8], mirror_ids)]
        if not chosen:
            return None
        verified = chosen[0] is best
        best = chosen[0]
    score, Rd, td, Rm, tm, n, Xd, Xm, mirror = best
    Rv = Rm @ np.diag([1.0, 1.0, -1.0])
    M = Rv @ Rd.T
    w, V = np.linalg.eigh(0.5 * (M + M.T))
    nr = V[:, np.argmin(w)]
    nr = nr if nr @ n > 0 else -nr
    dr = float(np.mean(((Xd + Xm) / 2) @ nr))
    return ViewPair(np.asarray(direct_px, float), mirror, score, bool(verified), Rd, td, nr, dr)


def pair_views(img, dets: list[np.ndarray], board: Board, K, dist) -> ViewPair:
    """Assign physical IDs and the direct/mirror roles to the two detections of one image (module doc)."""
    if len(dets) < 2:
        raise BoardNotFound(f"found {len(dets)} of 2 boards (direct and mirrored)")
    if board.kind == "charuco":  # IDs from the markers: the pairing test only verifies them
        vp = pair_corners(dets[0], dets[1], board, K, dist, dets[1])
        if vp is None:
            raise BoardNotFound("the ChArUco corners seen directly and in the mirror are not a reflected pair")
        return vp
    best = None
    for a, b in ((0, 1), (1, 0)):
        direct = _colour_ids(img, dets[a], board, +1)
        mirror_cid = _colour_ids(img, dets[b], board, -1)
        if direct is None or mirror_cid is None:
            continue
        vp = pair_corners(direct, dets[b], board, K, dist, mirror_cid)
        if vp is not None and (best is None or vp.consistency < best.consistency):
            best = vp
    if best is None:
        raise BoardNotFound("no consistent direct/mirror pairing of the two boards")
    return best


def _normal_angles(n):
    n = G.unit(n)
    return np.array([np.arccos(np.clip(n[2], -1, 1)), np.arctan2(n[1], n[0])])


def _angles_normal(a):
    th, ph = a
    return np.array([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)])


def calibrate_rig(pairs: list[ViewPair], board: Board, K0, dist0=None, estimate_focal: bool = False,
                  estimate_k1: bool = False, max_nfev: int = 200, estimate_k2: bool = False, wall=None) -> Calibration:
    """Joint bundle refinement of board poses, mirror plane and (optionally) f, k1 and k2.

    The 1σ uncertainty of each estimated intrinsic is (JᵀJ)⁻¹ s² at the solution (s² the
    residual variance per degree of freedom), reported in ``Calibration.sigma``. Behind a tank
    ``wall`` (:class:`~mricath_cli.vision.refraction.FlatWall`, camera frame, known) the corners
    are projected through it, exactly (the boards and the mirror are in the water); the initial
    poses (pinhole PnP, at the apparent places) are moved onto the refracted rays (:func:`_refracted_start`)."""
    from scipy.optimize import least_squares

    K0 = np.asarray(K0, float)
    dist0 = np.zeros(5) if dist0 is None else np.asarray(dist0, float)
    B = len(pairs)
    obj = board.object_points()
    obs_d = np.stack([p.direct_px for p in pairs])  # (B, N, 2)
    obs_m = np.stack([p.mirror_px for p in pairs])
    ns = np.stack([p.n0 for p in pairs])
    ns = ns * np.sign(ns @ ns[0])[:, None]
    n0 = G.unit(ns.mean(0))
    d0 = float(np.mean([p.d0 for p in pairs]))
    n0, d0 = (-n0, -d0) if d0 < 0 else (n0, d0)
    R_init, t_init = [p.R0 for p in pairs], [p.t0 for p in pairs]
    if wall is not None:
        R_init, t_init, n0, d0 = _refracted_start(wall, pairs, board, n0, d0)
    x0 = [np.log(K0[0, 0])] if estimate_focal else []
    x0 += [dist0[0]] if estimate_k1 else []
    x0 += [dist0[1]] if estimate_k2 else []
    x0 += list(_normal_angles(n0)) + [d0]
    for R0, t0 in zip(R_init, t_init):
        x0 += list(G.matrix_to_rotvec(R0)) + list(t0)
    x0 = np.array(x0, float)

    def unpack(x):
        i = 0
        K = K0.copy()
        dist = dist0.copy()
        if estimate_focal:
            f = np.exp(x[i]); K[0, 0] = K[1, 1] = f; i += 1
        if estimate_k1:
            dist[0] = x[i]; i += 1
        if estimate_k2:
            dist[1] = x[i]; i += 1
        n = _angles_normal(x[i:i + 2]); d = x[i + 2]; i += 3
        poses = x[i:].reshape(B, 6)
        return K, dist, n, d, G.rotvec_to_matrix(poses[:, :3]), poses[:, 3:]

    def project(K, dist, X):
        return G.project(K, dist, X) if wall is None else wall.project(K, dist, X.reshape(-1, 3)).reshape(X.shape[:-1] + (2,))

    def resid(x):
        K, dist, n, d, R, t = unpack(x)
        X = np.einsum("bij,nj->bni", R, obj) + t[:, None]
        rd = project(K, dist, X) - obs_d
        rm = project(K, dist, G.reflect_points(X, n, d)) - obs_m
        return np.concatenate([rd.ravel(), rm.ravel()])

    kw = {}
    if wall is not None:  # each pose moves only its own board's corners: a sparse Jacobian (~10 evaluations, not 6B + 3)
        n_glob = len(x0) - 6 * B
        S = np.zeros((2, B, obj.shape[0], 2, len(x0)), bool)
        S[..., :n_glob] = True
        for b in range(B):
            S[:, b, :, :, n_glob + 6 * b:n_glob + 6 * b + 6] = True
        kw = {"jac_sparsity": S.reshape(-1, len(x0))}
    sol = least_squares(resid, x0, method="trf", x_scale="jac", loss="huber", f_scale=2.0, max_nfev=max_nfev, **kw)
    K, dist, n, d, R, t = unpack(sol.x)
    r = resid(sol.x).reshape(2, B, -1, 2)
    per = np.sqrt((r ** 2).sum(-1).mean(-1)).T  # (B, 2)
    rms_d = float(np.sqrt((r[0] ** 2).sum(-1).mean()))
    rms_m = float(np.sqrt((r[1] ** 2).sum(-1).mean()))
    n, d = (-n, -d) if d < 0 else (n, d)
    names = (["f_px"] if estimate_focal else []) + (["k1"] if estimate_k1 else []) + (["k2"] if estimate_k2 else [])
    sigma = {}
    J = sol.jac.toarray() if hasattr(sol.jac, "toarray") else sol.jac
    s2 = float(np.sum(sol.fun ** 2)) / max(J.shape[0] - J.shape[1], 1)
    try:
        cov = np.linalg.inv(J.T @ J) * s2
    except np.linalg.LinAlgError:
        cov = None
    if names:
        if cov is None:
            sigma = {k: float("inf") for k in names}
        else:
            sd = np.sqrt(np.maximum(np.diag(cov)[:len(names)], 0))
            sigma = {k: float(v * (K[0, 0] if k == "f_px" else 1.0)) for k, v in zip(names, sd)}  # f is log-parametrised
    cal = Calibration(K, dist, G.unit(n), float(d), R, t, rms_d, rms_m, per,
                      np.array([p.consistency for p in pairs]), np.array([p.ids_verified for p in pairs]),
                      int(sol.nfev), bool(sol.success), sigma)
    if cov is not None:  # the rig's parameters: the intrinsics, the mirror and the last (registration) board's pose
        g = len(names) + 3
        idx = list(range(g)) + list(range(len(x0) - 6, len(x0)))
        cal.rig_cov = cov[np.ix_(idx, idx)]
        cal.rig_names = tuple(["log_f" if k == "f_px" else k for k in names] + ["mirror_theta", "mirror_phi", "mirror_d"]
                              + [f"reg_rv{i}" for i in range(3)] + [f"reg_t{i}" for i in range(3)])
        cal.rig_x = sol.x[idx].copy()
    return cal


def _refracted_start(wall, pairs, board: Board, n, d):
    """Board poses and mirror from the pinhole start (PnP behind the wall sees the boards at their
    apparent places): every corner and its reflection moved onto its refracted ray at the same
    image scale (:func:`~mricath_cli.vision.refraction.from_pinhole`), the poses refitted to the
    moved corners (Kabsch); the mirror keeps its normal (from the poses' rotations, which the wall
    hardly changes) and takes d at the moved corner pairs' midpoints."""
    from .refraction import from_pinhole

    obj = board.object_points()
    R_out, t_out, mids = [], [], []
    for p in pairs:
        Xa = obj @ p.R0.T + p.t0
        X, Xv = from_pinhole(wall, Xa), from_pinhole(wall, G.reflect_points(Xa, n, d))
        R, t = _kabsch(obj, X)
        R_out.append(R)
        t_out.append(t)
        mids.append(0.5 * (X + Xv))
    return R_out, t_out, n, float(np.mean(np.vstack(mids) @ n))


def _kabsch(A, B):
    """The rigid (R, t) with B ≈ A Rᵀ + t (least squares)."""
    ca, cb = A.mean(0), B.mean(0)
    U, _, Vt = np.linalg.svd((A - ca).T @ (B - cb))
    S = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ S @ U.T
    return R, cb - R @ ca


def k2_observable(pairs: list[ViewPair], K, min_radius_frac: float = 0.5) -> bool:
    """Whether the board corners reach far enough from the principal point (≥ ``min_radius_frac``
    of the half-diagonal, in both views together) to separate k2 from k1."""
    pp = K[:2, 2]
    r = np.concatenate([np.linalg.norm(np.vstack([p.direct_px, p.mirror_px]) - pp, axis=1) for p in pairs])
    half_diag = np.linalg.norm(pp)
    return bool(r.max() >= min_radius_frac * half_diag and r.min() <= 0.5 * r.max())


@dataclass
class Rejected:
    """A board image left out of the calibration, and why."""

    index: int
    reason: str
    rms_px: float = float("nan")


def calibrate_robust(pairs: list[ViewPair | None], board: Board, K0, keep: int, estimate_focal=False, estimate_k1=False,
                     estimate_k2=False, outlier_factor: float = 4.0, outlier_min_px: float = 0.5,
                     outlier_abs_px: float = 1.0, min_images: int = 3, dist0=None, wall=None) -> tuple[Calibration | None, list[int], list[Rejected]]:
    """Calibrate, then drop the worst board image while its reprojection RMS (the larger of its
    two views) exceeds both ``outlier_factor`` × the median image RMS and ``outlier_min_px``, or
    ``outlier_abs_px`` (good detections reproject to a few tenths of a pixel; with few images one
    bad one drags the median too).

    ``pairs[i]`` is None for an image whose boards were not found (rejected outright); image
    ``keep`` (the registration image) is never dropped silently: if it is the outlier, the result is
    None. Also None when fewer than ``min_images`` good images remain. Returns (calibration, the
    indices used, the rejected images)."""
    rejected = [Rejected(i, "boards not found") for i, p in enumerate(pairs) if p is None]
    used = [i for i, p in enumerate(pairs) if p is not None]
    while True:
        if keep not in used or len(used) < min_images:
            return None, used, rejected
        cal = calibrate_rig([pairs[i] for i in used], board, K0, dist0, estimate_focal, estimate_k1, estimate_k2=estimate_k2, wall=wall)
        per = cal.rms_per_image_px.max(axis=1)
        worst = int(np.argmax(per))
        limit = outlier_limit(per, outlier_factor, outlier_min_px, outlier_abs_px)
        if per[worst] <= limit:
            return cal, used, rejected
        rejected.append(Rejected(used[worst], f"reprojection RMS {per[worst]:.2f} px > {limit:.2f} px", float(per[worst])))
        if used[worst] == keep:
            return None, used, rejected
        used = used[:worst] + used[worst + 1:]


def outlier_limit(per_image_px, outlier_factor: float = 4.0, outlier_min_px: float = 0.5, outlier_abs_px: float = 1.0) -> float:
    """The reprojection RMS above which a board image is an outlier (see :func:`calibrate_robust`)."""
    return min(max(outlier_factor * float(np.median(per_image_px)), outlier_min_px), outlier_abs_px)


@dataclass
class Intrinsics:
    """Result of :func:`calibrate_intrinsics` (direct, mirror-free board images)."""

    K: np.ndarray
    dist: np.ndarray
    rms_px: float
    rms_per_image_px: np.ndarray
    used: list
    rejected: list  # [Rejected]
    sigma: dict


def calibrate_intrinsics(corners: list[np.ndarray | None], board: Board, size: tuple[int, int], K0,
                         estimate_k2: bool = False, min_images: int = 3) -> Intrinsics | None:
    """Lens calibration from direct views of a board (no mirror): f, k1 (and k2 on request) by
    ``cv2.calibrateCameraExtended`` from the nominal-lens guess, with what a long lens cannot
    observe fixed (principal point, aspect ratio, tangential terms, k3). Images whose corners
    were not found (None) or whose reprojection RMS is an outlier (:func:`outlier_limit`) are
    dropped, worst first. None when fewer than ``min_images`` remain."""
    import cv2

    flags = (cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_FIX_PRINCIPAL_POINT | cv2.CALIB_FIX_ASPECT_RATIO
             | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K3 | (0 if estimate_k2 else cv2.CALIB_FIX_K2))
    obj = board.object_points().astype(np.float32)
    rejected = [Rejected(i, "board not found") for i, c in enumerate(corners) if c is None]
    used = [i for i, c in enumerate(corners) if c is not None]
    while len(used) >= min_images:
        rms, K, dist, _, _, sd_int, _, per = cv2.calibrateCameraExtended(
            [obj] * len(used), [corners[i].astype(np.float32).reshape(-1, 1, 2) for i in used], tuple(size),
            np.asarray(K0, float).copy(), np.zeros(5), flags=flags)
        per = np.asarray(per).ravel()
        worst = int(np.argmax(per))
        limit = outlier_limit(per)
        if per[worst] <= limit:
            sd = np.asarray(sd_int).ravel()
            sigma = {"f_px": float(max(sd[0], sd[1])), "k1": float(sd[4])} | ({"k2": float(sd[5])} if estimate_k2 else {})
            return Intrinsics(K, np.asarray(dist, float).ravel()[:5], float(rms), per, used, rejected, sigma)
        rejected.append(Rejected(used[worst], f"reprojection RMS {per[worst]:.2f} px > {limit:.2f} px", float(per[worst])))
        used = used[:worst] + used[worst + 1:]
    return None
