"""Batched SO(3) kernels on stacked arrays.

Shapes: a rotation vector is ``(..., 3)``, a matrix ``(..., 3, 3)``, a quaternion
``(..., 4)`` in **(w, x, y, z)** order. Every function broadcasts over leading axes.

References: Murray, Li & Sastry, *A Mathematical Introduction to Robotic
Manipulation* (1994), §2.2 (Rodrigues); Solà, Deray & Atchuthan, *A micro Lie
theory for state estimation in robotics* (2018), eqs. (143)–(146) (left Jacobian).
"""

from __future__ import annotations

import numpy as np

from ._series import rodrigues_coeffs

Vec3 = np.ndarray  # (..., 3)
Mat3 = np.ndarray  # (..., 3, 3)
Quat = np.ndarray  # (..., 4), (w, x, y, z)


# hat(v).reshape(9) = v @ _HAT
_HAT = np.zeros((3, 9))
_HAT[2, 1], _HAT[1, 2], _HAT[2, 3], _HAT[0, 5], _HAT[1, 6], _HAT[0, 7] = -1, 1, 1, -1, -1, 1


_I3 = np.eye(3)


def hat(v: Vec3) -> Mat3:
    """Skew-symmetric matrix v̂ with v̂ a = v × a."""
    v = np.asarray(v, dtype=float)
    return (v @ _HAT).reshape(v.shape[:-1] + (3, 3))


def cross(a: Vec3, b: Vec3) -> Vec3:
    """a × b for stacked vectors (faster than ``np.cross`` on small batches)."""
    return (hat(a) @ np.asarray(b, dtype=float)[..., None])[..., 0]


def vee(m: Mat3) -> Vec3:
    """Inverse of :func:`hat` (takes the skew part)."""
    return 0.5 * np.stack(
        [m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], axis=-1
    )


def _outer_terms(theta: Vec3):
    th = np.asarray(theta, dtype=float)
    phi2 = (th * th).sum(-1)
    T = hat(th)
    T2 = T @ T
    return th, phi2, T, T2


def exp_so3(theta: Vec3) -> Mat3:
    """Rodrigues' formula R = exp(θ̂) = I + A θ̂ + B θ̂² (paper: R(θ_i) = e^{ω̂_i φ_i})."""
    th, phi2, T, T2 = _outer_terms(theta)
    a, b = rodrigues_coeffs(phi2)[:2]
    return _I3 + a[..., None, None] * T + b[..., None, None] * T2


def left_jacobian(theta: Vec3) -> Mat3:
    """Left Jacobian J_l(θ) = I + B θ̂ + C θ̂² of SO(3).

    Its columns are the paper's bases ω_ix, ω_iy, ω_iz of eq. (5):
    ∂R/∂θ_a Rᵀ = (J_l e_a)^ — the spatial angular velocity is ω_s = J_l θ̇.
    """
    th, phi2, T, T2 = _outer_terms(theta)
    b, c = rodrigues_coeffs(phi2)[1:3]
    return _I3 + b[..., None, None] * T + c[..., None, None] * T2


def exp_and_left_jacobian(theta: Vec3, coeffs=None) -> tuple[Mat3, Mat3]:
    """``(exp_so3(θ), left_jacobian(θ))`` sharing the common terms."""
    th, phi2, T, T2 = _outer_terms(theta)
    a, b, c = (coeffs or rodrigues_coeffs(phi2))[:3]
    a, b, c = a[..., None, None], b[..., None, None], c[..., None, None]
    return _I3 + a * T + b * T2, _I3 + b * T + c * T2


