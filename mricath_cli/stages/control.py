"""``mricath control``: closed-loop tip control from imaging feedback, in simulation (issue 26; docs/control.md).

The config builds three parts over the physics layer (:mod:`mricath_cli.physics.control`): the true catheter
(plant: the nominal catheter with parameter errors, a PRB or the rod at equilibrium, a lag, base motion, a tip
force), the imaging (rate, latency, seeded noise) and the controller (damped least squares with a model's analytic
dx/du, limits, feed-forward, Broyden). The same plant and disturbances run the open loop (the feed-forward
currents alone: what ``actuate``'s currents do) and the closed loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..config import ControlConfig, ModelConfig
from ..errors import InputError
from ..models.inputs import build_catheter, build_prb
from ..models.rod import rod_params
from ..models.shapes import solver_options
from ..physics.catheter import Catheter
from ..physics.control import (ControllerOptions, Disturbances, DLSController, LoopResult, Metrics, PRBTipModel,
                               QuasiStaticPlant, RodTipModel, Sine, Timing, loop_metrics, prb_tip_map, rod_tip_map,
                               simulate_loop)
from ..physics.control.plant import prb_shape_map
from ..physics.control.shape_noise import ShapeNoise, ViewError, block_covariance, parametric_covariance
from ..physics.control.truth import true_catheter
from ..physics.inverse import InverseOptions, PRBForward, RodForward, plane_basis, solve_tip_path


@dataclass
class ControlRun:
    """One loop (closed or open) and its metrics."""

    kind: str  # "closed" | "open"
    loop: LoopResult
    metrics: Metrics


@dataclass
class ControlResult:
    closed: ControlRun
    open: ControlRun | None
    basis: np.ndarray  # (m, 3) matched components
    coil_names: list[str]
    plant_label: str
    model_label: str
    static_target: bool
    ff_reached: np.ndarray  # (knots,) feed-forward knots reached by the model inverse
    ff_knots_t_s: np.ndarray
    ff_knots_a: np.ndarray  # (knots, n_coils)
    inputs: list[Path] = field(default_factory=list)
    heating: object = None  # models.thermal.Heating of the closed loop's currents at each step (issue 27)

    @property
    def currents_a(self) -> np.ndarray:
        """(N, K) the closed loop's currents at each step of the clock."""
        return self.closed.loop.currents_a

    @property
    def improvement(self) -> float:
        """Open-loop RMS error / closed-loop RMS error (NaN without the open loop)."""
        if self.open is None or not self.closed.metrics.rms_error_mm > 0:
            return float("nan")
        return self.open.metrics.rms_error_mm / self.closed.metrics.rms_error_mm


# ---------------------------------------------------------------------------------------
# the parts
# ---------------------------------------------------------------------------------------
def _label(m: ModelConfig, prb) -> str:
    return "rod" if m.type == "rod" else prb.name


def build_plant(cfg: ControlConfig, nominal: Catheter, source: str):
    """The true catheter and its quasi-static plant (label, plant)."""
    e, p = cfg.plant.errors, cfg.plant
    cath, dist = _true_and_disturbances(cfg, nominal)
    opts = solver_options(cfg.equilibrium)
    if p.type == "dynamic":
        return _dynamic_plant(cfg, cath, dist, source)
    if p.model.type == "rod":
        rp = rod_params(p.model.rod.model_copy(update={"intrinsic_curvature_per_mm": e.intrinsic_curvature_per_mm}), opts)
        tip, label = rod_tip_map(cath, rp), "rod"
    else:
        prb = build_prb(p.model, cath, f"{source}: plant.model")
        return prb.name, QuasiStaticPlant(prb_tip_map(prb, cath, opts), nominal.n_coils, prb.name, p.lag_tau_s, dist,
                                          prb_shape_map(prb))
    return label, QuasiStaticPlant(tip, nominal.n_coils, label, p.lag_tau_s, dist)


def _true_and_disturbances(cfg: ControlConfig, nominal: Catheter) -> tuple[Catheter, Disturbances]:
    """The true catheter (the nominal one with ``plant.errors``) and the plant's disturbances."""
    e, p = cfg.plant.errors, cfg.plant
    cath = true_catheter(nominal, e.youngs_scale, e.shear_scale, e.length_scale, e.diameter_scale, e.coil_tilt_rad,
                         e.coil_tilt_axis, e.b0_scale, e.b0_tilt_rad, e.b0_tilt_axis)
    sines = lambda ss: tuple(Sine(x.amplitude, x.frequency_hz, x.direction, x.phase_rad) for x in ss)  # noqa: E731
    return cath, Disturbances(sines(p.base_motion), tuple(p.tip_force.force_n), sines(p.tip_force.sines))


