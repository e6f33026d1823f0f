"""Tip contact with a surface: eq. (8) as a constrained equilibrium (PRB) and the rod's tip condition.

A contact surface lives in the catheter (world) frame and has a signed gap g(x) (mm,
positive on the free side) with unit gradient ν(x) = ∇g (the surface normal pointing
into the free side) and Hessian ∇²g:

- plane (point p, unit normal ν):         g = ν·(x − p),        ∇²g = 0;
- sphere outside (centre c, radius ρ):    g = |x − c| − ρ,       ∇²g = (I − uuᵀ)/|x − c|;
- sphere inside (a chamber wall):         g = ρ − |x − c|,       ∇²g = −(I − uuᵀ)/|x − c|,

with u = (x − c)/|x − c|. The tip x_L = x(θ, L) touches the surface with a normal force
λ ν (N, acting on the catheter), frictionless. Tip contact is unilateral,

    g(x_L) + c λ ≥ 0,    λ ≥ 0,    λ (g(x_L) + c λ) = 0,

with c = 0 for a rigid surface and c = 1/k for a compliant one of normal stiffness k
(N/mm): there λ = k · max(0, −g), the tissue's linear spring (a penalty that *is* the
physics, not a numerical device). With the contact active, eq. (8) becomes the KKT system

    F₁ = K θ − Q(θ) − λ J_pᵀ ν(x_L) = 0,      F₂ = g(x_L) + c λ = 0,

J_p = R_L J^b_v(L) the world Jacobian of the tip position (eqs. 3–6). Its Jacobian is
[[∂r/∂θ − λ J_pᵀ ∇²g J_p, −J_pᵀ ν], [ν ᵀ J_p, c]], where ∂r/∂θ (the analytic tangent of
:func:`..prb.equilibrium.evaluate`) already holds the tip force λ ν as a dead load. The
active set is decided by the unconstrained solution: if its tip is on the free side the
contact is open (λ = 0); otherwise the KKT system is solved by Newton's method and λ ≥ 0
is checked. The result is a constrained minimum of
U(θ) when the reduced Hessian (rigid: on the tangent space of g; compliant: of
U + ½ k g²) is positive definite.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._threads import single_threaded
from ..prb.equilibrium import EquilibriumResult, SolverOptions, evaluate, solve_equilibrium
from ..loads import PackedLoads
from ..prb.kinematics import PRBModel, forward_kinematics, frames_and_body_jacobian


@dataclass(frozen=True)
class Surface:
    """A contact surface in the catheter frame.

    ``kind`` 'plane': ``point_mm`` on it and unit ``normal`` pointing into the free side.
    ``kind`` 'sphere': ``point_mm`` is the centre, ``radius_mm``; ``inside`` True when the
    catheter is inside the sphere (a chamber wall). ``stiffness_n_per_mm`` None: rigid.

    ``tube_radius_mm`` r: the tube's outer radius (docs/conventions.md, "Contact"). The models
    are centrelines, so the gap of a centreline point is its distance from the surface minus r,
    g = d − r: the tube's surface, not its axis, touches the tissue (a tip rounded with the
    tube's radius). The offset surface d = r is parallel to this one, so ν and ∇²g are those
    of d. r = 0: the centreline itself touches.
    """

    kind: str
    point_mm: tuple[float, float, float]
    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    radius_mm: float = 0.0
    inside: bool = False
    stiffness_n_per_mm: float | None = None
    tube_radius_mm: float = 0.0

    @property
    def compliance_mm_per_n(self) -> float:
        """c = 1/k (0 for a rigid surface)."""
        return 0.0 if self.stiffness_n_per_mm is None else 1.0 / self.stiffness_n_per_mm

    def distance(self, x: np.ndarray) -> np.ndarray:
        """Signed distance d(x) of a point from the surface itself, mm, (...,3) → (...), positive on the free side."""
        x = np.asarray(x, float)
        c = np.asarray(self.point_mm, float)
        if self.kind == "plane":
            return (x - c) @ _unit(self.normal)
        d = np.linalg.norm(x - c, axis=-1)
        return self.radius_mm - d if self.inside else d - self.radius_mm

    def gap(self, x: np.ndarray) -> np.ndarray:
        """Signed gap g(x) = d(x) − r of a centreline point x, mm, (...,3) → (...): the tube's clearance."""
        return self.distance(x) - self.tube_radius_mm

    def touch_point(self, x: np.ndarray) -> np.ndarray:
        """The point of the tube (centreline point x) nearest the surface, x − r ν(x), (...,3): on the
        surface when the gap is 0 (the contact point on the tissue)."""
        return np.asarray(x, float) - self.tube_radius_mm * self.normal_at(x)

    def centre_point(self, p: np.ndarray) -> np.ndarray:
        """The centreline point whose tube touches the surface at ``p`` (on it), p + r ν(p), (...,3)."""
        return np.asarray(p, float) + self.tube_radius_mm * self.normal_at(p)

    def normal_at(self, x: np.ndarray) -> np.ndarray:
        """∇g(x): the unit normal pointing into the free side, (...,3)."""
        x = np.asarray(x, float)
        if self.kind == "plane":
            return np.broadcast_to(_unit(self.normal), x.shape).copy()
        u = x - np.asarray(self.point_mm, float)
        u = u / np.linalg.norm(u, axis=-1, keepdims=True)
        return -u if self.inside else u

    def hessian(self, x: np.ndarray) -> np.ndarray:
        """∇²g(x) in 1/mm, (...,3) → (...,3,3)."""
        x = np.asarray(x, float)
        if self.kind == "plane":
            return np.zeros(x.shape + (3,))
        r = x - np.asarray(self.point_mm, float)
        d = np.linalg.norm(r, axis=-1)[..., None, None]
        u = r / d[..., 0]
        H = (np.eye(3) - u[..., :, None] * u[..., None, :]) / d
        return -H if self.inside else H


