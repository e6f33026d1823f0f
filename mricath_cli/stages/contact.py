"""Tip contact in ``simulate`` (``contact:`` in the config): the PRB or rod model pressing on a surface.

Composes :mod:`mricath_cli.physics.contact` with the config: builds the :class:`Surface`,
checks that the base mount is on its free side, solves every case and writes the contact
state into the shape set's ``contact/`` group (docs/artifacts.md).
"""

from __future__ import annotations

import numpy as np

from ..artifacts import ShapeSet
from ..config import ContactConfig, RodOptions
from ..errors import InputError
from ..physics.catheter import Catheter
from ..physics.contact import ContactState, Surface, solve_contact, solve_rod_contact
from ..physics.equilibrium import SolverOptions
from ..physics.loads import pack_loads
from ..physics.prb import PRBModel


def build_surface(cfg: ContactConfig, source: str) -> Surface:
    """The physics :class:`Surface` of the config; the base mount must lie strictly on the free side."""
    c = cfg.surface
    k = None if c.stiffness_n_per_mm == "rigid" else float(c.stiffness_n_per_mm)
    if c.type == "plane":
        surf = Surface("plane", tuple(c.point_mm), tuple(c.normal), stiffness_n_per_mm=k)
    else:
        surf = Surface("sphere", tuple(c.point_mm), radius_mm=float(c.radius_mm), inside=bool(c.inside), stiffness_n_per_mm=k)
    g0 = float(surf.gap(np.zeros(3)))
    if not g0 > 0:
        raise InputError(source, "contact.surface", f"the base mount (0, 0, 0) must be on the free side of the surface "
                                                    f"(gap {g0:.6g} mm ≤ 0)")
    return surf


def contact_extras(state: ContactState) -> dict:
    """The ``contact/`` datasets of a shape set (name → (data, unit, description))."""
    return {
        "contact/active": (state.active, "", "(T,) the tip presses on the surface"),
        "contact/normal_force_n": (state.normal_force_n, "N", "(T,) normal force λ ≥ 0 of the surface on the tip (0 when open)"),
        "contact/tangential_force_n": (state.tangential_force_n, "N", "(T, 3) tangential (friction) force, catheter frame (0: frictionless)"),
        "contact/normal": (state.normal, "", "(T, 3) unit surface normal at the tip, into the free side"),
        "contact/point_mm": (state.contact_point_mm, "mm", "(T, 3) contact point (the tip), catheter frame"),
        "contact/gap_mm": (state.gap_mm, "mm", "(T,) signed tip gap (negative: indentation of a compliant surface)"),
        "contact/body_contact": (state.body_contact, "", "(T,) another part of the body penetrates the surface"),
        "contact/body_contact_s_mm": (state.body_contact_s_mm, "mm", "(T,) arc length of the deepest body penetration (NaN: none)"),
        "contact/body_penetration_mm": (state.body_penetration_mm, "mm", "(T,) depth of the deepest body penetration (0: none)"),
    }


def flag_contact(shapes: ShapeSet, state: ContactState) -> ShapeSet:
    """Flag cases with body contact or a tensile KKT point (invalid, with the reason) and add the datasets."""
    valid = shapes.valid_mask().copy()
    reason = np.array(list(shapes.flag_reason) if shapes.flag_reason is not None else [""] * valid.size, dtype=object)
    for t in np.flatnonzero(state.body_contact):
        valid[t] = False
        reason[t] = (f"body contact at s = {state.body_contact_s_mm[t]:.3f} mm (penetration "
                     f"{state.body_penetration_mm[t]:.3g} mm): only tip contact is modelled")
    for t in np.flatnonzero(state.tensile):
        valid[t] = False
        reason[t] = "tip contact would need a pulling (negative) normal force"
    shapes.valid, shapes.flag_reason = valid, reason
    shapes.extras.update(contact_extras(state))
    return shapes


def prb_with_contact(model: PRBModel, catheter: Catheter, currents_a, wrenches, surface: Surface, options: SolverOptions):
    """Eq. (8) with tip contact for T cases: (EquilibriumResult, ContactState)."""
    T = np.shape(currents_a)[0]
    m = model.broadcast(T)
    loads = pack_loads(catheter, T, currents_a, wrenches, link_lengths_mm=m.lengths_mm)
    r = solve_contact(m, loads, surface, options)
    return r.equilibrium, r.contact


def rod_with_contact(catheter: Catheter, rod_cfg: RodOptions | None, currents_a, wrenches, s_mm, surface: Surface,
                     opts: SolverOptions | None, lam_guess_n=None):
    """The rod with tip contact for T cases: (RodSolution, ContactState, converged)."""
    from .rod_shapes import rod_params

    r = solve_rod_contact(catheter, currents_a, wrenches, np.asarray(s_mm, float), surface, rod_params(rod_cfg, opts),
                          lam_guess_n)
    r.rod.converged = r.converged
    return r.rod, r.contact
