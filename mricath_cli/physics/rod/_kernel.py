"""Compiled (numba) fixed-step RK4 of the Cosserat rod equations (see :func:`.shooting._rhs`).

State y = [p (3), R row-major (9), n (3), m (3)], dimensionless (docs/rod.md):

    p' = R (e_z + d ⊙ Rᵀn)      (d = 0: Kirchhoff, inextensible and unshearable)
    R' = R û,   u = u* + c ⊙ Rᵀm
    n' = −f_d
    m' = −p' × n − (R μ_d) × b

Same arithmetic as the vectorized numpy ``rod._rhs``/``rod._rk4``, which remain the
reference the kernel is tested against; numba removes numpy's per-call overhead on the
many small (…, 18) arrays of multiple shooting.

Multiple shooting (all in compiled code, one case at a time)
-----------------------------------------------------------
The segment maps (the RK4 above and
the point-load jumps), the joint mismatches, the forward-difference Jacobian blocks, the
block-bidiagonal solve and the damped Newton loop. The numpy functions ``rod._residual`` and
``rod._residual_and_jacobian`` are the reference these kernels are tested against.

Unknowns and residuals (docs/rod.md): the base wrench w = (n, m)(0⁺) and the full state Y_k
at each interior segment start (12 tangent coordinates: δp, δθ body, δn, δm); residuals r_k
are the mismatches Φ_k(Y_k) ⊖ Y_{k+1} and, last, the free-tip wrench. With the segment
Jacobians A_k = ∂Φ_k/∂Y_k the Newton system is

    A_k δY_k − δY_{k+1} = −r_k   (k < M−1),        A_{M−1}[wrench rows] δY_{M−1} = −r_{M−1},

with δY_0 = (0, 0, δw). It is solved by condensing (Bock's direct multiple shooting):
δY_k = P_k δw + q_k with P_0 = [0; I], q_0 = 0, P_{k+1} = A_k P_k, q_{k+1} = A_k q_k + r_k,
then the 6 × 6 system S δw = −t, S = A_{M−1}[6:] P_{M−1}, t = A_{M−1}[6:] q_{M−1} + r_{M−1}.
That is O(M · 12² · 6) work, linear in the number of segments, instead of a dense
(12M)³ inverse. The full shooting determinant is det J = ± det S with a sign fixed by M
alone (the eliminated blocks are −I), so sign det S relative to the unloaded rod's gives
the Morse-index parity of the equilibrium (``rod._parity``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._linalg_kernel import gauss_solve


@njit(cache=True, inline="always")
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
def _rk4_row(y0, h, steps, fd, mud, c, us, d, shear, b, y, k1, k2, k3, k4, yt):
    """Integrate one state y0 (18,) over length h with RK4 in ``steps`` steps, into y."""
    for i in range(18):
        y[i] = y0[i]
    dt = h / steps
    half = 0.5 * dt
    sixth = dt / 6.0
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
        _rk4_row(Y[k], H[k], steps, FD[k], MUD[k], C[k], us, d, shear, b, y, k1, k2, k3, k4, yt)
        for i in range(18):
            out[k, i] = y[i]


# ---------------------------------------------------------------------------------------
# multiple shooting
# ---------------------------------------------------------------------------------------

_NX = 18
_NT = 12
_SMALL2 = 0.25**2  # as physics/_series.py: Taylor series below φ = 0.25


@njit(cache=True)
def _seg_end(y0, lam, h, steps, c, fd, mud, Fw, Fb, Tw, Tb, mu, us, d, shear, b, W, out):
    """Φ_k: integrate one segment from y0 and apply the point-load jump at its end, into out.

    Loads are scaled by the continuation factor λ; W (≥ 7, 18) is scratch.
    """
    for i in range(3):
        W[6, i] = lam * fd[i]
        W[6, 3 + i] = lam * mud[i]
    _rk4_row(y0, h, steps, W[6, 0:3], W[6, 3:6], c, us, d, shear, b, out, W[0], W[1], W[2], W[3], W[4])
    R = out[3:12]
    for i in range(3):
        rf = R[3 * i] * Fb[0] + R[3 * i + 1] * Fb[1] + R[3 * i + 2] * Fb[2]
        rt = R[3 * i] * Tb[0] + R[3 * i + 1] * Tb[1] + R[3 * i + 2] * Tb[2]
        W[5, i] = Fw[i] + rf
        W[5, 3 + i] = Tw[i] + rt
        W[5, 6 + i] = R[3 * i] * mu[0] + R[3 * i + 1] * mu[1] + R[3 * i + 2] * mu[2]
    v0, v1, v2 = W[5, 6], W[5, 7], W[5, 8]  # (R μ) × b adds to the point couple
    W[5, 3] += v1 * b[2] - v2 * b[1]
    W[5, 4] += v2 * b[0] - v0 * b[2]
    W[5, 5] += v0 * b[1] - v1 * b[0]
    for i in range(6):
        out[12 + i] -= lam * W[5, i]


@njit(cache=True)
def _dot_cols(yn, ye, i, j):
    """(R_nᵀ R_e)_ij for row-major rotations stored at y[3:12]."""
    return yn[3 + i] * ye[3 + j] + yn[6 + i] * ye[6 + j] + yn[9 + i] * ye[9 + j]


@njit(cache=True)
def _mismatch(ye, yn, last, out):
    """Residual block (12,): Φ_k(Y_k) ⊖ Y_{k+1}; the last segment's tip wrench goes in out[6:12]."""
    if last:
        for i in range(6):
            out[i] = 0.0
            out[6 + i] = ye[12 + i]
        return
    for i in range(3):
        out[i] = ye[i] - yn[i]
    for a in range(3):  # vee(skew(R_nᵀ R_e)), D = R_nᵀ R_e: out[3 + a] = ½ (D_kj − D_jk), (a, j, k) cyclic
        j, k = (a + 1) % 3, (a + 2) % 3  # (indices, not literals: one compiled _dot_cols)
        out[3 + a] = 0.5 * (_dot_cols(yn, ye, k, j) - _dot_cols(yn, ye, j, k))
    for i in range(6):
        out[6 + i] = ye[12 + i] - yn[12 + i]