def _unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


@dataclass
class ContactState:
    """Tip contact of a batch of B solutions (both models).

    ``active``: the tip presses on the surface. ``normal_force_n`` λ ≥ 0 along ``normal``
    (the force of the surface on the catheter is λ ν); ``tangential_force_n`` (B, 3) is zero
    (frictionless). ``gap_mm`` the tip gap (−penetration on a compliant surface).
    ``body_contact``: another part of the body penetrates the surface (at ``body_contact_s_mm``,
    by ``body_penetration_mm``); such a solution is not a valid tip-contact equilibrium.
    """

    active: np.ndarray  # (B,) bool
    normal_force_n: np.ndarray  # (B,)
    tangential_force_n: np.ndarray  # (B, 3)
    normal: np.ndarray  # (B, 3)
    contact_point_mm: np.ndarray  # (B, 3) the tip (centreline); on the tissue: Surface.touch_point
    gap_mm: np.ndarray  # (B,)
    body_contact: np.ndarray  # (B,) bool
    body_contact_s_mm: np.ndarray  # (B,) nan when none
    body_penetration_mm: np.ndarray  # (B,) ≥ 0
    complementarity: np.ndarray  # (B,) |λ (g + cλ)| in N·mm
    tensile: np.ndarray  # (B,) bool: the KKT solution needs λ < 0 (no valid contact; flagged)
    stable: np.ndarray | None = None  # (B,) bool: a constrained minimum (PRB: reduced Hessian > 0; rod: even parity)
    min_eig_nmm_per_rad: np.ndarray | None = None  # (B,) PRB: smallest reduced-Hessian eigenvalue (rod: None)
    morse_index: np.ndarray | None = None  # (B,) rod: Morse index on the constraint (−1: not checked; PRB: None)


@dataclass
class ContactResult:
    """A PRB equilibrium with tip contact: the solver result plus the contact state."""

    equilibrium: EquilibriumResult
    contact: ContactState
    reduced_min_eig: np.ndarray  # (B,) smallest eigenvalue of the reduced Hessian, N·mm/rad


# ---------------------------------------------------------------------------------------
# body contact
# ---------------------------------------------------------------------------------------
def body_penetration(surface: Surface, s_mm: np.ndarray, x_mm: np.ndarray, rigid: bool, tol_mm: float):
    """Contact of the body away from the tip, from centreline samples ``x_mm`` (B, S, 3) at ``s_mm`` (S,).

    Rigid surface: any sample with s < L and g < −tol penetrates. Compliant surface: the
    indentation contiguous with the tip is the tip's; any other negative gap is body contact.
    Returns (flag (B,), s of the deepest point (B,), penetration (B,)).
    """
    g = surface.gap(x_mm)  # (B, S)
    B, S = g.shape
    pen = g < -tol_mm
    if rigid:
        pen[:, -1] = False
    else:
        # drop the run of negative gaps ending at the tip
        run = np.cumprod(pen[:, ::-1], axis=1)[:, ::-1].astype(bool)
        pen &= ~run
    depth = np.where(pen, -g, 0.0)
    k = depth.argmax(axis=1)
    flag = pen.any(axis=1)
    s = np.where(flag, np.asarray(s_mm, float)[k], np.nan)
    return flag, s, depth.max(axis=1)


