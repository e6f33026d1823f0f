"""Every YAML config of mricath, as pydantic models (this module owns them all).

Loading goes through :func:`load_config`, which turns every problem — a missing file,
a YAML syntax error, an unknown key, a wrong type, an out-of-range or NaN value — into
one :class:`~mricath_cli.errors.InputError` naming the file and the field.

Precedence: the config file, then ``MRICATH_SET`` in the environment
(``"a.b=1;c=x"``), then ``--set a.b=1`` flags.
Relative paths inside a config are resolved against the config file's directory.
"""

from __future__ import annotations

import math
import os
import types
import typing
from pathlib import Path
from dataclasses import dataclass
from typing import Annotated, Any, Literal, TypeVar

import yaml
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from .errors import InputError
from .plausible import check_plausible

T = TypeVar("T", bound=BaseModel)

PositiveFloat = Annotated[float, Field(gt=0)]
NonNegFloat = Annotated[float, Field(ge=0)]
Vec3 = tuple[float, float, float]


def _nonzero_vec(v):
    n = math.hypot(*v)
    if n == 0:
        raise ValueError("must be a non-zero vector")
    if not 1e-9 <= n <= 1e9:  # a denormal or an overflowing direction: its normalization is not trustworthy
        raise ValueError(f"a direction of norm {n:.3g} cannot be normalized reliably; give components of order 1")
    return v


NonZeroVec3 = Annotated[Vec3, AfterValidator(_nonzero_vec)]


class Strict(BaseModel):
    """Base: unknown keys are errors, NaN/inf are errors, values are validated on assignment."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, validate_assignment=True, frozen=False)


# ---------------------------------------------------------------------------------------
# Catheter (paper Table III) and environment
# ---------------------------------------------------------------------------------------
POISSON_TOL = 1e-3
"""Relative tolerance between a given G and E / (2 (1 + ν)) when both are given."""


def _check_section(c, flexible: bool) -> None:
    """Shared checks of a tube or segment section: ID < OD; G or ν (agreeing) on a flexible one."""
    if c.inner_diameter_mm >= c.outer_diameter_mm:
        raise ValueError(f"inner_diameter_mm ({c.inner_diameter_mm}) must be smaller than outer_diameter_mm ({c.outer_diameter_mm})")
    G, nu, E = c.shear_modulus_mpa, c.poisson_ratio, c.youngs_modulus_mpa
    if not flexible:
        return
    if E is None:
        raise ValueError("youngs_modulus_mpa (E) is required")
    if G is None and nu is None:
        raise ValueError("give shear_modulus_mpa (G) or poisson_ratio (ν): the torsional stiffness needs one of them")
    if G is not None and nu is not None and abs(G - E / (2.0 * (1.0 + nu))) > POISSON_TOL * G:
        raise ValueError(f"shear_modulus_mpa ({G}) and poisson_ratio ({nu}) disagree: E / (2 (1 + ν)) = "
                         f"{E / (2.0 * (1.0 + nu)):.6g} MPa; give one of them")


def _shear_modulus(c) -> float:
    if c.shear_modulus_mpa is not None:
        return float(c.shear_modulus_mpa)
    return c.youngs_modulus_mpa / (2.0 * (1.0 + c.poisson_ratio))


_G_DESC = "Shear modulus G, MPa; null: from poisson_ratio (the paper prints 'Unit'; it is MPa)."
_NU_DESC = "Poisson's ratio ν (dimensionless, −1 < ν < 0.5); null: from shear_modulus_mpa. G = E / (2 (1 + ν))."
PoissonRatio = Annotated[float, Field(gt=-1.0, lt=0.5)]


class TubeConfig(Strict):
    """A uniform tube: the whole catheter body of one section and material (every field physical, so required).

    Give the shear modulus G (``shear_modulus_mpa``) or Poisson's ratio ν (``poisson_ratio``);
    giving both, they must agree: |G − E / (2 (1 + ν))| ≤ 1e-3 · G.
    """

    outer_diameter_mm: PositiveFloat = Field(description="Outer diameter of the tube, mm.")
    inner_diameter_mm: NonNegFloat = Field(description="Inner (lumen) diameter, mm; 0 for a solid rod.")
    length_mm: PositiveFloat = Field(description="Total length from the base mount to the tip, mm.")
    youngs_modulus_mpa: PositiveFloat = Field(description="Young's modulus E, MPa (= N/mm²).")
    shear_modulus_mpa: PositiveFloat | None = Field(None, description=_G_DESC)
    poisson_ratio: PoissonRatio | None = Field(None, description=_NU_DESC)
    density_kg_per_mm3: PositiveFloat = Field(description="Density of the tube material, kg/mm³ (silicone: about 1.1e-6).")

    @model_validator(mode="after")
    def _section_and_moduli(self):
        _check_section(self, True)
        return self

    @property
    def shear_modulus(self) -> float:
        """G in MPa: as given, or E / (2 (1 + ν))."""
        return _shear_modulus(self)


class SegmentConfig(Strict):
    """One axial segment of a segmented catheter (base to tip): its own section and material, or rigid.

    A flexible segment needs E and G (or ν); a rigid one (``rigid: true``, e.g. a coil former)
    takes neither: it neither bends nor twists. Every segment needs its section and density
    (its weight).
    """

    name: str = Field("", description="A label (e.g. 'former').")
    length_mm: PositiveFloat = Field(description="Axial length of the segment, mm.")
    outer_diameter_mm: PositiveFloat = Field(description="Outer diameter, mm.")
    inner_diameter_mm: NonNegFloat = Field(description="Inner (lumen) diameter, mm; 0 for a solid section.")
    rigid: bool = Field(False, description="true: a rigid section (no bending, no twist; E and G not given).")
    youngs_modulus_mpa: PositiveFloat | None = Field(None, description="Young's modulus E, MPa (required unless rigid).")
    shear_modulus_mpa: PositiveFloat | None = Field(None, description=_G_DESC + " Not for a rigid segment.")
    poisson_ratio: PoissonRatio | None = Field(None, description=_NU_DESC + " Not for a rigid segment.")
    density_kg_per_mm3: PositiveFloat = Field(description="Density of the segment's material (its net weight per mm), kg/mm³.")

    @model_validator(mode="after")
    def _section_and_moduli(self):
        _check_section(self, not self.rigid)
        if self.rigid and any(getattr(self, k) is not None for k in ("youngs_modulus_mpa", "shear_modulus_mpa", "poisson_ratio")):
            raise ValueError("a rigid segment takes no youngs_modulus_mpa, shear_modulus_mpa or poisson_ratio")
        return self


class CoilConfig(Strict):
    """One coil of a coil set."""

    name: str = Field(description="Coil name; the currents CSV has a column '<name>_a'.")
    turns: Annotated[int, Field(gt=0)] = Field(description="Number of winding turns.")
    area_mm2: PositiveFloat = Field(description="Surface area enclosed by one turn, mm².")
    axis_body: NonZeroVec3 = Field(description="Coil axis in the body frame of its link (normalized).")


class CoilSetConfig(Strict):
    """A coil set (one axial and two side coils on the prototype)."""

    name: str = Field(description="Coil-set name (referred to as 'coil_set:<name>' in load sets and calibration points).")
    s_mm: NonNegFloat = Field(description="Arc length of the coil-set centre from the base mount, mm.")
    length_mm: NonNegFloat = Field(description="Axial extent of the coil set, mm (0: a point).")
    mass_kg: NonNegFloat | None = Field(description="Coil-set mass, kg; null (explicitly) estimates it from the wire "
                                        "(copper of wire_diameter_mm, turns × perimeter of a circle of the coil area).")
    wire_diameter_mm: PositiveFloat = Field(0.1007, description="Bare wire diameter for the mass estimate, mm (38 AWG).")
    coils: list[CoilConfig] = Field(description="The coils of the set.")
    spread: bool = Field(False, description="false: the set's couple and weight act at s_mm (exact on a rigid former); "
                         "true: spread uniformly over length_mm (coils wound along flexible material; PRB: 16 equal parts, "
                         "rod: a distributed couple).")


class FieldConfig(Strict):
    """The scanner's static field."""

    b0_t: Vec3 = Field(description="B0 in the catheter frame, T (the paper: [0, 3, 0], 3 T along +y).")


class GravityConfig(Strict):
    """Gravity and buoyancy."""

    enabled: bool = Field(description="Include weight and buoyancy.")
    direction: NonZeroVec3 = Field(description="Gravity direction in the catheter frame (the paper: [0, 0, 1], the catheter hangs along +z).")
    acceleration_mps2: PositiveFloat = Field(9.80665, description="Gravitational acceleration, m/s² (standard gravity).")
    fluid_density_kg_per_mm3: NonNegFloat = Field(description="Density of the surrounding fluid, kg/mm³ (water: 1.0e-6; air: 1.2e-9).")


class CatheterConfig(Strict):
    """A catheter and its environment: tube, coil sets, MRI field, gravity (the paper's prototype, Table III, is configs/catheter.yaml)."""

    name: str = Field("catheter", description="A label for reports.")
    tube: TubeConfig | None = Field(None, description="The tube, uniform over the whole length (give this or segments).")
    segments: Annotated[list[SegmentConfig], Field(min_length=1)] | None = Field(
        None, description="The body as segments from the base to the tip (give this or tube); the length is their sum. "
        "At least one must be flexible.")
    coil_sets: list[CoilSetConfig] = Field(description="Coil sets, base to tip ([] for a passive tube driven by loads only).")
    field: FieldConfig = Field(description="MRI field.")
    gravity: GravityConfig = Field(description="Gravity and buoyancy.")

    @model_validator(mode="after")
    def _coils_inside(self):
        if (self.tube is None) == (self.segments is None):
            raise ValueError("give exactly one of tube (uniform) or segments")
        if self.segments is not None and all(sg.rigid for sg in self.segments):
            raise ValueError("segments: at least one segment must be flexible")
        L = self.length_mm
        names = set()
        for i, cs in enumerate(self.coil_sets):
            if not (0.0 <= cs.s_mm <= L):
                raise ValueError(f"coil_sets.{i}.s_mm = {cs.s_mm} lies outside the catheter [0, {L}] mm")
            if cs.s_mm - cs.length_mm / 2 < 0 or cs.s_mm + cs.length_mm / 2 > L:
                raise ValueError(f"coil_sets.{i} (s_mm ± length_mm/2) extends outside the catheter [0, {L}] mm")
            for c in cs.coils:
                if c.name in names:
                    raise ValueError(f"coil name '{c.name}' is used twice")
                names.add(c.name)
        return self

    @property
    def length_mm(self) -> float:
        return self.tube.length_mm if self.tube is not None else float(sum(sg.length_mm for sg in self.segments))

    def to_physics(self):
        """The physics-layer :class:`~mricath_cli.physics.Catheter`.

        A segmented body keeps a nominal ``tube`` (the first flexible segment's section and
        material over the whole length: the radius for the vision stages) and its ``segments``.
        """
        from .physics.catheter import Catheter, Coil, CoilSet, Segment, Tube

        segments = ()
        if self.tube is not None:
            t = self.tube
            tube = Tube(t.outer_diameter_mm, t.inner_diameter_mm, t.length_mm, t.youngs_modulus_mpa, t.shear_modulus)
        else:
            segments = tuple(Segment(sg.length_mm, sg.outer_diameter_mm, sg.inner_diameter_mm, sg.density_kg_per_mm3,
                                     None if sg.rigid else sg.youngs_modulus_mpa, None if sg.rigid else _shear_modulus(sg),
                                     sg.name) for sg in self.segments)
            t = next(sg for sg in self.segments if not sg.rigid)
            tube = Tube(t.outer_diameter_mm, t.inner_diameter_mm, self.length_mm, t.youngs_modulus_mpa, _shear_modulus(t))
        sets = tuple(
            CoilSet(cs.name, cs.s_mm, tuple(Coil(c.name, c.turns, c.area_mm2, tuple(c.axis_body)) for c in cs.coils),
                    cs.length_mm, cs.mass_kg, cs.wire_diameter_mm, cs.spread)
            for cs in self.coil_sets
        )
        g = self.gravity
        return Catheter(tube, sets, tuple(self.field.b0_t), tuple(g.direction), g.acceleration_mps2,
                        t.density_kg_per_mm3, g.fluid_density_kg_per_mm3, g.enabled, segments)