@njit(cache=True)
def _residual(Y, lam, h, steps, C, fd, mud, Fw, Fb, Tw, Tb, mu, us, d, shear, b, W, r):
    """Flat shooting residual r (12 (M − 1) + 6,) of one case at segment starts Y (M, 18)."""
    M = Y.shape[0]
    ye = np.empty(_NX)
    blk = np.empty(_NT)
    for k in range(M):
        _seg_end(Y[k], lam, h[k], steps, C[k], fd[k], mud[k], Fw[k], Fb[k], Tw[k], Tb[k], mu[k], us, d, shear, b,
                 W, ye)
        if k < M - 1:
            _mismatch(ye, Y[k + 1], M < 0, blk)  # False, as a run-time boolean (one compile of _mismatch)
            for i in range(_NT):
                r[_NT * k + i] = blk[i]
        else:
            for i in range(6):
                r[_NT * k + i] = ye[12 + i]


@njit(cache=True)
def _jacobian(Y, lam, h, steps, C, fd, mud, Fw, Fb, Tw, Tb, mu, us, d, shear, b, fd_step, W, A, r):
    """Residual r and the segment Jacobian blocks A (M, 12, 12) by forward differences.

    p does not enter the right-hand side, so ∂Φ/∂p = [I; 0]; the 3 rotation columns perturb
    R by R ê_a ε, the 6 wrench columns by ε max(1, ‖(n, m)_k‖∞) (as ``rod._residual_and_jacobian``).
    """
    M = Y.shape[0]
    ye = np.empty(_NX)
    yp = np.empty(_NX)
    b0 = np.empty(_NT)
    b1 = np.empty(_NT)
    for k in range(M):
        last = k == M - 1
        yn = Y[k + 1] if not last else Y[k]
        args_k = (lam, h[k], steps, C[k], fd[k], mud[k], Fw[k], Fb[k], Tw[k], Tb[k], mu[k])
        _seg_end(Y[k], *args_k, us, d, shear, b, W, ye)
        _mismatch(ye, yn, last, b0)
        for i in range(_NT):
            if not last:
                r[_NT * k + i] = b0[i]
            elif i >= 6:
                r[_NT * k + i - 6] = b0[i]
            for j in range(_NT):
                A[k, i, j] = 0.0
        if not last:
            for i in range(3):
                A[k, i, i] = 1.0
        sc = 1.0
        for i in range(12, 18):
            sc = max(sc, abs(Y[k, i]))
        for col in range(9):
            for i in range(_NX):
                yp[i] = Y[k, i]
            if col < 3:
                eps = fd_step
                # R ê_a e_j = R (e_a × e_j): column a+1 gains R's column a+2, column a+2 loses column a+1
                a1, a2 = (col + 1) % 3, (col + 2) % 3
                for i in range(3):
                    yp[3 + 3 * i + a1] += eps * Y[k, 3 + 3 * i + a2]
                    yp[3 + 3 * i + a2] -= eps * Y[k, 3 + 3 * i + a1]
            else:
                eps = fd_step * sc
                yp[12 + col - 3] += eps
            _seg_end(yp, *args_k, us, d, shear, b, W, ye)
            _mismatch(ye, yn, last, b1)
            for i in range(_NT):
                A[k, i, 3 + col] = (b1[i] - b0[i]) / eps


