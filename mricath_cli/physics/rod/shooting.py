"""Multiple-shooting solver of the static Cosserat rod (the equations and the discretization: :mod:`.model`).

Solver: multiple shooting. The rod is cut into M segments (boundaries at every load
point, the coil-set ends when spread, and more to keep segments ≤ L/segments). The
unknowns are the base wrench (6) and the full state at each interior segment start
(12 each, the rotation as a body-frame increment R exp(δθ̂)); the residuals are the
state mismatches at the segment joints and the free-tip wrench. All segments (and the
12 finite-difference perturbations of each) are integrated at once with fixed-step
RK4, vectorized over the batch; Newton's method with a backtracking line search runs
on the resulting block-bidiagonal system (dense LU). Cases that fail are retried with
adaptive load continuation from the unloaded shape. Cases that still fail are
reported with ``converged = False``.
"""

from __future__ import annotations

import time

import numpy as np

from .._arrays import kernel_array
from .._threads import run_ranges, single_threaded
from .._so3 import cross, exp_so3, hat, left_jacobian
from ..catheter import Catheter
from ..loads import WrenchArrays
from .model import _E3, _EPS, _NT, _NX, RodParams, RodSolution, _Loads, _Rod, _setup


# ---------------------------------------------------------------------------------------
# integration kernels
# ---------------------------------------------------------------------------------------
def _rhs(y, fd, mud, rod: _Rod):
    """dy/ds̃ of the Cosserat equations for stacked states y (..., 18).

    û = hat(u* + c ⊙ Rᵀm) is formed in one product with the precomputed (3, 9) map
    ``rod.Ec`` (= diag(c) · hat-basis), since small-axis elementwise ops are slow in numpy.
    """
    sh = y.shape[:-1]
    R = y[..., 3:12].reshape(sh + (3, 3))
    RTm = (y[..., None, 15:18] @ R)[..., 0, :]
    uh = RTm @ rod.Ec
    if rod.ush is not None:
        uh += rod.ush
    out = np.empty(y.shape)
    out[..., 3:12] = (R @ uh.reshape(sh + (3, 3))).reshape(sh + (9,))
    if rod.d is None:
        dp = R[..., :, 2]
    else:
        RTn = (y[..., None, 12:15] @ R)[..., 0, :]
        dp = (R @ (_E3 + rod.d * RTn)[..., None])[..., 0]
    out[..., 0:3] = dp
    out[..., 12:15] = -fd
    dm = ((y[..., 12:15] @ _EPS).reshape(sh + (3, 3)) @ dp[..., None])[..., 0]  # n × p'
    if mud is not None:
        dm += (R @ mud[..., None])[..., 0] @ rod.Bh.T  # − (R μ) × b
    out[..., 15:18] = dm
    return out


def _rk4(y, h, fd, mud, rod: _Rod, steps: int, seg=None):
    """Fixed-step RK4 over a length h (broadcast (..., 1)) in ``steps`` steps (compiled kernel).

    ``fd``/``mud`` broadcast against ``y[..., :3]``; ``seg`` (broadcast against ``y[..., 0]``) is
    the segment of each row, for the per-segment compliances of a segmented body.
    :func:`_rk4_numpy` is the vectorized reference.
    """
    from ._kernel import rk4_kernel

    y = np.asarray(y, float)
    sh = y.shape[:-1]
    K = int(np.prod(sh))
    if rod.cseg is None:
        C = kernel_array(np.broadcast_to(np.asarray(rod.c, float), (K, 3)))
    else:
        C = kernel_array(rod.cseg[np.broadcast_to(seg, sh).reshape(K)])
    Y = kernel_array(y.reshape(K, _NX))
    H = kernel_array(np.broadcast_to(h, sh + (1,)).reshape(K))
    FD = kernel_array(np.broadcast_to(fd, sh + (3,)).reshape(K, 3))
    MUD = np.zeros((K, 3)) if mud is None else kernel_array(np.broadcast_to(mud, sh + (3,)).reshape(K, 3))
    us = rod.us if rod.ush is not None else np.zeros(3)
    d = np.zeros(3) if rod.d is None else np.asarray(rod.d, float)
    out = np.empty((K, _NX))
    rk4_kernel(Y, H, FD, MUD, C, kernel_array(us), kernel_array(d), rod.d is not None,
               kernel_array(rod.bt), int(steps), out)
    return out.reshape(sh + (_NX,))


