"""Inverse problem: the coil currents that put a model's tip at target positions (issue 5).

The forward map u ↦ x_tip(θ(u), u) is defined implicitly by the equilibrium of eq. (8),

    r(θ, u) = K θ − Q(θ, u) = 0.

**Implicit derivative (PRB).** Differentiating r(θ(u), u) = 0 gives

    dθ/du = −(∂r/∂θ)⁻¹ ∂r/∂u,      dx_tip/du = J_x(θ) dθ/du,

with ∂r/∂θ the analytic tangent stiffness of :func:`~.equilibrium.evaluate` and J_x the
position rows of the tip Jacobian (eqs. 3–6; the world velocity of the tip due to
joint i is w × (x_tip − P_i)). The residual is linear in the currents through the
coil moments μ_ℓ = R_ℓ Σ_k N_k A_k u_k e_k (paper Sec. III-C), so ∂r/∂u is exact:

    ∂r_i/∂u_k = −W_iᵀ ((R_ℓ m_k) × B0)    for coil k of set ℓ distal of joint i,

where m_k = N_k A_k e_k is the body moment per ampere. Any other model (the Cosserat
rod) is differentiated by finite differences in the currents (three coils: cheap).

**Underactuation.** A coil set makes no torque about B0, so for a fixed shape the
currents u + t u₀ with R M u₀ ∥ B0 give the *same* equilibrium: dx/du has a null
vector, and the tip moves on a 2-D surface. The Newton step is therefore a damped
least-squares (Levenberg–Marquardt) step in the range of dx/du, plus a pull towards
the smallest current norm inside its null space (``current_regularization``); the
pull leaves the tip where it is, so a reachable target is still met exactly.
Currents are kept inside a box |u_k| ≤ ``max_current_a`` by an active set.

Targets that the model cannot reach (off the reachable surface, or beyond the
current limit) converge to the closest reachable point and are *reported* as
unreachable with their residual, never silently.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from .catheter import Catheter
from .equilibrium import SolverOptions, evaluate, solve_equilibrium
from .loads import PackedLoads, WrenchArrays, pack_loads
from ._so3 import hat
from .prb import PRBModel, chain, forward_kinematics, frames_at, link_index


# ---------------------------------------------------------------------------------------
# Analytic sensitivities of the PRB equilibrium
# ---------------------------------------------------------------------------------------
def coil_moment_columns(catheter: Catheter) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per coil and point its set acts at (:meth:`CoilSet.sub_points`; one, the centre, unless spread):
    the arc length (P,), the body moment per ampere (P, 3) in A·mm²/A (the point's share) and the coil (P,)."""
    s, m, k = [], [], []
    j = 0
    for cs in catheter.coil_sets:
        ps, ws = cs.sub_points()
        for c in cs.coils:
            for p, w in zip(ps, ws):
                s.append(p)
                m.append(c.moment_per_amp_amm2 * w if ws.size > 1 else c.moment_per_amp_amm2)
                k.append(j)
            j += 1
    return np.asarray(s, float), np.asarray(m, float).reshape(-1, 3), np.asarray(k, int)


def residual_current_derivative(model: PRBModel, catheter: Catheter, theta: np.ndarray, ch=None) -> np.ndarray:
    """∂r/∂u (B, 3n, n_coils) of r = Kθ − Q(θ, u), in N·mm/A (exact: r is linear in u).

    Column k: −W_iᵀ ((R_ℓ m_k) × b) for every joint i proximal of coil k's set ℓ,
    b = 1e-3 B0 (so that A·mm² × T gives N·mm), m_k the body moment per ampere.
    ``ch``: the chain (eq. 2) at θ, when the caller has it.
    """
    theta = np.asarray(theta, float).reshape(-1, model.n_joints, 3)
    B, n = theta.shape[:2]
    m = model.broadcast(B)
    ch = chain(m.lengths_mm, theta) if ch is None else ch
    s_coil, m_coil, which = coil_moment_columns(catheter)
    nc = s_coil.size
    if nc == 0:
        return np.zeros((B, 3 * n, 0))
    j = link_index(ch.z[:, 1:], np.broadcast_to(s_coil, (B, nc)))  # (B, nc)
    R = ch.R_cum[np.arange(B)[:, None], j]  # (B, nc, 3, 3)
    b = 1e-3 * catheter.b0
    t = np.cross(np.einsum("bkij,kj->bki", R, m_coil), b)  # torque per ampere (B, nc, 3), N·mm/A
    dQ = np.einsum("bnji,bkj->bnik", ch.W, t)  # W_iᵀ t_k: (B, n, 3, nc)
    distal = (j[:, None, :] >= np.arange(1, n + 1)[None, :, None])  # (B, n, nc)
    dQ = dQ * distal[:, :, None, :]
    if nc != catheter.n_coils:  # spread sets: sum every coil's points
        out = np.zeros(dQ.shape[:3] + (catheter.n_coils,))
        np.add.at(out, (slice(None), slice(None), slice(None), which), dQ)
        dQ = out
    return -dQ.reshape(B, 3 * n, catheter.n_coils)