@njit(cache=True)
def _condensed_solve(A, r, delta):
    """Solve the block-bidiagonal Newton system J δ = −r by condensing (module docstring).

    Returns (ok, sign det S); ok is False when S is singular or not finite.
    """
    M = A.shape[0]
    P = np.zeros((M, _NT, 6))
    q = np.zeros((M, _NT))
    for i in range(6):
        P[0, 6 + i, i] = 1.0
    for k in range(M - 1):
        for i in range(_NT):
            acc = r[_NT * k + i]
            for l in range(_NT):
                acc += A[k, i, l] * q[k, l]
            q[k + 1, i] = acc
            for j in range(6):
                s = 0.0
                for l in range(_NT):
                    s += A[k, i, l] * P[k, l, j]
                P[k + 1, i, j] = s
    S = np.empty((6, 6))
    t = np.empty(6)
    kl = M - 1
    for i in range(6):
        acc = r[_NT * kl + i]
        for l in range(_NT):
            acc += A[kl, 6 + i, l] * q[kl, l]
        t[i] = -acc
        for j in range(6):
            s = 0.0
            for l in range(_NT):
                s += A[kl, 6 + i, l] * P[kl, l, j]
            S[i, j] = s
    ok, sign = gauss_solve(S, t, 1e-14)
    if not ok:
        return False, 0.0
    for i in range(6):
        delta[i] = t[i]
    for k in range(1, M):
        o = 6 + _NT * (k - 1)
        for i in range(_NT):
            acc = q[k, i]
            for j in range(6):
                acc += P[k, i, j] * t[j]
            delta[o + i] = acc
    return True, sign


@njit(cache=True)
def _exp_times(R, th, out):
    """out = R exp(θ̂) (row-major 3 × 3 in flat slices), Rodrigues with Taylor series below φ = 0.25."""
    phi2 = th[0] * th[0] + th[1] * th[1] + th[2] * th[2]
    if phi2 < _SMALL2:
        a, bb, term_a, term_b = 0.0, 0.0, 1.0, 0.5
        for k in range(6):
            a += term_a
            bb += term_b
            term_a *= -phi2 / ((2 * k + 2) * (2 * k + 3))
            term_b *= -phi2 / ((2 * k + 3) * (2 * k + 4))
    else:
        p = np.sqrt(phi2)
        a = np.sin(p) / p
        bb = (1.0 - np.cos(p)) / phi2
    x, y, z = th[0], th[1], th[2]
    E = np.empty((3, 3))  # I + a θ̂ + b θ̂²
    E[0, 0] = 1.0 - bb * (y * y + z * z)
    E[1, 1] = 1.0 - bb * (x * x + z * z)
    E[2, 2] = 1.0 - bb * (x * x + y * y)
    E[0, 1] = -a * z + bb * x * y
    E[1, 0] = a * z + bb * x * y
    E[0, 2] = a * y + bb * x * z
    E[2, 0] = -a * y + bb * x * z
    E[1, 2] = -a * x + bb * y * z
    E[2, 1] = a * x + bb * y * z
    for i in range(3):
        for j in range(3):
            out[3 * i + j] = R[3 * i] * E[0, j] + R[3 * i + 1] * E[1, j] + R[3 * i + 2] * E[2, j]