def prb_body_samples(model: PRBModel, per_link: int = 16) -> np.ndarray:
    """Arc lengths sampling every link of a (shared) PRB model ``per_link`` times, base to tip."""
    z = np.concatenate([[0.0], np.cumsum(model.lengths_mm.reshape(-1, model.n_joints + 1)[0])])
    return np.unique(np.concatenate([np.linspace(a, b, per_link + 1) for a, b in zip(z[:-1], z[1:])]))


# ---------------------------------------------------------------------------------------
# PRB: the KKT system of eq. (8) with the tip constraint
# ---------------------------------------------------------------------------------------
def _with_tip_force(loads: PackedLoads, L: np.ndarray, f: np.ndarray) -> PackedLoads:
    """``loads`` plus a dead world force f (B, 3) at the tip s = L (B,)."""
    z = np.zeros_like(f)[:, None]
    cat = lambda a, b: np.ascontiguousarray(np.concatenate([a, b], axis=1))  # noqa: E731
    out = object.__new__(PackedLoads)  # the flags are ``loads``' own: a dead world force adds no follower or torque
    out.s_mm, out.f_world, out.f_body = cat(loads.s_mm, L[:, None]), cat(loads.f_world, f[:, None]), cat(loads.f_body, z)
    out.tau_world, out.tau_body, out.mu_body = cat(loads.tau_world, z), cat(loads.tau_body, z), cat(loads.mu_body, z)
    out.b_field, out.follower, out.conservative = loads.b_field, loads.follower, loads.conservative
    return out


def _tip_kinematics(model: PRBModel, theta: np.ndarray, L: np.ndarray):
    """Tip position (B, 3) and world position Jacobian J_p = R J^b_v (B, 3, 3n) (eqs. 3–6)."""
    x, R, Jv = frames_and_body_jacobian(model, theta, L[:, None], translational_only=True)  # one chain (bit-identical)
    return x[:, 0], R[:, 0] @ Jv[:, 0]


def kkt_residual(model: PRBModel, loads: PackedLoads, surface: Surface, theta: np.ndarray, lam: np.ndarray,
                 need_jacobian: bool = True, tip=None):
    """F = [F₁; F₂] of the module docstring and its Jacobian (B, 3n+1, 3n+1); also the evaluation parts.

    Returns (F (B, 3n+1), J or None, x_tip (B,3), ν (B,3), J_p (B,3,3n), energy (B,)). ``tip``: the (x_tip, J_p)
    an earlier call returned at the same θ (other loads), reused instead of recomputed.
    """
    B, n = theta.shape[:2]
    L = model.total_length_mm.reshape(-1)
    L = np.broadcast_to(L, (B,)).copy()
    x, Jp = _tip_kinematics(model, theta, L) if tip is None else tip
    nu = surface.normal_at(x)
    ev = evaluate(model.lengths_mm, model.stiffness_nmm_per_rad, theta, _with_tip_force(loads, L, lam[:, None] * nu),
                  need_jacobian)
    c = surface.compliance_mm_per_n
    F = np.concatenate([ev.residual, (surface.gap(x) + c * lam)[:, None]], axis=1)
    energy = ev.energy + lam * (nu * x).sum(-1)  # U of the applied loads (the tip force's work removed)
    if not need_jacobian:
        return F, None, x, nu, Jp, energy
    N = 3 * n
    gth = np.einsum("bij,bi->bj", Jp, nu)  # J_pᵀ ν
    J = np.zeros((B, N + 1, N + 1))
    Hg = surface.hessian(x)
    J[:, :N, :N] = ev.jacobian - lam[:, None, None] * (np.swapaxes(Jp, 1, 2) @ Hg @ Jp)
    J[:, :N, N] = -gth
    J[:, N, :N] = gth
    J[:, N, N] = c
    return F, J, x, nu, Jp, energy


def _kkt_newton(model: PRBModel, loads: PackedLoads, surface: Surface, theta, lam, opts: SolverOptions):
    """Newton's method on the KKT system, backtracking on ‖F‖ (gap row scaled by a joint stiffness / L)."""
    B, n = theta.shape[:2]
    N = 3 * n
    scale = np.ones(N + 1)
    L = float(np.max(model.total_length_mm))
    scale[N] = float(np.max(model.stiffness_nmm_per_rad)) / L  # mm → N·mm
    theta, lam = theta.copy(), lam.copy()
    conv = np.zeros(B, bool)
    iters = np.zeros(B, int)
    F, J, *_ = kkt_residual(model, loads, surface, theta, lam)
    for _ in range(opts.max_iter):
        kth = np.abs((model.stiffness_nmm_per_rad * theta).reshape(B, N)).max(axis=1)
        ok = (np.abs(F[:, :N]).max(axis=1) <= opts.tol_residual_nmm * np.maximum(1.0, kth)) \
            & (np.abs(F[:, N]) <= 1e-12 * L)
        conv |= ok
        if conv.all():
            break
        d = -_solve(J, F)
        step = np.abs(d[:, :N]).max(axis=1)
        alpha = np.minimum(1.0, opts.max_step_rad / np.maximum(step, 1e-300))
        m0 = np.linalg.norm(F * scale, axis=1)
        for _ls in range(30):
            th_t = theta + alpha[:, None, None] * d[:, :N].reshape(B, n, 3)
            lam_t = lam + alpha * d[:, N]
            Ft, Jt, *_ = kkt_residual(model, loads, surface, th_t, lam_t)
            acc = np.linalg.norm(Ft * scale, axis=1) <= (1 - 1e-4 * alpha) * m0
            acc |= (alpha * step < 1e-10)
            if acc.all():
                break
            alpha = np.where(acc, alpha, 0.5 * alpha)
        upd = ~conv
        theta[upd], lam[upd], F[upd], J[upd] = th_t[upd], lam_t[upd], Ft[upd], Jt[upd]
        iters[upd] += 1
    return theta, lam, conv, iters


