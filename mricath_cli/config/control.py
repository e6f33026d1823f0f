"""The ``control`` config (issue 26): the true catheter (plant) with its errors and disturbances, the imaging
(measurement), the controller and its model, the target, the timing, the metrics; :class:`ControlConfig`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, model_validator

from .base import NonNegFloat, NonZeroVec3, PositiveFloat, Strict, Vec3
from .catheter import CatheterConfig
from .dynamics import FluidConfig
from .model import ModelConfig
from .simulate import LimitsConfig, SolverConfig, SurfaceConfig
from .thermal import ThermalConfig


class SineConfig(Strict):
    """amplitude · sin(2π f t + phase) along ``direction`` (catheter frame)."""

    amplitude: NonNegFloat = Field(description="Amplitude: mm for base motion, N for a force.")
    frequency_hz: NonNegFloat = Field(description="Frequency, Hz (cardiac about 1–1.5 Hz, respiratory about 0.25 Hz).")
    direction: NonZeroVec3 = Field(description="Direction in the catheter frame (normalized).")
    phase_rad: float = Field(0.0, description="Phase at t = 0, rad.")


class PlantErrorsConfig(Strict):
    """How the true catheter differs from the nominal one the controller's model is built on."""

    youngs_scale: PositiveFloat = Field(1.0, description="Multiplies Young's modulus E of the true catheter.")
    shear_scale: PositiveFloat = Field(1.0, description="Multiplies the shear modulus G.")
    length_scale: PositiveFloat = Field(1.0, description="Multiplies every length along the body (tube, segments, coil-set positions).")
    diameter_scale: PositiveFloat = Field(1.0, description="Multiplies the tube's (and segments') diameters.")
    coil_tilt_rad: float = Field(0.0, description="Every coil axis rotated by this angle about coil_tilt_axis (body frame), rad.")
    coil_tilt_axis: NonZeroVec3 = Field((1.0, 0.0, 0.0), description="Axis of the coil tilt, body frame.")
    b0_scale: PositiveFloat = Field(1.0, description="Multiplies |B0| (field error).")
    b0_tilt_rad: float = Field(0.0, description="B0 rotated by this angle about b0_tilt_axis (catheter frame), rad.")
    b0_tilt_axis: NonZeroVec3 = Field((0.0, 0.0, 1.0), description="Axis of the B0 tilt, catheter frame.")
    intrinsic_curvature_per_mm: Vec3 = Field((0.0, 0.0, 0.0), description="Unloaded curvature of the true catheter "
                                             "[κ_x, κ_y, twist rate], rad/mm (the rod plant only).")


class TipForceConfig(Strict):
    """A world-frame force at the tip of the true catheter (flow drag, contact): constant plus sines."""

    force_n: Vec3 = Field((0.0, 0.0, 0.0), description="Constant part, N (catheter frame).")
    sines: list[SineConfig] = Field(default_factory=list, description="Oscillating parts (amplitude in N).")