def tip_position_jacobian(model: PRBModel, theta: np.ndarray, s_mm: float, ch=None) -> tuple[np.ndarray, np.ndarray]:
    """World position x (B, 3) of the frame at arc length ``s_mm`` and J_x = ∂x/∂θ (B, 3, 3n).

    J_x = R · (rows 0–2 of the body Jacobian J^b of eqs. 3–6), i.e. the world velocity
    w × (x − P_i) = −(x − P_i)^ W_i of the point for every joint i proximal of it (W_i the
    world joint bases of eq. 5). ``ch``: the chain (eq. 2) at θ, when the caller has it.
    """
    theta = np.asarray(theta, float).reshape(-1, model.n_joints, 3)
    B, n = theta.shape[:2]
    ch = chain(model.broadcast(B).lengths_mm, theta) if ch is None else ch
    x, _, j = frames_at(ch, np.full((B, 1), float(s_mm)))
    Jx = -hat(x[:, 0, None, :] - ch.P[:, 1:, :]) @ ch.W  # (B, n, 3, 3): joint i, rows, axis a
    Jx = Jx * (np.arange(1, n + 1)[None, :] <= j)[..., None, None]
    return x[:, 0], np.moveaxis(Jx, 1, 2).reshape(B, 3, 3 * n)


@dataclass
class PRBSensitivity:
    """Implicit-function derivatives of a PRB equilibrium with respect to the currents."""

    tip_mm: np.ndarray  # (B, 3)
    dtip_du: np.ndarray  # (B, 3, n_coils) mm/A
    dtheta_du: np.ndarray  # (B, 3n, n_coils) rad/A
    dr_dtheta: np.ndarray  # (B, 3n, 3n) N·mm/rad
    dr_du: np.ndarray  # (B, 3n, n_coils) N·mm/A


def prb_sensitivity(model: PRBModel, catheter: Catheter, theta: np.ndarray, currents_a: np.ndarray,
                    wrenches: WrenchArrays | None = None, s_mm: float | None = None) -> PRBSensitivity:
    """dθ/du = −(∂r/∂θ)⁻¹ ∂r/∂u and dx/du = J_x dθ/du at equilibria ``theta`` (B, n, 3).

    ``theta`` must be an equilibrium under ``currents_a`` (B, n_coils) and ``wrenches``
    for the derivative to be the derivative of the solution map.
    """
    theta = np.asarray(theta, float).reshape(-1, model.n_joints, 3)
    B, n = theta.shape[:2]
    m = model.broadcast(B)
    u = np.broadcast_to(np.asarray(currents_a, float), (B, catheter.n_coils))
    loads = pack_loads(catheter, B, u, wrenches, link_lengths_mm=m.lengths_mm)
    drdth = evaluate(m.lengths_mm, m.stiffness_nmm_per_rad, theta, loads).jacobian
    ch = chain(m.lengths_mm, theta)  # shared by ∂r/∂u and J_x
    drdu = residual_current_derivative(m, catheter, theta, ch)
    dth = -np.linalg.solve(drdth, drdu)
    x, Jx = tip_position_jacobian(m, theta, catheter.length_mm if s_mm is None else s_mm, ch)
    return PRBSensitivity(x, Jx @ dth, dth, drdth, drdu)


# ---------------------------------------------------------------------------------------
# Forward models seen by the inverse solver
# ---------------------------------------------------------------------------------------
@dataclass
class ForwardPoint:
    """One forward solve: the tip, whether the solve is trustworthy, the solver state, dx/du."""

    tip_mm: np.ndarray  # (3,)
    ok: bool
    state: object = None  # warm start for the next solve (θ for the PRB)
    jac: np.ndarray | None = None  # (3, n_coils) mm/A
    reason: str = ""


class ForwardModel(Protocol):
    n_coils: int
    name: str

    def solve(self, currents_a: np.ndarray, state, need_jac: bool) -> ForwardPoint: ...

    def jacobian(self, currents_a: np.ndarray, point: ForwardPoint) -> np.ndarray: ...


