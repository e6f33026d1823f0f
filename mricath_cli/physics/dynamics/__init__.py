"""The dynamic PRB model in a fluid (issue 25; docs/dynamics.md): link inertia with added mass, Morison drag,
Kelvin–Voigt joint damping, eq. (8)'s loads, tip contact (penalty, Hunt–Crossley, regularized Coulomb); implicit
integration; inputs in time; modal analysis."""

from .inertia import Hydrodynamics, LinkInertia, link_inertia, link_mass_matrix, mass_per_length, section_table
from .inputs import BaseSine, BaseTable, CurrentsSine, CurrentsStep, CurrentsTable, base_states
from .integrate import METHODS, DynamicResult, phase_error, simulate
from .modal import (Modes, clamped_free_roots, contact_frequency_hz, euler_bernoulli_clamped_free_hz, linearize,
                    modal_analysis, torsion_clamped_free_hz)
from .response import StepMetrics, amplitude_spectrum, step_metrics
from .system import DynamicPRB
from .tip_contact import TipContact, contact_generalized

__all__ = ["Hydrodynamics", "LinkInertia", "link_inertia", "link_mass_matrix", "mass_per_length", "section_table",
           "BaseSine", "BaseTable", "CurrentsSine", "CurrentsStep", "CurrentsTable", "base_states", "METHODS",
           "DynamicResult", "phase_error", "simulate", "Modes", "clamped_free_roots", "euler_bernoulli_clamped_free_hz",
           "linearize", "modal_analysis", "torsion_clamped_free_hz", "DynamicPRB", "StepMetrics", "amplitude_spectrum",
           "step_metrics", "TipContact", "contact_frequency_hz", "contact_generalized"]