def _solve(J: np.ndarray, F: np.ndarray) -> np.ndarray:
    """J⁻¹ F batched; a singular system (e.g. a constraint gradient that vanishes) by least squares; a
    non-finite system (e.g. a tip at a sphere's centre, where ν is undefined) gives a zero step (no progress)."""
    bad = ~(np.isfinite(J).all(axis=(-2, -1)) & np.isfinite(F).all(axis=-1))
    if bad.any():
        d = np.zeros_like(F)
        if (~bad).any():
            d[~bad] = _solve(J[~bad], F[~bad])
        return d
    try:
        d = np.linalg.solve(J, F[..., None])[..., 0]
        if np.all(np.isfinite(d)):
            return d
    except np.linalg.LinAlgError:
        pass
    return (np.linalg.pinv(J) @ F[..., None])[..., 0]


def reduced_min_eig(J: np.ndarray, surface: Surface) -> np.ndarray:
    """Smallest eigenvalue of the reduced Hessian of the KKT Jacobian J (B, N+1, N+1).

    Rigid: Zᵀ H Z on the tangent space {d : νᵀ J_p d = 0}; compliant: H + k ∇g∇gᵀ.
    """
    N = J.shape[1] - 1
    H = 0.5 * (J[:, :N, :N] + np.swapaxes(J[:, :N, :N], 1, 2))
    a = J[:, N, :N]
    if surface.stiffness_n_per_mm is not None:
        return np.linalg.eigvalsh(H + surface.stiffness_n_per_mm * a[:, :, None] * a[:, None, :])[:, 0]
    out = np.empty(J.shape[0])
    for b in range(J.shape[0]):
        q, _ = np.linalg.qr(np.concatenate([a[b][:, None], np.eye(N)], axis=1))
        Z = q[:, 1:N]
        out[b] = np.linalg.eigvalsh(Z.T @ H[b] @ Z)[0]
    return out


@single_threaded
def solve_contact(model: PRBModel, loads: PackedLoads, surface: Surface, options: SolverOptions | None = None,
                  theta0: np.ndarray | None = None, body_per_link: int = 16) -> ContactResult:
    """Eq. (8) with unilateral frictionless tip contact, for a batch of B cases.

    The unconstrained equilibrium fixes the active set: where its tip is on the free side
    the contact is open; elsewhere the KKT system (module docstring) is solved by Newton's
    method from the unconstrained configuration (then from the straight one), the analytic
    tangent of :func:`..prb.equilibrium.evaluate` plus the surface curvature term. A KKT point with
    λ < 0 is flagged ``tensile`` and not converged. Body contact away from the tip is
    detected on ``body_per_link`` samples per link and reported.
    """
    opts = options or SolverOptions()
    B = loads.s_mm.shape[0]
    m = model.broadcast(B)
    n = m.n_joints
    L = m.total_length_mm
    free = solve_equilibrium(m, loads, theta0, opts)
    x_free = forward_kinematics(m, free.theta, L[:, None])[0][:, 0]
    act = surface.gap(x_free) < 0.0
    theta = free.theta.copy()
    lam = np.zeros(B)
    conv = free.converged.copy()
    iters = free.iterations.copy()
    if act.any():
        a = np.flatnonzero(act)
        ma, la = PRBModel(m.lengths_mm[a], m.stiffness_nmm_per_rad[a], m.name), loads.take(a)
        th, lm, c_, it_ = _kkt_newton(ma, la, surface, free.theta[a], np.zeros(a.size), opts)
        if not c_.all():
            r = np.flatnonzero(~c_)
            th2, lm2, c2, it2 = _kkt_newton(PRBModel(ma.lengths_mm[r], ma.stiffness_nmm_per_rad[r], m.name),
                                             la.take(r), surface, np.zeros((r.size, n, 3)), np.zeros(r.size), opts)
            th[r], lm[r], c_[r] = th2, lm2, c2
            it_[r] += it2
        theta[a], lam[a], conv[a] = th, lm, c_
        iters[a] += it_
    F, J, x, nu, _, energy = kkt_residual(m, loads, surface, theta, lam)
    red = reduced_min_eig(J, surface)
    free_eig = free.min_eig
    red = np.where(act, red, free_eig)
    tensile = act & (lam < 0)
    conv &= ~tensile
    s_body = prb_body_samples(m, body_per_link)
    xb = forward_kinematics(m, theta, np.broadcast_to(s_body, (B, s_body.size)))[0]
    flag, s_hit, depth = body_penetration(surface, s_body, xb, surface.stiffness_n_per_mm is None,
                                          1e-9 * float(L.max()))
    c = surface.compliance_mm_per_n
    g = surface.gap(x)
    lam_out = np.where(tensile, np.nan, np.where(act, lam, 0.0))  # a pulling "contact" has no force to report
    state = ContactState(act & ~tensile, lam_out, np.zeros((B, 3)), nu, x, g, flag, s_hit, depth,
                         np.abs(lam * (g + c * lam)), tensile, red > 0, red)
    res = np.abs(F[:, :3 * n]).max(axis=1)
    eq = EquilibriumResult(theta, conv, iters, res, red, energy, free.restarts, red > 0, free.solve_time_s)
    return ContactResult(eq, state, red)