# ---------------------------------------------------------------------------------------
# PRB parameters (layouts or files) and model selection
# ---------------------------------------------------------------------------------------
class PRBParamsFile(Strict):
    """PRB parameters in YAML (e.g. ``configs/prb_3r_star_paper.yaml``, or the export of ``calibrate``).

    Give the stiffness either as the paper's (bend, twist) pairs per joint
    (``k_pairs_nmm_per_rad``) or per joint and axis (``stiffness_nmm_per_rad``).
    """

    name: str = Field("prb", description="Model label.")
    lengths_mm: list[PositiveFloat] = Field(description="Link lengths r_0..r_n, mm (n+1 values).")
    k_pairs_nmm_per_rad: list[PositiveFloat] | None = Field(None, description="Paper Table II reading: [k_b1, k_t1, k_b2, k_t2, …], N·mm/rad.")
    stiffness_nmm_per_rad: list[tuple[PositiveFloat, PositiveFloat, PositiveFloat]] | None = Field(
        None, description="Per joint (k_bend_x, k_bend_y, k_twist), N·mm/rad.")
    source: str = Field("", description="Where these parameters come from.")

    @model_validator(mode="after")
    def _one_stiffness(self):
        n = len(self.lengths_mm) - 1
        if n < 1:
            raise ValueError("lengths_mm needs at least 2 links (n ≥ 1 joints)")
        if (self.k_pairs_nmm_per_rad is None) == (self.stiffness_nmm_per_rad is None):
            raise ValueError("give exactly one of k_pairs_nmm_per_rad or stiffness_nmm_per_rad")
        if self.k_pairs_nmm_per_rad is not None and len(self.k_pairs_nmm_per_rad) != 2 * n:
            raise ValueError(f"k_pairs_nmm_per_rad needs 2n = {2 * n} values for {n} joints, got {len(self.k_pairs_nmm_per_rad)}")
        if self.stiffness_nmm_per_rad is not None and len(self.stiffness_nmm_per_rad) != n:
            raise ValueError(f"stiffness_nmm_per_rad needs n = {n} rows, got {len(self.stiffness_nmm_per_rad)}")
        return self

    def to_model(self):
        import numpy as np

        from .physics.prb import PRBModel

        if self.k_pairs_nmm_per_rad is not None:
            return PRBModel.from_pairs(self.lengths_mm, self.k_pairs_nmm_per_rad, self.name)
        return PRBModel(np.asarray(self.lengths_mm), np.asarray(self.stiffness_nmm_per_rad), self.name)


class RodOptions(Strict):
    """Options of the static Cosserat rod model (``model: {type: rod, rod: {...}}``; docs/rod.md).

    The rod takes E, G and the section from the catheter's tube; these options scale
    them, add intrinsic curvature or shear/extension, and tune the shooting solver.
    ``solver.max_iter`` caps the Newton iterations when ``max_iter`` is not given;
    ``solver.warm_start`` warm-starts along a currents trajectory (not over a load set).
    """

    youngs_scale: PositiveFloat = Field(1.0, description="Multiplies Young's modulus E (EI and EA).")
    shear_scale: PositiveFloat = Field(1.0, description="Multiplies the shear modulus G (GJ and κGA).")
    intrinsic_curvature_per_mm: Vec3 = Field((0.0, 0.0, 0.0), description="Unloaded curvature u* in the body frame, "
                                             "rad/mm: [κ_x, κ_y, twist rate] (a prototype that is not straight).")
    shearable: bool = Field(False, description="false: Kirchhoff rod (unshearable, inextensible); true: shear and extension.")
    shear_coefficient: PositiveFloat | None = Field(None, description="Timoshenko shear coefficient κ (shearable); "
                                                    "null: Cowper's value for a hollow circular section.")
    shear_stiffness_n: PositiveFloat | None = Field(None, description="Shear stiffness κGA in N (shearable); null: from κ, G, A.")
    extension_stiffness_n: PositiveFloat | None = Field(None, description="Extension stiffness EA in N (shearable); null: from E, A.")
    coil_spread: bool = Field(False, description="false: each coil set's couple and weight act at its centre (a point); "
                              "true: spread uniformly over the coil set's length_mm.")
    segments: Annotated[int, Field(ge=1, le=400)] = Field(16, description="Multiple-shooting segments: none longer than L/segments "
                                                          "(load points always start a new segment).")
    steps_per_segment: Annotated[int, Field(ge=1, le=1000)] = Field(4, description="Fixed RK4 steps per segment.")
    tol: PositiveFloat = Field(1e-10, description="Converged when the max-abs dimensionless shooting residual "
                               "≤ tol · max(1, max |n L²/EI|, |m L/EI|).")
    max_iter: Annotated[int, Field(ge=1)] | None = Field(None, description="Newton iterations per continuation step; null: solver.max_iter.")
    first_step_level: PositiveFloat = Field(1.0, description="Largest load solved without continuation, as the linear "
                                            "estimate of the bending angle (max |m| L/EI on the straight rod, or Σ|μ||B| L/EI, rad).")
    continuation_growth: Annotated[float, Field(gt=1.0)] = Field(4.0, description="Largest load ratio between continuation steps.")
    continuation_tol: PositiveFloat = Field(1e-6, description="Residual tolerance of the intermediate continuation steps.")
    max_step_rotation_rad: PositiveFloat = Field(1.5, description="A continuation step that turns any cross-section by more "
                                                 "than this is retried shorter (branch following).")
    check_stability: bool = Field(True, description="Flag equilibria of odd Morse index (sign of the shooting determinant) as invalid.")
    max_halvings: Annotated[int, Field(ge=0, le=50)] = Field(8, description="Times a failed continuation step may be "
                                                             "shortened before the case is reported unconverged.")
    fd_step: Annotated[float, Field(gt=0, le=1e-3)] = Field(1e-7, description="Relative finite-difference step of the shooting Jacobian.")

    @model_validator(mode="after")
    def _shear_only_if_shearable(self):
        if not self.shearable:
            for k in ("shear_coefficient", "shear_stiffness_n", "extension_stiffness_n"):
                if getattr(self, k) is not None:
                    raise ValueError(f"{k} needs shearable: true (the Kirchhoff rod is unshearable and inextensible)")
        return self


class ModelConfig(Strict):
    """Which model to run.

    ``type: prb`` with ``n`` and ``layout`` (``uniform``: the paper's n+1 equal links;
    ``centered``: half-length end links), or with ``params`` (a YAML from
    ``configs/`` or a ``params.h5`` from ``calibrate``). ``type: rod``: the Cosserat rod.
    """

    type: Literal["prb", "rod"] = Field("prb", description="prb or rod.")
    n: Annotated[int, Field(ge=1, le=200)] | None = Field(3, description="Number of spherical joints (prb).")
    layout: Literal["uniform", "centered", "coil_aware"] = Field("uniform", description="Baseline layout from the material (prb); coil_aware: centred with a piece boundary at every coil set and section boundary (docs/physics.md).")
    params: Path | None = Field(None, description="PRB parameters file (.yaml or params.h5); overrides n/layout.")
    rod: RodOptions = Field(default_factory=RodOptions, description="Rod-model options (type: rod).")


# ---------------------------------------------------------------------------------------
# Loads
# ---------------------------------------------------------------------------------------
class WrenchConfig(Strict):
    """A point wrench: force in N and torque in N·mm at an arc length."""

    s_mm: NonNegFloat | Literal["tip"] = Field(description="Arc length from the base, mm, or 'tip'.")
    force_n: Vec3 = Field((0.0, 0.0, 0.0), description="Force, N.")
    torque_nmm: Vec3 = Field((0.0, 0.0, 0.0), description="Torque, N·mm.")
    frame: Literal["world", "body"] = Field("world", description="world: fixed in the catheter frame; body: follows the body.")


class LoadGroupConfig(Strict):
    """A group of load cases: one wrench direction swept over values.

    The wrench of case v is ``v × direction`` ([f_x f_y f_z] in N, [τ_x τ_y τ_z] in N·mm
    per unit of v) applied at ``at``.
    """

    name: str = Field(description="Group name (e.g. coil_fx).")
    at: str | NonNegFloat = Field(description="'tip', 'coil_set' (the first set), 'coil_set:<name>', or an arc length in mm.")
    direction: tuple[float, float, float, float, float, float] = Field(description="Wrench per unit value: [f_x, f_y, f_z, τ_x, τ_y, τ_z].")
    values: list[float] | None = Field(None, description="Explicit values.")
    linspace: tuple[float, float, Annotated[int, Field(ge=1)]] | None = Field(None, description="[min, max, count] linearly spaced values.")
    frame: Literal["world", "body"] = Field("world", description="Frame of the wrench.")
    unit: str = Field("", description="Unit of the swept value (N or N·mm), for reports.")

    @model_validator(mode="after")
    def _values(self):
        if (self.values is None) == (self.linspace is None):
            raise ValueError("give exactly one of values or linspace")
        return self

    def count(self) -> int:
        """Number of values, without building them."""
        return len(self.values) if self.values is not None else int(self.linspace[2])

    def value_list(self) -> list[float]:
        if self.values is not None:
            return list(self.values)
        lo, hi, k = self.linspace
        return [lo + (hi - lo) * i / (k - 1) for i in range(k)] if k > 1 else [lo]


class LoadSetConfig(Strict):
    """A load set (e.g. ``configs/loads/table1.yaml``): groups of cases, each case applied alone."""

    name: str = Field("loads", description="Load-set name.")
    description: str = Field("", description="What the loads are and their frames and signs.")
    groups: list[LoadGroupConfig] = Field(description="Load groups.")
    group_weights: dict[str, NonNegFloat] = Field(default_factory=dict, description="Optional weight per group in calibration.")


class ScaledLoadSetConfig(Strict):
    """A load set written for one catheter (e.g. the paper's Table I for its prototype), rescaled to this one.

    Every group at a coil set of the reference catheter is repeated at every coil set of
    this catheter (named ``<group>:<set>``), a tip group stays at the tip, a group at an
    arc length moves with the length. Each wrench component is scaled so that it bends
    (or twists) this catheter as much as it bent the reference at its own point:
    forces by the slope compliance ∫₀ˢ (s − x)/EI, bending torques by ∫₀ˢ 1/EI, torques
    about the axis by ∫₀ˢ 1/GJ (the ratio reference / this catheter; for uniform tubes
    F' = F · (EI'/EI) (s/s')²). Gravity and coil masses are this catheter's own.
    """

    scaled_from: Path = Field(description="The load set (e.g. loads/table1.yaml).")
    reference_catheter: Path | CatheterConfig = Field(description="The catheter that load set was written for (e.g. catheter.yaml).")


# ---------------------------------------------------------------------------------------
# simulate
# ---------------------------------------------------------------------------------------
class LimitsConfig(Strict):
    """Bounds on the size of the work, so a typo (10⁸ load values, a 200000² image) fails in
    a second instead of running until memory or patience runs out. Raise one explicitly,
    e.g. ``--set limits.max_cases=1000000``, when the work is intended."""

    max_cases: Annotated[int, Field(ge=1)] = Field(100_000, description="Most load cases or time indices in one run, and values in one load group.")
    max_path_points: Annotated[int, Field(ge=1)] = Field(10_000, description="Most target points of an actuate path (circle or CSV).")
    max_particle_iterations: Annotated[int, Field(ge=1)] = Field(1_000_000, description="Most PSO particles × iterations of one calibration.")
    max_image_pixels: Annotated[int, Field(ge=1)] = Field(50_000_000, description="Most pixels (width × height) of an image read or rendered.")
    max_images: Annotated[int, Field(ge=1)] = Field(10_000, description="Most frames or board images in one experiment.")

    def check(self, n: int, key: str, source, field: str | None, what: str) -> None:
        """Raise a one-line :class:`InputError` when ``n`` exceeds the limit ``key``."""
        lim = getattr(self, key)
        if n > lim:
            raise InputError(source, field, f"{n:,} {what} exceed limits.{key} = {lim:,}; "
                             f"raise it with --set limits.{key}=N if the work is intended")