class PRBForward:
    """PRB model: equilibrium by :func:`solve_equilibrium` (warm-started), dx/du analytic."""

    def __init__(self, model: PRBModel, catheter: Catheter, wrenches: WrenchArrays | None = None,
                 options: SolverOptions | None = None):
        self.model = model.broadcast(1)
        self.catheter = catheter
        self.wrenches = None if wrenches is None else wrenches.take(slice(0, 1))
        self.options = options or SolverOptions()
        self.n_coils = catheter.n_coils
        self.coil_names = catheter.coil_names
        self.name = model.name
        self.n_solves = 0

    def loads(self, currents_a) -> PackedLoads:
        return pack_loads(self.catheter, 1, np.asarray(currents_a, float)[None], self.wrenches,
                          link_lengths_mm=self.model.lengths_mm)

    def solve(self, currents_a, state, need_jac: bool) -> ForwardPoint:
        th0 = None if state is None else np.asarray(state, float).reshape(1, -1, 3)
        res = solve_equilibrium(self.model, self.loads(currents_a), th0, self.options)
        self.n_solves += 1
        theta = res.theta
        if not res.converged[0]:
            return ForwardPoint(np.full(3, np.nan), False, state, None, "equilibrium did not converge")
        if need_jac:
            sens = prb_sensitivity(self.model, self.catheter, theta, np.asarray(currents_a, float)[None], self.wrenches)
            return ForwardPoint(sens.tip_mm[0], True, theta[0], sens.dtip_du[0])
        x, _ = forward_kinematics(self.model, theta, [self.catheter.length_mm])
        return ForwardPoint(x[0, 0], True, theta[0], None)

    def jacobian(self, currents_a, point: ForwardPoint) -> np.ndarray:
        """dx/du (3, n_coils) at a solved point (implicit derivative at its θ)."""
        return prb_sensitivity(self.model, self.catheter, np.asarray(point.state)[None],
                               np.asarray(currents_a, float)[None], self.wrenches).dtip_du[0]


class FiniteDifferenceForward:
    """Any batched tip map ``tips(currents (B, n_coils)) -> (tips (B, 3), ok (B,))``, with dx/du by
    finite differences of step ``step_a``: forward (n_coils + 1 cases) or central (2·n_coils + 1)."""

    def __init__(self, tips: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]], n_coils: int, name: str,
                 step_a: float = 1e-5, coil_names=None, central: bool = False):
        self.tips = tips
        self.n_coils = n_coils
        self.coil_names = coil_names
        self.name = name
        self.step_a = step_a
        self.central = central
        self.n_solves = 0
        # finite-difference noise lifts the exact null singular value of dx/du off zero
        self.rank_rtol = 1e-4

    def solve(self, currents_a, state, need_jac: bool) -> ForwardPoint:
        u = np.asarray(currents_a, float)
        nc = self.n_coils
        E = np.eye(nc) * self.step_a
        if need_jac:
            U = np.concatenate([u[None], u + E] + ([u - E] if self.central else []))
        else:
            U = u[None]
        x, ok = self.tips(U)
        self.n_solves += U.shape[0]
        if not np.all(ok):
            return ForwardPoint(np.full(3, np.nan), False, state, None, "model solve did not converge")
        jac = None
        if need_jac:
            lo, d = (x[1 + nc:], 2 * self.step_a) if self.central else (x[:1], self.step_a)
            jac = ((x[1:1 + nc] - lo) / d).T
        return ForwardPoint(x[0], True, state, jac)

    def jacobian(self, currents_a, point: ForwardPoint) -> np.ndarray:
        """dx/du (3, n_coils) at a solved point, reusing its tip for forward differences."""
        if self.central:
            return self.solve(currents_a, point.state, True).jac
        u = np.asarray(currents_a, float)
        x, ok = self.tips(u + np.eye(self.n_coils) * self.step_a)
        self.n_solves += self.n_coils
        if not np.all(ok):
            return np.full((3, self.n_coils), np.nan)
        return ((x - point.tip_mm) / self.step_a).T


