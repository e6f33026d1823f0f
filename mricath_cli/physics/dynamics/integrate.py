"""Time integration of the dynamic PRB (issue 25; docs/dynamics.md).

Two implicit one-step methods on the first-order system (θ, θ̇), each stage solved by Newton on the
stage acceleration A with Θ = Θ̂ + α² A, V = V̂ + α A (:func:`._kernel.solve_stage`):

- ``"midpoint"``: the implicit midpoint rule (α = h/2, one stage at t + h/2). A-stable, symmetric,
  order 2; no numerical damping: with no damping and no drag the energy error stays O(h²) without
  drift. Use it to validate, and where the unresolved modes are damped physically.
- ``"sdirk2"``: Alexander's two-stage SDIRK (α = γ h, γ = 1 − 1/√2). L-stable, stiffly accurate,
  order 2: modes far above 1/h are damped numerically (the twist and high bending modes of a fine
  chain), the resolved ones to O((ω h)²).

Fixed step h (``dt_s``). Justification: the response of interest is the first few bending modes,
known in advance from the modal analysis (:mod:`.modal`); both methods are unconditionally stable, so h
is chosen for accuracy alone: the relative frequency error of a mode is (ω h)²/12 for the midpoint rule
(its discrete oscillator turns by 2 arctan(ω h / 2) per step), reported per mode by
:func:`phase_error` (e.g. 40 steps per period of the third mode → 0.2 %). A step-size controller would
shrink h for the stiff modes we deliberately leave unresolved. Every stage's Newton must converge
(else the run stops there and says so).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .._threads import single_threaded
from . import _kernel
from .inputs import base_at_rest
from .system import DynamicPRB

METHODS = {"midpoint": _kernel.MIDPOINT, "sdirk2": _kernel.SDIRK2}
CHUNK_STEPS = 500
"""Steps per compiled call (inputs are sampled per chunk: bounded memory, a progress report per chunk)."""


@dataclass
class DynamicResult:
    """A simulated time series (T + 1 instants, t_0 included).

    ``theta``, ``theta_dot`` (T+1, n, 3); ``kinetic_nmm``, ``potential_nmm`` (T+1,): the links' kinetic
    energy (with their added mass) and eq. (8)'s potential U; ``base`` (T+1, 24) base states;
    ``currents_a`` (T+1, n_coils); ``newton_iterations``, ``matrices`` (T,) per step;
    ``converged``: every step's Newton converged; ``message`` says where it stopped otherwise;
    ``contact`` (T+1, CS): the tip contact's state (:mod:`._contact_kernel`: λ, f_t (3, lab), gap, U_c, P_c, δ̇;
    zeros without contact).
    """

    time_s: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    kinetic_nmm: np.ndarray
    potential_nmm: np.ndarray
    base: np.ndarray
    currents_a: np.ndarray
    newton_iterations: np.ndarray
    matrices: np.ndarray
    converged: bool
    message: str
    method: str
    dt_s: float
    wall_s: float
    contact: np.ndarray | None = None

    @property
    def contact_energy_nmm(self) -> np.ndarray:
        """U_c = ½ k δ² of the tip contact (T+1,), N·mm."""
        return np.zeros_like(self.kinetic_nmm) if self.contact is None else self.contact[:, 5]

    @property
    def contact_dissipated_nmm(self) -> np.ndarray:
        """Work dissipated by the contact's damping and friction since t = 0 (T+1,), N·mm: the trapezoidal
        integral of P_c ≥ 0 over the steps (O(h²))."""
        if self.contact is None:
            return np.zeros_like(self.kinetic_nmm)
        P = self.contact[:, 6]
        return np.concatenate([[0.0], np.cumsum(0.5 * self.dt_s * (P[1:] + P[:-1]))])

    @property
    def energy_nmm(self) -> np.ndarray:
        """T + U + U_c (N·mm): with the contact's potential."""
        return self.kinetic_nmm + self.potential_nmm + self.contact_energy_nmm


def _stage_times(method: str, t: np.ndarray, h: float) -> np.ndarray:
    """(C, S+1) input times per step: the stage times, then the step end."""
    if method == "midpoint":
        return np.stack([t + 0.5 * h, t + h], axis=1)
    return np.stack([t + _kernel.GAMMA * h, t + h, t + h], axis=1)


def _check(system: DynamicPRB, currents, t_end_s: float, dt_s: float, method: str):
    if method not in METHODS:
        raise ValueError(f"method must be one of {sorted(METHODS)}, got {method!r}")
    if not (np.isfinite(dt_s) and dt_s > 0 and np.isfinite(t_end_s) and t_end_s > 0):
        raise ValueError(f"need dt_s > 0 and t_end_s > 0, got {dt_s}, {t_end_s}")
    if currents.n_coils != system.catheter.n_coils:
        raise ValueError(f"currents have {currents.n_coils} coils, the catheter {system.catheter.n_coils}")
    if not currents.covers(0.0, t_end_s):
        raise ValueError(f"the currents do not cover [0, {t_end_s}] s")


