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

Reachability: the coil torque (R μ) × B0 is always ⟂ B0, so each coil set controls at most two
degrees of freedom; with one set and the tip held on the surface the equilibria form a 2-D family
(tip point on the surface ↔ force), and a point p with a force F is generally not reached: the
solver then ends at the nearest tip and says so, with the number of matched conditions the
currents control there (the rank of their derivative). No certificate of unreachability is claimed. ``free_tangent`` leaves
one tangential direction of the tip free (a line of lesions at constant force: match F
and the position along the line).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..catheter import Catheter
from ._surface import tangent_basis
from .contact import Surface, _solve, kkt_residual, solve_contact
from ..prb.equilibrium import SolverOptions
from ..loads import pack_loads
from ..prb.kinematics import PRBModel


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
    stable: np.ndarray | None = None  # (P,) the state passed the stability check (PRB: reduced Hessian > 0; rod: parity)
    min_eig: np.ndarray | None = None  # (P,) PRB: smallest eigenvalue of the reduced Hessian, N·mm/rad
    restarts: np.ndarray | None = None  # (P,) restarts tried


def matched_tangents(nu_p: np.ndarray, free_tangent=None) -> np.ndarray:
    """Rows (2 or 1, 3) of the tangential tip error matched at a point of normal ``nu_p``: the whole
    tangent plane, or only the direction across ``free_tangent`` (projected on the plane)."""
    if free_tangent is None:
        return tangent_basis(nu_p)
    f = np.asarray(free_tangent, float) - (np.asarray(free_tangent, float) @ nu_p) * nu_p
    return np.cross(nu_p, f / np.linalg.norm(f))[None]


def tip_error_mm(surface: Surface, T: np.ndarray, x: np.ndarray, p: np.ndarray, lam: float) -> float:
    """Distance of the tip ``x`` from the target ``p`` across the matched tangents ``T``, plus its violation
    of the contact condition g(x) + cλ = 0 (a compliant surface is indented by λ/k; rigid: the gap)."""
    return float(np.linalg.norm(T @ (x - p)) + abs(float(surface.gap(x)) + surface.compliance_mm_per_n * lam))


def gauss_newton_step(A: np.ndarray, e: np.ndarray, u: np.ndarray, max_step_a: float, max_current_a: float,
                      rcond: float | None = None):
    """One Gauss–Newton step on the currents for the residual ``e`` with Jacobian ``A`` = de/du: the
    minimal-norm least-squares step (singular values below ``rcond`` × the largest dropped), capped at
    ``max_step_a`` per current, clipped to ±``max_current_a``. Returns (new currents, stalled: the clipped
    step is nil)."""
    du = -np.linalg.lstsq(A, e, rcond=rcond)[0]
    du *= min(1.0, max_step_a / max(np.abs(du).max(), 1e-300))
    u_new = np.clip(u + du, -max_current_a, max_current_a)
    return u_new, bool(np.abs(u_new - u).max() <= 1e-13)


def _state(model, catheter, surface, u, theta0, opts):
    loads = pack_loads(catheter, 1, u[None], None, link_lengths_mm=model.lengths_mm)
    r = solve_contact(model, loads, surface, opts, theta0)
    return r, loads


