"""Tip contact as a load of the dynamic PRB (issue 25; docs/dynamics.md, "Contact").

The surfaces of the static contact model (:class:`..contact.Surface`, fixed in the lab) act on the tip through a
penalty normal force with Hunt–Crossley damping and a regularized Coulomb friction (:mod:`._contact_kernel`):

    λ = k δ (1 + d δ̇)₊ (δ = −g > 0),    f_t = −μ λ v_t / √(|v_t|² + ε²),    f = λ ν + f_t.

Why a penalty, not a complementarity per step: it keeps every stage a smooth-enough Newton solve of the same
implicit integrator (the force is continuous in the state, piecewise smooth), has the static compliant contact
as its exact rest state (λ = k max(0, −g): :func:`..contact.solve_contact` with the surface's stiffness k), and
gives a contact potential ½ k δ² and a dissipation ≥ 0 to account the energy with. Its price: the contact adds a
mode of about ω_c = √(k / m_eff) (1/m_eff = νᵀ J_p M⁻¹ J_pᵀ ν), which the fixed step must resolve for impacts to
be right (:func:`.modal.contact_frequency_hz`; the stage Newton converges either way — the methods are A-stable, SDIRK2
damps the unresolved contact mode numerically). A rigid surface is a penalty k: its rest state indents by λ/k.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..contact import Surface
from . import _kernel
from ._contact_kernel import CP, PLANE, SPHERE_IN, SPHERE_OUT


@dataclass(frozen=True)
class TipContact:
    """The tip's contact with ``surface`` in the time domain.

    Parameters
    ----------
    surface : Surface
        The static model's surface (lab frame; its ``tube_radius_mm`` offset). Its ``stiffness_n_per_mm`` is
        ignored here: ``stiffness_n_per_mm`` below is the one used.
    stiffness_n_per_mm : float
        k: the tissue's (compliant surface) or the penalty (rigid surface), N/mm.
    damping_s_per_mm : float
        d of the Hunt–Crossley normal force k δ (1 + d δ̇), s/mm (0: elastic contact, no loss).
    friction_coefficient : float
        Coulomb μ (0: frictionless).
    friction_velocity_mm_per_s : float
        ε of the regularization (needed when μ > 0): the friction is μλ within 1 − (ε/|v_t|)²/2 of its Coulomb
        value while sliding; a "stuck" tip creeps at |v_t| = ε r / √(1 − r²) under a load ratio r = |f_t| / (μλ).
    """

    surface: Surface
    stiffness_n_per_mm: float
    damping_s_per_mm: float
    friction_coefficient: float = 0.0
    friction_velocity_mm_per_s: float = 0.0

    def __post_init__(self):
        k, d, mu, eps = (self.stiffness_n_per_mm, self.damping_s_per_mm, self.friction_coefficient,
                         self.friction_velocity_mm_per_s)
        if not (np.isfinite(k) and k > 0):
            raise ValueError(f"the contact stiffness must be > 0 N/mm, got {k}")
        if not (np.isfinite(d) and d >= 0 and np.isfinite(mu) and mu >= 0):
            raise ValueError(f"need damping ≥ 0 and friction coefficient ≥ 0, got {d}, {mu}")
        if mu > 0 and not (np.isfinite(eps) and eps > 0):
            raise ValueError(f"friction (μ = {mu}) needs a regularization velocity ε > 0 mm/s, got {eps}")
        if self.surface.kind not in ("plane", "sphere"):
            raise ValueError(f"unknown surface kind {self.surface.kind!r}")

    def params(self) -> np.ndarray:
        """The kernel's contact parameters (:mod:`._contact_kernel`)."""
        s = self.surface
        cp = np.zeros(CP)
        cp[0] = PLANE if s.kind == "plane" else (SPHERE_IN if s.inside else SPHERE_OUT)
        cp[1:4] = s.point_mm
        if s.kind == "plane":
            cp[4:7] = np.asarray(s.normal, float) / np.linalg.norm(s.normal)
        cp[7] = s.radius_mm
        cp[8] = s.tube_radius_mm
        cp[9:13] = self.stiffness_n_per_mm, self.damping_s_per_mm, self.friction_coefficient, \
            self.friction_velocity_mm_per_s
        return cp

    def static_surface(self) -> Surface:
        """The compliant surface of stiffness k whose static contact (:func:`..contact.solve_contact`) is this
        contact's rest state (friction and damping vanish at rest)."""
        return replace(self.surface, stiffness_n_per_mm=float(self.stiffness_n_per_mm))


NO_CONTACT = np.zeros(CP)
"""Kernel parameters of no contact (kind 0)."""


def contact_generalized(system, theta: np.ndarray, theta_dot: np.ndarray, base: np.ndarray):
    """(Q_c (3n,), J_p (3, 3n), tip (3,), tip velocity (3,), state (CS,)) of the system's tip contact at one state
    (lab; base state (24,))."""
    n = system.n_joints
    Q, Jp, cst = np.empty(3 * n), np.empty((3, 3 * n)), np.empty(_kernel.CS)
    x, xd = _kernel.contact_state(system.lengths, np.ascontiguousarray(theta, float).reshape(n, 3),
                                  np.ascontiguousarray(theta_dot, float).reshape(n, 3), np.ascontiguousarray(base, float),
                                  system.cp, Q, Jp, cst)
    return Q, Jp, x, xd, cst