class SolverConfig(Strict):
    """Equilibrium-solver settings."""

    tol_residual_nmm: PositiveFloat = Field(1e-10, description="Residual tolerance (relative to max(1, ‖Q‖∞)), N·mm.")
    max_iter: Annotated[int, Field(ge=1)] = Field(60, description="Newton iterations per attempt.")
    restarts: Annotated[int, Field(ge=0)] = Field(3, description="Retries (continuation, perturbed starts) before reporting non-convergence.")
    warm_start: bool = Field(True, description="Along a currents trajectory, start each case from the previous solution (branch following).")
    seed: int = Field(0, description="Seed of the perturbed restarts.")


class ActuationConfig(Strict):
    """What drives the catheter: a currents trajectory and/or wrenches, or a load set."""

    currents_csv: Path | None = Field(None, description="CSV, one row per time index, one column '<coil>_a' per coil, in A.")
    currents_a: list[list[float]] | None = Field(None, description="Inline currents, rows of per-coil amps.")
    wrenches: list[WrenchConfig] = Field(default_factory=list, description="Wrenches applied in every case.")
    load_set: Path | ScaledLoadSetConfig | None = Field(None, description="A load-set YAML: one case per load (currents "
                                                        "zero); or {scaled_from, reference_catheter} to rescale one to this catheter.")


class OutputConfig(Strict):
    """What to sample."""

    n_samples: Annotated[int, Field(ge=2, le=100000)] = Field(101, description="Number of equally spaced arc lengths sampled.")


class SurfaceConfig(Strict):
    """A contact surface in the catheter frame (issue 12): a plane or a sphere, rigid or compliant."""

    type: Literal["plane", "sphere"] = Field(description="plane (point + normal) or sphere (centre + radius).")
    point_mm: Vec3 = Field(description="plane: a point on it; sphere: its centre, mm (catheter frame).")
    normal: NonZeroVec3 | None = Field(None, description="plane only: normal pointing into the free side (normalized).")
    radius_mm: PositiveFloat | None = Field(None, description="sphere only: radius, mm.")
    inside: bool | None = Field(None, description="sphere only: true when the catheter is inside (a chamber wall), false outside.")
    stiffness_n_per_mm: PositiveFloat | Literal["rigid"] = Field(
        description="Linear normal stiffness of the tissue, N/mm (force = stiffness × penetration), or 'rigid'.")

    @model_validator(mode="after")
    def _shape_fields(self):
        if self.type == "plane":
            if self.normal is None:
                raise ValueError("a plane needs normal (pointing into the free side)")
            if self.radius_mm is not None or self.inside is not None:
                raise ValueError("radius_mm and inside are for a sphere, not a plane")
        else:
            if self.radius_mm is None or self.inside is None:
                raise ValueError("a sphere needs radius_mm and inside (true: the catheter is inside it)")
            if self.normal is not None:
                raise ValueError("normal is for a plane, not a sphere")
        return self


class ContactConfig(Strict):
    """Tip contact with a surface (frictionless, unilateral); body contact elsewhere is reported."""

    surface: SurfaceConfig = Field(description="The contact surface.")
    friction_coefficient: NonNegFloat = Field(
        0.0, description="Coulomb μ at the tip (0: frictionless, the default). μ > 0: rigid surfaces; the cases are a "
                         "trajectory — a tip in contact sticks at the previous case's contact point or slips on the friction cone.")


class SimulateConfig(Strict):
    """``mricath simulate``: shapes of a model under a currents trajectory or loads."""

    catheter: Path | CatheterConfig = Field(description="Catheter YAML (path) or inline.")
    model: ModelConfig = Field(default_factory=ModelConfig, description="Model.")
    actuation: ActuationConfig = Field(default_factory=ActuationConfig, description="Currents and loads.")
    solver: SolverConfig = Field(default_factory=SolverConfig, description="Solver settings.")
    output: OutputConfig = Field(default_factory=OutputConfig, description="Sampling.")
    limits: LimitsConfig = Field(default_factory=LimitsConfig, description="Bounds on the size of the work.")
    contact: ContactConfig | None = Field(None, description="Tip contact with a surface (null: no surface).")


# ---------------------------------------------------------------------------------------
# compare and report (issue 5)
# ---------------------------------------------------------------------------------------
class CompareModelConfig(Strict):
    """One model of a comparison: a label and a model (uniform nR, params file or rod)."""

    label: str = Field(description="Label in tables and figures, e.g. 3R, 3R* (paper).")
    model: ModelConfig = Field(description="The model.")
    color: str | None = Field(None, description="Matplotlib colour for figures (default: the paper's red/blue/yellow/green, then others).")


class CompareFiguresConfig(Strict):
    """Figures of ``compare`` (paper Figs. 4–6)."""

    time_indices: list[Annotated[int, Field(ge=0)]] = Field(default_factory=lambda: [5, 11], description="Time indices drawn over the raw images (Fig. 6).")
    frames_dir: Path | None = Field(None, description="Directory of the experiment's raw frames (for the Fig. 6 overlays).")
    rig: Path | None = Field(None, description="rig.h5 from reconstruct (camera, mirror and registration) for the overlays.")
    enabled: bool = Field(True, description="Write figures.")


class CompareUncertaintyConfig(Strict):
    """Bootstrap over frames and paired sign-flip tests of the comparison metrics."""

    bootstrap: Annotated[int, Field(ge=100, le=100_000)] = Field(2000, description="Bootstrap resamples of the frames.")
    seed: Annotated[int, Field(ge=0)] = Field(0, description="Seed of the resamples and of the Monte Carlo sign flips (> 16 frames).")
    level: Annotated[float, Field(gt=0.5, lt=1.0)] = Field(0.95, description="Confidence level of the intervals.")
    tip_uncertainty_mm: PositiveFloat | None = Field(None, description="The measurement's tip-error bound u (mm): "
                                                     "widens each model's mean-error interval (clipped at 0); null: "
                                                     "from the shape set's per-point covariance, else 0.06 mm.")
    margin_mm: PositiveFloat | None = Field(None, description="Practical margin (mm): a ranking is significant only "
                                            "when the interval of the mean difference lies beyond ±margin; null: 2u.")


class CompareConfig(Strict):
    """``mricath compare``: models against measured shapes under the same currents (paper Sec. V-C)."""

    catheter: Path | CatheterConfig = Field(description="Catheter YAML (path) or inline.")
    measured: Path = Field(description="Measured shape set (from reconstruct, or any shape set with currents).")
    models: list[CompareModelConfig] = Field(min_length=1, description="Models to compare.")
    solver: SolverConfig = Field(default_factory=SolverConfig, description="Solver settings for the PRB models.")
    figures: CompareFiguresConfig = Field(default_factory=CompareFiguresConfig, description="Figures.")
    csv: Path | None = Field(None, description="Tidy CSV of the metrics (default: next to the artifact, .csv).")
    uncertainty: CompareUncertaintyConfig = Field(default_factory=CompareUncertaintyConfig,
                                                  description="Intervals of the metrics and paired tests between models.")
    contact: ContactConfig | None = Field(None, description="Tip contact: every model is simulated against this surface; "
                                          "with contact/normal_force_n in the measured set (e.g. a rod simulated with "
                                          "the same contact) each model's contact-force error is reported.")
    paper_solve_time_s: dict[str, float] = Field(default_factory=lambda: {"3R": 0.2093, "6R": 0.5761, "9R": 1.1957, "3R*": 0.2500},
                                                 description="The paper's average inverse-kinematics times (MATLAB) by label, shown only on the paper's prototype and only for the paper's models (nR: uniform n joints; 3R*: a 3-joint params file).")


class ReportConfig(Strict):
    """``mricath report``: one Markdown + HTML report of a run (tables, figures, provenance)."""

    title: str = Field("mricath report", description="Report title.")
    compare: Path | None = Field(None, description="compare.h5.")
    calibrate: list[Path] = Field(default_factory=list, description="params.h5 files from calibrate.")
    actuate: Path | None = Field(None, description="actuate.h5.")
    measured: Path | None = Field(None, description="Measured shape set (reconstruction summary).")
    identify: Path | None = Field(None, description="identified.h5 from identify (physical parameters with intervals, "
                                  "next to their truth when known).")
    extra_figures: list[Path] = Field(default_factory=list, description="More figures to include.")


# ---------------------------------------------------------------------------------------
# Loading with clear errors
# ---------------------------------------------------------------------------------------
class Yaml12Loader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):  # libyaml's parser when present (~10× faster)
    """PyYAML's safe loader with the YAML 1.2 core schema's scalars.

    YAML 1.1 (PyYAML's default) reads ``1e1`` as a string and ``yes``/``on`` as booleans;
    YAML 1.2 reads ``1e1`` as the number 10 and only ``true``/``false`` as booleans,
    ``0o17``/``0x1f`` as integers and ``017`` as 17.
    """


_CORE_TAGS = ("bool", "int", "float", "null")
Yaml12Loader.yaml_implicit_resolvers = {
    k: [r for r in v if r[0] not in {f"tag:yaml.org,2002:{t}" for t in _CORE_TAGS}]
    for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}