def contact_sensitivity(model, catheter, surface, u, theta, lam, active, k_lat):
    """The tip x_L, d(x_L)/du (3, K) and d(λ or λ̃)/du (K,) at the contact equilibrium (θ, λ): the implicit derivative
    of the KKT system, −(∂F/∂(θ, λ))⁻¹ ∂F/∂u, with ∂F/∂u exact by differences because F is affine in the currents
    (eq. 8's coil moments). ``active`` False (open): dx/du of the free equilibrium, and λ̃' = −k_lat ν·dx/du, the
    force a stiffness ``k_lat`` along the normal ν would add (the extension that steers an open tip back)."""
    K = u.size
    N = 3 * model.n_joints
    loads = lambda v: pack_loads(catheter, 1, v[None], None, link_lengths_mm=model.lengths_mm)  # noqa: E731
    F0, J, x, nu, Jp, _ = kkt_residual(model, loads(u), surface, theta, lam)
    dF = np.stack([kkt_residual(model, loads(u + e), surface, theta, lam, False, (x, Jp))[0][0] - F0[0]
                   for e in np.eye(K)], 1)  # the same θ: its tip kinematics reused
    if active:
        dz = -_solve(np.repeat(J, K, 0), dF.T)  # (K, N+1)
        dx = Jp[0] @ dz[:, :N].T
        return x[0], dx, dz[:, N]
    dth = -_solve(np.repeat(J[:, :N, :N], K, 0), dF[:N].T)  # (K, N)
    dx = Jp[0] @ dth.T
    return x[0], dx, -k_lat * (nu[0] @ dx)


@dataclass
class _ContactPoint:
    """The outcome of Gauss–Newton on the currents for one contact target (:func:`_contact_point`)."""

    u: np.ndarray
    theta: np.ndarray | None
    lam: float
    x: np.ndarray
    pos_err: float
    it: int
    reason: str
    stable: bool
    min_eig: float
    rank: int
    n_cond: int

    @property
    def reached(self) -> bool:
        return self.reason == ""


def _contact_point(m, catheter, surface, p, F, T, u, theta, opts, max_iter, max_step_a, max_current_a, tol_mm,
                   tol_force, k_lat, L) -> _ContactPoint:
    """Gauss–Newton on the currents from ``u`` (shape ``theta``) for the tip at ``p`` pressing with ``F``."""
    reason, stalled, rank = "did not converge", False, 0
    for it in range(max_iter + 1):
        r, _ = _state(m, catheter, surface, u, theta, opts)
        c = r.contact
        theta = r.equilibrium.theta
        active = bool(c.active[0])
        lam = float(c.normal_force_n[0]) if active else -k_lat * float(c.gap_mm[0])
        x = c.contact_point_mm[0]
        e = np.concatenate([T @ (x - p), [(lam - F) * L / F]])
        ok = r.equilibrium.converged[0] and not c.body_contact[0]
        pos_err = tip_error_mm(surface, T, x, p, lam if active else 0.0)
        if active and ok and pos_err <= tol_mm and abs(lam - F) <= tol_force * F:
            reason = ""
            break
        if not r.equilibrium.converged[0]:
            reason = "equilibrium did not converge"
            break
        if it == max_iter or stalled:
            reason = (f"not reached: the nearest equilibrium found presses with {lam:.6g} N at {pos_err:.4g} mm from the "
                      f"point; the currents control {rank} of the {e.size} matched conditions there (rank of their "
                      f"derivative; each coil set's torque is ⟂ B0: at most 2 per set)")
            break
        x0, dx, dl = contact_sensitivity(m, catheter, surface, u, theta, np.array([lam if active else 0.0]), active, k_lat)
        A = np.concatenate([T @ dx, (dl * L / F)[None]], 0)
        sv = np.linalg.svd(A, compute_uv=False)
        rank = int(np.sum(sv > 1e-6 * max(sv[0], 1e-300)))
        u, stalled = gauss_newton_step(A, e, u, max_step_a, max_current_a)
    if c.body_contact[0]:
        reason = f"body contact at s = {c.body_contact_s_mm[0]:.3f} mm (only tip contact is modelled)"
    eig = float(r.reduced_min_eig[0])
    stable = bool(np.isfinite(eig) and eig > 0)
    return _ContactPoint(u, theta, lam, x, pos_err, it, reason, stable, eig, rank, T.shape[0] + 1)