class PlantConfig(Strict):
    """The true catheter: its model, its errors, its lag and its disturbances."""

    model: ModelConfig = Field(default_factory=lambda: ModelConfig(n=10, layout="centered"),
                               description="The plant's model (a PRB layout built on the true catheter, or the rod).")
    type: Literal["quasi_static", "dynamic"] = Field("quasi_static", description="quasi_static: the equilibrium (eq. 8 or "
                                                     "the rod) at the (lagged) currents; dynamic: the dynamic PRB in a fluid "
                                                     "(docs/dynamics.md) integrated between the steps (a PRB model).")
    fluid: FluidConfig | None = Field(None, description="The fluid of the dynamic plant (type: dynamic).")
    integration_dt_s: PositiveFloat | None = Field(None, description="Integration step of the dynamic plant, s "
                                                   "(type: dynamic; at most timing.dt_s).")
    integration_method: Literal["midpoint", "sdirk2"] = Field("midpoint", description="Integrator of the dynamic plant.")
    lag_tau_s: NonNegFloat = Field(0.0, description="Time constant of the first-order lag on the currents the catheter "
                                   "follows, s (0: none).")
    errors: PlantErrorsConfig = Field(default_factory=PlantErrorsConfig, description="Parameter errors of the true catheter.")
    base_motion: list[SineConfig] = Field(default_factory=list, description="Prescribed base translation (amplitude in mm): "
                                          "heartbeat, breathing.")
    tip_force: TipForceConfig = Field(default_factory=TipForceConfig, description="Force on the tip.")

    @model_validator(mode="after")
    def _dynamic_needs(self):
        if self.type == "dynamic":
            if self.model.type != "prb":
                raise ValueError("type: dynamic needs a PRB plant model (the dynamic PRB of docs/dynamics.md)")
            if self.fluid is None or self.integration_dt_s is None:
                raise ValueError("type: dynamic needs fluid and integration_dt_s")
            if self.lag_tau_s > 0:
                raise ValueError("lag_tau_s is for the quasi-static plant; the dynamic plant has its own dynamics")
            if self.tip_force.sines:
                raise ValueError("the dynamic plant takes a constant tip force only (tip_force.sines must be empty)")
        return self

    @model_validator(mode="after")
    def _curvature_needs_rod(self):
        if any(self.errors.intrinsic_curvature_per_mm) and self.model.type != "rod":
            raise ValueError("errors.intrinsic_curvature_per_mm needs plant.model.type: rod (the PRB has no rest curvature)")
        if self.model.type == "prb" and self.model.params is not None:
            e = self.errors
            if (e.youngs_scale, e.shear_scale, e.length_scale, e.diameter_scale) != (1.0, 1.0, 1.0, 1.0):
                raise ValueError("material and geometry errors need a PRB layout (n, layout) built on the true "
                                 "catheter, not a params file")
        return self


class ShapeViewConfig(Strict):
    """One view of the parametric shape-error model: an error σ across its viewing direction."""

    direction: NonZeroVec3 = Field(description="The view's viewing direction, catheter frame (normalized).")
    lateral_mm: NonNegFloat = Field(description="σ of the error across the viewing direction (in the image plane), mm.")


class ShapeMeasurementConfig(Strict):
    """The measured shape, with errors drawn like reconstruction errors (docs/control.md, "Measurement"): the per-point
    covariance of a shape set (reconstruct's uncertainty/position_cov_mm2, averaged over its valid frames), or the
    parametric model iid + smooth along the arc + a lateral σ per view."""

    shape_set: Path | None = Field(None, description="A shape set with uncertainty/position_cov_mm2 (reconstruct's); its "
                                   "points at equal fractions of the catheter's length.")
    points: Annotated[int, Field(ge=2, le=400)] | None = Field(None, description="Parametric model: points along the arc "
                                                                "(equally spaced from base to tip).")
    iid_mm: NonNegFloat = Field(0.0, description="Parametric: σ of an error independent per point and axis, mm.")
    smooth_mm: NonNegFloat = Field(0.0, description="Parametric: σ of an error smooth along the arc (each axis), mm.")
    smooth_length_mm: PositiveFloat | None = Field(None, description="Parametric: its correlation length along the "
                                                   "arc (squared-exponential), mm.")
    views: list[ShapeViewConfig] = Field(default_factory=list, description="Parametric: a lateral error per view.")

    @model_validator(mode="after")
    def _one_source(self):
        parametric = self.points is not None
        if parametric == (self.shape_set is not None):
            raise ValueError("give exactly one of shape_set (reconstruct's covariances) or points (the parametric model)")
        if not parametric and (self.iid_mm or self.smooth_mm or self.views or self.smooth_length_mm is not None):
            raise ValueError("iid_mm, smooth_mm, smooth_length_mm and views are the parametric model's (with points)")
        if parametric and self.smooth_mm > 0 and self.smooth_length_mm is None:
            raise ValueError("smooth_mm needs smooth_length_mm")
        if parametric and not (self.iid_mm or self.smooth_mm or any(v.lateral_mm for v in self.views)):
            raise ValueError("the parametric shape error is zero: give iid_mm, smooth_mm or a view's lateral_mm")
        return self


