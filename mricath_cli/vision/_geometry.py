"""Batched projective-geometry kernels (pinhole projection, distortion, reflection, DLT).

Shapes: points are ``(N, 3)`` (or ``(..., 3)``), pixels ``(N, 2)``. Pixel centres are at
integer coordinates (OpenCV convention).

References: Hartley & Zisserman, *Multiple View Geometry* (2nd ed., 2003), §6.1 (pinhole),
§12.2 (linear triangulation); Gluckman & Nayar, IJCV 44(1):65–79 (2001) (planar-mirror
stereo); OpenCV's distortion model (k1, k2, p1, p2, k3).
"""

from __future__ import annotations

import numpy as np

from ..physics._so3 import exp_so3, hat, log_so3


def rotvec_to_matrix(rv) -> np.ndarray:
    """Rotation matrix of a rotation vector (Rodrigues; reuses the physics SO(3) kernel)."""
    return exp_so3(np.asarray(rv, float))


def matrix_to_rotvec(R) -> np.ndarray:
    return log_so3(np.asarray(R, float))


def reflection_matrix(n, d) -> np.ndarray:
    """4×4 reflection D across the plane {X : nᵀX = d}: D = [[I − 2nnᵀ, 2dn], [0ᵀ, 1]] (D² = I, det −1)."""
    n = np.asarray(n, float) / np.linalg.norm(n)
    D = np.eye(4)
    D[:3, :3] -= 2.0 * np.outer(n, n)
    D[:3, 3] = 2.0 * float(d) * n
    return D


def reflect_points(X, n, d) -> np.ndarray:
    """Reflect points ``(..., 3)`` across the plane nᵀX = d: X' = X − 2(nᵀX − d) n."""
    X = np.asarray(X, float)
    n = np.asarray(n, float) / np.linalg.norm(n)
    return X - 2.0 * ((X @ n) - float(d))[..., None] * n


def reflect_directions(v, n) -> np.ndarray:
    v = np.asarray(v, float)
    n = np.asarray(n, float) / np.linalg.norm(n)
    return v - 2.0 * (v @ n)[..., None] * n


def distort_normalized(xn, dist) -> np.ndarray:
    """Apply OpenCV's (k1, k2, p1, p2, k3) distortion to normalized coordinates ``(..., 2)``.

    A term whose coefficient is exactly zero adds ±0 to a finite value (the same number, at most a zero's sign):
    it is left out where the coordinates are finite (a calibration fits k1 alone ~10⁴ times)."""
    dist = np.zeros(5) if dist is None else np.asarray(dist, float).ravel()
    if not np.any(dist):
        return xn
    k1, k2, p1, p2, k3 = (list(dist) + [0.0] * 5)[:5]
    x, y = xn[..., 0], xn[..., 1]
    r2 = x * x + y * y
    if not np.isfinite(r2).all():  # 0 · inf: every term as written
        radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 ** 3
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        return np.stack([xd, yd], axis=-1)
    radial = 1 + k1 * r2
    if k2:
        radial = radial + k2 * r2 * r2
    if k3:
        radial = radial + k3 * r2 ** 3
    out = np.empty(xn.shape, np.result_type(xn, radial))
    xd, yd = out[..., 0], out[..., 1]
    np.multiply(x, radial, out=xd)
    np.multiply(y, radial, out=yd)
    if p1:
        xd += 2 * p1 * x * y
    if p2:
        xd += p2 * (r2 + 2 * x * x)
    if p1:
        yd += p1 * (r2 + 2 * y * y)
    if p2:
        yd += 2 * p2 * x * y
    return out


def project(K, dist, X) -> np.ndarray:
    """Pixels ``(..., 2)`` of camera-frame points ``(..., 3)``: u = K·distort(X/Z)."""
    X = np.asarray(X, float)
    xn = X[..., :2] / X[..., 2:3]
    xd = distort_normalized(xn, dist)
    out = xd * np.array([K[0, 0], K[1, 1]])
    out += np.array([K[0, 2], K[1, 2]])
    out[..., 0] += K[0, 1] * xd[..., 1]
    out[..., 1] += 0.0  # (the sum as an added zero column: a zero's sign)
    return out