@njit(cache=True)
def _retract(Y, delta, alpha, out):
    """out = Y ⊕ α δ: p + δp, R exp(δθ̂), n + δn, m + δm (segment 0: only δn, δm)."""
    M = Y.shape[0]
    th = np.empty(3)
    for k in range(M):
        for i in range(_NX):
            out[k, i] = Y[k, i]
        if k == 0:
            for i in range(6):
                out[0, 12 + i] += alpha * delta[i]
            continue
        o = 6 + _NT * (k - 1)
        for i in range(3):
            out[k, i] += alpha * delta[o + i]
            th[i] = alpha * delta[o + 3 + i]
            out[k, 12 + i] += alpha * delta[o + 6 + i]
            out[k, 15 + i] += alpha * delta[o + 9 + i]
        _exp_times(Y[k, 3:12], th, out[k, 3:12])


@njit(cache=True)
def _max_rotation(delta, M):
    rot = 0.0
    for k in range(1, M):
        o = 6 + _NT * (k - 1) + 3
        rot = max(rot, np.sqrt(delta[o] ** 2 + delta[o + 1] ** 2 + delta[o + 2] ** 2))
    return rot


@njit(cache=True)
def _scale(Y):
    s = 1.0
    for k in range(Y.shape[0]):
        for i in range(12, 18):
            s = max(s, abs(Y[k, i]))
    return s


@njit(cache=True)
def _norms(r):
    s, m = 0.0, 0.0
    for v in r:
        s += v * v
        m = max(m, abs(v))
    return np.sqrt(s), m


@njit(cache=True, inline="always")
def _line_search(Y, delta, r, args, W, Yt, rt, tries):
    """Backtracking on ‖r‖₂ (Armijo, ``tries`` halvings), the first step capped at 1 rad of rotation.

    On success Yt, rt hold the accepted iterate; returns (accepted, ‖rt‖₂, α, residuals evaluated).
    """
    M = Y.shape[0]
    alpha = min(1.0, 1.0 / max(_max_rotation(delta, M), 1e-300))
    norm0 = _norms(r)[0]
    for t in range(tries):
        _retract(Y, delta, alpha, Yt)
        _residual(Yt, *args, W, rt)
        nt = _norms(rt)[0]
        if np.isfinite(nt) and nt <= (1.0 - 1e-4 * alpha) * norm0:
            return True, nt, alpha, t + 1
        alpha *= 0.5
    return False, norm0, alpha, tries


@njit(cache=True)
def _accept(Y, r, Yt, rt):
    """Y, r ← Yt, rt as loops (slice assignments would compile numba's shape-mismatch message: seconds of
    first-run compile for a check that cannot fail here)."""
    for i in range(Y.shape[0]):
        for j in range(Y.shape[1]):
            Y[i, j] = Yt[i, j]
    for i in range(r.shape[0]):
        r[i] = rt[i]


@njit(cache=True, inline="always")
def _polish(Y, A, r, res, args, W, Yt, rt, delta):
    """One chord step at a converged iterate (the last Jacobian, one segment map per segment):
    kept if it lowers max |r|, so the returned state is far inside the tolerance. Returns max |r|."""
    ok, _ = _condensed_solve(A, r, delta)
    if not ok:
        return res
    _retract(Y, delta, 1.0, Yt)
    _residual(Yt, *args, W, rt)
    rn = _norms(rt)[1]
    if np.isfinite(rn) and rn < res:
        _accept(Y, r, Yt, rt)
        return rn
    return res


@njit(cache=True)
def _workspace(M):
    """Scratch of one case: W (segment maps), A (Jacobian blocks), r and δ (flat, 12 (M − 1) + 6)."""
    N = _NT * (M - 1) + 6
    return np.empty((8, _NX)), np.empty((M, _NT, _NT)), np.zeros(N), np.empty(N)