class MeasurementConfig(Strict):
    """What the imaging sees: the tip (or the shape), at a frame rate, late and noisy."""

    imaging_rate_hz: PositiveFloat = Field(description="Frames per second (real-time MRI 5–20 Hz, the camera rig 30).")
    latency_s: NonNegFloat = Field(0.0, description="Time from a frame to its tip reaching the controller, s.")
    noise_mm: NonNegFloat = Field(0.0, description="Gaussian noise of the measured tip, σ per axis, mm.")
    seed: Annotated[int, Field(ge=0)] = Field(0, description="Seed of the noise (the same seed gives the same run).")
    shape: ShapeMeasurementConfig | None = Field(None, description="Measure the shape with reconstruction-like errors "
                                                 "(the controller sees its tip point; noise_mm adds to it); null: the tip only.")


class ControllerConfig(Strict):
    """Resolved-rate / damped least squares on the tip error with a model's analytic dx/du (docs/control.md)."""

    model: ModelConfig = Field(default_factory=ModelConfig, description="The controller's model (3R, 3R*, nR or the rod) "
                               "on the nominal catheter.")
    gain: Annotated[float, Field(gt=0, le=4)] = Field(0.5, description="K: fraction of the predicted error removed per frame.")
    damping: NonNegFloat = Field(1e-4, description="λ² relative to the largest squared singular value of dx/du.")
    rank_rtol: Annotated[float, Field(gt=0, lt=1)] = Field(1e-6, description="Singular values below this × the largest are dropped.")
    max_current_a: PositiveFloat = Field(0.3, description="Current limit |u_k| ≤ max_current_a, A.")
    slew_a_per_s: PositiveFloat | None = Field(None, description="Largest rate of change of any current, A/s (null: none).")
    feedforward: bool = Field(True, description="Add the open-loop currents (the model inverted along the path, as "
                              "actuate does) to the feedback.")
    feedforward_actuate: Path | None = Field(None, description="actuate.h5 whose currents are the feed-forward (its targets "
                                             "must be the knots of this target path; default: the model inverted here).")
    broyden: bool = Field(False, description="Correct the model's dx/du online from the measurements (good Broyden).")
    broyden_weight: Annotated[float, Field(gt=0, le=1)] = Field(0.5, description="Weight of each Broyden update.")
    broyden_min_step_a: PositiveFloat = Field(0.01, description="Broyden updates only between frames whose currents differ "
                                              "by at least this (2-norm), A: smaller steps drown in the noise.")
    broyden_max_ratio: PositiveFloat = Field(0.5, description="Cap of the Broyden correction's norm relative to the model's dx/du.")
    fd_step_a: PositiveFloat = Field(1e-6, description="Finite-difference step of dx/du of the rod model, A.")


class ControlCircleConfig(Strict):
    """A circle traversed at constant speed: c + ρ (cos φ e1 + sin φ e2), φ = φ0 + 2π t / period_s."""

    center_mm: Vec3 = Field(description="Centre, catheter frame, mm.")
    radius_mm: PositiveFloat = Field(description="Radius, mm.")
    normal: NonZeroVec3 = Field((0.0, 0.0, 1.0), description="Normal of the circle's plane.")
    period_s: PositiveFloat = Field(description="Time of one turn, s.")
    start_angle_rad: float = Field(0.0, description="Angle at t = 0 from e1, rad.")


class ControlPointConfig(Strict):
    """One static target, held for ``hold_s``."""

    position_mm: Vec3 = Field(description="Target tip position, catheter frame, mm.")
    hold_s: PositiveFloat = Field(description="How long this target is held, s.")


class ControlTargetConfig(Strict):
    """The target: a moving circle, or static points held in turn (steps)."""

    circle: ControlCircleConfig | None = Field(None, description="A circle traversed in time.")
    points: list[ControlPointConfig] | None = Field(None, description="Targets held in turn (a step sequence).")
    match: Literal["position", "in_plane"] = Field("in_plane", description="position: the 3-D tip; in_plane: its projection "
                                                   "on the plane ⟂ normal (the coil set makes no torque about B0).")
    normal: NonZeroVec3 | None = Field(None, description="Plane normal of match: in_plane (default: the circle's; required for points).")
    feedforward_points: Annotated[int, Field(ge=4, le=10000)] = Field(72, description="Knots of the circle's feed-forward inverse "
                                                                      "(interpolated in phase).")

    @model_validator(mode="after")
    def _one(self):
        if (self.circle is None) == (self.points is None):
            raise ValueError("give exactly one of circle or points")
        if self.points is not None and len(self.points) == 0:
            raise ValueError("points: give at least one target")
        if self.match == "in_plane" and self.circle is None and self.normal is None:
            raise ValueError("match: in_plane with points needs a plane normal")
        return self


