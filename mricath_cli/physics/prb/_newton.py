"""Compiled (numba) globalized Newton for eq. (8): the whole solve of one case in machine code.

The same algorithm, step for step, as the batched numpy path
(:func:`mricath_cli.physics.equilibrium._newton_numpy`), on the same kernel
(:func:`._kernel.eval_case`): the convergence test ‖Kθ − Q‖∞ ≤ tol·max(1, ‖Q‖∞); the
Newton direction by Cholesky of the symmetric Hessian of U (conservative cases), modified by
eigenvalues where it is indefinite, or by LU (non-conservative cases: world-fixed or
following torques, follower forces), Levenberg–Marquardt if that is singular; a step capped
at ``max_step_rad`` and backtracked (Armijo on U, or on ½‖r‖² for non-conservative cases);
a converged saddle left along its direction of negative curvature. Each case decides
conservative or not by its own loads.

Sums are taken in numpy's pairwise order (:func:`_np_sum`) so that the line-search
decisions match the numpy path's; the linear algebra of rare branches (eigen-decomposition,
LU) may differ from LAPACK's in the last bits.

The final stability test is the Cholesky factorization of the symmetric tangent stiffness:
where it succeeds the equilibrium is a strict minimum (``stable``) and the smallest
eigenvalue is left to be computed on demand (``pending``); only where it fails is the
eigen-decomposition taken here.

Batches are split into ranges that threads solve at once (:func:`solve_range` releases the GIL;
``equilibrium._newton_compiled`` hands the ranges out). Cases are independent and each is
solved by the same sequence of operations, so the result does not depend on the number of
threads or on the split.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .._linalg_kernel import gauss_solve
from ._kernel import cholesky_factor, cholesky_newton, eval_case, workspace


@njit(cache=True)
def _block_sum(a, lo, n):
    """Σ a[lo:lo + n], n ≤ 128, as numpy sums one block: one accumulator below 8 entries, else eight."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = lo + 8
    stop = lo + n - n % 8
    while i < stop:
        r0 += a[i]
        r1 += a[i + 1]
        r2 += a[i + 2]
        r3 += a[i + 3]
        r4 += a[i + 4]
        r5 += a[i + 5]
        r6 += a[i + 6]
        r7 += a[i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < lo + n:
        res += a[i]
        i += 1
    return res


@njit(cache=True)
def _np_sum(a):
    """Σ a in numpy's pairwise order (``ndarray.sum`` of a contiguous 1-D array), bit for bit: blocks of at most
    128 entries (:func:`_block_sum`) joined as a binary tree, each range split at half its length rounded down to
    a multiple of 8. The tree is walked with explicit stacks, not by recursion: a recursive function costs numba
    a second type inference (about 1 s of a first run's compile)."""
    n = a.shape[0]
    if n <= 128:
        return _block_sum(a, np.int64(0), n)
    los, lens, expanded, vals = np.empty(64, np.int64), np.empty(64, np.int64), np.empty(64, np.bool_), np.empty(64)
    los[0], lens[0], expanded[0] = 0, n, False
    sp, vp = 1, 0  # ranges to visit; partial sums, left before right
    while sp > 0:
        lo, m = los[sp - 1], lens[sp - 1]
        if m <= 128:
            vals[vp] = _block_sum(a, lo, m)
            vp += 1
            sp -= 1
        elif expanded[sp - 1]:  # both halves summed
            vals[vp - 2] = vals[vp - 2] + vals[vp - 1]
            vp -= 1
            sp -= 1
        else:
            expanded[sp - 1] = True
            n2 = m // 2
            n2 -= n2 % 8
            los[sp], lens[sp], expanded[sp] = lo + n2, m - n2, False  # the right half, summed second
            los[sp + 1], lens[sp + 1], expanded[sp + 1] = lo, n2, False
            sp += 2
    return vals[0]


@njit(cache=True)
def _absmax(a):
    """max |a| as numpy takes it (NaN if any entry is NaN)."""
    m = 0.0
    for v in a.ravel():
        av = abs(v)
        if av != av:
            return av
        if av > m:
            m = av
    return m


@njit(cache=True)
def _maximum(a, b):
    """np.maximum of two floats (NaN propagates)."""
    if a != a or b != b:
        return np.nan
    return a if a >= b else b


@njit(cache=True)
def _finite(A):
    for v in A.ravel():
        if not math.isfinite(v):
            return False
    return True


@njit(cache=True)
def _copy(dst, src):
    """dst[:, :] = src for same-shaped 2-D arrays, as a loop (a slice assignment would compile numba's
    shape-mismatch error message: seconds of first-run compile for a check that cannot fail here)."""
    for r in range(dst.shape[0]):
        for c in range(dst.shape[1]):
            dst[r, c] = src[r, c]


@njit(cache=True)
def _conservative(fb, tw, tb):
    """The case's loads derive from a potential: no world-fixed or body torque, no follower force (fb, tw, tb:
    (L, 3) each; index loops, cheaper to compile than iterating a tuple of raveled arrays)."""
    for r in range(fb.shape[0]):
        for c in range(3):
            if fb[r, c] != 0.0 or tw[r, c] != 0.0 or tb[r, c] != 0.0:
                return False
    return True


@njit(cache=True)
def _symmetrize(J, out):
    N = J.shape[0]
    for r in range(N):
        for c in range(N):
            out[r, c] = 0.5 * (J[r, c] + J[c, r])


@njit(cache=True)
def _lu_solve(A, b, LU, x):
    """x = −A⁻¹ b by LU with partial pivoting; False if A is singular (a zero pivot)."""
    _copy(LU, A)
    for r in range(b.shape[0]):
        x[r] = -b[r]
    return gauss_solve(LU, x, 0.0)[0]


@njit(cache=True)
def _direction(g, J, cons, Lm, y, LU, M, v, d):
    """Newton direction d (N,): Cholesky / eigenvalue-modified (conservative), LU / LM otherwise."""
    N = g.shape[0]
    if cons:
        if cholesky_factor(J, Lm):
            cholesky_newton(Lm, g, y, d)
            return
        if not (_finite(J) and _finite(g)):
            d[:] = np.nan  # the case cannot converge from here; it is reported unconverged
            return
        w, V = np.linalg.eigh(J)
        floor = 1e-6 * _maximum(1.0, _absmax(w))
        for i in range(N):
            acc = 0.0
            for r in range(N):
                acc += V[r, i] * g[r]
            v[i] = acc / max(abs(w[i]), floor)
        for r in range(N):
            acc = 0.0
            for i in range(N):
                acc += V[r, i] * v[i]
            d[r] = -acc
        return
    if _lu_solve(J, g, LU, d):
        fin = True
        for r in range(N):
            if not math.isfinite(d[r]):
                fin = False
        if fin:
            return
    # Levenberg–Marquardt: (JᵀJ + λI) d = −Jᵀ g
    lam = 1e-6 * _maximum(1.0, _absmax(J))
    for r in range(N):
        acc = 0.0
        for q in range(N):
            acc += J[q, r] * g[q]
        v[r] = acc
        for c in range(N):
            acc = 0.0
            for q in range(N):
                acc += J[q, r] * J[q, c]
            M[r, c] = acc
        M[r, r] += lam
    _lu_solve(M, v, LU, d)


@njit(cache=True)
def newton_workspace(n):
    N = 3 * n
    return (np.empty((n, 3)), np.empty(N), np.empty((N, N)),  # current θ, r, ∂r/∂θ
            np.empty((n, 3)), np.empty(N), np.empty((N, N)),  # trial
            np.empty((n, 3)), np.empty(N), np.empty((N, N)),  # first trial of the line search (fallback)
            np.empty((N, N)), np.empty((N, N)), np.empty((N, N)), np.empty((N, N)), np.empty(N), np.empty(N),
            np.empty(N), np.empty(N))


@njit(cache=True, inline="always")
def newton_case(lengths, k, th0, s, fw, fb, tw, tb, mub, bf, tol, max_iter, max_step, n_escapes, ws, nws, th_out):
    """Solve one case from θ0 (n, 3); θ written to ``th_out``.

    Returns (converged, iterations, residual, min_eig, energy, stable, pending): ``pending`` marks a
    converged case whose tangent stiffness passed the Cholesky test (stable; min_eig not computed).
    """
    n = th0.shape[0]
    N = 3 * n
    th, g, Jr, tt, gt, Jt, tf, gf, Jf, Js, Lm, LU, M, y, d, v, prod = nws
    cons = _conservative(fb, tw, tb)
    # the Jacobian flag of eval_case as a run-time boolean: a literal True/False would compile eval_case (the
    # largest kernel) once per literal
    jac, nojac = n >= 0, n < 0
    _copy(th, th0)
    _copy(th_out, th0)
    nan = np.nan
    e = eval_case(lengths, k, th, s, fw, fb, tw, tb, mub, bf, jac, g, Jr, ws)
    escapes = 0
    iters = 0
    for _ in range(max_iter + n_escapes + 1):
        if cons:
            _symmetrize(Jr, Js)
        rn = _absmax(g)
        for i in range(n):
            for a in range(3):
                prod[3 * i + a] = k[i, a] * th[i, a] - g[3 * i + a]
        qn = _absmax(prod)
        done = rn <= tol * _maximum(1.0, qn)
        moved = False
        if done:
            if not cons:
                _symmetrize(Jr, Js)
            if cholesky_factor(Js, Lm):
                _copy(th_out, th)
                return True, iters, rn, nan, e, True, True
            if not _finite(Js):
                _copy(th_out, th)
                return True, iters, rn, nan, e, False, False
            w, V = np.linalg.eigh(Js)
            lam = w[0]
            if not (cons and lam < -1e-9 * _maximum(1.0, _absmax(w)) and escapes < n_escapes):
                _copy(th_out, th)
                return True, iters, rn, lam, e, lam > 0, False
            # a saddle: leave it along the direction of negative curvature, to the side of lower U
            vm = 0.0
            for r in range(N):
                vm = max(vm, abs(V[r, 0]))
            for i in range(n):
                for a in range(3):
                    st = 0.1 * V[3 * i + a, 0] / vm
                    tt[i, a] = th[i, a] + st
                    tf[i, a] = th[i, a] - st
            up = eval_case(lengths, k, tt, s, fw, fb, tw, tb, mub, bf, nojac, gt, Jt, ws)
            um = eval_case(lengths, k, tf, s, fw, fb, tw, tb, mub, bf, nojac, gf, Jf, ws)
            _copy(th, tt if up <= um else tf)
            escapes += 1
            moved = True
        if iters >= max_iter:
            if not done:
                _copy(th_out, th)
                return False, iters, rn, nan, e, False, False
            return False, iters, np.inf, nan, nan, False, False
        if moved:
            e = eval_case(lengths, k, th, s, fw, fb, tw, tb, mub, bf, jac, g, Jr, ws)
            continue
        # ---- Newton direction and backtracking line search ----
        _direction(g, Js if cons else Jr, cons, Lm, y, LU, M, v, d)
        if cons:
            merit0 = e
            for r in range(N):
                prod[r] = g[r] * d[r]
            slope = _np_sum(prod)
        else:
            for r in range(N):
                prod[r] = g[r] * g[r]
            merit0 = 0.5 * _np_sum(prod)
            slope = -2.0 * merit0
        dmax = _absmax(d)
        alpha = max_step / _maximum(dmax, 1e-300)
        alpha = 1.0 if 1.0 <= alpha else alpha  # np.minimum(1, ·), NaN kept
        rn0 = rn
        for i in range(n):
            for a in range(3):
                tt[i, a] = th[i, a] + alpha * d[3 * i + a]
        et = eval_case(lengths, k, tt, s, fw, fb, tw, tb, mub, bf, jac, gt, Jt, ws)
        accepted = False
        ef = et
        for ls in range(40):
            if cons:
                m1 = et
            else:
                for r in range(N):
                    prod[r] = gt[r] * gt[r]
                m1 = 0.5 * _np_sum(prod)
            armijo = m1 <= merit0 + 1e-4 * alpha * slope
            tiny = (dmax * alpha < 1e-5) and (_absmax(gt) < rn0)
            if (armijo or tiny) and math.isfinite(m1):
                accepted = True
                break
            if ls == 0:  # keep the full step as the fallback (what the batched path keeps)
                tt, tf = tf, tt
                gt, gf = gf, gt
                Jt, Jf = Jf, Jt
                ef = et
            alpha *= 0.5
            if alpha < 1e-12:
                break
            for i in range(n):
                for a in range(3):
                    tt[i, a] = th[i, a] + alpha * d[3 * i + a]
            et = eval_case(lengths, k, tt, s, fw, fb, tw, tb, mub, bf, jac, gt, Jt, ws)
        if accepted:
            th, tt = tt, th
            g, gt = gt, g
            Jr, Jt = Jt, Jr
            e = et
        else:
            th, tf = tf, th
            g, gf = gf, g
            Jr, Jf = Jf, Jr
            e = ef
        iters += 1
    return False, iters, np.inf, nan, nan, False, False


@njit(cache=True, nogil=True)
def solve_range(lo, hi, lengths, k, th0, s, fw, fb, tw, tb, mub, bfield, tol, max_iter, max_step, n_escapes,
                th_out, conv, iters, res, mineig, energy, stable, pending):
    """Cases lo..hi−1 of a batch, one after the other (outputs indexed by case); releases the GIL, so that
    threads can run disjoint ranges of one batch at once."""
    n = th0.shape[1]
    ws = workspace(n)
    nws = newton_workspace(n)
    for b in range(lo, hi):
        c, it, r, lam, en, st, pe = newton_case(lengths[b], k[b], th0[b], s[b], fw[b], fb[b], tw[b], tb[b], mub[b],
                                                bfield[b], tol, max_iter, max_step, n_escapes, ws, nws, th_out[b])
        conv[b], iters[b], res[b], mineig[b], energy[b], stable[b], pending[b] = c, it, r, lam, en, st, pe


@njit(cache=True)
def solve_packed(geo, cur, n, tol, max_iter, max_step, n_escapes, th0, th_out, iters, fout, bout):
    """B cases of one model under currents only, each solved by :func:`newton_case` from θ0 (n, 3): the single
    compiled entry point of ``equilibrium.solve_cases``'s fast path (few arguments: the numba dispatch checks each
    one; the outputs allocated by the caller, cheaper than returning them).

    ``geo`` (packed, the same for every case): K, L (the numbers of coil points and of load points), link lengths
    (n+1), stiffness (3n), load arc lengths (L), dead forces (3L), B0·1e-3 (3), then each coil point's moment
    matrix (K, n_coils, 3): its body moment is ``cur[b] @ M_k`` (the first K load points; the others carry none).
    ``cur`` (B, n_coils) currents. Outputs per case b: θ ``th_out[b]``, ``iters[b]``, residual, min_eig, energy in
    ``fout[:, b]``, converged, stable, pending in ``bout[:, b]`` (as :func:`solve_range`). Returns the number of
    cases that did not converge.

    The cases are unpacked into :func:`solve_range`'s per-case arrays and solved by it (the same Newton, so the
    same results): the Newton loop is then compiled once, in :func:`solve_range`, instead of once more here
    (``np.int64(0)``, not a literal 0: a literal would compile :func:`solve_range` once more).
    """
    B, nc = cur.shape[0], cur.shape[1]
    K, L = int(geo[0]), int(geo[1])
    N = 3 * n
    o = N + n + 3
    Mk = geo[o + 4 * L + 3:o + 4 * L + 3 + 3 * K * nc].reshape((K, nc, 3))
    lengths, k, th, s = np.empty((B, n + 1)), np.empty((B, n, 3)), np.empty((B, n, 3)), np.empty((B, L))
    fw, zero, mub, bf = np.empty((B, L, 3)), np.zeros((B, L, 3)), np.zeros((B, L, 3)), np.empty((B, 3))
    for b in range(B):
        for i in range(n + 1):
            lengths[b, i] = geo[2 + i]
        for i in range(n):
            for a in range(3):
                k[b, i, a] = geo[n + 3 + 3 * i + a]
                th[b, i, a] = th0[i, a]
        for i in range(L):
            s[b, i] = geo[o + i]
            for a in range(3):
                fw[b, i, a] = geo[o + L + 3 * i + a]
        for a in range(3):
            bf[b, a] = geo[o + 4 * L + a]
        for i in range(K):
            for a in range(3):
                acc = 0.0
                for c in range(nc):
                    acc += cur[b, c] * Mk[i, c, a]
                mub[b, i, a] = acc
    solve_range(np.int64(0), B, lengths, k, th, s, fw, zero, zero, zero, mub, bf, tol, max_iter, max_step, n_escapes,
                th_out, bout[0], iters, fout[0], fout[1], fout[2], bout[1], bout[2])
    failed = 0
    for b in range(B):
        failed += not bout[0, b]
    return failed
