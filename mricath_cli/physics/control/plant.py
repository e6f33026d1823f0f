"""The "true" catheter of a closed-loop simulation (issue 26): a plant the controller drives.

A :class:`Plant` is advanced in steps of the simulation clock under the currents held over the step (zero-order
hold) and returns its true tip in the world (scanner) frame. :class:`QuasiStaticPlant` is the equilibrium of
eq. (8) (any PRB) or of the rod at the current currents, optionally through a first-order lag of time constant
τ on the currents (the catheter settling), moved by the prescribed base motion and loaded by a tip force. A dynamic
plant (the dynamic PRB of issue 25) plugs in by the same two methods, ``reset`` and ``step``.

Base motion is a prescribed translation of the catheter's base: the quasi-static plant adds it to the tip
(inertial and drag forces of the moving base are neglected, which is what separates it from a dynamic plant).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from ..catheter import Catheter
from ..loads import WrenchArrays
from ..prb.equilibrium import SolverOptions
from ..prb.kinematics import PRBModel


@dataclass(frozen=True)
class Sine:
    """amplitude · sin(2π f t + phase) along a unit ``direction`` (a base motion component or a force)."""

    amplitude: float
    frequency_hz: float
    direction: tuple[float, float, float]
    phase_rad: float = 0.0

    def at(self, t_s: float) -> np.ndarray:
        d = np.asarray(self.direction, float)
        return self.amplitude * np.sin(2.0 * np.pi * self.frequency_hz * t_s + self.phase_rad) * d / np.linalg.norm(d)


@dataclass(frozen=True)
class Disturbances:
    """Base translation (sum of sines, mm) and a world-frame tip force (constant + sines, N)."""

    base_mm: tuple[Sine, ...] = ()
    tip_force_n: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tip_force_sines_n: tuple[Sine, ...] = ()

    def base_at(self, t_s: float) -> np.ndarray:
        return sum((s.at(t_s) for s in self.base_mm), np.zeros(3))

    def force_at(self, t_s: float) -> np.ndarray:
        return np.asarray(self.tip_force_n, float) + sum((s.at(t_s) for s in self.tip_force_sines_n), np.zeros(3))


@dataclass
class PlantSample:
    tip_mm: np.ndarray  # (3,) true tip, world frame (base motion included)
    ok: bool
    currents_eff_a: np.ndarray  # (n_coils,) the currents the catheter sees (after the lag)
    base_mm: np.ndarray  # (3,)


class Plant(Protocol):
    n_coils: int
    name: str

    def reset(self) -> None: ...

    def step(self, t_s: float, dt_s: float, currents_a: np.ndarray) -> PlantSample: ...


TipMap = Callable[[np.ndarray, np.ndarray, object], tuple[np.ndarray, object, bool]]
"""(currents (n_coils,), tip force (3,) N, state) → (tip relative to the base (3,), state, ok)."""


@dataclass
class QuasiStaticPlant:
    """Equilibrium at the (lagged) currents: u_eff ← u_eff + (1 − e^{−dt/τ}) (u − u_eff) each step (τ = 0: none)."""

    tip_map: TipMap
    n_coils: int
    name: str
    tau_s: float = 0.0
    disturbances: Disturbances = field(default_factory=Disturbances)
    shape_map: Callable[[object, np.ndarray], np.ndarray] | None = None
    """(state, arc lengths (S,)) → the centreline (S, 3) relative to the base (:func:`prb_shape_map`), or None."""
    _u: np.ndarray = field(init=False, repr=False)
    _state: object = field(init=False, repr=False, default=None)
    _base: np.ndarray = field(init=False, repr=False, default=None)

    def __post_init__(self):
        self.reset()

    def reset(self) -> None:
        self._u = np.zeros(self.n_coils)
        self._state = None
        self._base = np.zeros(3)

    def shape(self, s_mm) -> np.ndarray:
        """The true centreline (S, 3) at arc lengths ``s_mm`` after the last step, world frame (base motion included)."""
        if self.shape_map is None or self._state is None:
            raise ValueError(f"the plant {self.name} gives no shape")
        return self.shape_map(self._state, np.asarray(s_mm, float)) + self._base

    def step(self, t_s: float, dt_s: float, currents_a) -> PlantSample:
        u = np.asarray(currents_a, float)
        a = 1.0 if self.tau_s <= 0 else -np.expm1(-dt_s / self.tau_s)
        self._u = self._u + a * (u - self._u)
        tip, state, ok = self.tip_map(self._u, self.disturbances.force_at(t_s), self._state)
        if ok:
            self._state = state
        base = self._base = self.disturbances.base_at(t_s)
        return PlantSample(tip + base, bool(ok), self._u.copy(), base)

    def jacobian(self, t_s: float, step_a: float = 1e-6) -> np.ndarray | None:
        """The true dx/du (3, n_coils) at the plant's current (lagged) currents, by forward differences warm-started
        from its state (the state is not changed); None when a solve fails."""
        f = self.disturbances.force_at(t_s)
        x0, _, ok = self.tip_map(self._u, f, self._state)
        if not ok:
            return None
        J = np.empty((3, self.n_coils))
        for k in range(self.n_coils):
            u = self._u.copy()
            u[k] += step_a
            x, _, ok = self.tip_map(u, f, self._state)
            if not ok:
                return None
            J[:, k] = (x - x0) / step_a
        return J


def linear_tip_map(A: np.ndarray, x0_mm=(0.0, 0.0, 0.0)) -> TipMap:
    """x = x0 + A u (the force ignored): the analytic plant of the tests."""
    A = np.asarray(A, float)
    x0 = np.asarray(x0_mm, float)
    return lambda u, f, state: (x0 + A @ u, None, True)


def prb_tip_map(model: PRBModel, catheter: Catheter, options: SolverOptions | None = None) -> TipMap:
    """Eq. (8) warm-started from the previous step (the branch followed in time) under the currents and a world tip
    force (:class:`.models.PackedPRB`: one compiled Newton per step)."""
    from .models import PackedPRB

    p = PackedPRB(model, catheter, options)

    def tip(u, f, state):
        th, ok = p.equilibrium(u, f, state)
        if not ok:
            return np.full(3, np.nan), state, False
        return p.tip(th), th, True

    return tip


def prb_shape_map(model: PRBModel) -> Callable[[object, np.ndarray], np.ndarray]:
    """The centreline of :func:`prb_tip_map`'s state θ (n, 3) at arc lengths s (S,) (eq. 2), relative to the base."""
    from ..prb.kinematics import forward_kinematics

    m = model.broadcast(1)
    return lambda theta, s: forward_kinematics(m, np.reshape(theta, (1, -1, 3)), s)[0][0]


