"""Modal analysis of the dynamic PRB and the beam-theory references it is tested against (issue 25).

Linearized about an equilibrium θ* at rest (base fixed), the equations of motion read

    M δθ̈ + C δθ̇ + K δθ = 0,

M the mass matrix at θ* (with the added mass), C = C_KV + the linear drag (the quadratic Morison term has
zero slope at rest, so it does not damp small oscillations about rest), K = ∂(Kθ − Q)/∂θ, eq. (8)'s
tangent stiffness (the Hessian of U for conservative loads). The modes come from the quadratic
eigenproblem (λ² M + λ C + K) φ = 0, solved as the 6n × 6n state-space eigenproblem: natural frequency
|λ|/2π, damping ratio −Re λ/|λ|; the undamped frequencies from K φ = ω² M φ.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._threads import single_threaded
from . import _kernel
from .system import DynamicPRB


@dataclass
class Modes:
    """Modes sorted by undamped frequency.

    ``undamped_hz`` (N,): from K φ = ω² M φ (NaN where ω² ≤ 0: an unstable equilibrium);
    ``natural_hz``, ``damping_ratio`` (N,): |λ|/2π and −Re λ/|λ| of the damped system, matched to the
    undamped modes; ``shapes`` (N, 3n): undamped mode shapes (M-normalized); ``kind`` (N,): "bend" or
    "twist" (where the mode's kinetic energy is, about the joints' body z: twist).
    """

    undamped_hz: np.ndarray
    natural_hz: np.ndarray
    damping_ratio: np.ndarray
    shapes: np.ndarray
    kind: np.ndarray


def linearize(system: DynamicPRB, theta: np.ndarray, currents_a, with_contact: bool = True
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(M, C, K), each (3n, 3n), about ``theta`` (n, 3) at rest with constant ``currents_a`` (n_coils,).

    With a tip contact (``system.contact``, ``with_contact``): K and C also hold −∂Q_c/∂θ and −∂Q_c/∂θ̇ of the
    contact force (central differences; the penalty's stiffness, the geometric term of the force's lever, the
    normal damping's and the regularized friction's slopes at rest, μλ/ε along the surface)."""
    n = system.n_joints
    N = 3 * n
    base = np.zeros(24)
    base[[9, 13, 17]] = 1.0
    mub = system.mu_body(np.asarray(currents_a, float).reshape(1, -1))[0] if system.catheter.n_coils else system.mu0
    M, C, K = np.empty((N, N)), np.empty((N, N)), np.empty((N, N))
    li = system.inertia
    _kernel.linear_matrices(system.lengths, system.stiff, system.kvc, np.ascontiguousarray(theta, float).reshape(n, 3),
                            base, li.mt, li.ma, li.ir, li.ip, li.drag_zeta_mm, li.drag_lin, system.s, system.fw,
                            system.fb, system.tw, system.tb, np.ascontiguousarray(mub), system.bf, M, C, K)
    if with_contact and system.contact is not None:
        _contact_tangents(system, np.asarray(theta, float).reshape(-1), base, C, K)
    return M, C, K


def _contact_tangents(system: DynamicPRB, th: np.ndarray, base: np.ndarray, C: np.ndarray, K: np.ndarray) -> None:
    """K −= ∂Q_c/∂θ, C −= ∂Q_c/∂θ̇ at rest (central differences; the velocity step well inside the friction's
    regularization ε, where Q_c is linear in θ̇ to O((v/ε)²))."""
    from .tip_contact import contact_generalized

    N = th.size
    L = float(system.lengths.sum())
    c = system.contact
    ht = 1e-7
    hv = 1e-4 * (c.friction_velocity_mm_per_s if c.friction_coefficient > 0 else 1.0) / L
    z = np.zeros(N)
    q = lambda t, v: contact_generalized(system, t, v, base)[0]  # noqa: E731
    for k in range(N):
        e = np.zeros(N)
        e[k] = 1.0
        K[:, k] -= (q(th + ht * e, z) - q(th - ht * e, z)) / (2 * ht)
        C[:, k] -= (q(th, hv * e) - q(th, -hv * e)) / (2 * hv)