def _rk4_numpy(y, h, fd, mud, rod: _Rod, steps: int):
    """Fixed-step RK4 over a length h (broadcast (..., 1)) in ``steps`` steps (numpy reference)."""
    dt = h / steps
    half = 0.5 * dt
    sixth = dt / 6.0
    for _ in range(steps):
        k1 = _rhs(y, fd, mud, rod)
        k2 = _rhs(y + half * k1, fd, mud, rod)
        k3 = _rhs(y + half * k2, fd, mud, rod)
        k4 = _rhs(y + dt * k3, fd, mud, rod)
        y = y + sixth * (k1 + 2.0 * (k2 + k3) + k4)
    return y


def _segment_ends(Y, rod: _Rod, ld: _Loads):
    """Integrate every segment from its start state Y (B, M, C, 18) and apply its end jump."""
    lam = ld.lam[:, None, None, None]
    fd = lam * ld.fd[:, :, None]
    mud = None if ld.mud is None else lam * ld.mud[:, :, None]
    ye = _rk4(Y, rod.h[None, :, None, None], fd, mud, rod, rod.steps, np.arange(rod.M)[None, :, None])
    return _jump(ye, ld, rod)


def _jump(y, ld: _Loads, rod: _Rod):
    """Point-load jump conditions n⁺ = n⁻ − F, m⁺ = m⁻ − τ at every segment end."""
    lam = ld.lam[:, None, None, None]
    F = ld.Fw[:, :, None]
    T = ld.Tw[:, :, None]
    if ld.body or ld.magnetic:
        R = y[..., 3:12].reshape(y.shape[:-1] + (3, 3))
        if ld.body:
            F = F + (R @ ld.Fb[:, :, None, :, None])[..., 0]
            T = T + (R @ ld.Tb[:, :, None, :, None])[..., 0]
        if ld.magnetic:
            T = T - (R @ ld.mu[:, :, None, :, None])[..., 0] @ rod.Bh.T  # + (R μ) × b
    y = y.copy()
    y[..., 12:15] -= lam * F
    y[..., 15:18] -= lam * T
    return y


# ---------------------------------------------------------------------------------------
# multiple shooting
# ---------------------------------------------------------------------------------------
_GEN = hat(np.eye(3))  # (3, 3, 3): hat(e_a)


def _mismatch(Ye, Y, rod: _Rod):
    """Residual blocks (B, M, C, 12): joint mismatches Φ_k(Y_k) ⊖ Y_{k+1}; the tip wrench in the last block.

    The rotation mismatch is vee(skew(R_{k+1}ᵀ R_end)), zero exactly when the frames agree.
    """
    B, M, C = Ye.shape[:3]
    out = np.zeros((B, M, C, _NT))
    if M > 1:
        Yn = Y[:, 1:, None]
        out[:, :-1, :, 0:3] = Ye[:, :-1, :, 0:3] - Yn[..., 0:3]
        Rn = Yn[..., 3:12].reshape(B, M - 1, 1, 3, 3)
        Re = Ye[:, :-1, :, 3:12].reshape(B, M - 1, C, 3, 3)
        A = np.swapaxes(Rn, -1, -2) @ Re
        out[:, :-1, :, 3] = 0.5 * (A[..., 2, 1] - A[..., 1, 2])
        out[:, :-1, :, 4] = 0.5 * (A[..., 0, 2] - A[..., 2, 0])
        out[:, :-1, :, 5] = 0.5 * (A[..., 1, 0] - A[..., 0, 1])
        out[:, :-1, :, 6:12] = Ye[:, :-1, :, 12:18] - Yn[..., 12:18]
    out[:, -1, :, 6:12] = Ye[:, -1, :, 12:18]
    return out


def _flat(blocks):
    """(B, M, 12) residual blocks → (B, N) with N = 12 (M − 1) + 6."""
    B, M = blocks.shape[:2]
    return np.concatenate([blocks[:, :-1].reshape(B, -1), blocks[:, -1, 6:12]], axis=1)


