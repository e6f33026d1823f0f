"""The PRB tip-contact equilibrium as a force-regulation plant and as the controller's model (issue 26).

Composes :mod:`mricath_cli.physics.contact` (the KKT system of eq. (8) with the tip constraint, its stability, and the
implicit-function sensitivity dz/du that ``actuate``'s ``contact_force`` target inverts) with the loop of
:mod:`mricath_cli.physics.control.force`: :func:`prb_contact_map` (the plant), :class:`PRBContactModel` (the
model's λ, dλ/du and dx/du) and :func:`contact_feedforward` (``actuate``'s inverse at the held targets).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..physics.catheter import Catheter
from ..physics.contact import Surface, currents_for_contact_force, solve_contact
from ..physics.contact import contact_sensitivity
from ..physics.control.force import ContactMap, ContactReading
from ..physics.loads import WrenchArrays, pack_loads
from ..physics.prb.equilibrium import SolverOptions
from ..physics.prb.kinematics import PRBModel


def lateral_stiffness_n_per_mm(catheter: Catheter) -> float:
    """k_lat = 3 EI / L³ (the cantilever's tip stiffness; the softest section of a segmented body), N/mm: the
    extension λ̃ = −k_lat g of the force while the contact is open (``contact/inverse.py``)."""
    ei = catheter.tube.bending_rigidity_nmm2 if catheter.uniform else float(np.min(catheter.sections().ei_nmm2))
    return 3.0 * ei / catheter.length_mm ** 3


def shifted(surface: Surface, base_mm) -> Surface:
    """The surface seen from a base moved by ``base_mm``: translated by −b (a plane's point, a sphere's centre)."""
    b = np.asarray(base_mm, float)
    if not np.any(b):
        return surface
    return replace(surface, point_mm=tuple(float(v) for v in np.asarray(surface.point_mm, float) - b))


def contact_reading(model: PRBModel, catheter: Catheter, surface: Surface, u, tip_force_n, theta0,
                    options: SolverOptions | None) -> tuple[ContactReading, np.ndarray]:
    """One contact equilibrium (:func:`~mricath_cli.physics.contact.solve_contact`) from ``theta0`` (1, n, 3) or
    straight, under currents ``u`` and a world tip force; (reading, θ (1, n, 3))."""
    f = np.asarray(tip_force_n, float)
    L = float(catheter.length_mm)
    w = WrenchArrays(np.array([L]), np.array([True]), f.reshape(1, 1, 3), np.zeros((1, 1, 3))) if np.any(f) else None
    loads = pack_loads(catheter, 1, np.asarray(u, float)[None], w, link_lengths_mm=model.lengths_mm)
    r = solve_contact(model, loads, surface, options, theta0)
    c = r.contact
    ok = bool(r.equilibrium.converged[0] and not c.tensile[0])
    rd = ContactReading(float(np.nan_to_num(c.normal_force_n[0])), np.asarray(c.contact_point_mm[0], float).copy(),
                        bool(c.active[0]), bool(c.stable[0]), ok, bool(c.body_contact[0]), float(r.reduced_min_eig[0]))
    return rd, r.equilibrium.theta


def prb_contact_map(model: PRBModel, catheter: Catheter, surface: Surface, options: SolverOptions | None = None) -> ContactMap:
    """The plant: the contact equilibrium warm-started from the previous step (the branch followed in time), the
    surface moved by the base motion."""
    m = model.broadcast(1)
    return lambda u, b, f, state: contact_reading(m, catheter, shifted(surface, b), u, f, state, options)


class PRBContactModel:
    """The controller's model: λ and the tip of the nominal PRB pressing on the nominal surface (no disturbances), with
    dλ/du and dx/du by the implicit-function derivative of the KKT system (λ̃ = −k_lat g while open)."""

    def __init__(self, model: PRBModel, catheter: Catheter, surface: Surface, options: SolverOptions | None = None):
        self.m = model.broadcast(1)
        self.catheter, self.surface, self.options = catheter, surface, options
        self.n_coils = catheter.n_coils
        self.name = model.name
        self.k_lat = lateral_stiffness_n_per_mm(catheter)

    def solve(self, currents_a, state):
        u = np.asarray(currents_a, float)
        rd, th = contact_reading(self.m, self.catheter, self.surface, u, np.zeros(3), state, self.options)
        K = self.n_coils
        if not rd.ok:
            return rd, np.full(K, np.nan), np.full((3, K), np.nan), state
        _, dx, dl = contact_sensitivity(self.m, self.catheter, self.surface, u, th, np.array([rd.force_n if rd.active else 0.0]),
                                 rd.active, self.k_lat)
        return rd, np.asarray(dl, float).reshape(K), np.asarray(dx, float), th


def contact_feedforward(model: PRBModel, catheter: Catheter, surface: Surface, points_mm, force_n, tangent,
                        max_current_a: float, options: SolverOptions | None = None, restarts: int = 8):
    """``actuate``'s contact-force inverse (:func:`~mricath_cli.physics.contact.currents_for_contact_force`) at each
    held target: the tip's centreline at the surface point p_i, pressing with F_i, its position matched along
    ``tangent`` (the direction across it, ``tangent`` × ν, left free). Returns the ContactForceResult."""
    pts = np.atleast_2d(np.asarray(points_mm, float))
    nu = surface.normal_at(pts[0])
    free = np.cross(np.asarray(tangent, float), nu)
    return currents_for_contact_force(model, catheter, surface, pts, np.asarray(force_n, float), max_current_a,
                                      free_tangent=free, options=options, restarts=restarts)
