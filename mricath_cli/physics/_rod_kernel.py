"""Compiled (numba) fixed-step RK4 of the Cosserat rod equations (see :func:`.rod._rhs`).

State y = [p (3), R row-major (9), n (3), m (3)], dimensionless (docs/rod.md):

    p' = R (e_z + d ⊙ Rᵀn)      (d = 0: Kirchhoff, inextensible and unshearable)
    R' = R û,   u = u* + c ⊙ Rᵀm
    n' = −f_d
    m' = −p' × n − (R μ_d) × b

Same arithmetic as the vectorized numpy ``rod._rhs``/``rod._rk4``, which remain the
reference the kernel is tested against; numba removes numpy's per-call overhead on the
many small (…, 18) arrays of multiple shooting.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _rhs1(y, fd, mud, c, us, d, shear, b, out):
    # R (row-major) and Rᵀm
    r00, r01, r02 = y[3], y[4], y[5]
    r10, r11, r12 = y[6], y[7], y[8]
    r20, r21, r22 = y[9], y[10], y[11]
    n0, n1, n2 = y[12], y[13], y[14]
    m0, m1, m2 = y[15], y[16], y[17]
    u0 = us[0] + c[0] * (r00 * m0 + r10 * m1 + r20 * m2)
    u1 = us[1] + c[1] * (r01 * m0 + r11 * m1 + r21 * m2)
    u2 = us[2] + c[2] * (r02 * m0 + r12 * m1 + r22 * m2)
    # R' = R û, û = [[0, −u2, u1], [u2, 0, −u0], [−u1, u0, 0]]
    out[3] = r01 * u2 - r02 * u1
    out[4] = -r00 * u2 + r02 * u0
    out[5] = r00 * u1 - r01 * u0
    out[6] = r11 * u2 - r12 * u1
    out[7] = -r10 * u2 + r12 * u0
    out[8] = r10 * u1 - r11 * u0
    out[9] = r21 * u2 - r22 * u1
    out[10] = -r20 * u2 + r22 * u0
    out[11] = r20 * u1 - r21 * u0
    if shear:
        v0 = d[0] * (r00 * n0 + r10 * n1 + r20 * n2)
        v1 = d[1] * (r01 * n0 + r11 * n1 + r21 * n2)
        v2 = 1.0 + d[2] * (r02 * n0 + r12 * n1 + r22 * n2)
        p0 = r00 * v0 + r01 * v1 + r02 * v2
        p1 = r10 * v0 + r11 * v1 + r12 * v2
        p2 = r20 * v0 + r21 * v1 + r22 * v2
    else:
        p0, p1, p2 = r02, r12, r22
    out[0], out[1], out[2] = p0, p1, p2
    out[12], out[13], out[14] = -fd[0], -fd[1], -fd[2]
    # m' = n × p' − (R μ_d) × b
    dm0 = n1 * p2 - n2 * p1
    dm1 = n2 * p0 - n0 * p2
    dm2 = n0 * p1 - n1 * p0
    w0 = r00 * mud[0] + r01 * mud[1] + r02 * mud[2]
    w1 = r10 * mud[0] + r11 * mud[1] + r12 * mud[2]
    w2 = r20 * mud[0] + r21 * mud[1] + r22 * mud[2]
    out[15] = dm0 - (w1 * b[2] - w2 * b[1])
    out[16] = dm1 - (w2 * b[0] - w0 * b[2])
    out[17] = dm2 - (w0 * b[1] - w1 * b[0])


@njit(cache=True)
def rk4_kernel(Y, H, FD, MUD, C, us, d, shear, b, steps, out):
    """Integrate each row of Y (K, 18) over length H[k] with RK4 in ``steps`` steps; C (K, 3): the
    compliances c = EI_ref / (EI_x, EI_y, GJ) of each row's section (0: rigid)."""
    K = Y.shape[0]
    k1 = np.empty(18)
    k2 = np.empty(18)
    k3 = np.empty(18)
    k4 = np.empty(18)
    yt = np.empty(18)
    y = np.empty(18)
    for k in range(K):
        for i in range(18):
            y[i] = Y[k, i]
        dt = H[k] / steps
        half = 0.5 * dt
        sixth = dt / 6.0
        fd = FD[k]
        mud = MUD[k]
        c = C[k]
        for _ in range(steps):
            _rhs1(y, fd, mud, c, us, d, shear, b, k1)
            for i in range(18):
                yt[i] = y[i] + half * k1[i]
            _rhs1(yt, fd, mud, c, us, d, shear, b, k2)
            for i in range(18):
                yt[i] = y[i] + half * k2[i]
            _rhs1(yt, fd, mud, c, us, d, shear, b, k3)
            for i in range(18):
                yt[i] = y[i] + dt * k3[i]
            _rhs1(yt, fd, mud, c, us, d, shear, b, k4)
            for i in range(18):
                y[i] = y[i] + sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
        for i in range(18):
            out[k, i] = y[i]
