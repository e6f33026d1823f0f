"""``dynamics:`` of a simulate config → the dynamic PRB (issue 25; docs/dynamics.md): the time series as a shape
set (one case per kept time step, lab frame) with the joint rates, the energies, the base pose, the modes about
the equilibria of the first and the last currents, and the step-response metrics of the tip; with ``contact:``, the
tip contact as a load (:mod:`.dynamics_contact`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..artifacts import ShapeSet
from ..config import SimulateConfig
from ..errors import InputError
from ..physics._so3 import matrix_to_quat
from ..physics.dynamics import (BaseSine, BaseTable, CurrentsSine, CurrentsStep, CurrentsTable, DynamicPRB,
                                Hydrodynamics, Modes, StepMetrics, modal_analysis, phase_error, simulate, step_metrics)
from ..physics.prb import solve_cases
from .dynamics_contact import ContactSummary, apply_contact, build_tip_contact, contact_equilibria
from .inputs import build_catheter, build_prb, read_numeric_csv, sample_arc_lengths, wrench_arrays
from .shapes import solver_options

BASE_COLUMNS = ["time_s", "x_mm", "y_mm", "z_mm", "rx_rad", "ry_rad", "rz_rad"]


@dataclass
class DynamicsRun:
    """The dynamic simulation of a config: the shape set (with its ``dynamics/``, ``modes/`` and ``step_response/``
    extras), the modes about the first and last currents' equilibria, the tip's step metrics (None when the
    currents end where they start) and the run's status."""

    shapes: ShapeSet
    modes_initial: Modes
    modes_final: Modes
    step: StepMetrics | None
    step_axis: np.ndarray | None  # unit vector of the tip's step (lab)
    tip_initial_mm: np.ndarray
    tip_final_mm: np.ndarray
    converged: bool
    message: str
    wall_s: float
    t_end_s: float
    method: str
    dt_s: float
    step_input: bool  # the currents are a step (the metrics are then from the step on)
    contact: ContactSummary | None = None  # with contact: (its flags are in the shape set)


def _per_coil(values, nc: int, source: str, field: str) -> np.ndarray:
    v = np.asarray(values, float)
    if v.shape != (nc,):
        raise InputError(source, field, f"expected one value per coil ({nc}), got {v.size}")
    return v


def build_currents(d, catheter, source: str):
    """The currents input of ``dynamics.currents`` (and the files read)."""
    nc = catheter.n_coils
    c = d.currents
    if c.step is not None:
        f = "dynamics.currents.step"
        return CurrentsStep(c.step.time_s, _per_coil(c.step.before_a, nc, source, f + ".before_a"),
                            _per_coil(c.step.after_a, nc, source, f + ".after_a")), []
    if c.sine is not None:
        f = "dynamics.currents.sine"
        return CurrentsSine(*(_per_coil(getattr(c.sine, k), nc, source, f"{f}.{k}")
                              for k in ("offset_a", "amplitude_a", "frequency_hz", "phase_rad"))), []
    if nc == 0:
        raise InputError(source, "dynamics.currents.csv", "currents given, but the catheter has no coil sets")
    cols = ["time_s"] + [f"{n}_a" for n in catheter.coil_names]
    tab = read_numeric_csv(c.csv, cols, "s, A", "time", "time_s and one column per coil", other_columns=("time_index",))
    t = tab[:, 0]
    if np.any(np.diff(t) <= 0):
        i = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise InputError(c.csv, "time_s", f"times must increase strictly (row {i + 2}: {t[i + 1]} after {t[i]})")
    if t[0] > 0 or t[-1] < d.t_end_s:
        raise InputError(c.csv, "time_s", f"the table covers [{t[0]}, {t[-1]}] s, the simulation [0, {d.t_end_s}] s")
    return CurrentsTable(t, tab[:, 1:]), [Path(c.csv)]


def build_base_motion(d, source: str):
    """The base motion of ``dynamics.base_motion`` (None: fixed) and the files read."""
    b = d.base_motion
    if b is None:
        return None, []
    if b.sine is not None:
        return BaseSine(np.array(b.sine.amplitude_mm), np.array(b.sine.rotation_amplitude_rad), b.sine.frequency_hz,
                        b.sine.phase_rad), []
    tab = read_numeric_csv(b.csv, BASE_COLUMNS, "s, mm, rad", "time", ", ".join(BASE_COLUMNS), other_columns=())
    t = tab[:, 0]
    if tab.shape[0] < 4 or np.any(np.diff(t) <= 0):
        raise InputError(b.csv, "time_s", "at least 4 rows with strictly increasing times")
    if t[0] > 0 or t[-1] < d.t_end_s:
        raise InputError(b.csv, "time_s", f"the table covers [{t[0]}, {t[-1]}] s, the simulation [0, {d.t_end_s}] s")
    return BaseTable(t, tab[:, 1:4], tab[:, 4:7]), [Path(b.csv)]


