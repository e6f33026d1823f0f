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
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from .errors import InputError

T = TypeVar("T", bound=BaseModel)

PositiveFloat = Annotated[float, Field(gt=0)]
NonNegFloat = Annotated[float, Field(ge=0)]
Vec3 = tuple[float, float, float]


class Strict(BaseModel):
    """Base: unknown keys are errors, NaN/inf are errors, values are validated on assignment."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, validate_assignment=True, frozen=False)


# ---------------------------------------------------------------------------------------
# Catheter (paper Table III) and environment
# ---------------------------------------------------------------------------------------
class TubeConfig(Strict):
    """Silicone tube of the catheter body."""

    outer_diameter_mm: PositiveFloat = Field(3.18, description="Outer diameter of the tube, mm.")
    inner_diameter_mm: NonNegFloat = Field(1.98, description="Inner (lumen) diameter, mm; 0 for a solid rod.")
    length_mm: PositiveFloat = Field(101.35, description="Total length from the base mount to the tip, mm.")
    youngs_modulus_mpa: PositiveFloat = Field(5.05, description="Young's modulus E, MPa (= N/mm²).")
    shear_modulus_mpa: PositiveFloat = Field(1.87, description="Shear modulus G, MPa (the paper prints 'Unit'; it is MPa).")
    density_kg_per_mm3: PositiveFloat = Field(1.12e-6, description="Density of the tube material, kg/mm³.")

    @model_validator(mode="after")
    def _inner_lt_outer(self):
        if self.inner_diameter_mm >= self.outer_diameter_mm:
            raise ValueError(f"inner_diameter_mm ({self.inner_diameter_mm}) must be smaller than outer_diameter_mm ({self.outer_diameter_mm})")
        return self


class CoilConfig(Strict):
    """One coil of a coil set."""

    name: str = Field(description="Coil name; the currents CSV has a column '<name>_a'.")
    turns: Annotated[int, Field(gt=0)] = Field(description="Number of winding turns.")
    area_mm2: PositiveFloat = Field(description="Surface area enclosed by one turn, mm².")
    axis_body: Vec3 = Field(description="Coil axis in the body frame of its link (normalized).")

    @field_validator("axis_body")
    @classmethod
    def _nonzero(cls, v):
        if math.hypot(*v) == 0:
            raise ValueError("axis_body must be a non-zero vector")
        return v


class CoilSetConfig(Strict):
    """A coil set (one axial and two side coils on the prototype)."""

    name: str = Field("coil_set", description="Coil-set name.")
    s_mm: NonNegFloat = Field(72.9, description="Arc length of the coil-set centre from the base mount, mm.")
    length_mm: NonNegFloat = Field(0.0, description="Axial extent of the coil set, mm (0: a point).")
    mass_kg: NonNegFloat | None = Field(None, description="Coil-set mass, kg; null estimates it from the wire (38 AWG copper, "
                                        "turns × perimeter of a circle of the coil area).")
    wire_diameter_mm: PositiveFloat = Field(0.1007, description="Bare wire diameter for the mass estimate, mm (38 AWG).")
    coils: list[CoilConfig] = Field(description="The coils of the set.")


class FieldConfig(Strict):
    """The scanner's static field."""

    b0_t: Vec3 = Field((0.0, 3.0, 0.0), description="B0 in the catheter frame, T (3 T along +y).")


class GravityConfig(Strict):
    """Gravity and buoyancy."""

    enabled: bool = Field(True, description="Include weight and buoyancy.")
    direction: Vec3 = Field((0.0, 0.0, 1.0), description="Gravity direction in the catheter frame (the catheter hangs along +z).")
    acceleration_mps2: PositiveFloat = Field(9.80665, description="Gravitational acceleration, m/s².")
    fluid_density_kg_per_mm3: NonNegFloat = Field(1.0e-6, description="Density of the surrounding fluid (water), kg/mm³.")


class CatheterConfig(Strict):
    """The catheter prototype and its environment (paper Table III)."""

    name: str = Field("prototype", description="A label for reports.")
    tube: TubeConfig = Field(default_factory=TubeConfig, description="The tube.")
    coil_sets: list[CoilSetConfig] = Field(default_factory=list, description="Coil sets, base to tip.")
    field: FieldConfig = Field(default_factory=FieldConfig, description="MRI field.")
    gravity: GravityConfig = Field(default_factory=GravityConfig, description="Gravity and buoyancy.")

    @model_validator(mode="after")
    def _coils_inside(self):
        L = self.tube.length_mm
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

    def to_physics(self):
        """The physics-layer :class:`~mricath_cli.physics.Catheter`."""
        from .physics.catheter import Catheter, Coil, CoilSet, Tube

        t = self.tube
        tube = Tube(t.outer_diameter_mm, t.inner_diameter_mm, t.length_mm, t.youngs_modulus_mpa, t.shear_modulus_mpa)
        sets = tuple(
            CoilSet(cs.name, cs.s_mm, tuple(Coil(c.name, c.turns, c.area_mm2, tuple(c.axis_body)) for c in cs.coils),
                    cs.length_mm, cs.mass_kg, cs.wire_diameter_mm)
            for cs in self.coil_sets
        )
        g = self.gravity
        return Catheter(tube, sets, tuple(self.field.b0_t), tuple(g.direction), g.acceleration_mps2,
                        t.density_kg_per_mm3, g.fluid_density_kg_per_mm3, g.enabled)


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
    """Options of the Cosserat rod model (see the rod-model docs)."""

    model_config = ConfigDict(extra="allow", allow_inf_nan=False)