class ControlContactTargetConfig(Strict):
    """One force target, held for ``hold_s``: press the tip on the surface at ``point_mm`` with ``force_n``."""

    point_mm: Vec3 = Field(description="Where the tube touches the surface (on it), catheter frame, mm.")
    force_n: PositiveFloat = Field(description="Target normal contact force, N.")
    hold_s: PositiveFloat = Field(description="How long this target is held, s.")


class ControlContactConfig(Strict):
    """Force regulation at tip contact (docs/control.md, "Force mode"): the plant presses its tip on ``surface``, a
    force sensor reads the normal force at the imaging rate (its latency, its noise), the controller regulates it."""

    surface: SurfaceConfig = Field(description="The contact surface (as in simulate's contact:), fixed in the scanner; "
                                   "base motion moves the catheter against it.")
    targets: list[ControlContactTargetConfig] = Field(min_length=1, description="Force targets held in turn.")
    tangent: NonZeroVec3 = Field(description="A direction along the surface: the tip's position along it is matched "
                                 "by the feed-forward inverse (the direction across it is left free) and, with "
                                 "match_tangent, by the feedback.")
    match_tangent: bool = Field(False, description="Also regulate the tip's position along tangent (2 matched "
                                "conditions; false: the force alone).")
    max_force_n: PositiveFloat = Field(description="Safety limit of the true contact force, N: every step above it is "
                                       "flagged (force limit).")
    settle_tol_n: PositiveFloat = Field(description="Settled: the true force error stays ≤ this to the end, N.")
    force_noise_n: NonNegFloat = Field(0.0, description="Gaussian noise of the measured force, σ, N (read with each "
                                       "frame, measurement.latency_s late).")
    force_weight_mm_per_n: PositiveFloat | None = Field(None, description="w: the force row of the controller's "
                                                        "Jacobian in mm per N (null: the cantilever compliance L³/3EI).")
    feedforward_restarts: Annotated[int, Field(ge=0, le=64)] = Field(8, description="Restarts of the feed-forward "
                                                                      "contact inverse (actuate's) per target.")

    @model_validator(mode="after")
    def _limits(self):
        worst = max(t.force_n for t in self.targets)
        if worst > self.max_force_n:
            raise ValueError(f"a target force ({worst:g} N) exceeds max_force_n = {self.max_force_n:g} N")
        if self.surface.type == "plane" and self.surface.normal is not None:
            t, n = (tuple(x / math.hypot(*v) for x in v) for v in (self.tangent, self.surface.normal))
            if abs(sum(a * b for a, b in zip(t, n))) > 1 - 1e-6:
                raise ValueError(f"tangent {list(self.tangent)} lies along the surface normal: give a direction in the plane")
        return self


class ControlTimingConfig(Strict):
    """The simulation clock: the plant advances in steps of ``dt_s``; frames and latency lie on this grid."""

    duration_s: PositiveFloat = Field(description="Simulated time, s.")
    dt_s: PositiveFloat = Field(0.01, description="Step of the simulation clock (the plant), s; the frame period and the "
                                "latency must be whole multiples of it.")


class ControlMetricsConfig(Strict):
    """The evaluation window and the thresholds of the statuses (docs/control.md)."""

    from_s: NonNegFloat = Field(0.0, description="Metrics over t ≥ from_s (skip the approach), s.")
    settle_tol_mm: PositiveFloat = Field(0.5, description="Settled: the true matched error stays ≤ this to the end, mm.")
    growth_limit: Annotated[float, Field(gt=1)] = Field(3.0, description="Unstable: the RMS frame-to-frame change of "
                                                        "the feedback correction over the last quarter of the updates exceeds "
                                                        "this × that over the second quarter.")