@single_threaded
def simulate(system: DynamicPRB, currents, t_end_s: float, dt_s: float, method: str, theta0=None, theta_dot0=None,
             base_motion=None, rtol: float = 1e-9, max_iter: int = 25, exact_newton: bool = False,
             progress=None) -> DynamicResult:
    """Integrate the equations of motion from t = 0 to ``t_end_s`` with steps ``dt_s`` (module docstring).

    Parameters
    ----------
    system : DynamicPRB
    currents : CurrentsTable | CurrentsStep | CurrentsSine
        Coil currents in time (:mod:`.inputs`).
    t_end_s, dt_s : float
        End time and step (the last step ends at ``ceil(t_end/dt)·dt``).
    method : {"midpoint", "sdirk2"}
    theta0, theta_dot0 : (n, 3), optional
        Initial state (default: straight, at rest).
    base_motion : BaseSine | BaseTable, optional
        Prescribed base pose in time (default: fixed at the origin).
    rtol : float
        Newton tolerance relative to the largest force term (:func:`._kernel.solve_stage`).
    exact_newton : bool
        Newton matrix with the velocity and configuration derivatives of the inertial and drag forces
        (:func:`._kernel.newton_matrix`); False: the simplified matrix M + α C_KV + α² K_t.
    progress : callable, optional
        Called with the fraction done after each chunk.
    """
    _check(system, currents, t_end_s, dt_s, method)
    n = system.n_joints
    S = 1 if method == "midpoint" else 2
    steps = int(np.ceil(t_end_s / dt_s - 1e-9))
    theta = np.zeros((n, 3)) if theta0 is None else np.array(theta0, float).reshape(n, 3)
    v = np.zeros((n, 3)) if theta_dot0 is None else np.array(theta_dot0, float).reshape(n, 3)
    li = system.inertia
    N = 3 * n
    LU, piv, lu_state = np.empty((N, N)), np.zeros(N, np.int64), np.zeros(2)
    Ag = np.zeros((S + 1, n, 3))
    floor = 1e-14 * max(1.0, float(np.abs(system.stiff).max()))
    out_th, out_v = np.empty((steps + 1, n, 3)), np.empty((steps + 1, n, 3))
    out_T, out_U = np.empty(steps + 1), np.empty(steps + 1)
    its, mats = np.zeros(steps, np.int64), np.zeros(steps, np.int64)
    out_c = np.zeros((steps + 1, _kernel.CS))
    states = (lambda t: base_at_rest(np.size(t))) if base_motion is None else base_motion.states
    base0 = states(np.zeros(1))
    fw, tw, mub, bf = system.loads_in_base(currents.at(np.zeros(1)), base0)
    out_T[0], out_U[0] = _kernel.end_energy(system.lengths, system.stiff, theta, v, base0[0], li.mt, li.ma, li.ir, li.ip,
                                            li.drag_zeta_mm, li.drag_quad, li.drag_lin, system.s, fw[0], system.fb,
                                            tw[0], system.tb, mub[0], bf[0], system.cp, out_c[0], _prb_ws(n),
                                            _kernel.dyn_workspace(n))
    out_th[0], out_v[0] = theta, v
    code = _kernel.MIDPOINT if method == "midpoint" else _kernel.SDIRK2

    def chunk(C, done):
        tt = _stage_times(method, (done + np.arange(C)) * dt_s, dt_s)
        base = states(tt.ravel())
        fw, tw, mub, bf = system.loads_in_base(currents.at(tt.ravel()), base)
        sh = lambda a: np.ascontiguousarray(a.reshape((C, S + 1) + a.shape[1:]))  # noqa: E731
        return _kernel.run_chunk(code, float(dt_s), system.lengths, system.stiff, system.kvc, li.mt, li.ma, li.ir,
                                 li.ip, li.drag_zeta_mm, li.drag_quad, li.drag_lin, system.s, sh(fw), system.fb, sh(tw),
                                 system.tb, sh(mub), sh(bf), system.cp, sh(base), theta, v, Ag, LU, piv, lu_state,
                                 float(rtol), floor, int(max_iter), bool(exact_newton), out_th[done + 1:],
                                 out_v[done + 1:], out_T[done + 1:], out_U[done + 1:], out_c[done + 1:], its[done:],
                                 mats[done:])

    chunk(0, 0)  # loads (or compiles) the kernel before the clock starts: wall_s is the integration alone
    t0 = time.perf_counter()
    done, message = 0, ""
    while done < steps:
        C = min(CHUNK_STEPS, steps - done)
        k = chunk(C, done)
        done += k
        if k < C:
            message = f"Newton did not converge in the step from t = {done * dt_s:.6g} s"
            if system.contact is not None and out_c[done, 4] < 0.05 * float(np.max(system.lengths)):
                message += (" (tip at the contact surface, gap {:.3g} mm: the step cannot resolve the contact; shorten "
                            "dt_s or lower the contact stiffness)".format(out_c[done, 4]))
            break
        if progress is not None:
            progress(done / steps)
    wall = time.perf_counter() - t0
    m = done + 1
    times = dt_s * np.arange(m)
    return DynamicResult(times, out_th[:m], out_v[:m], out_T[:m], out_U[:m], states(times), currents.at(times),
                         its[:done], mats[:done], done == steps, message, method, float(dt_s), wall,
                         None if system.contact is None else out_c[:m])


def _prb_ws(n: int):
    from ..prb._kernel import workspace

    return workspace(n)


def phase_error(frequency_hz, dt_s: float, method: str) -> np.ndarray:
    """Relative frequency error of the discrete undamped oscillator at each frequency: the midpoint rule
    turns by 2 arctan(ω h/2) per step (its error → (ω h)²/12); SDIRK2's is taken from its stability function
    (the argument of R(iωh) per step)."""
    w = 2 * np.pi * np.asarray(frequency_hz, float)
    z = w * dt_s
    if method == "midpoint":
        return 2 * np.arctan(z / 2) / z - 1.0
    g = _kernel.GAMMA
    zi = 1j * z
    R = _sdirk2_R(zi, g)
    return np.abs(np.angle(R)) / z - 1.0


def _sdirk2_R(z, g):
    """Stability function of Alexander's SDIRK2: R(z) = (1 + (1 − 2γ) z) / (1 − γ z)² (stiffly accurate)."""
    return (1 + (1 - 2 * g) * z) / (1 - g * z) ** 2