def _check(cfg: SimulateConfig, source: str) -> None:
    a = cfg.actuation
    if cfg.model.type != "prb":
        raise InputError(source, "model.type", "dynamics needs the PRB model (the rod is static)")
    if getattr(cfg, "thermal", None) is not None:
        raise InputError(source, "thermal", "the coil heating is not computed along a dynamic run yet: remove thermal or "
                         "dynamics")
    if a.currents_csv is not None or a.currents_a is not None or a.load_set is not None:
        raise InputError(source, "actuation", "with dynamics the currents come from dynamics.currents; actuation may "
                         "only give wrenches")


def _equilibria(m, catheter, I2: np.ndarray, wrenches, source: str, tc=None, options=None):
    from ..physics.loads import WrenchArrays

    wr = None
    if wrenches is not None:
        wr = WrenchArrays(wrenches.s_mm, wrenches.world, np.repeat(wrenches.force_n, 2, 0),
                          np.repeat(wrenches.torque_nmm, 2, 0))
    if tc is not None:
        return contact_equilibria(m, catheter, I2, wr, tc, options, source)
    eq = solve_cases(m, catheter, currents_a=I2 if catheter.n_coils else None, wrenches=wr)
    if not eq.converged.all():
        raise InputError(source, "dynamics.currents", "the equilibrium (eq. 8) of the first or last currents did not "
                         "converge: no modes or step response to report")
    return eq


def _modes_extras(prefix: str, md: Modes, dt: float, method: str) -> dict:
    return {
        f"modes/{prefix}/natural_hz": (md.natural_hz, "Hz", "natural frequency |λ|/2π of each mode"),
        f"modes/{prefix}/undamped_hz": (md.undamped_hz, "Hz", "undamped frequency (K φ = ω² M φ)"),
        f"modes/{prefix}/damping_ratio": (md.damping_ratio, "", "damping ratio −Re λ/|λ|"),
        f"modes/{prefix}/kind": (np.asarray(md.kind, dtype=object), "", "bend or twist"),
        f"modes/{prefix}/frequency_error": (phase_error(np.nan_to_num(md.undamped_hz, nan=0.0) + 1e-300, dt, method), "",
                                            "relative frequency error of the integrator at this mode and step"),
    }


def _system(cfg: SimulateConfig, catheter, source: str, contact=None):
    """The PRB model, the dynamic system (fluid, constant wrenches, tip contact) and the wrenches of a config."""
    m = build_prb(cfg.model, catheter, source)
    wr = wrench_arrays(cfg.actuation.wrenches, catheter, 1, source)
    f = cfg.dynamics.fluid
    hyd = Hydrodynamics(f.added_mass_coefficient, f.drag_coefficient, f.linear_drag_ns_per_mm2, f.kelvin_voigt_time_s,
                        f.rotary_inertia)
    return m, DynamicPRB(m, catheter, hyd, wr, contact=contact), wr


def _checked_base(d, source: str):
    base, files = build_base_motion(d, source)
    if base is not None:
        b0 = base.states(np.zeros(1))[0]
        if np.abs(b0[:3]).max() > 1e-9 or np.abs(b0[9:18] - np.eye(3).ravel()).max() > 1e-9:
            raise InputError(source, "dynamics.base_motion", "the base must start at the origin, unrotated (t = 0)")
    return base, files


def _kept(n: int, every: int) -> np.ndarray:
    """Indices of the kept instants: every ``every``-th, the last always."""
    keep = np.arange(0, n, every)
    return keep if keep[-1] == n - 1 else np.append(keep, n - 1)


def _step_response(d, t: np.ndarray, tip: np.ndarray, tips: np.ndarray, f1_hz: float, length_mm: float):
    """The tip's step metrics along its step toward the last currents' equilibrium (None when it does not move);
    times from the step of a ``step`` input; settled only after a first-mode period in the band."""
    span = tips[1] - tips[0]
    if np.linalg.norm(span) <= 1e-9 * length_mm:
        return None, None
    axis = span / np.linalg.norm(span)
    y = (tip - tips[0]) @ axis
    t0 = d.currents.step.time_s if d.currents.step is not None else 0.0
    after = t >= t0 - 1e-12
    hold = 1.0 / f1_hz if np.isfinite(f1_hz) and f1_hz > 0 else 0.0
    if after.sum() < 3:
        return None, axis
    return step_metrics(t[after] - t0, y[after], float(np.linalg.norm(span)), d.settling_band, hold), axis


