"""The ``dynamics:`` section of the simulate config (issue 25; docs/dynamics.md): the time span and step, the
integrator, the fluid model (no defaults: each coefficient is a modelling choice), the currents in time and an
optional prescribed base motion."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, model_validator

from .base import NonNegFloat, PositiveFloat, Strict, Vec3


class FluidConfig(Strict):
    """Hydrodynamics of the dynamic PRB (the fluid's density is the catheter's ``gravity.fluid_density_kg_per_mm3``)."""

    added_mass_coefficient: NonNegFloat = Field(description="C_a of the transverse added mass C_a ρ π D²/4 per length "
                                                "(1 for a circular cylinder in potential flow; 0: off).")
    drag_coefficient: NonNegFloat = Field(description="C_d of the Morison drag ½ ρ C_d D |v_n| v_n per length "
                                          "(≈ 1–1.2 at Re_D 10³–10⁵, larger at low Re; 0: off).")
    linear_drag_ns_per_mm2: NonNegFloat = Field(description="Linear drag c v_n per length, N·s/mm² (0: off).")
    kelvin_voigt_time_s: NonNegFloat = Field(description="Kelvin–Voigt retardation time τ: joint moment K (θ + τ θ̇), s (0: off).")
    rotary_inertia: bool = Field(description="Include the wall's section rotary inertia ρI about the bending axes.")


class CurrentsStepConfig(Strict):
    """A step of the coil currents at ``time_s``: ``before_a`` until then, ``after_a`` from then on (A, per coil)."""

    time_s: NonNegFloat = Field(description="Time of the step, s.")
    before_a: list[float] = Field(description="Currents before the step, one per coil (catheter order), A.")
    after_a: list[float] = Field(description="Currents from the step on, one per coil, A.")


class CurrentsSineConfig(Strict):
    """I_k(t) = offset_k + amplitude_k sin(2π f_k t + φ_k), per coil (lists of one value per coil)."""

    offset_a: list[float] = Field(description="Offset per coil, A.")
    amplitude_a: list[float] = Field(description="Amplitude per coil, A.")
    frequency_hz: list[PositiveFloat] = Field(description="Frequency per coil, Hz.")
    phase_rad: list[float] = Field(description="Phase per coil, rad.")


class DynamicsCurrentsConfig(Strict):
    """The coil currents in time: exactly one of a CSV table, a step or sinusoids."""

    csv: Path | None = Field(None, description="CSV with a 'time_s' column (strictly increasing) and one '<coil>_a' "
                             "column per coil; linear interpolation between rows; it must cover [0, t_end_s].")
    step: CurrentsStepConfig | None = Field(None, description="A step of the currents.")
    sine: CurrentsSineConfig | None = Field(None, description="Sinusoidal currents.")

    @model_validator(mode="after")
    def _one(self):
        if sum(x is not None for x in (self.csv, self.step, self.sine)) != 1:
            raise ValueError("give exactly one of csv, step, sine")
        return self


class BaseSineConfig(Strict):
    """Base motion p(t) = A_p sin(2π f t + φ), r(t) = A_r sin(2π f t + φ) (lab frame; r a rotation vector)."""

    amplitude_mm: Vec3 = Field(description="Amplitude of the base position per axis, mm.")
    rotation_amplitude_rad: Vec3 = Field(description="Amplitude of the base rotation vector per axis, rad.")
    frequency_hz: PositiveFloat = Field(description="Frequency, Hz (e.g. ≈ 1 Hz cardiac, ≈ 0.25 Hz respiratory).")
    phase_rad: float = Field(description="Phase, rad.")


class BaseMotionConfig(Strict):
    """A prescribed motion of the base mount: sinusoidal or a CSV table."""

    sine: BaseSineConfig | None = Field(None, description="Sinusoidal base motion.")
    csv: Path | None = Field(None, description="CSV with columns time_s, x_mm, y_mm, z_mm, rx_rad, ry_rad, rz_rad "
                             "(position and rotation vector of the base in the lab); a C² cubic spline through the rows; "
                             "it must cover [0, t_end_s] and start at the origin, unrotated.")

    @model_validator(mode="after")
    def _one(self):
        if (self.sine is None) == (self.csv is None):
            raise ValueError("give exactly one of sine, csv")
        return self


class DynamicsContactConfig(Strict):
    """The tip contact of ``contact:`` in the time domain (docs/dynamics.md, "Contact"): a penalty normal force with
    Hunt–Crossley damping, the Coulomb friction of ``contact.friction_coefficient`` regularized."""

    penalty_stiffness_n_per_mm: PositiveFloat | None = Field(
        None, description="Rigid surface only (required there): the penalty k of the normal force k δ, N/mm; the rest "
                          "state indents by λ/k and the contact's frequency √(k/m_eff) must be resolved by dt_s. A "
                          "compliant surface uses its own stiffness_n_per_mm.")
    damping_s_per_mm: NonNegFloat = Field(description="d of the Hunt–Crossley normal force k δ (1 + d δ̇), s/mm (0: "
                                          "elastic contact, no loss).")
    friction_velocity_mm_per_s: PositiveFloat | None = Field(
        None, description="ε of the regularized Coulomb friction −μλ v_t/√(|v_t|² + ε²), mm/s (required when "
                          "contact.friction_coefficient > 0): a stuck tip creeps at ε r/√(1 − r²), r = |f_t|/(μλ).")
    penetration_tolerance_mm: PositiveFloat | None = Field(
        None, description="Rigid surface only (required there): steps whose tip indents the surface by more are flagged.")
    min_steps_per_contact_period: Annotated[int, Field(ge=1)] = Field(
        10, description="Steps in contact are flagged when dt_s leaves fewer steps per contact period 1/f_c.")


class DynamicsConfig(Strict):
    """Time-domain simulation of the PRB model in a fluid (docs/dynamics.md)."""

    t_end_s: PositiveFloat = Field(description="Simulated time from t = 0 (the catheter starts straight, at rest, or at "
                                   "the equilibrium of the currents at t = 0 when start_at_equilibrium), s.")
    dt_s: PositiveFloat = Field(description="Fixed time step, s (choose it from the modes: the report states each mode's "
                                "frequency error).")
    method: Literal["midpoint", "sdirk2"] = Field(description="midpoint: energy-conserving, no numerical damping; sdirk2: "
                                                  "L-stable (damps unresolved modes).")
    fluid: FluidConfig = Field(description="Added mass, drag and material damping.")
    currents: DynamicsCurrentsConfig = Field(description="Coil currents in time.")
    base_motion: BaseMotionConfig | None = Field(None, description="Prescribed base motion (null: a fixed base).")
    start_at_equilibrium: bool = Field(description="Start at rest at the equilibrium (eq. 8) of the currents at t = 0 "
                                       "(true) or straight at rest (false).")
    output_every: Annotated[int, Field(ge=1)] = Field(1, description="Keep every k-th step in the artifact.")
    n_modes: Annotated[int, Field(ge=1, le=1000)] = Field(6, description="Modes listed in the summary and the report.")
    settling_band: Annotated[float, Field(gt=0, lt=1)] = Field(0.02, description="Band of the settling time (fraction of "
                                                               "the step).")
    newton_rtol: Annotated[float, Field(gt=0, lt=1e-3)] = Field(1e-9, description="Newton tolerance of each stage, "
                                                                "relative to the largest force term.")
    contact: DynamicsContactConfig | None = Field(None, description="The tip contact of the config's contact: in time "
                                                  "(required with contact:; null: no contact).")

    @model_validator(mode="after")
    def _span(self):
        if self.dt_s > self.t_end_s:
            raise ValueError(f"dt_s ({self.dt_s}) exceeds t_end_s ({self.t_end_s})")
        return self

    @property
    def n_steps(self) -> int:
        import math

        return int(math.ceil(self.t_end_s / self.dt_s - 1e-9))