@njit(cache=True, inline="always")
def _newton_case(Y, args, tol, max_iter, fd_step):
    """Damped Newton on the shooting system of one case, in place on Y (M, 18).

    The Jacobian is refreshed every iteration, except after a full step that cut ‖r‖₂ at
    least fourfold and left max |r| above 10⁴ tol (so that the final steps are Newton steps
    and converge quadratically): then the next step reuses it (a chord step, one segment map per segment
    instead of ten) and is accepted only if it halves ‖r‖₂ at full length; otherwise that
    iteration is redone with a fresh Jacobian. Stops when max |r| ≤ tol · max(1, ‖(n, m)‖∞)
    (converged), when a fresh-Jacobian line search fails, when ‖r‖₂ has not halved over 6
    iterations (stagnation) or after ``max_iter``. A converged iterate is polished by one more
    chord step (:func:`_polish`).
    Returns (converged, iterations, max |r|, segment maps integrated).
    """
    M = Y.shape[0]
    W, A, r, delta = _workspace(M)
    rt = np.empty(r.size)
    Yt = np.empty_like(Y)
    hist = np.empty(max_iter + 1)
    _residual(Y, *args, W, r)
    work = M
    nrm, res = _norms(r)
    if not np.isfinite(res):
        return False, 0, res, work
    if res <= tol * _scale(Y):
        return True, 0, res, work
    hist[0] = nrm
    nt = nrm
    it = 0
    chord = False
    while it < max_iter:
        if chord:  # reuse A: accept only a full step that halves ‖r‖₂
            ok, _ = _condensed_solve(A, r, delta)
            if ok:
                ok, nt, alpha, tries = _line_search(Y, delta, r, args, W, Yt, rt, np.int64(1))  # not a literal
                work += M
                ok = ok and alpha == 1.0 and nt <= 0.5 * _norms(r)[0]
            chord = False
            if not ok:
                continue
        else:
            _jacobian(Y, *args, fd_step, W, A, r)
            work += 10 * M
            ok, _ = _condensed_solve(A, r, delta)
            if ok:
                ok, nt, alpha, tries = _line_search(Y, delta, r, args, W, Yt, rt, np.int64(10))
                work += tries * M
                chord = ok and alpha == 1.0 and nt <= 0.25 * _norms(r)[0] and \
                    _norms(rt)[1] > 1e4 * tol * _scale(Yt)  # the last steps are Newton steps
            if not ok:
                return False, it + 1, res, work
        it += 1
        _accept(Y, r, Yt, rt)
        res = _norms(r)[1]
        if res <= tol * _scale(Y):
            return True, it, _polish(Y, A, r, res, args, W, Yt, rt, delta), work + M
        hist[it] = nt
        if it >= 6 and nt > 0.5 * hist[it - 6]:
            return False, it, res, work
    return False, it, res, work


@njit(cache=True, inline="always")
def _newton_one(k, Y, lam, h, steps, C, fd, mud, Fw, Fb, Tw, Tb, mu, us, d, shear, b, tol, max_iter, fd_step,
                conv, iters, res, work):
    args = (lam[k], h, steps, C, fd[k], mud[k], Fw[k], Fb[k], Tw[k], Tb[k], mu[k], us, d, shear, b)
    c, it, rs, w = _newton_case(Y[k], args, tol[k], max_iter, fd_step)
    conv[k], iters[k], res[k], work[k] = c, it, rs, w


@njit(cache=True, nogil=True)
def newton_range(lo, hi, Y, lam, h, steps, C, fd, mud, Fw, Fb, Tw, Tb, mu, us, d, shear, b, tol, max_iter, fd_step,
                 conv, iters, res, work):
    """:func:`_newton_case` for the cases lo..hi−1 of Y (B, M, 18), one after the other, in place; tol (B,) per
    case. Releases the GIL, so that threads can run disjoint ranges of one batch at once
    (:func:`..._threads.run_ranges`); each case is independent and solved by the same serial steps, so the results do
    not depend on the thread count or on the split."""
    for k in range(lo, hi):
        _newton_one(k, Y, lam, h, steps, C, fd, mud, Fw, Fb, Tw, Tb, mu, us, d, shear, b, tol, max_iter, fd_step,
                    conv, iters, res, work)