def _series_extras(r, keep: np.ndarray) -> dict:
    T = keep.size
    return {
        "dynamics/time_s": (r.time_s[keep], "s", "(T,) time of each case"),
        "dynamics/theta_dot_rad_per_s": (r.theta_dot[keep], "rad/s", "(T, n, 3) joint rates"),
        "dynamics/kinetic_energy_nmm": (r.kinetic_nmm[keep], "N·mm", "(T,) kinetic energy of the links with their added mass"),
        "dynamics/potential_energy_nmm": (r.potential_nmm[keep], "N·mm", "(T,) potential U of eq. (8)"),
        "dynamics/base_position_mm": (r.base[keep, :3], "mm", "(T, 3) base mount position (lab)"),
        "dynamics/base_rotation": (r.base[keep, 9:18].reshape(T, 3, 3), "", "(T, 3, 3) base mount orientation (lab)"),
        "dynamics/newton_iterations": (np.concatenate([[0], r.newton_iterations])[keep], "",
                                       "(T,) Newton iterations of the step ending there"),
    }


def _step_extras(step: StepMetrics | None, axis) -> dict:
    if step is None:
        return {}
    return {
        "step_response/overshoot": (np.float64(step.overshoot), "", "overshoot of the tip along the step"),
        "step_response/peak_time_s": (np.float64(step.peak_time_s), "s", "time of the largest excursion, from the step"),
        "step_response/settling_time_s": (np.float64(step.settling_time_s), "s", "settling time from the step (NaN: "
                                          "not settled, or in the band for less than a first-mode period)"),
        "step_response/damped_frequency_hz": (np.float64(step.damped_frequency_hz), "Hz", "from the up-crossings"),
        "step_response/axis": (axis, "", "(3,) unit direction of the tip's step (lab)"),
        "step_response/band": (np.float64(step.band), "", "settling band (fraction of the step)"),
    }


def simulate_dynamics(cfg: SimulateConfig, source: str = "config", progress=None) -> tuple[DynamicsRun, list[Path]]:
    """Run ``cfg.dynamics`` (module docstring); returns the run and the input files read."""
    _check(cfg, source)
    d = cfg.dynamics
    catheter, _, cath_path = build_catheter(cfg.catheter)
    cfg.limits.check(d.n_steps, "max_cases", source, "dynamics.dt_s", "time steps")
    currents, files = build_currents(d, catheter, source)
    base, bfiles = _checked_base(d, source)
    tc = build_tip_contact(cfg, catheter, source)
    m, sy, wr = _system(cfg, catheter, source, tc)
    I2 = currents.at(np.array([0.0, d.t_end_s]))
    eq = _equilibria(m, catheter, I2, wr, source, tc, solver_options(cfg.solver))
    r = simulate(sy, currents, d.t_end_s, d.dt_s, d.method, theta0=eq.theta[0] if d.start_at_equilibrium else None,
                 base_motion=base, rtol=d.newton_rtol, progress=progress)
    keep = _kept(r.time_s.size, d.output_every)
    x, R = sy.frames(r.theta[keep], r.base[keep], sample_arc_lengths(catheter, cfg.output.n_samples))
    md0, md1 = (modal_analysis(sy, eq.theta[k], I2[k]) for k in (0, 1))
    tips = sy.frames(eq.theta, np.repeat(r.base[:1], 2, 0), [catheter.length_mm])[0][:, 0]  # base at t = 0: rest
    step, axis = _step_response(d, r.time_s[keep], x[:, -1], tips, md1.natural_hz[0], catheter.length_mm)
    extras = {**_series_extras(r, keep), **_modes_extras("initial", md0, d.dt_s, d.method),
              **_modes_extras("final", md1, d.dt_s, d.method), **_step_extras(step, axis)}
    ok = np.ones(keep.size, bool)
    shapes = ShapeSet(
        s_mm=sample_arc_lengths(catheter, cfg.output.n_samples), positions_mm=x, quaternions_wxyz=matrix_to_quat(R),
        currents_a=r.currents_a[keep], coil_names=list(catheter.coil_names), model=f"{m.name}-dynamic", valid=ok,
        flag_reason=np.array([""] * keep.size, dtype=object), converged=ok,
        iterations=extras["dynamics/newton_iterations"][0], joint_angles_rad=r.theta[keep], prb_lengths_mm=m.lengths_mm,
        prb_stiffness_nmm_per_rad=m.stiffness_nmm_per_rad, extras=extras)
    cs = None
    if tc is not None:
        cs = apply_contact(shapes, sy, r, keep, d, d.contact.penetration_tolerance_mm)
    run = DynamicsRun(shapes, md0, md1, step, axis, tips[0], tips[1], r.converged, r.message, r.wall_s, d.t_end_s,
                      d.method, d.dt_s, d.currents.step is not None, cs)
    return run, ([cath_path] if cath_path else []) + files + bfiles