def currents_for_contact_force(model: PRBModel, catheter: Catheter, surface: Surface, points_mm, force_n,
                               max_current_a: float, u0=None, tol_mm: float = 1e-9, tol_force: float = 1e-9,
                               max_iter: int = 60, max_step_a: float = 0.05, free_tangent=None,
                               options: SolverOptions | None = None, restarts: int = 8,
                               seed: int = 0) -> ContactForceResult:
    """Currents that press the PRB tip on ``surface`` at each of ``points_mm`` (P, 3) with ``force_n`` (P,).

    The points are targets for the tip's centreline (with a tube radius, a point p on the surface
    itself is ``surface.centre_point(p)``).

    The points are followed in order, each from the previous currents and shape (branch
    following). Converged when |x_L − p| ≤ ``tol_mm`` and |λ − F| ≤ ``tol_force``·F with the
    contact active and no body contact; otherwise the point is reported with the reason.
    A point is accepted only in a *stable* state (the reduced Hessian of the KKT system positive
    definite, :func:`.contact.reduced_min_eig`). A point not reached, or reached only in an unstable
    state, is restarted from zero currents and ``restarts`` scrambled Sobol' currents in the box (each
    from the straight shape); the first stable solution is kept, else the best, flagged (``stable``).
    ``free_tangent`` (3,): the tip's position along this direction (projected on the surface's
    tangent plane) is left free, so the tip error is measured across it only.
    """
    from ..inverse import sobol_currents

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
    out = ContactForceResult(np.zeros((P, Kc)), np.zeros(P, bool), np.zeros(P), np.zeros((P, 3)), np.zeros(P),
                             np.zeros(P, int), [])
    out.stable, out.min_eig, out.restarts = np.zeros(P, bool), np.full(P, np.nan), np.zeros(P, int)
    for i in range(P):
        T = matched_tangents(surface.normal_at(pts[i]), free_tangent)
        solve = lambda v, th: _contact_point(m, catheter, surface, pts[i], F[i], T, v, th, opts, max_iter,  # noqa: E731
                                             max_step_a, max_current_a, tol_mm, tol_force, k_lat, L)
        best = solve(u, theta)
        if not (best.reached and best.stable):
            starts = [np.zeros(Kc)] + list(sobol_currents(Kc, max_current_a, restarts, seed + i))
            for k, v in enumerate(starts):
                out.restarts[i] = k + 1
                o = solve(v, None)
                if (o.reached, o.reached and o.stable, -o.pos_err) > (best.reached, best.reached and best.stable, -best.pos_err):
                    best = o
                if best.reached and best.stable:
                    break
        reason = best.reason
        if best.reached and not best.stable:
            reason = (f"unstable: the force and point are met only in an unstable state (reduced Hessian's smallest "
                      f"eigenvalue {best.min_eig:.3g} N·mm/rad ≤ 0) after {out.restarts[i] + 1} start(s); not reached")
        elif reason and out.restarts[i]:
            reason = f"{reason} (best of {out.restarts[i] + 1} starts)"
        out.currents_a[i], out.converged[i], out.normal_force_n[i], out.tip_mm[i] = best.u, reason == "", best.lam, best.x
        out.tip_error_mm[i], out.iterations[i] = best.pos_err, best.it
        out.stable[i], out.min_eig[i] = best.stable, best.min_eig
        out.reason.append(reason)
        if best.reached:
            u, theta = best.u, best.theta
    return out


# ---------------------------------------------------------------------------------------
# the rod: the target force as a known tip load of the shooting problem
# ---------------------------------------------------------------------------------------
def _rod_tips(catheter: Catheter, U: np.ndarray, tip_force_n: np.ndarray, params):
    """Tip positions (B, 3) and convergence (B,) of the rod under currents U (B, K) and a world tip force (3,)."""
    from .contact import _tip_slot
    from ..rod import solve_rod

    B = U.shape[0]
    L = catheter.length_mm
    sol = solve_rod(catheter, U, _tip_slot(None, B, L, np.repeat(tip_force_n[None], B, 0)), np.array([0.0, L]), params)
    return sol.positions_mm[:, -1], sol.converged


