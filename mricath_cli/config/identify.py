"""The ``identify`` config (issue 16): the parameters, the fit, the identifiability checks, the profiles
and :class:`IdentifyConfig`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from .base import NonNegFloat, PositiveFloat, Strict
from .catheter import CatheterConfig
from .model import ModelConfig, RodOptions
from .simulate import LimitsConfig, SolverConfig


# --- identify (issue 16) ----------------------------------------------------------------
class IdentifyParameterConfig(Strict):
    """One parameter of ``identify``: free or fixed, where the fit starts and its bounds (docs/identify.md)."""

    free: bool = Field(True, description="true: fitted; false: held at initial (or the nominal value).")
    initial: float | None = Field(None, description="Start of the fit (or the fixed value), in the parameter's unit; "
                                  "null: the nominal value from the catheter and model.")
    bounds: tuple[float, float] | None = Field(None, description="[lower, upper] in the parameter's unit; null: the "
                                               "default of its kind (moduli 0.2–5× nominal, tilts ±20°, offsets ±10 mm …).")

    @model_validator(mode="after")
    def _ordered(self):
        if self.bounds is not None and not self.bounds[0] < self.bounds[1]:
            raise ValueError(f"bounds must be [lower, upper] with lower < upper, got {list(self.bounds)}")
        return self


class CommonErrorConfig(Strict):
    """A frame-common error field of the measured centrelines, marginalized (docs/identify.md)."""

    sd_mm: NonNegFloat | None = Field(description="Prior standard deviation of the field per coordinate, mm (e.g. "
                                      "the reconstruction's bias field measured on rendered replicas of the rig, "
                                      "docs/vision.md); the residuals' own estimate is used where larger; null: the "
                                      "estimate alone.")
    length_mm: PositiveFloat = Field(description="Correlation length of the field along the arc, mm (squared-exponential; "
                                     "measured: about a third of the catheter's length covers ≥ 93 % on random "
                                     "catheters, and a factor of 2 either way still does: docs/identify.md).")


class IdentifyFitConfig(Strict):
    """Which measured data the fit uses and how the least-squares solver runs."""

    frames: list[Annotated[int, Field(ge=0)]] | None = Field(None, description="Time indices to fit; null: every valid frame.")

    @field_validator("frames")
    @classmethod
    def _some_frames(cls, v):
        if v is not None and not v:
            raise ValueError("is empty: list the time indices to fit, or null for every valid frame")
        return v
    points: Annotated[int, Field(ge=1, le=1000)] = Field(10, description="Arc-length points per frame (equally spaced "
                                                          "among the measured samples, the base excluded).")
    weights: Literal["reconstruction", "uniform"] = Field(
        "reconstruction", description="reconstruction: each frame weighted by median(ρ)/ρ_t, ρ_t its reconstruction "
        "residual RMS (reconstruct/rms_px; uniform when the set has none); uniform: every frame alike.")
    fd_step: PositiveFloat = Field(1e-4, description="Forward-difference step of the Jacobian, in units of each "
                                   "parameter's scale (relative for moduli and B0, degrees for angles, mm for lengths).")
    max_evaluations: Annotated[int, Field(ge=1, le=10_000)] = Field(30, description="Most residual evaluations of the "
                                                                    "least-squares solver (each a batched rod solve).")
    ftol: PositiveFloat = Field(1e-8, description="Relative reduction of the cost below which the fit stops.")
    covariance: Literal["points", "frames", "frames_cr3"] = Field(
        "points", description="points: Gauss–Newton σ̂² (JᵀJ)⁻¹, independent point errors; frames: cluster-robust "
        "sandwich over frames (errors correlated along each frame's curve, as a reconstruction's are; needs more "
        "frames than free parameters, else the points covariance is reported with a note); frames_cr3: the same "
        "with each frame's leverage removed (jackknife-like CR3, wider with few frames).")
    common_offsets: bool = Field(False, description="Estimate a frame-common error of every fitted point (3 × points "
                                 "nuisance offsets, profiled out in closed form): the reconstruction's systematic "
                                 "field along the arc; the base translation is then not identifiable (docs/identify.md).")
    common_error: CommonErrorConfig | None = Field(None, description="Marginalize a frame-common error field of the "
                                                   "measured points (the reconstruction's systematic part) with a "
                                                   "prior: the spread it gives the estimates is added to their "
                                                   "covariance (docs/identify.md); null: none. Not with common_offsets.")

    @model_validator(mode="after")
    def _one_common_model(self):
        if self.common_error is not None and self.common_offsets:
            raise ValueError("common_error and common_offsets model the same frame-common field: set one of them")
        return self


class IdentifiabilityConfig(Strict):
    """When a parameter counts as non-identifiable, and the confidence level of the intervals."""

    rcond: Annotated[float, Field(gt=0, lt=1)] = Field(1e-3, description="A direction of the scaled Jacobian is flat "
                                                       "when its singular value ≤ rcond × the largest.")
    max_correlation: Annotated[float, Field(gt=0, lt=1)] = Field(0.98, description="Two parameters whose |correlation| "
                                                                 "exceeds this are reported as strongly correlated.")
    level: Annotated[float, Field(gt=0.5, lt=1.0)] = Field(0.95, description="Confidence level of the intervals.")


class IdentifyProfileConfig(Strict):
    """Profile likelihood of chosen parameters (an interval that does not assume linearity)."""

    points: Annotated[int, Field(ge=3, le=101)] = Field(9, description="Grid points per profiled parameter.")
    width: PositiveFloat = Field(3.0, description="Half-width of the grid in linearized standard errors.")


class IdentifyConfig(Strict):
    """``mricath identify``: physical rod-model parameters from a measured shape set, with intervals (docs/identify.md)."""

    catheter: Path | CatheterConfig = Field(description="The nominal catheter (YAML path or inline); parameters not "
                                            "fitted keep its values.")
    measured: Path = Field(description="Measured shape set (from reconstruct, or synth's truth.h5) with currents.")
    rod: RodOptions = Field(default_factory=RodOptions, description="Rod-model options (solver settings; nominal "
                            "youngs_scale, shear_scale and intrinsic curvature).")
    prb: ModelConfig | None = Field(None, description="null: identify with the rod model; a PRB model (type: prb, "
                                    "n and layout, whose stiffness follows E and G; or params, whose does not) to "
                                    "identify with it instead (no intrinsic curvature).")
    solver: SolverConfig = Field(default_factory=SolverConfig, description="Equilibrium-solver settings of the PRB model.")
    parameters: dict[str, IdentifyParameterConfig] = Field(
        description="Parameters by name (mricath config show identify; docs/identify.md lists the names: E_mpa, G_mpa, "
        "curvature_x_per_mm, tilt_<coil>_a_deg, b0_tilt_a_deg, b0_magnitude_t, s_<set>_mm, base_x_mm, base_rz_deg, …); "
        "those not listed are fixed at their nominal values.")

    @field_validator("parameters")
    @classmethod
    def _positive_kinds_stay_positive(cls, ps):
        """Moduli and the field's magnitude cannot start at or be bounded to zero or below (one line, not a warning per solve)."""
        import re

        for name, p in ps.items():
            if not (re.fullmatch(r"[EG](_.+)?_mpa", name) or name == "b0_magnitude_t"):
                continue
            if p.bounds is not None and p.bounds[0] <= 0:
                raise ValueError(f"{name}.bounds: the lower bound {p.bounds[0]:g} must be > 0 (a {name} ≤ 0 is not physical)")
            if p.initial is not None and p.initial <= 0:
                raise ValueError(f"{name}.initial: {p.initial:g} must be > 0")
        return ps
    fit: IdentifyFitConfig = Field(default_factory=IdentifyFitConfig, description="Data and solver of the fit.")
    identifiability: IdentifiabilityConfig = Field(default_factory=IdentifiabilityConfig,
                                                   description="Non-identifiability thresholds and the interval level.")
    profile: list[str] = Field(default_factory=list, description="Free parameters to profile (e.g. [E_mpa]): a plot and "
                               "a profile-likelihood interval each.")
    profile_options: IdentifyProfileConfig = Field(default_factory=IdentifyProfileConfig, description="Profile grid.")
    truth: Path | None = Field(None, description="A synth config (e.g. configs/synth.yaml) whose truth model gives "
                               "each parameter's true value, shown next to the estimate.")
    limits: LimitsConfig = Field(default_factory=LimitsConfig, description="Bounds on the size of the work.")