def _dynamic_plant(cfg: ControlConfig, cath: Catheter, dist: Disturbances, source: str):
    """The dynamic PRB of the true catheter in the config's fluid, its constant tip force as the system's wrench."""
    from ..physics.control.plant import DynamicPlant
    from ..physics.dynamics import DynamicPRB, Hydrodynamics
    from ..physics.loads import WrenchArrays

    p = cfg.plant
    prb = build_prb(p.model, cath, f"{source}: plant.model")
    f = p.fluid
    hyd = Hydrodynamics(f.added_mass_coefficient, f.drag_coefficient, f.linear_drag_ns_per_mm2, f.kelvin_voigt_time_s,
                        f.rotary_inertia)
    F = np.asarray(p.tip_force.force_n, float)
    wr = None if not F.any() else WrenchArrays(np.array([cath.length_mm]), np.array([True]), F.reshape(1, 1, 3),
                                                np.zeros((1, 1, 3)))
    label = f"{prb.name} dynamic"
    return label, DynamicPlant(DynamicPRB(prb, cath, hyd, wr), cath.n_coils, label, p.integration_dt_s,
                               p.integration_method, dist)


def shape_noise(cfg: ControlConfig, nominal: Catheter, source: str) -> tuple[ShapeNoise | None, Path | None]:
    """The measured shape's error model of ``measurement.shape`` (None without it) at equal fractions of the true
    catheter's length, and the shape set read (for the provenance)."""
    sh = cfg.measurement.shape
    if sh is None:
        return None, None
    L = _true_and_disturbances(cfg, nominal)[0].length_mm
    if sh.points is not None:
        s = np.linspace(0.0, L, sh.points)
        views = tuple(ViewError(tuple(v.direction), v.lateral_mm) for v in sh.views)
        return ShapeNoise(s, parametric_covariance(s, sh.iid_mm, sh.smooth_mm, sh.smooth_length_mm or 1.0, views)), None
    from ..artifacts import read_shape_set

    ss = read_shape_set(sh.shape_set)
    C = ss.position_cov_mm2
    field_ = "uncertainty/position_cov_mm2"
    if C is None:
        raise InputError(sh.shape_set, field_, "a shape set with per-point covariances (reconstruct's)")
    ok = ss.valid_mask() & np.all(np.isfinite(C), axis=(1, 2, 3))
    if not ok.any() or not ss.s_mm[-1] > 0:
        raise InputError(sh.shape_set, field_, "at least one valid frame with a finite covariance, and s_mm ending > 0")
    try:
        return ShapeNoise(ss.s_mm / ss.s_mm[-1] * L, block_covariance(C[ok].mean(axis=0))), Path(sh.shape_set)
    except ValueError as e:
        raise InputError(sh.shape_set, field_, f"a positive semi-definite covariance ({e})") from None


def build_model(cfg: ControlConfig, nominal: Catheter, source: str):
    """The controller's tip model and the inverse's forward model (label, tip model, forward)."""
    m = cfg.controller.model
    opts = solver_options(cfg.equilibrium)
    if m.type == "rod":
        rp = rod_params(m.rod, opts)
        return "rod", RodTipModel(nominal, rp, cfg.controller.fd_step_a), RodForward(nominal, rp, step_a=cfg.controller.fd_step_a)
    prb = build_prb(m, nominal, f"{source}: controller.model")
    return prb.name, PRBTipModel(prb, nominal, opts), PRBForward(prb, nominal, options=opts)