_FD_RCOND = 1e-4
"""Relative singular-value cut of the rod's difference Jacobian. The coil torque is ⟂ B0, so with the
tip force fixed the tip moves in a 2-D family: de/du has rank 2, and its third singular value is the
difference step's second-order term (≈ 2e-6 of the largest at 1e-6 A on the prototype), not a direction."""


def rod_currents_for_contact_force(catheter: Catheter, surface: Surface, points_mm, force_n, max_current_a: float,
                                   params=None, u_guess=None, tol_mm: float = 1e-8, tol_force: float = 1e-9,
                                   max_iter: int = 30, max_step_a: float = 0.05, fd_step_a: float = 1e-6,
                                   free_tangent=None, n_body_samples: int = 41, restarts: int = 2,
                                   seed: int = 0) -> ContactForceResult:
    """Currents that press the Cosserat rod's tip on ``surface`` at ``points_mm`` (P, 3) with ``force_n`` (P,).

    At the target the contact force is known, λ ν = F ν(x_L), so the contact problem needs no
    multiplier: the rod (:func:`..rod.solve_rod`, a black box) is loaded by the dead tip force
    F ν and the currents u are sought for which its tip lies on the surface at p,

        e(u) = [T (x_L(u) − p),  g(x_L(u)) + c F] = 0,

    (T the tangent rows of :func:`matched_tangents`; c = 1/k the compliance, so a compliant
    surface is indented by F/k). Gauss–Newton on u with de/du by forward differences of the rod
    (the K + 1 solves in one batch), with ν fixed at ν(p) (exact when the whole point is matched);
    on a curved surface with ``free_tangent`` the tip ends off p, so once converged ν is
    re-evaluated at the tip and the solve repeated until it stops moving. At the
    end the currents are replayed through the rod's contact solver
    (:func:`.contact.solve_rod_contact`), which must find the contact active with λ = F
    (within ``tol_force`` · F) and no body contact; λ, the tip and the reasons come from
    that replay. ``tol_mm`` should stay above the rod's own resolution of the tip (≈ 1e-9 mm
    at its default tolerance). ``u_guess`` (P, K): starting currents per point (e.g. a PRB inverse); the
    points are followed in order, each from the previous point's currents shifted by the
    guess's increment (a predictor). A point not reached, or reached only in an unstable state (odd
    Morse-index parity of the rod), is restarted from zero currents and ``restarts`` − 1 Sobol' currents;
    the first stable solution is kept, else the best, flagged.
    """

    pts = np.atleast_2d(np.asarray(points_mm, float))
    P = pts.shape[0]
    F = np.broadcast_to(np.asarray(force_n, float), (P,))
    K = catheter.n_coils
    L = catheter.length_mm
    guess = np.zeros((P, K)) if u_guess is None else np.asarray(u_guess, float).reshape(P, K)
    s_body = np.linspace(0.0, L, n_body_samples)
    ei = catheter.tube.bending_rigidity_nmm2 if catheter.uniform else float(np.min(catheter.sections().ei_nmm2))
    comp = L**3 / (3 * ei)
    out = ContactForceResult(np.zeros((P, K)), np.zeros(P, bool), np.zeros(P), np.zeros((P, 3)), np.zeros(P),
                             np.zeros(P, int), [], np.ones(P, bool), np.full(P, np.nan), np.zeros(P, int))
    u = np.clip(guess[0], -max_current_a, max_current_a)
    for i in range(P):
        if i:
            u = np.clip(u + guess[i] - guess[i - 1], -max_current_a, max_current_a)
        T = matched_tangents(surface.normal_at(pts[i]), free_tangent)
        solve = lambda v: _rod_point(catheter, surface, pts[i], F[i], T, v, params, max_iter, max_step_a,  # noqa: E731
                                     max_current_a, tol_mm, tol_force, fd_step_a, comp, s_body)
        best = solve(u)
        if best[1]:  # not reached (or only unstably): restart from zero currents and Sobol' currents
            from ..inverse import sobol_currents

            starts = [np.zeros(K)] + list(sobol_currents(K, max_current_a, max(restarts - 1, 0), seed + i))
            for k, v in enumerate(starts[:restarts]):
                out.restarts[i] = k + 1
                o = solve(v)
                if not o[1] or (o[1].startswith("unstable") and not best[1].startswith("unstable")) or (
                        bool(o[1]) == bool(best[1]) and o[4] < best[4]):
                    best = o
                if not best[1]:
                    break
        u_i, reason, lam, x, err, it, stable = best
        if reason and out.restarts[i]:
            reason = f"{reason} (best of {out.restarts[i] + 1} starts)"
        out.currents_a[i], out.converged[i], out.normal_force_n[i], out.tip_mm[i] = u_i, reason == "", lam, x
        out.tip_error_mm[i], out.iterations[i], out.stable[i] = err, it, stable
        out.reason.append(reason)
        if reason == "":
            u = u_i
    return out


