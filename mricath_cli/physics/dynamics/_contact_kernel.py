"""Compiled (numba) tip contact of the dynamic PRB: a penalty normal force with Hunt–Crossley damping and
regularized Coulomb friction, as a load of the equations of motion (issue 25; docs/dynamics.md, "Contact").

The surface is that of the static contact model (:class:`..contact.Surface`: plane, sphere outside, sphere
inside, offset by the tube's radius), fixed in the lab. With the tip's centreline point x and velocity v (lab),
its gap g(x), normal ν = ∇g and Hessian H = ∇²g, the penetration δ = −g and its rate δ̇ = −ν·v:

    λ = k δ (1 + d δ̇)   while δ > 0 and 1 + d δ̇ > 0, else 0      (Hunt & Crossley 1975, linear in δ),
    f_t = −μ λ v_t / √(|v_t|² + ε²),   v_t = (I − ν νᵀ) v           (Coulomb, regularized over ε),
    f = λ ν + f_t   on the catheter at the tip,   Q_c,i = W_iᵀ ((x − P_i) × f)  (eq. 7, τ = J_pᵀ f).

k (N/mm): the tissue's stiffness of a compliant surface (the static model's λ = k max(0, −g): the same force at
rest) or the penalty of a rigid one; d (s/mm): the damping of the normal force (0: elastic, no loss);
the contact's potential is U_c = ½ k δ² (δ > 0) and its dissipation P_c = −f·v − dU_c/dt =
(λ − kδ) δ̇ + μ λ |v_t|² / √(|v_t|² + ε²) ≥ 0.

Contact parameters ``cp`` (CP,): kind (0 none, 1 plane, 2 sphere outside, 3 sphere inside), point (3),
normal (3), sphere radius, tube radius, k, d, μ, ε. State ``cst`` (CS,): λ, f_t (3, lab), gap, U_c, P_c, δ̇.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

CP, CS = 13, 8
NONE, PLANE, SPHERE_OUT, SPHERE_IN = 0, 1, 2, 3


@njit(cache=True)
def _surface(x, cp, nu, H):
    """Gap g(x) (returned), its gradient ν and Hessian H (3, 3) into ``nu``, ``H``."""
    kind = int(cp[0])
    if kind == PLANE:
        g = 0.0
        for r in range(3):
            nu[r] = cp[4 + r]
            g += nu[r] * (x[r] - cp[1 + r])
            for c in range(3):
                H[r, c] = 0.0
        return g - cp[8]
    d = math.sqrt((x[0] - cp[1]) ** 2 + (x[1] - cp[2]) ** 2 + (x[2] - cp[3]) ** 2)
    sg = 1.0 if kind == SPHERE_OUT else -1.0
    for r in range(3):
        nu[r] = sg * (x[r] - cp[1 + r]) / d
    for r in range(3):
        for c in range(3):
            H[r, c] = sg * ((1.0 if r == c else 0.0) - nu[r] * nu[c]) / d
    return sg * (d - cp[7]) - cp[8]


@njit(cache=True)
def contact_force(x, v, cp, f, dfdx, dfdv, need, cst):
    """The contact force f (3,) on the tip at position x, velocity v (lab), its derivatives ∂f/∂x, ∂f/∂v (3, 3)
    when ``need``, and the state ``cst`` (module docstring). Returns λ."""
    nu = np.empty(3)
    H = np.empty((3, 3))
    g = _surface(x, cp, nu, H)
    k, dmp, mu, eps = cp[9], cp[10], cp[11], cp[12]
    for r in range(8):
        cst[r] = 0.0
    cst[4] = g
    for r in range(3):
        f[r] = 0.0
        if need:
            for c in range(3):
                dfdx[r, c] = 0.0
                dfdv[r, c] = 0.0
    de = -g
    if not de > 0.0:
        return 0.0
    nv = nu[0] * v[0] + nu[1] * v[1] + nu[2] * v[2]
    dd = -nv
    s = 1.0 + dmp * dd
    cst[5] = 0.5 * k * de * de
    cst[7] = dd
    if not s > 0.0:  # separating faster than 1/d: no pull
        cst[6] = -k * de * dd
        return 0.0
    lam = k * de * s
    Hv = np.empty(3)
    for r in range(3):
        Hv[r] = H[r, 0] * v[0] + H[r, 1] * v[1] + H[r, 2] * v[2]
    dlx = np.empty(3)
    dlv = np.empty(3)
    for r in range(3):
        dlx[r] = -k * s * nu[r] - k * de * dmp * Hv[r]
        dlv[r] = -k * de * dmp * nu[r]
    for r in range(3):
        f[r] = lam * nu[r]
        if need:
            for c in range(3):
                dfdx[r, c] = nu[r] * dlx[c] + lam * H[r, c]
                dfdv[r, c] = nu[r] * dlv[c]
    cst[0] = lam
    pd = (lam - k * de) * dd
    if mu > 0.0:
        vt = np.empty(3)
        for r in range(3):
            vt[r] = v[r] - nu[r] * nv
        v2 = vt[0] * vt[0] + vt[1] * vt[1] + vt[2] * vt[2]
        sq = math.sqrt(v2 + eps * eps)
        for r in range(3):
            ft = -mu * lam * vt[r] / sq
            f[r] += ft
            cst[1 + r] = ft
        pd += mu * lam * v2 / sq
        if need:
            D = np.empty((3, 3))  # ∂φ/∂v_t, φ = v_t / √(|v_t|² + ε²)
            Vx = np.empty((3, 3))  # ∂v_t/∂x = −(ν·v) H − ν (H v)ᵀ
            for r in range(3):
                for c in range(3):
                    D[r, c] = ((1.0 if r == c else 0.0) - vt[r] * vt[c] / (sq * sq)) / sq
                    Vx[r, c] = -nv * H[r, c] - nu[r] * Hv[c]
            for r in range(3):
                phi = vt[r] / sq
                for c in range(3):
                    ax = 0.0
                    av = 0.0
                    for q in range(3):
                        ax += D[r, q] * Vx[q, c]
                        av += D[r, q] * ((1.0 if q == c else 0.0) - nu[q] * nu[c])
                    dfdx[r, c] += -mu * phi * dlx[c] - mu * lam * ax
                    dfdv[r, c] += -mu * phi * dlv[c] - mu * lam * av
    cst[6] = pd
    return lam


@njit(cache=True)
def tip_state(lengths, dws, x, v):
    """The tip's position x and velocity v (lab) from the forward recursion held in ``dws``
    (:func:`._kernel._forward`: link starts P, their velocities vP, rotations Rc, angular velocities ω)."""
    Rc, P, vP, _, om, _, _, _, _, _, _, _ = dws
    n = lengths.shape[0] - 1
    l = lengths[n]
    d0, d1, d2 = Rc[n, 0, 2] * l, Rc[n, 1, 2] * l, Rc[n, 2, 2] * l
    x[0], x[1], x[2] = P[n, 0] + d0, P[n, 1] + d1, P[n, 2] + d2
    w0, w1, w2 = om[n, 0], om[n, 1], om[n, 2]
    v[0] = vP[n, 0] + w1 * d2 - w2 * d1
    v[1] = vP[n, 1] + w2 * d0 - w0 * d2
    v[2] = vP[n, 2] + w0 * d1 - w1 * d0


@njit(cache=True)
def tip_jacobian(dws, x, Jp):
    """World position Jacobian of the tip J_p (3, 3n): column (i, a) = W_i[:, a] × (x − P_{i+1}) (eqs. 3–6)."""
    _, P, _, _, _, _, W, _, _, _, _, _ = dws
    n = W.shape[0]
    for i in range(n):
        r0, r1, r2 = x[0] - P[i + 1, 0], x[1] - P[i + 1, 1], x[2] - P[i + 1, 2]
        for a in range(3):
            w0, w1, w2 = W[i, 0, a], W[i, 1, a], W[i, 2, a]
            Jp[0, 3 * i + a] = w1 * r2 - w2 * r1
            Jp[1, 3 * i + a] = w2 * r0 - w0 * r2
            Jp[2, 3 * i + a] = w0 * r1 - w1 * r0


@njit(cache=True)
def add_contact(lengths, dws, cp, res, cst):
    """res −= Q_c = J_pᵀ f (the contact's generalized force at the state in ``dws``); returns ‖Q_c‖∞."""
    if cp[0] == NONE:
        return 0.0
    N = res.shape[0]
    x = np.empty(3)
    v = np.empty(3)
    f = np.empty(3)
    tip_state(lengths, dws, x, v)
    lam = contact_force(x, v, cp, f, np.empty((3, 3)), np.empty((3, 3)), np.bool_(False), cst)
    if lam == 0.0:
        return 0.0
    Jp = np.empty((3, N))
    tip_jacobian(dws, x, Jp)
    qm = 0.0
    for k in range(N):
        q = Jp[0, k] * f[0] + Jp[1, k] * f[1] + Jp[2, k] * f[2]
        res[k] -= q
        qm = max(qm, abs(q))
    return qm


@njit(cache=True)
def add_contact_matrix(lengths, dws, cp, alpha, J):
    """J −= J_pᵀ (α² ∂f/∂x + α ∂f/∂v) J_p: the contact's part of the stage Newton matrix ∂res/∂A at the state in
    ``dws`` (the variation of J_p itself, ∂J_pᵀ/∂θ f, is left out: at the dynamics' steps it is a small fraction of
    M / α², so Newton still contracts)."""
    if cp[0] == NONE:
        return
    N = J.shape[0]
    x = np.empty(3)
    v = np.empty(3)
    f = np.empty(3)
    dfdx = np.empty((3, 3))
    dfdv = np.empty((3, 3))
    tip_state(lengths, dws, x, v)
    lam = contact_force(x, v, cp, f, dfdx, dfdv, np.bool_(True), np.empty(CS))
    if lam == 0.0:
        return
    Jp = np.empty((3, N))
    tip_jacobian(dws, x, Jp)
    G = np.empty((3, N))
    for r in range(3):
        for k in range(N):
            G[r, k] = 0.0
            for q in range(3):
                G[r, k] += (alpha * alpha * dfdx[r, q] + alpha * dfdv[r, q]) * Jp[q, k]
    for a in range(N):
        for b in range(N):
            J[a, b] -= Jp[0, a] * G[0, b] + Jp[1, a] * G[1, b] + Jp[2, a] * G[2, b]