def _unflat(delta, M):
    """(B, N) unknown increments → per-segment tangents (B, M, 12) (segment 0: only δn, δm)."""
    B = delta.shape[0]
    d = np.zeros((B, M, _NT))
    d[:, 0, 6:12] = delta[:, :6]
    d[:, 1:] = delta[:, 6:].reshape(B, M - 1, _NT)
    return d


def _retract(Y, d):
    """Y ⊕ d: p + δp, R exp(δθ̂), n + δn, m + δm."""
    B, M = Y.shape[:2]
    out = Y.copy()
    out[..., 0:3] += d[..., 0:3]
    R = Y[..., 3:12].reshape(B, M, 3, 3)
    out[..., 3:12] = (R @ exp_so3(d[..., 3:6])).reshape(B, M, 9)
    out[..., 12:18] += d[..., 6:12]
    return out


def _residual(Y, rod, ld):
    Ye = _segment_ends(Y[:, :, None], rod, ld)
    return _flat(_mismatch(Ye, Y, rod)[:, :, 0])


def _residual_and_jacobian(Y, rod: _Rod, ld: _Loads, fd_step: float):
    """Residual (B, N) and its Jacobian (B, N, N) by forward differences of every segment map."""
    B, M = Y.shape[:2]
    N = 12 * (M - 1) + 6
    # p does not enter the right-hand side: ∂(segment end)/∂p_start = [I; 0], so only the
    # 9 columns of δθ, δn, δm are differenced.
    eps = np.full((B, M, 9), fd_step)
    eps[..., 3:9] *= np.maximum(1.0, np.abs(Y[..., 12:18]).max(axis=-1, keepdims=True))
    Yc = np.repeat(Y[:, :, None], 10, axis=2)
    R = Y[..., 3:12].reshape(B, M, 3, 3)
    dR = (R[:, :, None] @ _GEN) * eps[..., 0:3, None, None]  # (B, M, 3, 3, 3)
    Yc[:, :, 1:4, 3:12] += dR.reshape(B, M, 3, 9)
    Yc[:, :, 4 + np.arange(6), 12 + np.arange(6)] += eps[..., 3:9]
    Ye = _segment_ends(Yc, rod, ld)
    blk = _mismatch(Ye, Y, rod)  # (B, M, 10, 12)
    r = _flat(blk[:, :, 0])
    A = np.zeros((B, M, _NT, _NT))  # (B, M, rows, cols)
    A[:, :-1, np.arange(3), np.arange(3)] = 1.0
    A[:, :, :, 3:] = np.swapaxes((blk[:, :, 1:] - blk[:, :, :1]) / eps[..., None], -1, -2)
    J = np.zeros((B, N, N))
    for k in range(M):
        c0, cs = (0, slice(6, 12)) if k == 0 else (6 + 12 * (k - 1), slice(0, 12))
        nc = 6 if k == 0 else 12
        if k < M - 1:
            J[:, 12 * k:12 * k + 12, c0:c0 + nc] = A[:, k, :, cs]
            J[:, 12 * k + np.arange(12), 6 + 12 * k + np.arange(12)] = -1.0
        else:
            J[:, 12 * k:12 * k + 6, c0:c0 + nc] = A[:, k, 6:12, cs]
    return r, J


def _kernel_args(rod: _Rod, ld: _Loads):
    """The per-case and shared arrays of the compiled shooting kernels (``_rod_kernel``)."""
    B, M = ld.Fw.shape[:2]
    f = lambda a: np.ascontiguousarray(a, dtype=float)  # noqa: E731
    C = rod.cseg if rod.cseg is not None else np.broadcast_to(rod.c, (M, 3))
    mud = np.zeros((B, M, 3)) if ld.mud is None else ld.mud
    us = rod.us if rod.ush is not None else np.zeros(3)
    d = np.zeros(3) if rod.d is None else rod.d
    return (f(ld.lam), f(rod.h), int(rod.steps), f(C), f(ld.fd), f(mud), f(ld.Fw), f(ld.Fb), f(ld.Tw), f(ld.Tb),
            f(ld.mu), f(us), f(d), rod.d is not None, f(rod.bt))