def _rod_point(catheter, surface, p, F, T, u, params, max_iter, max_step_a, max_current_a, tol_mm, tol_force,
               fd_step_a, comp, s_body):
    """Gauss–Newton on the currents for one rod contact target from ``u``, then the replay through the rod's
    contact solve. Returns (currents, reason ('' when reached, stable), λ, tip, tip error, iterations, stable)."""
    from .contact import solve_rod_contact

    K = catheter.n_coils
    c = surface.compliance_mm_per_n
    nu = surface.normal_at(p)
    reason = "did not converge"
    U = None
    for it in range(max_iter + 1):
        U = np.concatenate([u[None], u[None] + fd_step_a * np.eye(K)])
        x, conv = _rod_tips(catheter, U, F * nu, params)
        if not conv[0]:
            reason = "the rod did not converge"
            break
        e = np.concatenate([(x - p) @ T.T, (surface.gap(x) + c * F)[:, None]], axis=1)  # (K+1, m)
        if np.abs(e[0]).max() <= tol_mm:
            nu_new = surface.normal_at(x[0])
            # done when the normal's change would move the tip by less than tol_mm (the cantilever's compliance)
            if comp * F * np.linalg.norm(nu_new - nu) <= tol_mm:
                reason = ""
                break
            if it == max_iter:
                reason = "the tip's normal did not settle (a curved surface along the free tangent)"
                break
            nu = nu_new  # a curved surface, the tip off p along the free tangent: solve again with its normal
            continue
        if it == max_iter:
            reason = f"not reached: the nearest rod tip found is {np.linalg.norm(e[0]):.4g} mm from the target"
            break
        u, stalled = gauss_newton_step(((e[1:] - e[0]) / fd_step_a).T, e[0], u, max_step_a, max_current_a,
                                       _FD_RCOND)
        if stalled:
            reason = (f"not reached within ±{max_current_a:g} A (no further progress, a local minimum): the nearest "
                      f"rod tip found is {np.linalg.norm(e[0]):.4g} mm from the target")
            break
    r = solve_rod_contact(catheter, u[None], None, s_body, surface, params, lam_guess_n=np.array([F]))
    st = r.contact
    lam = float(np.nan_to_num(st.normal_force_n[0]))
    x = st.contact_point_mm[0]
    if reason == "":
        if not (r.converged[0] and st.active[0]):
            reason = "the rod's contact solve at these currents did not find the tip pressing on the surface"
        elif st.body_contact[0]:
            reason = f"body contact at s = {st.body_contact_s_mm[0]:.3f} mm (only tip contact is modelled)"
        elif abs(lam - F) > tol_force * F:
            reason = f"the rod's contact solve presses with {lam:.6g} N, not {F:.6g} N"
    stable = bool(r.rod.stable[0]) if r.rod.stable is not None else True
    if reason == "" and not stable:
        reason = ("unstable: the rod's contact state at these currents has odd Morse-index parity (an unstable "
                  "equilibrium); not reached")
    return u, reason, lam, x, tip_error_mm(surface, T, x, p, lam), it, stable