def undistort_pixels(K, dist, uv) -> np.ndarray:
    """Ideal (undistorted) pixels of observed pixels ``(N, 2)`` (iterative, OpenCV)."""
    uv = np.asarray(uv, float)
    if dist is None or not np.any(dist) or uv.size == 0:
        return uv.copy()
    import cv2

    out = cv2.undistortPoints(uv.reshape(-1, 1, 2), np.asarray(K, float), np.asarray(dist, float), P=np.asarray(K, float))
    return out.reshape(uv.shape)


def to_h(x) -> np.ndarray:
    x = np.asarray(x, float)
    return np.concatenate([x, np.ones(x.shape[:-1] + (1,))], axis=-1)


def triangulate_dlt(P1, P2, x1, x2) -> np.ndarray:
    """Linear triangulation of N correspondences, batched (Hartley & Zisserman §12.2).

    ``P1``, ``P2``: 3×4 projection matrices (the mirror one may be improper, det < 0);
    ``x1``, ``x2``: ``(N, 2)`` ideal pixels. The four DLT equations (u p₃ − p₁)·X̃ = 0, … are
    solved in the inhomogeneous form (X̃ = [X; 1]) by least squares, each row divided by the
    point's depth p₃·X̃ from a first pass so the residuals are reprojection errors in pixels.
    """
    x1 = np.asarray(x1, float)
    x2 = np.asarray(x2, float)
    A = np.stack([
        x1[:, :1] * P1[2] - P1[0], x1[:, 1:2] * P1[2] - P1[1],
        x2[:, :1] * P2[2] - P2[0], x2[:, 1:2] * P2[2] - P2[1],
    ], axis=1)  # (N, 4, 4)
    w = np.ones((len(x1), 4))
    X = None
    for _ in range(2):
        Aw = A * w[:, :, None]
        M = Aw[:, :, :3]
        b = -Aw[:, :, 3]
        X = np.linalg.solve(np.einsum("nki,nkj->nij", M, M), np.einsum("nki,nk->ni", M, b)[..., None])[..., 0]
        Xh = np.concatenate([X, np.ones((len(X), 1))], axis=1)
        d1, d2 = Xh @ P1[2], Xh @ P2[2]
        w = 1.0 / np.abs(np.stack([d1, d1, d2, d2], axis=1))
    return X


def triangulate_rays(o1, v1, o2, v2) -> np.ndarray:
    """Midpoints (N, 3) of the common perpendiculars of the rays o₁ + λv₁ and o₂ + μv₂ (N, 3 each): the
    exact point when the rays meet (e.g. refracted rays traced through a tank wall)."""
    w0 = o1 - o2
    a, b, c = (v1 * v1).sum(1), (v1 * v2).sum(1), (v2 * v2).sum(1)
    d, e = (v1 * w0).sum(1), (v2 * w0).sum(1)
    den = np.maximum(a * c - b * b, 1e-300)
    lam, mu = (b * e - c * d) / den, (a * e - b * d) / den
    return 0.5 * (o1 + lam[:, None] * v1 + o2 + mu[:, None] * v2)


def line_through(e_h, x) -> np.ndarray:
    """Lines ``(N, 3)`` through the homogeneous point ``e_h`` and pixels ``x`` (N, 2), scaled so a² + b² = 1."""
    l = np.cross(np.broadcast_to(e_h, (len(x), 3)), to_h(x))
    return l / np.linalg.norm(l[:, :2], axis=1, keepdims=True)


def skew(v) -> np.ndarray:
    return hat(np.asarray(v, float))


def unit(v, axis=-1) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.maximum(np.linalg.norm(v, axis=axis, keepdims=True), 1e-300)


def look_at(center, target, up, roll_rad: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) mapping world points to an OpenCV camera at ``center`` looking at ``target``
    (image x right, y down = −``up``), rolled by ``roll_rad`` about the optical axis."""
    c, tg, up = (np.asarray(v, float) for v in (center, target, up))
    z = unit(tg - c)
    down = -unit(up)
    y = unit(down - (down @ z) * z)
    x = np.cross(y, z)
    R_world_cam = np.column_stack([x, y, z])
    if roll_rad:
        R_world_cam = R_world_cam @ rotvec_to_matrix(np.array([0.0, 0.0, roll_rad]))
    R = R_world_cam.T
    return R, -R @ c
