"""Compiled (numba) kernels of the dynamic PRB: inertial and drag generalized forces, the stage Newton
solve and the time-stepping loop (issue 25; docs/dynamics.md).

Equations of motion (the dynamic extension of eq. 8):

    M(θ) θ̈ + h(θ, θ̇) + K (θ + τ_KV θ̇) − Q(θ, u) − Q_drag(θ, θ̇) = 0,

where K θ − Q is eq. (8)'s residual (:func:`..prb._kernel.eval_case`, the same code as the statics, so
the static limit is exactly today's equilibrium), and M θ̈ + h = Σ_j W_iᵀ (moment about joint i of the
inertial wrenches of the links j distal of it) — the joint torques of eq. (7), τ = Jᵀ F, of d'Alembert's
inertial wrenches. Each link's inertial wrench is Kirchhoff's (body frame, about the link start P_j):

    F = M_vv v̇ + M_vω ω̇ + ω × p,    N = M_ωv v̇ + M_ωω ω̇ + ω × π + v × p,    (p, π) = M_b (v, ω),

exact for a rigid body moving with its added (fluid) mass (Lamb, *Hydrodynamics*, §§ 124–126).
With ``contact:`` the tip contact's generalized force Q_c = J_pᵀ f joins Q (:mod:`._contact_kernel`).
The twists come from the forward recursion of the chain (eq. 2): ω_j = ω_{j−1} + W_j θ̇_j with
W_j = R_{j−1} J_l(θ_j) (eq. 5) and α_j = α_{j−1} + W_j θ̈_j + ω_{j−1} × W_j θ̇_j + R_{j−1} (dJ_l[θ̇_j] θ̇_j).

Base state vector (24): p (3), v (3), a (3) of the base point, R (9, row major), ω (3), α (3), lab frame.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .._linalg_kernel import lu_factor, lu_solve
from ..prb._kernel import _coeffs, eval_case, workspace
from ._contact_kernel import CS, add_contact, add_contact_matrix, tip_jacobian, tip_state

BASE = 24
MIDPOINT, SDIRK2 = 0, 1
GAMMA = 1.0 - math.sqrt(0.5)
"""Alexander's SDIRK2 (L-stable, stiffly accurate, order 2): γ = 1 − 1/√2."""


@njit(cache=True)
def dyn_workspace(n):
    """Scratch arrays of :func:`inertial_forces` (every entry written before read)."""
    return (np.empty((n + 1, 3, 3)), np.empty((n + 1, 3)), np.empty((n + 1, 3)), np.empty((n + 1, 3)),
            np.empty((n + 1, 3)), np.empty((n + 1, 3)), np.empty((n, 3, 3)), np.empty(5), np.empty((n + 1, 3)),
            np.empty((n + 1, 3)), np.empty((3, 3)), np.empty((3, 3)))