# ---------------------------------------------------------------------------------------
# rod: the tip force as an unknown of the shooting problem
# ---------------------------------------------------------------------------------------
@dataclass
class RodContactResult:
    """A rod equilibrium with tip contact: the rod solution plus the contact state."""

    rod: object  # physics.rod.RodSolution
    contact: ContactState
    converged: np.ndarray  # (B,) the rod and the gap condition both converged
    iterations: np.ndarray  # (B,) outer iterations on λ


def _tip_slot(wrenches, B: int, L: float, f: np.ndarray):
    """``wrenches`` plus a world-fixed tip slot at s = L carrying f (B, 3)."""
    from ..loads import WrenchArrays

    if wrenches is None or not wrenches.s_mm.size:
        return WrenchArrays(np.array([L]), np.array([True]), f[:, None].copy(), np.zeros((B, 1, 3)))
    fw = np.broadcast_to(wrenches.force_n, (B,) + wrenches.force_n.shape[1:])
    tw = np.broadcast_to(wrenches.torque_nmm, (B,) + wrenches.torque_nmm.shape[1:])
    return WrenchArrays(np.append(wrenches.s_mm, L), np.append(wrenches.world, True),
                        np.concatenate([fw, f[:, None]], axis=1), np.concatenate([tw, np.zeros((B, 1, 3))], axis=1))


_ROD_FIELDS = ("positions_mm", "rotations", "converged", "iterations", "residual", "base_wrench", "stable")


def sub_idx(v, idx):
    """Cases ``idx`` of currents (B, n) or wrenches (:class:`WrenchArrays`); None stays None."""
    from ..loads import WrenchArrays

    return None if v is None else (v.take(idx) if isinstance(v, WrenchArrays) else np.asarray(v)[idx])


def _rod_tips(catheter, currents_a, wrenches, s_out, params, warm: bool = False):
    """f (B, 3) world tip reactions → (RodSolution, tips (B, 3)) for the one case repeated B times.

    ``warm``: every solve starts from the last converged first case's state (a Newton iteration's
    neighbours; :func:`..rod.solve_rod` falls back to continuation from the unloaded rod)."""
    from ..rod import solve_rod

    L = catheter.length_mm
    last = {}

    def tips(f):
        idx = np.zeros(f.shape[0], int)
        sol = solve_rod(catheter, sub_idx(currents_a, idx), _tip_slot(sub_idx(wrenches, idx), f.shape[0], L, f),
                        s_out, params, initial=last.get("state"))
        if warm and sol.converged[0]:
            last["state"] = sol.state[:1]
        return sol, sol.positions_mm[:, -1]
    return tips


