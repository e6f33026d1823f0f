"""Quasi-static equilibrium of the PRB model (paper eq. 8), batched.

The potential of eq. (8) is

    U(θ) = ½ θᵀ K θ − Σ_i B0ᵀ μ_i(θ, u_i) + Σ_j (v_j(θ) − w_j(θ, F_j)),

whose stationarity reads  r(θ) = K θ − Q(θ) = 0  with the generalized forces

    Q_i = W_iᵀ m_i,    m_i = Σ_{ℓ distal of i} (x_ℓ − P_i) × f_ℓ + τ_ℓ + μ_ℓ × B0,

where W_i = R_1⋯R_{i−1} J_l(θ_i) maps θ̇_i to the world angular velocity of joint i
(eq. 5) — exactly τ = Jᵀ F of eq. (7) summed over all load points. The analytic
tangent stiffness ∂Q/∂θ has blocks (i, k), c = max(i, k),

    ∂Q_i/∂θ_k = W_iᵀ N_c W_k + [k < i] W_iᵀ m̂_i W_k + [k = i] D_i + follower terms,
    N_c = Σ_{ℓ distal of c} (f̂_ℓ x̂_ℓ + B̂0 μ̂_ℓ) − Ŝ_{f,c} P̂_c,

with D_i[:, a] = (∂J_l/∂θ_a)ᵀ (R_cum[i−1]ᵀ m_i). For conservative loads (dead forces,
gravity, magnetic moments) K − ∂Q/∂θ is the (symmetric) Hessian of U.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .._arrays import kernel_array
from .._so3 import cross, hat, left_jacobian_dT
from ..loads import PackedLoads
from .._threads import run_ranges, single_threaded
from .kinematics import PRBModel, chain, link_index


@dataclass
class Evaluation:
    """Potential, residual and (optionally) its Jacobian at a batch of configurations."""

    energy: np.ndarray  # (B,) U(θ) in N·mm (conservative part; exact when loads are conservative)
    residual: np.ndarray  # (B, 3n) r = Kθ − Q, in N·mm
    jacobian: np.ndarray | None  # (B, 3n, 3n) ∂r/∂θ = K − ∂Q/∂θ


_EYE9 = np.eye(3).reshape(9)


def _hat_pair_sum(DT: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Σ_ℓ D[ℓ,c] â_ℓ b̂_ℓ for every c: DT (B,n,L), a, b (B,L,3) → (B,n,3,3).

    Uses â b̂ = b aᵀ − (a·b) I.
    """
    B, L = a.shape[:2]
    terms = (b[..., :, None] * a[..., None, :]).reshape(B, L, 9) - (a * b).sum(-1)[..., None] * _EYE9
    return (DT @ terms).reshape(B, DT.shape[1], 3, 3)