@njit(cache=True)
def _cr(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True)
def _forward(lengths, theta, v, a, base, dws):
    """Forward recursion: link rotations, start points, their velocities/accelerations, ω_j, α_j, W_j."""
    Rc, P, vP, aP, om, al, W, co, _, _, Rk, Jl = dws
    n = theta.shape[0]
    for r in range(3):
        P[0, r] = base[r]
        vP[0, r] = base[3 + r]
        aP[0, r] = base[6 + r]
        om[0, r] = base[18 + r]
        al[0, r] = base[21 + r]
        for c in range(3):
            Rc[0, r, c] = base[9 + 3 * r + c]
    for j in range(1, n + 1):
        k = j - 1
        l = lengths[k]
        d0, d1, d2 = Rc[k, 0, 2] * l, Rc[k, 1, 2] * l, Rc[k, 2, 2] * l
        w0, w1, w2 = om[k, 0], om[k, 1], om[k, 2]
        c0, c1, c2 = _cr(w0, w1, w2, d0, d1, d2)
        e0, e1, e2 = _cr(w0, w1, w2, c0, c1, c2)
        f0, f1, f2 = _cr(al[k, 0], al[k, 1], al[k, 2], d0, d1, d2)
        P[j, 0], P[j, 1], P[j, 2] = P[k, 0] + d0, P[k, 1] + d1, P[k, 2] + d2
        vP[j, 0], vP[j, 1], vP[j, 2] = vP[k, 0] + c0, vP[k, 1] + c1, vP[k, 2] + c2
        aP[j, 0], aP[j, 1], aP[j, 2] = aP[k, 0] + f0 + e0, aP[k, 1] + f1 + e1, aP[k, 2] + f2 + e2
        t0, t1, t2 = theta[k, 0], theta[k, 1], theta[k, 2]
        _coeffs(t0 * t0 + t1 * t1 + t2 * t2, co)
        A_, B_, C_ = co[0], co[1], co[2]
        # T = θ̂, T² = θθᵀ − φ² I
        p2 = t0 * t0 + t1 * t1 + t2 * t2
        th = (t0, t1, t2)
        Tm = ((0.0, -t2, t1), (t2, 0.0, -t0), (-t1, t0, 0.0))
        for r in range(3):
            for c in range(3):
                t2rc = th[r] * th[c] - (p2 if r == c else 0.0)
                e = 1.0 if r == c else 0.0
                Rk[r, c] = e + A_ * Tm[r][c] + B_ * t2rc
                Jl[r, c] = e + B_ * Tm[r][c] + C_ * t2rc
        for r in range(3):
            for c in range(3):
                W[k, r, c] = Rc[k, r, 0] * Jl[0, c] + Rc[k, r, 1] * Jl[1, c] + Rc[k, r, 2] * Jl[2, c]
        s0, s1, s2 = v[k, 0], v[k, 1], v[k, 2]
        wr0 = W[k, 0, 0] * s0 + W[k, 0, 1] * s1 + W[k, 0, 2] * s2
        wr1 = W[k, 1, 0] * s0 + W[k, 1, 1] * s1 + W[k, 1, 2] * s2
        wr2 = W[k, 2, 0] * s0 + W[k, 2, 1] * s1 + W[k, 2, 2] * s2
        om[j, 0], om[j, 1], om[j, 2] = w0 + wr0, w1 + wr1, w2 + wr2
        # dJ_l[δ] δ = (B'/φ)(θ·δ)(θ×δ) + (C'/φ)(θ·δ) θ×(θ×δ) + C δ×(θ×δ)
        td = t0 * s0 + t1 * s1 + t2 * s2
        x0, x1, x2 = _cr(t0, t1, t2, s0, s1, s2)
        y0, y1, y2 = _cr(t0, t1, t2, x0, x1, x2)
        z0, z1, z2 = _cr(s0, s1, s2, x0, x1, x2)
        q0 = co[3] * td * x0 + co[4] * td * y0 + C_ * z0
        q1 = co[3] * td * x1 + co[4] * td * y1 + C_ * z1
        q2 = co[3] * td * x2 + co[4] * td * y2 + C_ * z2
        g = _cr(w0, w1, w2, wr0, wr1, wr2)
        a0, a1, a2 = a[k, 0], a[k, 1], a[k, 2]
        for r in range(3):
            al[j, r] = (al[k, r] + W[k, r, 0] * a0 + W[k, r, 1] * a1 + W[k, r, 2] * a2 + g[r]
                        + Rc[k, r, 0] * q0 + Rc[k, r, 1] * q1 + Rc[k, r, 2] * q2)
        for r in range(3):
            for c in range(3):
                Rc[j, r, c] = Rc[k, r, 0] * Rk[0, c] + Rc[k, r, 1] * Rk[1, c] + Rc[k, r, 2] * Rk[2, c]