def build_target(cfg: ControlConfig) -> tuple[Callable[[float], np.ndarray], np.ndarray, np.ndarray, np.ndarray, bool]:
    """(r(t), matched basis (m, 3), feed-forward knot times, knot targets, static?)."""
    tg = cfg.target
    if tg.circle is not None:
        c = tg.circle
        E = plane_basis(c.normal)
        ctr = np.asarray(c.center_mm, float)

        def r(t):
            ph = c.start_angle_rad + 2.0 * np.pi * t / c.period_s
            return ctr + c.radius_mm * (math.cos(ph) * E[0] + math.sin(ph) * E[1])

        tk = np.arange(tg.feedforward_points) * c.period_s / tg.feedforward_points
        knots, static, normal = np.array([r(t) for t in tk]), False, tg.normal or c.normal
    else:
        ends = np.cumsum([p.hold_s for p in tg.points])
        X = np.array([p.position_mm for p in tg.points], float)

        def r(t):
            return X[min(int(np.searchsorted(ends, t, side="right")), len(X) - 1)]

        tk, knots, static, normal = np.concatenate([[0.0], ends[:-1]]), X, len(X) == 1, tg.normal
    basis = plane_basis(normal) if tg.match == "in_plane" else np.eye(3)
    return r, basis, tk, knots, static


def actuate_currents(path: Path, knots: np.ndarray, n_coils: int, source: str) -> tuple[np.ndarray, np.ndarray]:
    """The currents and reached flags of an actuate.h5 whose targets are ``knots`` (checked), else exit 2."""
    from ..artifacts import read_actuate

    a = read_actuate(path)
    field = "controller.feedforward_actuate"
    if a.target_mm.shape != knots.shape or not np.allclose(a.target_mm, knots, atol=1e-6):
        raise InputError(source, field, f"{path}: its {a.target_mm.shape[0]} targets are not the {knots.shape[0]} knots of "
                         "this target path (same circle and n_points = target.feedforward_points, or the same points)")
    if a.currents_a.shape[1] != n_coils:
        raise InputError(source, field, f"{path}: {a.currents_a.shape[1]} coils, the catheter has {n_coils}")
    return np.asarray(a.currents_a, float), np.asarray(a.reached, bool)


def feedforward(cfg: ControlConfig, fwd, basis, tk, knots, source: str = "config"):
    """The model inverted at the knots (``solve_tip_path``, as ``actuate`` does; or ``feedforward_actuate``'s currents)
    and u_ff(t) between them: linear in phase around a circle (periodic), held for points. Returns (u_ff, knot
    currents, reached)."""
    if cfg.controller.feedforward_actuate is not None:
        U, reached = actuate_currents(cfg.controller.feedforward_actuate, knots, fwd.n_coils, source)
    else:
        inv = solve_tip_path(fwd, knots, basis, options=InverseOptions(max_current_a=cfg.controller.max_current_a))
        U, reached = inv.currents_a, inv.reached
    U = np.where(np.isfinite(U), U, 0.0)
    if cfg.target.circle is not None:
        T = cfg.target.circle.period_s
        tt = np.concatenate([tk, [T]])
        UU = np.vstack([U, U[:1]])
        return (lambda t: np.array([np.interp(t % T, tt, UU[:, k]) for k in range(U.shape[1])])), U, reached
    return (lambda t: U[min(int(np.searchsorted(tk, t, side="right")) - 1, len(U) - 1)]), U, reached


def controller_options(cfg: ControlConfig, gain: float | None = None) -> ControllerOptions:
    """The controller's options of ``cfg`` (``gain`` replaces the config's, for studies)."""
    c = cfg.controller
    return ControllerOptions(c.gain if gain is None else gain, c.damping, c.rank_rtol, c.max_current_a, c.broyden,
                             c.broyden_weight, c.broyden_min_step_a, c.broyden_max_ratio)


def timing(cfg: ControlConfig) -> Timing:
    c = cfg.controller
    return Timing(cfg.timing.duration_s, cfg.timing.dt_s, cfg.measurement.imaging_rate_hz, cfg.measurement.latency_s,
                  math.inf if c.slew_a_per_s is None else c.slew_a_per_s)