def left_jacobian_dT(theta: Vec3, m: Vec3, coeffs=None) -> Mat3:
    """D with columns D[:, a] = (∂J_l/∂θ_a)ᵀ m, for the Hessian of eq. (8).

    With J_l = I + B θ̂ + C θ̂², B' = dB/dφ, C' = dC/dφ:
    D = u θᵀ + B m̂ − C ((θ × m)^ + θ̂ m̂),   u = −(B'/φ) θ × m + (C'/φ) θ × (θ × m).
    ``coeffs``: precomputed :func:`~._series.rodrigues_coeffs` of ‖θ‖².
    """
    th = np.asarray(theta, dtype=float)
    m = np.asarray(m, dtype=float)
    phi2 = (th * th).sum(-1)
    _, b, c, db, dc = coeffs or rodrigues_coeffs(phi2)
    T = hat(th)
    M = hat(m)
    txm = (T @ m[..., None])[..., 0]
    u = -db[..., None] * txm + dc[..., None] * (T @ txm[..., None])[..., 0]
    return u[..., :, None] * th[..., None, :] + b[..., None, None] * M - c[..., None, None] * (hat(txm) + T @ M)


def log_so3(R: Mat3) -> Vec3:
    """Rotation vector θ with exp(θ̂) = R (principal branch, ‖θ‖ ≤ π)."""
    return quat_to_rotvec(matrix_to_quat(R))


def matrix_to_quat(R: Mat3) -> Quat:
    """Unit quaternion (w, x, y, z), w ≥ 0, from a rotation matrix (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    tr = np.trace(R, axis1=-2, axis2=-1)
    cand = np.stack([tr, R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]], axis=-1)
    k = np.argmax(cand, axis=-1)
    q = np.empty(R.shape[:-2] + (4,))
    # each branch computes all four components from the largest pivot
    w0 = np.sqrt(np.maximum(1.0 + tr, 1e-300)) / 2.0
    q0 = np.stack([w0, (R[..., 2, 1] - R[..., 1, 2]) / (4 * w0), (R[..., 0, 2] - R[..., 2, 0]) / (4 * w0),
                   (R[..., 1, 0] - R[..., 0, 1]) / (4 * w0)], axis=-1)
    x1 = np.sqrt(np.maximum(1.0 + R[..., 0, 0] - R[..., 1, 1] - R[..., 2, 2], 1e-300)) / 2.0
    q1 = np.stack([(R[..., 2, 1] - R[..., 1, 2]) / (4 * x1), x1, (R[..., 0, 1] + R[..., 1, 0]) / (4 * x1),
                   (R[..., 0, 2] + R[..., 2, 0]) / (4 * x1)], axis=-1)
    y2 = np.sqrt(np.maximum(1.0 - R[..., 0, 0] + R[..., 1, 1] - R[..., 2, 2], 1e-300)) / 2.0
    q2 = np.stack([(R[..., 0, 2] - R[..., 2, 0]) / (4 * y2), (R[..., 0, 1] + R[..., 1, 0]) / (4 * y2), y2,
                   (R[..., 1, 2] + R[..., 2, 1]) / (4 * y2)], axis=-1)
    z3 = np.sqrt(np.maximum(1.0 - R[..., 0, 0] - R[..., 1, 1] + R[..., 2, 2], 1e-300)) / 2.0
    q3 = np.stack([(R[..., 1, 0] - R[..., 0, 1]) / (4 * z3), (R[..., 0, 2] + R[..., 2, 0]) / (4 * z3),
                   (R[..., 1, 2] + R[..., 2, 1]) / (4 * z3), z3], axis=-1)
    q = np.choose(k[..., None], [q0, q1, q2, q3])
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def quat_to_matrix(q: Quat) -> Mat3:
    """Rotation matrix from a quaternion (w, x, y, z) (normalized first)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=-2)


def quat_to_rotvec(q: Quat) -> Vec3:
    """Rotation vector from a unit quaternion (w, x, y, z)."""
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., :1] < 0, -q, q)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1)
    ang = 2.0 * np.arctan2(s, q[..., 0])
    # ang / s → 2 / w as s → 0
    scale = np.where(s > 1e-12, ang / np.where(s > 1e-12, s, 1.0), 2.0 / np.maximum(q[..., 0], 1e-300))
    return v * scale[..., None]


def quat_angle(q1: Quat, q2: Quat) -> np.ndarray:
    """Angular distance acos(|q1·q2|) in [0, π/2] (paper eq. 9a uses it divided by π).

    Note: the rotation angle between the two orientations is twice this value.
    """
    d = np.abs(np.einsum("...i,...i->...", q1, q2))
    return np.arccos(np.clip(d, 0.0, 1.0))