@njit(cache=True)
def inertial_forces(lengths, theta, v, a, base, mt, ma, ir, ip, zq, cq, cl, gen, dws):
    """Generalized forces of the inertial wrenches minus the drag, gen (n, 3) = M θ̈ + h − Q_drag, in N·mm.

    ``theta``, ``v`` = θ̇, ``a`` = θ̈ (n, 3); ``base`` (24,); link data as :class:`..inertia.LinkInertia`.
    Returns the kinetic energy of links 1..n (N·mm).
    """
    Rc, P, vP, aP, om, al, W, co, Fw, M0, _, _ = dws
    n = theta.shape[0]
    _forward(lengths, theta, v, a, base, dws)
    ke = 0.0
    for j in range(1, n + 1):
        R = Rc[j]
        vx = R[0, 0] * vP[j, 0] + R[1, 0] * vP[j, 1] + R[2, 0] * vP[j, 2]
        vy = R[0, 1] * vP[j, 0] + R[1, 1] * vP[j, 1] + R[2, 1] * vP[j, 2]
        vz = R[0, 2] * vP[j, 0] + R[1, 2] * vP[j, 1] + R[2, 2] * vP[j, 2]
        wx = R[0, 0] * om[j, 0] + R[1, 0] * om[j, 1] + R[2, 0] * om[j, 2]
        wy = R[0, 1] * om[j, 0] + R[1, 1] * om[j, 1] + R[2, 1] * om[j, 2]
        wz = R[0, 2] * om[j, 0] + R[1, 2] * om[j, 1] + R[2, 2] * om[j, 2]
        bx = R[0, 0] * aP[j, 0] + R[1, 0] * aP[j, 1] + R[2, 0] * aP[j, 2]
        by = R[0, 1] * aP[j, 0] + R[1, 1] * aP[j, 1] + R[2, 1] * aP[j, 2]
        bz = R[0, 2] * aP[j, 0] + R[1, 2] * aP[j, 1] + R[2, 2] * aP[j, 2]
        c0, c1, c2 = _cr(wx, wy, wz, vx, vy, vz)
        bx, by, bz = bx - c0, by - c1, bz - c2  # d/dt (Rᵀ v) = Rᵀ a − ω_b × v_b
        ax = R[0, 0] * al[j, 0] + R[1, 0] * al[j, 1] + R[2, 0] * al[j, 2]
        ay = R[0, 1] * al[j, 0] + R[1, 1] * al[j, 1] + R[2, 1] * al[j, 2]
        az = R[0, 2] * al[j, 0] + R[1, 2] * al[j, 1] + R[2, 2] * al[j, 2]
        m0, m1, mr, mz, mp = mt[j, 0], mt[j, 1], mt[j, 2] + ir[j], ma[j], ip[j]
        p0, p1, p2 = m0 * vx + m1 * wy, m0 * vy - m1 * wx, mz * vz
        q0, q1, q2 = -m1 * vy + mr * wx, m1 * vx + mr * wy, mp * wz
        ke += 0.5 * (vx * p0 + vy * p1 + vz * p2 + wx * q0 + wy * q1 + wz * q2)
        g0, g1, g2 = _cr(wx, wy, wz, p0, p1, p2)
        h0, h1, h2 = _cr(wx, wy, wz, q0, q1, q2)
        k0, k1, k2 = _cr(vx, vy, vz, p0, p1, p2)
        F0 = m0 * bx + m1 * ay + g0
        F1 = m0 * by - m1 * ax + g1
        F2 = mz * bz + g2
        N0 = -m1 * by + mr * ax + h0 + k0
        N1 = m1 * bx + mr * ay + h1 + k1
        N2 = mp * az + h2 + k2
        for g in range(zq.shape[1]):  # Morison drag on the normal velocity (body x, y)
            z = zq[j, g]
            ux, uy = vx + z * wy, vy - z * wx
            cf = cq[j, g] * math.sqrt(ux * ux + uy * uy) + cl[j, g]
            fx, fy = -cf * ux, -cf * uy
            F0 -= fx
            F1 -= fy
            N0 += z * fy
            N1 -= z * fx
        for r in range(3):
            Fw[j, r] = R[r, 0] * F0 + R[r, 1] * F1 + R[r, 2] * F2
        n0 = R[0, 0] * N0 + R[0, 1] * N1 + R[0, 2] * N2
        n1 = R[1, 0] * N0 + R[1, 1] * N1 + R[1, 2] * N2
        n2 = R[2, 0] * N0 + R[2, 1] * N1 + R[2, 2] * N2
        e0, e1, e2 = _cr(P[j, 0], P[j, 1], P[j, 2], Fw[j, 0], Fw[j, 1], Fw[j, 2])
        M0[j, 0], M0[j, 1], M0[j, 2] = n0 + e0, n1 + e1, n2 + e2
    sf0 = sf1 = sf2 = sm0 = sm1 = sm2 = 0.0
    for j in range(n, 0, -1):
        sf0 += Fw[j, 0]
        sf1 += Fw[j, 1]
        sf2 += Fw[j, 2]
        sm0 += M0[j, 0]
        sm1 += M0[j, 1]
        sm2 += M0[j, 2]
        e0, e1, e2 = _cr(P[j, 0], P[j, 1], P[j, 2], sf0, sf1, sf2)
        m_0, m_1, m_2 = sm0 - e0, sm1 - e1, sm2 - e2
        for c in range(3):
            gen[j - 1, c] = W[j - 1, 0, c] * m_0 + W[j - 1, 1, c] * m_1 + W[j - 1, 2, c] * m_2
    return ke