# ---------------------------------------------------------------------------------------
# the stage
# ---------------------------------------------------------------------------------------
def run_control(cfg: ControlConfig, source: str = "config", on_phase: Callable[[str], None] | None = None) -> ControlResult:
    """Closed loop (and open loop) on the same plant and disturbances; metrics of both (force mode with contact:,
    :func:`run_force_control`)."""
    if cfg.contact is not None:
        return run_force_control(cfg, source, on_phase)
    nominal, _, cath_path = build_catheter(cfg.catheter)
    if nominal.n_coils == 0:
        raise InputError(source, "catheter.coil_sets", "a closed loop needs at least one coil")
    tim = timing(cfg)
    cfg.limits.check(tim.n_steps, "max_cases", source, "timing.duration_s", "simulation steps")
    sets = _thermal_sets(cfg, nominal, source)  # checked before the work
    plant_label, plant = build_plant(cfg, nominal, source)
    model_label, tip_model, fwd = build_model(cfg, nominal, source)
    r, basis, tk, knots, static = build_target(cfg)
    u_ff, U_knots, reached = feedforward(cfg, fwd, basis, tk, knots, source)
    c, me = cfg.controller, cfg.metrics
    ctl = DLSController(tip_model, controller_options(cfg), basis, u_ff if c.feedforward else None)
    noise, seed = cfg.measurement.noise_mm, cfg.measurement.seed
    shp, shape_set = shape_noise(cfg, nominal, source)
    if on_phase:
        on_phase("closed loop")
    closed = simulate_loop(plant, r, tim, controller=ctl, noise_mm=noise, seed=seed, shape_noise=shp)
    mc = loop_metrics(closed, basis, me.from_s, me.settle_tol_mm, static, me.growth_limit)
    opened = None
    if cfg.output.open_loop:
        if on_phase:
            on_phase("open loop")
        ol = simulate_loop(plant, r, tim, open_loop=lambda t: np.clip(u_ff(t), -c.max_current_a, c.max_current_a),
                           noise_mm=noise, seed=seed, shape_noise=shp)
        opened = ControlRun("open", ol, loop_metrics(ol, basis, me.from_s, me.settle_tol_mm, static, me.growth_limit))
    res = ControlResult(ControlRun("closed", closed, mc), opened, basis, list(nominal.coil_names), plant_label,
                        model_label, static, np.asarray(reached, bool), tk, U_knots,
                        [p for p in (cath_path, cfg.controller.feedforward_actuate, shape_set) if p is not None])
    if sets is not None:
        from ..models.thermal import heating

        res.heating = heating(sets, nominal, res.currents_a, cfg.thermal.model_copy(update={"dwell_s": cfg.timing.dt_s}))
    return res


def _thermal_sets(cfg: ControlConfig, nominal: Catheter, source: str):
    """The coil sets' lumped thermal models of ``thermal:`` (None without it); the section checked before the work."""
    if cfg.thermal is None:
        return None
    from ..models.thermal import build_thermal

    return build_thermal(cfg.thermal, nominal, source)