def _rod_newton(tips, z0, force_of, resid, steps, tol, max_iter, max_step=None):
    """Newton's method on the unknowns z of the tip reaction f = ``force_of(z)`` (3,) for
    ``resid(x_tip, z)`` = 0 (rows in mm), the Jacobian by forward differences of the rod (``steps``
    per unknown; the 1 + dim z solves in one batch). ``max_step`` (per unknown) caps the step.
    Returns (z, RodSolution at z or None, converged)."""
    z = np.asarray(z0, float).copy()
    m = z.size
    for _ in range(max_iter):
        zb = z[None] + np.concatenate([np.zeros((1, m)), np.diag(steps)])
        sol, x = tips(np.stack([force_of(v) for v in zb]))
        if not sol.converged[0]:
            return z, None, False
        r = np.stack([resid(x[k], zb[k]) for k in range(m + 1)])
        if np.abs(r[0]).max() <= tol:
            return z, _first(sol), True
        J = ((r[1:] - r[0]) / np.asarray(steps)[:, None]).T
        d = -_solve(J[None], r[0][None])[0]
        if max_step is not None:
            d *= min(1.0, float(np.min(np.asarray(max_step) / np.maximum(np.abs(d), 1e-300))))
        z = z + _backtrack(tips, z, d, force_of, resid, float(np.linalg.norm(r[0])))
    return z, None, False


def _backtrack(tips, z, d, force_of, resid, r0: float, halvings: int = 8):
    """The step a·d (a = 1, ½, …) whose residual norm drops below (1 − 10⁻⁴ a) r0 (Armijo on ‖r‖; the last
    trial if none does): large deflections make the rod's tip map strongly nonlinear."""
    a = 1.0
    for _ in range(halvings):
        sol, x = tips(force_of(z + a * d)[None])
        if sol.converged[0] and np.linalg.norm(resid(x[0], z + a * d)) <= (1 - 1e-4 * a) * r0:
            break
        a *= 0.5
    return a * d


def _first(sol):
    """Case 0 of a RodSolution (fields with a batch axis sliced)."""
    from dataclasses import fields, replace

    return replace(sol, **{fl.name: getattr(sol, fl.name)[:1] for fl in fields(sol)
                           if fl.name != "s_mm" and getattr(sol, fl.name) is not None})


def _curved_contact_newton(catheter, currents_a, wrenches, s_out, surface: Surface, params, b: int, f0, tol_gap: float):
    """Case ``b`` of the rod's tip contact on a curved surface, the fallback of the secant on λ (whose
    bracket is for one normal, while ν moves with the tip): Newton's method on the tip force vector f with
    g(x_L) + c f·ν(x_L) = 0 and f ∥ ν(x_L) (its tangential components zero, scaled to mm by the cantilever's
    compliance). Returns (f, RodSolution of the case or None, converged)."""
    from ._surface import tangent_basis

    L = catheter.length_mm
    ei = catheter.tube.bending_rigidity_nmm2 if catheter.uniform else float(np.min(catheter.sections().ei_nmm2))
    comp = L**3 / (3 * ei)
    c = surface.compliance_mm_per_n

    def resid(x, f):
        nu = surface.normal_at(x)
        return np.concatenate([[surface.gap(x) + c * (f @ nu)], comp * (tangent_basis(nu) @ f)])

    tips = _rod_tips(catheter, sub_idx(currents_a, [b]), sub_idx(wrenches, [b]), s_out, params)
    scale = max(float(np.linalg.norm(f0)), 1e-9)
    return _rod_newton(tips, f0, lambda f: f, resid, np.full(3, 1e-6 * scale), tol_gap * L, 40, np.full(3, 2.0 * scale))