class RodForward(FiniteDifferenceForward):
    """The Cosserat rod's tip map, dx/du by forward differences of step ``step_a``.

    Each point is solved cold (load continuation from the straight rod), so that it lies on the
    branch a replay from zero currents reaches; warm-starting points from the previous one was
    tried and, on the two-segment example, followed a branch the replay could not reach. The
    ``n_coils`` difference columns start from the base point's own solution: one short
    compiled Newton each instead of a cold solve with continuation, and no stability check
    (they are perturbations of a checked point). A start that fails falls back to
    continuation inside :func:`~.rod.solve_rod`.
    """

    def __init__(self, catheter, params, wrenches=None, step_a: float = 1e-5, coil_names=None, name: str = "rod"):
        from dataclasses import replace

        super().__init__(None, catheter.n_coils, name, step_a, coil_names)  # solve/jacobian below replace `tips`
        self.catheter = catheter
        self.params = params
        self.column_params = replace(params, check_stability=False)
        self.wrenches = wrenches
        self._s = np.array([catheter.length_mm])

    def _rod(self, U, initial, params):
        from .rod import solve_rod

        return solve_rod(self.catheter, U, self.wrenches, self._s, params, initial=initial)  # one load set, broadcast

    def solve(self, currents_a, state, need_jac: bool) -> ForwardPoint:
        u = np.asarray(currents_a, float)
        base = self._rod(u[None], None, self.params)  # cold: the branch continuation from the straight rod reaches
        self.n_solves += 1
        if not base.converged[0]:
            return ForwardPoint(np.full(3, np.nan), False, state, None, "rod solve did not converge")
        point = ForwardPoint(base.positions_mm[0, -1], True, base.state[:1], None)
        if need_jac:
            point.jac = self.jacobian(u, point)
        return point

    def jacobian(self, currents_a, point: ForwardPoint) -> np.ndarray:
        """dx/du (3, n_coils): columns warm-started from the point's own rod state."""
        u = np.asarray(currents_a, float)
        cols = self._rod(u + np.eye(self.n_coils) * self.step_a, point.state, self.column_params)
        self.n_solves += self.n_coils
        if not np.all(cols.converged):
            return np.full((3, self.n_coils), np.nan)
        return ((cols.positions_mm[:, -1] - point.tip_mm) / self.step_a).T


# ---------------------------------------------------------------------------------------
# Damped Newton on the currents along a path
# ---------------------------------------------------------------------------------------
@dataclass
class InverseOptions:
    """Options of :func:`solve_tip_path`."""

    tol_mm: float = 1e-8
    """Iterate until the matched tip residual is below this (mm)."""
    reach_tol_mm: float = 1e-6
    """A point is *reached* when its final matched residual is ≤ this (mm)."""
    max_iter: int = 60
    damping: float = 1e-3
    """Initial Levenberg–Marquardt damping λ², relative to the largest singular value² of dx/du."""
    current_regularization: float = 1.0
    """Gain (0–1) of the pull towards the smallest current norm inside the null space of dx/du."""
    max_current_a: float = 0.5
    """Box bound |u_k| ≤ max_current_a on every coil."""
    max_step_a: float = 0.05
    """Largest change of any current in one Newton step (A)."""
    rank_rtol: float = 1e-6
    """Singular values of dx/du below rank_rtol × the largest span its null space."""
    stationary_rtol: float = 1e-5
    """An unreached point is stationary (closest reachable) when the correctable part of
    the residual is ≤ stationary_rtol × the residual."""
    approach_steps: int = 8
    """Continuation sub-targets from the starting tip to the first path point."""


@dataclass
class InverseResult:
    """Currents along a path and what they achieve."""

    currents_a: np.ndarray  # (T, n_coils)
    tip_mm: np.ndarray  # (T, 3) achieved tip
    residual_mm: np.ndarray  # (T,) ‖P (x* − x)‖, the matched components
    distance_mm: np.ndarray  # (T,) ‖x* − x‖ (all components)
    converged: np.ndarray  # (T,) the Newton iteration terminated (reached or stationary)
    reached: np.ndarray  # (T,) residual ≤ reach_tol_mm
    iterations: np.ndarray  # (T,)
    flag_reason: list[str]  # (T,) "" when reached
    states: list = field(default_factory=list)  # (T,) forward-model states (θ for the PRB)
    approach_currents_a: np.ndarray | None = None  # (A, n_coils) accepted currents from u0 to the first point
    approach_tip_mm: np.ndarray | None = None  # (A, 3)
    rank: np.ndarray | None = None  # (T,) numerical rank of dx/du at the solution
    solve_time_s: np.ndarray | None = None  # (T,)
    n_forward_solves: int = 0
    restarts: np.ndarray | None = None  # (T,) restarts of stalled points (see recover_point)
    trail_currents_a: np.ndarray | None = None  # (H, n_coils) every accepted currents vector from u0, in solve order
    trail_point: np.ndarray | None = None  # (H,) path index of the row that is that point's currents, −1 otherwise

    @property
    def status(self) -> np.ndarray:
        """(T,) 'reached', 'unreachable' (a proven closest point: current limit or off the surface) or 'stalled'."""
        return np.array(["reached" if r else "stalled" if w.startswith(STALLED) or not c else "unreachable"
                         for r, c, w in zip(self.reached, self.converged, self.flag_reason)], dtype=object)