class ControlOutputConfig(Strict):
    """What ``control`` writes besides control.h5, and whether the open loop runs too."""

    figures: bool = Field(True, description="Write <out>_tracking.png, <out>_error.png, <out>_currents.png.")
    open_loop: bool = Field(True, description="Also run the open loop (the feed-forward currents alone) on the same plant.")


class ControlConfig(Strict):
    """``mricath control``: closed-loop tip control from imaging feedback in simulation (docs/control.md)."""

    catheter: Path | CatheterConfig = Field(description="The nominal catheter (YAML path or inline).")
    plant: PlantConfig = Field(default_factory=PlantConfig, description="The true catheter.")
    measurement: MeasurementConfig = Field(description="The imaging.")
    controller: ControllerConfig = Field(default_factory=ControllerConfig, description="The controller.")
    target: ControlTargetConfig | None = Field(None, description="The target tip path (position mode; or give contact).")
    contact: ControlContactConfig | None = Field(None, description="Force regulation at tip contact (force mode; "
                                                 "instead of target).")
    timing: ControlTimingConfig = Field(description="Simulated time and step.")
    metrics: ControlMetricsConfig = Field(default_factory=ControlMetricsConfig, description="Metrics and statuses.")
    equilibrium: SolverConfig = Field(default_factory=SolverConfig, description="Equilibrium solver of plant and model.")
    output: ControlOutputConfig = Field(default_factory=ControlOutputConfig, description="Side outputs.")
    limits: LimitsConfig = Field(default_factory=LimitsConfig, description="Bounds on the size of the work.")
    thermal: ThermalConfig | None = Field(None, description="Coil heating of the closed loop's currents (null: not computed; docs/thermal.md): the transient follows the loop's clock (timing.dt_s; thermal.dwell_s is not used), and the steps over max_power_w / max_rise_k are flagged.")

    @model_validator(mode="after")
    def _mode(self):
        if (self.target is None) == (self.contact is None):
            raise ValueError("give exactly one of target (tip position) or contact (force regulation)")
        if self.measurement.shape is not None and self.plant.model.type != "prb":
            raise ValueError("measurement.shape needs a PRB plant (the shape of the rod plant is not kept)")
        if self.contact is not None:
            p, c = self.plant, self.controller
            if p.type != "quasi_static" or p.model.type != "prb" or c.model.type != "prb":
                raise ValueError("contact: force regulation needs a quasi-static PRB plant and a PRB controller model "
                                 "(the contact equilibrium and its analytic sensitivity)")
            if p.errors.intrinsic_curvature_per_mm != (0.0, 0.0, 0.0):
                raise ValueError("contact: intrinsic curvature needs the rod plant, which force mode does not have")
            if self.measurement.shape is not None:
                raise ValueError("measurement.shape is for the position mode (force mode reads the tip and the force)")
            if c.broyden or c.feedforward_actuate is not None:
                raise ValueError("contact: broyden and feedforward_actuate are for the position mode")
        return self

    @model_validator(mode="after")
    def _grid(self):
        dt = self.timing.dt_s
        for name, v in (("measurement.imaging_rate_hz (its period)", 1.0 / self.measurement.imaging_rate_hz),
                        ("measurement.latency_s", self.measurement.latency_s)):
            k = v / dt
            if abs(k - round(k)) > 1e-6 * max(1.0, k) or (v > 0 and round(k) < 1 and "rate" in name):
                raise ValueError(f"{name} = {v:g} s is not a whole multiple of timing.dt_s = {dt:g} s")
        p = self.plant
        if p.type == "dynamic" and p.integration_dt_s is not None and p.integration_dt_s > dt * (1 + 1e-9):
            raise ValueError(f"plant.integration_dt_s = {p.integration_dt_s:g} s exceeds timing.dt_s = {dt:g} s")
        if self.timing.duration_s / dt > 10_000_000:
            raise ValueError("timing.duration_s / dt_s exceeds 10⁷ steps")
        if self.timing.duration_s < dt or not math.isfinite(self.timing.duration_s / dt):
            raise ValueError("timing.duration_s must be at least one step")
        if self.metrics.from_s >= self.timing.duration_s:
            raise ValueError(f"metrics.from_s = {self.metrics.from_s:g} s leaves no evaluation window in "
                             f"timing.duration_s = {self.timing.duration_s:g} s")
        return self