@njit(cache=True, inline="always")
def _sign_one(k, Y, lam, h, steps, C, fd, mud, Fw, Fb, Tw, Tb, mu, us, d, shear, b, fd_step, out):
    W, A, r, delta = _workspace(Y.shape[1])
    _jacobian(Y[k], lam[k], h, steps, C, fd[k], mud[k], Fw[k], Fb[k], Tw[k], Tb[k], mu[k], us, d, shear, b,
              fd_step, W, A, r)
    ok, sign = _condensed_solve(A, r, delta)
    out[k] = sign if ok else 0.0


@njit(cache=True, nogil=True)
def jacobian_sign_range(lo, hi, Y, lam, h, steps, C, fd, mud, Fw, Fb, Tw, Tb, mu, us, d, shear, b, fd_step, out):
    """sign det S of the condensed shooting system for the cases lo..hi−1 (0 where singular); releases the GIL
    (as :func:`newton_range`)."""
    for k in range(lo, hi):
        _sign_one(k, Y, lam, h, steps, C, fd, mud, Fw, Fb, Tw, Tb, mu, us, d, shear, b, fd_step, out)


@njit(cache=True)
def jacobian_blocks(Y, lam, h, steps, C, fd, mud, Fw, Fb, Tw, Tb, mu, us, d, shear, b, fd_step, A, r):
    """The residual (N,) and Jacobian blocks (M, 12, 12) of one case (for the tests)."""
    W = np.empty((8, _NX))
    _jacobian(Y, lam, h, steps, C, fd, mud, Fw, Fb, Tw, Tb, mu, us, d, shear, b, fd_step, W, A, r)


@njit(cache=True)
def condensed_step(A, r, delta):
    """The Newton step δ solving J δ = −r from the blocks (for the tests); returns (ok, sign det S)."""
    return _condensed_solve(A, r, delta)


@njit(cache=True)
def _polar(X, out):
    """The rotation closest to X (3 × 3, row-major flat): Newton's polar iteration X ← (X + X⁻ᵀ)/2,
    quadratically convergent; X is an RK4-integrated rotation, off by ≲ 1e-9, so two steps reach
    the rounding level (the same factor as U Vᵀ of the SVD)."""
    for i in range(9):
        out[i] = X[i]
    for _ in range(2):
        a, b_, c, d, e, f, g, h, k = out[0], out[1], out[2], out[3], out[4], out[5], out[6], out[7], out[8]
        c00, c01, c02 = e * k - f * h, f * g - d * k, d * h - e * g  # cofactors: X⁻ᵀ = cof(X) / det X
        c10, c11, c12 = c * h - b_ * k, a * k - c * g, b_ * g - a * h
        c20, c21, c22 = b_ * f - c * e, c * d - a * f, a * e - b_ * d
        det = a * c00 + b_ * c01 + c * c02
        out[0], out[1], out[2] = 0.5 * (a + c00 / det), 0.5 * (b_ + c01 / det), 0.5 * (c + c02 / det)
        out[3], out[4], out[5] = 0.5 * (d + c10 / det), 0.5 * (e + c11 / det), 0.5 * (f + c12 / det)
        out[6], out[7], out[8] = 0.5 * (g + c20 / det), 0.5 * (h + c21 / det), 0.5 * (k + c22 / det)


@njit(cache=True)
def sample_kernel(Y, seg, ds, lam, steps, C, fd, mud, us, d, shear, b, pos, rot):
    """Shapes at S arc lengths: integrate from the start of each point's segment ``seg`` (S,) over
    ``ds`` (S,), loads scaled by λ; positions (B, S, 3) dimensionless, rotations (B, S, 9) polar-projected."""
    W = np.empty((8, _NX))
    y = np.empty(_NX)
    for bi in range(Y.shape[0]):
        for j in range(seg.size):
            k = seg[j]
            for i in range(3):
                W[6, i] = lam[bi] * fd[bi, k, i]
                W[6, 3 + i] = lam[bi] * mud[bi, k, i]
            _rk4_row(Y[bi, k], ds[j], steps, W[6, 0:3], W[6, 3:6], C[k], us, d, shear, b, y, W[0], W[1], W[2], W[3],
                     W[4])
            for i in range(3):
                pos[bi, j, i] = y[i]
            _polar(y[3:12], rot[bi, j])
