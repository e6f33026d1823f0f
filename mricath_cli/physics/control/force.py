"""Force regulation at tip contact (issue 26): the plant presses the tip on a surface, a force sensor reads the normal
contact force at the imaging rate, late and noisy, and the controller drives the currents so that the measured force
follows a target (optionally with the tip's position along one tangent of the surface).

Plant (:class:`ContactPlant`): the quasi-static tip-contact equilibrium of eq. (8) (the KKT system of
:mod:`..contact.contact`) at the currents after a first-order lag, warm-started from the previous step; base motion
moves the catheter's base, i.e. the surface by −b(t) in the base frame. Any contact map plugs in
(:data:`ContactMap`); the PRB one lives in ``models/control_contact.py`` (it composes the contact package), the
linear one here is the analytic plant of the tests.

Controller (:class:`ForceController`): damped least squares on the matched error

    e = [w (F* − F_meas), t·(p* − y)],    de/du ≈ −[w dλ/du, t·dx/du],    Δu = K J⁺_λ e,

dλ/du and dx/du from the model's implicit derivative of the KKT system (``contact/inverse.py``'s sensitivity: while
the model's contact is open, the force is extended by λ̃ = −k_lat g, continuous at onset, so a controller that has
lost contact is steered back). w (mm/N) makes the force row a length (default: the cantilever compliance L³/3EI), so
the damping is isotropic; with the force alone (no tangent) w cancels and e_k = (1 − K)^k e_0 for a perfect linear
model without delay (the test).
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from .controller import ControllerOptions, damped_pinv
from .loop import Timing, slew_step
from .plant import QuasiStaticPlant


@dataclass
class ContactReading:
    """One contact equilibrium of a plant or a model."""

    force_n: float  # λ ≥ 0 (0 when open)
    tip_mm: np.ndarray  # (3,) tip centreline, base frame
    active: bool  # the tip presses on the surface
    stable: bool  # a constrained minimum (reduced Hessian > 0)
    ok: bool  # converged, no tensile KKT point
    body_contact: bool = False  # another part of the body penetrates the surface
    min_eig: float = float("nan")  # smallest reduced-Hessian eigenvalue, N·mm/rad


ContactMap = Callable[[np.ndarray, np.ndarray, np.ndarray, object], tuple[ContactReading, object]]
"""(currents (K,), base offset b (3,) mm, world tip force (3,) N, state) → (reading in the base frame, state)."""


class ContactModel(Protocol):
    n_coils: int
    name: str

    def solve(self, currents_a: np.ndarray, state) -> tuple[ContactReading, np.ndarray, np.ndarray, object]:
        """(reading, dλ/du (K,) [λ̃ while open], dx/du (3, K), state)."""
        ...


class LinearContactModel:
    """λ = λ0 + a·u (open where that is ≤ 0), x = x0 + A u: the analytic plant and model of the tests."""

    def __init__(self, a, lam0_n: float, A=None, x0_mm=(0.0, 0.0, 0.0), name: str = "linear contact"):
        self.a = np.asarray(a, float)
        self.n_coils = self.a.size
        self.lam0 = float(lam0_n)
        self.A = np.zeros((3, self.n_coils)) if A is None else np.asarray(A, float)
        self.x0 = np.asarray(x0_mm, float)
        self.name = name

    def reading(self, u) -> ContactReading:
        lam = self.lam0 + float(self.a @ u)
        return ContactReading(max(lam, 0.0), self.x0 + self.A @ u, lam > 0, True, True)

    def solve(self, currents_a, state):
        u = np.asarray(currents_a, float)
        return self.reading(u), self.a.copy(), self.A.copy(), None

    def contact_map(self) -> ContactMap:
        return lambda u, b, f, state: (self.reading(np.asarray(u, float)), None)


@dataclass
class ContactSample:
    reading: ContactReading  # in the base frame
    tip_mm: np.ndarray  # (3,) world tip (base motion included)
    currents_eff_a: np.ndarray
    base_mm: np.ndarray


@dataclass
class ContactPlant(QuasiStaticPlant):
    """The contact equilibrium at the lagged currents u_eff ← u_eff + (1 − e^{−dt/τ}) (u − u_eff) (τ = 0: none), the
    base moved by the disturbances' sines, the tip loaded by their force: :class:`.plant.QuasiStaticPlant` whose
    ``tip_map`` is a :data:`ContactMap`."""

    def step(self, t_s: float, dt_s: float, currents_a) -> ContactSample:
        a = 1.0 if self.tau_s <= 0 else -np.expm1(-dt_s / self.tau_s)
        self._u = self._u + a * (np.asarray(currents_a, float) - self._u)
        base = self.disturbances.base_at(t_s)
        rd, state = self.tip_map(self._u, base, self.disturbances.force_at(t_s), self._state)
        if rd.ok:
            self._state = state
        return ContactSample(rd, rd.tip_mm + base, self._u.copy(), base)

    def jacobian(self, t_s: float, step_a: float = 1e-6):
        return None


@dataclass(frozen=True)
class ForceTarget:
    """Targets held in turn: force F_i (N) at the surface point p_i (the tip's centreline point, mm) for hold_i s."""

    force_n: np.ndarray  # (P,)
    point_mm: np.ndarray  # (P, 3)
    hold_s: np.ndarray  # (P,)

    def index(self, t_s: float) -> int:
        return min(int(np.searchsorted(np.cumsum(self.hold_s), t_s, side="right")), self.force_n.size - 1)

    def at(self, t_s: float) -> tuple[float, np.ndarray]:
        i = self.index(t_s)
        return float(self.force_n[i]), self.point_mm[i]


@dataclass
class ForceUpdate:
    u_cmd_a: np.ndarray
    u_ff_a: np.ndarray
    error: np.ndarray  # (m,) [F* − F_meas (N), t·(p* − y) (mm)]
    model_force_n: float
    model_active: bool
    sigma_min: float
    rank: int
    model_ok: bool
    saturated: bool
    gain_matrix: np.ndarray | None = None  # (K, m) G of Δu = K G ê (ê: the weighted error)


@dataclass
class ForceController:
    """Damped least squares on the weighted force (and tangential position) error with a :class:`ContactModel`.

    ``tangent`` (3,) or None: the tip's position along this unit direction is matched too. ``force_weight_mm_per_n``:
    w of the module docstring. ``feedforward(t) -> u_ff`` or None (the model's inverse at the targets)."""

    model: ContactModel
    options: ControllerOptions
    force_weight_mm_per_n: float
    tangent: np.ndarray | None = None
    feedforward: Callable[[float], np.ndarray] | None = None
    u_cmd: np.ndarray = field(init=False)
    _fb: np.ndarray = field(init=False)
    _state: object = field(init=False, default=None)

    def __post_init__(self):
        self.reset()

    @property
    def n_matched(self) -> int:
        return 1 if self.tangent is None else 2

    def reset(self, t_s: float = 0.0) -> None:
        self._fb, self._state = np.zeros(self.model.n_coils), None
        self.u_cmd = self._ff(t_s)

    def _ff(self, t_s: float) -> np.ndarray:
        if self.feedforward is None:
            return np.zeros(self.model.n_coils)
        m = self.options.max_current_a
        return np.clip(np.asarray(self.feedforward(t_s), float), -m, m)

    def feedforward_only(self, t_s: float) -> np.ndarray:
        if self.feedforward is not None:
            m = self.options.max_current_a
            self.u_cmd = np.clip(self._ff(t_s) + self._fb, -m, m)
        return self.u_cmd

    def update(self, t_s: float, target_force_n: float, target_point_mm, measured_force_n: float,
               measured_tip_mm) -> ForceUpdate:
        o, w = self.options, self.force_weight_mm_per_n
        rd, dl, dx, state = self.model.solve(self.u_cmd, self._state)
        if rd.ok:
            self._state = state
        e = np.array([target_force_n - measured_force_n])
        rows = [w * dl]
        if self.tangent is not None:
            e = np.append(e, self.tangent @ (np.asarray(target_point_mm, float) - np.asarray(measured_tip_mm, float)))
            rows.append(self.tangent @ dx)
        ew = e * np.array([w] + [1.0] * (e.size - 1))
        G, smin, rank = None, float("nan"), 0
        J = np.vstack(rows)
        if rd.ok and np.all(np.isfinite(ew)) and np.all(np.isfinite(J)):
            G, smin, rank = damped_pinv(J, o.damping, o.rank_rtol)
            self._fb = self._fb + o.gain * (G @ ew)
        ff = self._ff(t_s)
        u = ff + self._fb
        clipped = np.clip(u, -o.max_current_a, o.max_current_a)
        self._fb = clipped - ff  # no wind-up
        self.u_cmd = clipped
        return ForceUpdate(clipped.copy(), ff, e, rd.force_n, rd.active, smin, rank, rd.ok, bool(np.any(clipped != u)), G)


@dataclass
class ForceLoopResult:
    """Time series of one force-regulation run. N steps, F frames, U updates."""

    t_s: np.ndarray  # (N,)
    target_force_n: np.ndarray  # (N,)
    target_point_mm: np.ndarray  # (N, 3)
    force_n: np.ndarray  # (N,) the true normal contact force
    true_tip_mm: np.ndarray  # (N, 3) world
    active: np.ndarray  # (N,) the true tip presses on the surface
    stable: np.ndarray  # (N,) the true contact state is a constrained minimum
    plant_ok: np.ndarray  # (N,)
    body_contact: np.ndarray  # (N,)
    min_eig: np.ndarray  # (N,)
    currents_a: np.ndarray  # (N, K) applied over (t_n, t_{n+1}]
    currents_eff_a: np.ndarray  # (N, K)
    base_mm: np.ndarray  # (N, 3)
    slew_limited: np.ndarray  # (N,)
    frame_t_s: np.ndarray  # (F,)
    frame_arrival_s: np.ndarray  # (F,)
    measured_force_n: np.ndarray  # (F,)
    measured_mm: np.ndarray  # (F, 3)
    update_t_s: np.ndarray  # (U,)
    command_a: np.ndarray  # (U, K)
    feedforward_a: np.ndarray  # (U, K)
    update_error: np.ndarray  # (U, m)
    model_force_n: np.ndarray  # (U,)
    model_active: np.ndarray  # (U,)
    sigma_min: np.ndarray  # (U,)
    rank: np.ndarray  # (U,)
    model_ok: np.ndarray  # (U,)
    saturated: np.ndarray  # (U,)
    step_time_s: np.ndarray  # (U,)


_STEP_KEYS = ("F", "P", "lam", "X", "act", "st", "ok", "body", "eig", "U", "Ue", "B", "slew")
_UPD_KEYS = ("ut", "cmd", "ff", "e", "mf", "ma", "smin", "rank", "mok", "sat", "wall")


def simulate_force_loop(plant: ContactPlant, target: ForceTarget, timing: Timing,
                        controller: ForceController | None = None, open_loop: Callable[[float], np.ndarray] | None = None,
                        force_noise_n: float = 0.0, noise_mm: float = 0.0, seed: int = 0) -> ForceLoopResult:
    """The force loop for ``timing.duration_s``, in the order of :func:`.loop.simulate_loop`: the plant steps, a frame
    reads the force (σ = ``force_noise_n``) and the tip (σ = ``noise_mm`` per axis), it arrives ``latency`` later and
    updates the controller, the applied currents follow the command within the slew limit. Closed
    (``controller``) or open (``open_loop(t)``)."""
    if (controller is None) == (open_loop is None):
        raise ValueError("give exactly one of controller or open_loop")
    rng = np.random.default_rng(seed)
    N, every, lat, dt = timing.n_steps, timing.frame_every, timing.latency_steps, timing.dt_s
    plant.reset()
    if controller is not None:
        controller.reset(0.0)
    rec = {k: [] for k in _STEP_KEYS + _UPD_KEYS + ("ft", "fa", "yf", "y")}
    queue: deque = deque()
    u_app = np.asarray(open_loop(0.0) if controller is None else controller.u_cmd, float).copy()
    max_du = timing.slew_a_per_s * dt
    for n in range(N):
        tn = n * dt
        s = plant.step(tn, dt, u_app)
        rd = s.reading
        F, P = target.at(tn)
        for k, v in zip(_STEP_KEYS[:11], (F, P, rd.force_n, s.tip_mm, rd.active, rd.stable, rd.ok, rd.body_contact,
                                          rd.min_eig, None, s.currents_eff_a)):
            rec[k].append(v)
        rec["B"].append(s.base_mm)
        if n % every == 0:
            yf = rd.force_n + (rng.normal(0.0, force_noise_n) if force_noise_n > 0 else 0.0)
            y = s.tip_mm + (rng.normal(0.0, noise_mm, 3) if noise_mm > 0 else 0.0)
            queue.append((n + lat, tn, yf, y))
            rec["ft"].append(tn), rec["fa"].append(tn + lat * dt), rec["yf"].append(yf), rec["y"].append(y)
        if controller is not None:
            cmd = controller.feedforward_only(tn + dt)
            while queue and queue[0][0] <= n:
                _, tf, yf, y = queue.popleft()
                w0 = time.perf_counter()
                Ft, Pt = target.at(tf)
                up = controller.update(tn + dt, Ft, Pt, yf, y)
                rec["wall"].append(time.perf_counter() - w0)
                cmd = up.u_cmd_a
                for k, v in zip(_UPD_KEYS[:10], (tn, up.u_cmd_a, up.u_ff_a, up.error, up.model_force_n, up.model_active,
                                                 up.sigma_min, up.rank, up.model_ok, up.saturated)):
                    rec[k].append(v)
        else:
            cmd = np.asarray(open_loop(tn + dt), float)
        u_app, lim = slew_step(u_app, cmd, max_du)
        rec["slew"].append(lim)
        rec["U"][-1] = u_app
    return _result(rec, plant.n_coils, 1 if controller is None else controller.n_matched, dt)


def _result(rec: dict, nc: int, m: int, dt: float) -> ForceLoopResult:
    f = lambda k, *shape: np.asarray(rec[k], float).reshape(shape or (-1,))  # noqa: E731
    b = lambda k: np.asarray(rec[k], bool).reshape(-1)  # noqa: E731
    nu = len(rec["ut"])
    N = len(rec["F"])
    return ForceLoopResult(np.arange(N) * dt, f("F"), f("P", N, 3), f("lam"),
                           f("X", N, 3), b("act"), b("st"), b("ok"), b("body"), f("eig"), f("U", N, nc),
                           f("Ue", N, nc), f("B", N, 3), b("slew"), f("ft"), f("fa"), f("yf"), f("y", -1, 3), f("ut"),
                           f("cmd", nu, nc), f("ff", nu, nc), f("e", nu, m), f("mf"), b("ma"), f("smin"),
                           np.asarray(rec["rank"], int).reshape(-1), b("mok"), b("sat"), f("wall"))