class ModelConfig(Strict):
    """Which model to run.

    ``type: prb`` with ``n`` and ``layout`` (``uniform``: the paper's n+1 equal links;
    ``centered``: half-length end links), or with ``params`` (a YAML from
    ``configs/`` or a ``params.h5`` from ``calibrate``). ``type: rod``: the Cosserat rod.
    """

    type: Literal["prb", "rod"] = Field("prb", description="prb or rod.")
    n: Annotated[int, Field(ge=1, le=200)] | None = Field(3, description="Number of spherical joints (prb).")
    layout: Literal["uniform", "centered"] = Field("uniform", description="Baseline layout from the material (prb).")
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


# ---------------------------------------------------------------------------------------
# simulate
# ---------------------------------------------------------------------------------------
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
    load_set: Path | None = Field(None, description="A load-set YAML: one case per load (currents zero).")


class OutputConfig(Strict):
    """What to sample."""

    n_samples: Annotated[int, Field(ge=2, le=100000)] = Field(101, description="Number of equally spaced arc lengths sampled.")


class SimulateConfig(Strict):
    """``mricath simulate``: shapes of a model under a currents trajectory or loads."""

    catheter: Path | CatheterConfig = Field(Path("catheter.yaml"), description="Catheter YAML (path) or inline.")
    model: ModelConfig = Field(default_factory=ModelConfig, description="Model.")
    actuation: ActuationConfig = Field(default_factory=ActuationConfig, description="Currents and loads.")
    solver: SolverConfig = Field(default_factory=SolverConfig, description="Solver settings.")
    output: OutputConfig = Field(default_factory=OutputConfig, description="Sampling.")


# ---------------------------------------------------------------------------------------
# Loading with clear errors
# ---------------------------------------------------------------------------------------
def _parse_value(text: str) -> Any:
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def _apply_override(data: dict, dotted: str, source: str) -> None:
    if "=" not in dotted:
        raise InputError(source, dotted, "override must look like key.sub=value")
    key, val = dotted.split("=", 1)
    parts = [p for p in key.strip().split(".") if p]
    if not parts:
        raise InputError(source, dotted, "override must look like key.sub=value")
    d = data
    for p in parts[:-1]:
        if not isinstance(d.get(p), dict):
            d[p] = {} if d.get(p) is None else d[p]
            if not isinstance(d[p], dict):
                raise InputError(source, key, f"cannot set inside non-mapping '{p}'")
        d = d[p]
    d[parts[-1]] = _parse_value(val)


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
        data = yaml.safe_load(text)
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


def _fmt_loc(loc) -> str:
    return ".".join(str(x) for x in loc) or "(top level)"


def validation_error(path, err: ValidationError) -> InputError:
    e = err.errors()[0]
    loc = _fmt_loc(e["loc"])
    msg = e["msg"]
    typ = e["type"]
    if typ == "extra_forbidden":
        msg = "unknown key"
    elif typ == "missing":
        msg = "required field is missing"
    inp = e.get("input")
    if typ not in ("missing", "extra_forbidden") and not isinstance(inp, (dict, list)):
        msg += f" (got {inp!r})"
    more = len(err.errors()) - 1
    if more:
        msg += f" [and {more} more problem{'s' if more > 1 else ''}]"
    return InputError(path, loc, msg)


def parse_config(model: type[T], data: dict, source: str | os.PathLike) -> T:
    try:
        return model.model_validate(data)
    except ValidationError as err:
        raise validation_error(source, err) from None


def load_config(model: type[T], path: str | os.PathLike, overrides: list[str] | None = None) -> tuple[T, str]:
    """Load and validate ``path`` as ``model``; returns (config, effective text).

    Paths inside are resolved relative to the file's directory. ``overrides``
    (``--set`` flags) win over ``MRICATH_SET``, which wins over the file.
    """
    data, text = read_yaml(path)
    env = os.environ.get("MRICATH_SET", "")
    ov = [x for x in env.split(";") if x.strip()] + list(overrides or [])
    for o in ov:
        _apply_override(data, o, str(path))
    if ov:
        text = yaml.safe_dump(data, sort_keys=False)
    cfg = parse_config(model, data, path)
    resolve_paths(cfg, Path(path).parent)
    return cfg, text


def resolve_paths(obj: BaseModel, base: Path) -> None:
    """Make every relative Path field absolute-ish (joined to ``base``), recursively."""
    for name in type(obj).model_fields:
        v = getattr(obj, name)
        if isinstance(v, Path) and not v.is_absolute():
            object.__setattr__(obj, name, base / v)
        elif isinstance(v, BaseModel):
            resolve_paths(v, base)
        elif isinstance(v, list):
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