LINE_SEARCH_TRIES = 12
"""Trial steps per Newton iteration on the currents before the point is reported stalled."""


def _ls_step(A: np.ndarray, e: np.ndarray, u: np.ndarray, lam2: float, gamma: float, rtol: float):
    """Damped least-squares step in the range of A plus a min-norm pull in its null space.

    Returns (δ, rank, correctable part of e, predicted decrease of ½‖e‖²).
    """
    k, m = A.shape
    if m == 0:
        return np.zeros(0), 0, 0.0, 0.0
    U, s, Vt = np.linalg.svd(A, full_matrices=True)
    s0 = s[0] if s.size else 0.0
    r = int(np.sum(s > rtol * max(s0, 1e-300))) if s0 > 0 else 0
    Ur, sr, Vr = U[:, :r], s[:r], Vt[:r].T
    c = Ur.T @ e
    d = Vr @ (sr / (sr**2 + lam2 * s0**2) * c)
    Vn = Vt[r:].T  # null space of A
    d = d - gamma * (Vn @ (Vn.T @ u))
    pred = float(c @ (sr**2 / (sr**2 + lam2 * s0**2) * c)) - 0.5 * float(np.sum((sr * (sr / (sr**2 + lam2 * s0**2) * c))**2))
    return d, r, float(np.linalg.norm(c)), pred


def _unreachable(bound: np.ndarray, umax: float, en: float, names) -> str:
    if bound.any():
        which = ", ".join(str(names[i]) if names is not None else str(i) for i in np.flatnonzero(bound))
        return f"unreachable: current limit ±{umax:g} A reached on {which}; closest point {en:.3g} mm away"
    return f"unreachable: off the reachable tip surface; closest reachable point {en:.3g} mm away"


def solve_tip_point(fwd: ForwardModel, target_mm: np.ndarray, P: np.ndarray, u0: np.ndarray, state0,
                    opts: InverseOptions, start: ForwardPoint | None = None, history: list | None = None):
    """Damped Newton on the currents for one target (see module docstring).

    ``P`` (k, 3) selects the matched components (identity: the full position; a plane
    basis: the projection onto the plane). Returns (u, ForwardPoint, converged,
    iterations, reason, rank). Every accepted iterate's currents and tip are appended
    to ``history`` (each accepted solve is warm-started from the previous one, so
    replaying them in order reproduces the same equilibrium branch).
    """
    umax = opts.max_current_a
    names = getattr(fwd, "coil_names", None)
    rtol = max(opts.rank_rtol, getattr(fwd, "rank_rtol", 0.0))
    u = np.clip(np.asarray(u0, float), -umax, umax)
    fp = start if start is not None else fwd.solve(u, state0, True)
    if not fp.ok:
        return u, fp, False, 0, f"start: {fp.reason}", 0
    lam2 = opts.damping
    gam = opts.current_regularization  # gain of the null-space pull, reduced while it spoils the steps
    rank = 0
    it = 0
    e = P @ (target_mm - fp.tip_mm)
    en = float(np.linalg.norm(e))
    while True:
        if en <= opts.tol_mm:
            return u, fp, True, it, "", rank
        if it >= opts.max_iter:
            return u, fp, False, it, f"inverse solve did not converge in {opts.max_iter} iterations (residual {en:.3g} mm)", rank
        A = P @ fp.jac
        free = np.ones(u.size, bool)
        # active set: coils on their bound whose unconstrained step pushes outwards
        for _ in range(u.size + 1):
            d_f, rank, corr, pred = _ls_step(A[:, free], e, u[free], lam2, opts.current_regularization, rtol)
            d = np.zeros_like(u)
            d[free] = d_f
            push = free & (np.abs(u) >= umax * (1 - 1e-12)) & (np.sign(d) == np.sign(u)) & (d != 0)
            if not push.any():
                break
            free &= ~push
        bound = ~free
        if corr <= max(opts.tol_mm, opts.stationary_rtol * en):
            # nothing left that the currents can correct: the closest reachable point
            return u, fp, True, it, _unreachable(bound, umax, en, names), rank
        dmax = np.abs(d).max()
        if dmax > opts.max_step_a:
            d *= opts.max_step_a / dmax
        accepted = False
        gamma = gam
        for k in range(LINE_SEARCH_TRIES):
            trial = np.clip(u + d, -umax, umax)
            ft = fwd.solve(trial, fp.state, False)
            if ft.ok:
                et = P @ (target_mm - ft.tip_mm)
                etn = float(np.linalg.norm(et))
                if etn < en or etn <= opts.tol_mm or (etn <= en * (1 + 1e-12) and pred <= 1e-30):
                    accepted = True
                    break
            if gamma > 0.0:
                # first drop the null-space pull: it leaves the tip in place only to first order, and
                # its second-order motion can exceed the residual when the null space is large (two
                # coil sets matched in a plane: 6 currents, 2 matched components); pull less from now on
                gamma, gam = 0.0, gam / 4.0
            else:
                lam2 = max(lam2, 1e-8) * 8.0
            d_f, rank, corr, pred = _ls_step(A[:, free], e, u[free], lam2, gamma, rtol)
            d = np.zeros_like(u)
            d[free] = d_f
            dmax = np.abs(d).max()
            if dmax > opts.max_step_a:
                d *= opts.max_step_a / dmax
        it += 1
        if not accepted:
            if en <= opts.reach_tol_mm:
                # at the round-off floor of the equilibrium solves, already within the reach tolerance
                return u, fp, True, it, "", rank
            if corr <= 1e-3 * en:
                # the remaining decrease (~corr²/‖e‖) is below the resolution of the equilibrium solves
                return u, fp, True, it, _unreachable(bound, umax, en, names), rank
            why = "inverse line search failed" + ("" if ft.ok else f" ({ft.reason})")
            return u, fp, False, it, f"{why}; residual {en:.3g} mm", rank
        ft.jac = fwd.jacobian(trial, ft)
        if not np.all(np.isfinite(ft.jac)):
            return u, fp, False, it, f"derivative failed at the accepted step; residual {en:.3g} mm", rank
        u, fp, e, en = trial, ft, et, etn
        if history is not None:
            history.append((u.copy(), fp.tip_mm.copy()))
        lam2 = lam2 / 4.0 if lam2 > 1e-14 else 0.0
        if gamma > 0.0:
            gam = min(2.0 * gam, opts.current_regularization)