def _newton(Y, rod: _Rod, ld: _Loads, p: RodParams, tol):
    """Damped Newton on the multiple-shooting system, per case in compiled code.

    Every iteration takes a fresh forward-difference Jacobian and solves the block-bidiagonal
    system by condensing (``_rod_kernel``: linear in the number of segments); a
    backtracking line search on ‖r‖₂ globalizes. Cases that stagnate (no halving of ‖r‖ over
    6 iterations), whose line search fails or that exhaust ``max_iter`` are returned
    unconverged. ``tol`` is a scalar or one value per case.
    Returns Y, converged, iterations, residual (max-abs), segment maps integrated.
    """
    from ._kernel import newton_range

    B = Y.shape[0]
    Y = np.array(Y, dtype=float, order="C")
    conv = np.zeros(B, np.bool_)
    iters = np.zeros(B, np.int64)
    res = np.zeros(B)
    work = np.zeros(B, np.int64)
    tol = np.ascontiguousarray(np.broadcast_to(np.asarray(tol, float), (B,)))
    run_ranges(newton_range, B, (Y, *_kernel_args(rod, ld), tol, int(p.max_iter), float(p.fd_step), conv, iters, res,
                                 work), serial_max=1, min_size=1, tasks_per_thread=TASKS_PER_THREAD)
    return Y, conv, iters, res, work


# ---------------------------------------------------------------------------------------
# initial guesses
# ---------------------------------------------------------------------------------------
def _unloaded(rod: _Rod, B: int):
    """The exact unloaded shape at the segment starts: R = exp(s ũ*), p = s J_l(s ũ*) e_z; n = m = 0."""
    s = rod.nodes[:-1]
    th = s[:, None] * rod.us
    Y = np.zeros((B, rod.M, _NX))
    Y[..., 3:12] = exp_so3(th).reshape(rod.M, 9)
    Y[..., 0:3] = s[:, None] * left_jacobian(th)[..., :, 2]
    return Y


def _statics_guess(Y, rod: _Rod, ld: _Loads):
    """Internal wrench at the segment starts that balances the loads on the geometry of Y."""
    B, M = Y.shape[:2]
    Ye = _rk4(Y, rod.h[None, :, None], np.zeros((1, 1, 3)), None, rod, 1, np.arange(rod.M)[None, :])  # geometry at the ends
    Y0 = Ye.copy()
    Y0[..., 12:18] = 0.0
    jumped = _jump(Y0[:, :, None], ld, rod)[:, :, 0]
    F = -jumped[..., 12:15]  # point force at each segment end
    T = -jumped[..., 15:18]
    x = Ye[..., 0:3]
    lam = ld.lam[:, None, None]
    fseg = lam * ld.fd * rod.h[None, :, None]
    xm = 0.5 * (Y[..., 0:3] + x)
    Tseg = np.zeros_like(fseg)
    if ld.mud is not None:
        R = Y[..., 3:12].reshape(B, M, 3, 3)
        Tseg = -(R @ (lam * ld.mud)[..., None])[..., 0] @ rod.Bh.T * rod.h[None, :, None]
    Ft = F + fseg
    Mt = cross(x, F) + T + cross(xm, fseg) + Tseg  # about the origin
    rc = lambda a: np.flip(np.cumsum(np.flip(a, 1), 1), 1)  # noqa: E731  Σ_{j ≥ k}
    n = rc(Ft)
    m = rc(Mt) - cross(Y[..., 0:3], n)
    out = Y.copy()
    out[..., 12:15] = n
    out[..., 15:18] = m
    return out


def _max_turn(Ya, Yb):
    """Largest rotation angle between corresponding segment-start frames of two states (B,)."""
    Ra = Ya[..., 3:12].reshape(Ya.shape[:-1] + (3, 3))
    Rb = Yb[..., 3:12].reshape(Yb.shape[:-1] + (3, 3))
    tr = np.einsum("...ij,...ij->...", Ra, Rb)
    return np.arccos(np.clip(0.5 * (tr - 1.0), -1.0, 1.0)).max(axis=-1)