def _rotate(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    return (R @ v[..., None])[..., 0]


def evaluate(lengths: np.ndarray, stiffness: np.ndarray, theta: np.ndarray, loads: PackedLoads,
             need_jacobian: bool = True) -> Evaluation:
    """Energy U, residual r = Kθ − Q and ∂r/∂θ for a batch (see module docstring).

    ``lengths`` (B, n+1), ``stiffness`` (B, n, 3), ``theta`` (B, n, 3). Runs the compiled
    kernel (:mod:`._kernel`); :func:`evaluate_numpy` is the vectorized reference.
    """
    from ._kernel import evaluate_kernel

    B, n = theta.shape[:2]
    N = 3 * n
    energy = np.empty(B)
    resid = np.empty((B, N))
    jac = np.empty((B, N, N)) if need_jacobian else np.empty((0, N, N))
    f64 = kernel_array
    evaluate_kernel(f64(lengths), f64(stiffness), f64(theta), f64(loads.s_mm), f64(loads.f_world), f64(loads.f_body),
                    f64(loads.tau_world), f64(loads.tau_body), f64(loads.mu_body), f64(loads.b_field), need_jacobian,
                    energy, resid, jac)
    return Evaluation(energy, resid, jac if need_jacobian else None)


def evaluate_numpy(lengths: np.ndarray, stiffness: np.ndarray, theta: np.ndarray, loads: PackedLoads,
                   need_jacobian: bool = True) -> Evaluation:
    """Vectorized numpy reference of :func:`evaluate` (same formulas, batched with matmul)."""
    B, n = theta.shape[:2]
    ch = chain(lengths, theta)
    # --- load points in the world -----------------------------------------------------
    j = link_index(ch.z[:, 1:], loads.s_mm)  # (B, L)
    bidx = np.arange(B)[:, None]
    Rl = ch.R_cum[bidx, j]  # (B, L, 3, 3)
    x = ch.P[bidx, j] + Rl[..., :, 2] * (loads.s_mm - ch.z[bidx, j])[..., None]
    bf = loads.b_field[:, None, :]
    mu = _rotate(Rl, loads.mu_body)
    tau = loads.tau_world + cross(mu, bf)
    f = loads.f_world
    if loads.follower:
        f_fol = _rotate(Rl, loads.f_body)
        t_fol = _rotate(Rl, loads.tau_body)
        f = f + f_fol
        tau = tau + t_fol
    M = cross(x, f) + tau  # moment about the origin of each load point
    DT = (j[:, None, :] > _arange(n)[:, None]).astype(float)  # (B, n, L): load ℓ distal of joint i
    Sf = DT @ f  # (B, n, 3)
    SM = DT @ M
    P = ch.P[:, 1:]  # joint positions (B, n, 3)
    m = SM - cross(P, Sf)  # moment of distal loads about joint i
    WT = np.swapaxes(ch.W, -1, -2)
    Q = _rotate(WT, m)  # W_iᵀ m_i
    kth = stiffness * theta
    resid = (kth - Q).reshape(B, 3 * n)
    energy = 0.5 * (kth * theta).sum((1, 2)) - (loads.f_world * x).sum((1, 2)) - (mu * bf).sum((1, 2))
    if not need_jacobian:
        return Evaluation(energy, resid, None)

    # --- tangent stiffness ∂Q/∂θ -------------------------------------------------------
    Nc = _hat_pair_sum(DT, f, x) - hat(Sf) @ hat(P)  # Σ f̂ x̂ − Ŝ_f P̂
    Smu = DT @ mu  # Σ B̂ μ̂ = Σ (μ Bᵀ − (B·μ) I)
    Nc = Nc + Smu[..., :, None] * bf[:, :, None, :] - (Smu * bf).sum(-1)[..., None, None] * _I3
    cmax = _cmax(n)  # c = max(i, k)
    inner = Nc[:, cmax]  # (B, n, n, 3, 3)
    if loads.follower:
        Fc = _hat_pair_sum(DT, x, f_fol) + hat(DT @ t_fol)  # Σ x̂ f̂_fol + Ŝ_τ,fol, per c
        inner = inner - Fc[:, cmax] + hat(P)[:, :, None] @ hat(DT @ f_fol)[:, cmax]  # − [Fc − P̂_i Ŝ_ff,c]
    T = WT[:, :, None] @ inner @ ch.W[:, None, :]  # (B, n, n, 3, 3)
    il, kl = _tril(n)
    if il.size:
        T[:, il, kl] += (WT @ hat(m))[:, il] @ ch.W[:, kl]
    m_local = _rotate(np.swapaxes(ch.R_cum[:, :-1], -1, -2), m)
    idx = _arange(n)
    T[:, idx, idx] += left_jacobian_dT(theta, m_local, ch.coeffs)
    J = -T.transpose(0, 1, 3, 2, 4).reshape(B, 3 * n, 3 * n)
    J[:, _arange(3 * n), _arange(3 * n)] += stiffness.reshape(B, 3 * n)
    return Evaluation(energy, resid, J)


_CACHE: dict = {}


def _cmax(n: int) -> np.ndarray:
    key = ("cmax", n)
    if key not in _CACHE:
        _CACHE[key] = np.maximum.outer(np.arange(n), np.arange(n))
    return _CACHE[key]


def _tril(n: int):
    key = ("tril", n)
    if key not in _CACHE:
        _CACHE[key] = np.tril_indices(n, -1)
    return _CACHE[key]


def _arange(n: int) -> np.ndarray:
    key = ("arange", n)
    if key not in _CACHE:
        _CACHE[key] = np.arange(n)
    return _CACHE[key]


_I3 = np.eye(3)


# ---------------------------------------------------------------------------------------
@dataclass
class SolverOptions:
    """Options of :func:`solve_equilibrium`."""

    tol_residual_nmm: float = 1e-10
    """Converged when ‖Kθ − Q‖∞ ≤ tol_residual_nmm · max(1, ‖Q‖∞)."""
    max_iter: int = 60
    max_step_rad: float = 0.5
    """Largest joint-angle change per Newton step (trust-region-like cap)."""
    restarts: int = 3
    """Retries for unconverged cases: load continuation, then perturbed starts."""
    saddle_escapes: int = 4
    seed: int = 0
    backend: str = "auto"
    """``"compiled"``: each case's whole Newton solve in numba (:mod:`._newton`), batches over all cores;
    ``"numpy"``: the vectorized batched Newton; ``"auto"``: compiled below :data:`COMPILED_MAX_BATCH` cases."""


@dataclass
class EquilibriumResult:
    """Batched solution of eq. (8).

    ``min_eig`` of a case whose final tangent stiffness passed the Cholesky test (``stable``) is
    computed when first read (one kernel evaluation and ``eigvalsh`` at the solution, the same
    numbers as computing it during the solve).
    """

    theta: np.ndarray  # (B, n, 3) rad
    converged: np.ndarray  # (B,) bool
    iterations: np.ndarray  # (B,) Newton iterations (all attempts)
    residual: np.ndarray  # (B,) ‖Kθ − Q‖∞ in N·mm
    min_eig: np.ndarray  # (B,) smallest eigenvalue of the symmetric tangent stiffness, N·mm/rad
    energy: np.ndarray  # (B,) N·mm
    restarts: np.ndarray = field(default=None)  # (B,) restarts used
    stable: np.ndarray = field(default=None)  # (B,) min_eig > 0
    solve_time_s: float = 0.0  # wall time of the whole call
    case_time_s: np.ndarray | None = None  # (B,) per case (warm-started trajectories); None for one batched call

    def __getstate__(self):  # pickling / deepcopy: resolve min_eig first (the closure does not pickle)
        _get_min_eig(self)
        return dict(self.__dict__)

    def defer_min_eig(self, fill) -> "EquilibriumResult":
        """Let ``fill()`` supply ``min_eig`` (B,) when it is first read."""
        self.__dict__["_min_eig_fill"] = fill
        return self

    def per_case_time_s(self) -> np.ndarray:
        """(B,) wall time per case: measured along a trajectory, the batch average otherwise."""
        B = self.theta.shape[0]
        return self.case_time_s if self.case_time_s is not None else np.full(B, self.solve_time_s / max(B, 1))


def _get_min_eig(self) -> np.ndarray:
    fill = self.__dict__.pop("_min_eig_fill", None)
    if fill is not None:
        self.__dict__["_min_eig"] = fill()
    return self.__dict__["_min_eig"]


def _set_min_eig(self, value) -> None:
    self.__dict__.pop("_min_eig_fill", None)
    self.__dict__["_min_eig"] = value


EquilibriumResult.min_eig = property(_get_min_eig, _set_min_eig)  # a dataclass field, read lazily

COMPILED_MAX_BATCH: int | None = None
"""``backend="auto"`` solves batches of fewer cases than this on the compiled path (None: every batch).
Measured by ``make bench`` (bench/prb.py): the compiled path wins at every batch size."""
SERIAL_MAX_BATCH = 128
"""Compiled batches up to this size run on the calling thread (handing ranges to threads costs more)."""
TASKS_PER_THREAD = 8
"""Larger batches are split into about this many ranges per thread, handed out as threads come free
(a thread that shares its core with another process takes fewer), at least ``SERIAL_MAX_BATCH // 4`` cases each."""


def _run_ranges(solve_range, B: int, args) -> None:
    """Solve cases 0..B−1 with ``solve_range``: on this thread, or in ranges over numba's thread count
    (:func:`.._threads.run_ranges`)."""
    run_ranges(solve_range, B, args, serial_max=SERIAL_MAX_BATCH, min_size=SERIAL_MAX_BATCH // 4,
               tasks_per_thread=TASKS_PER_THREAD)


def _compiled(B: int, opts: SolverOptions) -> bool:
    if opts.backend not in ("auto", "compiled", "numpy"):
        raise ValueError(f"SolverOptions.backend must be 'auto', 'compiled' or 'numpy', not {opts.backend!r}")
    if opts.backend == "auto":
        return COMPILED_MAX_BATCH is None or B < COMPILED_MAX_BATCH
    return opts.backend == "compiled"


def _newton_compiled(lengths, k, theta, loads: PackedLoads, opts: SolverOptions):
    """:func:`_newton_numpy`, per case in numba (:mod:`._newton`); each case's own conservative flag."""
    from ._newton import solve_range

    B, n = theta.shape[:2]
    f64 = kernel_array
    out = (np.empty((B, n, 3)), np.empty(B, np.bool_), np.empty(B, np.int64), np.empty(B), np.empty(B),
           np.empty(B), np.empty(B, np.bool_), np.empty(B, np.bool_))
    args = (f64(lengths), f64(k), f64(theta), f64(loads.s_mm), f64(loads.f_world), f64(loads.f_body),
            f64(loads.tau_world), f64(loads.tau_body), f64(loads.mu_body), f64(loads.b_field),
            float(opts.tol_residual_nmm), int(opts.max_iter), float(opts.max_step_rad), int(opts.saddle_escapes)) + out
    _run_ranges(solve_range, B, args)
    return out


def _newton(lengths, k, theta, loads: PackedLoads, opts: SolverOptions):
    """Globalized Newton for a batch, compiled or numpy (:func:`_compiled`), each case by its own conservative flag.

    Returns θ, converged, iterations, residual, min_eig, energy, stable, pending (min_eig not computed).
    """
    B = theta.shape[0]
    if _compiled(B, opts):
        return _newton_compiled(lengths, k, theta, loads, opts)
    cons = loads.conservative_cases
    if cons.all() or not cons.any():
        return _newton_numpy(lengths, k, theta, loads, opts, bool(cons.all()))
    n = theta.shape[1]
    out = (np.empty((B, n, 3)), np.empty(B, bool), np.empty(B, int), np.empty(B), np.empty(B), np.empty(B),
           np.empty(B, bool), np.empty(B, bool))
    for mask, c in ((cons, True), (~cons, False)):
        idx = np.flatnonzero(mask)
        part = _newton_numpy(lengths[idx], k[idx], theta[idx], loads.take(idx), opts, c)
        for o, p in zip(out, part):
            o[idx] = p
    return out


def _direction(g, J, cons: bool):
    """Newton direction; eigenvalue-modified for indefinite Hessians (conservative), LM otherwise."""
    N = g.shape[1]
    if cons:
        from ._kernel import cholesky_solve

        d = np.empty_like(g)
        pd = np.empty(g.shape[0], bool)
        cholesky_solve(np.ascontiguousarray(J), np.ascontiguousarray(g), d, pd)
        if not pd.all():
            bad = ~pd
            w, V = np.linalg.eigh(J[bad])
            wmod = np.maximum(np.abs(w), 1e-6 * np.maximum(1.0, np.abs(w).max(axis=1, keepdims=True)))
            d[bad] = -(V @ ((np.swapaxes(V, -1, -2) @ g[bad][..., None])[..., 0] / wmod)[..., None])[..., 0]
        return d
    try:
        d = -np.linalg.solve(J, g[..., None])[..., 0]
        if np.all(np.isfinite(d)):
            return d
    except np.linalg.LinAlgError:
        pass
    JT = np.swapaxes(J, -1, -2)
    lam = 1e-6 * np.maximum(1.0, np.abs(J).max(axis=(1, 2)))
    return -np.linalg.solve(JT @ J + lam[:, None, None] * np.eye(N), (JT @ g[..., None]))[..., 0]


class _Sub:
    """The active sub-batch of a Newton solve (re-sliced only when it shrinks)."""

    def __init__(self, lengths, k, loads, idx):
        self.idx = idx
        full = idx.size == lengths.shape[0]
        self.lengths = lengths if full else lengths[idx]
        self.k = k if full else k[idx]
        self.loads = loads if full else loads.take(idx)

    def keep(self, mask):
        sub = np.flatnonzero(mask)
        s = object.__new__(_Sub)
        s.idx, s.lengths, s.k, s.loads = self.idx[sub], self.lengths[sub], self.k[sub], self.loads.take(sub)
        return s

    def eval(self, theta, rows=None):
        if rows is None:
            return evaluate(self.lengths, self.k, theta, self.loads)
        return evaluate(self.lengths[rows], self.k[rows], theta, self.loads.take(rows))


def _newton_numpy(lengths, k, theta, loads: PackedLoads, opts: SolverOptions, cons: bool):
    """Globalized Newton for a batch, vectorized (``cons``: the loads of every case are conservative).

    Returns θ, converged, iterations, residual, min_eig, energy, stable, pending (all False here).
    """
    B, n = theta.shape[:2]
    N = 3 * n
    theta = theta.copy()
    conv = np.zeros(B, bool)
    iters = np.zeros(B, int)
    res = np.full(B, np.inf)
    mineig = np.full(B, np.nan)
    energy = np.full(B, np.nan)
    escapes = np.zeros(B, int)
    sub = _Sub(lengths, k, loads, np.arange(B))
    th = theta
    ev = sub.eval(th)
    for _ in range(opts.max_iter + opts.saddle_escapes + 1):
        g = ev.residual
        J = 0.5 * (ev.jacobian + np.swapaxes(ev.jacobian, -1, -2)) if cons else ev.jacobian
        rn = np.abs(g).max(axis=1)
        qn = np.abs((sub.k * th).reshape(-1, N) - g).max(axis=1)
        done = rn <= opts.tol_residual_nmm * np.maximum(1.0, qn)
        moved = np.zeros(done.shape, bool)
        if done.any():
            Jd = J[done] if cons else 0.5 * (J[done] + np.swapaxes(J[done], -1, -2))
            w = np.linalg.eigvalsh(Jd)
            lam = w[:, 0]
            di = np.flatnonzero(done)
            saddle = cons & (lam < -1e-9 * np.maximum(1.0, np.abs(w).max(axis=1))) & (escapes[sub.idx[di]] < opts.saddle_escapes)
            ok = di[~saddle]
            gi = sub.idx[ok]
            conv[gi], res[gi], mineig[gi], energy[gi], theta[gi] = True, rn[ok], lam[~saddle], ev.energy[ok], th[ok]
            if saddle.any():
                # leave the saddle along the direction of negative curvature (the side with lower U)
                si = di[saddle]
                v = np.linalg.eigh(Jd[saddle])[1][:, :, 0].reshape(-1, n, 3)
                step = 0.1 * v / np.abs(v).max(axis=(1, 2), keepdims=True)
                up = sub.eval(th[si] + step, si).energy
                um = sub.eval(th[si] - step, si).energy
                th = th.copy()
                th[si] = th[si] + np.where((up <= um)[:, None, None], step, -step)
                escapes[sub.idx[si]] += 1
                moved[si] = True
        over = iters[sub.idx] >= opts.max_iter
        keep = (~done | moved) & ~over
        if over.any():
            oi = np.flatnonzero(over & ~done)
            gi = sub.idx[oi]
            res[gi], energy[gi], theta[gi] = rn[oi], ev.energy[oi], th[oi]
        if not keep.all():
            if not keep.any():
                break
            sub, th = sub.keep(keep), th[keep]
            g, J = g[keep], J[keep]
            ev = Evaluation(ev.energy[keep], g, ev.jacobian[keep])
            moved = moved[keep]
        if moved.any():
            ev = sub.eval(th)
            continue
        # --- Newton direction and backtracking line search ---------------------------
        d = _direction(g, J, cons).reshape(-1, n, 3)
        A = th.shape[0]
        if cons:
            merit0, slope = ev.energy, (g * d.reshape(A, N)).sum(1)
        else:
            merit0 = 0.5 * (g * g).sum(1)
            slope = -2.0 * merit0
        dmax = np.abs(d).max(axis=(1, 2))
        alpha = np.minimum(1.0, opts.max_step_rad / np.maximum(dmax, 1e-300))
        rn0 = rn[keep] if not keep.all() else rn
        trial = th + alpha[:, None, None] * d
        evt = sub.eval(trial)
        rows = np.arange(A)
        for _ls in range(40):
            m1 = evt.energy if cons else 0.5 * (evt.residual * evt.residual).sum(1)
            armijo = m1 <= merit0[rows] + 1e-4 * alpha[rows] * slope[rows]
            # near convergence the merit is at round-off: accept a residual decrease instead
            tiny = (dmax[rows] * alpha[rows] < 1e-5) & (np.abs(evt.residual).max(axis=1) < rn0[rows])
            ok = (armijo | tiny) & np.isfinite(m1)
            if _ls == 0:
                new_th, new_ev = trial, evt
                if ok.all():
                    break
                new_ev = Evaluation(evt.energy.copy(), evt.residual.copy(), evt.jacobian.copy())
            else:
                good = rows[ok]
                new_th[good], new_ev.energy[good] = trial[ok], evt.energy[ok]
                new_ev.residual[good], new_ev.jacobian[good] = evt.residual[ok], evt.jacobian[ok]
            rows = rows[~ok]
            if not rows.size:
                break
            alpha[rows] *= 0.5
            if np.all(alpha[rows] < 1e-12):
                # line search failed: keep the smallest step (counted; reported if never converging)
                break
            trial = th[rows] + alpha[rows, None, None] * d[rows]
            evt = sub.eval(trial, rows)
        th, ev = new_th, new_ev
        iters[sub.idx] += 1
    return theta, conv, iters, res, mineig, energy, mineig > 0, np.zeros(B, bool)


def _min_eig_at(lengths, k, loads: PackedLoads, theta) -> np.ndarray:
    """Smallest eigenvalue of the symmetric tangent stiffness at θ (B, n, 3), as the solver's convergence test takes it."""
    J = evaluate(lengths, k, theta, loads).jacobian
    return np.linalg.eigvalsh(0.5 * (J + np.swapaxes(J, -1, -2)))[:, 0]


def solve_equilibrium(model: PRBModel, loads: PackedLoads, theta0: np.ndarray | None = None,
                      options: SolverOptions | None = None) -> EquilibriumResult:
    """Solve eq. (8) for a batch of B cases in one vectorized call.

    ``model`` broadcasts to B (shared or per-case parameters); ``loads`` is packed for B
    cases; ``theta0`` (B, n, 3) warm start (default: straight). Cases that do not
    converge are retried with load continuation and then from seeded perturbed
    starts; any still unconverged are reported as such (``converged == False``).
    For conservative loads a converged saddle is left along its negative-curvature
    direction, so returned equilibria are stable minima (``min_eig > 0``).
    """
    t0 = time.perf_counter()
    m = model.broadcast(loads.s_mm.shape[0])
    return _solve(m.lengths_mm, m.stiffness_nmm_per_rad, loads, theta0, options or SolverOptions(), t0)


def _params(model: PRBModel, batch: int):
    """The model's (lengths (B, n+1), stiffness (B, n, 3)) for ``batch`` cases, as :meth:`PRBModel.broadcast`."""
    n = model.n_joints
    L, K = model.lengths_mm, model.stiffness_nmm_per_rad
    if L.shape == (batch, n + 1) and K.shape == (batch, n, 3):
        return L, K
    if batch == 1 and L.size == n + 1:
        return L.reshape(1, n + 1), K.reshape(1, n, 3)
    if L.size // (n + 1) not in (1, batch):
        return model.broadcast(batch)  # raises the error
    return (np.ascontiguousarray(np.broadcast_to(L.reshape(-1, n + 1), (batch, n + 1))),
            np.ascontiguousarray(np.broadcast_to(K.reshape(-1, n, 3), (batch, n, 3))))


def _solve(lengths, k, loads: PackedLoads, theta0, opts: SolverOptions, t0: float) -> EquilibriumResult:
    """:func:`solve_equilibrium` on parameter arrays lengths (B, n+1), stiffness (B, n, 3)."""
    B, n = k.shape[:2]
    theta0 = np.zeros((B, n, 3)) if theta0 is None else np.broadcast_to(np.asarray(theta0, float), (B, n, 3)).copy()
    theta, conv, iters, res, mineig, energy, stable, pending = _newton(lengths, k, theta0, loads, opts)
    restarts = np.zeros(B, int)
    for attempt in range(opts.restarts if not conv.all() else 0):
        bad = np.flatnonzero(~conv)
        if not bad.size:
            break
        restarts[bad] += 1
        lb = loads.take(bad)
        if attempt == 0:
            # load continuation from the straight configuration
            th = np.zeros((bad.size, n, 3))
            for lam in (0.25, 0.5, 0.75):
                th, c_, it_, *_ = _newton(lengths[bad], k[bad], th, lb.scaled(np.full(bad.size, lam)), opts)
                iters[bad] += it_
        else:
            # each case's perturbation depends only on (seed, attempt, case index), never on
            # which other cases of the batch failed
            rng = np.random.default_rng((opts.seed, attempt))
            th = theta0[bad] + rng.normal(scale=0.1 * attempt, size=(B, n, 3))[bad]
        th, c_, it_, r_, e_, en_, st_, pe_ = _newton(lengths[bad], k[bad], th, lb, opts)
        iters[bad] += it_
        better = c_ | (r_ < res[bad])
        sel = bad[better]
        theta[sel], conv[sel], res[sel], mineig[sel], energy[sel] = th[better], c_[better], r_[better], e_[better], en_[better]
        stable[sel], pending[sel] = st_[better], pe_[better]
    out = EquilibriumResult(theta, conv, iters, res, mineig, energy, restarts, stable, time.perf_counter() - t0)
    if pending.any():
        th_p = theta.copy()

        def fill():
            pi = np.flatnonzero(pending)
            mineig[pi] = _min_eig_at(lengths[pi], k[pi], loads.take(pi), th_p[pi])
            return mineig

        out.defer_min_eig(fill)
    return out


def solve_cases(model: PRBModel, catheter, currents_a=None, wrenches=None, options: SolverOptions | None = None,
                warm_start: bool = False, theta0=None, batch: int | None = None) -> EquilibriumResult:
    """Solve eq. (8) for B cases of currents (B, n_coils) and/or wrenches (:class:`WrenchArrays`).

    ``warm_start=False``: all cases in one vectorized call from ``theta0`` (default straight).
    ``warm_start=True``: the cases are a trajectory; each starts from the previous
    solution, so the solver follows the branch connected to the previous state.
    BLAS is limited to one thread (:func:`.._threads.single_threaded`) around the numpy and the
    parallel paths. A compiled batch of up to ``SERIAL_MAX_BATCH`` cases runs on this thread and
    makes no BLAS call worth a thread, so it skips the limit: switching a multithreaded OpenBLAS
    down and back costs 3–35 µs, as much as the 3R solve itself.
    """
    t0 = time.perf_counter()
    opts = options or _DEFAULT_OPTIONS
    if batch is None:
        batch = (np.shape(currents_a)[0] if currents_a is not None else wrenches.batch if wrenches is not None
                 else max(1, int(np.prod(model.batch_shape))))
    if not warm_start and _compiled(batch, opts):
        if batch <= SERIAL_MAX_BATCH:
            fast = _fast_plan(model, catheter, currents_a, wrenches, theta0)
            res = None if fast is None else _solve_packed(fast, catheter, currents_a, theta0, opts, batch, t0)
            if res is not None:
                return res
            return _solve_compiled(model, catheter, currents_a, wrenches, theta0, opts, batch, t0)
        return _solve_compiled_limited(model, catheter, currents_a, wrenches, theta0, opts, batch, t0)
    if warm_start and _compiled(1, opts):
        plan = _fast_plan(model, catheter, currents_a, wrenches, None)
        if plan is not None and (theta0 is None or np.size(theta0) >= 3 * plan.n):
            return _trajectory_packed(plan, catheter, currents_a, theta0, opts, batch)
    return _solve_cases_numpy(model, catheter, currents_a, wrenches, opts, warm_start, theta0, batch)


_DEFAULT_OPTIONS = SolverOptions()  # only read
_DEFAULT_KERNEL_OPTIONS = (float(_DEFAULT_OPTIONS.tol_residual_nmm), int(_DEFAULT_OPTIONS.max_iter),
                           float(_DEFAULT_OPTIONS.max_step_rad), int(_DEFAULT_OPTIONS.saddle_escapes))


def _solve_compiled(model, catheter, currents_a, wrenches, theta0, opts: SolverOptions, batch: int, t0: float):
    from ..loads import pack_loads

    lengths, k = _params(model, batch)
    loads = pack_loads(catheter, batch, currents_a, wrenches, link_lengths_mm=lengths)
    return _solve(lengths, k, loads, theta0, opts, t0)


# ---- the fast path: one compiled entry point with packed arguments (issue 24) ------------------------------
class _FastPlan:
    """What :func:`._newton.solve_packed` needs of a shared model on a catheter, packed once and kept on the
    catheter (immutable): ``geo`` (the packed link lengths, stiffness, load arc lengths, dead forces, B0 and the coil
    points' moment matrices: the coil sets and sub-points of :func:`..loads._pack_currents`)."""

    __slots__ = ("geo", "n", "lengths", "k", "n_coils", "straight")


def _fast_plan(model: PRBModel, catheter, currents_a, wrenches, theta0) -> _FastPlan | None:
    """The packed plan of a currents-only solve of one shared model from a shared start, or None (not eligible)."""
    if wrenches is not None or currents_a is None or not catheter.coil_sets:
        return None
    L, K = model.lengths_mm, model.stiffness_nmm_per_rad
    n = K.size // 3
    if L.size != n + 1 or K.size != 3 * n or (theta0 is not None and np.size(theta0) != 3 * n):
        return None
    key = (L.tobytes(), K.tobytes())  # by value (float64, PRBModel's): the arrays may be rebuilt or changed
    cache = catheter.__dict__.setdefault("_prb_fast_plans", {})
    plan = cache.get(key)
    if plan is None:
        plan = _new_plan(catheter, L, K, n)
        if len(cache) >= 8:
            cache.clear()  # bounded (clear() is atomic, safe from several threads)
        cache[key] = plan
    return plan


def _new_plan(catheter, L, K, n) -> _FastPlan:
    from ..loads import _sub_layout, pack_loads

    lengths = np.ascontiguousarray(L.reshape(1, n + 1), dtype=np.float64)
    k = np.ascontiguousarray(K.reshape(1, n, 3), dtype=np.float64)
    tpl = pack_loads(catheter, 1, np.zeros((1, catheter.n_coils)), None, link_lengths_mm=lengths)
    plan = _FastPlan()
    plan.n, plan.lengths, plan.k, plan.n_coils = n, lengths, k, catheter.n_coils
    plan.straight = np.zeros((n, 3))  # θ0 of a cold start, only read (writable: read-only is another numba type)
    # each coil point's moment matrix M_k (n_coils, 3): its body moment is currents @ M_k (loads._pack_currents)
    sets, i = [], 0
    for cs in catheter.coil_sets:
        sets.append((i, i + len(cs.coils), cs.moment_matrix_amm2_per_a.T))
        i += len(cs.coils)
    layout = _sub_layout(catheter)
    idx, w = (np.arange(len(sets)), np.ones(len(sets))) if layout is None else (layout[0], layout[1].ravel())
    M = np.zeros((idx.size, catheter.n_coils, 3))
    for j, (si, wj) in enumerate(zip(idx, w)):
        a, b, mt = sets[si]
        M[j, a:b] = mt * wj
    plan.geo = np.concatenate([[idx.size, tpl.s_mm.shape[1]], lengths.ravel(), k.ravel(), tpl.s_mm.ravel(),
                               tpl.f_world.ravel(), tpl.b_field.ravel(), M.ravel()])
    return plan


def _currents(plan: _FastPlan, currents_a, batch: int) -> np.ndarray:
    """The currents (B, n_coils), C-contiguous float64 (broadcast as pack_loads does: a wrong column count raises)."""
    cur = currents_a if type(currents_a) is np.ndarray and currents_a.dtype.char == "d" else np.asarray(currents_a, float)
    if cur.shape != (batch, plan.n_coils):
        cur = np.broadcast_to(cur, (batch, plan.n_coils))
    return cur if cur.flags.c_contiguous else np.ascontiguousarray(cur)


def _kernel_options(opts: SolverOptions) -> tuple:
    """(tol, max_iter, max_step, saddle_escapes) as the kernels' types (another type would be another compile)."""
    if opts is _DEFAULT_OPTIONS:
        return _DEFAULT_KERNEL_OPTIONS
    return float(opts.tol_residual_nmm), int(opts.max_iter), float(opts.max_step_rad), int(opts.saddle_escapes)


_KERNEL: list = [None]  # ._newton.solve_packed, imported on first use (a function-level import costs ~1.7 µs a call)


def _load_kernel():
    from ._newton import solve_packed

    _KERNEL[0] = solve_packed
    return solve_packed


def _packed_call(plan: _FastPlan, cur, th0, opts: SolverOptions):
    """Solve with :func:`._newton.solve_packed`: θ, converged, iterations, residual, min_eig, energy, stable,
    pending (as :func:`_newton_compiled`)."""
    solve_packed = _KERNEL[0] or _load_kernel()
    B = cur.shape[0]
    th, iters, f, b = np.empty((B, plan.n, 3)), np.empty(B, np.int64), np.empty((3, B)), np.empty((3, B), np.bool_)
    failed = solve_packed(plan.geo, cur, plan.n, *_kernel_options(opts), th0, th, iters, f, b)
    return (th, b[0], iters, f[0], f[1], f[2], b[1], b[2]), failed  # rows of two arrays: fewer allocations


def _solve_packed(plan: _FastPlan, catheter, currents_a, theta0, opts: SolverOptions, batch: int, t0: float):
    """:func:`_solve_compiled` through :func:`._newton.solve_packed` (the same Newton on the same arrays, so
    the same results); None when a case did not converge (the caller then takes the path with the restarts)."""
    n = plan.n
    th0 = plan.straight if theta0 is None else np.ascontiguousarray(np.reshape(theta0, (n, 3)), dtype=np.float64)
    out, failed = _packed_call(plan, _currents(plan, currents_a, batch), th0, opts)
    if failed:
        return None
    return _packed_result(plan, out, catheter, currents_a, batch, t0, np.zeros(batch, np.int64))


def _trajectory_packed(plan: _FastPlan, catheter, currents_a, theta0, opts: SolverOptions, batch: int):
    """The warm-started trajectory of :func:`_solve_cases_numpy`, each case through :func:`._newton.solve_packed`
    from the previous case's equilibrium; a case that does not converge there is solved as before (with its
    restarts, by :func:`solve_equilibrium`). Per-case wall times in ``case_time_s``."""
    from ..loads import pack_loads

    t0 = time.perf_counter()
    n = plan.n
    cur = _currents(plan, currents_a, batch)
    th = np.zeros((n, 3)) if theta0 is None else np.asarray(theta0, float).reshape(-1, n, 3)[0].copy()
    out = (np.empty((batch, n, 3)), np.empty(batch, np.bool_), np.empty(batch, np.int64), np.empty(batch),
           np.empty(batch), np.empty(batch), np.empty(batch, np.bool_), np.empty(batch, np.bool_))
    times, restarts, loads = np.empty(batch), np.zeros(batch, np.int64), None
    for b in range(batch):
        tb = time.perf_counter()
        o, failed = _packed_call(plan, cur[b:b + 1], th, opts)
        if failed:
            if loads is None:
                loads = pack_loads(catheter, batch, currents_a, None,
                                   link_lengths_mm=np.broadcast_to(plan.lengths, (batch, n + 1)))
            r = solve_equilibrium(PRBModel(plan.lengths, plan.k), loads.take(slice(b, b + 1)), th[None], opts)
            o = (r.theta, r.converged, r.iterations, r.residual, r.min_eig, r.energy, r.stable, np.zeros(1, bool))
            restarts[b] = r.restarts[0]
        for dst, src in zip(out, o):
            dst[b] = src[0]
        times[b] = time.perf_counter() - tb
        if o[1][0]:
            th = o[0][0].copy()
    res = _packed_result(plan, out, catheter, currents_a, batch, t0, restarts)
    res.case_time_s = times
    return res


def _packed_result(plan: _FastPlan, out, catheter, currents_a, batch: int, t0: float, restarts):
    """The :class:`EquilibriumResult` of :func:`_packed_call`'s outputs (min_eig of the pending cases deferred)."""
    theta, conv, iters, res_, mineig, energy, stable, pending = out

    def fill():
        from ..loads import pack_loads

        pi = np.flatnonzero(pending)
        if pi.size:
            n = plan.n
            lengths = np.broadcast_to(plan.lengths, (batch, n + 1))
            loads = pack_loads(catheter, batch, currents_a, None, link_lengths_mm=lengths)
            mineig[pi] = _min_eig_at(lengths[pi], np.broadcast_to(plan.k, (batch, n, 3))[pi], loads.take(pi), theta[pi])
        return mineig

    # the fields as EquilibriumResult(...) then defer_min_eig(fill) set them, in one step: the dataclass __init__
    # and the min_eig property cost ~2 µs, a tenth of the 3R single solve
    res = object.__new__(EquilibriumResult)
    res.__dict__.update(theta=theta, converged=conv, iterations=iters, residual=res_, _min_eig=mineig, energy=energy,
                        restarts=restarts, stable=stable, solve_time_s=time.perf_counter() - t0, case_time_s=None,
                        _min_eig_fill=fill)
    return res


_solve_compiled_limited = single_threaded(_solve_compiled)  # the parallel ranges: one BLAS thread each


@single_threaded
def _solve_cases_numpy(model, catheter, currents_a, wrenches, opts: SolverOptions, warm_start: bool, theta0, batch: int):
    """:func:`solve_cases` on the numpy path, or along a warm-started trajectory."""
    from ..loads import pack_loads

    m = model.broadcast(batch)
    loads = pack_loads(catheter, batch, currents_a, wrenches, link_lengths_mm=m.lengths_mm)
    if not warm_start:
        return solve_equilibrium(m, loads, theta0, opts)
    n = m.n_joints
    th = np.zeros((1, n, 3)) if theta0 is None else np.asarray(theta0, float).reshape(-1, n, 3)[:1]
    parts = []
    t0 = time.perf_counter()
    for b in range(batch):
        r = solve_equilibrium(PRBModel(m.lengths_mm[b:b + 1], m.stiffness_nmm_per_rad[b:b + 1], m.name),
                              loads.take(slice(b, b + 1)), th, opts)
        parts.append(r)
        if r.converged[0]:
            th = r.theta
    cat = lambda name: np.concatenate([getattr(p, name) for p in parts])  # noqa: E731
    out = EquilibriumResult(cat("theta"), cat("converged"), cat("iterations"), cat("residual"), np.full(batch, np.nan),
                            cat("energy"), cat("restarts"), cat("stable"), time.perf_counter() - t0,
                            np.array([p.solve_time_s for p in parts]))
    return out.defer_min_eig(lambda: cat("min_eig"))


def warmup() -> None:
    """Load (or compile) the kernels once, so that timings exclude it."""
    from ..catheter import Catheter, Tube
    from ..loads import pack_loads

    m = PRBModel(np.array([[1.0, 1.0]]), np.ones((1, 1, 3)))
    cath = Catheter(Tube(1.0, 0.0, 2.0, 1.0, 1.0), gravity_dir=(1.0, 0.0, 0.0), tube_density_kg_per_mm3=1.0)
    solve_equilibrium(m, pack_loads(cath, 1, None, None, link_lengths_mm=m.lengths_mm))  # takes Newton steps