def continue_to_target(fwd: ForwardModel, target_mm: np.ndarray, P: np.ndarray, u: np.ndarray, fp: ForwardPoint,
                       opts: InverseOptions, steps: int, history: list | None = None, final: bool = True):
    """Continuation in the target: solve for ``steps`` sub-targets on the straight line from the
    current tip ``fp.tip_mm`` to ``target_mm``, each from the previous solution, then (``final``)
    the target itself.

    Sub-targets that fail are skipped (the next one starts from the last good solution).
    Returns the final :func:`solve_tip_point` tuple with the iterations of all sub-solves
    (without ``final``: the last sub-target's).
    """
    x0 = fp.tip_mm.copy()
    its = 0
    for k in range(1, steps + 1):
        hist: list = []
        u2, fp2, _, it, *_ = solve_tip_point(fwd, x0 + (target_mm - x0) * k / (steps + 1), P, u, fp.state, opts,
                                             start=fp, history=hist)
        its += it
        if fp2.ok:
            u, fp = u2, fp2
            if history is not None:
                history.extend(hist)
    if not final:
        return u, fp, True, its, "", 0
    u, fp, c, it, why, rk = solve_tip_point(fwd, target_mm, P, u, fp.state, opts, start=fp, history=history)
    return u, fp, c, its + it, why, rk


STALLED = "stalled"
"""Prefix of the reason of a point the solver could neither reach nor prove unreachable."""


def _outcome_key(out, target_mm, P, reach_tol):
    """Ranking of solve outcomes: reached, then proven closest points, then the smallest residual."""
    u, fp, c, it, why, rk = out
    res = float(np.linalg.norm(P @ (target_mm - fp.tip_mm))) if fp.ok else np.inf
    return (0 if res <= reach_tol else 1 if c else 2, res)