def _continuation(Yu, Ystat, rod: _Rod, ld: _Loads, p: RodParams, level, guess=None, on_done=None):
    """Load continuation λ → 1, per case and batched (paper's large-deflection loads).

    The first step goes from ``guess`` (or the statics guess on the unloaded shape) to
    λ₁ = min(1, first_step_level / level), where ``level`` is the linear estimate of the
    bending angle at full load; each further step multiplies λ by at most
    ``continuation_growth``. A failed step is retried at the geometric mean of the two
    load levels, up to ``max_halvings`` times per case. Intermediate steps are solved to
    ``continuation_tol``, the last to ``tol``. ``on_done(n)`` (optional) is told the
    number of cases finished (converged at full load or failed) after every step.
    """
    B = Yu.shape[0]
    lam = np.zeros(B)
    first = np.minimum(1.0, p.first_step_level / np.maximum(level, 1e-300))
    if guess is not None:
        first[:] = 1.0
    growth = np.full(B, float(p.continuation_growth))
    Y = Yu.copy()
    iters = np.zeros(B, int)
    nsteps = np.zeros(B, int)
    work = np.zeros(B, int)
    halv = np.zeros(B, int)
    res = np.full(B, np.inf)
    failed = np.zeros(B, bool)
    while True:
        act = np.flatnonzero((lam < 1.0) & ~failed)
        if on_done is not None:
            on_done(B - act.size)
        if not act.size:
            break
        start = lam[act] == 0.0
        target = np.where(start, first[act], np.minimum(1.0, lam[act] * growth[act]))
        lt = ld.take(act).with_lam(target * ld.lam[act])
        Yg = Y[act].copy()
        if np.any(start):
            st = act[start]
            if guess is not None and halv[st].max(initial=0) == 0:
                Yg[start] = guess[st]
            else:  # the statics guess on the unloaded shape is linear in the load factor
                Yg[start] = Ystat[st]
                Yg[start, :, 12:18] *= target[start, None, None]
        tol = np.where(target >= 1.0, p.tol, p.continuation_tol)
        Yn, c, it, r, w = _newton(Yg, rod, lt, p, tol)
        iters[act] += it
        work[act] += w
        # branch following: a continuation step may not turn any cross-section by more
        # than max_step_rotation_rad (else it may have jumped to another equilibrium)
        cont = c & ((guess is None) | ~start)
        if np.any(cont):
            turn = _max_turn(Y[act[cont]], Yn[cont])
            c[np.flatnonzero(cont)[turn > p.max_step_rotation_rad]] = False
        good = act[c]
        Y[good] = Yn[c]
        lam[good] = target[c]
        res[good] = r[c]
        nsteps[good] += 1
        bad = act[~c]
        res[bad] = np.minimum(res[bad], r[~c])
        halv[bad] += 1
        b0 = bad[lam[bad] == 0.0]
        first[b0] = first[b0] / p.continuation_growth
        growth[bad] = np.sqrt(growth[bad])
        failed[bad[halv[bad] > p.max_halvings]] = True
    # a case that failed along the way keeps its last iterate (flagged)
    return Y, lam >= 1.0, iters, res, nsteps, work


# ---------------------------------------------------------------------------------------
# public API
# ---------------------------------------------------------------------------------------
def _magnetic_level(rod: _Rod, ld: _Loads):
    """Σ |μ| |b̃| over the coil sets (point and spread), per case."""
    bn = np.linalg.norm(rod.bt)
    lev = np.linalg.norm(ld.mu, axis=-1).sum(axis=1) * bn
    if ld.mud is not None:
        lev = lev + (np.linalg.norm(ld.mud, axis=-1) * rod.h).sum(axis=1) * bn
    return lev * ld.lam