def solve_rod_contact(catheter, currents_a, wrenches, s_out_mm: np.ndarray, surface: Surface, params=None,
                      lam_guess_n: np.ndarray | None = None, tol_gap: float = 1e-12, max_iter: int = 30
                      ) -> RodContactResult:
    """The Cosserat rod with unilateral frictionless tip contact, B cases.

    The tip boundary condition n(L⁺) = 0 becomes n(L⁺) = −λ ν(p(L)) (the surface pushes the
    tip with λ ν) with the extra unknown λ and the extra equation g(p(L)) + c λ = 0; the
    shooting problem (:func:`..rod.solve_rod`) is solved for each trial λ, and λ by a
    safeguarded secant (regula falsi with the Illinois rule once bracketed, since the gap
    grows with λ), the normal ν re-evaluated at the current tip each step (a sphere).
    Cases whose free tip is on the free side have λ = 0. ``lam_guess_n`` (B,) e.g. the
    PRB's λ, starts the secant; else the straight cantilever's lateral compliance does.
    ``s_out_mm`` must end at L (the tip). Body contact is detected on the ``s_out_mm`` samples.
    """
    from ..rod import solve_rod

    s_out = np.asarray(s_out_mm, float)
    L = catheter.length_mm
    if abs(s_out[-1] - L) > 1e-12 * L:
        raise ValueError("s_out_mm must end at the tip s = L")
    B = (np.shape(currents_a)[0] if currents_a is not None else wrenches.batch if wrenches is not None else 1)
    c = surface.compliance_mm_per_n
    ei = catheter.tube.bending_rigidity_nmm2 if catheter.uniform else float(np.min(catheter.sections().ei_nmm2))

    def solve(lam, nu):
        sol = solve_rod(catheter, currents_a, _tip_slot(wrenches, B, L, lam[:, None] * nu), s_out, params)
        x = sol.positions_mm[:, -1]
        return sol, x, surface.gap(x) + c * lam

    sol, x, h0 = solve(np.zeros(B), surface.normal_at(np.zeros((B, 3)) + [0, 0, L]))
    x_free = x.copy()
    act = h0 < 0
    lam = np.zeros(B)
    iters = np.zeros(B, int)
    ok = sol.converged & ~act
    if act.any():
        a = np.flatnonzero(act)
        lo, hi = np.zeros(a.size), np.full(a.size, np.inf)
        lam_p, h_p = np.zeros(a.size), h0[a]
        comp = L**3 / (3 * ei) + c
        lam_a = -h0[a] / comp if lam_guess_n is None else np.asarray(lam_guess_n, float)[a].copy()
        nu = surface.normal_at(x[a])
        done = np.zeros(a.size, bool)
        best = None
        for _ in range(max_iter):
            todo = np.flatnonzero(~done)
            sol_t = solve_rod(catheter, sub_idx(currents_a, a[todo]), _tip_slot(sub_idx(wrenches, a[todo]), todo.size, L,
                              lam_a[todo, None] * nu[todo]), s_out, params)
            if best is None:
                best = sol_t
            else:
                for fld in _ROD_FIELDS:
                    getattr(best, fld)[todo] = getattr(sol_t, fld)
            xa = sol_t.positions_mm[:, -1]
            h = surface.gap(xa) + c * lam_a[todo]
            iters[a[todo]] += 1
            nu_new = surface.normal_at(xa)
            fin = (np.abs(h) <= tol_gap * L) & (np.linalg.norm(nu_new - nu[todo], axis=1) <= 1e-12)
            l_t = lam_a[todo]
            lo[todo] = np.where(h < 0, np.maximum(lo[todo], l_t), lo[todo])
            hi[todo] = np.where(h >= 0, np.minimum(hi[todo], l_t), hi[todo])
            # secant through the last two iterates, bisection when it leaves the bracket
            slope = (h - h_p[todo]) / np.where(l_t != lam_p[todo], l_t - lam_p[todo], np.nan)
            slope = np.where(np.isfinite(slope) & (slope > 0), slope, 1.0 / comp)
            new = l_t - h / slope
            out = ~((new > lo[todo]) & (new < hi[todo])) & np.isfinite(hi[todo])
            new = np.where(out, 0.5 * (lo[todo] + hi[todo]), new)
            lam_p[todo], h_p[todo] = l_t, h
            lam_a[todo] = np.where(fin, l_t, new)
            nu[todo] = nu_new
            done[todo] = fin
            if done.all():
                break
        for fld in _ROD_FIELDS:
            getattr(sol, fld)[a] = getattr(best, fld)
        lam[a], x[a] = lam_a, best.positions_mm[:, -1]
        ok[a] = done & best.converged
        if surface.kind != "plane":
            for b in a[~ok[a]]:
                f, sb, okb = _curved_contact_newton(catheter, currents_a, wrenches, s_out, surface, params, int(b),
                                                    -h0[b] / comp * surface.normal_at(x_free[b]), tol_gap)
                if okb:
                    for fld in _ROD_FIELDS:
                        getattr(sol, fld)[b] = getattr(sb, fld)[0]
                    x[b] = sb.positions_mm[0, -1]
                    lam[b] = float(f @ surface.normal_at(x[b]))
                    ok[b] = True
    nu = surface.normal_at(x)
    g = surface.gap(x)
    flag, s_hit, depth = body_penetration(surface, s_out, sol.positions_mm, surface.stiffness_n_per_mm is None,
                                          1e-9 * L)
    tensile = act & (lam < 0)
    ok &= ~tensile
    stable = np.ones(B, bool) if sol.stable is None else sol.stable.astype(bool).copy()
    index = np.where(stable, 0, 1)
    on = np.flatnonzero(act & ok)
    if on.size and (params is None or params.check_stability):
        index[on] = rod_contact_index(catheter, currents_a, wrenches, s_out, surface, params, sol, lam, on)
        stable[on] = index[on] == 0
    state = ContactState(act & ~tensile, np.where(tensile, np.nan, lam), np.zeros((B, 3)), nu, x, g, flag, s_hit,
                         depth, np.abs(lam * (g + c * lam)), tensile, stable, None, index)
    return RodContactResult(sol, state, ok, iters)


