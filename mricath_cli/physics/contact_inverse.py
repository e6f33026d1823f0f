"""Currents for a target tip contact force: the inverse of eq. (8) with tip contact (PRB).

Given a point p on the surface and a normal force F, find the coil currents u for which
the PRB equilibrium with tip contact (:mod:`.contact`) has its tip at p and presses with
λ = F. The tip stays on the surface, so the unknowns (n_coils = 3 currents) meet three
equations: the two tangential components of x_L − p (in the surface's tangent plane at p)
and λ − F. The derivatives follow from the implicit-function theorem on the KKT system:
with z = (θ, λ), dz/du = −(∂F/∂z)⁻¹ ∂F/∂u, where ∂F/∂z is the KKT Jacobian of
:func:`.contact.kkt_residual` and ∂F/∂u is exact by differences because eq. (8) is linear
in the currents (μ ∝ u). While the contact is open the force is extended by
λ̃ = −k_lat g (k_lat = 3EI/L³, the cantilever's lateral stiffness), continuous at contact
onset, with dθ/du from the unconstrained tangent; so a path may start off the surface.
Gauss–Newton (least squares, minimal-norm steps) with a current-step cap and box limits
|u| ≤ u_max.

Reachability: the coil torque (R μ) × B0 is always ⟂ B0, so the currents control two
degrees of freedom; with the tip held on the surface the equilibria form a 2-D family
(tip point on the surface ↔ force). A point p and a force F together are generally not
reachable: the solver then ends at the nearest tip and says so. ``free_tangent`` leaves
one tangential direction of the tip free (a line of lesions at constant force: match F
and the position along the line).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .catheter import Catheter
from .contact import Surface, _solve, kkt_residual, solve_contact
from .equilibrium import SolverOptions
from .loads import pack_loads
from .prb import PRBModel


@dataclass
class ContactForceResult:
    """Currents for target contact forces along P points."""

    currents_a: np.ndarray  # (P, n_coils)
    converged: np.ndarray  # (P,) bool
    normal_force_n: np.ndarray  # (P,) λ at the currents
    tip_mm: np.ndarray  # (P, 3)
    tip_error_mm: np.ndarray  # (P,) |x_L − p| (across ``free_tangent`` only, when given)
    iterations: np.ndarray  # (P,)
    reason: list[str]  # (P,) "" when converged


def tangent_basis(normal: np.ndarray) -> np.ndarray:
    """Two unit vectors (2, 3) spanning the plane ⟂ ``normal``."""
    n = normal / np.linalg.norm(normal)
    a = np.eye(3)[np.argmin(np.abs(n))]
    t1 = np.cross(n, a)
    t1 /= np.linalg.norm(t1)
    return np.stack([t1, np.cross(n, t1)])


def _state(model, catheter, surface, u, theta0, opts):
    loads = pack_loads(catheter, 1, u[None], None, link_lengths_mm=model.lengths_mm)
    r = solve_contact(model, loads, surface, opts, theta0)
    return r, loads


def _sensitivity(model, catheter, surface, u, theta, lam, active, k_lat):
    """d(x_L)/du (3, K) and d(λ or λ̃)/du (K,) at the equilibrium (θ, λ)."""
    K = u.size
    N = 3 * model.n_joints
    loads = lambda v: pack_loads(catheter, 1, v[None], None, link_lengths_mm=model.lengths_mm)  # noqa: E731
    F0, J, x, nu, Jp, _ = kkt_residual(model, loads(u), surface, theta, lam)
    dF = np.stack([kkt_residual(model, loads(u + e), surface, theta, lam, False)[0][0] - F0[0] for e in np.eye(K)], 1)
    if active:
        dz = -_solve(np.repeat(J, K, 0), dF.T)  # (K, N+1)
        dx = Jp[0] @ dz[:, :N].T
        return x[0], dx, dz[:, N]
    dth = -_solve(np.repeat(J[:, :N, :N], K, 0), dF[:N].T)  # (K, N)
    dx = Jp[0] @ dth.T
    return x[0], dx, -k_lat * (nu[0] @ dx)


def currents_for_contact_force(model: PRBModel, catheter: Catheter, surface: Surface, points_mm, force_n,
                               max_current_a: float, u0=None, tol_mm: float = 1e-9, tol_force: float = 1e-9,
                               max_iter: int = 60, max_step_a: float = 0.05, free_tangent=None,
                               options: SolverOptions | None = None) -> ContactForceResult:
    """Currents that press the PRB tip on ``surface`` at each of ``points_mm`` (P, 3) with ``force_n`` (P,).

    The points are followed in order, each from the previous currents and shape (branch
    following). Converged when |x_L − p| ≤ ``tol_mm`` and |λ − F| ≤ ``tol_force``·F with the
    contact active and no body contact; otherwise the point is reported with the reason.
    ``free_tangent`` (3,): the tip's position along this direction (projected on the surface's
    tangent plane) is left free, so the tip error is measured across it only.
    """
    opts = options or SolverOptions()
    m = model.broadcast(1)
    pts = np.atleast_2d(np.asarray(points_mm, float))
    P = pts.shape[0]
    F = np.broadcast_to(np.asarray(force_n, float), (P,))
    Kc = catheter.n_coils
    L = float(m.total_length_mm[0])
    ei = catheter.tube.bending_rigidity_nmm2 if catheter.uniform else float(np.min(catheter.sections().ei_nmm2))
    k_lat = 3 * ei / L**3
    u = np.zeros(Kc) if u0 is None else np.asarray(u0, float).copy()
    theta = None
    out_u, conv, lam_out, tips, errs, its, why = (np.zeros((P, Kc)), np.zeros(P, bool), np.zeros(P), np.zeros((P, 3)),
                                                 np.zeros(P), np.zeros(P, int), [])
    pos_err = np.nan
    for i in range(P):
        p = pts[i]
        nu_p = surface.normal_at(p)
        T = tangent_basis(nu_p)
        if free_tangent is not None:
            f = np.asarray(free_tangent, float) - (np.asarray(free_tangent, float) @ nu_p) * nu_p
            T = np.cross(nu_p, f / np.linalg.norm(f))[None]
        reason = "did not converge"
        stalled = False
        for it in range(max_iter + 1):
            r, _ = _state(m, catheter, surface, u, theta, opts)
            c = r.contact
            theta = r.equilibrium.theta
            active = bool(c.active[0])
            lam = float(c.normal_force_n[0]) if active else -k_lat * float(c.gap_mm[0])
            x = c.contact_point_mm[0]
            e = np.concatenate([T @ (x - p), [(lam - F[i]) * L / F[i]]])
            ok = r.equilibrium.converged[0] and not c.body_contact[0]
            pos_err = np.linalg.norm(T @ (x - p)) + abs(nu_p @ (x - p))
            if active and ok and pos_err <= tol_mm and abs(lam - F[i]) <= tol_force * F[i]:
                reason = ""
                break
            if not r.equilibrium.converged[0]:
                reason = "equilibrium did not converge"
                break
            if it == max_iter or stalled:
                reason = (f"not reachable: the nearest equilibrium presses with {lam:.6g} N at "
                          f"{pos_err:.4g} mm from the point (the coil torque is ⟂ B0: two controllable degrees of freedom)")
                break
            x0, dx, dl = _sensitivity(m, catheter, surface, u, theta, np.array([lam if active else 0.0]), active, k_lat)
            A = np.concatenate([T @ dx, (dl * L / F[i])[None]], 0)
            du = -np.linalg.lstsq(A, e, rcond=None)[0]
            du *= min(1.0, max_step_a / max(np.abs(du).max(), 1e-300))
            u_new = np.clip(u + du, -max_current_a, max_current_a)
            stalled = np.abs(u_new - u).max() <= 1e-13
            u = u_new
        if c.body_contact[0]:
            reason = f"body contact at s = {c.body_contact_s_mm[0]:.3f} mm (only tip contact is modelled)"
        out_u[i], conv[i], lam_out[i], tips[i], errs[i], its[i] = u, reason == "", lam, x, pos_err, it
        why.append(reason)
    return ContactForceResult(out_u, conv, lam_out, tips, errs, its, why)