def _solve_batch(rod: _Rod, ld: _Loads, p: RodParams, guess=None, on_done=None):
    B = ld.lam.size
    Yu = _unloaded(rod, B)
    stat = _statics_guess(Yu, rod, ld)
    # linear estimate of the bending angle: the straight rod's moments, and the magnitude
    # of the coil couples |μ||B| L/EI whatever their direction (μ anti-parallel to B destabilizes)
    level = np.maximum(np.abs(stat[..., 15:18]).max(axis=(1, 2)), _magnetic_level(rod, ld))
    if rod.cseg is not None:  # the softest section bends most
        level = level * max(1.0, float(rod.cseg[:, :2].max()))
    if guess is None:
        return _continuation(Yu, stat, rod, ld, p, level, on_done=on_done)
    Y, conv, it, res, ns, work = _continuation(Yu, stat, rod, ld, p, level, guess)
    if not conv.all():  # the previous solution was a poor start: begin again from the unloaded shape
        bad = np.flatnonzero(~conv)
        Y2, c2, it2, r2, ns2, w2 = _continuation(Yu[bad], stat[bad], rod, ld.take(bad), p, level[bad])
        Y[bad], conv[bad], res[bad], ns[bad] = Y2, c2, r2, ns2
        it[bad] += it2
        work[bad] += w2
    return Y, conv, it, res, ns, work


_PARITY_CACHE: dict = {}  # sign det J of the unloaded rod per discretization (pure function of the key)


TASKS_PER_THREAD = 4
"""A batch of rod solves (≥ 2 cases, ~1.5 ms each) is split into about this many ranges per thread, handed out to
numba's thread count as threads come free (:func:`.._threads.run_ranges`; the kernels release the GIL)."""

PARITY_PARALLEL_MIN = 256
"""Batches of at least this many cases take their parity on threads. One case's parity is one Jacobian
(~0.14 ms). Set when the parallel parity ran in a numba parallel region, whose GNU OpenMP threads spun for ~10 ms
of CPU after it: along the demo trajectory (16 cases) that parity cost 2.06 ms CPU and 3.06 ms wall per case, the
serial one 1.49 ms and 2.23 ms (make bench's rod row). The threads are now a pool that waits without spinning."""


def _parity(Y, rod: _Rod, ld: _Loads, p: RodParams):
    """sign det of the shooting Jacobian at Y, relative to the unloaded rod's (+1 / −1).

    det changes sign exactly when an eigenvalue of the tangent stiffness crosses zero, so
    −1 flags an equilibrium of odd Morse index (unstable) reached along the path from the
    stable unloaded rod.
    """
    from ._kernel import jacobian_sign_range

    sgn = np.zeros(Y.shape[0])
    run_ranges(jacobian_sign_range, Y.shape[0], (np.ascontiguousarray(Y), *_kernel_args(rod, ld), float(p.fd_step), sgn),
               serial_max=PARITY_PARALLEL_MIN - 1, min_size=16, tasks_per_thread=TASKS_PER_THREAD)
    key = (rod.nodes.tobytes(), rod.us.tobytes(), rod.c.tobytes(), None if rod.d is None else rod.d.tobytes(),
           rod.steps, p.fd_step, None if rod.cseg is None else rod.cseg.tobytes())
    ref = _PARITY_CACHE.get(key)
    if ref is None:
        l0 = ld.take([0]).with_lam([0.0])
        s0 = np.zeros(1)
        jacobian_sign_range(0, 1, _unloaded(rod, 1), *_kernel_args(rod, l0), float(p.fd_step), s0)
        ref = _PARITY_CACHE.setdefault(key, float(s0[0]))
    return sgn * ref


def _sample(Y, rod: _Rod, ld: _Loads, s_out_mm):
    """Positions and rotations at arc lengths s_out: integrate from the start of the holding segment
    (compiled ``sample_kernel``; rotations projected onto SO(3) by the polar factor)."""
    from ._kernel import sample_kernel

    B = Y.shape[0]
    s = np.atleast_1d(np.asarray(s_out_mm, float)) / rod.L
    k = np.clip(np.searchsorted(rod.nodes, s, side="right") - 1, 0, rod.M - 1)
    ds = s - rod.nodes[k]
    lam, h, steps, C, fd, mud, *_, us, d, shear, b = _kernel_args(rod, ld)
    pos = np.empty((B, s.size, 3))
    rot = np.empty((B, s.size, 9))
    sample_kernel(np.ascontiguousarray(Y), k.astype(np.int64), ds, lam, steps, C, fd, mud, us, d, shear, b, pos, rot)
    return pos * rod.L, rot.reshape(B, s.size, 3, 3)