_YAML12 = {
    "bool": (r"^(?:true|True|TRUE|false|False|FALSE)$", "tTfF"),
    "null": (r"^(?:~|null|Null|NULL|)$", ["~", "n", "N", ""]),
    "int": (r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$", "-+0123456789"),
    "float": (r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$",
              "-+.0123456789"),
}
for _tag, (_rx, _first) in _YAML12.items():
    import re as _re

    Yaml12Loader.add_implicit_resolver(f"tag:yaml.org,2002:{_tag}", _re.compile(_rx), list(_first))


def _construct_int12(loader, node):
    v = loader.construct_scalar(node)
    return int(v, 0) if v[:2] in ("0o", "0x") else int(v, 10)


def _construct_float12(loader, node):
    v = loader.construct_scalar(node).lower()
    return float(v.replace(".inf", "inf").replace(".nan", "nan"))


Yaml12Loader.add_constructor("tag:yaml.org,2002:int", _construct_int12)
Yaml12Loader.add_constructor("tag:yaml.org,2002:float", _construct_float12)


def yaml_load(text: str) -> Any:
    """Parse YAML text with the YAML 1.2 core schema (see :class:`Yaml12Loader`)."""
    return yaml.load(text, Loader=Yaml12Loader)  # noqa: S506 (a SafeLoader subclass)


def _parse_value(text: str) -> Any:
    try:
        return yaml_load(text)
    except yaml.YAMLError:
        return text


def _field_models(model: type[BaseModel] | None, name: str) -> tuple[list[type[BaseModel]], bool]:
    """What field ``name`` of ``model`` accepts: (the config models among its types, whether a path);
    for a list field, those of its items."""
    info = model.model_fields.get(name) if model is not None else None
    if info is None:
        return [], False

    def members(t):
        if typing.get_origin(t) is Annotated:
            return members(typing.get_args(t)[0])
        if typing.get_origin(t) in (typing.Union, types.UnionType):
            return [m for a in typing.get_args(t) for m in members(a)]
        if typing.get_origin(t) is list:
            return members(typing.get_args(t)[0])
        return [t]

    ms = members(info.annotation)
    return [m for m in ms if isinstance(m, type) and issubclass(m, BaseModel)], any(m is Path for m in ms)


@dataclass
class Override:
    """One ``key.sub=value`` override as applied: its key path, the parsed value and, when it
    reached into a file the config references, that file (inlined for the run)."""

    text: str
    parts: list[str]
    value: Any
    into_file: Path | None = None


def apply_override(data: dict, dotted: str, source: str | os.PathLike, model: type[BaseModel] | None = None,
                   base_dir: Path | None = None, inlined: dict | None = None) -> Override:
    """Set ``key.sub.0.x=value`` in the raw config ``data`` (integers index lists).

    The value is typed as YAML 1.2 reads it (``1e1`` is a number, ``[1, 2]`` a list).
    Given the config's ``model`` and ``base_dir``, a key that continues past a field
    naming another config file (``catheter.tube.youngs_modulus_mpa=8`` where
    ``catheter: catheter.yaml``) reads that file, inlines it into ``data`` and sets the
    field inside it: the override applies to the run only, the file is not touched.
    ``inlined`` collects {key path: file} of every file so inlined (for the provenance
    and for resolving the paths inside it against its own directory).
    """
    if "=" not in dotted:
        raise InputError(source, dotted, "override must look like key.sub=value")
    key, val = dotted.split("=", 1)
    parts = [p for p in key.strip().split(".") if p]
    if not parts:
        raise InputError(source, dotted, "override must look like key.sub=value")
    inlined = {} if inlined is None else inlined
    d, m = data, model
    for i, p in enumerate(parts[:-1]):
        here = ".".join(parts[:i])
        if isinstance(d, list):
            if not p.isdigit() or int(p) >= len(d):
                raise InputError(source, key, f"'{p}' is not an index of the {len(d)}-item list at '{here}'")
            d = d[int(p)]
            continue
        models, takes_path = _field_models(m, p)
        if isinstance(d.get(p), str) and takes_path and models and base_dir is not None:
            ref = Path(d[p]) if Path(d[p]).is_absolute() else base_dir / d[p]
            d[p], _ = read_yaml(ref)
            inlined[".".join(parts[: i + 1])] = ref
            base_dir = ref.parent
        elif isinstance(d.get(p), str) and takes_path:
            raise InputError(source, key, f"'{'.'.join(parts[: i + 1])}' names a file ({d[p]}) whose fields cannot be set from here")
        if d.get(p) is None:
            d[p] = {}
        if not isinstance(d[p], (dict, list)):
            raise InputError(source, key, f"cannot set inside '{p}', which is not a mapping or list")
        d = d[p]
        m = models[0] if len(models) == 1 else None  # of a list field: the item model (the next part indexes it)
    last = parts[-1]
    value = _parse_value(val)
    if isinstance(d, list):
        if not last.isdigit() or int(last) >= len(d):
            raise InputError(source, key, f"'{last}' is not an index of a {len(d)}-item list")
        d[int(last)] = value
    else:
        d[last] = value
    into = [ref for k, ref in inlined.items() if parts[: len(k.split("."))] == k.split(".")]
    return Override(dotted, parts, value, into[-1] if into else None)


def read_yaml(path: str | os.PathLike) -> tuple[dict, str]:
    """Read a YAML mapping; returns (data, text). Errors name the file and line."""
    p = Path(path)
    if not p.exists():
        raise InputError(p, None, "file not found")
    if not p.is_file():
        raise InputError(p, None, "not a file")
    try:
        text = p.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(p, None, f"cannot be read as text ({type(e).__name__})")
    try:
        data = yaml_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else None
        prob = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise InputError(p, where, f"YAML syntax error: {prob}")
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise InputError(p, None, f"expected a YAML mapping at the top level, found {type(data).__name__}")
    return data, text


def _clean_loc(loc) -> tuple:
    """A pydantic error location without the union-member tags (``CatheterConfig``, ``lax-or-strict[…]``)."""
    return tuple(x for x in loc if not (isinstance(x, str) and ("[" in x or (x[:1].isupper() and x.endswith("Config")))))


def _fmt_loc(loc) -> str:
    return ".".join(str(x) for x in _clean_loc(loc)) or "(top level)"


def _wrong_member(x) -> bool:
    """A union member's type error for a mapping given (e.g. ``Input is not a valid path`` for an inline catheter)."""
    return isinstance(x.get("input"), dict) and x["type"].endswith("_type")


def validation_error(path, err: ValidationError) -> InputError:
    errs = err.errors()
    # a misspelt key also shows up as a missing field: name the unknown key first; of a union
    # (a path or an inline section), name the deepest problem (the one inside the section given)
    # (an inline section's own problem beats the "not a valid path" of the union's path reading)
    e = min(errs, key=lambda x: (x["type"] != "extra_forbidden", -len(_clean_loc(x["loc"])), _wrong_member(x)))
    loc = _fmt_loc(e["loc"]) if _clean_loc(e["loc"]) else None
    msg = e["msg"]
    typ = e["type"]
    if typ == "value_error":  # a validator's own sentence (it names the field inside the section)
        msg = msg.removeprefix("Value error, ")
    if typ == "extra_forbidden":
        msg = "unknown key"
    elif typ == "missing":
        msg = "required field is missing"
    inp = e.get("input")
    if typ not in ("missing", "extra_forbidden") and not isinstance(inp, (dict, list)):
        msg += f" (got {inp!r})"
    chosen = _clean_loc(e["loc"])
    # the other members of a union (e.g. the 'path' reading of an inline section) are not more problems
    more = sum(1 for x in errs if x is not e and _clean_loc(x["loc"]) != chosen[: len(_clean_loc(x["loc"]))])
    if more:
        msg += f" [and {more} more problem{'s' if more > 1 else ''}]"
    return InputError(path, loc, msg)


def _accepts(annotation) -> tuple[set[str], list]:
    """What a field's annotation takes: the scalar kinds among {"str", "num", "bool"} ("str" also for
    paths and string literals, all three for Any) and its other members (lists, tuples, dicts, config models)."""
    kinds, rest = set(), []

    def walk(t):
        origin = typing.get_origin(t)
        if origin is Annotated:
            walk(typing.get_args(t)[0])
        elif origin in (typing.Union, types.UnionType):
            for a in typing.get_args(t):
                walk(a)
        elif origin is Literal:
            kinds.update("bool" if isinstance(a, bool) else "str" if isinstance(a, str) else "num"
                         for a in typing.get_args(t))
        elif t is bool:
            kinds.add("bool")
        elif t in (int, float):
            kinds.add("num")
        elif t is Any or isinstance(t, typing.TypeVar):
            kinds.update(("str", "num", "bool"))
        elif t in (str, Path):
            kinds.add("str")
        elif t is not type(None):
            rest.append(t)

    walk(annotation)
    return kinds, rest


def _scalar_kind(v) -> str | None:
    return "bool" if isinstance(v, bool) else "num" if isinstance(v, (int, float)) else "str" if isinstance(v, str) else None


_KIND_TEXT = {"num": "a number", "bool": "true or false", "str": "text"}


def refuse_loose_scalars(annotation, value, loc: tuple = ()) -> tuple[tuple, str] | None:
    """The first scalar of ``value`` whose type ``annotation`` does not take as written: a number or a
    boolean in quotes (``"9.0"``, ``"off"``), a boolean for a number, a number for a boolean.

    pydantic's lax mode would coerce them (``"yes"`` → true); "a wrong type is an error".
    Returns (location, message) or None. Mappings are followed into the config models they fill.
    """
    kinds, rest = _accepts(annotation)
    got = _scalar_kind(value)
    if got is not None:
        if kinds and got not in kinds and not (got == "num" and "num" in kinds):
            want = " or ".join(_KIND_TEXT[k] for k in sorted(kinds))
            quoted = " (quotes make it text)" if got == "str" else ""
            return loc, f"expected {want}, got {value!r}{quoted}"
        return None
    for t in rest:
        origin, args = typing.get_origin(t), typing.get_args(t)
        if isinstance(value, list) and origin in (list, tuple) and args:
            for i, x in enumerate(value):
                item = args[0] if origin is list or (len(args) == 2 and args[1] is Ellipsis) else \
                    args[i] if i < len(args) else None
                hit = refuse_loose_scalars(item, x, loc + (i,)) if item is not None else None
                if hit:
                    return hit
            return None
        if isinstance(value, dict) and origin is dict and len(args) == 2:
            for k, x in value.items():
                hit = refuse_loose_scalars(args[1], x, loc + (k,))
                if hit:
                    return hit
            return None
        if isinstance(value, dict) and isinstance(t, type) and issubclass(t, BaseModel) \
                and set(value) <= set(t.model_fields):
            for k, x in value.items():
                hit = refuse_loose_scalars(t.model_fields[k].annotation, x, loc + (k,))
                if hit:
                    return hit
            return None
    return None


def _blame(e: InputError, source, overridden) -> InputError:
    """``e`` blamed on the override that set its field, if one did."""
    loc = (e.field or "").split(".")
    for parts, origin in reversed(list(overridden)):
        n = min(len(parts), len(loc))
        if parts[:n] == loc[:n]:
            return InputError(f"{origin} (applied to {source})", e.field, e.expected)
    return e


def parse_config(model: type[T], data: dict, source: str | os.PathLike,
                 overridden: list[tuple[list[str], str]] = ()) -> T:
    """Validate ``data``; an error in a field set by an override is blamed on that override.

    Scalars of the wrong type are refused before pydantic could coerce them
    (:func:`refuse_loose_scalars`); values outside their plausible range stop the run
    unless allowed (:func:`check_plausible`).
    """
    hit = refuse_loose_scalars(model, data)
    if hit:
        raise _blame(InputError(source, ".".join(map(str, hit[0])), hit[1]), source, overridden) from None
    try:
        check_plausible(model, data, source)
    except InputError as e:
        raise _blame(e, source, overridden) from None
    try:
        return model.model_validate(data)
    except ValidationError as err:
        raise _blame(validation_error(source, err), source, overridden) from None


def _override_sources(overrides: list[str] | None) -> list[tuple[str, str]]:
    """(override, where it came from): ``MRICATH_SET`` first, then the ``--set`` flags."""
    if overrides is None:
        return []
    env = [(x, f"MRICATH_SET '{x.strip()}'") for x in os.environ.get("MRICATH_SET", "").split(";") if x.strip()]
    return env + [(x, f"--set '{x}'") for x in overrides]


def load_config(model: type[T], path: str | os.PathLike, overrides: list[str] | None = None) -> tuple[T, str]:
    """Load and validate ``path`` as ``model``; returns (config, effective text).

    Paths inside are resolved relative to the file's directory. For a stage's top-level
    config, pass ``overrides`` (the ``--set`` flags, possibly empty): they win over
    ``MRICATH_SET``, which wins over the file (see :func:`apply_override`, which also
    reaches into referenced files). Nested files (``overrides=None``) take neither.
    With overrides, the effective text is the config after them, headed by a comment
    that lists them and the files they reached into (the artifact's provenance).
    A bad override is blamed on the override (``MRICATH_SET`` or ``--set``), not on the file.
    """
    data, text = read_yaml(path)
    ov = _override_sources(overrides)
    base = Path(path).parent
    inlined: dict[str, Path] = {}
    applied = [apply_override(data, o, f"{origin} (applied to {path})", model, base, inlined) for o, origin in ov]
    if ov:
        text = override_header(applied, inlined) + yaml.safe_dump(data, sort_keys=False, allow_unicode=True)
    try:
        cfg = parse_config(model, data, path, [(o.parts, origin) for o, (_, origin) in zip(applied, ov)])
    except InputError as e:  # a bad field inside a file an override reached into: name that file too
        hit = [k for k in inlined if e.field and (e.field == k or e.field.startswith(k + "."))]
        if not hit:
            raise
        raise InputError(f"{path} (with {inlined[hit[-1]]} and the overrides)", e.field, e.expected) from None
    for dotted, ref in inlined.items():  # paths inside an inlined file stay relative to that file
        sub = _walk(cfg, dotted.split("."))
        if isinstance(sub, BaseModel):
            resolve_paths(sub, ref.parent.resolve())
    resolve_paths(cfg, base)
    for o in applied:  # paths given on the command line stay relative to the current directory
        _set_cli_path(cfg, o.parts, o.value)
    return cfg, text


def override_header(applied: list[Override], inlined: dict[str, Path]) -> str:
    """YAML comment lines recording the overrides of a run and the files they reached into."""
    lines = [f"# override: {o.text}" + (f"  (into {o.into_file})" if o.into_file else "") for o in applied]
    lines += [f"# {k}: inlined from {p} (sha256 {_sha256(p)})" for k, p in inlined.items()]
    return "\n".join(lines) + "\n"


def _sha256(p: Path) -> str:
    import hashlib

    return hashlib.sha256(Path(p).read_bytes()).hexdigest()


def _walk(obj, parts: list[str]):
    for p in parts:
        obj = obj[int(p)] if isinstance(obj, list) else getattr(obj, p, None)
        if obj is None:
            return None
    return obj


def _set_cli_path(obj, parts: list[str], value) -> None:
    obj = _walk(obj, parts[:-1])
    if obj is None:
        return
    last = parts[-1]
    cur = getattr(obj, last, None) if isinstance(obj, BaseModel) else None
    if isinstance(cur, Path) and isinstance(value, str):
        object.__setattr__(obj, last, Path(value))
    elif isinstance(cur, list) and isinstance(value, list) and all(isinstance(x, Path) for x in cur) \
            and all(isinstance(x, str) for x in value):
        object.__setattr__(obj, last, [Path(x) for x in value])


def resolve_paths(obj: BaseModel, base: Path) -> None:
    """Make every relative Path field absolute-ish (joined to ``base``), recursively."""
    for name in type(obj).model_fields:
        v = getattr(obj, name)
        if isinstance(v, Path) and not v.is_absolute():
            object.__setattr__(obj, name, base / v)
        elif isinstance(v, BaseModel):
            resolve_paths(v, base)
        elif isinstance(v, list):
            if v and all(isinstance(x, Path) for x in v):
                object.__setattr__(obj, name, [x if x.is_absolute() else base / x for x in v])
            for x in v:
                if isinstance(x, BaseModel):
                    resolve_paths(x, base)


def load_catheter(ref: Path | CatheterConfig) -> tuple[CatheterConfig, Path | None]:
    """A catheter given inline or as a path."""
    if isinstance(ref, CatheterConfig):
        return ref, None
    cfg, _ = load_config(CatheterConfig, ref)
    return cfg, Path(ref)


def load_params_yaml(path: Path) -> PRBParamsFile:
    cfg, _ = load_config(PRBParamsFile, path)
    return cfg


def load_load_set(path: Path) -> LoadSetConfig:
    cfg, _ = load_config(LoadSetConfig, path)
    return cfg


# ---------------------------------------------------------------------------------------
# Sections owned by later stages (added by their issues)
# ---------------------------------------------------------------------------------------


# --- calibrate (issue 6) ---------------------------------------------------------------
class CalibratePointConfig(Strict):
    """A reference point of eq. (9a): an arc length with its weights α_i (position) and β_i (orientation)."""

    at: str | NonNegFloat = Field(description="'tip', 'coil_set', 'coil_set:<name>' or an arc length in mm.")
    name: str | None = Field(None, description="Label for reports (default: the value of 'at').")
    alpha: NonNegFloat = Field(1.0, description="α_i: weight of the position error ‖x − x̄‖ / r_total.")
    beta: NonNegFloat = Field(1.0, description="β_i: weight of the orientation error acos(|q·q̄|) / π.")

    @model_validator(mode="after")
    def _some_weight(self):
        if self.alpha == 0 and self.beta == 0:
            raise ValueError("alpha and beta are both 0: the point would not count")
        return self


class CalibrateParamsConfig(Strict):
    """The PRB parameters searched: n+1 link lengths (eq. 9b exact) and per-joint stiffness."""

    n: Annotated[int, Field(ge=1, le=50)] = Field(3, description="Number of spherical joints of the calibrated model.")
    name: str | None = Field(None, description="Label of the calibrated model (default '<n>R*').")
    min_link_mm: PositiveFloat = Field(0.1, description="Smallest allowed link length, mm (every link, r_0..r_n).")
    bend_nmm_per_rad: tuple[PositiveFloat, PositiveFloat] = Field((0.02, 50.0), description="[min, max] bending stiffness, N·mm/rad.")
    twist_nmm_per_rad: tuple[PositiveFloat, PositiveFloat] = Field((0.02, 50.0), description="[min, max] twist stiffness, N·mm/rad.")
    separate_bend_xy: bool = Field(False, description="Search bending about body x and y separately (else one k_bend per joint).")
    log_scale: bool = Field(True, description="Search the stiffness on a log scale between its bounds.")

    @model_validator(mode="after")
    def _bounds(self):
        for key in ("bend_nmm_per_rad", "twist_nmm_per_rad"):
            lo, hi = getattr(self, key)
            if not lo < hi:
                raise ValueError(f"{key}: min ({lo}) must be smaller than max ({hi})")
        return self


class EarlyStopConfig(Strict):
    """Stop the swarm when its best cost improves by less than ftol·(1 + |best|) for ``patience`` iterations."""

    ftol: NonNegFloat = Field(1e-6, description="Relative improvement of the best cost counted as no progress.")
    patience: Annotated[int, Field(ge=1)] = Field(30, description="Iterations without progress before stopping.")


class PolishConfig(Strict):
    """Local polish of the swarm's best particle (scipy)."""

    method: Literal["none", "gradient", "l-bfgs-b", "nelder-mead"] = Field(
        "gradient", description="none, gradient (bounded L-BFGS-B on the analytic gradient of eq. 9a, by the implicit "
        "derivative of eq. 8), nelder-mead (bounded simplex) or l-bfgs-b (batched finite-difference gradient).")
    max_iter: Annotated[int, Field(ge=1)] = Field(100, description="Iterations of the local method (nelder-mead: this × the dimension).")
    fd_step: Annotated[float, Field(gt=0, lt=0.1)] = Field(1e-5, description="Finite-difference step in the unit search cube (l-bfgs-b).")


class OptimizerConfig(Strict):
    """pyswarms GlobalBestPSO in the unit search cube (every parameter mapped to [0, 1])."""

    particles: Annotated[int, Field(ge=2, le=10000)] = Field(40, description="Swarm size.")
    iterations: Annotated[int, Field(ge=1, le=100000)] = Field(200, description="Largest number of PSO iterations.")
    seed: Annotated[int, Field(ge=0)] = Field(0, description="Seed of the initial swarm and of pyswarms's random draws (same seed → same result, bit for bit).")
    w: Annotated[float, Field(ge=0, le=2)] = Field(0.72, description="Inertia weight.")
    c1: Annotated[float, Field(ge=0, le=4)] = Field(1.49, description="Cognitive coefficient.")
    c2: Annotated[float, Field(ge=0, le=4)] = Field(1.49, description="Social coefficient.")
    boundary: Literal["nearest", "reflective", "shrink", "intermediate"] = Field(
        "nearest", description="pyswarms boundary handling that keeps particles physical (no periodic wrap-around).")
    velocity_clamp: Annotated[float, Field(gt=0, le=1)] | None = Field(0.25, description="Largest |velocity| per dimension (unit cube); null: none.")
    seed_layouts: list[Literal["uniform", "centered"]] = Field(
        ["uniform", "centered"], description="Baseline layouts put in the initial swarm (one particle each); [] for a purely random start.")
    early_stop: EarlyStopConfig = Field(default_factory=EarlyStopConfig, description="Early stopping.")
    polish: PolishConfig = Field(default_factory=PolishConfig, description="Local polish of the best particle.")
    warm_start: bool = Field(True, description="Start each particle's equilibria from its own previous iterate's (else straight).")
    early_reject: bool = Field(True, description="Skip a particle's remaining cases once its partial objective reaches its personal best (the swarm moves the same).")
    spread_seeds: Annotated[int, Field(ge=0, le=64)] = Field(0, description="Further PSO seeds (seed+1, …) run and polished to report the spread of the estimates next to the intervals.")


class CalibrateSolverConfig(Strict):
    """Equilibrium-solver settings inside the objective (all particles × loads in one batched call)."""

    tol_residual_nmm: PositiveFloat = Field(1e-9, description="Residual tolerance (relative to max(1, ‖Q‖∞)), N·mm.")
    max_iter: Annotated[int, Field(ge=1)] = Field(30, description="Newton iterations per attempt.")
    restarts: Annotated[int, Field(ge=0)] = Field(1, description="Retries of unconverged cases.")
    seed: int = Field(0, description="Seed of the solver's perturbed restarts.")
    penalty: Annotated[float, Field(ge=1)] = Field(10.0, description="Cost of a non-converged particle/load: this factor × the largest possible eq. (9a) term of that load.")


class ReferenceConfig(Strict):
    """Reference deflections: a model (the rod by default) computed once and cached by hash, or measured shapes."""

    model: ModelConfig = Field(default_factory=lambda: ModelConfig(type="rod"), description="Reference model (rod, or a fine PRB).")
    solver: SolverConfig = Field(default_factory=SolverConfig, description="Solver settings of the reference model.")
    measured: Path | None = Field(None, description="A shape set from 'mricath reconstruct' (with its currents) used as the reference instead.")
    cache: Path | None = Field(None, description="reference.h5 path (default: next to the params output).")
    recompute: bool = Field(False, description="Recompute even when the cached reference matches.")


class ComparisonModelConfig(Strict):
    """A model compared side by side with the calibrated one."""

    name: str = Field(description="Label in the comparison table.")
    model: ModelConfig = Field(description="The model (a layout, or params from a file).")


class ComparisonConfig(Strict):
    """Side-by-side comparison on the same reference and loads."""

    uniform_baseline: bool = Field(True, description="Include the uniform nR baseline of the calibrated n.")
    models: list[ComparisonModelConfig] = Field(default_factory=list, description="Further models (e.g. the paper's 3R*).")


class CalibrateConfig(Strict):
    """``mricath calibrate``: PSO of the PRB parameters against a reference (paper Sec. IV, eq. 9)."""

    catheter: Path | CatheterConfig = Field(description="Catheter YAML (path) or inline.")
    loads: Path | LoadSetConfig | ScaledLoadSetConfig | None = Field(
        None, description="Load set (e.g. loads/table1.yaml), inline, or {scaled_from, reference_catheter} (the Table I "
        "scheme for any catheter); not with reference.measured.")
    group_weights: dict[str, NonNegFloat] = Field(default_factory=dict, description="Per-group weights; override the load set's group_weights.")
    points: Annotated[list[CalibratePointConfig], Field(min_length=1)] | None = Field(
        None, description="Reference points P of eq. (9a); null: every coil set's centre and the tip.")
    params: CalibrateParamsConfig = Field(default_factory=CalibrateParamsConfig, description="Searched parameters and bounds.")
    reference: ReferenceConfig = Field(default_factory=ReferenceConfig, description="Reference deflections.")
    optimizer: OptimizerConfig = Field(default_factory=OptimizerConfig, description="Particle swarm.")
    solver: CalibrateSolverConfig = Field(default_factory=CalibrateSolverConfig, description="Solver inside the objective.")
    comparison: ComparisonConfig = Field(default_factory=ComparisonConfig, description="Side-by-side comparison.")
    limits: LimitsConfig = Field(default_factory=LimitsConfig, description="Bounds on the size of the work.")


# --- actuate (issue 5) -----------------------------------------------------------------
class CirclePathConfig(Strict):
    """A circle of tip targets (paper Fig. 2): c + ρ (cos φ e1 + sin φ e2) in the plane ⟂ ``normal``.

    e1 is the catheter-frame x axis projected onto the plane (y if x is nearly normal),
    e2 = normal × e1; φ_k = start_angle_rad + 2π·turns·k/n_points.
    """

    center_mm: Vec3 = Field(description="Centre of the circle in the catheter frame, mm (e.g. [0, 15, 99]).")
    radius_mm: PositiveFloat = Field(description="Radius, mm.")
    normal: NonZeroVec3 = Field((0.0, 0.0, 1.0), description="Normal of the circle's plane (default: the catheter axis z).")
    n_points: Annotated[int, Field(ge=1, le=100000)] = Field(36, description="Number of target points.")
    start_angle_rad: float = Field(0.0, description="Angle of the first point from e1, rad.")
    turns: PositiveFloat = Field(1.0, description="Number of turns (a full turn does not repeat its first point).")


class ActuatePathConfig(Strict):
    """The target tip path: a circle or a CSV of tip positions (columns x_mm, y_mm, z_mm).

    ``match: position`` drives the full 3-D tip position to each target.
    ``match: in_plane`` matches only the components in the plane ⟂ ``normal`` (the
    circle's plane by default) and leaves the height along the normal free: the coil
    set makes no torque about B0, so the reachable tips form a 2-D surface and a
    general 3-D curve lies off it (see docs/actuate.md).
    """

    circle: CirclePathConfig | None = Field(None, description="A circle of targets.")
    csv: Path | None = Field(None, description="CSV of targets, one row per point, columns x_mm, y_mm, z_mm (catheter frame).")
    match: Literal["position", "in_plane"] = Field("position", description="position: all three components; in_plane: the projection onto the plane ⟂ normal.")
    normal: Vec3 | None = Field(None, description="Plane normal for match: in_plane (default: the circle's normal; required for a CSV).")

    @model_validator(mode="after")
    def _one_source(self):
        if (self.circle is None) == (self.csv is None):
            raise ValueError("give exactly one of circle or csv")
        if self.normal is not None:
            try:
                _nonzero_vec(self.normal)
            except ValueError as e:
                raise ValueError(f"normal: {e}") from None
        if self.match == "in_plane" and self.csv is not None and self.normal is None:
            raise ValueError("match: in_plane with a csv path needs a plane normal")
        return self


class ActuateSolverConfig(Strict):
    """Damped Newton on the currents (implicit-function derivative of eq. 8)."""

    max_current_a: PositiveFloat = Field(0.3, description="Current limit |u_k| ≤ max_current_a on every coil, A.")
    tol_mm: PositiveFloat = Field(1e-8, description="Iterate until the matched tip residual is below this, mm.")
    reach_tol_mm: PositiveFloat = Field(1e-6, description="A point counts as reached when its residual is ≤ this, mm.")
    max_iter: Annotated[int, Field(ge=1, le=10000)] = Field(60, description="Newton iterations per point.")
    damping: NonNegFloat = Field(1e-3, description="Initial Levenberg–Marquardt damping, relative to the largest squared singular value of dx/du.")
    current_regularization: Annotated[float, Field(ge=0, le=1)] = Field(
        1.0, description="Gain of the pull towards the smallest current norm inside the null space of dx/du (0: off); it leaves the tip in place.")
    max_step_a: PositiveFloat = Field(0.05, description="Largest change of any current in one Newton step, A.")
    approach_steps: Annotated[int, Field(ge=0, le=1000)] = Field(8, description="Continuation sub-targets from the starting tip to the first point.")
    warm_start: bool = Field(True, description="Start each point from the previous point's currents and shape (branch following).")
    initial_currents_a: list[float] | None = Field(None, description="Starting currents (one per coil), A; default zero.")
    fd_step_a: PositiveFloat = Field(1e-6, description="Forward finite-difference step of dx/du for models without an analytic derivative (rod), A.")
    surrogate: ModelConfig | None = Field(None, description="PRB model inverted first (analytic derivative) to predict the currents "
                                          "of every point; default for the rod: {type: prb, n: 10, layout: centered}; none for a PRB.")

    @model_validator(mode="after")
    def _tols(self):
        if self.tol_mm > self.reach_tol_mm:
            raise ValueError(f"tol_mm ({self.tol_mm}) must not exceed reach_tol_mm ({self.reach_tol_mm})")
        return self


class ActuateOutputConfig(Strict):
    """What ``actuate`` writes next to its artifact."""

    currents_csv: bool = Field(True, description="Write <out>_currents.csv (columns <coil>_a), readable by `mricath simulate`.")
    figures: bool = Field(True, description="Write <out>_fig2.png (tip paths) and <out>_fig3.png (tip errors, with evaluate_models).")
    replay: bool = Field(True, description="Re-simulate the inverted model from zero currents along the approach and the path, "
                         "and report points that settle on another equilibrium branch.")


class ContactForceTargetConfig(Strict):
    """``actuate`` target of issue 12: press the tip on a surface with a normal force at each path point."""

    surface: SurfaceConfig = Field(description="The contact surface; every path point must lie on it.")
    force_n: PositiveFloat = Field(description="Target normal force of the tip on the surface at every point, N.")
    free_tangent: NonZeroVec3 | None = Field(
        None, description="A tangent direction along which the tip position is left free (a line of lesions at constant "
                          "force); null: match the whole point (often not reachable: the coil torque is ⟂ B0).")
    tol_force_rel: PositiveFloat = Field(1e-9, description="Converged when |λ − F| ≤ tol_force_rel · F (and the point within solver.reach_tol_mm).")

    @model_validator(mode="after")
    def _tangent_in_the_plane(self):
        if self.free_tangent is not None and self.surface.type == "plane" and self.surface.normal is not None:
            t, n = (tuple(x / math.hypot(*v) for x in v) for v in (self.free_tangent, self.surface.normal))
            if math.hypot(t[1] * n[2] - t[2] * n[1], t[2] * n[0] - t[0] * n[2], t[0] * n[1] - t[1] * n[0]) < 1e-6:
                raise ValueError(f"free_tangent {list(self.free_tangent)} lies along the surface normal "
                                 f"{list(self.surface.normal)}: give a direction in the plane")
        return self


class ActuateConfig(Strict):
    """``mricath actuate``: currents that drive a model's tip along a path (paper Figs. 2–3)."""

    catheter: Path | CatheterConfig = Field(description="Catheter YAML (path) or inline.")
    model: ModelConfig = Field(default_factory=ModelConfig, description="The model inverted (PRB or rod).")
    path: ActuatePathConfig = Field(description="Target tip path.")
    wrenches: list[WrenchConfig] = Field(default_factory=list, description="Wrenches applied at every point (e.g. a contact force).")
    solver: ActuateSolverConfig = Field(default_factory=ActuateSolverConfig, description="Inverse solver.")
    equilibrium: SolverConfig = Field(default_factory=SolverConfig, description="Forward (equilibrium) solver; warm_start also applies to evaluate_models.")
    evaluate_models: list[ModelConfig] = Field(default_factory=list, description="Models simulated under the computed currents and compared with the inverted model's tip (Figs. 2–3).")
    output: ActuateOutputConfig = Field(default_factory=ActuateOutputConfig, description="Side outputs.")
    limits: LimitsConfig = Field(default_factory=LimitsConfig, description="Bounds on the size of the work.")
    contact_force: ContactForceTargetConfig | None = Field(
        None, description="Currents for a target tip contact force at the path points (the PRB model, or the rod from "
                          "the solver.surrogate PRB's currents); the evaluated models are simulated against the same surface.")


# --- synth / reconstruct (issue 4) ---------------------------------------------------------
class BoardConfig(Strict):
    """A calibration board: a checkerboard of nx × ny inner corners (exactly one of them odd, so the
    colours fix the IDs), or a ChArUco board (``type: charuco``: ArUco markers in the white squares
    give every corner its ID; any nx, ny)."""

    nx: Annotated[int, Field(ge=3)] = Field(8, description="Inner corners along the board's x (i) axis.")
    ny: Annotated[int, Field(ge=3)] = Field(5, description="Inner corners along the board's y (j) axis.")
    square_mm: PositiveFloat = Field(4.5, description="Square size, mm.")
    margin_mm: NonNegFloat = Field(3.0, description="White plate margin around the outer squares, mm.")
    type: Literal["chessboard", "charuco"] = Field("chessboard", description="chessboard, or charuco (OpenCV's layout: (nx + 1) × (ny + 1) squares, square (0, 0) black, markers in the white squares).")
    marker_mm: PositiveFloat | None = Field(None, description="ChArUco: the ArUco markers' side, mm (< square_mm).")
    dictionary: str = Field("DICT_4X4_50", description="ChArUco: the ArUco dictionary, an OpenCV name DICT_{4..7}X{4..7}_{50,100,250,1000}.")

    @model_validator(mode="after")
    def _parity(self):
        if self.type == "charuco":
            import re

            m = re.fullmatch(r"DICT_([4-7])X\1_(50|100|250|1000)", self.dictionary)
            if m is None:
                raise ValueError(f"dictionary {self.dictionary!r}: expected an OpenCV ArUco dictionary DICT_NXN_M, N in 4..7, M in 50, 100, 250, 1000")
            if self.marker_mm is None or self.marker_mm >= self.square_mm:
                raise ValueError(f"marker_mm ({self.marker_mm}) must be given and smaller than square_mm ({self.square_mm}) for a charuco board")
            n_markers = (self.nx + 1) * (self.ny + 1) // 2
            if n_markers > int(m.group(2)):
                raise ValueError(f"a {self.nx + 1}×{self.ny + 1}-square charuco board needs {n_markers} markers, more than {self.dictionary} has")
            return self
        if (self.nx % 2) == (self.ny % 2):
            raise ValueError(f"exactly one of nx ({self.nx}) and ny ({self.ny}) must be odd, so that the corner IDs are unique")
        return self

    def to_vision(self):
        from .vision.render import Board

        if self.type == "charuco":
            return Board(self.nx, self.ny, self.square_mm, self.margin_mm, "charuco", float(self.marker_mm), self.dictionary)
        return Board(self.nx, self.ny, self.square_mm, self.margin_mm)

    def key_doc(self) -> dict:
        """The fields that shape the board, for the rig-reuse key (a chessboard's as before ChArUco existed)."""
        return self.model_dump(mode="json", exclude=set() if self.type == "charuco" else {"type", "marker_mm", "dictionary"})


class BoardFrameConfig(Strict):
    """A board pose in the catheter frame: its x and y axes (y is orthogonalised) and the origin (corner (0, 0))."""

    x_axis: NonZeroVec3 = Field(description="Board x axis (along corner index i) in the catheter frame.")
    y_axis: NonZeroVec3 = Field(description="Board y axis (along corner index j) in the catheter frame.")
    origin_mm: Vec3 = Field(description="Corner (0, 0) in the catheter frame, mm.")

    def rotation(self):
        import numpy as np

        x = np.asarray(self.x_axis, float)
        y = np.asarray(self.y_axis, float)
        if np.linalg.norm(x) == 0 or np.linalg.norm(np.cross(x, y)) == 0:
            raise ValueError("x_axis and y_axis must be non-zero and not parallel")
        x = x / np.linalg.norm(x)
        y = y - (y @ x) * x
        y = y / np.linalg.norm(y)
        return np.column_stack([x, y, np.cross(x, y)])


class SynthCameraConfig(Strict):
    """The true camera of a synthetic rig (pinhole + optional distortion), placed in the catheter frame."""

    focal_mm: PositiveFloat = Field(301.2, description="True focal length, mm (a nominal 300 mm lens, +0.4 %).")
    pixel_mm: PositiveFloat = Field(0.005, description="Pixel pitch, mm.")
    width_px: Annotated[int, Field(ge=16)] = Field(1500, description="Image width, px.")
    height_px: Annotated[int, Field(ge=16)] = Field(1200, description="Image height, px.")
    principal_offset_px: tuple[float, float] = Field((8.0, -5.0), description="Principal point minus the image centre, px.")
    distortion: tuple[float, float, float, float, float] = Field((0.0, 0.0, 0.0, 0.0, 0.0), description="OpenCV k1, k2, p1, p2, k3.")
    position_mm: Vec3 = Field((-61.5, -6000.0, 45.0), description="Camera centre in the catheter frame, mm (6 m away, looking along +y = B0).")
    look_at_mm: Vec3 = Field((-61.5, 0.0, 45.0), description="Point the optical axis passes through, catheter frame, mm.")
    up: NonZeroVec3 = Field((0.0, 0.0, -1.0), description="Image 'up' direction in the catheter frame (−z: the catheter hangs down).")
    roll_deg: float = Field(0.25, description="Roll about the optical axis, degrees.")


class SynthMirrorConfig(Strict):
    """The planar mirror, in the catheter frame."""

    center_mm: Vec3 = Field((-77.0, 1.0, 45.0), description="Centre of the mirror rectangle, mm.")
    normal: NonZeroVec3 = Field((1.0, -1.02, 0.0), description="Mirror normal (towards the catheter and camera); ~45° to the optical axis.")
    width_mm: PositiveFloat = Field(172.0, description="Width of the mirror (horizontal), mm.")
    height_mm: PositiveFloat = Field(132.0, description="Height of the mirror (along the catheter), mm.")
    reflectance: Annotated[float, Field(gt=0, le=1)] = Field(0.9, description="Reflectance (first-surface mirror).")


class SceneConfig(Strict):
    """Appearance of the synthetic scene (8-bit digital numbers before noise); see vision.render.Scene."""

    background_dn: NonNegFloat = Field(140.0, description="Mean tank background.")
    mirror_background_dn: NonNegFloat = Field(150.0, description="Mean background seen in the mirror (before reflectance).")
    texture_dn: NonNegFloat = Field(12.0, description="Standard deviation of the smooth background texture.")
    tube_dn: NonNegFloat = Field(30.0, description="Tube base level.")
    tube_shade_dn: NonNegFloat = Field(28.0, description="Lambert shading amplitude of the tube.")
    specular_dn: NonNegFloat = Field(16.0, description="Specular stripe amplitude.")
    coil_dn: NonNegFloat = Field(14.0, description="Coil band base level.")
    coil_band_mm: NonNegFloat = Field(6.0, description="Visible length of the coil band, centred on the coil set, mm.")
    mount_dn: NonNegFloat = Field(215.0, description="Base mount (bright block) level.")
    mount_half_mm: tuple[PositiveFloat, PositiveFloat] = Field((9.0, 9.0), description="Half sizes of the mount block in x, y, mm.")
    mount_height_mm: PositiveFloat = Field(14.0, description="Height of the mount block above the base, mm.")
    blur_sigma_px: NonNegFloat = Field(0.9, description="Gaussian PSF sigma, px.")
    read_noise_dn: NonNegFloat = Field(0.6, description="Read noise, DN.")
    gain_e_per_dn: NonNegFloat = Field(80.0, description="Electrons per DN (Poisson shot noise); 0 disables shot noise.")
    supersample: Annotated[int, Field(ge=1, le=6)] = Field(2, description="Supersampling factor per axis.")
    clutter_count: Annotated[int, Field(ge=0, le=10000)] = Field(0, description="Dark clutter items (blobs; every third a thin curved line) in the tank and mirror backgrounds; 0: none.")
    clutter_dn: NonNegFloat = Field(0.0, description="Depth of the clutter below the background, DN.")
    clutter_size_px: PositiveFloat = Field(20.0, description="Typical clutter size, px (blobs 0.25–2.5 × this across, lines 0.15–0.4 × this wide).")
    tip_cap_mm: NonNegFloat = Field(0.0, description="Length of the rounded tip cap, mm (0: a flat cut; the tube radius: a hemisphere); the centreline ends at the apex.")
    highlight_dn: NonNegFloat = Field(0.0, description="A specular highlight stripe along the tube's axis, DN above the tube (0: none).")
    highlight_width: PositiveFloat = Field(0.22, description="Half-width of the highlight stripe as a fraction of the tube's radius.")
    highlight_offset: float = Field(0.35, ge=-1, le=1, description="Offset of the highlight stripe's centre from the tube's axis, fraction of the radius.")
    wire_mm: NonNegFloat = Field(0.0, description="A guide wire protruding this far straight out of the tip, mm (0: none).")
    wire_radius_mm: PositiveFloat = Field(0.3, description="Radius of the guide wire, mm.")
    bulb_radius_mm: NonNegFloat = Field(0.0, description="A spherical tip bulb of this radius, mm (0: none).")
    bulb_overhang_mm: NonNegFloat = Field(0.0, description="How far the bulb reaches past the centreline's end, mm.")
    bubble_radius_mm: NonNegFloat = Field(0.0, description="An air bubble on the tube's edge near the tip, radius mm (0: none).")
    bubble_s_mm: NonNegFloat = Field(0.0, description="The bubble's distance from the tip along the tube, mm.")
    distractor: tuple[Vec3, Vec3, PositiveFloat] | None = Field(None, description="A second dark tube in the scene: its two ends (catheter frame, mm) and radius mm.")

    def to_vision(self):
        from .vision.render import Scene

        d = self.model_dump()
        d.pop("coil_band_mm")
        d["distractor"] = () if self.distractor is None else (tuple(self.distractor[0]), tuple(self.distractor[1]), self.distractor[2])
        d["mount_half_mm"] = tuple(d["mount_half_mm"])
        return Scene(**d)


class SynthBoardPoseConfig(Strict):
    """A calibration-board pose: a tilt from the orientation facing both the camera and the mirror, and its centre."""

    tilt_deg: Vec3 = Field((0.0, 0.0, 0.0), description="Rotation vector (degrees, catheter frame) applied to the facing orientation.")
    center_mm: Vec3 = Field(description="Board centre in the catheter frame, mm.")


class SynthDisturbedBoardConfig(Strict):
    """A bad calibration image: during this exposure the mirror was knocked (tilted about its horizontal axis)."""

    index: Annotated[int, Field(ge=0)] = Field(description="Index of the calibration pose (0-based).")
    mirror_tilt_deg: float = Field(description="Tilt of the mirror for this image only, degrees.")


class SynthCalibrationConfig(Strict):
    """Calibration images: a board in several poses, plus the registration board in its fixture."""

    board: BoardConfig = Field(default_factory=BoardConfig, description="The board.")
    poses: list[SynthBoardPoseConfig] = Field(description="Board poses (one image each); at least 3.", min_length=3)
    registration: BoardFrameConfig = Field(description="The registration board's pose in the catheter frame (the fixture on the base mount).")
    disturbed: list[SynthDisturbedBoardConfig] = Field(default_factory=list, description="Bad board images: the mirror view rendered through a mirror tilted for that image only.")


class SynthOutputConfig(Strict):
    """Where and how ``synth`` writes the experiment."""

    dir: Path = Field(Path("sample_data"), description="Output directory (relative to the config file).")
    render_step_mm: PositiveFloat = Field(0.75, description="Centreline resampling step for rendering, mm.")
    write_currents_csv: bool = Field(True, description="Write currents.csv (the trajectory) into the output directory.")


class TankWallConfig(Strict):
    """A flat tank wall between the camera (in air) and the water: ``synth`` renders through it and
    ``reconstruct`` calibrates and triangulates through it, with exact refraction at both faces."""

    distance_mm: PositiveFloat = Field(description="Distance from the camera centre to the wall's outer face, along its normal, mm.")
    thickness_mm: NonNegFloat = Field(description="Glass (or acrylic) thickness, mm.")
    n_glass: Annotated[float, Field(ge=1.0, le=3.0)] = Field(description="Refractive index of the wall (glass ≈ 1.52, acrylic ≈ 1.49).")
    n_water: Annotated[float, Field(ge=1.0, le=3.0)] = Field(description="Refractive index of the tank's liquid (water ≈ 1.333).")
    tilt_deg: tuple[Annotated[float, Field(ge=-60.0, le=60.0)], Annotated[float, Field(ge=-60.0, le=60.0)]] = Field((0.0, 0.0), description="Tilt of the wall's normal from the optical axis about the camera's x and y axes, degrees.")

    def to_vision(self):
        from .vision.refraction import wall_from_tilt

        return wall_from_tilt(self.distance_mm, self.thickness_mm, self.n_glass, self.n_water, self.tilt_deg)


class SynthConfig(Strict):
    """``mricath synth``: a synthetic catadioptric experiment with exact ground truth."""

    seed: int = Field(4, description="Seed of the textures and the sensor noise.")
    truth: SimulateConfig = Field(description="Ground-truth shapes: catheter, model (the rod, perturbed), actuation (currents), solver.")
    camera: SynthCameraConfig = Field(default_factory=SynthCameraConfig, description="True camera.")
    mirror: SynthMirrorConfig = Field(default_factory=SynthMirrorConfig, description="True mirror.")
    scene: SceneConfig = Field(default_factory=SceneConfig, description="Appearance and sensor.")
    calibration: SynthCalibrationConfig = Field(description="Calibration and registration images.")
    tank_wall: TankWallConfig | None = Field(None, description="Render through a flat tank wall into water (refraction); null: none.")
    output: SynthOutputConfig = Field(default_factory=SynthOutputConfig, description="Output.")
    limits: LimitsConfig = Field(default_factory=LimitsConfig, description="Bounds on the size of the work.")


class ReconCameraConfig(Strict):
    """What is known of the camera before calibration (long lens: fix what cannot be observed)."""

    focal_mm: PositiveFloat = Field(300.0, description="Nominal focal length, mm.")
    pixel_mm: PositiveFloat = Field(0.005, description="Pixel pitch, mm.")
    principal_point_px: tuple[float, float] | None = Field(None, description="Principal point, px; null: the image centre (fixed).")
    estimate_focal: bool = Field(False, description="Refine the focal length (weakly observable at 6 m; registration absorbs it).")
    estimate_k1: bool = Field(True, description="Refine the first radial distortion coefficient k1 (its 1σ is reported); it is fixed at 0 again when the boards do not determine it (|k1| < 3σ).")
    estimate_k2: bool | None = Field(None, description="Refine k2 too; null: when the board corners reach far enough from the image centre and the estimate is significant (|k2| ≥ 3σ); true: always.")


class IntrinsicsConfig(Strict):
    """Lens calibration from direct (mirror-free) photos of a board, e.g. taken once in the lab."""

    images: list[Path] | str = Field(description="Photos of the board seen directly (one board each): a list, or a glob pattern.")
    board: BoardConfig = Field(description="The board of these photos (often larger than the rig's).")
    estimate_k2: bool = Field(False, description="Refine k2 as well as k1.")


class ReconCalibrationConfig(Strict):
    """Rig calibration from board images (seen directly and in the mirror)."""

    images: list[Path] | str = Field(description="Board images: a list, or a glob pattern relative to the config file.")
    board: BoardConfig = Field(default_factory=BoardConfig, description="The board.")
    intrinsics: IntrinsicsConfig | None = Field(None, description="Lens intrinsics (f, k1[, k2]) from direct photos, then held fixed in the rig calibration; null: estimated with the rig (camera.estimate_*).")


class RegistrationConfig(Strict):
    """Registration to the catheter frame by a fiducial board held in a fixture on the base mount."""

    image: Path = Field(description="Image of the registration board (direct and mirrored).")
    board_in_catheter: BoardFrameConfig = Field(description="The board's pose in the catheter frame (from the fixture drawing).")
    reference_frame: Annotated[int, Field(ge=0)] | None = Field(0, description="Frame index with zero currents used as a registration check (null: none).")


class ReconFramesConfig(Strict):
    """The experiment's frames (images, or a video) and currents."""

    images: list[Path] | str | None = Field(None, description="Frames in time order: a list, or a glob pattern relative to the config file.")
    video: Path | None = Field(None, description="Instead of images: a video (.mp4, .avi; read with OpenCV), mapped to the time indices by frame_map_csv or fps.")
    frame_map_csv: Path | None = Field(None, description="Video frame number (column 'frame', 0-based) of each time index, one row per row of currents_csv.")
    fps: PositiveFloat | None = Field(None, description="Video frame rate, frames/s (with interval_s): time index k is the frame at start_s + k·interval_s.")
    interval_s: PositiveFloat | None = Field(None, description="Time between consecutive time indices, s (with fps).")
    start_s: NonNegFloat = Field(0.0, description="Video time of time index 0, s (with fps).")
    currents_csv: Path = Field(description="Currents of each frame (columns <coil>_a), one row per frame.")

    @model_validator(mode="after")
    def _source(self):
        if (self.images is None) == (self.video is None):
            raise ValueError("give exactly one of images and video")
        if self.video is not None and (self.frame_map_csv is None) == (self.fps is None or self.interval_s is None):
            raise ValueError("a video needs either frame_map_csv or both fps and interval_s")
        return self


class SegmentationConfig(Strict):
    """Segmentation and centreline settings."""

    step_px: PositiveFloat = Field(3.0, description="Spacing of the centreline profiles, px.")
    background_image: Path | None = Field(None, description="A catheter-free image of the scene (same rig, same light), subtracted from every frame first; null: none.")
    tip_bend: bool = Field(False, description="Find each view's visible end on the bend continued past the last centre point, not on the chord (removes most of the tip's sideways bias on bent shapes; a blob against the tip can fake a bend, so off by default).")


class FitConfig(Strict):
    """Correspondence and 3D curve fit."""

    n_ctrl: Annotated[int, Field(ge=5, le=60)] = Field(14, description="B-spline control points.")
    smooth: NonNegFloat = Field(0.02, description="Second-difference penalty weight.")
    min_sin: Annotated[float, Field(ge=0, lt=1)] = Field(0.3, description="Reject epipolar matches whose line meets a curve at |sin| below this.")
    iterations: Annotated[int, Field(ge=1, le=50)] = Field(8, description="Assignment/solve alternations.")
    n_samples: Annotated[int, Field(ge=2, le=10000)] = Field(101, description="Arc-length samples of the output shapes.")
    tip: Literal["flat", "hemispherical", "cap"] = Field("flat", description="Tip model: a flat cut, a hemisphere of the tube's radius, or a cap of length tip_cap_mm (an ellipsoid half).")
    tip_cap_mm: PositiveFloat | None = Field(None, description="Length of the rounded cap (tip: cap), mm; the catheter's length runs to the apex.")

    @model_validator(mode="after")
    def _tip(self):
        if (self.tip == "cap") != (self.tip_cap_mm is not None):
            raise ValueError("give tip_cap_mm exactly when tip is 'cap'")
        return self

    def cap_mm(self, radius_mm: float) -> float:
        """The tip cap's length for a tube of this radius (0: flat)."""
        return {"flat": 0.0, "hemispherical": float(radius_mm)}.get(self.tip, self.tip_cap_mm or 0.0)


class ReconChecksConfig(Strict):
    """When a frame is flagged instead of reported."""

    max_rms_px: PositiveFloat = Field(3.0, description="Hard cap on the per-view RMS of the centreline residual, px (the noise-adaptive χ² limit below decides first).")
    residual_floor_px: PositiveFloat = Field(0.7, description="Model floor of the centreline residual, px: a view is flagged when N_eff·RMS²/(floor² + σ_c²) exceeds the χ² quantile of residual_alpha (σ_c: the view's centreline noise, from its own point scatter).")
    residual_alpha: Annotated[float, Field(gt=0, lt=0.5)] = Field(1e-3, description="False-flag probability per view of the χ² residual test under the noise model.")
    min_coverage: Annotated[float, Field(gt=0, le=1)] = Field(0.8, description="Smallest fraction of the fitted curve's length with image support (a centreline point) in each view.")
    max_end_width_ratio: Annotated[float, Field(gt=1)] = Field(1.12, description="The dark band near the tip may be at most this × the tube's width in both views (wider: a bulb, not the declared tip model).")
    max_end_px: PositiveFloat = Field(6.0, description="Largest distance of the fitted tip from the observed end, px.")
    length_tol_mm: PositiveFloat = Field(0.35, description="Largest |fitted length − catheter length|, mm: 0.7 × the 0.5 mm tip target (the catheter does not stretch, so the length's error is a lower bound of the tip's; 0.7 leaves room for an equal lateral error, √2 × 0.35 ≈ 0.5).")
    min_matches: Annotated[int, Field(ge=3)] = Field(10, description="Fewest epipolar matches for the initial triangulation.")
    border_px: NonNegFloat = Field(3.0, description="A visible end closer than this (+ the tube's radius) to the image border means the tube is cut off.")
    max_tip_disagreement_mm: PositiveFloat = Field(0.5, description="Largest difference between where the two views put the tip along the catheter, mm (the tip target).")
    min_tip_gain: Annotated[float, Field(gt=0, lt=1)] = Field(0.35, description="A view measures its tip's position along the catheter when sin(tip tangent, viewing ray) ≥ this.")


class ReconstructConfig(Strict):
    """``mricath reconstruct``: 3D catheter shapes from catadioptric images."""

    catheter: Path | CatheterConfig = Field(description="Catheter YAML (tube radius, length, coil names).")
    camera: ReconCameraConfig = Field(default_factory=ReconCameraConfig, description="Camera prior.")
    rig: Path | None = Field(None, description="An existing rig artifact (rig.h5) to reuse instead of calibrating.")
    tank_wall: TankWallConfig | None = Field(None, description="A flat tank wall between the camera and the water (its pose in the camera frame, thickness, indices): calibration and triangulation refract at both faces. Null: none (or a wall the pinhole model absorbs).")
    mirror_outline_px: list[tuple[float, float]] | None = Field(None, min_length=3, description="The mirror's outline in the image (observed px, ≥ 3 vertices of a convex polygon, e.g. its 4 corners): a reflection crossing it, or ending within a tube width of it, is flagged. Null: taken from the rig artifact if it has one, else not checked.")
    calibration: ReconCalibrationConfig | None = Field(None, description="Board images for the rig calibration (when rig is null).")
    registration: RegistrationConfig | None = Field(None, description="Registration to the catheter frame (when rig is null).")
    frames: ReconFramesConfig = Field(description="Frames and currents.")
    segmentation: SegmentationConfig = Field(default_factory=SegmentationConfig, description="Segmentation.")
    fit: FitConfig = Field(default_factory=FitConfig, description="Curve fit.")
    checks: ReconChecksConfig = Field(default_factory=ReconChecksConfig, description="Failure flags.")
    truth: Path | None = Field(None, description="Ground truth (truth.h5 from synth) to report accuracy against.")
    limits: LimitsConfig = Field(default_factory=LimitsConfig, description="Bounds on the size of the work.")

    @model_validator(mode="after")
    def _rig_or_calib(self):
        if self.rig is None and (self.calibration is None or self.registration is None):
            raise ValueError("give either rig (an existing rig.h5) or both calibration and registration")
        return self


# ---------------------------------------------------------------------------------------
# Sweep (issue 14): design sweeps and uncertainty studies
# ---------------------------------------------------------------------------------------
SWEEP_STAGES = ("simulate", "calibrate", "compare", "actuate", "reconstruct")


class SweepParameterConfig(Strict):
    """One varied parameter: a dotted path into the base config (the ``--set`` mechanism, which
    also reaches into referenced files such as the catheter), and how it varies.

    Give exactly one of ``values`` / ``linspace`` (grid levels) or ``normal`` / ``uniform`` /
    ``lognormal`` (a distribution, for random, Sobol' and Latin-hypercube designs)."""

    path: str = Field(description="Dotted path of the field, e.g. catheter.tube.youngs_modulus_mpa or model.n.")
    values: list[Any] | None = Field(None, description="Grid levels (numbers or strings), in order.")
    linspace: tuple[float, float, Annotated[int, Field(ge=1, le=100_000)]] | None = Field(None, description="Grid levels [min, max, count].")
    normal: tuple[float, PositiveFloat] | None = Field(None, description="Normal distribution [mean, standard deviation].")
    uniform: tuple[float, float] | None = Field(None, description="Uniform distribution [low, high] (low < high).")
    lognormal: tuple[PositiveFloat, PositiveFloat] | None = Field(None, description="Log-normal [median, σ of the logarithm].")
    integer: bool = Field(False, description="Round sampled values to integers (e.g. a joint count).")

    @model_validator(mode="after")
    def _one_kind(self):
        given = [k for k in ("values", "linspace", "normal", "uniform", "lognormal") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"parameter '{self.path}': give exactly one of values, linspace, normal, uniform, lognormal (got {given or 'none'})")
        if self.uniform is not None and not self.uniform[0] < self.uniform[1]:
            raise ValueError(f"parameter '{self.path}': uniform needs low < high")
        if self.values is not None and not self.values:
            raise ValueError(f"parameter '{self.path}': values is empty")
        return self

    @property
    def is_grid(self) -> bool:
        return self.values is not None or self.linspace is not None


class SweepDesignConfig(Strict):
    """How the parameter values are combined into points."""

    kind: Literal["grid", "random", "sobol", "lhs", "table"] = Field(description="grid: every combination of the levels; "
                                                                       "random: independent draws; sobol/lhs: scipy.stats.qmc "
                                                                       "designs mapped through each distribution; table: rows of a CSV.")
    samples: Annotated[int, Field(ge=1, le=1_000_000)] | None = Field(None, description="Number of points (random, sobol, lhs).")
    seed: Annotated[int, Field(ge=0)] = Field(0, description="Seed of the random, Sobol' (scrambling) and Latin-hypercube draws.")
    table: Path | None = Field(None, description="CSV for kind table: one row per point, one column per parameter path.")


class SweepOutputConfig(Strict):
    """A scalar collected from each point's artifact, by dataset name (``docs/artifacts.md``)."""

    name: str = Field(description="Column name in sweep.csv, e.g. tip_x_mm.")
    dataset: str = Field(description="Dataset of the point's artifact, e.g. tip/position_mm or objective/total.")
    index: list[int] | None = Field(None, description="Index into the dataset (e.g. [-1, 0]: last case, x), before the reduction.")
    reduce: Literal["none", "mean", "max", "min", "sum", "last", "count_true", "norm_max"] = Field(
        "none", description="Reduction to one number: none (must already be one value), mean, max, min, sum, last, "
        "count_true (booleans), norm_max (largest vector norm over the last axis).")


class SweepConfig(Strict):
    """``mricath sweep``: run one stage over a design of parameter values, one folder per point."""

    stage: Literal["simulate", "calibrate", "compare", "actuate", "reconstruct"] = Field(description="The stage each point runs.")
    base: Path = Field(description="The base stage config; each point overrides its parameters.")
    parameters: list[SweepParameterConfig] = Field(min_length=1, description="The varied parameters.")
    design: SweepDesignConfig = Field(description="How they are combined.")
    collect: list[SweepOutputConfig] = Field(min_length=1, description="Scalars collected from each point's artifact.")
    fixed: list[str] = Field(default_factory=list, description="Overrides applied to every point, as --set would (key=value).")
    max_points: Annotated[int, Field(ge=1)] = Field(10_000, description="Most points of one sweep (raise it explicitly for larger studies).")

    @model_validator(mode="after")
    def _design_fits(self):
        d = self.design
        grid = [p.path for p in self.parameters if p.is_grid]
        dist = [p.path for p in self.parameters if not p.is_grid]
        if d.kind == "grid" and dist:
            raise ValueError(f"design grid needs values or linspace for every parameter; {dist[0]} has a distribution")
        if d.kind in ("random", "sobol", "lhs"):
            if grid:
                raise ValueError(f"design {d.kind} needs a distribution for every parameter; {grid[0]} has grid levels")
            if d.samples is None:
                raise ValueError(f"design {d.kind} needs samples")
        if d.kind == "table" and d.table is None:
            raise ValueError("design table needs table (a CSV path)")
        names = [o.name for o in self.collect]
        if len(set(names)) != len(names):
            raise ValueError("collect names must be unique")
        return self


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
