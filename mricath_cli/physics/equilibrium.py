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

from ._so3 import hat, left_jacobian_dT
from .loads import PackedLoads
from .prb import PRBModel, chain, link_index


@dataclass
class Evaluation:
    """Potential, residual and (optionally) its Jacobian at a batch of configurations."""

    energy: np.ndarray  # (B,) U(θ) in N·mm (conservative part; exact when loads are conservative)
    residual: np.ndarray  # (B, 3n) r = Kθ − Q, in N·mm
    jacobian: np.ndarray | None  # (B, 3n, 3n) ∂r/∂θ = K − ∂Q/∂θ


def _hat_pair_sum(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Σ_ℓ mask[ℓ,c] â_ℓ b̂_ℓ for every c: (B,L,3),(B,L,3),(B,L,n) → (B,n,3,3).

    Uses â b̂ = b aᵀ − (a·b) I.
    """
    outer = np.einsum("blc,bli,blj->bcij", mask, b, a)
    dot = np.einsum("blc,bl->bc", mask, np.einsum("bli,bli->bl", a, b))
    return outer - dot[..., None, None] * np.eye(3)


def evaluate(lengths: np.ndarray, stiffness: np.ndarray, theta: np.ndarray, loads: PackedLoads,
             need_jacobian: bool = True) -> Evaluation:
    """Energy U, residual r = Kθ − Q and ∂r/∂θ for a batch (see module docstring).

    ``lengths`` (B, n+1), ``stiffness`` (B, n, 3), ``theta`` (B, n, 3).
    """
    B, n = theta.shape[:2]
    ch = chain(lengths, theta)
    # --- load points in the world -----------------------------------------------------
    j = link_index(ch.z[:, 1:], loads.s_mm)  # (B, L)
    bidx = np.arange(B)[:, None]
    Rl = ch.R_cum[bidx, j]  # (B, L, 3, 3)
    x = ch.P[bidx, j] + Rl[..., :, 2] * (loads.s_mm - ch.z[bidx, j])[..., None]
    f_fol = np.einsum("blij,blj->bli", Rl, loads.f_body) if loads.follower else None
    t_fol = np.einsum("blij,blj->bli", Rl, loads.tau_body) if loads.follower else None
    f = loads.f_world + f_fol if loads.follower else loads.f_world
    mu = np.einsum("blij,blj->bli", Rl, loads.mu_body)
    bf = loads.b_field[:, None, :]
    tau = loads.tau_world + np.cross(mu, bf)
    if loads.follower:
        tau = tau + t_fol
    M = np.cross(x, f) + tau  # moment about the origin of each load point
    D = (j[:, :, None] >= np.arange(1, n + 1)[None, None, :]).astype(float)  # (B, L, n) distal mask
    Sf = np.einsum("bli,blk->bik", D, f)  # (B, n, 3)
    SM = np.einsum("bli,blk->bik", D, M)
    P = ch.P[:, 1:]  # joint positions (B, n, 3)
    m = SM - np.cross(P, Sf)  # moment of distal loads about joint i
    Q = np.einsum("bnki,bnk->bni", ch.W, m)  # W_iᵀ m_i
    k = stiffness
    resid = (k * theta - Q).reshape(B, 3 * n)
    energy = 0.5 * np.einsum("bni,bni->b", k * theta, theta) - np.einsum("bli,bli->b", loads.f_world, x) \
        - np.einsum("bli,bli->b", mu, np.broadcast_to(bf, mu.shape))
    if not need_jacobian:
        return Evaluation(energy, resid, None)

    # --- tangent stiffness ∂Q/∂θ -------------------------------------------------------
    Bhat = hat(loads.b_field)[:, None]  # (B,1,3,3)
    Nc = _hat_pair_sum(f, x, D) - hat(Sf) @ hat(P)  # Σ f̂ x̂ − Ŝ_f P̂
    # Σ B̂ μ̂ = Σ (μ Bᵀ − (B·μ) I)
    Smu = np.einsum("bli,blk->bik", D, mu)
    Nc = Nc + Smu[..., :, None] * loads.b_field[:, None, None, :] \
        - np.einsum("bni,bi->bn", Smu, loads.b_field)[..., None, None] * np.eye(3)
    del Bhat
    cmax = np.maximum.outer(np.arange(n), np.arange(n))  # c = max(i, k)
    WT = np.swapaxes(ch.W, -1, -2)
    inner = Nc[:, cmax]  # (B, n, n, 3, 3)
    if loads.follower:
        G = _hat_pair_sum(np.zeros_like(x) if f_fol is None else x, f_fol, D)  # Σ x̂ f̂_fol
        Sff = np.einsum("bli,blk->bik", D, f_fol)
        Stf = np.einsum("bli,blk->bik", D, t_fol)
        Fc = G + hat(Stf)  # (B, n, 3, 3) per c
        # − [Fc − P̂_i Ŝff_c]
        inner = inner - Fc[:, cmax] + hat(P)[:, :, None] @ hat(Sff)[:, cmax]
    T = WT[:, :, None] @ inner @ ch.W[:, None, :]  # (B, n, n, 3, 3)
    low = np.tril(np.ones((n, n)), -1)[None, :, :, None, None]
    T = T + low * ((WT @ hat(m))[:, :, None] @ ch.W[:, None, :])
    m_local = np.einsum("bnji,bnj->bni", ch.R_cum[:, :-1], m)
    diag = left_jacobian_dT(theta, m_local)  # (B, n, 3, 3)
    idx = np.arange(n)
    T[:, idx, idx] += diag
    dQ = T.transpose(0, 1, 3, 2, 4).reshape(B, 3 * n, 3 * n)
    Kd = np.zeros((B, 3 * n, 3 * n))
    Kd[:, np.arange(3 * n), np.arange(3 * n)] = k.reshape(B, 3 * n)
    return Evaluation(energy, resid, Kd - dQ)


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


@dataclass
class EquilibriumResult:
    """Batched solution of eq. (8)."""

    theta: np.ndarray  # (B, n, 3) rad
    converged: np.ndarray  # (B,) bool
    iterations: np.ndarray  # (B,) Newton iterations (all attempts)
    residual: np.ndarray  # (B,) ‖Kθ − Q‖∞ in N·mm
    min_eig: np.ndarray  # (B,) smallest eigenvalue of the symmetric tangent stiffness, N·mm/rad
    energy: np.ndarray  # (B,) N·mm
    restarts: np.ndarray = field(default=None)  # (B,) restarts used
    stable: np.ndarray = field(default=None)  # (B,) min_eig > 0
    solve_time_s: float = 0.0

    def take(self, idx) -> "EquilibriumResult":
        return EquilibriumResult(self.theta[idx], self.converged[idx], self.iterations[idx], self.residual[idx],
                                 self.min_eig[idx], self.energy[idx], self.restarts[idx], self.stable[idx],
                                 self.solve_time_s)


def _newton(lengths, k, theta, loads: PackedLoads, opts: SolverOptions, rng):
    """Globalized Newton for a batch. Returns θ, converged, iterations, residual, min_eig, energy."""
    B, n = theta.shape[:2]
    N = 3 * n
    theta = theta.copy()
    conv = np.zeros(B, bool)
    iters = np.zeros(B, int)
    res = np.full(B, np.inf)
    mineig = np.full(B, np.nan)
    energy = np.full(B, np.nan)
    escapes = np.zeros(B, int)
    active = np.arange(B)
    cons = loads.conservative
    ev = evaluate(lengths, k, theta, loads)
    while active.size:
        g = ev.residual  # gradient of U (conservative) — (A, N)
        J = ev.jacobian
        if cons:
            J = 0.5 * (J + np.swapaxes(J, -1, -2))
        qscale = np.maximum(1.0, np.abs(np.einsum("bn,bn->bn", k[active].reshape(-1, N), theta[active].reshape(-1, N)) - g).max(axis=1))
        rn = np.abs(g).max(axis=1)
        done = rn <= opts.tol_residual_nmm * qscale
        if np.any(done):
            # stability check: smallest eigenvalue of the symmetric tangent
            Jd = J[done]
            Js = Jd if cons else 0.5 * (Jd + np.swapaxes(Jd, -1, -2))
            w, V = np.linalg.eigh(Js)
            lam = w[:, 0]
            ad = active[done]
            saddle = cons & (lam < -1e-9 * np.maximum(1.0, np.abs(w).max(axis=1))) & (escapes[ad] < opts.saddle_escapes)
            ok = ~saddle
            conv[ad[ok]] = True
            res[ad[ok]] = rn[done][ok]
            mineig[ad[ok]] = lam[ok]
            energy[ad[ok]] = ev.energy[done][ok]
            if np.any(saddle):
                # leave the saddle along the direction of negative curvature (the side with lower U)
                sd = ad[saddle]
                v = V[saddle, :, 0].reshape(-1, n, 3)
                step = 0.1 * v / np.abs(v).max(axis=(1, 2), keepdims=True)
                tp, tm = theta[sd] + step, theta[sd] - step
                up = evaluate(lengths[sd], k[sd], tp, loads.take(sd), False).energy
                um = evaluate(lengths[sd], k[sd], tm, loads.take(sd), False).energy
                theta[sd] = np.where((up <= um)[:, None, None], tp, tm)
                escapes[sd] += 1
            keep = ~done
            if np.any(saddle):
                # the moved ones stay active and are re-evaluated at their new θ
                keep[np.flatnonzero(done)[saddle]] = True
                active = active[keep]
                ev = evaluate(lengths[active], k[active], theta[active], loads.take(active))
                continue
            sub = np.flatnonzero(keep)
            active = active[sub]
            if not active.size:
                break
            g, J = g[sub], J[sub]
            ev = Evaluation(ev.energy[sub], g, J)
        over = iters[active] >= opts.max_iter
        if np.any(over):
            res[active[over]] = np.abs(g[over]).max(axis=1)
            energy[active[over]] = ev.energy[over]
            sub = np.flatnonzero(~over)
            active, g, J = active[sub], g[sub], J[sub]
            ev = Evaluation(ev.energy[sub], g, J)
            if not active.size:
                break
        A = active.size
        # --- Newton direction ---------------------------------------------------------
        if cons:
            try:
                np.linalg.cholesky(J)
                d = -np.linalg.solve(J, g[..., None])[..., 0]
            except np.linalg.LinAlgError:
                w, V = np.linalg.eigh(J)
                wmod = np.maximum(np.abs(w), 1e-6 * np.maximum(1.0, np.abs(w).max(axis=1, keepdims=True)))
                d = -np.einsum("bij,bj->bi", V, np.einsum("bji,bj->bi", V, g) / wmod)
            merit0 = ev.energy
            slope = np.einsum("bi,bi->b", g, d)
        else:
            try:
                d = -np.linalg.solve(J, g[..., None])[..., 0]
                if not np.all(np.isfinite(d)):
                    raise np.linalg.LinAlgError
            except np.linalg.LinAlgError:
                JT = np.swapaxes(J, -1, -2)
                lam = 1e-6 * np.maximum(1.0, np.abs(J).max(axis=(1, 2)))
                d = -np.linalg.solve(JT @ J + lam[:, None, None] * np.eye(N), np.einsum("bji,bj->bi", J, g)[..., None])[..., 0]
            merit0 = 0.5 * np.einsum("bi,bi->b", g, g)
            slope = -2.0 * merit0
        dmax = np.abs(d).max(axis=1)
        alpha = np.minimum(1.0, opts.max_step_rad / np.maximum(dmax, 1e-300))
        th0 = theta[active]
        accepted = np.zeros(A, bool)
        new_theta = th0.copy()
        rn0 = np.abs(g).max(axis=1)
        for _ in range(30):
            todo = np.flatnonzero(~accepted)
            if not todo.size:
                break
            trial = th0[todo] + (alpha[todo, None] * d[todo]).reshape(-1, n, 3)
            at = active[todo]
            evt = evaluate(lengths[at], k[at], trial, loads.take(at), need_jacobian=False)
            if cons:
                m1 = evt.energy
            else:
                m1 = 0.5 * np.einsum("bi,bi->b", evt.residual, evt.residual)
            armijo = m1 <= merit0[todo] + 1e-4 * alpha[todo] * slope[todo]
            # near convergence the merit is at round-off: accept a residual decrease instead
            tiny = (dmax[todo] * alpha[todo] < 1e-5) & (np.abs(evt.residual).max(axis=1) < rn0[todo])
            okk = (armijo | tiny) & np.isfinite(m1)
            new_theta[todo[okk]] = trial[okk]
            accepted[todo[okk]] = True
            alpha[todo[~okk]] *= 0.5
            if np.all(alpha[todo[~okk]] < 1e-10):
                break
        # cases whose line search failed take the smallest step anyway (counted; may not converge)
        fail = ~accepted
        if np.any(fail):
            new_theta[fail] = th0[fail] + (alpha[fail, None] * d[fail]).reshape(-1, n, 3)
        theta[active] = new_theta
        iters[active] += 1
        ev = evaluate(lengths[active], k[active], theta[active], loads.take(active))
    return theta, conv, iters, res, mineig, energy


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
    opts = options or SolverOptions()
    t0 = time.perf_counter()
    B = loads.s_mm.shape[0]
    m = model.broadcast(B)
    n = m.n_joints
    lengths, k = m.lengths_mm, m.stiffness_nmm_per_rad
    theta0 = np.zeros((B, n, 3)) if theta0 is None else np.broadcast_to(np.asarray(theta0, float), (B, n, 3)).copy()
    rng = np.random.default_rng(opts.seed)
    theta, conv, iters, res, mineig, energy = _newton(lengths, k, theta0, loads, opts, rng)
    restarts = np.zeros(B, int)
    for attempt in range(opts.restarts):
        bad = np.flatnonzero(~conv)
        if not bad.size:
            break
        restarts[bad] += 1
        lb = loads.take(bad)
        if attempt == 0:
            # load continuation from the straight configuration
            th = np.zeros((bad.size, n, 3))
            for lam in (0.25, 0.5, 0.75):
                th, c_, it_, *_ = _newton(lengths[bad], k[bad], th, lb.scaled(np.full(bad.size, lam)), opts, rng)
                iters[bad] += it_
        else:
            th = theta0[bad] + rng.normal(scale=0.1 * attempt, size=(bad.size, n, 3))
        th, c_, it_, r_, e_, en_ = _newton(lengths[bad], k[bad], th, lb, opts, rng)
        iters[bad] += it_
        better = c_ | (r_ < res[bad])
        sel = bad[better]
        theta[sel], conv[sel], res[sel], mineig[sel], energy[sel] = th[better], c_[better], r_[better], e_[better], en_[better]
    return EquilibriumResult(theta, conv, iters, res, mineig, energy, restarts, mineig > 0,
                             time.perf_counter() - t0)


def solve_cases(model: PRBModel, catheter, currents_a=None, wrenches=None, options: SolverOptions | None = None,
                warm_start: bool = False, theta0=None, batch: int | None = None) -> EquilibriumResult:
    """Solve eq. (8) for B cases of currents (B, n_coils) and/or wrenches (:class:`WrenchArrays`).

    ``warm_start=False``: all cases in one vectorized call from ``theta0`` (default straight).
    ``warm_start=True``: the cases are a trajectory; each starts from the previous
    solution, so the solver follows the branch connected to the previous state.
    """
    from .loads import pack_loads

    if batch is None:
        batch = (np.shape(currents_a)[0] if currents_a is not None else wrenches.batch if wrenches is not None
                 else max(1, int(np.prod(model.batch_shape))))
    m = model.broadcast(batch)
    loads = pack_loads(catheter, batch, currents_a, wrenches, link_lengths_mm=m.lengths_mm)
    if not warm_start:
        return solve_equilibrium(m, loads, theta0, options)
    n = m.n_joints
    th = np.zeros((1, n, 3)) if theta0 is None else np.asarray(theta0, float).reshape(-1, n, 3)[:1]
    parts = []
    t0 = time.perf_counter()
    for b in range(batch):
        r = solve_equilibrium(PRBModel(m.lengths_mm[b:b + 1], m.stiffness_nmm_per_rad[b:b + 1], m.name),
                              loads.take(slice(b, b + 1)), th, options)
        r.solve_time_s = np.array([r.solve_time_s])
        parts.append(r)
        if r.converged[0]:
            th = r.theta
    cat = lambda name: np.concatenate([getattr(p, name) for p in parts])  # noqa: E731
    res = EquilibriumResult(cat("theta"), cat("converged"), cat("iterations"), cat("residual"), cat("min_eig"),
                            cat("energy"), cat("restarts"), cat("stable"), time.perf_counter() - t0)
    res.per_case_time_s = cat("solve_time_s")
    return res