# ---- one implicit stage: M(Θ) A + F(Θ, V) = 0 with Θ = Θ̂ + α² A, V = V̂ + α A --------------------------
@njit(cache=True)
def residual(A, th_hat, v_hat, alpha, lengths, stiff, kvc, base, mt, ma, ir, ip, zq, cq, cl,
             s, fw, fb, tw, tb, mub, bf, cp, cst, Th, V, gen, res, ws, dws):
    """Stage residual res (3n) of the equations of motion, the tip contact's force −Q_c included
    (:mod:`._contact_kernel`; state into ``cst``); returns (‖res‖∞, its scale, U, T)."""
    n = lengths.shape[0] - 1
    for i in range(n):
        for c in range(3):
            V[i, c] = v_hat[i, c] + alpha * A[i, c]
            Th[i, c] = th_hat[i, c] + alpha * alpha * A[i, c]
    ke = inertial_forces(lengths, Th, V, A, base, mt, ma, ir, ip, zq, cq, cl, gen, dws)
    dummy = np.empty((1, 1))
    U = eval_case(lengths, stiff, Th, s, fw, fb, tw, tb, mub, bf, np.bool_(False), res, dummy, ws)
    rn = 0.0
    sc = 0.0
    for i in range(n):
        for c in range(3):
            kd = kvc[i, c] * V[i, c]
            kt = stiff[i, c] * Th[i, c]
            sc = max(sc, abs(kt), abs(kt - res[3 * i + c]), abs(gen[i, c]), abs(kd))  # |Kθ|, |Q|, |M A + h|, …
            res[3 * i + c] += gen[i, c] + kd
    if cp[0] != 0.0:  # (no call without a contact: the no-contact steps cost what they did)
        sc = max(sc, add_contact(lengths, dws, cp, res, cst))  # dws: the chain at (Θ, V), from inertial_forces
    for k in range(3 * n):
        rn = max(rn, abs(res[k]))
    return rn, sc, U, ke