def rod_tip_map(catheter: Catheter, params) -> TipMap:
    """The Cosserat rod warm-started from the previous step's state (:func:`..rod.solve_rod`)."""
    from ..rod import solve_rod

    s = np.array([catheter.length_mm])
    world = np.array([True])

    def tip(u, f, state):
        w = WrenchArrays(s, world, np.asarray(f, float).reshape(1, 1, 3), np.zeros((1, 1, 3))) if np.any(f) else None
        sol = solve_rod(catheter, np.asarray(u, float)[None], w, s, params, initial=state)
        if not sol.converged[0]:
            return np.full(3, np.nan), state, False
        return sol.positions_mm[0, -1], sol.state[:1], True

    return tip


# ---------------------------------------------------------------------------------------
# the dynamic PRB (issue 25) as the plant
# ---------------------------------------------------------------------------------------
class _Held:
    """Currents held constant over one plant step (the zero-order hold), as :mod:`..dynamics.inputs` reads them."""

    def __init__(self, u):
        self.u = np.asarray(u, float)
        self.n_coils = self.u.size

    def covers(self, t0_s: float, t1_s: float) -> bool:
        return True

    def at(self, t_s) -> np.ndarray:
        return np.broadcast_to(self.u, (np.size(t_s), self.u.size)).copy()


class _BaseFrom:
    """The base translation of :class:`Disturbances` (sines) from time ``t0_s`` on, as (T, 24) base states."""

    def __init__(self, sines: tuple[Sine, ...], t0_s: float):
        self.sines, self.t0 = sines, t0_s

    def states(self, t_s) -> np.ndarray:
        from ..dynamics.inputs import base_states

        t = np.asarray(t_s, float).ravel()[:, None] + self.t0
        p, v, a = (np.zeros((t.shape[0], 3)) for _ in range(3))
        for s in self.sines:
            d = np.asarray(s.direction, float) / np.linalg.norm(s.direction) * s.amplitude
            w = 2.0 * np.pi * s.frequency_hz
            p += np.sin(w * t + s.phase_rad) * d
            v += w * np.cos(w * t + s.phase_rad) * d
            a -= w * w * np.sin(w * t + s.phase_rad) * d
        z = np.zeros_like(p)
        return base_states(p, v, a, z, z, z)


@dataclass
class DynamicPlant:
    """The dynamic PRB in a fluid (issue 25: link inertia with added mass, drag, Kelvin–Voigt joints, eq. 8's loads),
    integrated over each plant step by :func:`..dynamics.simulate` with steps ``h_s`` from the previous step's state,
    under the held currents and the base motion (its accelerations load the links). A constant tip force only
    (the system's wrenches are fixed); no linearization (``jacobian`` returns None)."""

    system: object  # ..dynamics.DynamicPRB
    n_coils: int
    name: str
    h_s: float
    method: str = "midpoint"
    disturbances: Disturbances = field(default_factory=Disturbances)

    def __post_init__(self):
        self.reset()

    def reset(self) -> None:
        from ..prb._kernel import workspace

        n = self.system.n_joints
        self._th, self._v, self._t = np.zeros((n, 3)), np.zeros((n, 3)), 0.0
        self._ws = workspace(n)
        self._L = np.ascontiguousarray(self.system.model.lengths_mm, dtype=np.float64).reshape(-1)

    def step(self, t_s: float, dt_s: float, currents_a) -> PlantSample:
        from ..dynamics import simulate
        from ._kernel import tip_position

        u = np.asarray(currents_a, float)
        ok = True
        if t_s > self._t + 1e-12:
            res = simulate(self.system, _Held(u), t_s - self._t, min(self.h_s, t_s - self._t), self.method, self._th,
                           self._v, _BaseFrom(self.disturbances.base_mm, self._t))
            ok = bool(res.converged)
            self._th, self._v, self._t = res.theta[-1].copy(), res.theta_dot[-1].copy(), t_s
        x = np.empty(3)
        tip_position(self._L, np.ascontiguousarray(self._th, dtype=np.float64), float(self.system.catheter.length_mm),
                     self._ws, x)
        base = self.disturbances.base_at(t_s)
        return PlantSample(x + base, ok and bool(np.all(np.isfinite(x))), u.copy(), base)

    def shape(self, s_mm) -> np.ndarray:
        """The true centreline (S, 3) at ``s_mm`` after the last step, world frame (eq. 2 at the dynamic state)."""
        x = prb_shape_map(self.system.model)(self._th, np.asarray(s_mm, float))
        return x + self.disturbances.base_at(self._t)

    def jacobian(self, t_s: float, step_a: float = 1e-6):
        return None