def _initial_states(initial, rod: _Rod, B: int):
    """Validate and broadcast warm-start states (B or 1, M, 18) of an earlier solve."""
    Y0 = np.asarray(initial, float)
    if Y0.ndim != 3 or Y0.shape[1:] != (rod.M, _NX) or Y0.shape[0] not in (1, B):
        raise ValueError(f"initial states of shape {Y0.shape} do not fit this discretization ({B} or 1, {rod.M}, {_NX}): "
                         "they must come from a solve of the same catheter and rod parameters")
    if not np.all(np.isfinite(Y0)):
        raise ValueError("initial states are not finite")
    return np.ascontiguousarray(np.broadcast_to(Y0, (B, rod.M, _NX)))


@single_threaded
def solve_rod(catheter: Catheter, currents_a: np.ndarray | None, wrenches: WrenchArrays | None,
              s_out_mm: np.ndarray, params: RodParams | None = None, warm_start: bool = False,
              on_cases=None, initial: np.ndarray | None = None) -> RodSolution:
    """Static equilibrium of the Cosserat rod for B load cases, sampled at ``s_out_mm`` (S,).

    ``currents_a`` (B, n_coils) drive the coil couples μ(R(s_c)) × B0; ``wrenches`` are
    point wrenches (world-fixed or body-following); gravity with buoyancy acts along the
    tube and at the coil sets. ``warm_start=True`` treats the cases as a trajectory:
    each starts from the previous solution (falling back to continuation from the
    unloaded shape). ``initial`` (B or 1, M, 18), the ``state`` of an earlier solution of
    the same catheter and parameters, starts every case (or, with ``warm_start``, the
    first) from it, with the same fallback. Non-converged cases are flagged
    (``converged == False``). ``on_cases(done, B)`` (optional, e.g. a progress bar) is told
    how many cases are finished.
    """
    p = params or RodParams()
    if currents_a is not None:
        B = np.shape(currents_a)[0]
    elif wrenches is not None:
        B = wrenches.batch
    else:
        B = 1
    rod, ld = _setup(catheter, currents_a, wrenches, p, B)
    Y0 = None if initial is None else _initial_states(initial, rod, B)
    t0 = time.perf_counter()
    if not warm_start or B == 1:
        Y, conv, iters, res, ncont, work = _solve_batch(rod, ld, p, guess=Y0,
                                                  on_done=None if on_cases is None else lambda n: on_cases(n, B))
        times = np.full(B, (time.perf_counter() - t0) / B)
    else:
        Y, conv, iters, res, ncont, work, times = _solve_trajectory(rod, ld, p, None if Y0 is None else Y0[:1], on_cases)
    stable = np.ones(B, bool)
    if p.check_stability and np.any(conv):
        tc = time.perf_counter()
        ci = np.flatnonzero(conv)
        stable[ci] = _parity(Y[ci], rod, ld.take(ci), p) > 0
        times += (time.perf_counter() - tc) / B
        work[ci] += 10 * rod.M
    x, R = _sample(Y, rod, ld, s_out_mm)
    work += np.size(s_out_mm)
    base = np.concatenate([Y[:, 0, 12:15] * rod.EI / rod.L**2, Y[:, 0, 15:18] * rod.EI / rod.L], axis=1)
    return RodSolution(np.asarray(s_out_mm, float).copy(), x, R, conv, iters, res, base, times, ncont, stable, Y, work)


def _solve_trajectory(rod: _Rod, ld: _Loads, p: RodParams, prev, on_cases):
    """Cases one after the other, each warm-started from the last converged one (branch following)."""
    B = ld.lam.size
    Y = np.zeros((B, rod.M, _NX))
    conv = np.zeros(B, bool)
    iters = np.zeros(B, int)
    res = np.zeros(B)
    ncont = np.zeros(B, int)
    work = np.zeros(B, int)
    times = np.zeros(B)
    for b in range(B):
        tb = time.perf_counter()
        out = _solve_batch(rod, ld.take(slice(b, b + 1)), p, prev)
        Y[b], conv[b], iters[b], res[b], ncont[b], work[b] = (o[0] for o in out)
        if conv[b]:
            prev = out[0]
        times[b] = time.perf_counter() - tb
        if on_cases is not None:
            on_cases(b + 1, B)
    return Y, conv, iters, res, ncont, work, times