def recover_point(fwd: ForwardModel, target_mm: np.ndarray, P: np.ndarray, stalled, stalled_rows: list, seeds: list,
                  opts: InverseOptions, u_start: np.ndarray):
    """Restarts of a point whose Newton iteration stalled (not reached, not shown unreachable).

    Tries, with the null-space pull off: continuation in the target from where it stalled
    (``2 (approach_steps + 1)`` sub-targets), then from every seed ``(currents, state)``
    (e.g. zero currents, the surrogate's prediction) a continuation from the seed's tip.
    Returns the best outcome (reached, else a proven closest point, else the smallest
    residual), the currents rows that lead to it (each row's solve warm-started from the
    previous row's; a seed's rows start at ``u_start``, the currents of a fresh solve) and
    the number of restarts tried. A point that still stalls has a reason starting with
    :data:`STALLED`.
    """
    from dataclasses import replace

    plain = replace(opts, current_regularization=0.0)
    steps = 2 * (max(opts.approach_steps, 0) + 1)
    u, fp = stalled[0], stalled[1]
    outs = [(stalled, list(stalled_rows))]
    key = lambda o: _outcome_key(o[0], target_mm, P, opts.reach_tol_mm)  # noqa: E731
    if fp.ok:
        rows = list(stalled_rows)
        outs.append((continue_to_target(fwd, target_mm, P, u, fp, plain, steps, rows), rows))
    for su, sstate in seeds:
        if key(min(outs, key=key))[0] == 0:
            break
        su = np.clip(np.asarray(su, float), -opts.max_current_a, opts.max_current_a)
        fs = fwd.solve(su, sstate, True)
        if fs.ok:
            rows = [(np.asarray(u_start, float).copy(), np.full(3, np.nan)), (su.copy(), fs.tip_mm.copy())]
            outs.append((continue_to_target(fwd, target_mm, P, su, fs, plain, steps, rows), rows))
    best, rows = min(outs, key=key)
    u, fp, c, it, why, rk = best
    it = sum(o[0][3] for o in outs)
    if not c and not (fp.ok and float(np.linalg.norm(P @ (target_mm - fp.tip_mm))) <= opts.reach_tol_mm):
        why = (f"{STALLED} (not shown unreachable): {why}; still after {len(outs) - 1} restart(s) (continuation in the "
               f"target, {len(seeds)} other seed(s))")
    return (u, fp, c, it, why, rk), rows, len(outs) - 1


