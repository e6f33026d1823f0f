"""Contact with a surface: tip and body contact (:mod:`.contact`), Coulomb friction (:mod:`.friction`) and the
currents for a target contact force (:mod:`.inverse`).

Re-exports the public names of the former ``contact.py``, ``friction.py`` and ``contact_inverse.py``.
"""

from ._surface import tangent_basis
from .contact import (
    Surface, ContactState, ContactResult, body_penetration, prb_body_samples, kkt_residual, reduced_min_eig,
    solve_contact, RodContactResult, sub_idx, solve_rod_contact, rod_tip_compliance, constrained_index,
    rod_contact_index
)
from .friction import (
    FrictionResult, solve_friction, RodFrictionResult, solve_rod_friction
)
from .inverse import (
    ContactForceResult, contact_sensitivity, matched_tangents, tip_error_mm, gauss_newton_step,
    currents_for_contact_force, rod_currents_for_contact_force
)

__all__ = [
    "Surface", "ContactState", "ContactResult", "body_penetration", "prb_body_samples", "kkt_residual",
    "reduced_min_eig", "solve_contact", "RodContactResult", "sub_idx", "solve_rod_contact",
    "rod_tip_compliance", "constrained_index", "rod_contact_index", "FrictionResult", "solve_friction",
    "RodFrictionResult", "solve_rod_friction", "ContactForceResult", "contact_sensitivity", "tangent_basis", "matched_tangents",
    "tip_error_mm", "gauss_newton_step", "currents_for_contact_force", "rod_currents_for_contact_force"
]
