"""The dynamic PRB system: a PRB model on a catheter in a fluid, with its loads (issue 25).

Holds the arrays the compiled kernels read (:mod:`._kernel`): link lengths and stiffness, the
Kelvin–Voigt coefficients, the link inertia and drag points (:mod:`.inertia`), and the load points of
eq. (8) (:func:`..loads.pack_loads`: coil moments, gravity with buoyancy, wrenches) split into the part
that does not depend on the currents and one moment basis per coil (the coil moments are linear in the
currents), so that the loads at any time are cheap to form.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..catheter import Catheter
from ..loads import WrenchArrays, pack_loads
from ..prb import PRBModel, forward_kinematics
from .inertia import Hydrodynamics, LinkInertia, link_inertia
from .tip_contact import NO_CONTACT, TipContact


@dataclass
class DynamicPRB:
    """A PRB model (unbatched) of ``catheter`` moving in the catheter's fluid (``fluid_density_kg_per_mm3``).

    Parameters
    ----------
    model : PRBModel
        Link lengths and joint stiffness (eq. 8's K).
    catheter : Catheter
        Section, densities, coil sets, B0 and gravity (the lab frame is the catheter frame of the config).
    hydro : Hydrodynamics
        Added mass, drag and material damping.
    wrenches : WrenchArrays, optional
        Constant point wrenches (one case); world-frame ones are fixed in the lab.
    gravity : bool
        Gravity with buoyancy on (as :func:`..loads.pack_loads`).
    contact : TipContact, optional
        The tip's contact with a surface fixed in the lab (penalty, damping, friction; :mod:`.tip_contact`).
    """

    model: PRBModel
    catheter: Catheter
    hydro: Hydrodynamics
    wrenches: WrenchArrays | None = None
    gravity: bool = True
    contact: TipContact | None = None
    inertia: LinkInertia = field(init=False)

    def __post_init__(self):
        m = self.model
        if m.lengths_mm.ndim != 1:
            raise ValueError("DynamicPRB needs one (unbatched) PRB model")
        self.inertia = link_inertia(self.catheter, m, self.hydro)
        self.lengths = np.ascontiguousarray(m.lengths_mm, float)
        self.stiff = np.ascontiguousarray(m.stiffness_nmm_per_rad, float)
        self.kvc = self.hydro.kelvin_voigt_time_s * self.stiff
        self.cp = NO_CONTACT.copy() if self.contact is None else self.contact.params()
        nc = self.catheter.n_coils
        cur = np.vstack([np.zeros(nc), np.eye(nc)]) if nc else None
        B = nc + 1
        pk = pack_loads(self.catheter, B, currents_a=cur, wrenches=self.wrenches, link_lengths_mm=self.lengths[None],
                        gravity=self.gravity)
        self.s = np.ascontiguousarray(pk.s_mm[0])
        self.fw = np.ascontiguousarray(pk.f_world[0])
        self.fb = np.ascontiguousarray(pk.f_body[0])
        self.tw = np.ascontiguousarray(pk.tau_world[0])
        self.tb = np.ascontiguousarray(pk.tau_body[0])
        self.mu_basis = np.ascontiguousarray(pk.mu_body[1:] - pk.mu_body[:1])  # (n_coils, L, 3) per ampere
        self.mu0 = np.ascontiguousarray(pk.mu_body[0])
        self.bf = np.ascontiguousarray(pk.b_field[0])

    @property
    def n_joints(self) -> int:
        return self.model.n_joints

    def mu_body(self, currents_a: np.ndarray) -> np.ndarray:
        """(T, L, 3) body moments of the load points for currents (T, n_coils)."""
        cur = np.atleast_2d(np.asarray(currents_a, float))
        return self.mu0[None] + np.einsum("tk,kld->tld", cur, self.mu_basis) if self.mu_basis.size else \
            np.broadcast_to(self.mu0, (cur.shape[0],) + self.mu0.shape).copy()

    def loads_in_base(self, currents_a: np.ndarray, base: np.ndarray):
        """World forces, world torques, body moments and B0 in the base frame at T instants:
        fw, tw, mub (T, L, 3), bf (T, 3), for currents (T, n_coils) and base states (T, 24)."""
        R = base[:, 9:18].reshape(-1, 3, 3)
        fw = np.einsum("ld,tdk->tlk", self.fw, R)  # Rᵀ f as rows: f R
        tw = np.einsum("ld,tdk->tlk", self.tw, R)
        bf = np.einsum("d,tdk->tk", self.bf, R)
        return fw, tw, self.mu_body(currents_a), bf

    def frames(self, theta: np.ndarray, base: np.ndarray, s_mm) -> tuple[np.ndarray, np.ndarray]:
        """Lab positions (T, S, 3) and rotations (T, S, 3, 3) at arc lengths ``s_mm`` for θ (T, n, 3) and base
        states (T, 24) (eq. 2, then the base pose)."""
        x, R = forward_kinematics(self.model, theta, s_mm)
        Rb = base[:, 9:18].reshape(-1, 3, 3)
        return base[:, None, :3] + np.einsum("tij,tsj->tsi", Rb, x), Rb[:, None] @ R
