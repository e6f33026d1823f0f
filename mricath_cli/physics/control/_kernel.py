"""Compiled dx/du of one PRB equilibrium (the controller's Jacobian, issue 26).

The same implicit derivative as :func:`..inverse.forward.prb_sensitivity` (dθ/du = −(∂r/∂θ)⁻¹ ∂r/∂u,
dx/du = J_x dθ/du, eqs. 3–8), for one case in numba: the numpy version spends ~0.4 ms in array overhead on a
3R chain, more than the controller's whole budget. The tangent ∂r/∂θ is the compiled kernel's
(:func:`..prb._kernel.eval_case`), which also leaves the chain (eq. 2) in its workspace.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._linalg_kernel import gauss_solve
from ..prb._kernel import _chain, _link_of, eval_case


@njit(cache=True)
def tip_dxdu(lengths, stiff, theta, s, fw, fb, tw, tb, mub, bf, s_coil, m_coil, which, n_coils, s_tip, ws,
             x_out, dxdu_out):
    """Tip x (3,) and dx/du (3, n_coils) at the equilibrium ``theta`` (n, 3) of one case; False if ∂r/∂θ is singular.

    ``s_coil`` (C,), ``m_coil`` (C, 3), ``which`` (C,): each coil point's arc length, body moment per ampere and
    coil (:func:`..inverse.forward.coil_moment_columns`); ``bf`` = 1e-3 B0 (N·mm per A·mm²·T).
    """
    n = theta.shape[0]
    N = 3 * n
    resid = np.empty(N)
    jac = np.empty((N, N))
    eval_case(lengths, stiff, theta, s, fw, fb, tw, tb, mub, bf, np.bool_(True), resid, jac, ws)  # np.bool_: not a literal
    Rcum, P, z, W = ws[0], ws[1], ws[2], ws[3]
    # ∂r/∂u: −W_iᵀ ((R_j m_k) × b) for every joint i proximal of the coil point's link j
    drdu = np.zeros((N, n_coils))
    mw = np.empty(3)
    t = np.empty(3)
    for c in range(s_coil.shape[0]):
        j = _link_of(z, s_coil[c])
        for r in range(3):
            mw[r] = Rcum[j, r, 0] * m_coil[c, 0] + Rcum[j, r, 1] * m_coil[c, 1] + Rcum[j, r, 2] * m_coil[c, 2]
        t[0] = mw[1] * bf[2] - mw[2] * bf[1]
        t[1] = mw[2] * bf[0] - mw[0] * bf[2]
        t[2] = mw[0] * bf[1] - mw[1] * bf[0]
        k = which[c]
        for i in range(1, j + 1):
            for a in range(3):
                drdu[3 * (i - 1) + a, k] -= W[i - 1, 0, a] * t[0] + W[i - 1, 1, a] * t[1] + W[i - 1, 2, a] * t[2]
    # dθ/du = −(∂r/∂θ)⁻¹ ∂r/∂u, one column at a time
    dth = np.empty((N, n_coils))
    LU = np.empty((N, N))
    col = np.empty(N)
    for k in range(n_coils):
        for r in range(N):
            col[r] = -drdu[r, k]
            for q in range(N):  # element by element: a whole-array copy would compile numba's shape check
                LU[r, q] = jac[r, q]
        ok, _ = gauss_solve(LU, col, 1e-14)
        if not ok:
            return False
        for r in range(N):
            dth[r, k] = col[r]
    # tip and J_x: the world velocity −(x − P_i)^ W_i of the tip for every joint i proximal of it
    jt = _link_of(z, s_tip)
    ds = s_tip - z[jt]
    for r in range(3):
        x_out[r] = P[jt, r] + Rcum[jt, r, 2] * ds
    dxdu_out[:, :] = 0.0
    d = np.empty(3)
    for i in range(1, jt + 1):
        for r in range(3):
            d[r] = x_out[r] - P[i, r]
        for a in range(3):
            # column a of −d^ W = W[:, a] × d
            w0, w1, w2 = W[i - 1, 0, a], W[i - 1, 1, a], W[i - 1, 2, a]
            c0 = w1 * d[2] - w2 * d[1]
            c1 = w2 * d[0] - w0 * d[2]
            c2 = w0 * d[1] - w1 * d[0]
            for k in range(n_coils):
                g = dth[3 * (i - 1) + a, k]
                dxdu_out[0, k] += c0 * g
                dxdu_out[1, k] += c1 * g
                dxdu_out[2, k] += c2 * g
    return True


@njit(cache=True)
def tip_position(lengths, theta, s_tip, ws, x_out):
    """The frame origin at arc length ``s_tip`` of one case (eq. 2), into x_out (3,)."""
    Rcum, P, z, W, co, T, T2, R, Jl = ws[0], ws[1], ws[2], ws[3], ws[4], ws[5], ws[6], ws[7], ws[8]
    _chain(lengths, theta, co, T, T2, R, Jl, Rcum, P, z, W)
    j = _link_of(z, s_tip)
    for r in range(3):
        x_out[r] = P[j, r] + Rcum[j, r, 2] * (s_tip - z[j])