@njit(cache=True)
def newton_matrix(A, th_hat, v_hat, alpha, lengths, stiff, kvc, base, mt, ma, ir, ip, zq, cq, cl,
                  s, fw, fb, tw, tb, mub, bf, cp, exact, J, ws, dws):
    """The Newton matrix of a stage, ∂res/∂A = M + α (∂gen/∂V + C_KV) + α² (K_t + ∂gen/∂Θ).

    M exactly (gen is affine in A: columns gen(e_k) − gen(0)) and K_t analytic (eq. 8's tangent,
    :func:`eval_case`). ``exact``: ∂gen/∂V (gyroscopic and drag terms) and ∂gen/∂Θ by forward differences;
    otherwise they are left out (simplified Newton): at the steps the dynamics use they are a few per cent
    of M + α² K_t (they vanish at rest), so Newton still contracts by a large factor per iteration.
    The tip contact's −J_pᵀ (α² ∂f/∂x + α ∂f/∂v) J_p is always in (:func:`._contact_kernel.add_contact_matrix`):
    a stiff penalty and a regularized friction dominate the matrix where they act.
    """
    n = lengths.shape[0] - 1
    N = 3 * n
    Th = np.empty((n, 3))
    V = np.empty((n, 3))
    for i in range(n):
        for c in range(3):
            V[i, c] = v_hat[i, c] + alpha * A[i, c]
            Th[i, c] = th_hat[i, c] + alpha * alpha * A[i, c]
    g0 = np.empty((n, 3))
    g1 = np.empty((n, 3))
    g2 = np.empty((n, 3))
    res = np.empty(N)
    eval_case(lengths, stiff, Th, s, fw, fb, tw, tb, mub, bf, np.bool_(True), res, J, ws)  # J ← K_t
    a2 = alpha * alpha
    for r in range(N):
        for c in range(N):
            J[r, c] *= a2
    Z = np.zeros((n, 3))
    inertial_forces(lengths, Th, V, Z, base, mt, ma, ir, ip, zq, cq, cl, g1, dws)
    for k in range(N):
        i, c = k // 3, k % 3
        Z[i, c] = 1.0  # mass column
        inertial_forces(lengths, Th, V, Z, base, mt, ma, ir, ip, zq, cq, cl, g0, dws)
        Z[i, c] = 0.0
        for r in range(N):
            J[r, k] += g0[r // 3, r % 3] - g1[r // 3, r % 3]
        J[k, k] += alpha * kvc[i, c]
    if cp[0] != 0.0:
        add_contact_matrix(lengths, dws, cp, alpha, J)  # dws: the chain at (Θ, V) (A does not move it)
    if not exact:
        return True
    inertial_forces(lengths, Th, V, A, base, mt, ma, ir, ip, zq, cq, cl, g1, dws)
    for k in range(N):
        i, c = k // 3, k % 3
        hv = 1.5e-8 * max(1.0, abs(V[i, c]))
        V[i, c] += hv
        inertial_forces(lengths, Th, V, A, base, mt, ma, ir, ip, zq, cq, cl, g0, dws)
        V[i, c] -= hv
        ht = 1.5e-8 * max(1.0, abs(Th[i, c]))
        Th[i, c] += ht
        inertial_forces(lengths, Th, V, A, base, mt, ma, ir, ip, zq, cq, cl, g2, dws)
        Th[i, c] -= ht
        for r in range(N):
            ref = g1[r // 3, r % 3]
            J[r, k] += alpha * (g0[r // 3, r % 3] - ref) / hv + a2 * (g2[r // 3, r % 3] - ref) / ht
    return True


@njit(cache=True)
def solve_stage(A, th_hat, v_hat, alpha, lengths, stiff, kvc, base, mt, ma, ir, ip, zq, cq, cl,
                s, fw, fb, tw, tb, mub, bf, cp, cst, LU, piv, lu_state, rtol, floor, maxit, exact, Th, V, gen, res, ws,
                dws):
    """Newton on the stage acceleration A (in place), the Newton matrix reused while it converges.

    The matrix (:func:`newton_matrix`) is rebuilt when none is kept, when α changed, or when an iteration
    reduces ‖res‖∞ by less than a factor 5 while still 10³ times above the tolerance (unless it was built at
    the previous iterate: then Newton goes on with it). A simplified matrix (``exact`` False) that was fresh and
    still slow is replaced by the full one for the rest of the stage. Converged when
    ‖res‖∞ ≤ rtol · scale + floor (scale: the largest of |K Θ|, |Q|, |M A + h − Q_drag|, |C_KV V|), or when ‖res‖∞ stalls (no
    tenfold decrease) within 10³ times that tolerance: round-off.
    Returns (iterations, matrices built, converged).
    """
    it = 0
    built = 0
    prev = np.inf
    fresh = False  # the matrix was built at the previous iterate
    ex = exact
    while it < maxit:
        rn, sc, U, ke = residual(A, th_hat, v_hat, alpha, lengths, stiff, kvc, base, mt, ma, ir, ip, zq, cq, cl,
                                 s, fw, fb, tw, tb, mub, bf, cp, cst, Th, V, gen, res, ws, dws)
        if not rn < 1e300:
            return it, built, False
        tol = rtol * sc + floor
        if rn <= tol or (it >= 2 and rn > 0.1 * prev and rn <= 1e3 * tol):
            return it, built, True
        slow = rn > 0.2 * prev and rn > 1e3 * tol  # (near the tolerance round-off stalls the ratio)
        if slow and fresh and not ex:
            ex = True  # the simplified matrix, fresh, is not enough: the full one from now on in this stage
            fresh = False
        if lu_state[0] == 0.0 or lu_state[1] != alpha or (slow and not fresh):
            newton_matrix(A, th_hat, v_hat, alpha, lengths, stiff, kvc, base, mt, ma, ir, ip, zq, cq, cl,
                          s, fw, fb, tw, tb, mub, bf, cp, ex, LU, ws, dws)
            built += 1
            fresh = True
            if not lu_factor(LU, piv):
                lu_state[0] = 0.0
                return it, built, False
            lu_state[0] = 1.0
            lu_state[1] = alpha
        else:
            fresh = False
        dx = -res
        lu_solve(LU, piv, dx)
        for i in range(A.shape[0]):
            for c in range(3):
                A[i, c] += dx[3 * i + c]
        prev = rn
        it += 1
    return it, built, False


@njit(cache=True)
def end_energy(lengths, stiff, theta, v, base, mt, ma, ir, ip, zq, cq, cl, s, fw, fb, tw, tb, mub, bf, cp, cst, ws, dws):
    """(T, U): kinetic energy of links 1..n and eq. (8)'s potential at a state (N·mm); the tip contact's state
    (:mod:`._contact_kernel`: λ, f_t, gap, U_c, P_c, δ̇) into ``cst``."""
    n = theta.shape[0]
    gen = np.empty((n, 3))
    res = np.empty(3 * n)
    ke = inertial_forces(lengths, theta, v, np.zeros((n, 3)), base, mt, ma, ir, ip, zq, cq, cl, gen, dws)
    for k in range(CS):
        cst[k] = 0.0
    if cp[0] != 0.0:
        res[:] = 0.0
        add_contact(lengths, dws, cp, res, cst)
    U = eval_case(lengths, stiff, theta, s, fw, fb, tw, tb, mub, bf, np.bool_(False), res, np.empty((1, 1)), ws)
    return ke, U


@njit(cache=True)
def run_chunk(method, h, lengths, stiff, kvc, mt, ma, ir, ip, zq, cq, cl, s, fw, fb, tw, tb, mub, bf, cp, base,
              theta, v, Ag, LU, piv, lu_state, rtol, floor, maxit, exact, out_th, out_v, out_T, out_U, out_c, out_it,
              out_jac):
    """Advance ``theta``, ``v`` (n, 3, in place) over C steps of size h.

    Per step c the inputs are given at the stage times and the step end: ``fw``, ``tw``, ``mub``
    (C, S+1, L, 3), ``bf`` (C, S+1, 3), ``base`` (C, S+1, 24); ``fb``, ``tb`` (L, 3) are constant.
    ``method``: :data:`MIDPOINT` (one stage at t + h/2) or :data:`SDIRK2` (stages at t + γh, t + h).
    ``Ag`` (S + 1, n, 3): the stage accelerations of the last step and one more history slot (the Newton
    starts are extrapolated from them; zeros at the start). ``cp``: the tip contact (:mod:`._contact_kernel`;
    kind 0: none), its state at each step end into ``out_c`` (C, CS). Returns the number of
    steps completed (C unless a stage failed to converge).
    """
    n = theta.shape[0]
    ws = workspace(n)
    dws = dyn_workspace(n)
    Th = np.empty((n, 3))
    V = np.empty((n, 3))
    gen = np.empty((n, 3))
    res = np.empty(3 * n)
    cst = np.empty(CS)
    th_hat = np.empty((n, 3))
    v_hat = np.empty((n, 3))
    C = base.shape[0]
    for c in range(C):
        its = 0
        jac = 0
        # the first stage of both methods: Θ̂ = θ + α θ̇, V̂ = θ̇ (α = h/2: midpoint; α = γ h: SDIRK2)
        alpha = 0.5 * h if method == MIDPOINT else GAMMA * h
        for i in range(n):
            for k in range(3):
                th_hat[i, k] = theta[i, k] + alpha * v[i, k]
                v_hat[i, k] = v[i, k]
                # Newton starts extrapolated linearly in time from the last step's stage accelerations
                # (Ag[S]: the one before; only the start changes, not the converged solution)
                if method == MIDPOINT:
                    a_last = Ag[0, i, k]
                    Ag[0, i, k] = 2.0 * a_last - Ag[1, i, k]
                    Ag[1, i, k] = a_last
                else:
                    d = Ag[1, i, k] - Ag[0, i, k]
                    Ag[2, i, k] = d
                    Ag[0, i, k] = Ag[1, i, k] + d * GAMMA / (1.0 - GAMMA)
        for st in range(1 if method == MIDPOINT else 2):
            if st == 1:  # SDIRK2's second stage: V̂ = θ̇ + h(1−γ)A₁, Θ̂ = θ + h(1−γ)V₁ + α V̂
                for i in range(n):
                    for k in range(3):
                        Ag[1, i, k] = Ag[0, i, k] + Ag[2, i, k]  # start: A₁ + the last step's A₂ − A₁
                        V1 = v[i, k] + alpha * Ag[0, i, k]
                        v_hat[i, k] = v[i, k] + h * (1.0 - GAMMA) * Ag[0, i, k]
                        th_hat[i, k] = theta[i, k] + h * (1.0 - GAMMA) * V1 + alpha * v_hat[i, k]
            it, b, ok = solve_stage(Ag[st], th_hat, v_hat, alpha, lengths, stiff, kvc, base[c, st], mt, ma, ir, ip,
                                    zq, cq, cl, s, fw[c, st], fb, tw[c, st], tb, mub[c, st], bf[c, st], cp, cst, LU, piv,
                                    lu_state, rtol, floor, maxit, exact, Th, V, gen, res, ws, dws)
            its += it
            jac += b
            if not ok:
                return c
        st = 0 if method == MIDPOINT else 1
        for i in range(n):
            for k in range(3):
                if method == MIDPOINT:  # θ₁ = θ + h (θ̇ + α A), θ̇₁ = θ̇ + h A
                    theta[i, k] += h * (v[i, k] + alpha * Ag[0, i, k])
                    v[i, k] += h * Ag[0, i, k]
                else:  # stiffly accurate: the last stage is the step
                    v[i, k] = v_hat[i, k] + alpha * Ag[1, i, k]
                    theta[i, k] = th_hat[i, k] + alpha * alpha * Ag[1, i, k]
        e = fw.shape[1] - 1
        T, U = end_energy(lengths, stiff, theta, v, base[c, e], mt, ma, ir, ip, zq, cq, cl, s, fw[c, e], fb, tw[c, e],
                          tb, mub[c, e], bf[c, e], cp, out_c[c], ws, dws)
        for i in range(n):  # element by element: a whole-array copy would compile numba's shape check
            for k in range(3):
                out_th[c, i, k] = theta[i, k]
                out_v[c, i, k] = v[i, k]
        out_T[c] = T
        out_U[c] = U
        out_it[c] = its
        out_jac[c] = jac
    return C


@njit(cache=True)
def linear_matrices(lengths, stiff, kvc, theta, base, mt, ma, ir, ip, zq, cl, s, fw, fb, tw, tb, mub, bf, M, C, K):
    """M, C, K (3n × 3n) of the linearization about a state at rest (θ̇ = 0, base at rest):
    M exactly, C = C_KV + the linear drag (central differences, exact: with the quadratic drag left out the
    forces are a quadratic polynomial in θ̇), K = eq. (8)'s analytic tangent stiffness."""
    n = theta.shape[0]
    N = 3 * n
    ws = workspace(n)
    dws = dyn_workspace(n)
    res = np.empty(N)
    eval_case(lengths, stiff, theta, s, fw, fb, tw, tb, mub, bf, np.bool_(True), res, K, ws)
    g0 = np.empty((n, 3))
    g1 = np.empty((n, 3))
    Z = np.zeros((n, 3))
    V = np.zeros((n, 3))
    cq0 = np.zeros_like(cl)
    inertial_forces(lengths, theta, V, Z, base, mt, ma, ir, ip, zq, cq0, cl, g1, dws)
    for k in range(N):
        i, c = k // 3, k % 3
        Z[i, c] = 1.0
        inertial_forces(lengths, theta, V, Z, base, mt, ma, ir, ip, zq, cq0, cl, g0, dws)
        Z[i, c] = 0.0
        for r in range(N):
            M[r, k] = g0[r // 3, r % 3] - g1[r // 3, r % 3]
        V[i, c] = 1e-3
        inertial_forces(lengths, theta, V, Z, base, mt, ma, ir, ip, zq, cq0, cl, g0, dws)
        V[i, c] = -1e-3
        inertial_forces(lengths, theta, V, Z, base, mt, ma, ir, ip, zq, cq0, cl, g1, dws)
        V[i, c] = 0.0
        for r in range(N):
            C[r, k] = (g0[r // 3, r % 3] - g1[r // 3, r % 3]) / 2e-3
        C[k, k] += kvc[i, c]
        inertial_forces(lengths, theta, V, Z, base, mt, ma, ir, ip, zq, cq0, cl, g1, dws)


@njit(cache=True)
def contact_state(lengths, theta, v, base, cp, Q, Jp, cst):
    """The tip contact at a state (θ, θ̇ (n, 3), base state (24,)): its generalized force Q_c (3n,) into ``Q``, the
    tip's position Jacobian J_p (3, 3n) into ``Jp``, its state into ``cst`` (:mod:`._contact_kernel`); returns
    the tip's position (3,) and velocity (3,) in the lab."""
    n = theta.shape[0]
    dws = dyn_workspace(n)
    _forward(lengths, theta, v, np.zeros((n, 3)), base, dws)
    for k in range(3 * n):
        Q[k] = 0.0
    for k in range(CS):
        cst[k] = 0.0
    add_contact(lengths, dws, cp, Q, cst)
    for k in range(3 * n):
        Q[k] = -Q[k]
    x = np.empty(3)
    xd = np.empty(3)
    tip_state(lengths, dws, x, xd)
    tip_jacobian(dws, x, Jp)
    return x, xd