# ---------------------------------------------------------------------------------------
# figures and summary
# ---------------------------------------------------------------------------------------
def make_figures(res: ControlResult, stem: Path) -> list[Path]:
    """<stem>_tracking.png (matched components: target, true tips closed and open, measured tips),
    <stem>_error.png (true tracking error in time, closed and open, with the linearized spectral radius),
    <stem>_currents.png (applied currents, closed and open)."""
    from ..physics.control import tracking_error
    from ..reporting.figures import pyplot, save_figure

    plt = pyplot()
    stem, out = Path(stem), []
    E = res.basis if res.basis.shape[0] >= 2 else np.eye(3)[:2]
    c, o = res.closed.loop, None if res.open is None else res.open.loop
    fig, ax = plt.subplots(figsize=(6, 5.5))
    q = c.target_mm @ E[:2].T
    ax.plot(q[:, 0], q[:, 1], "k--", lw=1.2, label="target")
    if o is not None:
        qo = o.true_tip_mm @ E[:2].T
        ax.plot(qo[:, 0], qo[:, 1], color="tab:orange", lw=1.0, label=f"open loop ({res.model_label} feed-forward)")
    qc = c.true_tip_mm @ E[:2].T
    ax.plot(qc[:, 0], qc[:, 1], color="tab:blue", lw=1.2, label=f"closed loop ({res.model_label} model)")
    qm = c.measured_mm @ E[:2].T
    ax.plot(qm[:, 0], qm[:, 1], ".", color="tab:blue", ms=2, alpha=0.5, label="measured (closed loop)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("e1 (mm)")
    ax.set_ylabel("e2 (mm)")
    ax.set_title(f"true tip, plant {res.plant_label}, matched components")
    ax.legend(fontsize=7)
    out.append(save_figure(fig, stem.with_name(stem.name + "_tracking.png")))
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(c.t_s, tracking_error(c, res.basis), color="tab:blue", label=f"closed: RMS {res.closed.metrics.rms_error_mm:.3g} mm")
    if o is not None:
        ax.plot(o.t_s, tracking_error(o, res.basis), color="tab:orange", label=f"open: RMS {res.open.metrics.rms_error_mm:.3g} mm")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("true tracking error (mm)")
    if np.isfinite(c.spectral_radius).any():
        ax2 = ax.twinx()
        ax2.plot(c.update_t_s, c.spectral_radius, ".", color="tab:green", ms=2)
        ax2.axhline(1.0, color="tab:green", lw=0.6, ls=":")
        ax2.set_ylabel("linearized spectral radius", color="tab:green")
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title(f"closed: {res.closed.metrics.status}" + ("" if res.open is None else f"; open/closed RMS ×{res.improvement:.2f}"))
    out.append(save_figure(fig, stem.with_name(stem.name + "_error.png")))
    out.append(_currents_figure(res.coil_names, c, o, stem))
    return out


def _currents_figure(coil_names, c, o, stem: Path) -> Path:
    """<stem>_currents.png: the applied currents of the closed loop ``c`` and the open loop ``o`` (or None)."""
    from ..reporting.figures import pyplot, save_figure

    fig, ax = pyplot().subplots(figsize=(8, 4))
    for k, name in enumerate(coil_names):
        col = f"C{k % 10}"
        ax.plot(c.t_s, c.currents_a[:, k], color=col, label=f"{name} closed")
        if o is not None:
            ax.plot(o.t_s, o.currents_a[:, k], color=col, ls="--", lw=0.9, label=f"{name} open")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("current (A)")
    ax.legend(fontsize=6, ncol=2)
    return save_figure(fig, stem.with_name(stem.name + "_currents.png"))


def summary_lines(res: ControlResult) -> list[str]:
    """The human summary: each run's metrics and status, and the improvement of closing the loop."""
    lines = []
    for r in (res.closed, res.open):
        if r is None:
            continue
        m = r.metrics
        lines.append(f"{r.kind:6s} loop: RMS {m.rms_error_mm:.3g} mm, max {m.max_error_mm:.3g} mm, currents RMS "
                     f"{m.current_rms_a:.3g} A / peak {m.current_peak_a:.3g} A: {m.status}" + (f" ({m.reason})" if m.reason else ""))
    m = res.closed.metrics
    if np.isfinite(m.spectral_radius_max):
        lines.append(f"closed loop linearized at the updates: spectral radius median {m.spectral_radius_median:.3g}, "
                     f"max {m.spectral_radius_max:.3g} (< 1: linearly stable; slew limits and saturation not included)")
    if res.static_target:
        lines.append(f"settling time {m.settling_time_s:.3g} s, overshoot {m.overshoot_pct:.3g} %")
    if res.open is not None:
        lines.append(f"open-loop RMS / closed-loop RMS = {res.improvement:.3g} (plant {res.plant_label}, model {res.model_label})")
    if not res.ff_reached.all():
        lines.append(f"feed-forward: the {res.model_label} inverse did not reach {int((~res.ff_reached).sum())} of "
                     f"{res.ff_reached.size} knot(s) (it uses the closest currents)")
    return lines


# ---------------------------------------------------------------------------------------
# force mode: regulation of the tip contact force (contact: in the config)
# ---------------------------------------------------------------------------------------
@dataclass
class ForceRun:
    kind: str  # "closed" | "open"
    loop: object  # physics.control.force.ForceLoopResult
    metrics: object  # physics.control.force_metrics.ForceMetrics


@dataclass
class ForceControlResult:
    """Force regulation at tip contact: the closed (and open) loop on the same contact plant."""

    closed: ForceRun
    open: ForceRun | None
    coil_names: list[str]
    plant_label: str
    model_label: str
    tangent: np.ndarray  # (3,) unit, in the surface at the first target
    match_tangent: bool
    max_force_n: float
    ff_reached: np.ndarray  # (P,) the feed-forward inverse reached (stable) each target
    ff_reason: list[str]
    ff_knots_t_s: np.ndarray
    ff_knots_a: np.ndarray  # (P, K)
    inputs: list[Path] = field(default_factory=list)
    heating: object = None
    mode: str = "force"

    @property
    def currents_a(self) -> np.ndarray:
        return self.closed.loop.currents_a

    @property
    def improvement(self) -> float:
        """Open-loop RMS force error / closed-loop RMS force error (NaN without the open loop)."""
        if self.open is None or not self.closed.metrics.rms_force_error_n > 0:
            return float("nan")
        return self.open.metrics.rms_force_error_n / self.closed.metrics.rms_force_error_n


def _force_parts(cfg: ControlConfig, nominal: Catheter, source: str):
    """(plant label, plant, model label, controller's contact model, nominal PRB, surface, targets, unit tangent)."""
    from ..models.contact import build_surface
    from ..models.control_contact import PRBContactModel, prb_contact_map
    from ..physics.control.force import ContactPlant, ForceTarget

    cc, p = cfg.contact, cfg.plant
    surf = build_surface(cc, source, nominal)
    on = [float(surf.distance(np.asarray(t.point_mm, float))) for t in cc.targets]
    bad = int(np.argmax(np.abs(on)))
    if abs(on[bad]) > 1e-6 * max(1.0, nominal.length_mm):
        raise InputError(source, f"contact.targets[{bad}].point_mm", f"a point on the surface (it lies {on[bad]:.4g} mm off it)")
    cath, dist = _true_and_disturbances(cfg, nominal)
    opts = solver_options(cfg.equilibrium)
    true_surf = build_surface(cc, source, cath)  # the true tube's radius
    prb_true = build_prb(p.model, cath, f"{source}: plant.model")
    plant = ContactPlant(prb_contact_map(prb_true, cath, true_surf, opts), nominal.n_coils, prb_true.name, p.lag_tau_s, dist)
    prb = build_prb(cfg.controller.model, nominal, f"{source}: controller.model")
    pts = np.array([surf.centre_point(np.asarray(t.point_mm, float)) for t in cc.targets])
    target = ForceTarget(np.array([t.force_n for t in cc.targets]), pts, np.array([t.hold_s for t in cc.targets]))
    nu = surf.normal_at(pts[0])
    tg = np.asarray(cc.tangent, float) - (np.asarray(cc.tangent, float) @ nu) * nu
    if not np.linalg.norm(tg) > 1e-6 * np.linalg.norm(cc.tangent):
        raise InputError(source, "contact.tangent", "a direction in the surface at the first target (it lies along the "
                                                    "surface normal there)")
    return prb_true.name, plant, prb.name, PRBContactModel(prb, nominal, surf, opts), prb, surf, target, tg / np.linalg.norm(tg)


def run_force_control(cfg: ControlConfig, source: str = "config", on_phase: Callable[[str], None] | None = None):
    """Force regulation: the closed loop (feed-forward from actuate's contact inverse + feedback on the measured force)
    and the open loop (the feed-forward alone) on the same true contact plant."""
    from ..models.control_contact import contact_feedforward, lateral_stiffness_n_per_mm
    from ..physics.control.force import ForceController, simulate_force_loop
    from ..physics.control.force_metrics import force_metrics

    nominal, _, cath_path = build_catheter(cfg.catheter)
    if nominal.n_coils == 0:
        raise InputError(source, "catheter.coil_sets", "a closed loop needs at least one coil")
    tim, cc, c, me = timing(cfg), cfg.contact, cfg.controller, cfg.metrics
    cfg.limits.check(tim.n_steps, "max_cases", source, "timing.duration_s", "simulation steps")
    sets = _thermal_sets(cfg, nominal, source)
    plant_label, plant, model_label, model, prb, surf, target, tg = _force_parts(cfg, nominal, source)
    inv = contact_feedforward(prb, nominal, surf, target.point_mm, target.force_n, tg, c.max_current_a,
                              solver_options(cfg.equilibrium), cc.feedforward_restarts)
    U = np.where(np.isfinite(inv.currents_a), inv.currents_a, 0.0)
    tk = np.concatenate([[0.0], np.cumsum(target.hold_s)[:-1]])
    u_ff = lambda t: U[target.index(t)]  # noqa: E731
    w = cc.force_weight_mm_per_n or 1.0 / lateral_stiffness_n_per_mm(nominal)
    ctl = ForceController(model, controller_options(cfg), w, tg if cc.match_tangent else None,
                          u_ff if c.feedforward else None)
    kw = dict(force_noise_n=cc.force_noise_n, noise_mm=cfg.measurement.noise_mm, seed=cfg.measurement.seed)
    metr = lambda r: force_metrics(r, me.from_s, cc.settle_tol_n, cc.max_force_n, tg if cc.match_tangent else None,  # noqa: E731
                                   me.growth_limit)
    if on_phase:
        on_phase("closed loop")
    closed = simulate_force_loop(plant, target, tim, controller=ctl, **kw)
    opened = None
    if cfg.output.open_loop:
        if on_phase:
            on_phase("open loop")
        ol = simulate_force_loop(plant, target, tim, open_loop=lambda t: np.clip(u_ff(t), -c.max_current_a, c.max_current_a), **kw)
        opened = ForceRun("open", ol, metr(ol))
    res = ForceControlResult(ForceRun("closed", closed, metr(closed)), opened, list(nominal.coil_names), plant_label,
                             model_label, tg, cc.match_tangent, cc.max_force_n, np.asarray(inv.converged, bool),
                             list(inv.reason), tk, U, [p for p in (cath_path,) if p is not None])
    if sets is not None:
        from ..models.thermal import heating

        res.heating = heating(sets, nominal, res.currents_a, cfg.thermal.model_copy(update={"dwell_s": cfg.timing.dt_s}))
    return res


def make_force_figures(res: ForceControlResult, stem: Path) -> list[Path]:
    """<stem>_force.png (target, true force closed and open, measured force, the limit) and <stem>_currents.png."""
    from ..reporting.figures import pyplot, save_figure

    plt = pyplot()
    stem, out = Path(stem), []
    c, o = res.closed.loop, None if res.open is None else res.open.loop
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(c.t_s, 1e3 * c.target_force_n, "k--", lw=1.2, label="target")
    if o is not None:
        ax.plot(o.t_s, 1e3 * o.force_n, color="tab:orange", lw=1.0,
                label=f"open loop: RMS error {1e3 * res.open.metrics.rms_force_error_n:.3g} mN")
    ax.plot(c.t_s, 1e3 * c.force_n, color="tab:blue", lw=1.2,
            label=f"closed loop: RMS error {1e3 * res.closed.metrics.rms_force_error_n:.3g} mN")
    ax.plot(c.frame_arrival_s, 1e3 * c.measured_force_n, ".", color="tab:blue", ms=2, alpha=0.5, label="measured (arrival)")
    ax.axhline(1e3 * res.max_force_n, color="tab:red", lw=0.8, ls=":", label="max_force_n")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("normal contact force (mN)")
    ax.set_title(f"plant {res.plant_label}, model {res.model_label}: closed {res.closed.metrics.status}")
    ax.legend(fontsize=7)
    out.append(save_figure(fig, stem.with_name(stem.name + "_force.png")))
    out.append(_currents_figure(res.coil_names, c, o, stem))
    return out


def force_summary_lines(res: ForceControlResult) -> list[str]:
    """Each run's force metrics and status, the flags, and the improvement of closing the loop."""
    lines = []
    for r in (res.closed, res.open):
        if r is None:
            continue
        m = r.metrics
        lines.append(f"{r.kind:6s} loop: force error RMS {1e3 * m.rms_force_error_n:.3g} mN, max "
                     f"{1e3 * m.max_force_error_n:.3g} mN, max force {1e3 * m.max_force_n:.3g} mN, contact lost "
                     f"{100 * m.lost_contact_fraction:.3g} % of the window, currents RMS {m.current_rms_a:.3g} A: {m.status}"
                     + (f" ({m.reason})" if m.reason else ""))
        if res.match_tangent and np.isfinite(m.rms_tangent_error_mm):
            lines.append(f"        tip along the tangent: RMS error {m.rms_tangent_error_mm:.3g} mm")
    m = res.closed.metrics
    if np.isfinite(m.settling_time_s):
        lines.append(f"the force error stays ≤ settle_tol_n from {m.settling_time_s:.3g} s on"
                     + (f"; overshoot {m.overshoot_pct:.3g} %" if np.isfinite(m.overshoot_pct) else ""))
    if res.open is not None:
        lines.append(f"open-loop / closed-loop force error RMS = {res.improvement:.3g} (plant {res.plant_label}, "
                     f"model {res.model_label})")
    for i in np.flatnonzero(~res.ff_reached):
        lines.append(f"feed-forward: the {res.model_label} contact inverse did not reach target {i} ({res.ff_reason[i]}); "
                     "it uses the closest currents")
    return lines