def solve_tip_path(fwd: ForwardModel, targets_mm: np.ndarray, projectors: np.ndarray | None = None,
                   u0: np.ndarray | None = None, state0=None, options: InverseOptions | None = None,
                   warm_start: bool = True, on_point: Callable[[int], None] | None = None,
                   u_guess: np.ndarray | None = None) -> InverseResult:
    """Currents that drive the model's tip along ``targets_mm`` (T, 3).

    ``projectors`` (T, k, 3) or (k, 3): the matched components per point (default: the
    full position). With ``warm_start`` each point starts from the previous point's
    currents and state (branch following along the path); the first point is
    approached from ``u0`` (default zero currents) through ``approach_steps``
    interpolated sub-targets. Without it every point starts from ``u0`` and the
    approach. ``u_guess`` (T, n_coils), e.g. the currents of a cheap surrogate model
    along the same path, replaces the approach: point 0 starts from ``u_guess[0]`` and
    point t from u_{t−1} + (u_guess[t] − u_guess[t−1]) (a predictor step).
    """
    opts = options or InverseOptions()
    X = np.asarray(targets_mm, float).reshape(-1, 3)
    T = X.shape[0]
    nc = fwd.n_coils
    Pm = np.eye(3) if projectors is None else np.asarray(projectors, float)
    Pm = np.broadcast_to(Pm, (T,) + Pm.shape[-2:])
    ustart = np.zeros(nc) if u0 is None else np.asarray(u0, float)
    cur = np.zeros((T, nc))
    tips = np.full((T, 3), np.nan)
    res = np.full(T, np.nan)
    dist = np.full(T, np.nan)
    conv = np.zeros(T, bool)
    reached = np.zeros(T, bool)
    iters = np.zeros(T, int)
    ranks = np.zeros(T, int)
    restarts = np.zeros(T, int)
    times = np.zeros(T)
    reasons = [""] * T
    states: list = [None] * T
    n0 = getattr(fwd, "n_solves", 0)

    approach_hist: list = []

    def approach(target, P):
        """From u0 through sub-targets towards ``target``; records the accepted currents."""
        approach_hist.clear()
        u, fp = ustart.copy(), fwd.solve(ustart, state0, True)
        if not fp.ok:
            return u, fp
        approach_hist.append((u.copy(), fp.tip_mm.copy()))
        u, fp, *_ = continue_to_target(fwd, target, P, u, fp, opts, max(opts.approach_steps, 0), approach_hist, final=False)
        return u, fp

    u_prev, fp_prev = None, None
    app_u, app_x = np.zeros((0, nc)), np.zeros((0, 3))
    trail_u: list = []  # every accepted currents vector, in the order of the warm-started solves
    trail_t: list = []  # the path index whose reported currents a row is (−1: an intermediate row)
    for t in range(T):
        t0 = time.perf_counter()
        pre: list = []  # rows from the previous point's solution (or a fresh start) to this point's start
        if u_guess is not None:
            g = np.clip(np.asarray(u_guess[t], float), -opts.max_current_a, opts.max_current_a)
            warm = warm_start and fp_prev is not None and fp_prev.ok
            if warm:
                g = np.clip(u_prev + (u_guess[t] - u_guess[t - 1]), -opts.max_current_a, opts.max_current_a)
            fp_start = fwd.solve(g, fp_prev.state if warm else state0, True)
            u_start = g
            pre = ([] if warm else [(ustart.copy(), None)]) + [(g.copy(), None)]
            if not fp_start.ok and warm:
                u_start, fp_start, pre = u_prev, fp_prev, []
        elif warm_start and fp_prev is not None and fp_prev.ok:
            u_start, fp_start = u_prev, fp_prev
        else:
            u_start, fp_start = approach(X[t], Pm[t])
            pre = list(approach_hist)
        hist: list = []
        out = solve_tip_point(fwd, X[t], Pm[t], u_start, fp_start.state, opts, start=fp_start, history=hist)
        rows = pre + hist
        if not out[2] and not (out[1].ok and np.linalg.norm(Pm[t] @ (X[t] - out[1].tip_mm)) <= opts.reach_tol_mm):
            seeds = [(ustart, state0)]
            if u_guess is not None:
                seeds.insert(0, (u_guess[t], state0))
            out, rows, nr = recover_point(fwd, X[t], Pm[t], out, pre + hist, seeds, opts, ustart)
            restarts[t] = nr
        u, fp, c, it, why, rk = out
        if not rows or not np.array_equal(rows[-1][0], u):
            rows.append((u.copy(), None))
        trail_u += [r[0] for r in rows]
        trail_t += [-1] * (len(rows) - 1) + [t]
        if t == 0:
            # the iterates towards the first point belong to the approach (all but the final one)
            approach_hist.extend(hist[:-1])
            app_u = np.array([h[0] for h in approach_hist]).reshape(-1, nc)
            app_x = np.array([h[1] for h in approach_hist]).reshape(-1, 3)
        cur[t] = u
        iters[t] = it
        ranks[t] = rk
        conv[t] = c
        if fp.ok:
            tips[t] = fp.tip_mm
            res[t] = float(np.linalg.norm(Pm[t] @ (X[t] - fp.tip_mm)))
            dist[t] = float(np.linalg.norm(X[t] - fp.tip_mm))
            states[t] = fp.state
        reached[t] = bool(fp.ok and res[t] <= opts.reach_tol_mm)
        if reached[t]:
            why = ""
        elif not why:
            why = f"residual {res[t]:.3g} mm above the reach tolerance {opts.reach_tol_mm:g} mm"
        reasons[t] = why
        times[t] = time.perf_counter() - t0
        if fp.ok:
            u_prev, fp_prev = u, fp
        if on_point is not None:
            on_point(t)
    return InverseResult(cur, tips, res, dist, conv, reached, iters, reasons, states, app_u, app_x, ranks, times,
                         getattr(fwd, "n_solves", 0) - n0, restarts, np.array(trail_u).reshape(-1, nc),
                         np.array(trail_t, int))


# ---------------------------------------------------------------------------------------
# Paths
# ---------------------------------------------------------------------------------------
def plane_basis(normal) -> np.ndarray:
    """Orthonormal (2, 3) basis (e1, e2) of the plane ⟂ ``normal``, right-handed with it.

    e1 is the world x axis projected onto the plane (or y if x is nearly normal).
    """
    nrm = np.asarray(normal, float)
    nrm = nrm / np.linalg.norm(nrm)
    ref = np.array([1.0, 0.0, 0.0]) if abs(nrm[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = ref - nrm * (ref @ nrm)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(nrm, e1)
    return np.stack([e1, e2])


def circle_path(center_mm, radius_mm: float, normal=(0.0, 0.0, 1.0), n_points: int = 36,
                start_angle_rad: float = 0.0, turns: float = 1.0) -> np.ndarray:
    """(n_points, 3) points c + ρ (cos φ e1 + sin φ e2), φ = φ0 + 2π·turns·k/n_points.

    (e1, e2) from :func:`plane_basis`; a full turn does not repeat its first point.
    """
    E = plane_basis(normal)
    phi = start_angle_rad + 2.0 * np.pi * turns * np.arange(n_points) / n_points
    return np.asarray(center_mm, float) + radius_mm * (np.cos(phi)[:, None] * E[0] + np.sin(phi)[:, None] * E[1])