@single_threaded
def modal_analysis(system: DynamicPRB, theta: np.ndarray, currents_a) -> Modes:
    """Natural frequencies and damping ratios of the linearization about ``theta`` (module docstring)."""
    import scipy.linalg as sl

    M, C, K = linearize(system, theta, currents_a)
    N = M.shape[0]
    Ms = 0.5 * (M + M.T)
    w2, phi = sl.eig(K, Ms)
    w2 = w2.real
    order = np.argsort(np.where(w2 > 0, w2, np.inf))
    w2, phi = w2[order], phi[:, order].real
    phi = phi / np.sqrt(np.einsum("ik,ij,jk->k", phi, Ms, phi))[None]
    undamped = np.where(w2 > 0, np.sqrt(np.abs(w2)) / (2 * np.pi), np.nan)
    Minv = np.linalg.solve(Ms, np.eye(N))
    A = np.block([[np.zeros((N, N)), np.eye(N)], [-Minv @ K, -Minv @ C]])
    lam, vec = sl.eig(A)
    # match each undamped mode to the damped eigenvalue whose shape is closest (|⟨φ, M x⟩| largest)
    x = vec[:N]
    nat, zeta = np.full(N, np.nan), np.full(N, np.nan)
    used = np.zeros(lam.size, bool)
    proj = np.abs(phi.T @ Ms @ x) / np.maximum(np.linalg.norm(x, axis=0), 1e-300)[None]
    for k in range(N):
        score = proj[k].copy()
        score[used | (lam.imag < -1e-12 * np.abs(lam))] = -1.0
        j = int(np.argmax(score))
        used[j] = True
        nat[k] = np.abs(lam[j]) / (2 * np.pi)
        zeta[k] = -lam[j].real / max(np.abs(lam[j]), 1e-300)
    ke = (phi * (Ms @ phi))  # (3n, N) kinetic-energy share per DOF
    twist = ke[2::3].sum(0) / np.maximum(ke.sum(0), 1e-300)
    kind = np.where(twist > 0.5, "twist", "bend")
    return Modes(undamped, nat, zeta, phi.T, kind)


def clamped_free_roots(k_modes: int) -> np.ndarray:
    """β_k L of a clamped-free Euler–Bernoulli beam: the roots of 1 + cos x cosh x = 0 (1.8751, 4.6941, …)."""
    from scipy.optimize import brentq

    f = lambda x: 1.0 + np.cos(x) * np.cosh(x)  # noqa: E731
    return np.array([brentq(f, (k - 0.5) * np.pi - 0.4, (k - 0.5) * np.pi + 0.4) for k in range(1, k_modes + 1)])


def euler_bernoulli_clamped_free_hz(ei_nmm2: float, mass_kg_per_mm: float, length_mm: float, k_modes: int) -> np.ndarray:
    """f_k = (β_k L)² / (2π L²) √(EI / λ) of a uniform clamped-free beam (λ the mass per length with the added
    mass; kg/mm converted to N·s²/mm²)."""
    lam = mass_kg_per_mm * 1e-3
    bl = clamped_free_roots(k_modes)
    return bl**2 / (2 * np.pi * length_mm**2) * np.sqrt(ei_nmm2 / lam)


def torsion_clamped_free_hz(gj_nmm2: float, polar_inertia_kg_mm: float, length_mm: float, k_modes: int) -> np.ndarray:
    """f_k = (2k − 1)/(4 L) √(GJ / (ρ J)) of a uniform shaft clamped at one end (ρJ per length in kg·mm)."""
    k = np.arange(1, k_modes + 1)
    return (2 * k - 1) / (4 * length_mm) * np.sqrt(gj_nmm2 / (polar_inertia_kg_mm * 1e-3))


def contact_frequency_hz(system, theta: np.ndarray, currents_a, base=None) -> float:
    """f_c = √(k / m_eff) / 2π at ``theta`` with the base state ``base`` (24,; default at rest): the contact's own
    frequency, with the tip's effective mass along the normal 1/m_eff = νᵀ J_p M⁻¹ J_pᵀ ν (M, with the added mass, does
    not depend on the base pose; J_p and ν are lab vectors). NaN without contact."""
    from .inputs import base_at_rest
    from .tip_contact import contact_generalized

    c = system.contact
    if c is None:
        return float("nan")
    M = linearize(system, theta, currents_a, with_contact=False)[0]
    base = base_at_rest(1)[0] if base is None else base
    _, Jp, x, _, _ = contact_generalized(system, theta, np.zeros_like(theta), base)
    nu = c.surface.normal_at(x)
    b = Jp.T @ nu
    inv_m = float(b @ np.linalg.solve(0.5 * (M + M.T), b))
    return float(np.sqrt(c.stiffness_n_per_mm * inv_m) / (2 * np.pi))