def rod_tip_compliance(catheter, currents_a, wrenches, s_out, params, sol, f_n: np.ndarray, idx) -> np.ndarray:
    """C = ∂x_L/∂f (|idx|, 3, 3), mm/N: the tip's compliance under a dead world tip force about the rod
    equilibria ``sol`` (cases ``idx``, tip forces ``f_n`` (|idx|, 3) already in ``sol``), by central
    differences of :func:`..rod.solve_rod` warm-started from each solution. ``nan`` where a perturbed solve
    fails to converge."""
    from dataclasses import replace

    from ..rod import RodParams, solve_rod

    L = catheter.length_mm
    ei = catheter.tube.bending_rigidity_nmm2 if catheter.uniform else float(np.min(catheter.sections().ei_nmm2))
    C = np.full((len(idx), 3, 3), np.nan)
    params = replace(params or RodParams(), check_stability=False)  # the neighbours' own parity is not needed
    E = np.vstack([np.eye(3), -np.eye(3)])
    for k, b in enumerate(idx):
        h = 1e-4 * max(float(np.linalg.norm(f_n[k])), ei / L**2)
        rep = np.full(6, b)
        s6 = solve_rod(catheter, sub_idx(currents_a, rep), _tip_slot(sub_idx(wrenches, rep), 6, L, f_n[k] + h * E),
                       s_out, params, initial=sol.state[b:b + 1])
        if s6.converged.all():
            xt = s6.positions_mm[:, -1]
            C[k] = ((xt[:3] - xt[3:]) / (2 * h)).T
    return C


def constrained_index(dead_index, C, lam, nu, G, c: float, rtol: float = 1e-7) -> np.ndarray:
    """Morse index (B,) of tip-contact equilibria on the contact constraint, from the index of the dead-load
    problem ``dead_index`` (B,) and the tip compliance C = J_p H⁻¹ J_pᵀ (B, 3, 3) under the dead reaction λν.

    The contact force is the conservative λ∇g(x_L); the Hessian of the Lagrangian is H − J_pᵀ B J_p with
    B = λ G (G = ∇²g). Split the joint space into ker J_p and range H⁻¹J_pᵀ: the two are orthogonal for every
    such Hessian, ker J_p lies in the tangent space {νᵀJ_p d = 0}, and on d = H⁻¹J_pᵀ v the form is
    vᵀ(C − CBC)v. So (Sylvester's law of inertia)

        index = (index H − index C) + index of A on {v : νᵀC v = 0}   (rigid),   A = C − C B C,
        index = (index H − index C) + index of A + k C ν νᵀ C           (compliant, k = 1/c),

    exact given index H (docs/physics.md, "Contact stability"). Eigenvalues within ``rtol`` of the largest are
    zero (the axial compliance of an inextensible rod). A non-finite C, or a negative count (index H assumed
    too low), gives −1 (not certified).
    """
    B = C.shape[0]
    out = np.full(B, -1, int)
    for b in range(B):
        Cb = 0.5 * (C[b] + C[b].T)
        if not np.all(np.isfinite(Cb)):
            continue
        A = Cb - lam[b] * Cb @ G[b] @ Cb
        if c > 0:
            w = Cb @ nu[b]
            A = A + np.outer(w, w) / c
        else:
            q, _ = np.linalg.qr(np.column_stack([Cb @ nu[b], np.eye(3)]))
            A = q[:, 1:3].T @ A @ q[:, 1:3]
        neg = lambda M: int((np.linalg.eigvalsh(M) < -rtol * max(np.abs(np.linalg.eigvalsh(Cb)).max(), 1e-300)).sum())  # noqa: E731
        k = int(dead_index[b]) - neg(Cb) + neg(0.5 * (A + A.T))
        out[b] = k if k >= 0 else -1  # negative: the assumed index H is contradicted (not certified)
    return out


def rod_contact_index(catheter, currents_a, wrenches, s_out, surface: Surface, params, sol, lam, idx) -> np.ndarray:
    """Morse index on the constraint of the rod's tip-contact cases ``idx`` (:func:`constrained_index`; stable:
    0; −1: not checked), the dead-load index taken as 0 for an even parity of the shooting determinant and 1
    for an odd one (the fewest eigenvalue crossings from the stable unloaded rod)."""
    x = sol.positions_mm[idx, -1]
    nu = surface.normal_at(x)
    C = rod_tip_compliance(catheter, currents_a, wrenches, s_out, params, sol, lam[idx, None] * nu, idx)
    dead = np.zeros(len(idx), int) if sol.stable is None else np.where(sol.stable[idx], 0, 1)
    return constrained_index(dead, C, lam[idx], nu, surface.hessian(x), surface.compliance_mm_per_n)
