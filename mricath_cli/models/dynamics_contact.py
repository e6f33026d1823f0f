"""``contact:`` with ``dynamics:`` in a simulate config (issue 25; docs/dynamics.md, "Contact"): the tip contact of
the static model as a load in time — the :class:`TipContact` of the config, the contact equilibria (the static
limit: the compliant static contact of stiffness k), and the contact series of a run (the shape set's ``contact/``
datasets of the static model, the contact's energy and dissipated work, and the flags: penetration beyond the
tolerance of a rigid surface's penalty, a step that does not resolve the contact, body contact)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..artifacts import ShapeSet
from ..errors import InputError
from ..physics.contact import ContactState, body_penetration, prb_body_samples
from ..physics.dynamics import TipContact, contact_frequency_hz
from .contact import build_surface, flag_contact, prb_with_contact


@dataclass
class ContactSummary:
    """What a dynamic run's contact did: the largest normal force and indentation, the work dissipated, the
    contact frequency f_c at the deepest indentation and the steps per contact period, the flagged steps."""

    max_normal_force_n: float
    max_penetration_mm: float
    dissipated_nmm: float
    frequency_hz: float
    steps_per_period: float
    n_in_contact: int
    n_flagged: int
    reasons: list[str]


def build_tip_contact(cfg, catheter, source: str) -> TipContact | None:
    """The tip contact of ``cfg.contact`` with ``cfg.dynamics.contact`` (None without ``contact:``)."""
    c, dc = cfg.contact, cfg.dynamics.contact
    if c is None:
        if dc is not None:
            raise InputError(source, "dynamics.contact", "given without contact: (the surface)")
        return None
    if dc is None:
        raise InputError(source, "dynamics.contact", "contact: in the time domain needs dynamics.contact (the normal "
                         "damping; for a rigid surface the penalty stiffness and the penetration tolerance)")
    surf = build_surface(c.model_copy(update={"friction_coefficient": 0.0}), source, catheter)
    rigid = c.surface.stiffness_n_per_mm == "rigid"
    for name in ("penalty_stiffness_n_per_mm", "penetration_tolerance_mm"):
        if rigid and getattr(dc, name) is None:
            raise InputError(source, f"dynamics.contact.{name}", "required for a rigid surface (its penalty contact)")
        if not rigid and getattr(dc, name) is not None:
            raise InputError(source, f"dynamics.contact.{name}", "for a rigid surface only: a compliant surface uses its "
                             "own stiffness_n_per_mm, and its indentation is the tissue's")
    mu = float(c.friction_coefficient)
    if mu > 0 and dc.friction_velocity_mm_per_s is None:
        raise InputError(source, "dynamics.contact.friction_velocity_mm_per_s", "required with friction_coefficient > 0")
    k = float(dc.penalty_stiffness_n_per_mm) if rigid else float(c.surface.stiffness_n_per_mm)
    return TipContact(surf, k, float(dc.damping_s_per_mm), mu, float(dc.friction_velocity_mm_per_s or 0.0) if mu > 0 else 0.0)


def contact_equilibria(m, catheter, currents_a, wrenches, tc: TipContact, options, source: str):
    """Eq. (8) with the tip on the compliant surface of stiffness k (the dynamics' rest states) for the currents
    (2, n_coils) at the start and the end."""
    eq, state, _ = prb_with_contact(m, catheter, currents_a, wrenches, tc.static_surface(), options)
    if not eq.converged.all() or state.tensile.any():
        raise InputError(source, "dynamics.currents", "the contact equilibrium (eq. 8) of the first or last currents "
                         "did not converge: no modes or step response to report")
    return eq


def _state(sy, r, keep: np.ndarray) -> ContactState:
    """The static model's contact state of the kept steps (lab frame; the body sampled 16 times per link, as the
    static model's check)."""
    c = r.contact[keep]
    T = keep.size
    tc = sy.contact
    L = float(sy.lengths.sum())
    s_body = prb_body_samples(sy.model)
    x = sy.frames(r.theta[keep], r.base[keep], s_body)[0]
    tip = x[:, -1]
    bc, bs, bp = body_penetration(tc.surface, s_body, x, False, 1e-9 * L)
    z = np.zeros(T)
    return ContactState(active=c[:, 0] > 0, normal_force_n=c[:, 0].copy(), tangential_force_n=c[:, 1:4].copy(),
                        normal=tc.surface.normal_at(tip), contact_point_mm=tip, gap_mm=c[:, 4].copy(), body_contact=bc,
                        body_contact_s_mm=bs, body_penetration_mm=bp, complementarity=z, tensile=np.zeros(T, bool))


def apply_contact(shapes: ShapeSet, sy, r, keep: np.ndarray, dyn, rigid_tolerance_mm: float | None) -> ContactSummary:
    """Add the contact series to ``shapes`` (in place) and flag its steps: body contact (:func:`.contact.flag_contact`),
    an indentation beyond ``rigid_tolerance_mm`` (a rigid surface's penalty), and, where the tip touches, a step
    that leaves fewer than ``dyn.contact.min_steps_per_contact_period`` steps per contact period."""
    st = _state(sy, r, keep)
    flag_contact(shapes, st, sy.contact.surface)
    pen = np.maximum(0.0, -r.contact[:, 4])
    deep = int(np.argmax(pen))
    fc = contact_frequency_hz(sy, r.theta[deep], r.currents_a[deep], r.base[deep]) if pen[deep] > 0 else float("nan")
    spp = 1.0 / (fc * r.dt_s) if np.isfinite(fc) else float("inf")
    valid, reason = shapes.valid_mask().copy(), np.array(list(shapes.flag_reason), dtype=object)
    why = []
    if rigid_tolerance_mm is not None:
        over = pen[keep] > rigid_tolerance_mm
        for t in np.flatnonzero(over):
            reason[t] = _join(reason[t], f"tip indents the rigid surface by {pen[keep][t]:.3g} mm (> tolerance "
                              f"{rigid_tolerance_mm:g} mm): raise the penalty stiffness")
        if over.any():
            why.append(f"{int(over.sum())} step(s): the tip indents the rigid surface beyond {rigid_tolerance_mm:g} mm")
        valid &= ~over
    need = dyn.contact.min_steps_per_contact_period
    if spp < need:
        touch = st.active
        for t in np.flatnonzero(touch):
            reason[t] = _join(reason[t], f"contact not resolved: {spp:.3g} steps per contact period 1/f_c "
                              f"(f_c = {fc:.4g} Hz; < {need}): shorten dt_s or soften the contact")
        valid &= ~touch
        why.append(f"dt_s leaves {spp:.3g} steps per contact period (f_c = {fc:.4g} Hz, < {need}): the contact's "
                   "transients are not resolved")
    if st.body_contact.any():
        why.append(f"{int(st.body_contact.sum())} step(s) with body contact away from the tip (only tip contact is modelled)")
    shapes.valid, shapes.flag_reason = valid, reason
    W = r.contact_dissipated_nmm
    shapes.extras.update({
        "dynamics/contact_energy_nmm": (r.contact_energy_nmm[keep], "N·mm", "(T,) contact potential ½ k δ² (δ > 0)"),
        "dynamics/contact_dissipated_nmm": (W[keep], "N·mm", "(T,) work dissipated by the contact's damping and "
                                            "friction since t = 0 (trapezoidal)"),
        "contact/penetration_mm": (pen[keep], "mm", "(T,) indentation δ = max(0, −gap) of the tip"),
        "contact/frequency_hz": (np.float64(fc), "Hz", "contact frequency √(k/m_eff)/2π at the deepest indentation "
                                 "(NaN: no contact)"),
    })
    return ContactSummary(float(r.contact[:, 0].max()), float(pen.max()), float(W[-1]), fc, spp, int(st.active.sum()),
                          int((~valid).sum()), why)


def _join(a: str, b: str) -> str:
    return b if not a else f"{a}; {b}"
