"""Coulomb friction at the tip contact: stick and slip (eq. 8 with a frictional tip constraint, PRB).

The tip was in contact at the anchor x₀ on the surface (the contact point of the previous
state). Under the new loads it either **sticks** — the tip stays at x₀, held by the reaction
f (3-D) — or **slips** along the surface. With ν the normal at the tip, λ = f·ν the normal
force and f_t = f − λν the tangential (friction) force, Coulomb's law is

    stick:  x_L = x₀,          λ ≥ 0,  |f_t| ≤ μ λ;
    slip:   g(x_L) = 0,        f = λ (ν − μ ŝ),  ŝ = d_t/|d_t|,  d_t = P_t (x_L − x₀),  λ ≥ 0,

(P_t = I − ννᵀ), the friction force opposing the slip. Stick is the KKT system of eq. (8)
with the three constraints x_L = x₀ and the multiplier f:

    Kθ − Q(θ) − J_pᵀ f = 0,    x_L − x₀ = 0,     Jacobian [[∂r/∂θ, −J_pᵀ], [J_p, 0]],

the tip force a dead load in ∂r/∂θ (exact: the reaction is a vector unknown). Slip is the
system of :mod:`.contact` with the force λ(ν − μŝ): Jacobian
[[∂r/∂θ − J_pᵀ ∂f/∂x J_p, −J_pᵀ(ν − μŝ)], [νᵀJ_p, 0]] with
∂f/∂x = λ(∇²g − μ (I − ŝŝᵀ) P_t/|d_t|) (exact on a plane; on a sphere the variation of P_t is
left out, which only slows Newton's method). If neither holds with λ ≥ 0 the tip leaves the
surface (open). Friction makes the problem path dependent: the anchor carries the history.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._threads import single_threaded
from .contact import Surface, _first, _rod_newton, _rod_tips, _solve, _tip_kinematics, _with_tip_force, solve_contact
from .contact_inverse import tangent_basis
from .equilibrium import SolverOptions, evaluate
from .loads import PackedLoads
from .prb import PRBModel


@dataclass
class FrictionResult:
    """One case of tip contact with Coulomb friction."""

    state: str  # "stick", "slip" or "open"
    theta: np.ndarray  # (n, 3)
    converged: bool
    normal_force_n: float  # λ
    tangential_force_n: np.ndarray  # (3,) friction force on the tip
    contact_point_mm: np.ndarray  # (3,) the tip
    ratio: float  # |f_t| / λ (nan when open)


def _stick_residual(model, loads, theta, f, x0):
    L = model.total_length_mm.reshape(-1)
    x, Jp = _tip_kinematics(model, theta, L)
    ev = evaluate(model.lengths_mm, model.stiffness_nmm_per_rad, theta, _with_tip_force(loads, L, f[None]))
    N = theta.size
    F = np.concatenate([ev.residual[0], x[0] - x0])
    J = np.zeros((N + 3, N + 3))
    J[:N, :N] = ev.jacobian[0]
    J[:N, N:] = -Jp[0].T
    J[N:, :N] = Jp[0]
    return F, J, x[0]


def _slip_force(surface, x, x0, lam, mu, s_hint):
    """f = λ(ν − μŝ), ∂f/∂x (3, 3) and ŝ at the tip x."""
    nu = surface.normal_at(x)
    Pt = np.eye(3) - np.outer(nu, nu)
    d = Pt @ (x - x0)
    nd = np.linalg.norm(d)
    s = d / nd if nd > 1e-12 else s_hint
    dfdx = lam * surface.hessian(x)
    if nd > 1e-12:
        dfdx = dfdx - lam * mu * (np.eye(3) - np.outer(s, s)) @ Pt / nd
    return lam * (nu - mu * s), dfdx, s, nu


def _slip_residual(model, loads, surface, theta, lam, x0, mu, s_hint):
    L = model.total_length_mm.reshape(-1)
    x, Jp = _tip_kinematics(model, theta, L)
    f, dfdx, s, nu = _slip_force(surface, x[0], x0, lam, mu, s_hint)
    ev = evaluate(model.lengths_mm, model.stiffness_nmm_per_rad, theta, _with_tip_force(loads, L, f[None]))
    N = theta.size
    F = np.concatenate([ev.residual[0], [surface.gap(x[0])]])
    J = np.zeros((N + 1, N + 1))
    J[:N, :N] = ev.jacobian[0] - Jp[0].T @ dfdx @ Jp[0]
    J[:N, N] = -Jp[0].T @ (nu - mu * s)
    J[N, :N] = nu @ Jp[0]
    return F, J, x[0], f, s


def _newton(resid, z, n_theta, opts: SolverOptions, L: float):
    """Newton with backtracking on ‖F‖ for z = (θ, multipliers); returns z, converged."""
    F, J = resid(z)[:2]
    for _ in range(opts.max_iter):
        if np.abs(F[:n_theta]).max() <= opts.tol_residual_nmm * max(1.0, np.abs(J[:n_theta, :n_theta]).max() * 1e-3) \
                and np.abs(F[n_theta:]).max() <= 1e-11 * L:
            return z, True
        d = -_solve(J[None], F[None])[0]
        a = min(1.0, opts.max_step_rad / max(np.abs(d[:n_theta]).max(), 1e-300))
        m0 = np.linalg.norm(F)
        for _ls in range(30):
            Ft, Jt = resid(z + a * d)[:2]
            if np.linalg.norm(Ft) <= (1 - 1e-4 * a) * m0 or a < 1e-10:
                break
            a *= 0.5
        z, F, J = z + a * d, Ft, Jt
    return z, False


@single_threaded
def solve_friction(model: PRBModel, loads: PackedLoads, surface: Surface, mu: float, anchor_mm,
                   theta_anchor: np.ndarray | None = None, options: SolverOptions | None = None) -> FrictionResult:
    """Eq. (8) with a tip that touched ``surface`` at ``anchor_mm`` and Coulomb friction ``mu``, one case.

    ``anchor_mm``: the previous tip (centreline) in contact, gap 0 (with a tube radius it lies r off the
    surface itself; the contact point on the surface is ``surface.touch_point``).

    ``theta_anchor`` (n, 3): the configuration in which the tip touched at the anchor (the previous
    state; it starts the stick solve, which then follows that branch; default: the frictionless
    solution). Stick is tried first; if its reaction leaves the cone
    |f_t| ≤ μλ, slip is solved (from the frictionless solution, which slipped the whole way);
    if the normal force would be negative the tip is open (the unconstrained solution).
    """
    opts = options or SolverOptions()
    m = model.broadcast(1)
    N = 3 * m.n_joints
    L = float(m.total_length_mm[0])
    x0 = np.asarray(anchor_mm, float)
    if abs(float(surface.gap(x0))) > 1e-9 * L:
        raise ValueError(f"the anchor must lie on the surface (gap {float(surface.gap(x0)):.3g} mm)")
    free = solve_contact(m, loads, surface, opts)
    th0 = free.equilibrium.theta[0].reshape(-1)
    lam0 = float(np.nan_to_num(free.contact.normal_force_n[0]))
    nu0 = surface.normal_at(x0)
    # --- stick ----------------------------------------------------------------------
    th_s = th0 if theta_anchor is None else np.asarray(theta_anchor, float).reshape(-1)
    z, ok = _newton(lambda z: _stick_residual(m, loads, z[:N].reshape(1, -1, 3), z[N:], x0), np.concatenate(
        [th_s, lam0 * nu0]), N, opts, L)
    if ok:
        f = z[N:]
        lam = float(f @ nu0)
        ft = f - lam * nu0
        if lam >= 0 and np.linalg.norm(ft) <= mu * lam * (1 + 1e-12):
            return FrictionResult("stick", z[:N].reshape(-1, 3), True, lam, ft, x0.copy(), float(np.linalg.norm(ft) / lam))
        s_hint = -ft / max(np.linalg.norm(ft), 1e-300)
    else:
        s_hint = np.zeros(3)
    # --- slip -----------------------------------------------------------------------
    if free.contact.active[0]:
        res = lambda z: _slip_residual(m, loads, surface, z[:N].reshape(1, -1, 3), z[N], x0, mu, s_hint)  # noqa: E731
        z, ok = _newton(res, np.concatenate([th0, [lam0]]), N, opts, L)
        if ok and z[N] >= 0:
            _, _, x, f, _ = res(z)
            nu = surface.normal_at(x)
            ft = f - (f @ nu) * nu
            return FrictionResult("slip", z[:N].reshape(-1, 3), True, float(z[N]), ft, x, float(np.linalg.norm(ft) / z[N]))
        if not ok:
            return FrictionResult("slip", z[:N].reshape(-1, 3), False, float(z[N]), np.full(3, np.nan), np.full(3, np.nan),
                                  float("nan"))
    # --- open -----------------------------------------------------------------------
    x = free.contact.contact_point_mm[0]
    return FrictionResult("open", free.equilibrium.theta[0], bool(free.equilibrium.converged[0]) and not
                          free.contact.active[0], 0.0, np.zeros(3), x, float("nan"))


# ---------------------------------------------------------------------------------------
# the rod: the same stick / slip / open logic with the tip reaction f the unknown
# ---------------------------------------------------------------------------------------
@dataclass
class RodFrictionResult:
    """One rod case of tip contact with Coulomb friction (the fields of :class:`FrictionResult`, the rod's shape)."""

    state: str  # "stick", "slip" or "open"
    rod: object  # physics.rod.RodSolution of the one case
    converged: bool
    normal_force_n: float
    tangential_force_n: np.ndarray  # (3,)
    contact_point_mm: np.ndarray  # (3,)
    ratio: float
    reaction_n: np.ndarray  # (3,) the full tip reaction f = λν + f_t


@single_threaded
def solve_rod_friction(catheter, currents_a, wrenches, surface: Surface, mu: float, anchor_mm, s_out_mm,
                       params=None, reaction_guess_n=None, tol_mm: float | None = None, max_iter: int = 30
                       ) -> RodFrictionResult:
    """The Cosserat rod with a tip that touched ``surface`` at ``anchor_mm`` and Coulomb friction ``mu``, one case.

    The logic of :func:`solve_friction` with the rod (:func:`.rod.solve_rod`, a black box) and
    the tip reaction f (3-D, a dead world tip load) as the unknown of Newton's method (its
    Jacobian by differences of the rod):

    - stick: x_L(f) = x₀, accepted when λ = f·ν ≥ 0 and |f_t| ≤ μλ;
    - slip (the stick reaction left the cone): g(x_L) = 0 and f_t = −μλ ŝ, ŝ the unit slip
      P_t(x_L − x₀) (the force rows scaled to mm by the cantilever's compliance L³/3EI),
      started from λ₀(ν − μ ŝ₀) with λ₀ the frictionless force and ŝ₀ opposite the stick's f_t;
    - open: neither holds with λ ≥ 0 and the frictionless tip is off the surface.

    ``currents_a`` (1, K), ``wrenches`` (batch 1) or None; ``reaction_guess_n`` (3,) starts the
    stick solve (e.g. the previous case's reaction; default the frictionless λ₀ν). Rigid surfaces only.
    """
    from .contact import solve_rod_contact

    if surface.stiffness_n_per_mm is not None:
        raise ValueError("friction is modelled on a rigid surface only")
    s_out = np.asarray(s_out_mm, float)
    L = catheter.length_mm
    tol = 1e-9 * L if tol_mm is None else tol_mm
    x0 = np.asarray(anchor_mm, float)
    if abs(float(surface.gap(x0))) > 1e-9 * L:
        raise ValueError(f"the anchor must lie on the surface (gap {float(surface.gap(x0)):.3g} mm)")
    ei = catheter.tube.bending_rigidity_nmm2 if catheter.uniform else float(np.min(catheter.sections().ei_nmm2))
    comp = L**3 / (3 * ei)
    free = solve_rod_contact(catheter, currents_a, wrenches, s_out, surface, params)
    lam0 = float(np.nan_to_num(free.contact.normal_force_n[0]))
    nu0 = surface.normal_at(x0)
    scale = max(lam0, 1e-3 * float(np.linalg.norm(free.rod.base_wrench[0, :3])), 1e-12)
    tips = _rod_tips(catheter, currents_a, wrenches, s_out, params)

    def result(state, sol, ok, f, x):
        nu = surface.normal_at(x)
        lam = float(f @ nu)
        ft = f - lam * nu
        return RodFrictionResult(state, sol, ok, lam, ft, x, float(np.linalg.norm(ft) / lam) if lam > 0 else np.nan, f)

    # --- stick ----------------------------------------------------------------------
    f0 = lam0 * nu0 if reaction_guess_n is None else np.asarray(reaction_guess_n, float)
    h = np.full(3, 1e-6 * max(np.linalg.norm(f0), scale))
    f, sol, ok = _rod_newton(tips, f0, lambda f: f, lambda x, f: x - x0, h, tol, max_iter,
                             np.full(3, 2.0 * max(np.linalg.norm(f0), scale)))
    s_hint = np.zeros(3)
    if ok:
        lam = float(f @ nu0)
        ft = f - lam * nu0
        if lam >= 0 and np.linalg.norm(ft) <= mu * lam * (1 + 1e-12):
            return result("stick", sol, True, f, x0.copy())
        s_hint = -ft / max(np.linalg.norm(ft), 1e-300)

    # --- slip -----------------------------------------------------------------------
    # unknowns (λ, φ): f = λ(ν − μ ŝ(φ)), ŝ = cos φ t₁ + sin φ t₂ in the tangent plane at the tip (ν of the
    # previous iterate's tip: exact on a plane); equations g(x_L) = 0 and ŝ(φ)⊥ · d_t = 0 (the slip is along ŝ)
    frame = {"nu": nu0, "T": tangent_basis(nu0)}

    def s_of(phi):
        return np.cos(phi) * frame["T"][0] + np.sin(phi) * frame["T"][1]

    def slip_force(z):
        return z[0] * (frame["nu"] - mu * s_of(z[1]))

    def slip_resid(x, z):
        t1, t2 = frame["T"]
        d = x - x0
        return np.array([surface.gap(x), (np.cos(z[1]) * t2 - np.sin(z[1]) * t1) @ d])

    if free.contact.active[0]:
        T0 = frame["T"]
        phi0 = float(np.arctan2(s_hint @ T0[1], s_hint @ T0[0]))
        z, sol, ok = np.array([lam0, phi0]), None, False
        for _ in range(8):  # ν re-evaluated at the tip (a sphere) until it stops moving
            z, sol, ok = _rod_newton(tips, z, slip_force, slip_resid, np.array([1e-6 * scale, 1e-6]), tol, max_iter,
                                     np.array([np.inf, 0.5]))
            if not ok:
                break
            nu = surface.normal_at(sol.positions_mm[0, -1])
            if np.linalg.norm(nu - frame["nu"]) <= 1e-12:
                break
            frame["nu"], frame["T"] = nu, tangent_basis(nu)
            ok = False
        if ok:
            x = sol.positions_mm[0, -1]
            if z[0] >= 0 and s_of(z[1]) @ (x - x0) > 0:
                return result("slip", sol, True, slip_force(z), x)
        else:
            nan = np.full(3, np.nan)
            return RodFrictionResult("slip", _first(free.rod), False, np.nan, nan, nan, np.nan, nan)
    # --- open -----------------------------------------------------------------------
    ok = bool(free.converged[0]) and not free.contact.active[0]
    return RodFrictionResult("open", _first(free.rod), ok, 0.0, np.zeros(3), free.contact.contact_point_mm[0], np.nan,
                             np.zeros(3))
